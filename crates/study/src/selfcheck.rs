//! The twin self-check (`exocal twin-check`): are the calibration's standard errors true?
//! For every subject, digit and link of the digital twin, the calibrated value is compared
//! with the twin's ground truth (the donning's true virtual links in
//! `DATASET/<subject>/truth/flat.json`) and counted as covered when it is within 2
//! standard errors. This is the one place outside the tests that reads the twin's
//! `truth/`; it is **not** a pipeline stage (no stage reads its output; the report appends
//! its Markdown, `twin_check.md`, to `identifiability.md`, labelled "twin self-check against ground truth, not available for real
//! recordings"), and it cannot be run on real recordings, which have no truth.
//!
//! The calibrations are those of `exocal calibrate` with the pipeline's settings and the
//! given weights file (even weights when none), on the ingested calibration phases.

use crate::calibrate::{diagnostics, problem::n_terms, run::load_weights, DigitInput};
use crate::device::Device;
use crate::error::Result;
use crate::model::Digit;
use crate::settings::Pipeline;
use crate::study::evaluate::segments;
use crate::study::stages::load_subjects;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The median of the finite values, NaN for none (the self-check's tables show NaN).
fn median(v: Vec<f64>) -> f64 {
    crate::stats::median(&v).unwrap_or(f64::NAN)
}

/// What the check is, in the words the report shows.
pub const LABEL: &str = "twin self-check against ground truth, not available for real recordings";

/// One subject, digit and link.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Case {
    pub subject: String,
    pub digit: Digit,
    pub link: String,
    pub calibrated_mm: f64,
    pub truth_mm: f64,
    /// Standard error \[mm\]; `None` where the covariance is singular (counted as not covered).
    pub se_mm: Option<f64>,
    pub within_2se: bool,
    /// Within 1 standard error (about 68 % of cases if the errors were normal with that sd).
    #[serde(default)]
    pub within_1se: bool,
}

/// Coverage of a group of cases.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Coverage {
    /// Cases within 2 standard errors (about 95 % if the standard errors were exact).
    pub covered: usize,
    /// Cases within 1 standard error (about 68 %): above it, the standard errors are conservative.
    #[serde(default)]
    pub covered_1se: usize,
    pub total: usize,
    pub fraction: f64,
    /// Median standard error and median |calibrated − truth| \[mm\].
    pub median_se_mm: f64,
    pub median_abs_error_mm: f64,
}

/// The self-check's output (`reports/twin_check.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct TwinCheck {
    pub label: String,
    pub pipeline: String,
    pub weights: String,
    pub overall: Coverage,
    pub by_digit: BTreeMap<Digit, Coverage>,
    pub by_link: BTreeMap<String, Coverage>,
    /// Coverage under other assumed sizes of the unmodelled errors (the same calibrations,
    /// only the standard errors change): how much the coverage owes to those assumptions.
    #[serde(default)]
    pub assumptions: Vec<Assumption>,
    pub cases: Vec<Case>,
}

/// Coverage with the standard errors computed under one assumption about the errors the
/// model does not know about (`diagnostics::Unmodelled`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Assumption {
    pub reference_sd_deg: f64,
    pub mcp_gain_sd: f64,
    /// True for the pipeline's own setting (the one the cases above use).
    pub pipeline: bool,
    pub covered: usize,
    pub covered_1se: usize,
    pub total: usize,
}

/// The assumption grid of the sweep: σ_ref ∈ {0, the pipeline's}, σ_g ∈ {0, 0.05, 0.1, 0.2}
/// and the pipeline's own (deduplicated, in that order).
fn assumption_grid(own: diagnostics::Unmodelled) -> Vec<diagnostics::Unmodelled> {
    let mut grid = Vec::new();
    for r in [0.0, own.reference_sd_rad] {
        for g in [0.0, 0.05, 0.1, 0.2, own.mcp_gain_sd] {
            let u = diagnostics::Unmodelled { reference_sd_rad: r, mcp_gain_sd: g };
            if !grid.contains(&u) {
                grid.push(u);
            }
        }
    }
    grid
}

fn coverage<'a>(cases: impl Iterator<Item = &'a Case> + Clone) -> Coverage {
    let total = cases.clone().count();
    let covered = cases.clone().filter(|c| c.within_2se).count();
    Coverage {
        covered,
        covered_1se: cases.clone().filter(|c| c.within_1se).count(),
        total,
        fraction: covered as f64 / total.max(1) as f64,
        median_se_mm: median(cases.clone().filter_map(|c| c.se_mm).collect()),
        median_abs_error_mm: median(cases.map(|c| (c.calibrated_mm - c.truth_mm).abs()).collect()),
    }
}

/// The true links of a subject's calibration donning, per digit, from `truth/flat.json`.
fn truth_links(dataset: &Path, subject: &str) -> Result<BTreeMap<Digit, Vec<f64>>> {
    let truth = crate::twin::TrialTruth::load(dataset, subject, "flat")?;
    Ok(truth.digits.into_iter().map(|(d, t)| (d, t.donning_links_mm)).collect())
}

/// Run the self-check over every ingested subject of `build` whose truth is in `dataset`.
pub fn twin_check(build: &Path, dataset: &Path, pipeline_path: &Path, weights: Option<&Path>) -> Result<TwinCheck> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let device = Device::load(pipeline.device()?)?;
    let subjects = load_subjects(build, &pipeline, &device)?;
    let w = match weights {
        Some(p) => load_weights(p, &device)?,
        None => BTreeMap::new(),
    };
    let cal = &pipeline.study.calibration;
    let own = diagnostics::Unmodelled::from_settings(cal);
    let grid = assumption_grid(own);
    let own_at = grid.iter().position(|u| *u == own).expect("the grid holds the pipeline's own assumption");
    let mut swept = vec![(0usize, 0usize, 0usize); grid.len()];
    let mut cases = Vec::new();
    for s in &subjects {
        let truth = truth_links(dataset, &s.id)?;
        for (d, data) in &s.calibration {
            let (Ok(model), Some(t)) = (device.digit(*d), truth.get(d)) else { continue };
            let wd = w.get(d).cloned().unwrap_or_else(|| vec![1.0; n_terms(model.kind)]);
            let l2 = segments(s, model)[1];
            let c = DigitInput::new(model, data, s.hand_length_cm, l2, cal).calibrate(&wd);
            let problem = DigitInput::new(model, data, s.hand_length_cm, l2, cal).problem(&wd);
            // One identifiability per assumption of the grid; the pipeline's own is among them.
            let swept_se: Vec<Option<Vec<f64>>> = grid
                .iter()
                .map(|u| diagnostics::identifiability(&problem, &c.links_mm, u).standard_errors_mm)
                .collect();
            for (se, tally) in swept_se.iter().zip(&mut swept) {
                for j in 0..t.len().min(c.links_mm.len()) {
                    let err = (c.links_mm[j] - t[j]).abs();
                    let sej = se.as_ref().map(|v| v[j]);
                    tally.0 += usize::from(sej.is_some_and(|se| err <= 2.0 * se));
                    tally.1 += usize::from(sej.is_some_and(|se| err <= se));
                    tally.2 += 1;
                }
            }
            let own_se = &swept_se[own_at];
            for (j, name) in model.kind.link_names().iter().enumerate() {
                let se = own_se.as_ref().map(|v| v[j]);
                let err = (c.links_mm[j] - t[j]).abs();
                cases.push(Case {
                    subject: s.id.clone(),
                    digit: *d,
                    link: name.to_string(),
                    calibrated_mm: c.links_mm[j],
                    truth_mm: t[j],
                    se_mm: se,
                    within_2se: se.is_some_and(|se| err <= 2.0 * se),
                    within_1se: se.is_some_and(|se| err <= se),
                });
            }
        }
    }
    let mut by_digit = BTreeMap::new();
    let mut by_link = BTreeMap::new();
    let digits: std::collections::BTreeSet<Digit> = cases.iter().map(|c| c.digit).collect();
    for d in digits {
        by_digit.insert(d, coverage(cases.iter().filter(|c| c.digit == d)));
    }
    let links: std::collections::BTreeSet<String> = cases.iter().map(|c| format!("{} {}", c.digit, c.link)).collect();
    for l in links {
        by_link.insert(l.clone(), coverage(cases.iter().filter(|c| format!("{} {}", c.digit, c.link) == l)));
    }
    Ok(TwinCheck {
        label: LABEL.into(),
        pipeline: pipeline_path.display().to_string(),
        weights: weights.map_or("even (all 1)".to_string(), |p| p.display().to_string()),
        overall: coverage(cases.iter()),
        by_digit,
        by_link,
        assumptions: grid
            .iter()
            .zip(&swept)
            .map(|(u, &(covered, covered_1se, total))| Assumption {
                reference_sd_deg: u.reference_sd_rad.to_degrees(),
                mcp_gain_sd: u.mcp_gain_sd,
                pipeline: *u == own,
                covered,
                covered_1se,
                total,
            })
            .collect(),
        cases,
    })
}

/// `exocal twin-check`: run and write the JSON and the Markdown section beside it, both
/// or neither.
pub fn run(build: &Path, dataset: &Path, pipeline: &Path, weights: Option<&Path>, out: &Path) -> Result<TwinCheck> {
    let md = out.with_extension("md");
    if crate::files::is_stdio(out) {
        let r = twin_check(build, dataset, pipeline, weights)?;
        crate::files::write_json(out, &r)?;
        crate::files::write_atomic(&md, markdown_section(&r).as_bytes())?;
        return Ok(r);
    }
    // Created first: a bad output path fails before the work.
    let mut files = vec![crate::files::AtomicFile::create(out)?, crate::files::AtomicFile::create(&md)?];
    let r = twin_check(build, dataset, pipeline, weights)?;
    let contents = [crate::files::json_bytes(out, &r)?, markdown_section(&r).into_bytes()];
    for (f, bytes) in files.iter_mut().zip(contents) {
        let target = f.target().to_path_buf();
        std::io::Write::write_all(f.writer(), &bytes).map_err(|e| crate::error::Error::io(&target, e))?;
    }
    crate::files::commit_all(files)?;
    Ok(r)
}

/// The Markdown section written beside the JSON (`twin_check.md`), which the report
/// appends to `identifiability.md` when it sits beside the summary.
pub fn markdown_section(v: &TwinCheck) -> String {
    let mut o = format!(
        "\n## Standard errors: {}\n\nCalibrated links within 2 standard errors of the twin's true links \
         (pipeline `{}`, weights {}): **{} of {} = {:.0} %** (exact standard errors of normal \
         errors: 95 %); within 1 standard error: {} of {} = {:.0} % (exact: 68 %).\n\n\
         | digit | covered | median SE (mm) | median \\|error\\| (mm) |\n|---|---:|---:|---:|\n",
        v.label,
        v.pipeline,
        v.weights,
        v.overall.covered,
        v.overall.total,
        100.0 * v.overall.fraction,
        v.overall.covered_1se,
        v.overall.total,
        100.0 * v.overall.covered_1se as f64 / v.overall.total.max(1) as f64,
    );
    for (d, c) in &v.by_digit {
        o.push_str(&format!(
            "| {d} | {}/{} ({:.0} %) | {:.2} | {:.2} |\n",
            c.covered,
            c.total,
            100.0 * c.fraction,
            c.median_se_mm,
            c.median_abs_error_mm
        ));
    }
    o.push_str("\n| link | covered | median SE (mm) | median \\|error\\| (mm) |\n|---|---:|---:|---:|\n");
    for (l, c) in &v.by_link {
        o.push_str(&format!(
            "| {l} | {}/{} | {:.2} | {:.2} |\n",
            c.covered, c.total, c.median_se_mm, c.median_abs_error_mm
        ));
    }
    if !v.assumptions.is_empty() {
        o.push_str(
            "\nThe coverage rests on the stated sizes of the errors the model does not know about \
             (`reference_sd_deg`, `mcp_gain_sd`; docs/protocol.md §3): no residual shows a constant or \
             motion-proportional error, the fit absorbs it. The same calibrations under other assumed sizes:\n\n\
             | reference sd (°) | MCP-gain sd | within 2 SE | within 1 SE |\n|---:|---:|---:|---:|\n",
        );
        for a in &v.assumptions {
            let pct = |k: usize| 100.0 * k as f64 / a.total.max(1) as f64;
            o.push_str(&format!(
                "| {:.1} | {:.2}{} | {}/{} ({:.0} %) | {}/{} ({:.0} %) |\n",
                a.reference_sd_deg,
                a.mcp_gain_sd,
                if a.pipeline { " (pipeline)" } else { "" },
                a.covered,
                a.total,
                pct(a.covered),
                a.covered_1se,
                a.total,
                pct(a.covered_1se)
            ));
        }
    }
    o
}
