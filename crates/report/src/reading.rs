//! The reading under each figure and table of the report (issue 26): a paragraph drawn
//! from the numbers the figure or table shows — which way, how large, resolved or a tie
//! under the study's one rule ([`crate::study::statistics::resolved`]: the 95 % interval
//! excludes 0 **and** Wilcoxon p < 0.05) — and, for a figure of the paper, how ours differs
//! from the paper's and the most likely reason (the twin's geometry, the protocol, the
//! solver), in words a reviewer can check against `docs/` and the other reports.
//!
//! Every number in a reading comes from the summary, the sensitivity analysis, the extended
//! protocol's results or the paper's published file (`pipelines/paper-published.toml`,
//! including what its text says its figures show); mechanisms are words, never numbers.

use super::figures::capital;
use super::published::Published;
use super::tables::fmt_num;
use crate::model::Digit;
use crate::stages::sensitivity::Sensitivity;
use crate::stats::pearson;
use crate::study::metrics::{Method, Metric};
use crate::study::protocol_design::ProtocolResults;
use crate::study::statistics::{Comparison, ComparisonKind};
use crate::study::summary::Summary;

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

/// A comparison kind over the six quantities: "Opt. vs Even is resolved on 1 of 6
/// quantities: … ; a tie on the other 5 (largest |difference| …)".
pub fn comparison_kind(all: &[Comparison], kind: ComparisonKind) -> String {
    let cs: Vec<&Comparison> = all.iter().filter(|c| c.comparison == kind).collect();
    if cs.is_empty() {
        return String::new();
    }
    let (a, b) = sides(kind);
    let resolved: Vec<&&Comparison> = cs.iter().filter(|c| c.resolved()).collect();
    let ties: Vec<&&Comparison> = cs.iter().filter(|c| !c.resolved()).collect();
    let mut out = if resolved.is_empty() {
        format!("{a} vs {b}: a tie on all {} quantities", cs.len())
    } else {
        format!(
            "{a} vs {b}: resolved on {} of {} quantities — {}",
            resolved.len(),
            cs.len(),
            resolved.iter().map(|c| comparison(c)).collect::<Vec<_>>().join("; ")
        )
    };
    // The tie that comes closest to the rule, so a reader sees how near it came.
    let nearest = ties.iter().min_by(|x, y| x.wilcoxon_p.total_cmp(&y.wilcoxon_p));
    if let (Some(c), false) = (nearest, resolved.is_empty() && ties.len() == cs.len() && cs.len() == 1) {
        let lead = if resolved.is_empty() { "; the closest" } else { "; a tie on the rest, the closest" };
        out.push_str(&format!("{lead}: {}", comparison(c)));
    }
    out.push('.');
    out
}

/// A list in words: "a", "a and b", "a, b and c".
fn and_list(items: &[String]) -> String {
    match items {
        [] => "none".into(),
        [one] => one.clone(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// The cells of the Opt. Avg row: (metric, our %).
fn avg_opt(s: &Summary) -> Vec<(Metric, f64)> {
    Metric::ALL.iter().map(|&k| (k, s.cohort.pct_change.optimal.get(k))).collect()
}

/// Table II: which way the Avg row goes, how far, which of its intervals exclude 0, how
/// many per-subject entries are negative, and what the paired statistics say of Opt. vs Even.
pub fn table2(s: &Summary) -> String {
    let cells = avg_opt(s);
    let better: Vec<String> = cells.iter().filter(|c| c.1 > 0.0).map(|c| c.0.label()).collect();
    let worse: Vec<String> = cells.iter().filter(|c| c.1 <= 0.0).map(|c| c.0.label()).collect();
    let max = cells.iter().max_by(|a, b| a.1.total_cmp(&b.1));
    let min = cells.iter().min_by(|a, b| a.1.total_cmp(&b.1));
    let mut out = format!(
        "Twin cohort (synthetic subjects). With optimal weights the cohort-mean MAE falls for {} of {} quantities",
        better.len(),
        cells.len()
    );
    if !worse.is_empty() {
        out.push_str(&format!(" and rises for {}", and_list(&worse)));
    }
    if let (Some(max), Some(min)) = (max, min) {
        out.push_str(&format!(
            "; the largest reduction is {} ({} %), the smallest {} ({} %).",
            max.0.label(),
            signed(max.1, 1),
            min.0.label(),
            signed(min.1, 1)
        ));
    }
    let ci = &s.table2_avg_ci95.optimal;
    let excl: Vec<String> = Metric::ALL
        .iter()
        .filter(|&&k| {
            let c = ci.get(k);
            c[0] > 0.0 || c[1] < 0.0
        })
        .map(|k| k.label())
        .collect();
    let incl: Vec<String> = Metric::ALL.iter().filter(|k| !excl.contains(&k.label())).map(|k| k.label()).collect();
    out.push_str(&format!(
        " The subject-bootstrap 95 % interval of the Opt. Avg cell excludes 0 for {} ({} of 6)",
        and_list(&excl),
        excl.len()
    ));
    if !incl.is_empty() {
        out.push_str(&format!(" and contains it for {}: there the gain is not resolved", and_list(&incl)));
    }
    out.push('.');
    let entries: Vec<f64> = s.subjects.iter().flat_map(|x| Metric::ALL.map(|k| x.pct_change.optimal.get(k))).collect();
    let negative = entries.iter().filter(|v| **v < 0.0).count();
    out.push_str(&format!(
        " {negative} of {} per-subject Opt. entries are negative (red: worse than uncalibrated), as the paper's table has red entries. ",
        entries.len()
    ));
    out.push_str(&comparison_kind(&s.statistics, ComparisonKind::OptEven));
    out
}

/// Table II beside the paper: where our Avg cells lie above or below the paper's, the
/// largest gaps, and the reason the thumb IP differs most (the baseline, in words).
pub fn table2_vs_paper(s: &Summary, p: &Published) -> String {
    let gaps: Vec<(Metric, f64, f64)> =
        avg_opt(s).into_iter().map(|(k, v)| (k, v, p.table2.avg.optimal.get(k))).collect();
    let above: Vec<String> = gaps.iter().filter(|g| g.1 > g.2).map(|g| g.0.label()).collect();
    let below: Vec<String> = gaps.iter().filter(|g| g.1 <= g.2).map(|g| g.0.label()).collect();
    let widest = gaps.iter().max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs()));
    let mut out = format!(
        "Avg row, Opt.: the twin's reduction is larger than the paper's for {} and smaller for {}",
        and_list(&above),
        and_list(&below)
    );
    if let Some(w) = widest {
        out.push_str(&format!(
            "; the widest gap is {} (twin {} %, paper {} %).",
            w.0.label(),
            signed(w.1, 1),
            signed(w.2, 1)
        ));
    }
    let ip = Metric::ThumbIp;
    out.push_str(&format!(
        " Most likely reason for the thumb: the twin's uncalibrated thumb IP is already close to the mocap (cohort-mean MAE {}°, baseline thumb L2 \"{}\"), so calibration has little to gain there, and the paper does not say which thumb L2 its uncalibrated model used (the baselines table shows how far that choice alone moves the thumb reductions). The twin is a synthetic stand-in: a gap to the paper says its subjects and errors differ from the paper's, not that either is wrong.",
        fmt_num(s.cohort.mae.uncalibrated.get(ip), 1),
        s.settings.baseline_thumb_l2
    ));
    out
}

/// The Avg row with intervals: in how many cells the paper's value lies inside the twin's
/// interval, and which lie outside, per method.
pub fn avg_ci(s: &Summary, p: &Published) -> String {
    let mut parts = Vec::new();
    for (m, paper) in [(Method::Even, &p.table2.avg.even), (Method::Optimal, &p.table2.avg.optimal)] {
        let Some(ci) = s.table2_avg_ci95.get(m) else { continue };
        let outside: Vec<String> = Metric::ALL
            .iter()
            .filter(|&&k| {
                let (c, v) = (ci.get(k), paper.get(k));
                v.is_finite() && !(c[0] <= v && v <= c[1])
            })
            .map(|&k| {
                let c = ci.get(k);
                format!(
                    "{} (paper {} %, twin {} to {} %)",
                    k.label(),
                    signed(paper.get(k), 1),
                    signed(c[0], 1),
                    signed(c[1], 1)
                )
            })
            .collect();
        let inside = Metric::ALL.len() - outside.len();
        let mut t = format!(
            "{}: the paper's value lies inside the twin's 95 % interval for {inside} of 6 quantities",
            m.label()
        );
        if !outside.is_empty() {
            t.push_str(&format!(", outside for {}", and_list(&outside)));
        }
        parts.push(t);
    }
    format!(
        "{}. Inside means the twin does not contradict the paper's cell; outside means the twin's cohort, a synthetic stand-in, gives a different value than the paper's humans, beyond what resampling these subjects explains.",
        parts.join("; ")
    )
}

/// The paired statistics: each comparison kind's verdicts.
pub fn statistics(s: &Summary) -> String {
    let mut out: Vec<String> =
        ComparisonKind::ALL.into_iter().map(|k| comparison_kind(&s.statistics, k)).filter(|t| !t.is_empty()).collect();
    out.push(
        "A tie is a result: the twin's seven subjects do not resolve a difference there, in either direction.".into(),
    );
    out.join(" ")
}

/// Frames that do not close: the totals per method and the subject with the most.
pub fn frames_not_closed(s: &Summary) -> String {
    let mut parts = Vec::new();
    for m in Method::ALL {
        let per: Vec<(&str, usize)> = s
            .subjects
            .iter()
            .map(|x| {
                let c = x.scoring.frames_not_closed.get(&m);
                (x.id.as_str(), c.map_or(0, |c| c.thumb + c.index))
            })
            .collect();
        let total: usize = per.iter().map(|p| p.1).sum();
        let most = per.iter().max_by_key(|p| p.1).filter(|p| p.1 > 0);
        parts.push(match most {
            None => format!("{} none", m.label()),
            Some((id, n)) => format!("{} {total} (most: {id}, {n})", m.label()),
        });
    }
    let frames: usize = s.subjects.iter().map(|x| x.scoring.frames.thumb + x.scoring.frames.index).sum();
    format!(
        "Frames not closed over all subjects and both digits, of {frames} scored: {}. A frame that does not close is scored at its clamped estimate, so it counts against the method that produced it; where the uncalibrated model has many, part of its large MAE is the nominal links failing to close the subject's loop at all.",
        parts.join("; ")
    )
}

/// In-sample vs leave-one-subject-out.
pub fn loso(s: &Summary) -> String {
    format!(
        "{} {} The in-sample Opt. weights include the subject's own optimum, so a resolved LOSO − Opt. difference measures how optimistic the in-sample figure is; LOSO − Even says whether averaged weights help a new wearer at all.",
        comparison_kind(&s.statistics, ComparisonKind::LosoOpt),
        comparison_kind(&s.statistics, ComparisonKind::LosoEven)
    )
}

/// Cohort-mean MAEs: the method with the lowest MAE per quantity.
pub fn cohort_mae(s: &Summary) -> String {
    let best: Vec<String> = Metric::ALL
        .iter()
        .map(|&k| {
            let (m, v) = Method::ALL
                .iter()
                .map(|&m| (m, s.cohort.mae.get(m).get(k)))
                .filter(|x| x.1.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .unwrap_or((Method::Uncalibrated, f64::NAN));
            format!("{} {} ({}{})", k.label(), m.label(), fmt_num(v, 2), unit(k))
        })
        .collect();
    format!(
        "Lowest cohort-mean MAE per quantity: {}. Which of two close methods is lower is only a ranking of means; whether the difference is resolved is in the paired statistics.",
        best.join("; ")
    )
}

/// [Fig. 4] The twin's sensitivity ranking beside the paper's, and why it differs: a
/// percentage perturbation is a length proportional to the nominal link.
pub fn fig4(sens: &Sensitivity, p: Option<&Published>) -> String {
    let peak = |l: &crate::stages::sensitivity::LinkCurve| l.points.iter().map(|q| q.max_mm).fold(f64::NAN, f64::max);
    let mut ranked: Vec<(&str, f64, f64, usize)> = sens
        .links
        .iter()
        .map(|l| (l.link.as_str(), peak(l), l.nominal_mm.abs(), l.points.iter().map(|q| q.not_closed).sum()))
        .collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let ranking: Vec<String> = ranked
        .iter()
        .map(|r| format!("{} {} mm (nominal |{}| = {} mm)", r.0, fmt_num(r.1, 1), r.0, fmt_num(r.2, 0)))
        .collect();
    let pct = sens.settings.perturbations_pct.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    let mut out =
        format!("Largest fingertip deviation over ±{} % per link, ranked: {}.", fmt_num(pct, 0), ranking.join(", "));
    // Does the ranking follow the nominal lengths? Spearman's rank correlation.
    let rho =
        spearman(&ranked.iter().map(|r| r.1).collect::<Vec<_>>(), &ranked.iter().map(|r| r.2).collect::<Vec<_>>());
    let not_closed: usize = ranked.iter().map(|r| r.3).sum();
    let mut at: Vec<f64> = sens
        .links
        .iter()
        .flat_map(|l| l.points.iter().filter(|q| q.not_closed > 0).map(|q| q.perturbation_pct))
        .collect();
    at.sort_by(f64::total_cmp);
    at.dedup();
    let at: Vec<String> = at.iter().map(|p| format!("{} %", signed(*p, 0))).collect();
    if let Some(p) = p.filter(|p| !p.figures.fig4_strongest.is_empty()) {
        let f = &p.figures;
        let rank_of =
            |name: &str| ranked.iter().position(|r| r.0 == name).map_or("n/a".to_string(), |i| (i + 1).to_string());
        let strongest: Vec<String> = f.fig4_strongest.iter().map(|l| format!("{l} ranks {}", rank_of(l))).collect();
        let distal: Vec<String> = f
            .fig4_distal
            .iter()
            .map(|l| {
                let v = ranked.iter().find(|r| r.0 == l).map_or(f64::NAN, |r| r.1);
                format!("{l} {} mm", fmt_num(v, 1))
            })
            .collect();
        out.push_str(&format!(
            " The paper finds {} strongest (up to {} mm at {} %) and the distal {} below {} mm; here {}, and the distal links give {}.",
            and_list(&f.fig4_strongest),
            fmt_num(f.fig4_strongest_up_to_mm, 0),
            fmt_num(f.fig4_perturbation_pct, 0),
            and_list(&f.fig4_distal),
            fmt_num(f.fig4_distal_below_mm, 0),
            and_list(&strongest),
            and_list(&distal)
        ));
    }
    out.push_str(&format!(
        " Most likely reason, the twin's geometry: a perturbation in percent is a length in proportion to the link's nominal value, so the device file's long links (x2, x1, y3) move the tip most and its short ones least; the rank correlation of deviation with nominal length is {} (1 = the ranking is the lengths'). The paper's device values are not published, so its links need not have the same proportions. {not_closed} of the analysis's samples did not close (at perturbations {}); they are counted in the panel titles.",
        signed(rho, 2),
        and_list(&at)
    ));
    out
}

/// Spearman's rank correlation of two equally long samples: the Pearson correlation of
/// their ranks (ties get their order of appearance); NaN when either is constant.
fn spearman(a: &[f64], b: &[f64]) -> f64 {
    let ranks = |v: &[f64]| {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
        let mut r = vec![0.0; v.len()];
        for (rank, &i) in idx.iter().enumerate() {
            r[i] = rank as f64;
        }
        r
    };
    pearson(&ranks(a), &ranks(b)).unwrap_or(f64::NAN)
}

/// The mean over pairs of subjects of the correlation of their weight profiles: 1 = every
/// subject's optimum has the same shape.
pub fn profile_agreement(per_subject: &[Vec<f64>]) -> f64 {
    let pairs = (0..per_subject.len())
        .flat_map(|i| (i + 1..per_subject.len()).map(move |j| (i, j)))
        .filter_map(|(i, j)| pearson(&per_subject[i], &per_subject[j]));
    crate::study::metrics::mean(pairs)
}

/// The two highest mean weights' names (`w2`, `w8`).
fn top_two(mean: &[f64]) -> Vec<String> {
    let mut idx: Vec<usize> = (0..mean.len()).collect();
    idx.sort_by(|&i, &j| mean[j].total_cmp(&mean[i]));
    idx.into_iter().take(2).map(|i| format!("w{}", i + 1)).collect()
}

/// [Fig. 6] Whether the subjects' optima share a profile, the highest mean weights beside
/// the paper's, and the reason: the score barely depends on the weights.
pub fn fig6(s: &Summary, p: Option<&Published>) -> String {
    let mut parts = Vec::new();
    let mut shared = 0;
    for (digit, w) in s.weights.iter() {
        let r = profile_agreement(&w.per_subject);
        shared += usize::from(r >= 0.5);
        let shape = if r >= 0.5 {
            "a shared profile"
        } else if r > 0.0 {
            "no consistent profile"
        } else {
            "no shared profile at all"
        };
        let mut t = format!(
            "{digit}: the mean correlation between two subjects' weight profiles is {} ({shape}), the highest mean weights {}",
            signed(r, 2),
            and_list(&top_two(&w.mean))
        );
        if let Some(p) = p {
            let paper =
                if digit == Digit::Thumb { &p.figures.fig6_thumb_highest } else { &p.figures.fig6_index_highest };
            if !paper.is_empty() {
                t.push_str(&format!(" (paper {})", and_list(paper)));
            }
        }
        parts.push(t);
    }
    let ties = s.statistics.iter().filter(|c| c.comparison == ComparisonKind::OptEven && !c.resolved()).count();
    let total = s.statistics.iter().filter(|c| c.comparison == ComparisonKind::OptEven).count();
    format!(
        "{}. The paper reports broadly consistent contours; {}. Most likely reason, the search: each subject's optimum is the best of random draws on a score that barely depends on the weights (Opt. − Even is a tie on {ties} of {total} quantities), so which draw wins is decided by small differences between draws rather than by the subject, and the mean of such optima is close to flat.",
        parts.join("; "),
        if shared == 0 { "the twin's optima share none" } else { "the twin's optima share a profile only where the correlation says so" }
    )
}

/// [Fig. 7] The methods' order per quantity and whether Opt. vs Even is resolved, beside
/// the paper's "optimal consistently lowest".
pub fn fig7(s: &Summary) -> String {
    let lowest = Metric::ALL.iter().filter(|&&k| s.cohort.mae.optimal.get(k) < s.cohort.mae.even.get(k)).count();
    let uncal_worst = Metric::ALL
        .iter()
        .filter(|&&k| {
            let u = s.cohort.mae.uncalibrated.get(k);
            [Method::Even, Method::Optimal].iter().all(|&m| s.cohort.mae.get(m).get(k) < u)
        })
        .count();
    format!(
        "Both calibrations lie below the uncalibrated model on {uncal_worst} of 6 quantities. The Opt. bar is below the Even bar on {lowest} of 6, but the difference is small against the whiskers: {} The paper reports the optimal weights consistently lowest; on the twin the weights matter far less than the calibration itself (see Fig. 6's reading for why).",
        comparison_kind(&s.statistics, ComparisonKind::OptEven)
    )
}

/// [Fig. 8] Per subject: in how many subjects Opt. beats Even, per quantity.
pub fn fig8(s: &Summary) -> String {
    let n = s.subjects.len();
    // Per quantity, the subjects in whom method `a` has a lower MAE than method `b`.
    let wins = |a: Method, b: Method| -> Vec<String> {
        Metric::ALL
            .iter()
            .map(|&k| {
                let w = s.subjects.iter().filter(|x| x.mae.get(a).get(k) < x.mae.get(b).get(k)).count();
                format!("{} {w}", k.label())
            })
            .collect()
    };
    let (per, adaptive) = (wins(Method::Optimal, Method::Even), wins(Method::Adaptive, Method::Optimal));
    format!(
        "Subjects (of {n}) in whom Opt. has a lower MAE than Even: {}. Subjects in whom Adaptive is lower than Opt.: {}. A count near half is what a tie looks like per subject; the subjects differ more from each other than the methods do within a subject.",
        per.join(", "),
        adaptive.join(", ")
    )
}

/// The peak of a trace (NaN-skipping).
fn peak(v: &[f64]) -> f64 {
    v.iter().copied().filter(|x| x.is_finite()).fold(f64::NAN, f64::max)
}

/// The mean absolute difference of a trace from the mocap (NaN-skipping).
fn trace_mae(est: &[f64], mocap: &[f64]) -> f64 {
    let d: Vec<f64> = est.iter().zip(mocap).map(|(a, b)| (a - b).abs()).filter(|x| x.is_finite()).collect();
    if d.is_empty() {
        f64::NAN
    } else {
        d.iter().sum::<f64>() / d.len() as f64
    }
}

/// [Fig. 9] Per panel, the peaks of mocap and calibrated traces and which estimate follows
/// the mocap most closely; the PIP under-reach and its reason (the protocol never moves the PIP).
pub fn fig9(s: &Summary, protocol: Option<&ProtocolResults>) -> String {
    let mut panels = Vec::new();
    let mut pip: Option<(f64, f64)> = None;
    for t in &s.trajectories.tasks {
        for j in &t.joints {
            let candidates = [
                (Method::Uncalibrated, &j.uncalibrated_deg),
                (Method::Even, &j.even_deg),
                (Method::Optimal, &j.optimal_deg),
                (Method::Adaptive, &j.adaptive_deg),
            ];
            let closest = candidates
                .iter()
                .filter(|c| !c.1.is_empty())
                .map(|c| (c.0, trace_mae(c.1, &j.mocap_deg)))
                .filter(|c| c.1.is_finite())
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let (mp, op) = (peak(&j.mocap_deg), peak(&j.optimal_deg));
            if j.joint == "pip" && (pip.is_none() || mp > pip.map_or(f64::NAN, |p| p.0)) {
                pip = Some((mp, op));
            }
            if let Some((m, d)) = closest {
                panels.push(format!(
                    "{} {} in {}: mocap peak {}°, Opt. peak {}°, closest {} (mean |error| {}°)",
                    capital(t.task.digit().as_str()),
                    j.joint.to_uppercase(),
                    t.trial,
                    signed(mp, 0),
                    signed(op, 0),
                    m.label(),
                    fmt_num(d, 1)
                ));
            }
        }
    }
    let mut out = format!("Subject {}, digital twin (synthetic): {}.", s.trajectories.subject, panels.join("; "));
    if let Some((mp, op)) = pip.filter(|(mp, op)| mp - op > 0.2 * mp.abs()) {
        out.push_str(&format!(
            " The paper shows the optimal-weight trajectories closest to the motion capture. Here the calibrated index PIP peaks near {}° where the mocap reaches {}°: it under-reaches. Most likely reason, the protocol: neither calibration phase moves the PIP (flat hand, then MCP flexion with the PIP extended), so the links of the PIP loop are fixed only in one combination (x2 + x3; x2 − x3 is free, docs/protocol.md §3.1 and identifiability.md) and the anthropometric prior on x2 sets the rest; a wrong split changes the PIP's gain, which shows only when the PIP flexes.",
            fmt_num(op, 0),
            fmt_num(mp, 0)
        ));
        if let Some(r) = protocol {
            if let (Some(paper), Some(ext)) =
                (r.free_direction_se_mm.paper_no_prior.index, r.free_direction_se_mm.extended_no_prior.index)
            {
                out.push_str(&format!(
                    " Adding a phase that flexes the PIP (make extended, protocol.md) shrinks the index free direction's standard error from {} to {} mm",
                    fmt_num(paper, 1),
                    fmt_num(ext, 1)
                ));
                if let Some(c) = r.comparison.get(&Metric::IndexPip) {
                    let verdict =
                        if crate::study::statistics::resolved(c.ci95, c.wilcoxon_p) { "resolved" } else { "a tie" };
                    out.push_str(&format!(
                        " and moves the cohort's index PIP MAE from {}° to {}° ({verdict})",
                        fmt_num(c.paper_opt, 2),
                        fmt_num(c.extended_opt, 2)
                    ));
                }
                out.push('.');
            }
        }
    }
    out
}

/// [Fig. 10a] The pinch: how much of the uncalibrated tip gap calibration closes.
pub fn fig10(s: &Summary) -> String {
    let Some(g) = &s.pinch_gesture else {
        return "The summary records no pinch gesture: each digit is drawn at its own task's greatest flexion, so the tips are not expected to meet.".into();
    };
    let (m, u, c) = (g.mocap.tip_distance_mm, g.uncalibrated.tip_distance_mm, g.calibrated.tip_distance_mm);
    let (Some(m), Some(u), Some(c)) = (m, u, c) else {
        return "A tip distance is missing (a digit did not close), so the pinch cannot be read in numbers.".into();
    };
    let closed = 100.0 * (u - c) / u;
    let way = if c < u { "closes" } else { "widens" };
    format!(
        "Subject {}, digital twin (synthetic): the mocap tips are {} mm apart, the uncalibrated model's {} mm and the calibrated model's {} mm — calibration {way} {} % of the uncalibrated gap{}. The paper's Unity hands show the calibrated (green) hand visibly closer to the real one; {agree}. Most likely reason a gap stays open: the pinch flexes the index PIP, which neither calibration phase moves (Fig. 9's reading), so the index tip falls short where the PIP's links are off. Not scored, as in the paper.",
        g.subject,
        fmt_num(m, 1),
        fmt_num(u, 1),
        fmt_num(c, 1),
        fmt_num(closed.abs(), 0),
        if c > 2.0 * m.max(1.0) { " but does not close the pinch" } else { "" },
        agree = if c < u { "the twin agrees in direction" } else { "the twin does not" }
    )
}

/// [Fig. 10b] The middle finger in the recorded pinch: estimates only (no markers).
pub fn fig10b(s: &Summary) -> String {
    let Some(g) = &s.pinch_gesture else { return String::new() };
    let tip = |h: &crate::study::summary::PinchHand, d: Digit| h.digits_mm.get(&d).map(|p| p[3]);
    let dist = |h: &crate::study::summary::PinchHand| match (tip(h, Digit::Thumb), tip(h, Digit::Middle)) {
        (Some(a), Some(b)) => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt(),
        _ => f64::NAN,
    };
    format!(
        "The twin records one pinch, thumb to index; the paper's second panel pinches the middle finger, which the twin's protocol does not record and whose motion has no markers (no mocap to compare). This panel therefore shows the middle finger during the index pinch, estimates only: thumb–middle tip distance uncalibrated {} mm, calibrated {} mm (the middle finger uses the index's weights; it shares the index's linkage design, as in the paper). It says how the calibration moves the middle finger, not whether it is right.",
        fmt_num(dist(&g.uncalibrated), 1),
        fmt_num(dist(&g.calibrated), 1)
    )
}

/// The baseline's thumb L2: how far the choice alone moves the uncalibrated thumb IP and
/// its Opt. reduction.
pub fn baselines(s: &Summary) -> String {
    let c = &s.cohort_scoring;
    let ip = Metric::ThumbIp;
    let per: Vec<String> = c
        .uncalibrated_by_thumb_l2
        .iter()
        .map(|(k, m)| {
            let pct = c.optimal_pct_change_by_thumb_l2.get(k).map_or(f64::NAN, |p| p.get(ip));
            format!("{k} {}° ({} %)", fmt_num(m.get(ip), 1), signed(pct, 1))
        })
        .collect();
    format!(
        "Uncalibrated thumb IP MAE (and the Opt. Avg reduction) per baseline choice: {}. The calibrated MAEs are the same in every row; only the reference moves, so a thumb reduction is only comparable with the paper's under the same baseline, which the paper does not state.",
        per.join("; ")
    )
}

/// During motion only: the quantities whose Opt. reduction changes sign against all frames.
pub fn mae_motion(s: &Summary) -> String {
    let motion = &s.cohort_scoring.optimal_pct_change_motion;
    let all = &s.cohort.pct_change.optimal;
    let flipped: Vec<String> = Metric::ALL
        .iter()
        .filter(|&&k| (motion.get(k) < 0.0) != (all.get(k) < 0.0))
        .map(|&k| {
            format!(
                "{} ({} % over all frames, {} % during motion)",
                k.label(),
                signed(all.get(k), 1),
                signed(motion.get(k), 1)
            )
        })
        .collect();
    if flipped.is_empty() {
        "Every quantity keeps the sign of its Opt. reduction when the rest frames are left out: the all-frames Table II is not carried by the rests.".into()
    } else {
        format!(
            "Left out the rests, the Opt. reduction changes sign for {}; the other quantities keep theirs. A reduction that holds over all frames but not during motion comes from the rest poses, which resemble the calibration's flat hand.",
            and_list(&flipped)
        )
    }
}

/// Identifiability: the condition numbers' range and the most frequent correlated pair.
pub fn identifiability(s: &Summary) -> String {
    let mut parts = Vec::new();
    for digit in [Digit::Thumb, Digit::Index] {
        let ids: Vec<&crate::study::summary::IdentifiabilitySummary> =
            s.subjects.iter().map(|x| x.identifiability.get(digit)).collect();
        let conds: Vec<f64> = ids.iter().filter_map(|i| i.condition_number).collect();
        let lo = conds.iter().copied().fold(f64::NAN, f64::min);
        let hi = conds.iter().copied().fold(f64::NAN, f64::max);
        let null = ids.iter().filter(|i| !i.near_null.is_empty()).count();
        let mut pairs: std::collections::BTreeMap<String, usize> = std::collections::BTreeMap::new();
        for i in &ids {
            for p in &i.correlated_pairs {
                *pairs.entry(format!("{}–{}", p.a, p.b)).or_default() += 1;
            }
        }
        let top = pairs
            .iter()
            .max_by_key(|p| *p.1)
            .map_or("none".to_string(), |(k, n)| format!("{k} in {n} of {}", ids.len()));
        parts.push(format!(
            "{digit}: condition number {} to {}, near-null directions in {null} of {} subjects, most frequent correlated pair {top}",
            fmt_num(lo, 0),
            fmt_num(hi, 0),
            ids.len()
        ));
    }
    format!(
        "{}. With the anthropometric prior no direction is left free; without it the paper's two phases leave one free per digit (docs/protocol.md §3.1), which the prior, not the data, then decides.",
        parts.join("; ")
    )
}

/// Synchronisation: how many trials each method synchronised.
pub fn sync(s: &Summary) -> String {
    let mut by: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for x in &s.subjects {
        for r in &x.sync {
            *by.entry(r.method.as_str()).or_default() += 1;
        }
    }
    let parts: Vec<String> = by.iter().map(|(m, n)| format!("{m} {n}")).collect();
    format!("Trials per synchronisation method: {}.", parts.join(", "))
}

/// Adaptive vs Opt.: the paired statistics.
pub fn adaptive_mae(s: &Summary) -> String {
    comparison_kind(&s.statistics, ComparisonKind::AdaptiveOpt)
}

/// Several twin cohorts: per quantity the range of the Opt. Avg cell, whether the paper's
/// value lies in it, and in how many cohorts Opt. is above Even.
pub fn cohorts(c: &crate::study::variants::CohortsFile, p: &Published) -> String {
    let n = c.cohorts.len();
    let mut inside = Vec::new();
    let per: Vec<String> = Metric::ALL
        .iter()
        .map(|&k| {
            let v: Vec<f64> = c.cohorts.iter().map(|x| x.avg_percent_change.optimal.get(k)).collect();
            let lo = v.iter().copied().fold(f64::NAN, f64::min);
            let hi = v.iter().copied().fold(f64::NAN, f64::max);
            let paper = p.table2.avg.optimal.get(k);
            if lo <= paper && paper <= hi {
                inside.push(k.label());
            }
            let above = c
                .cohorts
                .iter()
                .filter(|x| x.avg_percent_change.optimal.get(k) > x.avg_percent_change.even.get(k))
                .count();
            format!("{} {} to {} % (Opt. above Even in {above} of {n})", k.label(), signed(lo, 1), signed(hi, 1))
        })
        .collect();
    format!(
        "Opt. Avg cell over {n} twin cohorts (synthetic): {}. The paper's value lies within the cohorts' range for {}. A range wider than the gap to the paper says one cohort of seven cannot tell the twin from the paper there; Opt. above Even in every cohort is a consistent direction, not a resolved difference (the cohorts share the twin's error model).",
        per.join("; "),
        if inside.is_empty() { "no quantity".to_string() } else { and_list(&inside) }
    )
}

/// The error budget: the floor with no unmodelled error and, per quantity, the one source
/// whose removal lowers the Opt. MAE most.
pub fn error_budget(b: &crate::study::variants::ErrorBudgetFile) -> String {
    let opt = |name: &str| b.variants.iter().find(|v| v.name == name).and_then(|v| v.cohort_mean_mae.get("optimal"));
    let (Some(all), Some(none)) = (opt("all"), opt("none")) else { return String::new() };
    let floor: Vec<String> =
        Metric::ALL.iter().map(|&k| format!("{} {}{}", k.label(), fmt_num(none.get(k), 2), unit(k))).collect();
    let limits: Vec<String> = Metric::ALL
        .iter()
        .filter_map(|&k| {
            b.variants
                .iter()
                .filter(|v| v.name.starts_with("no_"))
                .filter_map(|v| {
                    v.cohort_mean_mae.get("optimal").map(|m| (v.name.trim_start_matches("no_"), all.get(k) - m.get(k)))
                })
                .max_by(|a, c| a.1.total_cmp(&c.1))
                .map(|(src, gain)| format!("{} {src} ({}{} lower without it)", k.label(), fmt_num(gain, 2), unit(k)))
        })
        .collect();
    format!(
        "Twin cohort (synthetic). With no unmodelled error the Opt. MAEs fall to {}: what is left is the motion capture's own error. The source whose removal helps Opt. most, per quantity: {}.",
        floor.join(", "),
        limits.join("; ")
    )
}

/// The adaptive filter with slippage off: the worst change against the bound.
pub fn no_slippage(f: &crate::study::variants::NoSlippageFile) -> String {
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
pub fn adaptive_guard(s: &Summary) -> String {
    let mut parts = Vec::new();
    let mut largest: Option<(f64, String)> = None;
    for digit in [Digit::Thumb, Digit::Index] {
        let trials: Vec<(&str, &crate::study::adaptive::TrialState)> = s
            .adaptive
            .subjects
            .iter()
            .flat_map(|x| x.states.get(digit).iter().map(move |t| (x.id.as_str(), t)))
            .collect();
        let frames: usize = trials.iter().map(|(_, t)| t.frames).sum();
        if frames == 0 {
            continue;
        }
        let share = |f: &dyn Fn(&crate::study::adaptive::TrialState) -> usize| {
            100.0 * trials.iter().map(|(_, t)| f(t)).sum::<usize>() as f64 / frames as f64
        };
        let held = trials.iter().filter(|(_, t)| t.followed == 0).count();
        parts.push(format!(
            "{digit}: the adapted v1 in {} % of {frames} frames, held {} % for no significant change and {} % for a change v1 does not explain; {held} of {} trials held throughout",
            fmt_num(share(&|t| t.followed), 1),
            fmt_num(share(&|t| t.held_no_change), 1),
            fmt_num(share(&|t| t.held_unexplained), 1),
            trials.len()
        ));
        for (id, t) in &trials {
            let r = t.offset_mm[0].hypot(t.offset_mm[1]);
            if largest.as_ref().is_none_or(|(m, _)| r > *m) {
                largest = Some((r, format!("{id} {digit} {}", t.trial)));
            }
        }
    }
    if parts.is_empty() {
        return String::new();
    }
    let tail = largest.map_or(String::new(), |(r, at)| {
        format!(" The largest v1 offset at a trial's end is {} mm ({at}).", fmt_num(r, 2))
    });
    format!(
        "Synthetic twin subjects. {}.{tail} A trial held throughout is one where following v1 never explained the redundant residuals significantly better than the static links: there the adaptive estimate is the Opt. one.",
        capital(&parts.join("; "))
    )
}

/// Observability: how well one window determines v1, how many directions of all links
/// it determines to under 1 mm, and how poorly the next one is determined, at rest and
/// during motion.
pub fn adaptive_observability(s: &Summary) -> String {
    let rows = super::adaptive::observability_rows(s);
    if rows.is_empty() {
        return String::new();
    }
    let range = |v: &[f64]| {
        let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        format!("{} to {}", fmt_num(lo, 2), fmt_num(hi, 2))
    };
    let worst: Vec<f64> = rows.iter().map(|r| r.v1_sd_mm[1]).collect();
    let determined: Vec<usize> = rows.iter().map(|r| r.all_sd_mm.iter().filter(|&&v| v < 1.0).count()).collect();
    let (dmin, dmax) = (determined.iter().min().copied().unwrap_or(0), determined.iter().max().copied().unwrap_or(0));
    let next = |phase: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.phase == phase)
            .map(|r| r.all_sd_mm.iter().copied().find(|&v| v >= 1.0).unwrap_or(f64::INFINITY))
            .collect()
    };
    let (motion, rest) = (next("motion"), next("rest"));
    let n_dirs = if dmin == dmax { format!("{dmin}") } else { format!("{dmin} to {dmax}") };
    let v1 = if worst.iter().all(|&v| v < 1.0) {
        "so the filter can follow v1 from the redundant sensors alone"
    } else {
        "so in some windows even v1 is determined only coarsely"
    };
    format!(
        "Medians over the synthetic twin subjects. One 1-s window determines v1 to {} mm along its worst direction in every digit, task and phase, {v1}. Of all the links, one window determines {n_dirs} directions to under 1 mm; the next is determined only to {} mm during motion and {} mm at rest, so following more links than v1 would follow noise there (docs/model.md §8.2, make adaptive-links).",
        range(&worst),
        range(&motion),
        range(&rest)
    )
}

/// The paper's text numbers: ours against the paper's, each with its difference.
pub fn paper_claims(s: &Summary, p: &Published, published_path: &std::path::Path) -> crate::error::Result<String> {
    let mut parts = Vec::new();
    let (mut below, mut above) = (0, 0);
    for c in &p.claims {
        let ours = c.ours(s, published_path)?;
        if ours < c.paper {
            below += 1;
        } else if ours > c.paper {
            above += 1;
        }
        parts.push(format!(
            "{}: ours {} {unit} against the paper's {} {unit} ({})",
            c.what,
            fmt_num(ours, 1),
            fmt_num(c.paper, 1),
            signed(ours - c.paper, 1),
            unit = c.unit
        ));
    }
    if parts.is_empty() {
        return Ok(String::new());
    }
    Ok(format!(
        "{}. Ours is below the paper's in {below} and above it in {above} of {} numbers. These are point values of one synthetic twin cohort with no interval; whether the twin can be told from the paper on them is what the Avg row's intervals say (Table II Avg row with 95 % intervals).",
        parts.join("; "),
        parts.len()
    ))
}

/// The extended protocol: what the chosen phases did to the free direction's standard
/// error, and the paired comparison with the paper protocol under the study's rule.
pub fn protocol(r: &ProtocolResults) -> String {
    let se = |v: Option<f64>| v.map_or("n/a".to_string(), |x| fmt_num(x, 2));
    let f = &r.free_direction_se_mm;
    let resolved: Vec<String> = r
        .comparison
        .iter()
        .filter(|(_, c)| crate::study::statistics::resolved(c.ci95, c.wilcoxon_p))
        .map(|(m, c)| {
            format!(
                "{m} {} ({})",
                signed(c.mean_diff, 2),
                if c.mean_diff < 0.0 { "extended better" } else { "paper better" }
            )
        })
        .collect();
    let closest = r
        .comparison
        .iter()
        .filter(|(_, c)| !crate::study::statistics::resolved(c.ci95, c.wilcoxon_p))
        .min_by(|a, b| a.1.wilcoxon_p.total_cmp(&b.1.wilcoxon_p))
        .map(|(m, c)| {
            format!(
                "{m} {} (95 % CI {} to {}, Wilcoxon p = {})",
                signed(c.mean_diff, 2),
                signed(c.ci95[0], 2),
                signed(c.ci95[1], 2),
                fmt_num(c.wilcoxon_p, 3)
            )
        });
    let verdict = if resolved.is_empty() {
        format!("a tie on all {} quantities", r.comparison.len())
    } else {
        format!("resolved on {} of {}: {}", resolved.len(), r.comparison.len(), resolved.join("; "))
    };
    let closest = closest.map_or(String::new(), |c| format!(" The tie closest to the rule: {c}."));
    let meaning = if resolved.is_empty() {
        " On these tasks, links the data determine track no better than links the anthropometric prior decided."
    } else {
        ""
    };
    format!(
        "Synthetic twin subjects. With the chosen phases ({}) the free direction's standard error without a prior falls from {} to {} mm (index) and from {} to {} mm (thumb): the links the paper's protocol leaves free are determined by the data. Extended Opt. against paper Opt. is {verdict}.{closest}{meaning}",
        r.chosen.join(", "),
        se(f.paper_no_prior.index),
        se(f.extended_no_prior.index),
        se(f.paper_no_prior.thumb),
        se(f.extended_no_prior.thumb)
    )
}

/// The weight search's convergence: how much the last fifth of the draws lowered each
/// digit's best score, at most and in the median over subjects.
pub fn convergence(s: &Summary) -> String {
    let mut parts = Vec::new();
    let mut from = 0;
    for digit in [Digit::Thumb, Digit::Index] {
        let curves: Vec<&Vec<f64>> = s.subjects.iter().map(|x| &x.best_score_by_draw.get(digit).0).collect();
        let n = curves.iter().map(|c| c.len()).max().unwrap_or(0);
        from = n - n / 5;
        let drops: Vec<f64> = curves
            .iter()
            .filter(|c| c.len() > from && from > 0)
            .map(|c| c[from - 1] - c[c.len() - 1])
            .filter(|d| d.is_finite())
            .collect();
        if drops.is_empty() {
            continue;
        }
        let max = drops.iter().copied().fold(0.0f64, f64::max);
        parts.push(format!(
            "{}° in the {digit} searches (median over subjects {}°)",
            fmt_num(max, 2),
            fmt_num(crate::stats::median(&drops).unwrap_or(f64::NAN), 2)
        ));
    }
    if parts.is_empty() {
        return String::new();
    }
    format!(
        "After draw {from} the best score (mean joint MAE) fell by at most {}. Whether the answer to the paper's question hangs on where the search stops is what the solver sweep asks (solver_sweep.md).",
        and_list(&parts)
    )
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

/// The reading under the figure `stem` of [`super::figures`], empty where its caption
/// already says what its numbers show.
pub fn figure(stem: &str, src: &Sources<'_>) -> String {
    let s = src.summary;
    match stem {
        "fig2_linkage_index" | "fig2_linkage_thumb" => {
            "A drawing of the model at one pose with the device file's nominal links, not a result; the paper's Fig. 2 is the same schematic for the Maestro, whose link values it does not publish.".into()
        }
        "fig4_sensitivity" => src.sensitivity.map_or_else(String::new, |x| fig4(x, src.paper)),
        "fig6_weights" => fig6(s, src.paper),
        "fig7_mae_average" => fig7(s),
        "fig8_mae_subjects" => fig8(s),
        "fig9_trajectories" => fig9(s, src.protocol),
        "fig10_pinch" => fig10(s),
        "fig10b_pinch_middle" => fig10b(s),
        "loso_vs_insample" => loso(s),
        "cohorts_avg" => match (src.cohorts, src.paper) {
            (Some(c), Some(p)) => cohorts(c, p),
            _ => String::new(),
        },
        "error_budget" => src.budget.map_or_else(String::new, error_budget),
        "convergence" => convergence(s),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let t = comparison_kind(&all, ComparisonKind::OptEven);
        assert!(t.starts_with("Opt. vs Even: resolved on 1 of 2 quantities"), "{t}");
        assert!(t.contains("the closest: Opt. − Even Index Tip −0.10 mm"), "{t}");
        for c in &mut all {
            c.wilcoxon_p = 0.5;
        }
        let t = comparison_kind(&all, ComparisonKind::OptEven);
        assert!(t.starts_with("Opt. vs Even: a tie on all 2 quantities"), "{t}");
        assert_eq!(comparison_kind(&all, ComparisonKind::LosoEven), "", "no comparison of that kind: no sentence");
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
        let tie = protocol(&protocol_results(0.109));
        assert!(tie.contains("from 22.31 to 6.13 mm (index) and from 15.94 to 3.87 mm (thumb)"), "{tie}");
        assert!(tie.contains("a tie on all 2 quantities"), "{tie}");
        // Equal p: the first in metric order is the closest.
        assert!(tie.contains("closest to the rule: index_mcp_deg 0.18 (95 % CI −0.51 to 1.02"), "{tie}");
        // The same interval with p < 0.05: the one whose CI excludes 0 is resolved.
        let resolved = protocol(&protocol_results(0.016));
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
}
