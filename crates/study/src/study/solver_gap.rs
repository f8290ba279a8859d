//! Where the solver stopped versus where the minimum is: the paper's
//! configuration (`pipelines/paper-exact.toml`: fminunc-like BFGS, no prior, one 1/N)
//! beside the minimum of the *same* cost, found by the Levenberg–Marquardt solver with
//! the pipeline's LM tolerances from the same nominal start.
//!
//! Hypothesis under test: a quasi-Newton solver with fminunc's default tolerances stops
//! short of the minimum (≈ 3 % above it on an index problem, measured with Octave
//! `fminunc` and SciPy BFGS) in the free valley of the links (index `x2 − x3`, thumb
//! `x1 + x2`, docs/protocol.md §3), so under the paper's configuration the weights act through
//! *where the solver stops* as well as through the cost.
//!
//! `exocal solver-gap --build B --pipeline P --search S --average A --out F` reads the
//! search's per-draw stopping points (`draw_costs`, `draw_links_mm`) and for every draw
//! and for the even and the averaged optimal weights:
//! - solves the same cost to its minimum (LM); a draw *stopped short* when its cost is
//!   above that minimum by more than 1 % ([`STOPPED_SHORT_REL`]);
//! - places both points on the free direction ([`free_coordinate`]). Without a prior the
//!   minimum may wander along the valley or not exist (the thumb's): a minimum counts as
//!   *finite* only when LM converged and every link is within [`FINITE_LINK_MM`] of 0;
//!   otherwise it is reported as not finite, with the coordinate LM had reached (never NaN);
//! - scores both (the search's score) and, for even and optimal weights, computes the
//!   validation MAEs at both, so the paper-exact Opt − Even gap splits into the part that
//!   stays at the minimum and the part due to where the solver stopped, per subject
//!   (paired) with [`PairedDiff`].
//!
//! The twin is a synthetic stand-in for human subjects; no stage reads its `truth/`.

use super::average::AverageResults;
use super::evaluate::{self, SCORED_DIGITS};
use super::load::{check_subject, l2_for, select};
use super::metrics::{Metric, Metrics};
use super::results::SearchResults;
use super::search::draw_weights;
use crate::calibrate::{problem::n_terms, DigitInput};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::{Digit, DigitKind, DigitModel};
use crate::protocol::SubjectData;
use crate::settings::Pipeline;
use crate::settings::{CalibrationSettings, SolverMethod};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// A stopping point whose cost is above the minimum by more than this (relative) stopped short.
pub const STOPPED_SHORT_REL: f64 = 0.01;
/// A minimum with any |link| beyond this \[mm\] is not a finite minimum of a hand.
pub const FINITE_LINK_MM: f64 = 500.0;

/// The free direction of a digit kind's links (docs/protocol.md §3) and its name.
pub fn free_direction(kind: DigitKind) -> &'static str {
    match kind {
        DigitKind::Finger => "x2 − x3",
        DigitKind::Thumb => "x1 + x2",
    }
}

/// Position along the free direction \[mm\]: index `x2 − x3`, thumb `x1 + x2`.
pub fn free_coordinate(kind: DigitKind, links: &[f64]) -> f64 {
    match kind {
        DigitKind::Finger => links[2] - links[4],
        DigitKind::Thumb => links[0] + links[2],
    }
}

/// Mean, spread and 95 % interval of per-subject paired differences.
///
/// `ci95` is the subject-bootstrap percentile interval of the mean, the same method (and
/// seeding: the study seed, a stream per named quantity) as every interval of
/// `study::statistics`; `tie` is true unless the difference is resolved by the rule of
/// `statistics::resolved` (interval excludes 0 and Wilcoxon p < 0.05).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PairedDiff {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation of the differences (0 for n < 2).
    pub sd: f64,
    pub ci95: [f64; 2],
    pub tie: bool,
    /// Wilcoxon signed-rank test, two-sided (exact for small n), as in `study::statistics`:
    /// with 7 subjects the percentile bootstrap is narrow (it ignores the t quantile), so
    /// the report shows this beside the interval.
    #[serde(default)]
    pub wilcoxon_p: f64,
}

impl PairedDiff {
    /// From the per-subject differences (non-finite entries are left out), with `resamples`
    /// bootstrap resamples of the stream `name` of `seed`.
    pub fn of(seed: u64, resamples: usize, name: &str, d: &[f64]) -> PairedDiff {
        let v: Vec<f64> = d.iter().copied().filter(|x| x.is_finite()).collect();
        let n = v.len();
        let mean = if n > 0 { v.iter().sum::<f64>() / n as f64 } else { 0.0 };
        let sd = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
        let ci = super::statistics::bootstrap_ci(seed, name, n, resamples, |idx| {
            idx.iter().map(|&i| v[i]).sum::<f64>() / idx.len() as f64
        });
        // Fewer than two subjects: no interval; written as the mean on both sides, a tie.
        let (ci95, tie) = if n < 2 || !(ci[0].is_finite() && ci[1].is_finite()) {
            ([mean, mean], true)
        } else {
            (ci, !super::statistics::resolved(ci, super::statistics::wilcoxon_p(&v)))
        };
        PairedDiff { n, mean, sd, ci95, tie, wilcoxon_p: super::statistics::wilcoxon_p(&v) }
    }
}

/// One calibration at the stopping point and at the minimum of the same cost.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct StopVsMin {
    /// Cost where the configured solver stopped and at the LM minimum \[rad²\].
    pub cost_stop: f64,
    pub cost_min: f64,
    /// `cost_stop > (1 + 1 %)·cost_min`.
    pub stopped_short: bool,
    /// Position along the free direction \[mm\].
    pub free_stop_mm: f64,
    pub free_min_mm: f64,
    /// Whether the minimum is finite (LM converged, every |link| ≤ [`FINITE_LINK_MM`]).
    pub min_finite: bool,
    /// Search score \[deg\] at both.
    pub score_stop_deg: f64,
    pub score_min_deg: f64,
}

/// Even or optimal weights of one subject and digit, at the stop and at the minimum.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MethodGap {
    pub weights: Vec<f64>,
    pub at: StopVsMin,
    pub links_stop_mm: Vec<f64>,
    pub links_min_mm: Vec<f64>,
    /// Validation errors (joint MAE deg, tip mm) at both.
    pub errors_stop: evaluate::DigitErrors,
    pub errors_min: evaluate::DigitErrors,
    pub termination_stop: String,
    pub termination_min: String,
}

/// One subject and digit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DigitGap {
    /// Every draw of the search.
    pub draws: Vec<StopVsMin>,
    pub even: MethodGap,
    pub optimal: MethodGap,
}

/// One subject.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SubjectGap {
    pub subject: String,
    pub digits: BTreeMap<Digit, DigitGap>,
}

/// Cohort summary of one digit over all draws.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DigitDrawSummary {
    pub free_direction: String,
    pub draws: usize,
    pub stopped_short: usize,
    /// Median relative excess `cost_stop/cost_min − 1` over the draws.
    pub median_excess: f64,
    /// Draws whose minimum is not finite.
    pub min_not_finite: usize,
    /// Median and range of the free coordinate at the stops and at the (finite) minima \[mm\].
    pub free_stop_mm: [f64; 3],
    pub free_min_mm: [f64; 3],
    /// Across-draw standard deviation of the score, averaged over subjects \[deg\]: how
    /// much the weights move the score at the stop and at the minimum.
    pub score_sd_stop_deg: f64,
    pub score_sd_min_deg: f64,
}

/// The Opt − Even gap of one quantity split into the part at the minimum and the
/// solver's part, per subject paired (negative = optimal weights better).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct GapSplit {
    /// The quantity (written as its key, `thumb_mcp_deg` …).
    pub metric: Metric,
    /// Opt − Even where the solver stopped (the paper-exact run's gap).
    pub at_stop: PairedDiff,
    /// Opt − Even with the same weights solved to the minimum.
    pub at_min: PairedDiff,
    /// The difference: the part due to where the solver stopped.
    pub solver_part: PairedDiff,
}

/// The stage's output.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SolverGapResults {
    pub pipeline: String,
    pub solver: String,
    pub reference: String,
    pub subjects: Vec<SubjectGap>,
    pub by_digit: BTreeMap<Digit, DigitDrawSummary>,
    pub gap: Vec<GapSplit>,
    /// Wall time of the stage (s); not written (the make timing line has it), so the file
    /// is a function of its inputs only.
    #[serde(skip_serializing, default)]
    pub wall_time_s: f64,
}

/// `[median, min, max]` of the finite values; zeros when there are none.
fn median_range(v: Vec<f64>) -> [f64; 3] {
    let Some(med) = crate::stats::median(&v) else {
        return [0.0; 3];
    };
    let finite = v.iter().copied().filter(|x| x.is_finite());
    [med, finite.clone().fold(f64::INFINITY, f64::min), finite.fold(f64::NEG_INFINITY, f64::max)]
}

/// The spread of a quantity over draws: the sample SD, 0 for fewer than two draws.
fn sd(v: &[f64]) -> f64 {
    crate::stats::sample_sd(v).unwrap_or(0.0)
}

/// The reference solve: the same problem, LM to the minimum.
fn reference_settings(cal: &CalibrationSettings) -> CalibrationSettings {
    let mut s = cal.clone();
    s.solver.method = SolverMethod::Lm;
    s
}

/// One reference solve: links, cost, termination, finite.
type Minimum = (Vec<f64>, f64, String, bool);

/// Reference minima already solved, shared by the analyses of several configurations
/// whose costs are the same (the solver sweep: every paper-exact variant changes only the
/// solver, so all of them share the minima of the paper's cost). Keyed by the reference
/// settings with the BFGS options left out (LM does not read them), the subject, the digit
/// and the weights' bits; the solve is deterministic, so a cached minimum is the one a new
/// solve would find, and results do not depend on the cache.
#[derive(Default)]
pub struct MinimumCache {
    solved: std::sync::Mutex<std::collections::HashMap<MinimumKey, Minimum>>,
}

/// What a reference minimum depends on: the solver configuration, subject, digit and the
/// weights' bits.
type MinimumKey = (String, String, Digit, Vec<u64>);

impl MinimumCache {
    /// The cache key of `reference` (its cost and its LM settings, not its BFGS options).
    fn settings_key(reference: &CalibrationSettings) -> Result<String> {
        let mut r = reference.clone();
        r.solver.bfgs = Default::default();
        serde_json::to_string(&r).map_err(|e| Error::internal(format!("the reference settings as a cache key: {e}")))
    }
}

struct Ctx<'a> {
    model: &'a DigitModel,
    subject: &'a SubjectData,
    cal: &'a CalibrationSettings,
    reference: &'a CalibrationSettings,
    cache: Option<(&'a MinimumCache, &'a str)>,
}

impl Ctx<'_> {
    fn l2(&self) -> f64 {
        l2_for(self.subject, self.model)
    }

    /// The LM minimum of the cost of `w`: links, cost, converged.
    fn minimum(&self, w: &[f64]) -> Minimum {
        let Some((cache, settings)) = self.cache else {
            return self.solve_minimum(w);
        };
        let key =
            (settings.to_string(), self.subject.id.clone(), self.model.digit, w.iter().map(|v| v.to_bits()).collect());
        if let Some(m) = cache.solved.lock().ok().and_then(|m| m.get(&key).cloned()) {
            return m;
        }
        let m = self.solve_minimum(w);
        if let Ok(mut solved) = cache.solved.lock() {
            solved.insert(key, m.clone());
        }
        m
    }

    fn solve_minimum(&self, w: &[f64]) -> Minimum {
        let data = &self.subject.calibration[&self.model.digit];
        let p = DigitInput::new(self.model, data, self.subject.hand_length_cm, self.l2(), self.reference).problem(w);
        let r = crate::calibrate::solve(&p, &self.model.nominal_links, self.reference, false);
        let finite = r.termination.converged() && r.x.iter().all(|v| v.is_finite() && v.abs() <= FINITE_LINK_MM);
        (r.x, r.cost, r.termination.to_string(), finite)
    }

    fn compare(&self, links_stop: &[f64], cost_stop: f64, w: &[f64]) -> (StopVsMin, Vec<f64>, String) {
        let (links_min, cost_min, term_min, min_finite) = self.minimum(w);
        let kind = self.model.kind;
        let score = |l: &[f64]| evaluate::score(self.model, l, self.l2(), self.subject.trials_for(self.model.digit));
        let at = StopVsMin {
            cost_stop,
            cost_min,
            stopped_short: cost_stop > (1.0 + STOPPED_SHORT_REL) * cost_min,
            free_stop_mm: free_coordinate(kind, links_stop),
            free_min_mm: free_coordinate(kind, &links_min),
            min_finite,
            score_stop_deg: score(links_stop),
            score_min_deg: score(&links_min),
        };
        (at, links_min, term_min)
    }

    fn method(&self, w: Vec<f64>) -> MethodGap {
        let data = &self.subject.calibration[&self.model.digit];
        let c = crate::calibrate::DigitInput::new(self.model, data, self.subject.hand_length_cm, self.l2(), self.cal)
            .calibrate(&w);
        let (at, links_min, termination_min) = self.compare(&c.links_mm, c.solve.cost, &w);
        let seg = evaluate::segments(self.subject, self.model);
        let err = |l: &[f64]| {
            evaluate::errors(
                self.model,
                l,
                self.l2(),
                &seg,
                &Default::default(),
                self.subject.trials_for(self.model.digit),
            )
        };
        MethodGap {
            errors_stop: err(&c.links_mm),
            errors_min: err(&links_min),
            weights: w,
            at,
            links_stop_mm: c.links_mm,
            links_min_mm: links_min,
            termination_stop: c.solve.termination.to_string(),
            termination_min,
        }
    }
}

/// A digit's joint and fingertip MAEs into their per-metric fields.
pub(super) fn put(m: &mut Metrics, digit: Digit, e: &evaluate::DigitErrors) {
    if digit == Digit::Thumb {
        m.thumb_mcp_deg = e.joint_mae_deg[0];
        m.thumb_ip_deg = e.joint_mae_deg[1];
        m.thumb_tip_mm = e.tip_mae_mm;
    } else {
        m.index_mcp_deg = e.joint_mae_deg[0];
        m.index_pip_deg = e.joint_mae_deg[1];
        m.index_tip_mm = e.tip_mae_mm;
    }
}

/// What the analysis reads: the subjects, the device, the pipeline (and its name for
/// the output) and that pipeline's search and average.
#[derive(Clone, Copy)]
pub struct GapInputs<'a> {
    pub subjects: &'a [SubjectData],
    pub device: &'a Device,
    pub pipeline: &'a Pipeline,
    pub pipeline_name: &'a str,
    pub search: &'a SearchResults,
    pub average: &'a AverageResults,
}

/// Run the analysis (module documentation) over the pipeline's subjects, the reference
/// solve with the pipeline's own LM tolerances.
pub fn run_solver_gap(inputs: &GapInputs) -> Result<SolverGapResults> {
    let reference = reference_settings(&inputs.pipeline.study.calibration);
    run_solver_gap_against(inputs, &reference, None)
}

/// [`run_solver_gap`] with the reference solve's settings given (the solver sweep uses one
/// reference for every configuration); `reference` must be the pipeline's calibration with
/// another solver, the cost (weights aside) the same; `cache` keeps the reference minima
/// for the next configuration of the same cost ([`MinimumCache`]).
pub fn run_solver_gap_against(
    inputs: &GapInputs,
    reference: &CalibrationSettings,
    cache: Option<&MinimumCache>,
) -> Result<SolverGapResults> {
    let GapInputs { subjects, device, pipeline, pipeline_name, search, average } = *inputs;
    let settings_key = cache.map(|_| MinimumCache::settings_key(reference)).transpose()?.unwrap_or_default();
    let start = std::time::Instant::now();
    let settings = &pipeline.study;
    settings.check().map_err(Error::inconsistent)?;
    let chosen = select(subjects, settings)?;
    let cal = &settings.calibration;
    let mut jobs = Vec::new();
    for s in &chosen {
        let ss = search
            .subjects
            .iter()
            .find(|x| x.subject == s.id)
            .ok_or_else(|| Error::inconsistent(format!("search results have no subject {}", s.id)))?;
        for d in SCORED_DIGITS {
            check_subject(s, d)?;
            let ds =
                ss.digits.get(&d).ok_or_else(|| Error::inconsistent(format!("search of {}: no digit {d}", s.id)))?;
            if ds.draw_links_mm.len() != search.samples || ds.draw_costs.len() != search.samples {
                return Err(Error::inconsistent(format!(
                    "search of {} ({d}) has no per-draw stopping points (draw_links_mm); rerun `exocal search`",
                    s.id
                )));
            }
            if !average.weights.contains_key(&d) {
                return Err(Error::inconsistent(format!("average results have no digit '{d}'")));
            }
            jobs.push((*s, d, ds));
        }
    }
    let rows: Vec<Result<(String, Digit, DigitGap)>> = jobs
        .par_iter()
        .map(|&(s, d, ds)| {
            let model = device.digit(d)?;
            let ctx = Ctx { model, subject: s, cal, reference, cache: cache.map(|c| (c, settings_key.as_str())) };
            let draws_w =
                draw_weights(settings.seed, &s.id, d, n_terms(model.kind), search.samples, search.weight_range);
            let draws = draws_w
                .iter()
                .enumerate()
                .map(|(k, w)| ctx.compare(&ds.draw_links_mm[k], ds.draw_costs[k], w).0)
                .collect();
            let even = ctx.method(vec![1.0; n_terms(model.kind)]);
            let optimal = ctx.method(average.weights[&d].mean.clone());
            Ok((s.id.clone(), d, DigitGap { draws, even, optimal }))
        })
        .collect();
    let mut out: Vec<SubjectGap> =
        chosen.iter().map(|s| SubjectGap { subject: s.id.clone(), digits: BTreeMap::new() }).collect();
    for r in rows {
        let (sid, d, g) = r?;
        if let Some(sg) = out.iter_mut().find(|x| x.subject == sid) {
            sg.digits.insert(d, g);
        }
    }
    let by_digit = draw_summaries(device, &out)?;
    // Per subject Opt − Even at the stop and at the minimum, per metric.
    let mut stop_gap: Vec<Metrics> = Vec::new();
    let mut min_gap: Vec<Metrics> = Vec::new();
    let (seed, resamples) = (settings.seed, pipeline.statistics.bootstrap_resamples);
    for s in &out {
        let (mut es, mut os, mut em, mut om) =
            (Metrics::default(), Metrics::default(), Metrics::default(), Metrics::default());
        for d in SCORED_DIGITS {
            let g = &s.digits[&d];
            put(&mut es, d, &g.even.errors_stop);
            put(&mut os, d, &g.optimal.errors_stop);
            put(&mut em, d, &g.even.errors_min);
            put(&mut om, d, &g.optimal.errors_min);
        }
        stop_gap.push(super::statistics::diff(&os, &es));
        min_gap.push(super::statistics::diff(&om, &em));
    }
    let gap = Metric::ALL
        .into_iter()
        .map(|metric| {
            let at_stop: Vec<f64> = stop_gap.iter().map(|m| m.get(metric)).collect();
            let at_min: Vec<f64> = min_gap.iter().map(|m| m.get(metric)).collect();
            let part: Vec<f64> = at_stop.iter().zip(&at_min).map(|(a, b)| a - b).collect();
            let paired =
                |what: &str, d: &[f64]| PairedDiff::of(seed, resamples, &format!("solver-gap/{what}/{metric}"), d);
            GapSplit {
                at_stop: paired("at-stop", &at_stop),
                at_min: paired("at-min", &at_min),
                solver_part: paired("solver-part", &part),
                metric,
            }
        })
        .collect();
    Ok(SolverGapResults {
        pipeline: pipeline_name.to_string(),
        solver: format!("{:?}", cal.solver.method).to_lowercase(),
        reference: format!(
            "Levenberg-Marquardt (gtol {:e}, xtol {:e}, ftol {:e}, max_iter {}) on the same cost from the same nominal start",
            reference.solver.gtol, reference.solver.xtol, reference.solver.ftol, reference.solver.max_iter
        ),
        subjects: out,
        by_digit,
        gap,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// Per scored digit, where the draws of every subject stopped against their minima
/// ([`DigitDrawSummary`]).
fn draw_summaries(device: &Device, out: &[SubjectGap]) -> Result<BTreeMap<Digit, DigitDrawSummary>> {
    let mut by_digit = BTreeMap::new();
    for d in SCORED_DIGITS {
        let kind = device.digit(d)?.kind;
        let all: Vec<&StopVsMin> = out.iter().flat_map(|s| s.digits[&d].draws.iter()).collect();
        let excess: Vec<f64> = all.iter().map(|a| a.cost_stop / a.cost_min - 1.0).collect();
        let per_subject_sd = |f: &dyn Fn(&StopVsMin) -> f64| {
            let v: Vec<f64> = out.iter().map(|s| sd(&s.digits[&d].draws.iter().map(f).collect::<Vec<_>>())).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        by_digit.insert(
            d,
            DigitDrawSummary {
                free_direction: free_direction(kind).into(),
                draws: all.len(),
                stopped_short: all.iter().filter(|a| a.stopped_short).count(),
                median_excess: median_range(excess)[0],
                min_not_finite: all.iter().filter(|a| !a.min_finite).count(),
                free_stop_mm: median_range(all.iter().map(|a| a.free_stop_mm).collect()),
                free_min_mm: median_range(all.iter().filter(|a| a.min_finite).map(|a| a.free_min_mm).collect()),
                score_sd_stop_deg: per_subject_sd(&|a| a.score_stop_deg),
                score_sd_min_deg: per_subject_sd(&|a| a.score_min_deg),
            },
        );
    }
    Ok(by_digit)
}

/// `exocal solver-gap`.
pub fn solver_gap(
    build: &Path,
    pipeline_path: &Path,
    search_path: &Path,
    average_path: &Path,
    out: &Path,
) -> Result<SolverGapResults> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let device = Device::load(pipeline.device()?)?;
    let range = pipeline.study.weight_range;
    let search = super::checks::load_search(search_path, Some(&device))?;
    let average = super::checks::load_average(average_path, Some(&device), range)?;
    if search.seed != pipeline.study.seed {
        return Err(Error::bad_input(
            search_path,
            format!(
                "seed: the search drew with seed {}, {} says {} (rerun `exocal search` with this pipeline)",
                search.seed,
                pipeline_path.display(),
                pipeline.study.seed
            ),
        ));
    }
    let validated: Vec<String> = match &pipeline.study.subjects {
        Some(ids) => ids.clone(),
        None => super::load::list_subjects(build),
    };
    super::checks::check_consistent(&search, search_path, &average, average_path, range, &validated)?;
    let subjects = super::stages::load_subjects(build, &pipeline, &device)?;
    let name = pipeline_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let r = run_solver_gap(&GapInputs {
        subjects: &subjects,
        device: &device,
        pipeline: &pipeline,
        pipeline_name: &name,
        search: &search,
        average: &average,
    })?;
    crate::files::write_json(out, &r)?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paired_diff_is_a_tie_unless_interval_and_rank_test_resolve_it() {
        // mean 1, six positive differences: every bootstrap mean lies within [0.9, 1.1] and
        // the exact Wilcoxon p is 2/64: not a tie.
        let v = [0.9, 1.0, 1.1, 1.0, 0.95, 1.05];
        let d = PairedDiff::of(7, 2000, "t", &v);
        assert!((d.mean - 1.0).abs() < 1e-12 && (d.sd - 0.07071).abs() < 1e-4, "{d:?}");
        assert!(d.ci95[0] >= 0.9 && d.ci95[1] <= 1.1 && d.ci95[0] < d.ci95[1], "{d:?}");
        assert!((d.wilcoxon_p - 2.0 / 64.0).abs() < 1e-12 && !d.tie, "{d:?}");
        // The interval is that of study::statistics (same seed and stream, same bounds).
        let same = crate::study::statistics::bootstrap_ci(7, "t", 6, 2000, |idx| {
            idx.iter().map(|&i| v[i]).sum::<f64>() / idx.len() as f64
        });
        assert_eq!(d.ci95, same);
        // Four positive differences: the interval excludes 0, but p = 2/16: a tie.
        let four = PairedDiff::of(7, 2000, "t", &v[..4]);
        assert!(four.ci95[0] > 0.0 && four.tie, "{four:?}");
        // Same mean, larger spread: a tie.
        let t = PairedDiff::of(7, 2000, "t", &[-1.0, 3.0, -0.5, 2.5]);
        assert!((t.mean - 1.0).abs() < 1e-12 && t.tie, "{t:?}");
        // NaN entries are left out, a single value is a tie with a degenerate interval.
        let one = PairedDiff::of(7, 2000, "t", &[f64::NAN, 2.0]);
        assert_eq!((one.n, one.mean, one.ci95, one.tie), (1, 2.0, [2.0, 2.0], true));
    }

    #[test]
    fn free_coordinates_are_the_documented_combinations() {
        let l = [-34.0, 14.0, 45.0, 13.0, 6.0, 25.0, 2.0, 12.0];
        assert_eq!(free_coordinate(DigitKind::Finger, &l[..6]), 39.0);
        assert_eq!(free_coordinate(DigitKind::Thumb, &l), 11.0);
        assert_eq!(median_range(vec![3.0, f64::NAN, 1.0, 2.0, 10.0]), [2.5, 1.0, 10.0]);
    }
}
