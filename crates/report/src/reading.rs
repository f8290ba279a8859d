//! The reading under each figure and table of the report: a paragraph rendered from the
//! table's or figure's [finding](super::finding) — which way, how large, resolved or a tie
//! under the study's one rule ([`crate::study::statistics::resolved`]: the 95 % interval
//! excludes 0 **and** Wilcoxon p < 0.05) — and, for a figure of the paper, how ours differs
//! from the paper's and the most likely reason (the twin's geometry, the protocol, the
//! solver), in words a reviewer can check against `docs/` (protocol.md §4) and the other
//! reports.
//!
//! Every number in a reading is a field of its finding, computed from the summary, the
//! sensitivity analysis, the extended protocol's results or the paper's published file
//! (`pipelines/paper-published.toml`, including what its text says its figures show);
//! mechanisms are words, never numbers. A [`Reading`] names which reading it is.

use super::figures::{capital, FigureKind};
use super::finding::*;
use super::published::Published;
use super::tables::fmt_num;
use crate::stages::sensitivity::Sensitivity;
use crate::study::metrics::Metric;
use crate::study::protocol_design::ProtocolResults;
use crate::study::statistics::{Comparison, ComparisonKind};
use crate::study::summary::Summary;
use serde::{Deserialize, Serialize};

/// `v` with `d` decimals and a typographic minus (`−0.34`); "n/a" for NaN.
pub fn signed(v: f64, d: usize) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let s = fmt_num(v, d);
    match s.strip_prefix('-') {
        Some(rest) => format!("−{rest}"),
        None => s,
    }
}

/// A count in words up to twelve ("seven"), in digits above.
pub fn count_word(n: usize) -> String {
    const WORDS: [&str; 13] =
        ["zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve"];
    WORDS.get(n).map_or_else(|| n.to_string(), |w| w.to_string())
}

/// The unit after a number: `°` for joints, ` mm` for tips.
fn unit(m: Metric) -> &'static str {
    if m.is_tip() {
        " mm"
    } else {
        "°"
    }
}

/// The reader's names of the two sides of a comparison (`opt-even` → Opt., Even).
fn sides(comparison: ComparisonKind) -> (&'static str, &'static str) {
    let (a, b) = comparison.sides();
    (a.label(), b.label())
}

/// A list in words: "a", "a and b", "a, b and c".
fn and_list(items: &[String]) -> String {
    match items {
        [] => "none".into(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The quantities' labels in words.
fn labels(ms: &[Metric]) -> String {
    and_list(&ms.iter().map(|m| m.label()).collect::<Vec<_>>())
}

/// Every reading of the report, each with its finding. [`Reading::render`] writes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Reading {
    /// [Fig. 2] A drawing, not a result: the paper figure it stands beside.
    Linkage {
        paper_figure: String,
    },
    Table2(Table2),
    Table2VsPaper(Table2VsPaper),
    AvgCi(AvgCi),
    Statistics(Statistics),
    FramesNotClosed(FramesNotClosed),
    Baselines(Baselines),
    MaeMotion(MaeMotion),
    Loso(Loso),
    CohortMae(CohortMae),
    Identifiability(Identifiability),
    Sync(Sync),
    AdaptiveMae(KindFinding),
    AdaptiveGuard(AdaptiveGuard),
    AdaptiveObservability(AdaptiveObservability),
    PaperClaims(PaperClaims),
    Cohorts(Cohorts),
    ErrorBudget(ErrorBudget),
    NoSlippage(NoSlippage),
    Protocol(Protocol),
    Fig4(Fig4),
    Fig6(Fig6),
    Fig7(Fig7),
    Fig8(Fig8),
    Fig9(Fig9),
    Fig10(Fig10),
    Fig10b(Fig10b),
    Convergence(Convergence),
}

impl Reading {
    /// The paragraph.
    pub fn render(&self) -> String {
        match self {
            Reading::Linkage { paper_figure } => format!("A drawing of the model at one pose with the device file's nominal links, not a result; the paper's {paper_figure} is the same schematic for the Maestro, whose link values it does not publish."),
            Reading::Table2(f) => table2(f),
            Reading::Table2VsPaper(f) => table2_vs_paper(f),
            Reading::AvgCi(f) => avg_ci(f),
            Reading::Statistics(f) => statistics(f),
            Reading::FramesNotClosed(f) => frames_not_closed(f),
            Reading::Baselines(f) => baselines(f),
            Reading::MaeMotion(f) => mae_motion(f),
            Reading::Loso(f) => loso(f),
            Reading::CohortMae(f) => cohort_mae(f),
            Reading::Identifiability(f) => identifiability(f),
            Reading::Sync(f) => sync(f),
            Reading::AdaptiveMae(f) => comparison_kind(f),
            Reading::AdaptiveGuard(f) => adaptive_guard(f),
            Reading::AdaptiveObservability(f) => adaptive_observability(f),
            Reading::PaperClaims(f) => paper_claims(f),
            Reading::Cohorts(f) => cohorts(f),
            Reading::ErrorBudget(f) => error_budget(f),
            Reading::NoSlippage(f) => no_slippage(f),
            Reading::Protocol(f) => protocol(f),
            Reading::Fig4(f) => fig4(f),
            Reading::Fig6(f) => fig6(f),
            Reading::Fig7(f) => fig7(f),
            Reading::Fig8(f) => fig8(f),
            Reading::Fig9(f) => fig9(f),
            Reading::Fig10(f) => fig10(f),
            Reading::Fig10b(f) => fig10b(f),
            Reading::Convergence(f) => convergence(f),
        }
    }
}

/// The rendered reading, empty where there is none.
pub fn text(r: Option<Reading>) -> String {
    r.map_or_else(String::new, |r| r.render())
}

/// What a reading of a figure may draw on.
pub struct Sources<'a> {
    pub summary: &'a Summary,
    pub sensitivity: Option<&'a Sensitivity>,
    pub paper: Option<&'a Published>,
    pub protocol: Option<&'a ProtocolResults>,
    pub cohorts: Option<&'a crate::study::variants::CohortsFile>,
    pub budget: Option<&'a crate::study::variants::ErrorBudgetFile>,
}

/// The reading under the figure `kind` of [`super::figures`] drawn as `paper_figure`;
/// none where its caption already says what its numbers show or its inputs are missing.
pub fn figure(kind: FigureKind, paper_figure: &str, src: &Sources<'_>) -> Option<Reading> {
    let s = src.summary;
    Some(match kind {
        FigureKind::Linkage(_) => Reading::Linkage { paper_figure: paper_figure.to_string() },
        FigureKind::Sensitivity => Reading::Fig4(Fig4::of(src.sensitivity?, src.paper)),
        FigureKind::Weights => Reading::Fig6(Fig6::of(s, src.paper)),
        FigureKind::MaeAverage => Reading::Fig7(Fig7::of(s)),
        FigureKind::MaeSubjects => Reading::Fig8(Fig8::of(s)),
        FigureKind::Trajectories => Reading::Fig9(Fig9::of(s, src.protocol)),
        FigureKind::Pinch => Reading::Fig10(Fig10::of(s)),
        FigureKind::PinchMiddle => Reading::Fig10b(Fig10b::of(s)?),
        FigureKind::LosoVsInsample => Reading::Loso(Loso::of(s)),
        FigureKind::CohortsAvg => Reading::Cohorts(Cohorts::of(src.cohorts?, src.paper?, s)),
        FigureKind::ErrorBudget => Reading::ErrorBudget(ErrorBudget::of(src.budget?)?),
        FigureKind::Convergence => Reading::Convergence(Convergence::of(s)?),
    })
}

/// One paired comparison in words: "Opt. − Even thumb MCP −0.34° (95 % CI −0.54 to
/// −0.13, Wilcoxon p = 0.047): resolved, Opt. better" — or "…: a tie". The verdict follows
/// [`Comparison::resolved`], the direction the sign of the mean difference (a − b < 0:
/// a has the smaller MAE).
pub fn comparison(c: &Comparison) -> String {
    let (a, b) = sides(c.comparison);
    let (label, u) = (c.metric.label(), unit(c.metric));
    let numbers = format!(
        "{a} − {b} {label} {}{u} (95 % CI {} to {}, Wilcoxon p = {})",
        signed(c.mean_diff, 2),
        signed(c.ci95[0], 2),
        signed(c.ci95[1], 2),
        fmt_num(c.wilcoxon_p, 3)
    );
    if c.resolved() {
        let better = if c.mean_diff < 0.0 { a } else { b };
        format!("{numbers}: resolved, {better} better")
    } else {
        format!("{numbers}: a tie")
    }
}

/// A comparison kind over the quantities: "Opt. vs Even: resolved on 1 of 6
/// quantities — … ; a tie on the rest, the closest: …".
pub fn comparison_kind(f: &KindFinding) -> String {
    let (a, b) = sides(f.kind);
    let mut out = if f.resolved_count == 0 {
        format!("{a} vs {b}: a tie on all {} quantities", f.quantities)
    } else {
        format!(
            "{a} vs {b}: resolved on {} of {} quantities — {}",
            f.resolved_count,
            f.quantities,
            f.resolved.iter().map(comparison).collect::<Vec<_>>().join("; ")
        )
    };
    if let Some(c) = &f.closest_tie {
        let lead = if f.resolved_count == 0 { "; the closest" } else { "; a tie on the rest, the closest" };
        out.push_str(&format!("{lead}: {}", comparison(c)));
    }
    out.push('.');
    out
}

/// [`comparison_kind`], empty without comparisons of the kind.
fn kind_text(f: &Option<KindFinding>) -> String {
    f.as_ref().map_or_else(String::new, comparison_kind)
}

/// Table II: which way the Avg row goes, how far, which of its intervals exclude 0, how
/// many per-subject entries are negative, and what the paired statistics say of Opt. vs Even.
fn table2(f: &Table2) -> String {
    let mut out = format!(
        "Twin cohort (synthetic subjects). With optimal weights the cohort-mean MAE falls for {} of {} quantities",
        f.falls, f.quantities
    );
    if !f.rises.is_empty() {
        out.push_str(&format!(" and rises for {}", labels(&f.rises)));
    }
    out.push_str(&format!(
        "; the largest reduction is {} ({} %), the smallest {} ({} %).",
        f.largest.0.label(),
        signed(f.largest.1, 1),
        f.smallest.0.label(),
        signed(f.smallest.1, 1)
    ));
    out.push_str(&format!(
        " The subject-bootstrap 95 % interval of the Opt. Avg cell excludes 0 for {} ({} of {})",
        labels(&f.ci_excludes_zero),
        f.ci_excludes_zero_count,
        f.quantities
    ));
    if !f.ci_contains_zero.is_empty() {
        out.push_str(&format!(" and contains it for {}: there the gain is not resolved", labels(&f.ci_contains_zero)));
    }
    out.push('.');
    out.push_str(&format!(
        " {} of {} per-subject Opt. entries are negative (red: worse than uncalibrated), as the paper's table has red entries. ",
        f.negative_entries, f.entries
    ));
    out.push_str(&kind_text(&f.opt_even));
    out
}

/// Table II beside the paper: where our Avg cells lie above or below the paper's, the
/// largest gap, and the reason the thumb IP differs most (the baseline, in words).
fn table2_vs_paper(f: &Table2VsPaper) -> String {
    let mut out = format!(
        "Avg row, Opt.: the twin's reduction is larger than the paper's for {} and smaller for {}",
        labels(&f.above),
        labels(&f.below)
    );
    if let Some(w) = &f.widest {
        out.push_str(&format!(
            "; the widest gap is {} (twin {} %, paper {} %).",
            w.0.label(),
            signed(w.1, 1),
            signed(w.2, 1)
        ));
    }
    out.push_str(&format!(
        " Most likely reason for the thumb: the twin's uncalibrated thumb IP is already close to the mocap (cohort-mean MAE {}°, baseline thumb L2 \"{}\"), so calibration has little to gain there, and the paper does not say which thumb L2 its uncalibrated model used (the baselines table shows how far that choice alone moves the thumb reductions). The twin is a synthetic stand-in: a gap to the paper says its subjects and errors differ from the paper's, not that either is wrong.",
        fmt_num(f.uncalibrated_thumb_ip_deg, 1),
        f.baseline_thumb_l2
    ));
    out
}

/// The Avg row with intervals: in how many cells the paper's value lies inside the twin's
/// interval, and which lie outside, per method.
fn avg_ci(f: &AvgCi) -> String {
    let parts: Vec<String> = f
        .methods
        .iter()
        .map(|m| {
            let outside: Vec<String> = m
                .outside
                .iter()
                .map(|o| {
                    format!(
                        "{} (paper {} %, twin {} to {} %)",
                        o.metric.label(),
                        signed(o.paper, 1),
                        signed(o.ci[0], 1),
                        signed(o.ci[1], 1)
                    )
                })
                .collect();
            let mut t = format!(
                "{}: the paper's value lies inside the twin's 95 % interval for {} of {} quantities",
                m.method.label(),
                m.inside,
                m.quantities
            );
            if !outside.is_empty() {
                t.push_str(&format!(", outside for {}", and_list(&outside)));
            }
            t
        })
        .collect();
    format!(
        "{}. Inside means the twin does not contradict the paper's cell; outside means the twin's cohort, a synthetic stand-in, gives a different value than the paper's humans, beyond what resampling these subjects explains.",
        parts.join("; ")
    )
}

/// The paired statistics: each comparison kind's verdicts.
fn statistics(f: &Statistics) -> String {
    let mut out: Vec<String> = f.kinds.iter().map(comparison_kind).collect();
    out.push(format!(
        "A tie is a result: the twin's {} subjects do not resolve a difference there, in either direction.",
        count_word(f.subjects)
    ));
    out.join(" ")
}

/// Frames that do not close: the totals per method and the subject with the most.
fn frames_not_closed(f: &FramesNotClosed) -> String {
    let parts: Vec<String> = f
        .methods
        .iter()
        .map(|m| match &m.not_closed {
            None => format!("{} none", m.method.label()),
            Some(n) => format!("{} {} (most: {}, {})", m.method.label(), n.total, n.subject, n.most),
        })
        .collect();
    format!(
        "Frames not closed over all subjects and both digits, of {} scored: {}. A frame that does not close is scored at its clamped estimate, so it counts against the method that produced it; where the uncalibrated model has many, part of its large MAE is the nominal links failing to close the subject's loop at all.",
        f.scored,
        parts.join("; ")
    )
}

/// In-sample vs leave-one-subject-out.
fn loso(f: &Loso) -> String {
    format!(
        "{} {} The in-sample Opt. weights include the subject's own optimum, so a resolved LOSO − Opt. difference measures how optimistic the in-sample figure is; LOSO − Even says whether averaged weights help a new wearer at all.",
        kind_text(&f.loso_opt),
        kind_text(&f.loso_even)
    )
}

/// Cohort-mean MAEs: the method with the lowest MAE per quantity.
fn cohort_mae(f: &CohortMae) -> String {
    let best: Vec<String> = f
        .lowest
        .iter()
        .map(|(k, m, v)| format!("{} {} ({}{})", k.label(), m.label(), fmt_num(*v, 2), unit(*k)))
        .collect();
    format!(
        "Lowest cohort-mean MAE per quantity: {}. Which of two close methods is lower is only a ranking of means; whether the difference is resolved is in the paired statistics.",
        best.join("; ")
    )
}

/// [Fig. 4] The twin's sensitivity ranking beside the paper's, and why it differs: a
/// percentage perturbation is a length proportional to the nominal link.
fn fig4(f: &Fig4) -> String {
    let ranking: Vec<String> = f
        .ranked
        .iter()
        .map(|r| {
            format!("{} {} mm (nominal |{}| = {} mm)", r.link, fmt_num(r.peak_mm, 1), r.link, fmt_num(r.nominal_mm, 0))
        })
        .collect();
    let mut out = format!(
        "Largest fingertip deviation over ±{} % per link, ranked: {}.",
        fmt_num(f.perturbation_pct, 0),
        ranking.join(", ")
    );
    if let Some(p) = &f.paper {
        let strongest: Vec<String> = p
            .our_ranks
            .iter()
            .map(|(l, r)| format!("{l} ranks {}", r.map_or("n/a".to_string(), |r| r.to_string())))
            .collect();
        let distal: Vec<String> = p.our_distal_mm.iter().map(|(l, v)| format!("{l} {} mm", fmt_num(*v, 1))).collect();
        out.push_str(&format!(
            " The paper finds {} strongest (up to {} mm at {} %) and the distal {} below {} mm; here {}, and the distal links give {}.",
            and_list(&p.strongest),
            fmt_num(p.strongest_up_to_mm, 0),
            fmt_num(p.perturbation_pct, 0),
            and_list(&p.distal),
            fmt_num(p.distal_below_mm, 0),
            and_list(&strongest),
            and_list(&distal)
        ));
    }
    let at: Vec<String> = f.not_closed_at_pct.iter().map(|p| format!("{} %", signed(*p, 0))).collect();
    out.push_str(&format!(
        " Most likely reason, the twin's geometry: a perturbation in percent is a length in proportion to the link's nominal value, so the device file's long links ({}) move the tip most and its short ones least; the rank correlation of deviation with nominal length is {} ({} = the ranking is the lengths'). The paper's device values are not published, so its links need not have the same proportions. {} of the analysis's samples did not close (at perturbations {}); they are counted in the panel titles.",
        f.longest.join(", "),
        signed(f.rho, 2),
        fmt_num(f.rho_same_order, 0),
        f.not_closed,
        and_list(&at)
    ));
    out
}

/// [Fig. 6] Whether the subjects' optima share a profile, the highest mean weights beside
/// the paper's, and the reason: the score barely depends on the weights.
fn fig6(f: &Fig6) -> String {
    let parts: Vec<String> = f
        .digits
        .iter()
        .map(|d| {
            let shape = match d.profile {
                Profile::Shared => "a shared profile",
                Profile::Inconsistent => "no consistent profile",
                Profile::None => "no shared profile at all",
            };
            let mut t = format!(
                "{}: the mean correlation between two subjects' weight profiles is {} ({shape}), the highest mean weights {}",
                d.digit,
                signed(d.agreement, 2),
                and_list(&d.highest)
            );
            if !d.paper_highest.is_empty() {
                t.push_str(&format!(" (paper {})", and_list(&d.paper_highest)));
            }
            t
        })
        .collect();
    format!(
        "{}. The paper reports broadly consistent contours; {}. Most likely reason, the search: each subject's optimum is the best of random draws on a score that barely depends on the weights (Opt. − Even is a tie on {} of {} quantities), so which draw wins is decided by small differences between draws rather than by the subject, and the mean of such optima is close to flat.",
        parts.join("; "),
        if f.any_shared { "the twin's optima share a profile only where the correlation says so" } else { "the twin's optima share none" },
        f.ties,
        f.comparisons
    )
}

/// [Fig. 7] The methods' order per quantity and whether Opt. vs Even is resolved, beside
/// the paper's "optimal consistently lowest".
fn fig7(f: &Fig7) -> String {
    format!(
        "Both calibrations lie below the uncalibrated model on {} of {} quantities. The Opt. bar is below the Even bar on {} of {}, but the difference is small against the whiskers: {} The paper reports the optimal weights consistently lowest; on the twin the weights matter far less than the calibration itself (see Fig. 6's reading for why).",
        f.both_below_uncalibrated,
        f.quantities,
        f.opt_below_even,
        f.quantities,
        kind_text(&f.opt_even)
    )
}

/// [Fig. 8] Per subject: in how many subjects Opt. beats Even, per quantity.
fn fig8(f: &Fig8) -> String {
    let counts =
        |v: &[(Metric, usize)]| v.iter().map(|(k, n)| format!("{} {n}", k.label())).collect::<Vec<_>>().join(", ");
    format!(
        "Subjects (of {}) in whom Opt. has a lower MAE than Even: {}. Subjects in whom Adaptive is lower than Opt.: {}. A count near half is what a tie looks like per subject; the subjects differ more from each other than the methods do within a subject.",
        f.subjects,
        counts(&f.opt_below_even),
        counts(&f.adaptive_below_opt)
    )
}

/// [Fig. 9] Per panel, the peaks of mocap and calibrated traces and which estimate follows
/// the mocap most closely; the PIP under-reach and its reason (the protocol never moves the PIP).
fn fig9(f: &Fig9) -> String {
    let panels: Vec<String> = f
        .panels
        .iter()
        .map(|p| {
            format!(
                "{} {} in {}: mocap peak {}°, Opt. peak {}°, closest {} (mean |error| {}°)",
                capital(p.digit.as_str()),
                p.joint.to_uppercase(),
                p.trial,
                signed(p.mocap_peak_deg, 0),
                signed(p.opt_peak_deg, 0),
                p.closest.label(),
                fmt_num(p.error_deg, 1)
            )
        })
        .collect();
    let mut out = format!("Subject {}, digital twin (synthetic): {}.", f.subject, panels.join("; "));
    if let Some(pip) = &f.pip {
        out.push_str(&format!(
            " The paper shows the optimal-weight trajectories closest to the motion capture. Here the calibrated index PIP peaks near {}° where the mocap reaches {}°: it under-reaches. Most likely reason, the protocol: neither calibration phase moves the PIP (flat hand, then MCP flexion with the PIP extended), so the links of the PIP loop are fixed only in one combination (x2 + x3; x2 − x3 is free, docs/protocol.md §3.1 and identifiability.md) and the anthropometric prior on x2 sets the rest; a wrong split changes the PIP's gain, which shows only when the PIP flexes.",
            fmt_num(pip.opt_peak_deg, 0),
            fmt_num(pip.mocap_peak_deg, 0)
        ));
        if let Some(e) = &pip.extended {
            out.push_str(&format!(
                " Adding a phase that flexes the PIP (make extended, protocol.md) shrinks the index free direction's standard error from {} to {} mm",
                fmt_num(e.paper_se_mm, 1),
                fmt_num(e.extended_se_mm, 1)
            ));
            if let Some((paper, ext, resolved)) = e.pip_mae_deg {
                out.push_str(&format!(
                    " and moves the cohort's index PIP MAE from {}° to {}° ({})",
                    fmt_num(paper, 2),
                    fmt_num(ext, 2),
                    if resolved { "resolved" } else { "a tie" }
                ));
            }
            out.push('.');
        }
    }
    out
}

/// [Fig. 10a] The pinch: how much of the uncalibrated tip gap calibration closes.
fn fig10(f: &Fig10) -> String {
    match f {
        Fig10::NoGesture => "The summary records no pinch gesture: each digit is drawn at its own task's greatest flexion, so the tips are not expected to meet.".into(),
        Fig10::MissingDistance => "A tip distance is missing (a digit did not close), so the pinch cannot be read in numbers.".into(),
        Fig10::Pinch { subject, mocap_mm, uncalibrated_mm, calibrated_mm, closed_pct, closes, still_open } => format!(
            "Subject {subject}, digital twin (synthetic): the mocap tips are {} mm apart, the uncalibrated model's {} mm and the calibrated model's {} mm — calibration {} {} % of the uncalibrated gap{}. The paper's Unity hands show the calibrated (green) hand visibly closer to the real one; {}. Most likely reason a gap stays open: the pinch flexes the index PIP, which neither calibration phase moves (Fig. 9's reading), so the index tip falls short where the PIP's links are off. Not scored, as in the paper.",
            fmt_num(*mocap_mm, 1),
            fmt_num(*uncalibrated_mm, 1),
            fmt_num(*calibrated_mm, 1),
            if *closes { "closes" } else { "widens" },
            fmt_num(*closed_pct, 0),
            if *still_open { " but does not close the pinch" } else { "" },
            if *closes { "the twin agrees in direction" } else { "the twin does not" }
        ),
    }
}

/// [Fig. 10b] The middle finger in the recorded pinch: estimates only (no markers).
fn fig10b(f: &Fig10b) -> String {
    format!(
        "The twin records one pinch, thumb to index; the paper's second panel pinches the middle finger, which the twin's protocol does not record and whose motion has no markers (no mocap to compare). This panel therefore shows the middle finger during the index pinch, estimates only: thumb–middle tip distance uncalibrated {} mm, calibrated {} mm (the middle finger uses the index's weights; it shares the index's linkage design, as in the paper). It says how the calibration moves the middle finger, not whether it is right.",
        fmt_num(f.uncalibrated_mm, 1),
        fmt_num(f.calibrated_mm, 1)
    )
}

/// The baseline's thumb L2: how far the choice alone moves the uncalibrated thumb IP and
/// its Opt. reduction.
fn baselines(f: &Baselines) -> String {
    let per: Vec<String> =
        f.choices.iter().map(|(k, mae, pct)| format!("{k} {}° ({} %)", fmt_num(*mae, 1), signed(*pct, 1))).collect();
    format!(
        "Uncalibrated thumb IP MAE (and the Opt. Avg reduction) per baseline choice: {}. The calibrated MAEs are the same in every row; only the reference moves, so a thumb reduction is only comparable with the paper's under the same baseline, which the paper does not state.",
        per.join("; ")
    )
}

/// During motion only: the quantities whose Opt. reduction changes sign against all frames.
fn mae_motion(f: &MaeMotion) -> String {
    if f.flipped.is_empty() {
        return "Every quantity keeps the sign of its Opt. reduction when the rest frames are left out: the all-frames Table II is not carried by the rests.".into();
    }
    let flipped: Vec<String> = f
        .flipped
        .iter()
        .map(|(k, all, motion)| {
            format!("{} ({} % over all frames, {} % during motion)", k.label(), signed(*all, 1), signed(*motion, 1))
        })
        .collect();
    format!(
        "Left out the rests, the Opt. reduction changes sign for {}; the other quantities keep theirs. A reduction that holds over all frames but not during motion comes from the rest poses, which resemble the calibration's flat hand.",
        and_list(&flipped)
    )
}

/// Identifiability: the condition numbers' range and the most frequent correlated pair.
fn identifiability(f: &Identifiability) -> String {
    let parts: Vec<String> = f
        .digits
        .iter()
        .map(|d| {
            let top = d.top_pair.as_ref().map_or("none".to_string(), |(k, n)| format!("{k} in {n} of {}", d.subjects));
            format!(
                "{}: condition number {} to {}, near-null directions in {} of {} subjects, most frequent correlated pair {top}",
                d.digit,
                fmt_num(d.condition[0], 0),
                fmt_num(d.condition[1], 0),
                d.near_null,
                d.subjects
            )
        })
        .collect();
    format!(
        "{}. With the anthropometric prior no direction is left free; without it the paper's two phases leave one free per digit (docs/protocol.md §3.1), which the prior, not the data, then decides.",
        parts.join("; ")
    )
}

/// Synchronisation: how many trials each method synchronised.
fn sync(f: &Sync) -> String {
    let parts: Vec<String> = f.methods.iter().map(|(m, n)| format!("{m} {n}")).collect();
    format!("Trials per synchronisation method: {}.", parts.join(", "))
}

/// Several twin cohorts: per quantity the range of the Opt. Avg cell, whether the paper's
/// value lies in it, and in how many cohorts Opt. is above Even.
fn cohorts(f: &Cohorts) -> String {
    let per: Vec<String> = f
        .ranges
        .iter()
        .map(|r| {
            format!(
                "{} {} to {} % (Opt. above Even in {} of {})",
                r.metric.label(),
                signed(r.range[0], 1),
                signed(r.range[1], 1),
                r.opt_above_even,
                f.cohorts
            )
        })
        .collect();
    format!(
        "Opt. Avg cell over {} twin cohorts (synthetic): {}. The paper's value lies within the cohorts' range for {}. A range wider than the gap to the paper says one cohort of {} cannot tell the twin from the paper there; Opt. above Even in every cohort is a consistent direction, not a resolved difference (the cohorts share the twin's error model).",
        f.cohorts,
        per.join("; "),
        if f.paper_inside.is_empty() { "no quantity".to_string() } else { labels(&f.paper_inside) },
        count_word(f.subjects)
    )
}

/// The error budget: the floor with no unmodelled error and, per quantity, the one source
/// whose removal lowers the Opt. MAE most.
fn error_budget(f: &ErrorBudget) -> String {
    let floor: Vec<String> =
        f.floor.iter().map(|(k, v)| format!("{} {}{}", k.label(), fmt_num(*v, 2), unit(*k))).collect();
    let limits: Vec<String> = f
        .limits
        .iter()
        .map(|(k, src, gain)| format!("{} {src} ({}{} lower without it)", k.label(), fmt_num(*gain, 2), unit(*k)))
        .collect();
    format!(
        "Twin cohort (synthetic). With no unmodelled error the Opt. MAEs fall to {}: what is left is the motion capture's own error. The source whose removal helps Opt. most, per quantity: {}.",
        floor.join(", "),
        limits.join("; ")
    )
}

/// The adaptive filter with slippage off: the worst change against the bound.
fn no_slippage(f: &NoSlippage) -> String {
    format!(
        "Worst change of Adaptive against Opt. over every subject and quantity: {} (bound {}): {}. With nothing to follow, the guard keeps the static links, so the filter costs nothing where there is no slippage.",
        signed(f.worst_change, 3),
        fmt_num(f.bound, 1),
        if f.within_bound { "within the bound" } else { "outside the bound" }
    )
}

/// The adaptive filter's guard: per digit, the share of frames whose estimate used the
/// adapted v1 and why the others were held, the trials held throughout, and the largest
/// v1 offset the filter reached at a trial's end.
fn adaptive_guard(f: &AdaptiveGuard) -> String {
    let parts: Vec<String> = f
        .digits
        .iter()
        .map(|d| {
            format!(
                "{}: the adapted v1 in {} % of {} frames, held {} % for no significant change and {} % for a change v1 does not explain; {} of {} trials held throughout",
                d.digit,
                fmt_num(d.followed_pct, 1),
                d.frames,
                fmt_num(d.held_no_change_pct, 1),
                fmt_num(d.held_unexplained_pct, 1),
                d.held_throughout,
                d.trials
            )
        })
        .collect();
    let tail = f.largest.as_ref().map_or(String::new(), |l| {
        format!(
            " The largest v1 offset at a trial's end is {} mm ({} {} {}).",
            fmt_num(l.offset_mm, 2),
            l.subject,
            l.digit,
            l.trial
        )
    });
    format!(
        "Synthetic twin subjects. {}.{tail} A trial held throughout is one where following v1 never explained the redundant residuals significantly better than the static links: there the adaptive estimate is the Opt. one.",
        capital(&parts.join("; "))
    )
}

/// Observability: how well one window determines v1, how many directions of all links
/// it determines, and how poorly the next one is determined, at rest and during motion.
fn adaptive_observability(f: &AdaptiveObservability) -> String {
    let range = |r: [f64; 2]| format!("{} to {}", fmt_num(r[0], 2), fmt_num(r[1], 2));
    let [dmin, dmax] = f.directions_determined;
    let n_dirs = if dmin == dmax { format!("{dmin}") } else { format!("{dmin} to {dmax}") };
    let v1 = if f.v1_determined {
        "so the filter can follow v1 from the redundant sensors alone"
    } else {
        "so in some windows even v1 is determined only coarsely"
    };
    let (w, below) = (fmt_num(f.window_s, 0), fmt_num(f.determined_below_mm, 0));
    format!(
        "Medians over the synthetic twin subjects. One {w}-s window determines v1 to {} mm along its worst direction in every digit, task and phase, {v1}. Of all the links, one window determines {n_dirs} directions to under {below} mm; the next is determined only to {} mm during motion and {} mm at rest, so following more links than v1 would follow noise there (docs/model.md §8.2, make adaptive-links).",
        range(f.v1_worst_mm),
        range(f.next_motion_mm),
        range(f.next_rest_mm)
    )
}

/// The paper's text numbers: ours against the paper's, each with its difference.
fn paper_claims(f: &PaperClaims) -> String {
    if f.claims.is_empty() {
        return String::new();
    }
    let parts: Vec<String> = f
        .claims
        .iter()
        .map(|c| {
            format!(
                "{}: ours {} {unit} against the paper's {} {unit} ({})",
                c.what,
                fmt_num(c.ours, 1),
                fmt_num(c.paper, 1),
                signed(c.difference, 1),
                unit = c.unit
            )
        })
        .collect();
    format!(
        "{}. Ours is below the paper's in {} and above it in {} of {} numbers. These are point values of one synthetic twin cohort with no interval; whether the twin can be told from the paper on them is what the Avg row's intervals say (Table II Avg row with 95 % intervals).",
        parts.join("; "),
        f.below,
        f.above,
        f.count
    )
}

/// The extended protocol: what the chosen phases did to the free direction's standard
/// error, and the paired comparison with the paper protocol under the study's rule.
fn protocol(f: &Protocol) -> String {
    let se = |v: Option<f64>| v.map_or("n/a".to_string(), |x| fmt_num(x, 2));
    let resolved: Vec<String> = f
        .resolved
        .iter()
        .map(|(m, d)| format!("{m} {} ({})", signed(*d, 2), if *d < 0.0 { "extended better" } else { "paper better" }))
        .collect();
    let verdict = if f.resolved_count == 0 {
        format!("a tie on all {} quantities", f.quantities)
    } else {
        format!("resolved on {} of {}: {}", f.resolved_count, f.quantities, resolved.join("; "))
    };
    let closest = f.closest_tie.as_ref().map_or(String::new(), |c| {
        format!(
            " The tie closest to the rule: {} {} (95 % CI {} to {}, Wilcoxon p = {}).",
            c.metric,
            signed(c.mean_diff, 2),
            signed(c.ci95[0], 2),
            signed(c.ci95[1], 2),
            fmt_num(c.wilcoxon_p, 3)
        )
    });
    let meaning = if f.resolved_count == 0 {
        " On these tasks, links the data determine track no better than links the anthropometric prior decided."
    } else {
        ""
    };
    let [paper_index, ext_index, paper_thumb, ext_thumb] = f.free_se_mm;
    format!(
        "Synthetic twin subjects. With the chosen phases ({}) the free direction's standard error without a prior falls from {} to {} mm (index) and from {} to {} mm (thumb): the links the paper's protocol leaves free are determined by the data. Extended Opt. against paper Opt. is {verdict}.{closest}{meaning}",
        f.chosen.join(", "),
        se(paper_index),
        se(ext_index),
        se(paper_thumb),
        se(ext_thumb)
    )
}

/// The weight search's convergence: how much the last fifth of the draws lowered each
/// digit's best score, at most and in the median over subjects.
fn convergence(f: &Convergence) -> String {
    let parts: Vec<String> = f
        .digits
        .iter()
        .map(|(digit, max, median)| {
            format!("{}° in the {digit} searches (median over subjects {}°)", fmt_num(*max, 2), fmt_num(*median, 2))
        })
        .collect();
    format!(
        "After draw {} the best score (mean joint MAE) fell by at most {}. Whether the answer to the paper's question hangs on where the search stops is what the solver sweep asks (solver_sweep.md).",
        f.from_draw,
        and_list(&parts)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::{json, Value};

    fn cmp(kind: ComparisonKind, mean: f64, ci: [f64; 2], p: f64) -> Comparison {
        Comparison {
            comparison: kind,
            metric: Metric::ThumbMcp,
            mean_diff: mean,
            ci95: ci,
            sign_test_p: 0.125,
            wilcoxon_p: p,
            n: 7,
        }
    }

    #[test]
    fn comparison_wording_flips_with_the_sign_and_the_rule() {
        let better_a = comparison(&cmp(ComparisonKind::OptEven, -0.34, [-0.54, -0.13], 0.047));
        assert!(better_a.ends_with("resolved, Opt. better"), "{better_a}");
        assert!(better_a.contains("−0.34°") && better_a.contains("−0.54 to −0.13"), "{better_a}");
        let better_b = comparison(&cmp(ComparisonKind::OptEven, 0.34, [0.13, 0.54], 0.047));
        assert!(better_b.ends_with("resolved, Even better"), "{better_b}");
        // The interval contains 0: a tie, whatever p says.
        let tie_ci = comparison(&cmp(ComparisonKind::OptEven, -0.34, [-0.54, 0.02], 0.016));
        assert!(tie_ci.ends_with(": a tie"), "{tie_ci}");
        // The interval excludes 0 but Wilcoxon p ≥ 0.05: a tie too.
        let tie_p = comparison(&cmp(ComparisonKind::LosoOpt, 0.15, [0.03, 0.30], 0.078));
        assert!(tie_p.ends_with(": a tie") && tie_p.starts_with("LOSO − Opt."), "{tie_p}");
    }

    #[test]
    fn comparison_kind_counts_resolved_quantities_and_names_the_closest_tie() {
        let mut all = vec![cmp(ComparisonKind::OptEven, -0.34, [-0.54, -0.13], 0.047)];
        all.push(Comparison { metric: Metric::IndexTip, ..cmp(ComparisonKind::OptEven, -0.1, [-0.3, 0.1], 0.3) });
        let of = |all: &[Comparison], k| KindFinding::of(all, k).map(|f| comparison_kind(&f));
        let t = of(&all, ComparisonKind::OptEven).unwrap();
        assert!(t.starts_with("Opt. vs Even: resolved on 1 of 2 quantities"), "{t}");
        assert!(t.contains("the closest: Opt. − Even Index Tip −0.10 mm"), "{t}");
        for c in &mut all {
            c.wilcoxon_p = 0.5;
        }
        let t = of(&all, ComparisonKind::OptEven).unwrap();
        assert!(t.starts_with("Opt. vs Even: a tie on all 2 quantities"), "{t}");
        assert_eq!(of(&all, ComparisonKind::LosoEven), None, "no comparison of that kind: no sentence");
    }

    fn protocol_results(p: f64) -> ProtocolResults {
        use crate::study::protocol_design::{FreeSe, MetricComparison, PerDigit};
        let c = |mean: f64, ci: [f64; 2]| MetricComparison {
            paper_opt: 5.0,
            extended_opt: 5.0 + mean,
            extended_even: 5.1,
            mean_diff: mean,
            ci95: ci,
            wilcoxon_p: p,
            n: 7,
        };
        ProtocolResults {
            candidates: vec![],
            chosen: vec!["pip_flexion".into(), "opposition".into()],
            free_direction_se_mm: FreeSe {
                paper_no_prior: PerDigit { index: Some(22.31), thumb: Some(15.94) },
                extended_no_prior: PerDigit { index: Some(6.13), thumb: Some(3.87) },
            },
            comparison: [(Metric::ThumbTip, c(-1.11, [-2.11, -0.01])), (Metric::IndexMcp, c(0.18, [-0.51, 1.02]))]
                .into_iter()
                .collect(),
        }
    }

    #[test]
    fn protocol_reading_follows_the_rule_and_names_the_closest_tie() {
        let tie = Reading::Protocol(Protocol::of(&protocol_results(0.109))).render();
        assert!(tie.contains("from 22.31 to 6.13 mm (index) and from 15.94 to 3.87 mm (thumb)"), "{tie}");
        assert!(tie.contains("a tie on all 2 quantities"), "{tie}");
        // Equal p: the first in metric order is the closest.
        assert!(tie.contains("closest to the rule: index_mcp_deg 0.18 (95 % CI −0.51 to 1.02"), "{tie}");
        // The same interval with p < 0.05: the one whose CI excludes 0 is resolved.
        let resolved = Reading::Protocol(Protocol::of(&protocol_results(0.016))).render();
        assert!(resolved.contains("resolved on 1 of 2: thumb_tip_mm −1.11 (extended better)"), "{resolved}");
        assert!(resolved.contains("closest to the rule: index_mcp_deg 0.18"), "{resolved}");
    }

    #[test]
    fn profile_agreement_tells_a_shared_shape_from_scattered_optima() {
        let shared = vec![vec![1.0, 5.0, 2.0, 8.0], vec![1.5, 6.0, 2.5, 9.0], vec![0.5, 4.0, 1.0, 7.0]];
        assert!(profile_agreement(&shared) > 0.9);
        let scattered = vec![vec![1.0, 5.0, 2.0, 8.0], vec![8.0, 2.0, 5.0, 1.0], vec![5.0, 8.0, 1.0, 2.0]];
        assert!(profile_agreement(&scattered) < 0.0);
        assert_eq!(top_two(&[1.0, 9.0, 3.0, 7.0]), vec!["w2", "w4"]);
    }

    #[test]
    fn spearman_is_one_for_the_same_order_and_minus_one_for_the_reverse() {
        assert!((spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]) - 1.0).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[30.0, 20.0, 10.0]) + 1.0).abs() < 1e-12);
    }

    #[test]
    fn signed_uses_a_typographic_minus_and_no_negative_zero() {
        assert_eq!(signed(-0.344, 2), "−0.34");
        assert_eq!(signed(0.344, 2), "0.34");
        assert_eq!(signed(-0.0001, 2), "0.00");
        assert_eq!(signed(f64::NAN, 2), "n/a");
    }

    #[test]
    fn counts_are_words_up_to_twelve_and_digits_above() {
        assert_eq!(count_word(7), "seven");
        assert_eq!(count_word(12), "twelve");
        assert_eq!(count_word(13), "13");
    }

    // ---- Every reading, from the study's own inputs and from the synthetic summary ----

    /// Every reading the report draws from `s` and the files beside the study's summary.
    fn readings_of(s: &Summary) -> Vec<Reading> {
        let root = exocal_testkit::repo_root();
        let reports = root.join("reports");
        let sens: Sensitivity = crate::files::load_json(&reports.join("sensitivity.json")).unwrap();
        let published = root.join("pipelines/paper-published.toml");
        let paper = Published::load(&published).unwrap();
        let protocol: ProtocolResults = crate::files::load_json(&reports.join("protocol.json")).unwrap();
        let cohorts = crate::study::variants::load_cohorts(&reports.join("cohorts.json")).unwrap();
        let budget = crate::study::variants::load_error_budget(&reports.join("error_budget.json")).unwrap();
        let no_slip = crate::study::variants::load_no_slippage(&reports.join("adaptive_no_slippage.json")).unwrap();
        let mut v = vec![
            Reading::Table2(Table2::of(s)),
            Reading::Table2VsPaper(Table2VsPaper::of(s, &paper)),
            Reading::AvgCi(AvgCi::of(s, &paper)),
            Reading::Statistics(Statistics::of(s)),
            Reading::FramesNotClosed(FramesNotClosed::of(s)),
            Reading::Baselines(Baselines::of(s)),
            Reading::MaeMotion(MaeMotion::of(s)),
            Reading::CohortMae(CohortMae::of(s)),
            Reading::Identifiability(Identifiability::of(s)),
            Reading::Sync(Sync::of(s)),
            Reading::PaperClaims(PaperClaims::of(s, &paper, &published).unwrap()),
            Reading::NoSlippage(NoSlippage::of(&no_slip)),
            Reading::Protocol(Protocol::of(&protocol)),
        ];
        v.extend(KindFinding::of(&s.statistics, ComparisonKind::AdaptiveOpt).map(Reading::AdaptiveMae));
        v.extend(AdaptiveGuard::of(s).map(Reading::AdaptiveGuard));
        v.extend(AdaptiveObservability::of(s).map(Reading::AdaptiveObservability));
        let src = Sources {
            summary: s,
            sensitivity: Some(&sens),
            paper: Some(&paper),
            protocol: Some(&protocol),
            cohorts: Some(&cohorts),
            budget: Some(&budget),
        };
        v.extend(FigureKind::ALL.iter().filter_map(|&k| figure(k, "Fig. 2", &src)));
        v
    }

    fn study_summary() -> Summary {
        Summary::load(&exocal_testkit::repo_root().join("reports/summary.json")).unwrap()
    }

    fn all_readings() -> Vec<Reading> {
        let synthetic = Summary::from_parts(crate::tests::synthetic_parts()).unwrap();
        let mut v = readings_of(&study_summary());
        v.extend(readings_of(&synthetic));
        v
    }

    /// The sentinel for the `i`-th numeric leaf: an integer part of its own (9001, 9002, …),
    /// `.25` for a float, so every rendering of it (0 to 3 decimals) starts with that part.
    const SENTINEL: u64 = 9000;
    /// What a changed leaf becomes: its sentinel plus this (below it: no two leaves meet).
    const CHANGED: u64 = 500;

    fn sentinel(i: u64, float: bool) -> Value {
        if float {
            json!((SENTINEL + i) as f64 + 0.25)
        } else {
            json!(SENTINEL + i)
        }
    }

    /// Replace every number (and every null: a NaN or a missing value) with its sentinel, in
    /// document order; returns the (JSON pointer, sentinel number, float?) of each.
    fn sentinelize(v: &mut Value, at: &str, leaves: &mut Vec<(String, u64, bool)>) {
        match v {
            Value::Number(n) => {
                let i = leaves.len() as u64 + 1;
                let float = n.is_f64();
                *v = sentinel(i, float);
                leaves.push((at.to_string(), i, float));
            }
            Value::Null => {
                let i = leaves.len() as u64 + 1;
                *v = sentinel(i, false);
                leaves.push((at.to_string(), i, false));
            }
            Value::Array(a) => {
                for (k, x) in a.iter_mut().enumerate() {
                    sentinelize(x, &format!("{at}/{k}"), leaves);
                }
            }
            Value::Object(o) => {
                for (k, x) in o.iter_mut() {
                    sentinelize(x, &format!("{at}/{k}"), leaves);
                }
            }
            _ => {}
        }
    }

    fn strings(v: &Value, out: &mut Vec<String>) {
        match v {
            Value::String(s) => out.push(s.clone()),
            Value::Array(a) => a.iter().for_each(|x| strings(x, out)),
            Value::Object(o) => o.values().for_each(|x| strings(x, out)),
            _ => {}
        }
    }

    /// A reading with every number a sentinel: its JSON, the leaves, the reading.
    fn with_sentinels(r: &Reading) -> (Value, Vec<(String, u64, bool)>, Reading) {
        let mut v = serde_json::to_value(r).unwrap();
        let mut leaves = Vec::new();
        sentinelize(&mut v, "", &mut leaves);
        assert!((leaves.len() as u64) < CHANGED, "{} leaves", leaves.len());
        let back: Reading = serde_json::from_value(v.clone()).unwrap_or_else(|e| panic!("{e}: {v}"));
        (v, leaves, back)
    }

    /// Names with a digit in the readings' fixed words: the interval's level (the summary's
    /// `ci95`), link and weight names, sections of docs/ and figures of the paper.
    /// And the rule's reference: an interval that excludes 0.
    const NAMES: [&str; 12] =
        ["95 %", "excludes 0", "v1", "x1", "y1", "x2", "x3", "thumb L2", "§3.1", "§8.2", "Fig. 6's", "Fig. 9's"];

    /// The numbers of `text` that are not sentinels, once the names and the finding's own
    /// strings (subject ids, link and trial names, the paper's figure names) are taken out.
    fn stray_numbers(text: &str, own: &[String]) -> Vec<String> {
        // The finding's names first, longest first (a pair `x3–x4` before a name `x3`), a
        // unit such as `%` after the fixed names (`95 %`).
        let mut own: Vec<&String> = own.iter().filter(|s| !s.is_empty()).collect();
        own.sort_by_key(|s| std::cmp::Reverse(s.chars().count()));
        let (long, short): (Vec<&String>, Vec<&String>) = own.into_iter().partition(|s| s.chars().count() > 1);
        let mut t = text.to_string();
        for s in long {
            t = t.replace(s.as_str(), " ");
        }
        for n in NAMES {
            t = t.replace(n, " ");
        }
        for s in short {
            t = t.replace(s.as_str(), " ");
        }
        let mut stray = Vec::new();
        let chars: Vec<char> = t.chars().collect();
        let mut k = 0;
        while k < chars.len() {
            if chars[k].is_ascii_digit() {
                let start = k;
                while k < chars.len() && chars[k].is_ascii_digit() {
                    k += 1;
                }
                let int: String = chars[start..k].iter().collect();
                let ok = int.parse::<u64>().is_ok_and(|n| n > SENTINEL && n < SENTINEL + CHANGED);
                if k + 1 < chars.len() && chars[k] == '.' && chars[k + 1].is_ascii_digit() {
                    k += 1;
                    while k < chars.len() && chars[k].is_ascii_digit() {
                        k += 1;
                    }
                }
                if !ok {
                    stray.push(chars[start.saturating_sub(20)..(k + 10).min(chars.len())].iter().collect());
                }
            } else {
                k += 1;
            }
        }
        stray
    }

    /// Count words the readings use as words, not as counts of the data.
    const COUNT_PHRASES: [&str; 3] = ["between two subjects'", "the paper's two phases", "of two close methods"];

    #[test]
    fn every_number_in_every_reading_is_a_field_of_its_finding() {
        let readings = all_readings();
        let mut failures = Vec::new();
        assert!(readings.len() >= 50, "{} readings", readings.len());
        for r in &readings {
            let (v, _, back) = with_sentinels(r);
            let text = back.render();
            let mut own = Vec::new();
            strings(&v, &mut own);
            // A string field names things (subjects, links, trials); it holds no measured number.
            for s in &own {
                let b = s.as_bytes();
                let decimal = b.windows(3).any(|w| w[0].is_ascii_digit() && w[1] == b'.' && w[2].is_ascii_digit());
                assert!(!decimal, "a string field holds a number: {s:?}");
            }
            let stray = stray_numbers(&text, &own);
            if !stray.is_empty() {
                failures.push(format!("numbers not from a field: {stray:?}\n{text}"));
            }
            let mut words = text.to_lowercase();
            for p in COUNT_PHRASES {
                words = words.replace(p, " ");
            }
            for w in (2..=12).map(count_word) {
                if words.split(|c: char| !c.is_alphabetic()).any(|x| x == w) {
                    failures.push(format!("the count {w:?} is typed in: {text}"));
                }
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n\n"));
    }

    /// Changing one number of a finding changes the sentence at that number and nowhere
    /// else; only a comparison's sample size and sign-test p are not said.
    #[test]
    fn changing_one_field_of_a_finding_changes_its_sentence_there_only() {
        let mut shown: std::collections::BTreeMap<String, usize> = Default::default();
        let mut failures = Vec::new();
        for r in all_readings() {
            let (v, leaves, back) = with_sentinels(&r);
            let t0 = back.render();
            let name = v.as_object().and_then(|o| o.keys().next().cloned()).unwrap_or_else(|| v.to_string());
            let entry = shown.entry(name.clone()).or_default();
            for (at, i, float) in &leaves {
                let mut w = v.clone();
                *w.pointer_mut(at).unwrap() = sentinel(i + CHANGED, *float);
                let changed: Reading = serde_json::from_value(w).unwrap();
                let t1 = changed.render();
                if t1 == t0 {
                    if !(at.ends_with("/n") || at.ends_with("/sign_test_p")) {
                        failures.push(format!("{name}{at} is not in the text: {t0}"));
                    }
                    continue;
                }
                *entry += 1;
                let (old, new) = ((SENTINEL + i).to_string(), (SENTINEL + i + CHANGED).to_string());
                if !t1.contains(&new) || t1.contains(&old) || t1.replace(&new, &old) != t0 {
                    failures.push(format!("{name}{at}: more than the number changes: {t1}"));
                }
            }
        }
        assert!(failures.is_empty(), "{}", failures.join("\n\n"));
        let variants = [
            "Table2",
            "Table2VsPaper",
            "AvgCi",
            "Statistics",
            "FramesNotClosed",
            "Baselines",
            "MaeMotion",
            "Loso",
            "CohortMae",
            "Identifiability",
            "Sync",
            "AdaptiveMae",
            "AdaptiveGuard",
            "AdaptiveObservability",
            "PaperClaims",
            "Cohorts",
            "ErrorBudget",
            "NoSlippage",
            "Protocol",
            "Fig4",
            "Fig6",
            "Fig7",
            "Fig8",
            "Fig9",
            "Fig10",
            "Fig10b",
            "Convergence",
        ];
        for name in variants {
            assert!(shown.get(name).is_some_and(|&n| n > 0), "no number of {name} was changed: {shown:?}");
        }
    }

    /// The wording a finding decides follows its field: which way the pinch goes, the
    /// bound, the profile, the count of subjects.
    #[test]
    fn a_finding_decides_the_wording_and_the_rendering_follows() {
        let pinch = |closes| Fig10::Pinch {
            subject: "S6".into(),
            mocap_mm: 5.0,
            uncalibrated_mm: 30.0,
            calibrated_mm: 20.0,
            closed_pct: 33.3,
            closes,
            still_open: true,
        };
        let (a, b) = (fig10(&pinch(true)), fig10(&pinch(false)));
        assert!(a.contains("calibration closes 33 % of the uncalibrated gap but does not close the pinch"), "{a}");
        assert!(a.contains("the twin agrees in direction") && b.contains("the twin does not"), "{b}");
        assert_eq!(a.replace("closes 33", "widens 33").replace("agrees in direction", "does not"), b);
        let ns = |within_bound| no_slippage(&NoSlippage { worst_change: 0.012, bound: 0.1, within_bound });
        assert!(ns(true).contains("0.012 (bound 0.1): within the bound"), "{}", ns(true));
        assert_eq!(ns(false), ns(true).replace("within the bound", "outside the bound"));
        let s = study_summary();
        let mut f = Statistics::of(&s);
        assert!(statistics(&f).contains(&format!("the twin's {} subjects", count_word(s.subjects.len()))));
        f.subjects = 9;
        assert!(statistics(&f)
            .ends_with("the twin's nine subjects do not resolve a difference there, in either direction."));
    }
}
