//! The report's figures (docs/formats.md §6, paper figure numbers in brackets), each built from
//! the summary (and `sensitivity.json`) as a [`crate::plot`] value by a pure function,
//! then written as SVG + PNG under `reports/figures/` by [`write_all`]:
//!
//! - `fig2_linkage_index`, `fig2_linkage_thumb`: the linkage at a pose [Fig. 2];
//! - `fig4_sensitivity`: six panels of fingertip deviation vs link perturbation [Fig. 4];
//! - `fig6_weights`: per-subject optimal weights and their mean (dashed black) [Fig. 6];
//! - `fig7_mae_average`: cohort-mean joint (deg) and fingertip (mm) MAE per method [Fig. 7];
//! - `fig8_mae_subjects`: per-subject MAE, one chart per joint and tip [Fig. 8];
//! - `fig9_trajectories`: one subject's trajectories, mocap vs the three models [Fig. 9];
//! - `fig10_pinch`: the virtual hand in a pinch, mocap / uncalibrated / calibrated [Fig. 10];
//! - beyond the paper: `convergence` (best weight-search score vs draws) and
//!   `loso_vs_insample` (cohort MAE change, Even / Opt. / LOSO).

use crate::error::{Error, Result};
use crate::plot::{
    palette, BarChart, BarGroup, Corner, DrawResult, Figure, LegendEntry, LineStyle, Panel, RGBColor, Render, Scene,
    Series,
};
use crate::sensitivity::Sensitivity;
use crate::study::summary::{Method, Metric, PinchDigit, Summary};
use plotters::coord::Shift;
use plotters::prelude::{DrawingArea, DrawingBackend};
use std::path::{Path, PathBuf};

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

/// One written figure: file stem (under `figures/`), caption, the paper figure it
/// reproduces (empty when beyond the paper), the files written.
#[derive(Clone, Debug)]
pub struct FigureEntry {
    pub stem: String,
    pub caption: String,
    pub paper_figure: String,
    pub files: Vec<PathBuf>,
}

/// [Fig. 4] The sensitivity figure of [`crate::sensitivity::figure`].
pub fn sensitivity(s: &Sensitivity) -> Figure {
    crate::sensitivity::figure(s)
}

/// [Fig. 6] Optimal weights per subject (x = weight index, y = weight), mean dashed black.
pub fn weights(s: &Summary) -> Figure {
    let panels = s
        .weights
        .iter()
        .into_iter()
        .map(|(digit, w)| {
            let k = w.mean.len();
            let mut p = Panel::new(
                format!("{} weights ({} subjects)", capital(digit), w.per_subject.len()),
                "Weight index k (w_k)",
                "Weight w_k (-)",
            );
            for (i, (row, subj)) in w.per_subject.iter().zip(&s.subjects).enumerate() {
                p = p
                    .with(Series::line(subj.id.clone(), indexed(row), palette(i % 7)).style(LineStyle::LineAndMarkers));
            }
            p = p.with(Series::line("mean", indexed(&w.mean), MOCAP).dashed().width(4));
            p.x_range = Some((0.5, k as f64 + 0.5));
            p
        })
        .collect();
    Figure::new("Subject-specific optimal weights and their mean", panels, 2)
}

fn indexed(v: &[f64]) -> Vec<(f64, f64)> {
    v.iter().enumerate().map(|(i, &y)| ((i + 1) as f64, y)).collect()
}

fn capital(s: &str) -> String {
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

/// [Fig. 9] One subject's trajectories: a panel per task and evaluated joint, mocap
/// (black) against the uncalibrated, even- and optimal-weight estimates.
pub fn trajectories(s: &Summary) -> Figure {
    let mut panels = Vec::new();
    for t in &s.trajectories.tasks {
        for j in &t.joints {
            let pts = |v: &[f64]| t.time_s.iter().zip(v).map(|(&x, &y)| (x, y)).collect::<Vec<_>>();
            let digit = t.task.digit();
            let mut p = Panel::new(
                format!("{} {}, trial {}", capital(digit), j.joint.to_uppercase(), t.trial),
                "Time (s)",
                format!("{} angle (deg)", j.joint.to_uppercase()),
            )
            .with(Series::line("mocap", pts(&j.mocap_deg), MOCAP).width(3))
            .with(
                Series::line(
                    Method::Uncalibrated.label(),
                    pts(&j.uncalibrated_deg),
                    method_color(Method::Uncalibrated),
                )
                .dashed(),
            )
            .with(Series::line(Method::Even.label(), pts(&j.even_deg), method_color(Method::Even)).dotted().width(3))
            .with(Series::line(Method::Optimal.label(), pts(&j.optimal_deg), method_color(Method::Optimal)).width(2));
            p.legend_at = Corner::UpperLeft;
            panels.push(p);
        }
    }
    Figure::new(format!("Tracking of subject {}: mocap vs estimates", s.trajectories.subject), panels, 2)
}

/// [Fig. 10] The virtual hand in a pinch, in the hand frame's XY plane: mocap black,
/// uncalibrated red, calibrated green; index and thumb chains from base to tip.
pub fn pinch(s: &Summary) -> Scene {
    let p = &s.pinch;
    let mut sc = Scene::new(format!("Virtual hand in a pinch, subject {}", p.subject));
    let digits: [(&str, &PinchDigit); 2] = [("index", &p.index), ("thumb", &p.thumb)];
    type Pick = fn(&PinchDigit) -> &[[f64; 2]; 4];
    let sources: [(&str, RGBColor, Pick); 3] = [
        ("mocap", MOCAP, |d| &d.mocap_mm),
        ("uncalibrated", PINCH_UNCALIBRATED, |d| &d.uncalibrated_mm),
        ("calibrated (optimal weights)", PINCH_CALIBRATED, |d| &d.calibrated_mm),
    ];
    for (name, color, get) in sources {
        for (digit, d) in digits {
            let pts: Vec<(f64, f64)> = get(d).iter().map(|q| (q[0], q[1])).collect();
            sc.polyline(&pts, color, if name == "mocap" { 5 } else { 3 }, false);
            for (i, q) in pts.iter().enumerate() {
                let label = if name == "mocap" && i == 3 { format!("{digit} tip") } else { String::new() };
                sc.point(*q, label, color, 4);
            }
        }
        sc.legend.push(LegendEntry { label: name.into(), color, style: LineStyle::Solid, width: 4 });
    }
    sc.x_label = "x, distal (mm)".into();
    sc.y_label = "y, dorsal (mm)".into();
    sc.legend_at = Corner::LowerLeft;
    sc
}

/// [Fig. 2] The linkage of `digit` of the device at `pose_deg` with its nominal links.
pub fn linkage(device: &crate::device::Device, digit: &str, pose_deg: &[f64]) -> std::result::Result<Scene, String> {
    let model = device.digit(digit)?;
    let d = crate::draw::solve(
        model,
        &model.nominal_links,
        &model.nominal_segments,
        &crate::draw::PoseInput::JointsDeg(pose_deg.to_vec()),
    )?;
    let joints: Vec<String> =
        model.joints.iter().zip(d.theta).map(|(j, t)| format!("{} {:.0}°", j.to_uppercase(), t.to_degrees())).collect();
    let title = format!("{} linkage, nominal {} ({})", capital(digit), device.name, joints.join(", "));
    Ok(crate::draw::scene(model, &d, &title))
}

/// Beyond the paper: best score so far (mean joint MAE, deg) against the number of
/// weight draws, a line per subject, a panel per digit.
pub fn convergence(s: &Summary) -> Figure {
    let panels = ["thumb", "index"]
        .iter()
        .map(|&digit| {
            let mut p = Panel::new(
                format!("{} weight search", capital(digit)),
                "Weight draws (-)",
                "Best score so far: mean joint MAE (deg)",
            );
            for (i, x) in s.subjects.iter().enumerate() {
                let c = if digit == "thumb" { &x.best_score_by_draw.thumb } else { &x.best_score_by_draw.index };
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
/// linkage drawing is `settings.device` of the summary, resolved against the working
/// folder; errors name the file.
pub fn write_all(
    s: &Summary,
    summary_path: &Path,
    sens: Option<&Sensitivity>,
    dir: &Path,
    notes: &mut Vec<String>,
) -> Result<Vec<FigureEntry>> {
    use crate::plot::{save, save_bars, save_figure, save_scene};
    let mut out = Vec::new();
    let mut push = |stem: &str, paper: &str, caption: String, files: Vec<PathBuf>| {
        out.push(FigureEntry { stem: stem.into(), caption, paper_figure: paper.into(), files });
    };
    let stem = |name: &str| dir.join(name);

    let device_path = PathBuf::from(&s.settings.device);
    let device = if device_path.is_file() {
        Some(crate::device::Device::load(&device_path)?)
    } else {
        notes.push(format!(
            "The device file {} named in the summary is not found from this folder: the linkage drawings (Fig. 2) are omitted.",
            device_path.display()
        ));
        None
    };
    let poses = [("index", &s.settings.linkage_pose_deg.index), ("thumb", &s.settings.linkage_pose_deg.thumb)];
    for (digit, pose) in poses.into_iter().filter(|_| device.is_some()) {
        let device = device.as_ref().expect("filtered on is_some");
        let scene = linkage(&device, digit, pose)
            .map_err(|m| Error::bad_input(summary_path, format!("settings.linkage_pose_deg.{digit}: {m}")))?;
        let name = format!("fig2_linkage_{digit}");
        let files = save_scene(&scene, &stem(&name))?;
        push(
            &name,
            "Fig. 2",
            format!(
                "Kinematic model of the {digit}: exoskeleton links (solid blue), virtual links (dashed), finger segments (black), at {pose:?}° with the nominal links of {}.",
                device.name
            ),
            files,
        );
    }
    if let Some(sens) = sens {
        push(
            "fig4_sensitivity",
            "Fig. 4",
            format!(
                "Fingertip deviation (mean and max over an MCP 0–{:.0}°, PIP 0–{:.0}° motion, mm) when one virtual link of the {} model is perturbed by the given percentage.",
                sens.settings.mcp_end_deg, sens.settings.pip_end_deg, sens.digit
            ),
            save_figure(&sensitivity(sens), &stem("fig4_sensitivity"))?,
        );
    }
    push(
        "fig6_weights",
        "Fig. 6",
        "Each subject's optimal weights (the best of the random draws) for thumb (w1…w8) and index (w1…w6); the dashed black line is their mean, the weights used for validation.".into(),
        save_figure(&weights(s), &stem("fig6_weights"))?,
    );
    push(
        "fig7_mae_average",
        "Fig. 7",
        "Hand-tracking error averaged over subjects and tasks: joint angle MAE (left, deg) and fingertip position MAE (right, mm) per method; whiskers ± one standard deviation across subjects.".into(),
        save(&mae_average(s), &stem("fig7_mae_average"))?,
    );
    push(
        "fig8_mae_subjects",
        "Fig. 8",
        "Per-subject MAE of each evaluated joint (deg) and fingertip (mm), uncalibrated vs even vs optimal weights."
            .into(),
        save(&mae_subjects(s), &stem("fig8_mae_subjects"))?,
    );
    push(
        "fig9_trajectories",
        "Fig. 9",
        format!(
            "Subject {}: motion-capture joint angles (black) against the uncalibrated, even-weight and optimal-weight estimates, one repetition per task.",
            s.trajectories.subject
        ),
        save_figure(&trajectories(s), &stem("fig9_trajectories"))?,
    );
    push(
        "fig10_pinch",
        "Fig. 10",
        format!(
            "Index and thumb of subject {} in the hand frame's XY plane (mm): mocap (black), uncalibrated (red), calibrated with optimal weights (green). {}",
            s.pinch.subject, s.pinch.note
        ),
        save_scene(&pinch(s), &stem("fig10_pinch"))?,
    );
    push(
        "convergence",
        "",
        "Beyond the paper: the weight search's best score (mean joint MAE over the evaluated joints, deg) after each draw, per subject; a flat tail means more draws would change little.".into(),
        save_figure(&convergence(s), &stem("convergence"))?,
    );
    push(
        "loso_vs_insample",
        "",
        "Beyond the paper: cohort MAE change relative to uncalibrated with even weights, the in-sample mean optimal weights, and leave-one-subject-out weights (each subject validated with the mean of the other subjects' optima).".into(),
        save_bars(&loso_vs_insample(s), &stem("loso_vs_insample"))?,
    );
    Ok(out)
}
