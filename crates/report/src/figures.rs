//! The report's figures (docs/formats.md §6, paper figure numbers in brackets), each built from
//! the summary (and `sensitivity.json`) as a [`crate::plot`] value by a pure function,
//! then written as SVG + PNG under `reports/figures/` by [`write_all`]:
//!
//! - `fig2_linkage_index`, `fig2_linkage_thumb`: the linkage at a pose [Fig. 2];
//! - `fig4_sensitivity`: six panels of fingertip deviation vs link perturbation, one y-scale [Fig. 4];
//! - `fig6_weights`: per-subject optimal weights (points per named cost term) and their mean [Fig. 6];
//! - `fig7_mae_average`: cohort-mean joint (deg) and fingertip (mm) MAE per method [Fig. 7];
//! - `fig8_mae_subjects`: per-subject MAE, one chart per joint and tip [Fig. 8];
//! - `fig9_trajectories`: one subject's trajectories, mocap vs the four methods [Fig. 9];
//! - `fig10_pinch`: the recorded pinch gesture in the hand frame, side and top views, mocap /
//!   uncalibrated / calibrated with their tip-to-tip distances [Fig. 10];
//! - beyond the paper: `convergence` (best weight-search score vs draws) and
//!   `loso_vs_insample` (cohort MAE change, Even / Opt. / LOSO).

use crate::error::{Error, Result};
use crate::model::Digit;
use crate::plot::{
    palette, BarChart, BarGroup, Corner, DrawResult, Figure, LegendEntry, LineStyle, Panel, RGBColor, Render, Scene,
    SceneRow, Series,
};
use crate::stages::sensitivity::Sensitivity;
use crate::study::metrics::{Method, Metric};
use crate::study::summary::{PinchDigit, PinchGesture, PinchHand, Summary};
use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend};
use std::path::{Path, PathBuf};

/// A distance for a caption: `12.3 mm`, or `n/a`.
fn mm(d: Option<f64>) -> String {
    d.map_or("n/a".to_string(), |d| format!("{d:.1} mm"))
}

/// The colour of a method in every figure (mocap is black).
pub fn method_color(m: Method) -> RGBColor {
    match m {
        Method::Uncalibrated => palette(1),
        Method::Even => palette(0),
        Method::Optimal => palette(2),
        Method::Loso => palette(3),
        Method::Adaptive => palette(4),
    }
}

/// Mocap (ground truth) colour.
pub const MOCAP: RGBColor = RGBColor(0, 0, 0);
/// Fig. 10's uncalibrated hand (the paper's red).
pub const PINCH_UNCALIBRATED: RGBColor = RGBColor(214, 39, 40);
/// Fig. 10's calibrated hand (the paper's green).
pub const PINCH_CALIBRATED: RGBColor = RGBColor(44, 160, 44);

/// Bar charts on a grid, drawn as one image (e.g. Fig. 7's joint and tip charts).
#[derive(Clone, Debug)]
pub struct ChartGrid {
    pub name: String,
    pub charts: Vec<BarChart>,
    /// Charts per row (0 is taken as 1).
    pub columns: usize,
}

impl ChartGrid {
    fn grid(&self) -> (usize, usize) {
        let cols = self.columns.max(1).min(self.charts.len().max(1));
        (self.charts.len().div_ceil(cols).max(1), cols)
    }
}

impl Render for ChartGrid {
    fn name(&self) -> String {
        format!("chart grid \"{}\"", self.name)
    }
    fn check(&self) -> Result<()> {
        self.charts.iter().try_for_each(|c| c.check())
    }
    fn canvas_size(&self) -> (u32, u32) {
        let (rows, cols) = self.grid();
        let w = self.charts.iter().map(|c| c.size.0).max().unwrap_or(BarChart::SIZE.0);
        let h = self.charts.iter().map(|c| c.size.1).max().unwrap_or(BarChart::SIZE.1);
        (cols as u32 * w, rows as u32 * h)
    }
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        root.fill(&plotters::style::WHITE)?;
        for (chart, area) in self.charts.iter().zip(root.split_evenly(self.grid())) {
            chart.draw(&area)?;
        }
        Ok(())
    }
}

/// Which figure of the report: names its files (`figures/STEM.svg`), its heading and its
/// reading ([`super::reading::figure`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FigureKind {
    /// Fig. 2: one digit's linkage at a pose.
    Linkage(Digit),
    /// Fig. 4.
    Sensitivity,
    /// Fig. 6.
    Weights,
    /// Fig. 7.
    MaeAverage,
    /// Fig. 8.
    MaeSubjects,
    /// Fig. 9.
    Trajectories,
    /// Fig. 10 (10a with a recorded pinch).
    Pinch,
    /// Fig. 10b.
    PinchMiddle,
    Convergence,
    LosoVsInsample,
    CohortsAvg,
    ErrorBudget,
}

impl FigureKind {
    /// Every figure the report can draw, in no particular order.
    pub const ALL: [FigureKind; 13] = [
        FigureKind::Linkage(Digit::Index),
        FigureKind::Linkage(Digit::Thumb),
        FigureKind::Sensitivity,
        FigureKind::Weights,
        FigureKind::MaeAverage,
        FigureKind::MaeSubjects,
        FigureKind::Trajectories,
        FigureKind::Pinch,
        FigureKind::PinchMiddle,
        FigureKind::Convergence,
        FigureKind::LosoVsInsample,
        FigureKind::CohortsAvg,
        FigureKind::ErrorBudget,
    ];

    /// The file stem under `figures/`.
    pub fn stem(self) -> String {
        match self {
            FigureKind::Linkage(d) => format!("fig2_linkage_{d}"),
            FigureKind::Sensitivity => "fig4_sensitivity".into(),
            FigureKind::Weights => "fig6_weights".into(),
            FigureKind::MaeAverage => "fig7_mae_average".into(),
            FigureKind::MaeSubjects => "fig8_mae_subjects".into(),
            FigureKind::Trajectories => "fig9_trajectories".into(),
            FigureKind::Pinch => "fig10_pinch".into(),
            FigureKind::PinchMiddle => "fig10b_pinch_middle".into(),
            FigureKind::Convergence => "convergence".into(),
            FigureKind::LosoVsInsample => "loso_vs_insample".into(),
            FigureKind::CohortsAvg => "cohorts_avg".into(),
            FigureKind::ErrorBudget => "error_budget".into(),
        }
    }

    /// The heading's words on the page.
    pub fn heading(self) -> String {
        match self {
            FigureKind::Linkage(d) => format!("The {d} linkage at a pose"),
            FigureKind::Sensitivity => "Fingertip sensitivity to each virtual link".into(),
            FigureKind::Weights => "Optimal cost weights per subject".into(),
            FigureKind::MaeAverage => "Tracking error averaged over subjects".into(),
            FigureKind::MaeSubjects => "Tracking error per subject".into(),
            FigureKind::Trajectories => "Joint trajectories of one subject".into(),
            FigureKind::Pinch => "The virtual hand in a pinch".into(),
            FigureKind::PinchMiddle => "The middle finger in the pinch".into(),
            FigureKind::Convergence => "How fast the weight search converges".into(),
            FigureKind::LosoVsInsample => "In-sample vs leave-one-subject-out weights".into(),
            FigureKind::CohortsAvg => "Table II Avg row on several twin cohorts".into(),
            FigureKind::ErrorBudget => "Which twin error source limits the calibration".into(),
        }
    }
}

/// One written figure: which figure, caption, the paper figure it reproduces (empty when
/// beyond the paper), the files written.
#[derive(Clone, Debug)]
pub struct FigureEntry {
    pub kind: FigureKind,
    pub caption: String,
    pub paper_figure: String,
    pub files: Vec<PathBuf>,
    /// What the figure's numbers say ([`super::reading::figure`]), set by the report.
    pub reading: String,
}

/// [Fig. 4] The sensitivity figure of [`crate::stages::sensitivity::figure`].
pub fn sensitivity(s: &Sensitivity) -> Figure {
    crate::stages::sensitivity::figure(s)
}

/// The reader's name of a cost term of [`crate::calibrate::problem::term_names`]: the compared
/// quantity and the phase, e.g. `phi1 theta1` → "θ1 flat", `phi2 delta2p` → "δ2′ MCP"
/// (phase φ1 = flat hand, φ2 = MCP flexion).
pub fn term_label(name: &str) -> String {
    let (phase, q) = name.split_once(' ').unwrap_or(("", name));
    let phase = match phase {
        "phi1" => "flat",
        "phi2" => "MCP",
        other => other,
    };
    let q = q.replace("theta", "θ").replace("delta", "δ").replace('p', "′");
    format!("{q} {phase}").trim().to_string()
}

/// [Fig. 6] Optimal weights per subject and their mean, one category per named cost
/// term: subjects as points (side by side within a term, no joining lines), the mean as
/// a black bar across the term.
pub fn weights(s: &Summary) -> Figure {
    let panels = s
        .weights
        .iter()
        .into_iter()
        .map(|(digit, w)| {
            let k = w.mean.len();
            let names = crate::calibrate::problem::term_names(digit.kind());
            let mut p = Panel::new(
                format!("{} weights ({} subjects)", capital(digit.as_str()), w.per_subject.len()),
                format!("Cost term w1…w{k} as in the paper (flat = phase φ1; MCP = phase φ2)"),
                "Weight w_k (-)",
            );
            let n = w.per_subject.len().max(1) as f64;
            let dodge = |i: usize| if n > 1.0 { 0.6 * (i as f64 / (n - 1.0) - 0.5) } else { 0.0 };
            for (i, (row, subj)) in w.per_subject.iter().zip(&s.subjects).enumerate() {
                let pts = row.iter().enumerate().map(|(c, &y)| ((c + 1) as f64 + dodge(i), y)).collect();
                p = p.with(Series::line(subj.id.clone(), pts, palette(i % 7)).markers().width(3));
            }
            let mut bars = Vec::with_capacity(3 * k);
            for (c, &m) in w.mean.iter().enumerate() {
                let x = (c + 1) as f64;
                bars.extend([(x - 0.4, m), (x + 0.4, m), (f64::NAN, f64::NAN)]);
            }
            p = p.with(Series::line("mean", bars, MOCAP).width(4));
            p.x_range = Some((0.5, k as f64 + 0.5));
            p.legend = false;
            p.x_ticks = (0..k)
                .map(|c| {
                    let w = format!("w{}", c + 1);
                    ((c + 1) as f64, names.get(c).map_or_else(|| w.clone(), |t| format!("{w} {}", term_label(t))))
                })
                .collect();
            p
        })
        .collect();
    let mut fig = Figure::new("Subject-specific optimal weights and their mean", panels, 2);
    fig.panel_size = (900, 600);
    let n = s.weights.iter().into_iter().map(|(_, w)| w.per_subject.len()).max().unwrap_or(0);
    for (i, subj) in s.subjects.iter().take(n).enumerate() {
        fig.legend.push(LegendEntry {
            label: subj.id.clone(),
            color: palette(i % 7),
            style: LineStyle::MarkersOnly,
            width: 3,
        });
    }
    fig.legend.push(LegendEntry { label: "mean".into(), color: MOCAP, style: LineStyle::Solid, width: 4 });
    fig
}

fn indexed(v: &[f64]) -> Vec<(f64, f64)> {
    v.iter().enumerate().map(|(i, &y)| ((i + 1) as f64, y)).collect()
}

/// `s` with its first letter in upper case (`index` → `Index`).
pub(super) fn capital(s: &str) -> String {
    let mut c = s.chars();
    c.next().map_or(String::new(), |f| f.to_uppercase().collect::<String>() + c.as_str())
}

fn method_groups(s: &Summary, metrics: &[Metric], methods: &[Method]) -> Vec<BarGroup> {
    methods
        .iter()
        .map(|&m| BarGroup {
            label: m.label().into(),
            values: metrics.iter().map(|&k| s.cohort.mae.get(m).get(k)).collect(),
            errors: Some(
                metrics
                    .iter()
                    .map(|&k| {
                        super::tables::sample_sd(&s.subjects.iter().map(|x| x.mae.get(m).get(k)).collect::<Vec<_>>())
                    })
                    .collect(),
            ),
            color: method_color(m),
        })
        .collect()
}

/// [Fig. 7] Cohort-mean MAE per method: joints (deg) left, fingertips (mm) right;
/// whiskers ± one standard deviation over subjects.
pub fn mae_average(s: &Summary) -> ChartGrid {
    let methods = [Method::Uncalibrated, Method::Even, Method::Optimal, Method::Adaptive];
    let joints = [Metric::ThumbMcp, Metric::ThumbIp, Metric::IndexMcp, Metric::IndexPip];
    let tips = [Metric::ThumbTip, Metric::IndexTip];
    let n = s.subjects.len();
    let mut left = BarChart::new(
        format!("Joint angle MAE, mean of {n} subjects"),
        "MAE (deg)",
        joints.iter().map(|m| m.label()).collect(),
        method_groups(s, &joints, &methods),
    );
    left.legend_at = Corner::UpperLeft;
    let mut right = BarChart::new(
        format!("Fingertip position MAE, mean of {n} subjects"),
        "MAE (mm)",
        tips.iter().map(|m| m.label()).collect(),
        method_groups(s, &tips, &methods),
    );
    right.size = (700, BarChart::SIZE.1);
    right.legend_at = Corner::UpperLeft;
    ChartGrid { name: "average MAE per method".into(), charts: vec![left, right], columns: 2 }
}

/// [Fig. 8] Per-subject MAE: one chart per joint and tip, subjects as categories,
/// methods as groups.
pub fn mae_subjects(s: &Summary) -> ChartGrid {
    let methods = [Method::Uncalibrated, Method::Even, Method::Optimal, Method::Adaptive];
    let charts = Metric::ALL
        .iter()
        .map(|&k| {
            let mut c = BarChart::new(
                format!("{} MAE per subject", k.label()),
                format!("MAE ({})", k.unit()),
                s.subjects.iter().map(|x| x.id.clone()).collect(),
                methods
                    .iter()
                    .map(|&m| BarGroup {
                        label: m.label().into(),
                        values: s.subjects.iter().map(|x| x.mae.get(m).get(k)).collect(),
                        errors: None,
                        color: method_color(m),
                    })
                    .collect(),
            );
            c.size = (900, 520);
            c
        })
        .collect();
    ChartGrid { name: "per-subject MAE".into(), charts, columns: 3 }
}

/// How Fig. 9 draws each method: stroke, width; drawn in this order, so the wide solid
/// Opt. lies under the thinner dashed Even and dotted Adaptive and all three stay
/// visible where they coincide.
const TRACE_STYLE: [(Method, LineStyle, u32); 4] = [
    (Method::Uncalibrated, LineStyle::Dashed, 2),
    (Method::Optimal, LineStyle::Solid, 5),
    (Method::Even, LineStyle::Dashed, 2),
    (Method::Adaptive, LineStyle::Dotted, 3),
];

/// `(t, v)` points with a NaN point wherever consecutive frame times are more than 1.5
/// frame intervals (the median) apart, so the line breaks at dropped frames (mocap
/// gaps) instead of bridging them; NaN values break it too.
pub fn points_with_gaps(time_s: &[f64], v: &[f64]) -> Vec<(f64, f64)> {
    let mut steps: Vec<f64> = time_s.windows(2).map(|w| w[1] - w[0]).filter(|d| d.is_finite() && *d > 0.0).collect();
    steps.sort_by(f64::total_cmp);
    let limit = steps.get(steps.len() / 2).map_or(f64::INFINITY, |m| 1.5 * m);
    let mut out = Vec::with_capacity(v.len() + 8);
    for (k, (&t, &y)) in time_s.iter().zip(v).enumerate() {
        if k > 0 && t - time_s[k - 1] > limit {
            out.push((f64::NAN, f64::NAN));
        }
        out.push((t, y));
    }
    out
}

/// The frames at which a trace is drawn, in trace order.
fn picked(time_s: &[f64], v: &[f64], frames: &[usize]) -> Vec<(f64, f64)> {
    frames.iter().filter_map(|&k| Some((*time_s.get(k)?, *v.get(k)?))).collect()
}

/// [Fig. 9] One subject's trajectories: a panel per task and evaluated joint, mocap
/// (black) against the uncalibrated, Even, Opt. and adaptive estimates (the adaptive one
/// when the summary holds it); dropped frames break the lines; frames whose linkage did
/// not close (clamped estimates) carry a marker in the method's colour; one legend for
/// the figure, above the panels.
pub fn trajectories(s: &Summary) -> Figure {
    let mut panels = Vec::new();
    let mut shown: Vec<(Method, bool)> = Vec::new();
    let note = |shown: &mut Vec<(Method, bool)>, m: Method, clamped: bool| match shown.iter_mut().find(|x| x.0 == m) {
        Some(x) => x.1 |= clamped,
        None => shown.push((m, clamped)),
    };
    for t in &s.trajectories.tasks {
        for j in &t.joints {
            let digit = t.task.digit();
            let mut p = Panel::new(
                format!("{} {}, trial {}", capital(digit.as_str()), j.joint.to_uppercase(), t.trial),
                "Time (s)",
                format!("{} angle (deg)", j.joint.to_uppercase()),
            )
            .with(Series::line("mocap", points_with_gaps(&t.time_s, &j.mocap_deg), MOCAP).width(2));
            for (m, style, width) in TRACE_STYLE {
                let v: &[f64] = match m {
                    Method::Uncalibrated => &j.uncalibrated_deg,
                    Method::Even => &j.even_deg,
                    Method::Optimal => &j.optimal_deg,
                    _ => &j.adaptive_deg,
                };
                if v.is_empty() {
                    continue;
                }
                let clamped = t.frames_not_closed.get(&m).map_or(&[][..], |f| f.as_slice());
                note(&mut shown, m, !clamped.is_empty());
                p = p.with(
                    Series::line(m.label(), points_with_gaps(&t.time_s, v), method_color(m)).style(style).width(width),
                );
                if !clamped.is_empty() {
                    p = p.with(Series::line("", picked(&t.time_s, v, clamped), method_color(m)).markers().width(1));
                }
            }
            p.legend = false;
            panels.push(p);
        }
    }
    let mut fig = Figure::new(format!("Tracking of subject {}: mocap vs estimates", s.trajectories.subject), panels, 2);
    fig.legend.push(LegendEntry { label: "mocap".into(), color: MOCAP, style: LineStyle::Solid, width: 2 });
    for (m, style, width) in TRACE_STYLE {
        if shown.iter().any(|x| x.0 == m) {
            fig.legend.push(LegendEntry { label: m.label().into(), color: method_color(m), style, width });
        }
    }
    for (m, _) in shown.iter().filter(|x| x.1) {
        fig.legend.push(LegendEntry {
            label: format!("{}: linkage not closed (clamped)", m.label()),
            color: method_color(*m),
            style: LineStyle::MarkersOnly,
            width: 1,
        });
    }
    fig
}

/// [Fig. 10] The recorded pinch gesture at one instant ([`PinchGesture`]), every digit in
/// the hand frame H in two orthographic views side by side — side (x distal, y dorsal) and
/// top (x distal, z radial) — mocap black solid, uncalibrated red dashed, calibrated
/// (optimal weights) green solid; each source's thumb–index tip distance is in its legend
/// entry. Summaries without a recorded pinch get [`pinch_from_tasks`] instead.
pub fn pinch(s: &Summary) -> SceneRow {
    let Some(g) = &s.pinch_gesture else { return pinch_from_tasks(s) };
    let sources: [PinchSource; 3] = [
        ("mocap", MOCAP, LineStyle::Solid, 5, |g| &g.mocap),
        ("uncalibrated", PINCH_UNCALIBRATED, LineStyle::Dashed, 3, |g| &g.uncalibrated),
        ("calibrated (optimal weights)", PINCH_CALIBRATED, LineStyle::Solid, 3, |g| &g.calibrated),
    ];
    // Mocap tips that (nearly) meet get one label between them, not two on top of each other.
    let together = g.mocap.tip_distance_mm.is_some_and(|d| d < 8.0);
    // Tip labels once per digit: on the mocap, or the calibrated middle.
    let label = |i: usize, name: &str, digit: Digit| match (i, name, digit) {
        (3, "mocap", Digit::Index) if together => "thumb + index tips".to_string(),
        (3, "mocap", Digit::Thumb) if together => String::new(),
        (3, "mocap", d) => format!("{d} tip"),
        (3, n, Digit::Middle) if n.starts_with("calibrated") => "middle tip".to_string(),
        _ => String::new(),
    };
    let scenes = pinch_views(g, &sources, &[Digit::Index, Digit::Middle, Digit::Thumb], &label);
    let legend = sources
        .iter()
        .map(|&(name, color, style, width, get)| {
            let d = get(g).tip_distance_mm.map_or("n/a".to_string(), |d| format!("{d:.1} mm"));
            LegendEntry { label: format!("{name}: thumb-index tips {d}"), color, style, width }
        })
        .collect();
    SceneRow {
        title: format!("Pinch gesture, subject {} at {:.2} s, digital twin (synthetic)", g.subject, g.time_s),
        scenes,
        legend,
        notes: vec![
            "Hand frame H: origin index MCP, x distal, y dorsal, z radial; the middle finger has no markers (no mocap).".into(),
        ],
        size: (1600, 820),
    }
}

/// One source of the pinch figures: name, colour, line style, width, and its hand.
type PinchSource = (&'static str, RGBColor, LineStyle, u32, fn(&PinchGesture) -> &PinchHand);

/// The pinch `g` in two orthographic views of the hand frame H, side (x–y) and top (x–z):
/// each source's `digits` (those it has) as a polyline with a point per joint, labelled by
/// `label(joint index, source name, digit)` (empty: no label).
fn pinch_views(
    g: &PinchGesture,
    sources: &[PinchSource],
    digits: &[Digit],
    label: &dyn Fn(usize, &str, Digit) -> String,
) -> Vec<Scene> {
    let views: [(&str, usize, &str); 2] =
        [("side view (x-y)", 1, "y, dorsal (mm)"), ("top view (x-z)", 2, "z, radial (mm)")];
    views
        .iter()
        .map(|&(title, axis, y_label)| {
            let mut sc = Scene::new(title);
            for &(name, color, style, width, get) in sources {
                for &digit in digits {
                    let Some(pts) = get(g).digits_mm.get(&digit) else { continue };
                    let xy: Vec<(f64, f64)> = pts.iter().map(|q| (q[0], q[axis])).collect();
                    sc.polyline(&xy, color, width, style == LineStyle::Dashed);
                    for (i, q) in xy.iter().enumerate() {
                        sc.point(*q, label(i, name, digit), color, 4);
                    }
                }
            }
            sc.x_label = "x, distal (mm)".into();
            sc.y_label = y_label.into();
            sc
        })
        .collect()
}

/// [Fig. 10b] The middle finger in the recorded pinch: the paper's second panel pinches
/// the middle finger, which the twin does not record, so this draws thumb and middle
/// finger of the same instant as Fig. 10a, in the same two views — uncalibrated red
/// dashed, calibrated green solid, the mocap thumb black (the middle finger has no
/// markers). `None` when the summary has no recorded pinch or no middle finger.
pub fn pinch_middle(s: &Summary) -> Option<SceneRow> {
    let g = s.pinch_gesture.as_ref()?;
    let sources: [PinchSource; 3] = [
        ("mocap (thumb only)", MOCAP, LineStyle::Solid, 5, |g| &g.mocap),
        ("uncalibrated", PINCH_UNCALIBRATED, LineStyle::Dashed, 3, |g| &g.uncalibrated),
        ("calibrated (optimal weights)", PINCH_CALIBRATED, LineStyle::Solid, 3, |g| &g.calibrated),
    ];
    if sources.iter().skip(1).any(|s| !(s.4)(g).digits_mm.contains_key(&Digit::Middle)) {
        return None;
    }
    let label = |i: usize, name: &str, digit: Digit| match (i, name, digit) {
        (3, n, Digit::Middle) if n.starts_with("calibrated") => "middle tip".to_string(),
        (3, n, Digit::Thumb) if n.starts_with("mocap") => "thumb tip".to_string(),
        _ => String::new(),
    };
    let scenes = pinch_views(g, &sources, &[Digit::Thumb, Digit::Middle], &label);
    let legend = sources
        .iter()
        .map(|&(name, color, style, width, _)| LegendEntry { label: name.into(), color, style, width })
        .collect();
    Some(SceneRow {
        title: format!(
            "Middle finger in the pinch, subject {} at {:.2} s, digital twin (synthetic)",
            g.subject, g.time_s
        ),
        scenes,
        legend,
        notes: vec![
            "Hand frame H as in Fig. 10a; the twin records no thumb-middle pinch and no middle-finger markers.".into(),
        ],
        size: (1600, 820),
    })
}

/// The older Fig. 10 for summaries without a recorded pinch: index and thumb each at the
/// frame of greatest flexion of its own task, projected on H's XY plane.
pub fn pinch_from_tasks(s: &Summary) -> SceneRow {
    let p = &s.pinch;
    let mut sc = Scene::new("side view (x-y), digits from different trials");
    let digits: [(Digit, &PinchDigit); 2] = [(Digit::Index, &p.index), (Digit::Thumb, &p.thumb)];
    type Pick = fn(&PinchDigit) -> &[[f64; 2]; 4];
    let sources: [(&str, RGBColor, Pick); 3] = [
        ("mocap", MOCAP, |d| &d.mocap_mm),
        ("uncalibrated", PINCH_UNCALIBRATED, |d| &d.uncalibrated_mm),
        ("calibrated (optimal weights)", PINCH_CALIBRATED, |d| &d.calibrated_mm),
    ];
    let mut legend = Vec::new();
    for (name, color, get) in sources {
        for (digit, d) in digits {
            let pts: Vec<(f64, f64)> = get(d).iter().map(|q| (q[0], q[1])).collect();
            sc.polyline(&pts, color, if name == "mocap" { 5 } else { 3 }, false);
            for (i, q) in pts.iter().enumerate() {
                let label = if name == "mocap" && i == 3 { format!("{digit} tip") } else { String::new() };
                sc.point(*q, label, color, 4);
            }
        }
        legend.push(LegendEntry { label: name.into(), color, style: LineStyle::Solid, width: 4 });
    }
    sc.x_label = "x, distal (mm)".into();
    sc.y_label = "y, dorsal (mm)".into();
    SceneRow {
        title: format!("Virtual hand in a pinch, subject {}", p.subject),
        scenes: vec![sc],
        legend,
        notes: vec![],
        size: Scene::SIZE,
    }
}

/// [Fig. 2] The linkage of `digit` of the device at `pose_deg` with its nominal links.
pub fn linkage(
    device: &crate::device::Device,
    digit: Digit,
    pose_deg: &[f64],
) -> std::result::Result<Scene, crate::stages::draw::DrawError> {
    let model = device.digit(digit)?;
    let d = crate::stages::draw::solve(
        model,
        &model.nominal_links,
        &model.nominal_segments,
        &crate::stages::draw::PoseInput::JointsDeg(pose_deg.to_vec()),
    )?;
    let joints: Vec<String> =
        model.joints.iter().zip(d.theta).map(|(j, t)| format!("{} {:.0}°", j.to_uppercase(), t.to_degrees())).collect();
    let title = format!("{} linkage, nominal {} ({})", capital(digit.as_str()), device.name, joints.join(", "));
    Ok(crate::stages::draw::scene(model, &d, &title))
}

/// Beyond the paper: best score so far (mean joint MAE, deg) against the number of
/// weight draws, a line per subject, a panel per digit.
pub fn convergence(s: &Summary) -> Figure {
    let panels = [Digit::Thumb, Digit::Index]
        .iter()
        .map(|&digit| {
            let mut p = Panel::new(
                format!("{} weight search", capital(digit.as_str())),
                "Weight draws (-)",
                "Best score so far: mean joint MAE (deg)",
            );
            for (i, x) in s.subjects.iter().enumerate() {
                let c = x.best_score_by_draw.get(digit);
                p = p.with(Series::line(x.id.clone(), indexed(&c.0), palette(i % 7)).width(2));
            }
            p
        })
        .collect();
    Figure::new(format!("Weight-search convergence ({} draws per subject and digit)", s.settings.draws), panels, 2)
}

/// Beyond the paper: cohort MAE change (%) with even, in-sample optimal and
/// leave-one-subject-out weights, per joint and tip.
pub fn loso_vs_insample(s: &Summary) -> BarChart {
    let mut c = BarChart::new(
        "Cohort MAE change: in-sample vs leave-one-subject-out weights",
        "MAE change vs uncalibrated (%)",
        Metric::ALL.iter().map(|m| m.label()).collect(),
        Method::CALIBRATED
            .iter()
            .map(|&m| BarGroup {
                label: m.label().into(),
                values: Metric::ALL
                    .iter()
                    .map(|&k| s.cohort.pct_change.get(m).map_or(f64::NAN, |p| p.get(k)))
                    .collect(),
                errors: None,
                color: method_color(m),
            })
            .collect(),
    );
    c.size = (1200, 600);
    c.legend_at = Corner::LowerRight;
    c
}

/// Write every figure under `dir` (`dir/STEM.svg`, `dir/STEM.png`). The device for the
/// linkage drawing is `settings.device` of the summary ([`device_file`]); errors name the
/// file.
/// The summary's `settings.device`, which is relative to the pipeline file's folder
/// (docs/formats.md §7): as given when it is a file from the working folder, else below
/// `pipelines/` (the repository's pipelines, as `--published` defaults to
/// `pipelines/paper-published.toml`), else as given (then not found: the drawings are
/// omitted with a note).
pub fn device_file(device: &str) -> PathBuf {
    let given = PathBuf::from(device);
    let beside = Path::new("pipelines").join(device);
    if !given.is_file() && beside.is_file() {
        beside
    } else {
        given
    }
}

pub fn write_all(
    s: &Summary,
    summary_path: &Path,
    sens: Option<&Sensitivity>,
    dir: &Path,
    notes: &mut Vec<String>,
) -> Result<Vec<FigureEntry>> {
    use crate::plot::{save, save_bars, save_figure};
    let mut out = Vec::new();
    // Eight figures always, the two linkage drawings with the device, Fig. 4 with the
    // sensitivity analysis, Fig. 10b with a recorded pinch (a progress bar on a terminal only).
    let device_path = device_file(&s.settings.device);
    let total =
        8 + 2 * u64::from(device_path.is_file()) + u64::from(sens.is_some()) + u64::from(s.pinch_gesture.is_some());
    let bar = crate::progress::bar(total, "report", "figures");
    let mut push = |kind: FigureKind, paper: &str, caption: String, files: Vec<PathBuf>| {
        bar.inc(1);
        out.push(entry(kind, paper, caption, files));
    };
    let stem = |kind: FigureKind| dir.join(kind.stem());

    let device = if device_path.is_file() {
        Some(crate::device::Device::load(&device_path)?)
    } else {
        notes.push(format!(
            "The device file {} named in the summary is not found from this folder: the linkage drawings (Fig. 2) are omitted.",
            device_path.display()
        ));
        None
    };
    if let Some(device) = &device {
        for e in linkage_figures(s, summary_path, device, dir)? {
            push(e.kind, &e.paper_figure, e.caption, e.files);
        }
    }
    if let Some(sens) = sens {
        push(
            FigureKind::Sensitivity,
            "Fig. 4",
            format!(
                "Fingertip deviation (mean and max over an MCP 0–{:.0}°, PIP 0–{:.0}° motion, mm) when one virtual link of the {} model is perturbed by the given percentage of its nominal length (in each panel title); all panels share one y-scale, so the panels compare directly.",
                sens.settings.mcp_end_deg, sens.settings.pip_end_deg, sens.digit
            ),
            save_figure(&sensitivity(sens), &stem(FigureKind::Sensitivity))?,
        );
    }
    push(
        FigureKind::Weights,
        "Fig. 6",
        "Each subject's optimal weights (the best of the random draws), one point per subject and cost term (θ = joint angle, δ = redundant sensor; flat = phase φ1, flat hand; MCP = phase φ2, MCP flexion), thumb w1…w8 and index w1…w6; the black bar is their mean, the weights used for validation.".into(),
        save_figure(&weights(s), &stem(FigureKind::Weights))?,
    );
    push(
        FigureKind::MaeAverage,
        "Fig. 7",
        "Hand-tracking error averaged over subjects and tasks: joint angle MAE (left, deg) and fingertip position MAE (right, mm) per method; whiskers ± one standard deviation across subjects.".into(),
        save(&mae_average(s), &stem(FigureKind::MaeAverage))?,
    );
    push(
        FigureKind::MaeSubjects,
        "Fig. 8",
        "Per-subject MAE of each evaluated joint (deg) and fingertip (mm): uncalibrated, even weights, optimal weights and Adaptive (optimal weights with v1 followed online)."
            .into(),
        save(&mae_subjects(s), &stem(FigureKind::MaeSubjects))?,
    );
    push(
        FigureKind::Trajectories,
        "Fig. 9",
        format!(
            "Subject {}: motion-capture joint angles (black) against the uncalibrated, even-weight, optimal-weight and adaptive estimates, one repetition per task. Lines break where frames were dropped (mocap gaps); dots mark frames whose linkage did not close, where the model clamps the estimate.",
            s.trajectories.subject
        ),
        save_figure(&trajectories(s), &stem(FigureKind::Trajectories))?,
    );
    for e in pinch_figures(s, dir)? {
        push(e.kind, &e.paper_figure, e.caption, e.files);
    }
    push(
        FigureKind::Convergence,
        "",
        {
            let late = late_drops(s);
            format!("Beyond the paper: the weight search's best score (mean joint MAE over the evaluated joints, deg) after each draw, per subject. The curves are not flat at the end: {late}, so more draws could still lower some subjects' scores.")
        },
        save_figure(&convergence(s), &stem(FigureKind::Convergence))?,
    );
    push(
        FigureKind::LosoVsInsample,
        "",
        "Beyond the paper: cohort MAE change relative to uncalibrated with even weights, the in-sample mean optimal weights, leave-one-subject-out weights (each subject validated with the mean of the other subjects' optima) and Adaptive (the optimal weights with v1 followed online).".into(),
        save_bars(&loso_vs_insample(s), &stem(FigureKind::LosoVsInsample))?,
    );
    bar.finish_and_clear();
    Ok(out)
}

/// Fig. 2: the linkage of each drawn digit at the summary's pose with the device's nominal links.
fn linkage_figures(
    s: &Summary,
    summary_path: &Path,
    device: &crate::device::Device,
    dir: &Path,
) -> Result<Vec<FigureEntry>> {
    use crate::plot::save_scene;
    let mut out = Vec::new();
    let poses =
        [(Digit::Index, &s.settings.linkage_pose_deg.index), (Digit::Thumb, &s.settings.linkage_pose_deg.thumb)];
    for (digit, pose) in poses {
        let scene = linkage(device, digit, pose)
            .map_err(|m| Error::bad_input(summary_path, format!("settings.linkage_pose_deg.{digit}: {m}")))?;
        let kind = FigureKind::Linkage(digit);
        let files = save_scene(&scene, &dir.join(kind.stem()))?;
        out.push(entry(
            kind,
            "Fig. 2",
            format!(
                "Kinematic model of the {digit}: exoskeleton links (solid blue), virtual links (dashed), finger segments (black), at {pose:?}° with the nominal links of {}.",
                device.name
            ),
            files,
        ));
    }
    Ok(out)
}

/// Fig. 10 (a: the pinch in the hand frame) and, with a recorded pinch, Fig. 10b (the
/// middle finger).
fn pinch_figures(s: &Summary, dir: &Path) -> Result<Vec<FigureEntry>> {
    use crate::plot::save;
    let mut out = Vec::new();
    out.push(entry(
        FigureKind::Pinch,
        if s.pinch_gesture.is_some() { "Fig. 10a" } else { "Fig. 10" },
        match &s.pinch_gesture {
            Some(g) => format!(
                "Digital twin (synthetic): the recorded pinch of subject {} (trial '{}', {:.2} s), every digit in the hand frame H (mm), side and top views: mocap (black), uncalibrated (red, dashed), calibrated with optimal weights (green); thumb-index tip distance mocap {}, uncalibrated {}, calibrated {}. The pinch is not scored. Instant and sources: {}.",
                g.subject,
                g.trial,
                g.time_s,
                mm(g.mocap.tip_distance_mm),
                mm(g.uncalibrated.tip_distance_mm),
                mm(g.calibrated.tip_distance_mm),
                g.note
            ),
            None => format!(
                "Index and thumb of subject {} in the hand frame's XY plane (mm): mocap (black), uncalibrated (red), calibrated with optimal weights (green). {}",
                s.pinch.subject, s.pinch.note
            ),
        },
        save(&pinch(s), &dir.join(FigureKind::Pinch.stem()))?,
    ));
    if let (Some(row), Some(g)) = (pinch_middle(s), &s.pinch_gesture) {
        out.push(entry(
            FigureKind::PinchMiddle,
            "Fig. 10b",
            format!(
                "Digital twin (synthetic): the middle finger and the thumb of subject {} at the instant of Fig. 10a (mm), side and top views: uncalibrated (red, dashed), calibrated with the index's optimal weights (green), the mocap thumb (black). The paper's Fig. 10b pinches the middle finger; the twin records no such gesture and has no middle-finger markers, so this panel shows estimates only.",
                g.subject
            ),
            save(&row, &dir.join(FigureKind::PinchMiddle.stem()))?,
        ));
    }
    Ok(out)
}

/// One figure's entry, its reading filled in later.
fn entry(kind: FigureKind, paper: &str, caption: String, files: Vec<PathBuf>) -> FigureEntry {
    FigureEntry { kind, caption, paper_figure: paper.into(), files, reading: String::new() }
}

/// Where the weight searches still improved in their last fifth: "the best score still
/// fell after draw N in K of M subject–digit searches (latest at draw L)", from the
/// summary's best-score curves; "no search improved in its last fifth" otherwise.
pub fn late_drops(s: &Summary) -> String {
    let curves: Vec<&Vec<f64>> =
        s.subjects.iter().flat_map(|x| [&x.best_score_by_draw.thumb.0, &x.best_score_by_draw.index.0]).collect();
    let n = curves.iter().map(|c| c.len()).max().unwrap_or(0);
    let from = n - n / 5;
    let last_drop = |c: &Vec<f64>| (1..c.len()).rev().find(|&k| c[k] < c[k - 1]).map(|k| k + 1);
    let late: Vec<usize> = curves.iter().filter_map(|c| last_drop(c)).filter(|&k| k > from).collect();
    match late.iter().max() {
        None => format!("no search improved after draw {from}"),
        Some(latest) => format!(
            "the best score still fell after draw {from} in {} of {} subject–digit searches (the latest drop at draw {latest})",
            late.len(),
            curves.len()
        ),
    }
}
