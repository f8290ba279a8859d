//! What each reading of the report says, as numbers (docs/protocol.md §4): one plain
//! struct per table or figure reading (a *finding*), computed here from the summary, the
//! sensitivity analysis, the extended protocol's results, the variant files and the
//! paper's published file; [`super::reading`] only renders them into words.
//!
//! Every number a reading states is a field of its finding — counts (subjects,
//! quantities, cohorts), ranges, thresholds — so a test can change a field and see the
//! sentence follow; every choice between wordings (which way, resolved or a tie) is decided
//! here and kept as a field too, so the rendering makes no decision on numbers.

use super::published::Published;
use crate::model::Digit;
use crate::stages::sensitivity::Sensitivity;
use crate::stats::pearson;
use crate::study::metrics::{Method, Metric};
use crate::study::protocol_design::ProtocolResults;
use crate::study::statistics::{Comparison, ComparisonKind};
use crate::study::summary::Summary;
use crate::study::variants::{CohortsFile, ErrorBudgetFile, NoSlippageFile};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One comparison kind over the quantities: the resolved comparisons and the tie closest
/// to the rule (none when the only comparison is a tie).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KindFinding {
    pub kind: ComparisonKind,
    /// Quantities compared, and those resolved.
    pub quantities: usize,
    pub resolved_count: usize,
    pub resolved: Vec<Comparison>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest_tie: Option<Comparison>,
}

impl KindFinding {
    /// The comparisons of `kind` in `all`; none when there are none.
    pub fn of(all: &[Comparison], kind: ComparisonKind) -> Option<KindFinding> {
        let cs: Vec<&Comparison> = all.iter().filter(|c| c.comparison == kind).collect();
        if cs.is_empty() {
            return None;
        }
        let resolved: Vec<Comparison> = cs.iter().filter(|c| c.resolved()).map(|c| (*c).clone()).collect();
        let ties: Vec<&&Comparison> = cs.iter().filter(|c| !c.resolved()).collect();
        // The tie that comes closest to the rule, so a reader sees how near it came.
        let nearest = ties.iter().min_by(|x, y| x.wilcoxon_p.total_cmp(&y.wilcoxon_p));
        let alone = resolved.is_empty() && ties.len() == cs.len() && cs.len() == 1;
        Some(KindFinding {
            kind,
            quantities: cs.len(),
            resolved_count: resolved.len(),
            resolved,
            closest_tie: nearest.filter(|_| !alone).map(|c| (**c).clone()),
        })
    }
}

/// Table II's reading.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table2 {
    pub quantities: usize,
    /// How many quantities' Opt. Avg cell is a reduction; the others.
    pub falls: usize,
    pub rises: Vec<Metric>,
    /// The largest and the smallest Opt. Avg reduction (%).
    pub largest: (Metric, f64),
    pub smallest: (Metric, f64),
    /// The quantities whose Opt. Avg interval excludes 0 (and how many), and those whose
    /// interval contains it.
    pub ci_excludes_zero: Vec<Metric>,
    pub ci_excludes_zero_count: usize,
    pub ci_contains_zero: Vec<Metric>,
    /// Per-subject Opt. entries that are negative, of all.
    pub negative_entries: usize,
    pub entries: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opt_even: Option<KindFinding>,
}

/// The cells of the Opt. Avg row: (metric, our %).
fn avg_opt(s: &Summary) -> Vec<(Metric, f64)> {
    Metric::ALL.iter().map(|&k| (k, s.cohort.pct_change.optimal.get(k))).collect()
}

impl Table2 {
    pub fn of(s: &Summary) -> Table2 {
        let cells = avg_opt(s);
        let max = cells.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((Metric::ALL[0], f64::NAN));
        let min = cells.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap_or((Metric::ALL[0], f64::NAN));
        let ci = &s.table2_avg_ci95.optimal;
        let excludes = |k: Metric| {
            let c = ci.get(k);
            c[0] > 0.0 || c[1] < 0.0
        };
        let entries: Vec<f64> =
            s.subjects.iter().flat_map(|x| Metric::ALL.map(|k| x.pct_change.optimal.get(k))).collect();
        Table2 {
            quantities: cells.len(),
            falls: cells.iter().filter(|c| c.1 > 0.0).count(),
            rises: cells.iter().filter(|c| c.1 <= 0.0).map(|c| c.0).collect(),
            largest: max,
            smallest: min,
            ci_excludes_zero: Metric::ALL.into_iter().filter(|&k| excludes(k)).collect(),
            ci_excludes_zero_count: Metric::ALL.into_iter().filter(|&k| excludes(k)).count(),
            ci_contains_zero: Metric::ALL.into_iter().filter(|&k| !excludes(k)).collect(),
            negative_entries: entries.iter().filter(|v| **v < 0.0).count(),
            entries: entries.len(),
            opt_even: KindFinding::of(&s.statistics, ComparisonKind::OptEven),
        }
    }
}

/// Table II beside the paper's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table2VsPaper {
    /// The quantities whose Opt. Avg reduction is larger than the paper's, and the others.
    pub above: Vec<Metric>,
    pub below: Vec<Metric>,
    /// The widest gap: (quantity, twin %, paper %).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub widest: Option<(Metric, f64, f64)>,
    /// The cohort-mean uncalibrated thumb IP MAE [deg] and the baseline's thumb L2.
    pub uncalibrated_thumb_ip_deg: f64,
    pub baseline_thumb_l2: String,
}

impl Table2VsPaper {
    pub fn of(s: &Summary, p: &Published) -> Table2VsPaper {
        let gaps: Vec<(Metric, f64, f64)> =
            avg_opt(s).into_iter().map(|(k, v)| (k, v, p.table2.avg.optimal.get(k))).collect();
        Table2VsPaper {
            above: gaps.iter().filter(|g| g.1 > g.2).map(|g| g.0).collect(),
            below: gaps.iter().filter(|g| g.1 <= g.2).map(|g| g.0).collect(),
            widest: gaps.iter().copied().max_by(|a, b| (a.1 - a.2).abs().total_cmp(&(b.1 - b.2).abs())),
            uncalibrated_thumb_ip_deg: s.cohort.mae.uncalibrated.get(Metric::ThumbIp),
            baseline_thumb_l2: s.settings.baseline_thumb_l2.to_string(),
        }
    }
}

/// A published Avg cell outside the twin's interval: (quantity, paper %, twin low %, twin high %).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Outside {
    pub metric: Metric,
    pub paper: f64,
    pub ci: [f64; 2],
}

/// Per method, how many of the paper's Avg cells lie inside the twin's intervals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvgCiMethod {
    pub method: Method,
    pub inside: usize,
    pub quantities: usize,
    pub outside: Vec<Outside>,
}

/// The Avg row with intervals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AvgCi {
    pub methods: Vec<AvgCiMethod>,
}

impl AvgCi {
    pub fn of(s: &Summary, p: &Published) -> AvgCi {
        let mut methods = Vec::new();
        for (m, paper) in [(Method::Even, &p.table2.avg.even), (Method::Optimal, &p.table2.avg.optimal)] {
            let Some(ci) = s.table2_avg_ci95.get(m) else { continue };
            let outside: Vec<Outside> = Metric::ALL
                .iter()
                .filter(|&&k| {
                    let (c, v) = (ci.get(k), paper.get(k));
                    v.is_finite() && !(c[0] <= v && v <= c[1])
                })
                .map(|&k| Outside { metric: k, paper: paper.get(k), ci: ci.get(k) })
                .collect();
            methods.push(AvgCiMethod {
                method: m,
                inside: Metric::ALL.len() - outside.len(),
                quantities: Metric::ALL.len(),
                outside,
            });
        }
        AvgCi { methods }
    }
}

/// The paired statistics: each comparison kind's verdicts, and the cohort's size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Statistics {
    pub kinds: Vec<KindFinding>,
    pub subjects: usize,
}

impl Statistics {
    pub fn of(s: &Summary) -> Statistics {
        Statistics {
            kinds: ComparisonKind::ALL.into_iter().filter_map(|k| KindFinding::of(&s.statistics, k)).collect(),
            subjects: s.subjects.len(),
        }
    }
}

/// One method's frames that do not close: the total and the subject with the most.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MethodFrames {
    pub method: Method,
    /// None where every frame closed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub not_closed: Option<NotClosed>,
}

/// Frames that do not close with one method: over all subjects, and the subject with the most.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NotClosed {
    pub total: usize,
    pub subject: String,
    pub most: usize,
}

/// Frames that do not close.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FramesNotClosed {
    /// Frames scored over all subjects and both digits.
    pub scored: usize,
    pub methods: Vec<MethodFrames>,
}

impl FramesNotClosed {
    pub fn of(s: &Summary) -> FramesNotClosed {
        let methods = Method::ALL
            .into_iter()
            .map(|m| {
                let per: Vec<(&str, usize)> = s
                    .subjects
                    .iter()
                    .map(|x| {
                        let c = x.scoring.frames_not_closed.get(&m);
                        (x.id.as_str(), c.map_or(0, |c| c.thumb + c.index))
                    })
                    .collect();
                let total = per.iter().map(|p| p.1).sum();
                let not_closed = per.iter().max_by_key(|p| p.1).filter(|p| p.1 > 0).map(|(id, n)| NotClosed {
                    total,
                    subject: id.to_string(),
                    most: *n,
                });
                MethodFrames { method: m, not_closed }
            })
            .collect();
        FramesNotClosed {
            scored: s.subjects.iter().map(|x| x.scoring.frames.thumb + x.scoring.frames.index).sum(),
            methods,
        }
    }
}

/// In-sample vs leave-one-subject-out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Loso {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loso_opt: Option<KindFinding>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loso_even: Option<KindFinding>,
}

impl Loso {
    pub fn of(s: &Summary) -> Loso {
        Loso {
            loso_opt: KindFinding::of(&s.statistics, ComparisonKind::LosoOpt),
            loso_even: KindFinding::of(&s.statistics, ComparisonKind::LosoEven),
        }
    }
}

/// Cohort-mean MAEs: per quantity the method with the lowest, and its MAE [deg | mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CohortMae {
    pub lowest: Vec<(Metric, Method, f64)>,
}

impl CohortMae {
    pub fn of(s: &Summary) -> CohortMae {
        let lowest = Metric::ALL
            .iter()
            .map(|&k| {
                let (m, v) = Method::ALL
                    .iter()
                    .map(|&m| (m, s.cohort.mae.get(m).get(k)))
                    .filter(|x| x.1.is_finite())
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .unwrap_or((Method::Uncalibrated, f64::NAN));
                (k, m, v)
            })
            .collect();
        CohortMae { lowest }
    }
}

/// One link of the sensitivity analysis: its peak deviation and nominal length [mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RankedLink {
    pub link: String,
    pub peak_mm: f64,
    pub nominal_mm: f64,
}

/// What the paper says of its Fig. 4, beside ours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig4Paper {
    pub strongest: Vec<String>,
    pub strongest_up_to_mm: f64,
    pub perturbation_pct: f64,
    pub distal: Vec<String>,
    pub distal_below_mm: f64,
    /// Our rank of each of the paper's strongest links (none: not in our analysis).
    pub our_ranks: Vec<(String, Option<usize>)>,
    /// Our peak of each of the paper's distal links [mm].
    pub our_distal_mm: Vec<(String, f64)>,
}

/// [Fig. 4] The sensitivity ranking.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig4 {
    /// The largest |perturbation| (%).
    pub perturbation_pct: f64,
    /// The links by peak deviation, largest first.
    pub ranked: Vec<RankedLink>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub paper: Option<Fig4Paper>,
    /// The device's longest links, longest first (as many as [`Fig4::LONGEST`]).
    pub longest: Vec<String>,
    /// Spearman's rank correlation of deviation with nominal length; its value for a ranking
    /// that is the lengths'.
    pub rho: f64,
    pub rho_same_order: f64,
    /// Samples that did not close, and the perturbations (%) at which they occurred.
    pub not_closed: usize,
    pub not_closed_at_pct: Vec<f64>,
}

impl Fig4 {
    /// How many of the longest links the reading names.
    pub const LONGEST: usize = 3;

    pub fn of(sens: &Sensitivity, p: Option<&Published>) -> Fig4 {
        let peak =
            |l: &crate::stages::sensitivity::LinkCurve| l.points.iter().map(|q| q.max_mm).fold(f64::NAN, f64::max);
        let mut ranked: Vec<(RankedLink, usize)> = sens
            .links
            .iter()
            .map(|l| {
                let r = RankedLink { link: l.link.clone(), peak_mm: peak(l), nominal_mm: l.nominal_mm.abs() };
                (r, l.points.iter().map(|q| q.not_closed).sum())
            })
            .collect();
        ranked.sort_by(|a, b| b.0.peak_mm.total_cmp(&a.0.peak_mm));
        let not_closed = ranked.iter().map(|r| r.1).sum();
        let ranked: Vec<RankedLink> = ranked.into_iter().map(|r| r.0).collect();
        let rho = spearman(
            &ranked.iter().map(|r| r.peak_mm).collect::<Vec<_>>(),
            &ranked.iter().map(|r| r.nominal_mm).collect::<Vec<_>>(),
        );
        let mut at: Vec<f64> = sens
            .links
            .iter()
            .flat_map(|l| l.points.iter().filter(|q| q.not_closed > 0).map(|q| q.perturbation_pct))
            .collect();
        at.sort_by(f64::total_cmp);
        at.dedup();
        let mut by_length: Vec<&RankedLink> = ranked.iter().collect();
        by_length.sort_by(|a, b| b.nominal_mm.total_cmp(&a.nominal_mm));
        let paper = p.filter(|p| !p.figures.fig4_strongest.is_empty()).map(|p| {
            let f = &p.figures;
            Fig4Paper {
                strongest: f.fig4_strongest.clone(),
                strongest_up_to_mm: f.fig4_strongest_up_to_mm,
                perturbation_pct: f.fig4_perturbation_pct,
                distal: f.fig4_distal.clone(),
                distal_below_mm: f.fig4_distal_below_mm,
                our_ranks: f
                    .fig4_strongest
                    .iter()
                    .map(|l| (l.clone(), ranked.iter().position(|r| &r.link == l).map(|i| i + 1)))
                    .collect(),
                our_distal_mm: f
                    .fig4_distal
                    .iter()
                    .map(|l| (l.clone(), ranked.iter().find(|r| &r.link == l).map_or(f64::NAN, |r| r.peak_mm)))
                    .collect(),
            }
        });
        Fig4 {
            perturbation_pct: sens.settings.perturbations_pct.iter().fold(0.0_f64, |a, b| a.max(b.abs())),
            longest: by_length.iter().take(Self::LONGEST).map(|r| r.link.clone()).collect(),
            ranked,
            paper,
            rho,
            rho_same_order: 1.0,
            not_closed,
            not_closed_at_pct: at,
        }
    }
}

/// Spearman's rank correlation of two equally long samples: the Pearson correlation of
/// their ranks (ties get their order of appearance); NaN when either is constant.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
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
pub fn top_two(mean: &[f64]) -> Vec<String> {
    let mut idx: Vec<usize> = (0..mean.len()).collect();
    idx.sort_by(|&i, &j| mean[j].total_cmp(&mean[i]));
    idx.into_iter().take(2).map(|i| format!("w{}", i + 1)).collect()
}

/// How the subjects' weight profiles agree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Profile {
    /// Mean pairwise correlation ≥ [`Fig6::SHARED`].
    Shared,
    /// Positive but below it.
    Inconsistent,
    /// Zero or negative.
    None,
}

/// One digit of Fig. 6.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig6Digit {
    pub digit: Digit,
    pub agreement: f64,
    pub profile: Profile,
    pub highest: Vec<String>,
    /// The paper's highest mean weights (empty: not given).
    pub paper_highest: Vec<String>,
}

/// [Fig. 6] The weight profiles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig6 {
    pub digits: Vec<Fig6Digit>,
    pub any_shared: bool,
    /// Opt. − Even ties, of all Opt. − Even comparisons.
    pub ties: usize,
    pub comparisons: usize,
}

impl Fig6 {
    /// The mean correlation from which the subjects share a profile.
    pub const SHARED: f64 = 0.5;

    pub fn of(s: &Summary, p: Option<&Published>) -> Fig6 {
        let digits: Vec<Fig6Digit> = s
            .weights
            .iter()
            .into_iter()
            .map(|(digit, w)| {
                let r = profile_agreement(&w.per_subject);
                let profile = if r >= Self::SHARED {
                    Profile::Shared
                } else if r > 0.0 {
                    Profile::Inconsistent
                } else {
                    Profile::None
                };
                let paper_highest = p.map_or_else(Vec::new, |p| {
                    if digit == Digit::Thumb {
                        p.figures.fig6_thumb_highest.clone()
                    } else {
                        p.figures.fig6_index_highest.clone()
                    }
                });
                Fig6Digit { digit, agreement: r, profile, highest: top_two(&w.mean), paper_highest }
            })
            .collect();
        let opt_even = || s.statistics.iter().filter(|c| c.comparison == ComparisonKind::OptEven);
        Fig6 {
            any_shared: digits.iter().any(|d| d.profile == Profile::Shared),
            digits,
            ties: opt_even().filter(|c| !c.resolved()).count(),
            comparisons: opt_even().count(),
        }
    }
}

/// [Fig. 7] The methods' order per quantity.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig7 {
    pub quantities: usize,
    /// Quantities on which both calibrations lie below the uncalibrated model.
    pub both_below_uncalibrated: usize,
    /// Quantities on which the Opt. cohort mean lies below the Even one.
    pub opt_below_even: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub opt_even: Option<KindFinding>,
}

impl Fig7 {
    pub fn of(s: &Summary) -> Fig7 {
        let mae = &s.cohort.mae;
        Fig7 {
            quantities: Metric::ALL.len(),
            both_below_uncalibrated: Metric::ALL
                .iter()
                .filter(|&&k| {
                    let u = mae.uncalibrated.get(k);
                    [Method::Even, Method::Optimal].iter().all(|&m| mae.get(m).get(k) < u)
                })
                .count(),
            opt_below_even: Metric::ALL.iter().filter(|&&k| mae.optimal.get(k) < mae.even.get(k)).count(),
            opt_even: KindFinding::of(&s.statistics, ComparisonKind::OptEven),
        }
    }
}

/// [Fig. 8] Per quantity, the subjects in whom one method beats another.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig8 {
    pub subjects: usize,
    pub opt_below_even: Vec<(Metric, usize)>,
    pub adaptive_below_opt: Vec<(Metric, usize)>,
}

impl Fig8 {
    pub fn of(s: &Summary) -> Fig8 {
        // Per quantity, the subjects in whom method `a` has a lower MAE than method `b`.
        let wins = |a: Method, b: Method| -> Vec<(Metric, usize)> {
            Metric::ALL
                .iter()
                .map(|&k| (k, s.subjects.iter().filter(|x| x.mae.get(a).get(k) < x.mae.get(b).get(k)).count()))
                .collect()
        };
        Fig8 {
            subjects: s.subjects.len(),
            opt_below_even: wins(Method::Optimal, Method::Even),
            adaptive_below_opt: wins(Method::Adaptive, Method::Optimal),
        }
    }
}

/// One panel of Fig. 9: the peaks [deg] and the estimate closest to the mocap.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TracePanel {
    pub digit: Digit,
    pub joint: String,
    pub trial: String,
    pub mocap_peak_deg: f64,
    pub opt_peak_deg: f64,
    pub closest: Method,
    /// The closest estimate's mean |error| [deg].
    pub error_deg: f64,
}

/// The extended protocol's answer to the PIP under-reach.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipExtended {
    /// The index free direction's standard error, paper and extended protocol [mm].
    pub paper_se_mm: f64,
    pub extended_se_mm: f64,
    /// The cohort's index PIP MAE, paper and extended protocol [deg], and the verdict.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pip_mae_deg: Option<(f64, f64, bool)>,
}

/// The calibrated index PIP falling short of the mocap's peak.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipUnderReach {
    pub mocap_peak_deg: f64,
    pub opt_peak_deg: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub extended: Option<PipExtended>,
}

/// [Fig. 9] The trajectories.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig9 {
    pub subject: String,
    pub panels: Vec<TracePanel>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pip: Option<PipUnderReach>,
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

impl Fig9 {
    /// The PIP under-reaches when its calibrated peak falls short of the mocap's by more
    /// than this fraction of the mocap's.
    pub const UNDER_REACH: f64 = 0.2;

    pub fn of(s: &Summary, protocol: Option<&ProtocolResults>) -> Fig9 {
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
                    panels.push(TracePanel {
                        digit: t.task.digit(),
                        joint: j.joint.clone(),
                        trial: t.trial.clone(),
                        mocap_peak_deg: mp,
                        opt_peak_deg: op,
                        closest: m,
                        error_deg: d,
                    });
                }
            }
        }
        let pip = pip.filter(|(mp, op)| mp - op > Self::UNDER_REACH * mp.abs()).map(|(mp, op)| {
            let extended = protocol.and_then(|r| {
                let f = &r.free_direction_se_mm;
                let (Some(paper), Some(ext)) = (f.paper_no_prior.index, f.extended_no_prior.index) else {
                    return None;
                };
                let pip_mae_deg = r
                    .comparison
                    .get(&Metric::IndexPip)
                    .map(|c| (c.paper_opt, c.extended_opt, crate::study::statistics::resolved(c.ci95, c.wilcoxon_p)));
                Some(PipExtended { paper_se_mm: paper, extended_se_mm: ext, pip_mae_deg })
            });
            PipUnderReach { mocap_peak_deg: mp, opt_peak_deg: op, extended }
        });
        Fig9 { subject: s.trajectories.subject.clone(), panels, pip }
    }
}

/// [Fig. 10a] The pinch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Fig10 {
    /// The summary records no pinch gesture.
    NoGesture,
    /// A tip distance is missing.
    MissingDistance,
    Pinch {
        subject: String,
        /// Thumb–index tip distances [mm].
        mocap_mm: f64,
        uncalibrated_mm: f64,
        calibrated_mm: f64,
        /// |share of the uncalibrated gap closed| (%), and whether it closes (or widens).
        closed_pct: f64,
        closes: bool,
        /// The calibrated gap is still more than [`Fig10::OPEN`] times the mocap's (at least 1 mm).
        still_open: bool,
    },
}

impl Fig10 {
    pub const OPEN: f64 = 2.0;

    pub fn of(s: &Summary) -> Fig10 {
        let Some(g) = &s.pinch_gesture else { return Fig10::NoGesture };
        let (m, u, c) = (g.mocap.tip_distance_mm, g.uncalibrated.tip_distance_mm, g.calibrated.tip_distance_mm);
        let (Some(m), Some(u), Some(c)) = (m, u, c) else { return Fig10::MissingDistance };
        Fig10::Pinch {
            subject: g.subject.clone(),
            mocap_mm: m,
            uncalibrated_mm: u,
            calibrated_mm: c,
            closed_pct: (100.0 * (u - c) / u).abs(),
            closes: c < u,
            still_open: c > Self::OPEN * m.max(1.0),
        }
    }
}

/// [Fig. 10b] The middle finger in the pinch: thumb–middle tip distances [mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Fig10b {
    pub uncalibrated_mm: f64,
    pub calibrated_mm: f64,
}

impl Fig10b {
    pub fn of(s: &Summary) -> Option<Fig10b> {
        let g = s.pinch_gesture.as_ref()?;
        let tip = |h: &crate::study::summary::PinchHand, d: Digit| h.digits_mm.get(&d).map(|p| p[3]);
        let dist = |h: &crate::study::summary::PinchHand| match (tip(h, Digit::Thumb), tip(h, Digit::Middle)) {
            (Some(a), Some(b)) => ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt(),
            _ => f64::NAN,
        };
        Some(Fig10b { uncalibrated_mm: dist(&g.uncalibrated), calibrated_mm: dist(&g.calibrated) })
    }
}

/// The baseline's thumb L2: per choice, the uncalibrated thumb IP MAE [deg] and the Opt.
/// Avg reduction (%).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Baselines {
    pub choices: Vec<(String, f64, f64)>,
}

impl Baselines {
    pub fn of(s: &Summary) -> Baselines {
        let c = &s.cohort_scoring;
        let ip = Metric::ThumbIp;
        let choices = c
            .uncalibrated_by_thumb_l2
            .iter()
            .map(|(k, m)| {
                let pct = c.optimal_pct_change_by_thumb_l2.get(k).map_or(f64::NAN, |p| p.get(ip));
                (k.to_string(), m.get(ip), pct)
            })
            .collect();
        Baselines { choices }
    }
}

/// During motion only: the quantities whose Opt. reduction changes sign, with the
/// all-frames and the motion reduction (%).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MaeMotion {
    pub flipped: Vec<(Metric, f64, f64)>,
}

impl MaeMotion {
    pub fn of(s: &Summary) -> MaeMotion {
        let motion = &s.cohort_scoring.optimal_pct_change_motion;
        let all = &s.cohort.pct_change.optimal;
        MaeMotion {
            flipped: Metric::ALL
                .iter()
                .filter(|&&k| (motion.get(k) < 0.0) != (all.get(k) < 0.0))
                .map(|&k| (k, all.get(k), motion.get(k)))
                .collect(),
        }
    }
}

/// One digit's identifiability over subjects.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IdentDigit {
    pub digit: Digit,
    pub condition: [f64; 2],
    /// Subjects with near-null directions, of all.
    pub near_null: usize,
    pub subjects: usize,
    /// The most frequent correlated pair and in how many subjects.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub top_pair: Option<(String, usize)>,
}

/// Identifiability.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Identifiability {
    pub digits: Vec<IdentDigit>,
}

impl Identifiability {
    pub fn of(s: &Summary) -> Identifiability {
        let digits = [Digit::Thumb, Digit::Index]
            .into_iter()
            .map(|digit| {
                let ids: Vec<&crate::study::summary::IdentifiabilitySummary> =
                    s.subjects.iter().map(|x| x.identifiability.get(digit)).collect();
                let conds: Vec<f64> = ids.iter().filter_map(|i| i.condition_number).collect();
                let mut pairs: BTreeMap<String, usize> = BTreeMap::new();
                for i in &ids {
                    for p in &i.correlated_pairs {
                        *pairs.entry(format!("{}–{}", p.a, p.b)).or_default() += 1;
                    }
                }
                IdentDigit {
                    digit,
                    condition: [
                        conds.iter().copied().fold(f64::NAN, f64::min),
                        conds.iter().copied().fold(f64::NAN, f64::max),
                    ],
                    near_null: ids.iter().filter(|i| !i.near_null.is_empty()).count(),
                    subjects: ids.len(),
                    top_pair: pairs.iter().max_by_key(|p| *p.1).map(|(k, n)| (k.clone(), *n)),
                }
            })
            .collect();
        Identifiability { digits }
    }
}

/// Synchronisation: trials per method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sync {
    pub methods: Vec<(String, usize)>,
}

impl Sync {
    pub fn of(s: &Summary) -> Sync {
        let mut by: BTreeMap<&str, usize> = BTreeMap::new();
        for x in &s.subjects {
            for r in &x.sync {
                *by.entry(r.method.as_str()).or_default() += 1;
            }
        }
        Sync { methods: by.into_iter().map(|(m, n)| (m.to_string(), n)).collect() }
    }
}

/// One quantity over several cohorts: the Opt. Avg range (%) and the cohorts with Opt.
/// above Even.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CohortRange {
    pub metric: Metric,
    pub range: [f64; 2],
    pub opt_above_even: usize,
}

/// Several twin cohorts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cohorts {
    pub cohorts: usize,
    /// Subjects per cohort (the study's cohort size; the cohorts differ only in the seed).
    pub subjects: usize,
    pub ranges: Vec<CohortRange>,
    /// The quantities whose paper value lies within the cohorts' range.
    pub paper_inside: Vec<Metric>,
}

impl Cohorts {
    pub fn of(c: &CohortsFile, p: &Published, s: &Summary) -> Cohorts {
        let mut paper_inside = Vec::new();
        let ranges = Metric::ALL
            .iter()
            .map(|&k| {
                let v: Vec<f64> = c.cohorts.iter().map(|x| x.avg_percent_change.optimal.get(k)).collect();
                let lo = v.iter().copied().fold(f64::NAN, f64::min);
                let hi = v.iter().copied().fold(f64::NAN, f64::max);
                let paper = p.table2.avg.optimal.get(k);
                if lo <= paper && paper <= hi {
                    paper_inside.push(k);
                }
                let above = c
                    .cohorts
                    .iter()
                    .filter(|x| x.avg_percent_change.optimal.get(k) > x.avg_percent_change.even.get(k))
                    .count();
                CohortRange { metric: k, range: [lo, hi], opt_above_even: above }
            })
            .collect();
        Cohorts { cohorts: c.cohorts.len(), subjects: s.subjects.len(), ranges, paper_inside }
    }
}

/// The error budget: the Opt. MAE floor with no unmodelled error, and per quantity the
/// source whose removal lowers the Opt. MAE most, by how much [deg | mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorBudget {
    pub floor: Vec<(Metric, f64)>,
    pub limits: Vec<(Metric, String, f64)>,
}

impl ErrorBudget {
    pub fn of(b: &ErrorBudgetFile) -> Option<ErrorBudget> {
        let opt = |name: &str| {
            b.variants.iter().find(|v| v.name == name).and_then(|v| v.cohort_mean_mae.get(&Method::Optimal))
        };
        let (Some(all), Some(none)) = (opt("all"), opt("none")) else { return None };
        let limits = Metric::ALL
            .iter()
            .filter_map(|&k| {
                b.variants
                    .iter()
                    .filter(|v| v.name.starts_with("no_"))
                    .filter_map(|v| {
                        v.cohort_mean_mae
                            .get(&Method::Optimal)
                            .map(|m| (v.name.trim_start_matches("no_"), all.get(k) - m.get(k)))
                    })
                    .max_by(|a, c| a.1.total_cmp(&c.1))
                    .map(|(src, gain)| (k, src.to_string(), gain))
            })
            .collect();
        Some(ErrorBudget { floor: Metric::ALL.iter().map(|&k| (k, none.get(k))).collect(), limits })
    }
}

/// The adaptive filter with slippage off: the worst change against the bound [deg | mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NoSlippage {
    pub worst_change: f64,
    pub bound: f64,
    pub within_bound: bool,
}

impl NoSlippage {
    pub fn of(f: &NoSlippageFile) -> NoSlippage {
        NoSlippage { worst_change: f.worst_change, bound: f.bound, within_bound: f.within_bound }
    }
}

/// One digit of the adaptive guard: shares of its frames (%) and the trials held throughout.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GuardDigit {
    pub digit: Digit,
    pub frames: usize,
    pub followed_pct: f64,
    pub held_no_change_pct: f64,
    pub held_unexplained_pct: f64,
    pub held_throughout: usize,
    pub trials: usize,
}

/// The largest v1 offset at a trial's end [mm], and where.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LargestOffset {
    pub offset_mm: f64,
    pub subject: String,
    pub digit: Digit,
    pub trial: String,
}

/// The adaptive filter's guard.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveGuard {
    pub digits: Vec<GuardDigit>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub largest: Option<LargestOffset>,
}

impl AdaptiveGuard {
    pub fn of(s: &Summary) -> Option<AdaptiveGuard> {
        let mut digits = Vec::new();
        let mut largest: Option<LargestOffset> = None;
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
            digits.push(GuardDigit {
                digit,
                frames,
                followed_pct: share(&|t| t.followed),
                held_no_change_pct: share(&|t| t.held_no_change),
                held_unexplained_pct: share(&|t| t.held_unexplained),
                held_throughout: trials.iter().filter(|(_, t)| t.followed == 0).count(),
                trials: trials.len(),
            });
            for (id, t) in &trials {
                let r = t.offset_mm[0].hypot(t.offset_mm[1]);
                if largest.as_ref().is_none_or(|m| r > m.offset_mm) {
                    largest =
                        Some(LargestOffset { offset_mm: r, subject: id.to_string(), digit, trial: t.trial.clone() });
                }
            }
        }
        (!digits.is_empty()).then_some(AdaptiveGuard { digits, largest })
    }
}

/// Observability of the links from the redundant residuals, medians over subjects [mm].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdaptiveObservability {
    /// The window length [s].
    pub window_s: f64,
    /// The range over rows of v1's worst-determined direction's sd.
    pub v1_worst_mm: [f64; 2],
    /// "Determined" means an sd below this.
    pub determined_below_mm: f64,
    /// Every row determines v1's worst direction.
    pub v1_determined: bool,
    /// The range over rows of the number of directions determined.
    pub directions_determined: [usize; 2],
    /// The range of the next direction's sd during motion and at rest.
    pub next_motion_mm: [f64; 2],
    pub next_rest_mm: [f64; 2],
}

impl AdaptiveObservability {
    /// The standard deviation below which a direction counts as determined [mm].
    pub const DETERMINED_BELOW_MM: f64 = 1.0;

    pub fn of(s: &Summary) -> Option<AdaptiveObservability> {
        let rows = super::adaptive::observability_rows(s);
        if rows.is_empty() {
            return None;
        }
        let below = Self::DETERMINED_BELOW_MM;
        let range = |v: &[f64]| {
            [v.iter().copied().fold(f64::INFINITY, f64::min), v.iter().copied().fold(f64::NEG_INFINITY, f64::max)]
        };
        let worst: Vec<f64> = rows.iter().map(|r| r.v1_sd_mm[1]).collect();
        let determined: Vec<usize> = rows.iter().map(|r| r.all_sd_mm.iter().filter(|&&v| v < below).count()).collect();
        let next = |phase: &str| -> Vec<f64> {
            rows.iter()
                .filter(|r| r.phase == phase)
                .map(|r| r.all_sd_mm.iter().copied().find(|&v| v >= below).unwrap_or(f64::INFINITY))
                .collect()
        };
        Some(AdaptiveObservability {
            window_s: crate::study::adaptive::WINDOW_S,
            v1_worst_mm: range(&worst),
            determined_below_mm: below,
            v1_determined: worst.iter().all(|&v| v < below),
            directions_determined: [
                determined.iter().min().copied().unwrap_or(0),
                determined.iter().max().copied().unwrap_or(0),
            ],
            next_motion_mm: range(&next("motion")),
            next_rest_mm: range(&next("rest")),
        })
    }
}

/// One number of the paper's text beside ours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClaimLine {
    pub what: String,
    pub unit: String,
    pub ours: f64,
    pub paper: f64,
    /// Ours − the paper's.
    pub difference: f64,
}

/// The paper's text numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperClaims {
    pub claims: Vec<ClaimLine>,
    pub count: usize,
    /// Numbers where ours is below the paper's, and above.
    pub below: usize,
    pub above: usize,
}

impl PaperClaims {
    pub fn of(s: &Summary, p: &Published, published_path: &std::path::Path) -> crate::error::Result<PaperClaims> {
        let mut claims = Vec::new();
        let (mut below, mut above) = (0, 0);
        for c in &p.claims {
            let ours = c.ours(s, published_path)?;
            if ours < c.paper {
                below += 1;
            } else if ours > c.paper {
                above += 1;
            }
            claims.push(ClaimLine {
                what: c.what.clone(),
                unit: c.unit.clone(),
                ours,
                paper: c.paper,
                difference: ours - c.paper,
            });
        }
        Ok(PaperClaims { count: claims.len(), claims, below, above })
    }
}

/// The extended protocol's verdict on one quantity: (quantity, extended − paper, CI, p).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProtocolTie {
    pub metric: Metric,
    pub mean_diff: f64,
    pub ci95: [f64; 2],
    pub wilcoxon_p: f64,
}

/// The extended protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    pub chosen: Vec<String>,
    /// The free direction's standard error without a prior [mm]: paper index, extended
    /// index, paper thumb, extended thumb.
    pub free_se_mm: [Option<f64>; 4],
    pub quantities: usize,
    /// The resolved quantities (and how many) with their mean difference (extended − paper).
    pub resolved: Vec<(Metric, f64)>,
    pub resolved_count: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closest_tie: Option<ProtocolTie>,
}

impl Protocol {
    pub fn of(r: &ProtocolResults) -> Protocol {
        let f = &r.free_direction_se_mm;
        let is_resolved = |c: &crate::study::protocol_design::MetricComparison| {
            crate::study::statistics::resolved(c.ci95, c.wilcoxon_p)
        };
        Protocol {
            chosen: r.chosen.clone(),
            free_se_mm: [
                f.paper_no_prior.index,
                f.extended_no_prior.index,
                f.paper_no_prior.thumb,
                f.extended_no_prior.thumb,
            ],
            quantities: r.comparison.len(),
            resolved: r.comparison.iter().filter(|(_, c)| is_resolved(c)).map(|(m, c)| (*m, c.mean_diff)).collect(),
            resolved_count: r.comparison.values().filter(|c| is_resolved(c)).count(),
            closest_tie: r
                .comparison
                .iter()
                .filter(|(_, c)| !is_resolved(c))
                .min_by(|a, b| a.1.wilcoxon_p.total_cmp(&b.1.wilcoxon_p))
                .map(|(m, c)| ProtocolTie {
                    metric: *m,
                    mean_diff: c.mean_diff,
                    ci95: c.ci95,
                    wilcoxon_p: c.wilcoxon_p,
                }),
        }
    }
}

/// The weight search's convergence: after draw `from`, per digit the largest and the median
/// drop of the best score over subjects [deg].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Convergence {
    pub from_draw: usize,
    pub digits: Vec<(Digit, f64, f64)>,
}

impl Convergence {
    /// The last fifth of the draws: from draw `n − n / TAIL`.
    pub const TAIL: usize = 5;

    pub fn of(s: &Summary) -> Option<Convergence> {
        let mut digits = Vec::new();
        let mut from = 0;
        for digit in [Digit::Thumb, Digit::Index] {
            let curves: Vec<&Vec<f64>> = s.subjects.iter().map(|x| &x.best_score_by_draw.get(digit).0).collect();
            let n = curves.iter().map(|c| c.len()).max().unwrap_or(0);
            from = n - n / Self::TAIL;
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
            digits.push((digit, max, crate::stats::median(&drops).unwrap_or(f64::NAN)));
        }
        (!digits.is_empty()).then_some(Convergence { from_draw: from, digits })
    }
}
