//! The study on several twin cohorts and the error budget, each a loop over the
//! existing stages — `simulate → ingest → sync → search → average → validate`, the same
//! library functions the stage commands call — on a cohort varied in memory, one work
//! folder per run under `--work` (recordings, BUILD, stage files, its `summary.json`):
//!
//! - `exocal cohorts`: N cohorts that differ only in the cohort seed (`[cohorts]` of the
//!   pipeline file: `count`, `seeds`, `samples`) → `reports/cohorts.json`
//!   `{cohorts: [{seed, avg_percent_change: {even, optimal, loso}, cohort_mean_mae}]}`;
//! - `exocal error-budget`: the cohort with every unmodelled error source on, all off, each
//!   one off and each one alone (`[error_budget] samples` draws) →
//!   `reports/error_budget.json` `{variants: [{name, sources_enabled, cohort_mean_mae:
//!   {method: {metric: value}}}]}`;
//! - `exocal adaptive-no-slippage`: the cohort with the slippage source off, the adaptive
//!   method against the static Opt. per subject (no drift of its own) →
//!   `reports/adaptive_no_slippage.json` `{bound, worst_change, within_bound, subjects:
//!   [{id, optimal, adaptive, worst_change, worst_metric}]}`.
//!
//! A stage's wall time is printed per run (`cohort 20260114 search 12.3 s`) and recorded.
//! The twin is a synthetic stand-in for human subjects; so are these cohorts.

use super::summary::Summary;

use super::metrics::{Method, Metrics};
use crate::error::{Error, Result};
use crate::settings::Pipeline;
use crate::twin::cohort::{Cohort, Errors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The six unmodelled error sources of the twin, in the cohort file's order.
pub const SOURCES: [&str; 6] = ["flat_pose", "coflexion", "tilting", "compression", "sensor", "slippage"];

/// Switch source `name` of `e` on or off.
pub fn set_source(e: &mut Errors, name: &str, on: bool) -> Result<()> {
    match name {
        "flat_pose" => e.flat_pose.enabled = on,
        "coflexion" => e.coflexion.enabled = on,
        "tilting" => e.tilting.enabled = on,
        "compression" => e.compression.enabled = on,
        "sensor" => e.sensor.enabled = on,
        "slippage" => e.slippage.enabled = on,
        _ => return Err(Error::Usage(format!("unknown error source '{name}' (known: {})", SOURCES.join(", ")))),
    }
    Ok(())
}

/// The sources enabled in `e`.
pub fn enabled_sources(e: &Errors) -> Vec<String> {
    let on = [
        e.flat_pose.enabled,
        e.coflexion.enabled,
        e.tilting.enabled,
        e.compression.enabled,
        e.sensor.enabled,
        e.slippage.enabled,
    ];
    SOURCES.iter().zip(on).filter(|(_, on)| *on).map(|(s, _)| s.to_string()).collect()
}

/// Avg-row percent changes (%) of one run.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AvgPercent {
    pub even: Metrics,
    pub optimal: Metrics,
    pub loso: Metrics,
}

/// One cohort of `reports/cohorts.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohortResult {
    /// The cohort seed (the cohort file's `seed`, replaced).
    pub seed: u64,
    /// Table II Avg row per method (%).
    pub avg_percent_change: AvgPercent,
    /// Cohort-mean MAE per method (`uncalibrated`, `even`, `optimal`, `loso`).
    pub cohort_mean_mae: BTreeMap<Method, Metrics>,
    /// Wall time per stage (s): not written into the file (it goes to the timing file
    /// beside it, `*.timings.json`), so the file is a function of its inputs only.
    #[serde(skip_serializing, default)]
    pub timings_s: BTreeMap<String, f64>,
}

/// `reports/cohorts.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohortsFile {
    pub pipeline: String,
    /// Weight draws per subject and digit in every run.
    pub samples: usize,
    pub cohorts: Vec<CohortResult>,
}

/// One variant of `reports/error_budget.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BudgetVariant {
    /// `all`, `none`, `no_<source>`, `only_<source>`.
    pub name: String,
    pub sources_enabled: Vec<String>,
    /// Cohort-mean MAE per method and metric.
    pub cohort_mean_mae: BTreeMap<Method, Metrics>,
    /// Wall time per stage (s): not written into the file (it goes to the timing file
    /// beside it, `*.timings.json`), so the file is a function of its inputs only.
    #[serde(skip_serializing, default)]
    pub timings_s: BTreeMap<String, f64>,
}

/// `reports/error_budget.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ErrorBudgetFile {
    pub pipeline: String,
    pub cohort_seed: u64,
    pub samples: usize,
    pub variants: Vec<BudgetVariant>,
}

/// The error-budget variants: (name, enabled sources).
pub fn budget_variants() -> Vec<(String, Vec<&'static str>)> {
    let mut v = vec![("all".to_string(), SOURCES.to_vec()), ("none".to_string(), vec![])];
    for s in SOURCES {
        v.push((format!("no_{s}"), SOURCES.iter().copied().filter(|x| *x != s).collect()));
    }
    for s in SOURCES {
        v.push((format!("only_{s}"), vec![s]));
    }
    v
}

fn timed<T>(label: &str, stage: &str, times: &mut BTreeMap<String, f64>, f: impl FnOnce() -> Result<T>) -> Result<T> {
    let t = Instant::now();
    let r = f()?;
    let s = t.elapsed().as_secs_f64();
    crate::progress::note(&format!("{label:<24} {stage:<9} {s:8.3} s"));
    times.insert(stage.to_string(), s);
    Ok(r)
}

/// Run the study stages on `cohort` in `work` with `samples` draws; the summary and
/// the stage times.
pub fn run_study(
    label: &str,
    cohort: &Cohort,
    pipeline: &Pipeline,
    samples: usize,
    work: &Path,
) -> Result<(Summary, BTreeMap<String, f64>)> {
    let mut times = BTreeMap::new();
    let rec = work.join("recordings");
    let build = work.join("subjects");
    for d in [&rec, &build] {
        if d.exists() {
            std::fs::remove_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
    }
    std::fs::create_dir_all(work).map_err(|e| Error::io(work, e))?;
    let mut p = pipeline.clone();
    p.study.samples = samples;
    // The copy lives in the work folder: its paths must not depend on where it is read.
    for f in [&mut p.cohort, &mut p.device].into_iter().flatten() {
        *f = std::path::absolute(&*f).map_err(|e| Error::io(&*f, e))?;
    }
    let pipeline_path = work.join("pipeline.toml");
    let text = toml::to_string(&p).map_err(|e| Error::internal(format!("pipeline for {label}: {e}")))?;
    crate::files::write_atomic(&pipeline_path, text.as_bytes())?;
    let device = Some(pipeline.device()?);
    timed(label, "simulate", &mut times, || crate::twin::run_cohort(cohort, &rec))?;
    timed(label, "ingest", &mut times, || {
        let r = crate::stages::ingest::run(&rec, &build, device, false, &pipeline.mocap)?;
        if r.failed.is_empty() {
            Ok(())
        } else {
            Err(Error::inconsistent(format!("{label}: ingest failed for {:?}", r.failed)))
        }
    })?;
    timed(label, "sync", &mut times, || crate::stages::sync::run(&build, device, &pipeline.sync).map(|_| ()))?;
    let (search, average) = (work.join("search.json"), work.join("average.json"));
    timed(label, "search", &mut times, || super::stages::search(&build, &pipeline_path, &search, false).map(|_| ()))?;
    timed(label, "average", &mut times, || super::stages::average(&search, &average).map(|_| ()))?;
    let summary = work.join("summary.json");
    timed(label, "validate", &mut times, || {
        super::stages::validate(&build, &pipeline_path, &search, &average, &work.join("validate.json"), &summary)
            .map(|_| ())
    })?;
    // The run's recordings and artifacts are large and rebuilt from the seed: keep the
    // stage files and the summary only.
    for d in [&rec, &build] {
        std::fs::remove_dir_all(d).map_err(|e| Error::io(d, e))?;
    }
    Ok((Summary::load(&summary)?, times))
}

fn method_maes(s: &Summary) -> BTreeMap<Method, Metrics> {
    Method::ALL.iter().map(|&m| (m, *s.cohort.mae.get(m))).collect()
}

/// Every run's stage timings under one key each, `RUN/STAGE`.
fn labelled_timings<'a>(runs: impl Iterator<Item = (String, &'a BTreeMap<String, f64>)>) -> BTreeMap<String, f64> {
    runs.flat_map(|(run, t)| t.iter().map(move |(stage, s)| (format!("{run}/{stage}"), *s))).collect()
}

fn pipeline_name(path: &Path) -> String {
    path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()
}

/// `exocal cohorts --pipeline P --work DIR --out reports/cohorts.json`.
pub fn cohorts(pipeline_path: &Path, work: &Path, out: &Path) -> Result<CohortsFile> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let base = Cohort::load(cohort_of(&pipeline)?)?;
    let samples = pipeline.cohorts.samples.unwrap_or(pipeline.study.samples);
    let mut results = Vec::new();
    for seed in pipeline.cohorts.seeds_for(base.spec.seed) {
        let mut c = base.clone();
        c.spec.seed = seed;
        let label = format!("cohort {seed}");
        let (s, timings_s) = run_study(&label, &c, &pipeline, samples, &work.join(format!("seed-{seed}")))?;
        let p = &s.cohort.pct_change;
        results.push(CohortResult {
            seed,
            avg_percent_change: AvgPercent { even: p.even, optimal: p.optimal, loso: p.loso },
            cohort_mean_mae: method_maes(&s),
            timings_s,
        });
    }
    let file = CohortsFile { pipeline: pipeline_name(pipeline_path), samples, cohorts: results };
    let timings = labelled_timings(file.cohorts.iter().map(|c| (format!("seed-{}", c.seed), &c.timings_s)));
    crate::files::write_json_with_timings(out, &file, &timings)?;
    Ok(file)
}

/// `exocal error-budget --pipeline P --work DIR --out reports/error_budget.json`.
pub fn error_budget(pipeline_path: &Path, work: &Path, out: &Path) -> Result<ErrorBudgetFile> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let base = Cohort::load(cohort_of(&pipeline)?)?;
    let samples = pipeline.error_budget.samples;
    let mut variants = Vec::new();
    for (name, on) in budget_variants() {
        let mut c = base.clone();
        for s in SOURCES {
            set_source(&mut c.spec.errors, s, on.contains(&s))?;
        }
        let (s, timings_s) = run_study(&format!("budget {name}"), &c, &pipeline, samples, &work.join(&name))?;
        variants.push(BudgetVariant {
            sources_enabled: enabled_sources(&c.spec.errors),
            name,
            cohort_mean_mae: method_maes(&s),
            timings_s,
        });
    }
    let file =
        ErrorBudgetFile { pipeline: pipeline_name(pipeline_path), cohort_seed: base.spec.seed, samples, variants };
    let timings = labelled_timings(file.variants.iter().map(|v| (v.name.clone(), &v.timings_s)));
    crate::files::write_json_with_timings(out, &file, &timings)?;
    Ok(file)
}

/// One subject of `reports/adaptive_no_slippage.json`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoSlippageSubject {
    pub id: String,
    /// MAE of the static Opt. calibration and of the adaptive method (° or mm).
    pub optimal: Metrics,
    pub adaptive: Metrics,
    /// The largest Adaptive − Opt. over the six quantities (° or mm) and its quantity key.
    pub worst_change: f64,
    pub worst_metric: String,
}

/// `reports/adaptive_no_slippage.json`: the adaptive method's drift of its own.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct NoSlippageFile {
    pub pipeline: String,
    pub cohort_seed: u64,
    pub samples: usize,
    /// The bound every subject and quantity must keep \[° or mm\].
    pub bound: f64,
    pub subjects: Vec<NoSlippageSubject>,
    /// The largest change over subjects and quantities, and whether it keeps the bound.
    pub worst_change: f64,
    pub within_bound: bool,
    /// Wall time per stage (s), in the timing file beside the output, not in it.
    #[serde(skip_serializing, default)]
    pub timings_s: BTreeMap<String, f64>,
}

/// The bound of the no-slippage check: adaptive − Opt. at most this on every subject and
/// quantity \[° or mm\] (the filter must not drift on its own).
pub const NO_SLIPPAGE_BOUND: f64 = 0.1;

/// `exocal adaptive-no-slippage --pipeline P --work DIR --out reports/adaptive_no_slippage.json`:
/// the study on the pipeline's cohort with the slippage source off (every other source
/// on, `[error_budget] samples` draws), and per subject the adaptive method's change
/// against the static Opt. calibration. The file is written either way; a change above
/// [`NO_SLIPPAGE_BOUND`] is then a failed check (exit status 1).
pub fn no_slippage(pipeline_path: &Path, work: &Path, out: &Path) -> Result<NoSlippageFile> {
    use super::metrics::Method;
    let pipeline = Pipeline::load(pipeline_path)?;
    let mut c = Cohort::load(cohort_of(&pipeline)?)?;
    set_source(&mut c.spec.errors, "slippage", false)?;
    let samples = pipeline.error_budget.samples;
    let (s, timings_s) = run_study("no slippage", &c, &pipeline, samples, work)?;
    let subjects: Vec<NoSlippageSubject> = s
        .subjects
        .iter()
        .map(|x| {
            let (o, a) = (*x.mae.get(Method::Optimal), *x.mae.get(Method::Adaptive));
            let (worst_change, k) = super::metrics::worst_increase(&o, &a);
            NoSlippageSubject { id: x.id.clone(), optimal: o, adaptive: a, worst_change, worst_metric: k.key().into() }
        })
        .collect();
    let worst = subjects.iter().map(|x| x.worst_change).fold(f64::NEG_INFINITY, f64::max);
    let file = NoSlippageFile {
        pipeline: pipeline_name(pipeline_path),
        cohort_seed: c.spec.seed,
        samples,
        bound: NO_SLIPPAGE_BOUND,
        subjects,
        worst_change: worst,
        within_bound: worst <= NO_SLIPPAGE_BOUND,
        timings_s,
    };
    crate::files::write_json_with_timings(out, &file, &file.timings_s)?;
    if !file.within_bound {
        return Err(Error::CheckFailed(format!(
            "{}: with slippage off the adaptive method is worse than Opt. by {worst:.3} (bound {NO_SLIPPAGE_BOUND})",
            out.display()
        )));
    }
    Ok(file)
}

/// Read `reports/adaptive_no_slippage.json` (report side); errors name the file.
pub fn load_no_slippage(path: &Path) -> Result<NoSlippageFile> {
    crate::files::load_json(path)
}

/// Read `reports/cohorts.json` (report side); errors name the file.
pub fn load_cohorts(path: &Path) -> Result<CohortsFile> {
    crate::files::load_json(path)
}

/// Read `reports/error_budget.json` (report side); errors name the file.
pub fn load_error_budget(path: &Path) -> Result<ErrorBudgetFile> {
    crate::files::load_json(path)
}

/// Where the report looks for the two files: beside the summary.
pub fn beside(summary: &Path, name: &str) -> PathBuf {
    summary.with_file_name(name)
}

/// The pipeline's cohort file, or an error naming the pipeline file.
fn cohort_of(p: &Pipeline) -> Result<&Path> {
    let c = p
        .cohort
        .as_deref()
        .ok_or_else(|| Error::bad_input(&p.source, "key 'cohort' (the twin cohort TOML) is required by this stage"))?;
    if !c.is_file() {
        return Err(Error::bad_input(
            &p.source,
            format!("key 'cohort': {} is not a file (the path is relative to the pipeline file's folder)", c.display()),
        ));
    }
    Ok(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_variants_turn_each_source_off_and_on_alone() {
        let v = budget_variants();
        assert_eq!(v.len(), 2 + 2 * SOURCES.len());
        assert_eq!(v[0], ("all".to_string(), SOURCES.to_vec()));
        assert!(v[1].1.is_empty());
        let no_tilt = v.iter().find(|x| x.0 == "no_tilting").unwrap();
        assert_eq!(no_tilt.1.len(), 5);
        assert!(!no_tilt.1.contains(&"tilting"));
        assert_eq!(v.iter().find(|x| x.0 == "only_slippage").unwrap().1, vec!["slippage"]);
        let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
        let mut c = Cohort::load(&root.join("datasets/maestro-twin/cohort.toml")).unwrap();
        for s in SOURCES {
            set_source(&mut c.spec.errors, s, s == "sensor").unwrap();
        }
        assert_eq!(enabled_sources(&c.spec.errors), vec!["sensor"]);
        assert!(c.spec.errors.sensor.enabled && !c.spec.errors.slippage.enabled && !c.spec.errors.flat_pose.enabled);
        assert!(set_source(&mut c.spec.errors, "gravity", true).is_err());
    }
}
