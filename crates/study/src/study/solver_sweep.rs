//! The solver sweep: does the study's answer — optimal weights against even
//! weights — depend on where one solver stops?
//!
//! `exocal solver-sweep --build B --sweep pipelines/solver-sweep.toml --out reports/solver_sweep.json`
//! runs `search → average → validate` at the sweep's draws under each configuration of
//! the sweep file, in memory on one synced BUILD folder, and for every configuration the
//! solver-gap analysis of [`super::solver_gap`] (every draw's stop against the minimum of
//! the *same* cost, found by Levenberg–Marquardt with the sweep's `[reference]`
//! tolerances from the same nominal start).
//!
//! A configuration is a pipeline file (`paper.toml`, `paper-exact.toml`, paths relative
//! to the sweep file) with a few solver keys replaced ([`ConfigurationSpec`]). Every
//! configuration must share the seed, the weight range, the decimation and the subject
//! selection, so all of them score the *same* weight draws of the same recordings.
//!
//! Per configuration `reports/solver_sweep.json` has (docs/formats.md §7):
//! - `stopped_short_fraction` per digit: the fraction of draws whose stop's cost is above
//!   the minimum by more than 1 % ([`super::solver_gap::STOPPED_SHORT_REL`]);
//! - `median_fraction_to_minimum` per digit: per draw `(c_stop − c_0)/(c_min − c_0)` with
//!   `c` the free coordinate ([`super::solver_gap::free_coordinate`]: index `x2 − x3`,
//!   thumb `x1 + x2`) at the stop, at the nominal links (`c_0`) and at the minimum; 0 =
//!   stopped at the nominal links, 1 = at the minimum. Where the minimum is not finite
//!   (the thumb without a prior) `c_min` is where the reference solve ended, so the
//!   fraction reads "how far along the way LM went"; `median_fraction_to_finite_minimum`
//!   keeps the draws whose minimum is finite (null when none is) and
//!   `min_not_finite_fraction` says how many are not;
//! - `avg_row_pct`: Table II's Avg row (percent reduction from the uncalibrated cohort
//!   mean) with even and with optimal weights;
//! - `opt_minus_even` per metric: the per-subject Opt − Even MAE (negative = optimal
//!   better), its mean, subject-bootstrap 95 % interval, exact Wilcoxon p, how many
//!   subjects optimal weights helped, and whether the study's one rule resolves it
//!   (interval excludes 0 and p < 0.05); `opt_minus_even_at_minimum` the same with both
//!   weightings solved to the minimum of the configuration's cost;
//! - `stops` per digit: how the even and optimal calibrations of every subject ended, the
//!   largest |link| they reached and the free coordinate of every draw's stop.
//!
//! The twin is a synthetic stand-in for human subjects; no stage reads its `truth/`.

use super::average::run_average;
use super::metrics::{MaeByMethod, Metric, Metrics};
use super::search::run_search;
use super::solver_gap::{self, free_coordinate, SolverGapResults};
use super::statistics::{resolved, PairedTest};
use super::validate::run_validate;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::Digit;
use crate::settings::{
    CalibrationSettings, GradientSource, LineSearchKind, Normalisation, Pipeline, SolverMethod, SolverSettings,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Levenberg–Marquardt tolerances (`[reference]`, and a configuration's `lm`).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LmTolerances {
    pub gtol: f64,
    pub xtol: f64,
    pub ftol: f64,
    pub max_iter: usize,
}

impl LmTolerances {
    fn apply(&self, s: &mut SolverSettings) {
        s.gtol = self.gtol;
        s.xtol = self.xtol;
        s.ftol = self.ftol;
        s.max_iter = self.max_iter;
    }
}

/// One `[[configuration]]` of the sweep file: a pipeline and the solver keys it replaces.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConfigurationSpec {
    pub name: String,
    /// One sentence on what the configuration is (shown in the report).
    pub description: String,
    /// The pipeline file, relative to the sweep file.
    pub pipeline: PathBuf,
    #[serde(default)]
    pub method: Option<SolverMethod>,
    /// Levenberg–Marquardt tolerances of the solve itself (method `lm`).
    #[serde(default)]
    pub lm: Option<LmTolerances>,
    #[serde(default)]
    pub line_search: Option<LineSearchKind>,
    #[serde(default)]
    pub optimality_tolerance: Option<f64>,
    #[serde(default)]
    pub max_evaluations_per_param: Option<usize>,
    /// No evaluation limit (the BFGS solve still ends at `max_iterations`).
    #[serde(default)]
    pub unlimited_evaluations: bool,
    #[serde(default)]
    pub gradient: Option<GradientSource>,
    #[serde(default)]
    pub normalisation: Option<Normalisation>,
}

/// The sweep file (`pipelines/solver-sweep.toml`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Weight draws per subject and digit in every configuration.
    pub draws: usize,
    /// The reference solve to the minimum of each configuration's cost.
    pub reference: LmTolerances,
    pub configuration: Vec<ConfigurationSpec>,
}

/// The per-parameter evaluation limit written for "unlimited": far above what
/// `max_iterations` lets a BFGS solve spend (about 400·(n + 3) evaluations).
const UNLIMITED_PER_PARAM: usize = 1_000_000;

impl SweepSpec {
    /// Read the sweep file and every configuration's pipeline, with its keys replaced;
    /// errors name the sweep file and the configuration.
    pub fn load(path: &Path) -> Result<(SweepSpec, Vec<Pipeline>)> {
        let spec: SweepSpec = crate::files::load_toml(path)?;
        if spec.draws == 0 {
            return Err(Error::bad_input(path, "draws must be >= 1"));
        }
        if spec.configuration.is_empty() {
            return Err(Error::bad_input(path, "no [[configuration]]"));
        }
        let base = path.parent().unwrap_or(Path::new(""));
        let mut pipelines = Vec::new();
        for (i, c) in spec.configuration.iter().enumerate() {
            let place = |m: String| Error::bad_input(path, format!("configuration[{i}] (\"{}\"): {m}", c.name));
            if spec.configuration[..i].iter().any(|o| o.name == c.name) {
                return Err(place("the name is used twice".into()));
            }
            let pipeline_path = base.join(&c.pipeline);
            if !pipeline_path.is_file() {
                return Err(place(format!(
                    "pipeline {}: no such file (relative to the sweep file's folder)",
                    pipeline_path.display()
                )));
            }
            let mut p = Pipeline::load(&pipeline_path)?;
            p.study.samples = spec.draws;
            c.apply(&mut p.study.calibration);
            p.study.check().map_err(|e| place(e.to_string()))?;
            if let Some(first) = pipelines.first() {
                let f: &Pipeline = first;
                let same = f.study.seed == p.study.seed
                    && f.study.weight_range == p.study.weight_range
                    && f.study.subjects == p.study.subjects
                    && f.study.calibration.decimate_hz == p.study.calibration.decimate_hz
                    && f.device == p.device;
                if !same {
                    return Err(place(
                        "its pipeline differs from the first configuration's in seed, weight_range, subjects, \
                         decimate_hz or device: the configurations must score the same draws"
                            .into(),
                    ));
                }
            }
            pipelines.push(p);
        }
        Ok((spec, pipelines))
    }
}

impl ConfigurationSpec {
    fn apply(&self, cal: &mut CalibrationSettings) {
        let s = &mut cal.solver;
        if let Some(m) = self.method {
            s.method = m;
        }
        if let Some(t) = &self.lm {
            t.apply(s);
        }
        if let Some(l) = self.line_search {
            s.bfgs.line_search = l;
        }
        if let Some(t) = self.optimality_tolerance {
            s.bfgs.optimality_tolerance = t;
        }
        if let Some(e) = self.max_evaluations_per_param {
            s.bfgs.max_function_evaluations_per_param = e;
        }
        if self.unlimited_evaluations {
            s.bfgs.max_function_evaluations_per_param = UNLIMITED_PER_PARAM;
        }
        if let Some(g) = self.gradient {
            s.bfgs.gradient = g;
        }
        if let Some(n) = self.normalisation {
            cal.normalisation = n;
        }
    }
}

/// Opt − Even of one metric over the subjects (negative = optimal weights better).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OptMinusEven {
    pub mean_diff: f64,
    pub ci95: [f64; 2],
    pub wilcoxon_p: f64,
    pub n_optimal_better: usize,
    pub n: usize,
    /// The study's one rule: the interval excludes 0 and Wilcoxon p < 0.05.
    pub resolved: bool,
}

impl OptMinusEven {
    fn of(seed: u64, resamples: usize, stream: &str, metric: Metric, d: &[f64]) -> OptMinusEven {
        let p = SweepDiff::of(seed, resamples, stream, metric, d);
        OptMinusEven {
            mean_diff: p.mean_diff,
            ci95: p.ci95,
            wilcoxon_p: p.wilcoxon_p,
            n_optimal_better: p.n_first_better,
            n: p.n,
            resolved: p.resolved,
        }
    }
}

impl SweepDiff {
    /// From the per-subject differences `d`, with the interval of `statistics::compare`
    /// (stream `STREAM/METRIC` of the study seed).
    pub fn of(seed: u64, resamples: usize, stream: &str, metric: Metric, d: &[f64]) -> SweepDiff {
        let c = PairedTest::of(seed, resamples, &format!("{stream}/{}", metric.key()), d);
        SweepDiff {
            mean_diff: c.mean_diff,
            ci95: c.ci95,
            wilcoxon_p: c.wilcoxon_p,
            n_first_better: d.iter().filter(|v| **v < 0.0).count(),
            n: c.n,
            resolved: resolved(c.ci95, c.wilcoxon_p),
        }
    }
}

/// Each configuration with the prior (even weights) against each without (optimal).
fn prior_versus(configurations: &[SweepConfiguration], seed: u64, resamples: usize) -> Vec<PriorVersus> {
    let mut out = Vec::new();
    for a in configurations.iter().filter(|c| c.prior) {
        for b in configurations.iter().filter(|c| !c.prior) {
            let by_metric = Metric::ALL
                .iter()
                .map(|&m| {
                    let d: Vec<f64> = a
                        .subject_mae
                        .iter()
                        .zip(&b.subject_mae)
                        .map(|(x, y)| x.even.get(m) - y.optimal.get(m))
                        .collect();
                    (m, SweepDiff::of(seed, resamples, "prior-even-vs-optimal", m, &d))
                })
                .collect();
            out.push(PriorVersus { prior: a.name.clone(), against: b.name.clone(), by_metric });
        }
    }
    out
}

/// Table II's Avg row with even and optimal weights (%).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AvgRow {
    pub even: Metrics,
    pub optimal: Metrics,
}

/// How one digit's solves ended.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Stops {
    /// Termination of the even and the optimal calibration of every subject, counted.
    pub terminations: BTreeMap<String, usize>,
    /// The largest |link| of those calibrations \[mm\].
    pub max_abs_link_mm: f64,
    /// Median, smallest and largest free coordinate of every draw's stop \[mm\].
    pub free_stop_mm: [f64; 3],
    /// The free coordinate at the nominal links \[mm\].
    pub free_nominal_mm: f64,
}

/// One configuration of `reports/solver_sweep.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepConfiguration {
    pub name: String,
    pub description: String,
    /// `lm` or `bfgs`.
    pub solver: SolverMethod,
    /// BFGS only (null for LM): the line search, `OptimalityTolerance`, the evaluation
    /// limit per parameter (null: unlimited) and the gradient.
    pub line_search: Option<LineSearchKind>,
    pub optimality_tolerance: Option<f64>,
    pub max_evaluations_per_param: Option<usize>,
    pub gradient: Option<GradientSource>,
    /// Whether the cost has the link prior (any λ > 0).
    pub prior: bool,
    /// `single_mean` (the paper's 1/N) or `per_phase_mean`.
    pub normalisation: Normalisation,
    pub draws: usize,
    pub stopped_short_fraction: BTreeMap<Digit, f64>,
    pub median_fraction_to_minimum: BTreeMap<Digit, f64>,
    pub median_fraction_to_finite_minimum: BTreeMap<Digit, Option<f64>>,
    pub min_not_finite_fraction: BTreeMap<Digit, f64>,
    pub avg_row_pct: AvgRow,
    pub opt_minus_even: BTreeMap<Metric, OptMinusEven>,
    pub opt_minus_even_at_minimum: BTreeMap<Metric, OptMinusEven>,
    pub stops: BTreeMap<Digit, Stops>,
    /// Per subject MAE with even and optimal weights (deg, mm), in `subjects` order.
    pub subject_mae: Vec<SubjectMae>,
}

/// One subject's MAEs under one configuration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubjectMae {
    pub id: String,
    pub even: Metrics,
    pub optimal: Metrics,
}

/// Even weights with the prior against the optimal weights of a configuration without
/// it, per metric: `prior_even − other_optimal` per subject (negative = the prior better).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PriorVersus {
    /// The configuration with the prior (its even weights).
    pub prior: String,
    /// The configuration without it (its optimal weights).
    pub against: String,
    pub by_metric: BTreeMap<Metric, SweepDiff>,
}

/// A paired difference `a − b` over the subjects.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepDiff {
    pub mean_diff: f64,
    pub ci95: [f64; 2],
    pub wilcoxon_p: f64,
    /// Subjects where `a` is better (`a − b < 0`).
    pub n_first_better: usize,
    pub n: usize,
    /// The study's one rule: the interval excludes 0 and Wilcoxon p < 0.05.
    pub resolved: bool,
}

/// `reports/solver_sweep.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SweepResults {
    /// The sweep file's name (stem).
    pub sweep: String,
    pub draws: usize,
    /// The reference solve of "minimum".
    pub reference: String,
    pub subjects: Vec<String>,
    pub configurations: Vec<SweepConfiguration>,
    /// Does the prior beat every weighting? Each configuration with the prior (even
    /// weights) against each without it (optimal weights).
    pub prior_versus_weightings: Vec<PriorVersus>,
}

impl SweepResults {
    /// Read `reports/solver_sweep.json`; errors name the file.
    pub fn load(path: &Path) -> Result<SweepResults> {
        crate::files::load_json(path)
    }

    /// The configuration called `name`.
    pub fn get(&self, name: &str) -> Option<&SweepConfiguration> {
        self.configurations.iter().find(|c| c.name == name)
    }
}

fn median(v: Vec<f64>) -> Option<f64> {
    crate::stats::median(&v)
}

/// `(c_stop − c_0)/(c_min − c_0)`; NaN when the minimum lies at the nominal links
/// (|c_min − c_0| below 1 µm: no way to go, the draw is left out of the median).
pub fn fraction_to_minimum(stop: f64, nominal: f64, min: f64) -> f64 {
    let way = min - nominal;
    if way.abs() < 1e-3 {
        f64::NAN
    } else {
        (stop - nominal) / way
    }
}

/// The configuration's numbers from its validation MAEs and its solver gap.
fn summarise(
    c: &ConfigurationSpec,
    p: &Pipeline,
    device: &Device,
    maes: &[MaeByMethod],
    pct: &super::metrics::PctByMethod,
    gap: &SolverGapResults,
) -> Result<SweepConfiguration> {
    let cal = &p.study.calibration;
    let bfgs = cal.solver.method == SolverMethod::Bfgs;
    let (seed, resamples) = (p.study.seed, p.statistics.bootstrap_resamples);
    let mut stopped = BTreeMap::new();
    let mut frac = BTreeMap::new();
    let mut frac_finite = BTreeMap::new();
    let mut not_finite = BTreeMap::new();
    let mut stops = BTreeMap::new();
    for d in super::evaluate::SCORED_DIGITS {
        let model = device.digit(d)?;
        let nominal = free_coordinate(model.kind, &model.nominal_links);
        let draws: Vec<&solver_gap::StopVsMin> = gap.subjects.iter().flat_map(|s| s.digits[&d].draws.iter()).collect();
        let n = draws.len().max(1) as f64;
        let fr = |keep: &dyn Fn(&solver_gap::StopVsMin) -> bool| {
            median(
                draws
                    .iter()
                    .filter(|a| keep(a))
                    .map(|a| fraction_to_minimum(a.free_stop_mm, nominal, a.free_min_mm))
                    .collect(),
            )
        };
        stopped.insert(d, draws.iter().filter(|a| a.stopped_short).count() as f64 / n);
        frac.insert(d, fr(&|_| true).unwrap_or(0.0));
        frac_finite.insert(d, fr(&|a| a.min_finite));
        not_finite.insert(d, draws.iter().filter(|a| !a.min_finite).count() as f64 / n);
        let mut terminations = BTreeMap::new();
        let mut max_abs: f64 = 0.0;
        for s in &gap.subjects {
            for m in [&s.digits[&d].even, &s.digits[&d].optimal] {
                *terminations.entry(m.termination_stop.clone()).or_insert(0) += 1;
                max_abs = m.links_stop_mm.iter().fold(max_abs, |a, v| a.max(v.abs()));
            }
        }
        let free: Vec<f64> = draws.iter().map(|a| a.free_stop_mm).collect();
        let (lo, hi) = free.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        stops.insert(
            d,
            Stops {
                terminations,
                max_abs_link_mm: max_abs,
                free_stop_mm: [median(free).unwrap_or(f64::NAN), lo, hi],
                free_nominal_mm: nominal,
            },
        );
    }
    // Per subject Opt − Even at the stop (the validation) and at the minimum (solver gap).
    let mut at_min: Vec<(Metrics, Metrics)> = Vec::new();
    for s in &gap.subjects {
        let (mut e, mut o) = (Metrics::default(), Metrics::default());
        for d in super::evaluate::SCORED_DIGITS {
            solver_gap::put(&mut e, d, &s.digits[&d].even.errors_min);
            solver_gap::put(&mut o, d, &s.digits[&d].optimal.errors_min);
        }
        at_min.push((e, o));
    }
    let mut ome = BTreeMap::new();
    let mut ome_min = BTreeMap::new();
    for m in Metric::ALL {
        let d: Vec<f64> = maes.iter().map(|x| x.optimal.get(m) - x.even.get(m)).collect();
        ome.insert(m, OptMinusEven::of(seed, resamples, "opt-even", m, &d));
        let d: Vec<f64> = at_min.iter().map(|(e, o)| o.get(m) - e.get(m)).collect();
        ome_min.insert(m, OptMinusEven::of(seed, resamples, "opt-even-at-minimum", m, &d));
    }
    let prior = cal.prior.x2_lambda > 0.0 || cal.prior.other_lambda > 0.0;
    Ok(SweepConfiguration {
        name: c.name.clone(),
        description: c.description.clone(),
        solver: cal.solver.method,
        line_search: bfgs.then_some(cal.solver.bfgs.line_search),
        optimality_tolerance: bfgs.then_some(cal.solver.bfgs.optimality_tolerance),
        max_evaluations_per_param: (bfgs && !c.unlimited_evaluations)
            .then_some(cal.solver.bfgs.max_function_evaluations_per_param),
        gradient: bfgs.then_some(cal.solver.bfgs.gradient),
        prior,
        normalisation: cal.normalisation,
        draws: p.study.samples,
        stopped_short_fraction: stopped,
        median_fraction_to_minimum: frac,
        median_fraction_to_finite_minimum: frac_finite,
        min_not_finite_fraction: not_finite,
        avg_row_pct: AvgRow { even: pct.even, optimal: pct.optimal },
        opt_minus_even: ome,
        opt_minus_even_at_minimum: ome_min,
        stops,
        subject_mae: gap
            .subjects
            .iter()
            .zip(maes)
            .map(|(s, m)| SubjectMae { id: s.subject.clone(), even: m.even, optimal: m.optimal })
            .collect(),
    })
}

/// Run every configuration of the sweep file on the subjects of `build`.
pub fn run(build: &Path, sweep_path: &Path, draws: Option<usize>, progress: bool) -> Result<SweepResults> {
    let (mut spec, mut pipelines) = SweepSpec::load(sweep_path)?;
    if let Some(n) = draws {
        if n == 0 {
            return Err(Error::Usage("--draws must be >= 1".into()));
        }
        spec.draws = n;
        pipelines.iter_mut().for_each(|p| p.study.samples = n);
    }
    let device = Device::load(pipelines[0].device()?)?;
    let subjects = super::stages::load_subjects(build, &pipelines[0], &device)?;
    let ids: Vec<String> = super::load::select(&subjects, &pipelines[0].study)?.iter().map(|s| s.id.clone()).collect();
    let mut configurations = Vec::new();
    // The paper-exact variants share the paper's cost, so they share its minima.
    let minima = solver_gap::MinimumCache::default();
    for (c, p) in spec.configuration.iter().zip(&pipelines) {
        let start = std::time::Instant::now();
        let search = run_search(&subjects, &device, &p.study, progress)?;
        let average = run_average(&search)?;
        let validation = run_validate(&subjects, &device, &p.study, &average)?;
        let mut reference = p.study.calibration.clone();
        reference.solver.method = SolverMethod::Lm;
        spec.reference.apply(&mut reference.solver);
        let inputs = solver_gap::GapInputs {
            subjects: &subjects,
            device: &device,
            pipeline: p,
            pipeline_name: &c.name,
            search: &search,
            average: &average,
        };
        let gap = solver_gap::run_solver_gap_against(&inputs, &reference, Some(&minima))?;
        if !validation.subjects.iter().map(|v| &v.subject).eq(gap.subjects.iter().map(|s| &s.subject)) {
            return Err(Error::inconsistent(format!(
                "solver-sweep {}: validation and solver gap disagree on the subjects",
                c.name
            )));
        }
        let maes: Vec<MaeByMethod> = validation.subjects.iter().map(|v| v.mae).collect();
        configurations.push(summarise(c, p, &device, &maes, &validation.cohort_percent_change, &gap)?);
        crate::progress::note(&format!("solver-sweep {:<28} {:8.1} s", c.name, start.elapsed().as_secs_f64()));
    }
    let r = &spec.reference;
    Ok(SweepResults {
        sweep: sweep_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default(),
        draws: spec.draws,
        reference: format!(
            "Levenberg-Marquardt (gtol {:e}, xtol {:e}, ftol {:e}, max_iter {}) on each configuration's own cost from the nominal links",
            r.gtol, r.xtol, r.ftol, r.max_iter
        ),
        subjects: ids,
        prior_versus_weightings: prior_versus(&configurations, pipelines[0].study.seed, pipelines[0].statistics.bootstrap_resamples),
        configurations,
    })
}

/// `exocal solver-sweep`: run the sweep and write its JSON (the output is created first,
/// so a bad path fails before the minutes of work, and committed at the end).
pub fn solver_sweep(
    build: &Path,
    sweep_path: &Path,
    draws: Option<usize>,
    out: &Path,
    progress: bool,
) -> Result<SweepResults> {
    let mut file = crate::files::AtomicFile::create(out)?;
    let r = run(build, sweep_path, draws, progress)?;
    let bytes = crate::files::json_bytes(out, &r)?;
    std::io::Write::write_all(file.writer(), &bytes).map_err(|e| Error::io(out, e))?;
    file.commit()?;
    Ok(r)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fraction_runs_from_the_nominal_links_to_the_minimum() {
        assert_eq!(fraction_to_minimum(40.0, 40.0, 80.0), 0.0);
        assert_eq!(fraction_to_minimum(80.0, 40.0, 80.0), 1.0);
        assert_eq!(fraction_to_minimum(60.0, 40.0, 80.0), 0.5);
        // Past the minimum, or the wrong way.
        assert_eq!(fraction_to_minimum(90.0, 40.0, 80.0), 1.25);
        assert_eq!(fraction_to_minimum(30.0, 40.0, 80.0), -0.25);
        // A minimum at the nominal links: no way to go, left out.
        assert!(fraction_to_minimum(40.1, 40.0, 40.0).is_nan());
        assert_eq!(median(vec![f64::NAN, 3.0, 1.0, 2.0]), Some(2.0));
        assert_eq!(median(vec![f64::NAN]), None);
    }

    #[test]
    fn the_sweep_file_replaces_solver_keys_and_refuses_configurations_on_other_draws() {
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        let (spec, pipelines) = SweepSpec::load(&root.join("pipelines/solver-sweep.toml")).unwrap();
        assert_eq!(spec.configuration.len(), pipelines.len());
        for (c, p) in spec.configuration.iter().zip(&pipelines) {
            assert_eq!(p.study.samples, spec.draws, "{}", c.name);
            if let Some(t) = c.optimality_tolerance {
                assert_eq!(p.study.calibration.solver.bfgs.optimality_tolerance, t, "{}", c.name);
            }
            if c.unlimited_evaluations {
                assert_eq!(p.study.calibration.solver.bfgs.max_function_evaluations_per_param, UNLIMITED_PER_PARAM);
            }
            if let Some(n) = c.normalisation {
                assert_eq!(p.study.calibration.normalisation, n, "{}", c.name);
            }
        }
        // A configuration on another seed would score other draws: refused, naming it.
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string(root.join("pipelines/paper-exact.toml")).unwrap();
        let moved =
            text.replace("seed = 20260201", "seed = 7").replace("../datasets", &format!("{}/datasets", root.display()));
        let moved = moved.replace("devices/", &format!("{}/pipelines/devices/", root.display()));
        std::fs::write(dir.path().join("other.toml"), moved).unwrap();
        let sweep = format!(
            "draws = 3\n[reference]\ngtol = 1e-12\nxtol = 1e-10\nftol = 1e-12\nmax_iter = 100\n\
             [[configuration]]\nname = \"a\"\ndescription = \"\"\npipeline = \"{}\"\n\
             [[configuration]]\nname = \"b\"\ndescription = \"\"\npipeline = \"other.toml\"\n",
            root.join("pipelines/paper-exact.toml").display()
        );
        std::fs::write(dir.path().join("sweep.toml"), sweep).unwrap();
        let e = SweepSpec::load(&dir.path().join("sweep.toml")).unwrap_err().to_string();
        assert!(e.contains("sweep.toml") && e.contains("configuration[1] (\"b\")") && e.contains("seed"), "{e}");
    }
}
