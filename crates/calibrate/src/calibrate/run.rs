//! `exocal calibrate` (docs/formats.md §7): the two phase recordings of one donning → a links
//! file with diagnostics (cost, iterations, termination, identifiability, weights).
//!
//! Every digit present in the device and in both recordings is calibrated. Weights come
//! from an optional JSON file `{"index": [6 numbers], "middle": […], "thumb": [8 numbers]}`;
//! a digit missing from it gets even weights (all 1). Settings (decimation, solver, prior,
//! checks) come from the pipeline file's `[study.calibration]` when one is given, else the
//! defaults (the values of `pipelines/paper.toml`).
//!
//! Provenance: the links file records what produced it — `tool` (name, version),
//! `hand_length_cm` used and `hand_length_default` (true when `--hand-length-cm` was not
//! given: the device's reference hand, also said on stderr), `weights_file` and its
//! `weights_sha256` (null when even weights), `pipeline` and `calibration_settings`
//! (normalisation, solver, prior as applied); per digit the solver's report (cost,
//! iterations, evaluations, termination, `cost_by_iteration` from argmin's observer), the
//! weights as given, the prior as applied (λ scaled by the mean weight) and the
//! identifiability with its standard errors.

use super::{diagnostics, problem, solve_problem, DigitInput};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::{
    CalibrateProvenance, CalibrationRecord, CalibrationSettingsRecord, DigitLinks, HandLength, LinksFile, PhaseSamples,
    Provenance, Tool,
};
use crate::formats::recording::ExoRecording;
use crate::model::Digit;
use crate::settings::CalibrationSettings;
use std::collections::BTreeMap;
use std::path::Path;

/// Arguments of `exocal calibrate`.
#[derive(Clone, Debug)]
pub struct CalibrateArgs<'a> {
    pub device: &'a Path,
    pub phases: Phases<'a>,
    pub weights: Option<&'a Path>,
    pub hand_length_cm: Option<f64>,
    pub pipeline: Option<&'a Path>,
    pub out: &'a Path,
}

/// The two phase recordings of `exocal calibrate`: exo CSV files (`--flat`, `--mcp`), or
/// recordings already read, e.g. a subject's ingested flat-hand and MCP-flexion trials
/// (`--build`, `--subject`: an XDF session's trials, cut between their events).
#[derive(Clone, Copy, Debug)]
pub enum Phases<'a> {
    Files { flat: &'a Path, mcp: &'a Path },
    Read { flat: &'a ExoRecording, mcp: &'a ExoRecording },
}

/// One line per calibrated digit, for the terminal.
#[derive(Clone, Debug)]
pub struct DigitSummary {
    pub digit: Digit,
    pub cost: f64,
    pub iterations: usize,
    pub termination: crate::calibration::Termination,
    pub near_null: Vec<String>,
    pub not_closed: usize,
}

impl DigitSummary {
    /// `index: cost 1.2e-4 after 9 iterations, converged (…); free direction(s): x2 − x3`.
    pub fn line(&self) -> String {
        let mut s = format!(
            "{}: cost {:.3e} after {} iterations, {}",
            self.digit, self.cost, self.iterations, self.termination
        );
        if !self.near_null.is_empty() {
            s.push_str(&format!(
                "; not determined by the recordings (held by the prior): {}",
                self.near_null.join(", ")
            ));
        }
        if self.not_closed > 0 {
            s.push_str(&format!("; warning: {} samples do not close", self.not_closed));
        }
        s
    }
}

/// Read a weights file: per digit of the device, K non-negative numbers.
pub fn load_weights(path: &Path, device: &Device) -> Result<BTreeMap<Digit, Vec<f64>>> {
    let v: serde_json::Value = crate::files::load_json(path)?;
    let obj = v.as_object().ok_or_else(|| {
        Error::bad_input(
            path,
            "expected a JSON object {\"index\": [6 numbers], \"middle\": [...], \"thumb\": [8 numbers]}",
        )
    })?;
    let mut out = BTreeMap::new();
    for (digit, val) in obj {
        let model = device.digit_named(digit).map_err(|e| Error::invalid(path, e))?;
        let arr = val.as_array().ok_or_else(|| {
            Error::bad_input(path, format!("digit '{digit}': expected an array of weights, found {val}"))
        })?;
        let mut w = Vec::with_capacity(arr.len());
        for (i, x) in arr.iter().enumerate() {
            let f = x.as_f64().ok_or_else(|| {
                Error::bad_input(path, format!("digit '{digit}': weight w{} must be a number, found {x}", i + 1))
            })?;
            w.push(f);
        }
        problem::check_weights(model, &w).map_err(|e| Error::invalid(path, e))?;
        out.insert(model.digit, w);
    }
    Ok(out)
}

/// Calibration settings from a pipeline file, or the defaults.
pub fn load_settings(pipeline: Option<&Path>) -> Result<CalibrationSettings> {
    match pipeline {
        Some(p) => Ok(crate::settings::Pipeline::load(p)?.study.calibration),
        None => Ok(CalibrationSettings::default()),
    }
}

/// Where the weights came from, for the links file's provenance (`weights_file`,
/// `weights_sha256`).
#[derive(Clone, Debug)]
pub struct WeightsSource {
    /// The file's name as given (or a description of an in-memory source).
    pub file: String,
    /// SHA-256 of the file's bytes (or of the in-memory weights as JSON).
    pub sha256: String,
}

/// What one calibration of a donning is computed from: the device, the two phase
/// recordings (from files or from memory), the weights (per digit; a digit missing gets
/// even weights), the hand length, the settings and, for the provenance, where the
/// weights and the settings came from.
#[derive(Clone, Debug)]
pub struct CalibrateInputs<'a> {
    pub device: &'a Device,
    pub flat: &'a ExoRecording,
    pub mcp: &'a ExoRecording,
    pub weights: &'a BTreeMap<Digit, Vec<f64>>,
    pub weights_source: Option<WeightsSource>,
    pub hand_length_cm: Option<f64>,
    pub settings: &'a CalibrationSettings,
    /// The pipeline file's name, when the settings came from one.
    pub pipeline: Option<&'a Path>,
}

/// A calibration: the links file (not yet written), one summary line per digit, the
/// checks that failed (the links are then not to be trusted) and the notice about an
/// assumed hand length, if any.
#[derive(Clone, Debug)]
pub struct CalibrateOutput {
    pub links: LinksFile,
    pub summary: Vec<DigitSummary>,
    pub check_failures: Vec<String>,
    pub notice: Option<String>,
}

impl CalibrateOutput {
    /// The error `calibrate` exits with when a check failed (status 1), naming where the
    /// links were written (`out`).
    pub fn check_error(&self, out: &str) -> Option<Error> {
        if self.check_failures.is_empty() {
            return None;
        }
        let lines: Vec<String> = self.summary.iter().map(DigitSummary::line).collect();
        Some(Error::CheckFailed(format!(
            "calibrate: the recordings do not determine the links ({}); {out} was written with its diagnostics (checks_failed) but is not to be trusted\n  {}",
            self.check_failures.join("; "),
            lines.join("\n  ")
        )))
    }
}

/// Check a hand length given on the command line or by a caller.
pub fn check_hand_length(hand_length_cm: Option<f64>) -> Result<()> {
    match hand_length_cm {
        Some(hl) if !(hl.is_finite() && hl > 0.0) => {
            Err(Error::Usage(format!("--hand-length-cm must be a positive number, found {hl}")))
        }
        _ => Ok(()),
    }
}

/// The weights' provenance for a weights file: its name and the SHA-256 of its bytes.
pub fn weights_file_source(path: &Path) -> Result<WeightsSource> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    Ok(WeightsSource { file: path.display().to_string(), sha256: crate::files::sha256_hex(&bytes) })
}

/// What `exocal calibrate` did: the per-digit summary lines, the notice for the person
/// running it (printed by the caller, unless quiet) and, when the identifiability checks
/// failed, the error to exit with ([`Error::CheckFailed`]) although the links file was
/// written with its diagnostics.
#[derive(Debug)]
pub struct CalibrateRun {
    pub summary: Vec<DigitSummary>,
    pub notice: Option<String>,
    pub failed_checks: Option<Error>,
}

/// Run `exocal calibrate`; writes the links file atomically. The library prints nothing:
/// the notice and the failed checks come back in the [`CalibrateRun`].
pub fn run(args: &CalibrateArgs<'_>) -> Result<CalibrateRun> {
    let device = Device::load(args.device)?;
    let settings = load_settings(args.pipeline)?;
    check_hand_length(args.hand_length_cm)?;
    let (weights, weights_source) = match args.weights {
        Some(p) => (load_weights(p, &device)?, Some(weights_file_source(p)?)),
        None => (BTreeMap::new(), None),
    };
    let read;
    let (flat, mcp) = match args.phases {
        Phases::Files { flat, mcp } => {
            read = (ExoRecording::read(flat, &device)?, ExoRecording::read(mcp, &device)?);
            (&read.0, &read.1)
        }
        Phases::Read { flat, mcp } => (flat, mcp),
    };
    let inputs = CalibrateInputs {
        device: &device,
        flat,
        mcp,
        weights: &weights,
        weights_source,
        hand_length_cm: args.hand_length_cm,
        settings: &settings,
        pipeline: args.pipeline,
    };
    let cal = calibrate(&inputs)?;
    cal.links.save(args.out)?;
    let failed_checks = cal.check_error(&args.out.display().to_string());
    Ok(CalibrateRun { summary: cal.summary, notice: cal.notice, failed_checks })
}

/// Calibrate every digit present in the device and in both recordings (module docs);
/// writes nothing.
pub fn calibrate(inputs: &CalibrateInputs<'_>) -> Result<CalibrateOutput> {
    let CalibrateInputs { device, flat, mcp, weights, ref weights_source, hand_length_cm, settings, pipeline } =
        *inputs;
    check_hand_length(hand_length_cm)?;
    let digits: Vec<Digit> =
        device.digits.keys().copied().filter(|d| flat.digits.contains_key(d) && mcp.digits.contains_key(d)).collect();
    if digits.is_empty() {
        return Err(Error::bad_input(
            &flat.path,
            format!(
                "no digit of device '{}' ({}) has columns in both {} and {}",
                device.name,
                device.digits.keys().map(|d| d.as_str()).collect::<Vec<_>>().join(", "),
                flat.path.display(),
                mcp.path.display()
            ),
        ));
    }
    let mut out = BTreeMap::new();
    let mut summary = Vec::new();
    let mut check_failures = Vec::new();
    let mut hand_lengths = BTreeMap::new();
    for digit in digits {
        let model = &device.digits[&digit];
        let data = crate::calibrate::input::calibration_data(flat, mcp, digit, settings.decimate_hz)?;
        super::input::check_data(&data, digit, flat, mcp, &settings.checks)?;
        let w = weights.get(&digit).cloned().unwrap_or_else(|| vec![1.0; problem::n_terms(model.kind)]);
        let hl = hand_length_cm.unwrap_or(model.reference_hand_length_cm);
        hand_lengths.insert(digit, hl);
        let segments_mm = match hand_length_cm {
            Some(h) => model.segments_for_hand(h),
            None => model.nominal_segments,
        };
        let l2 = segments_mm[1];
        let problem = DigitInput::new(model, &data, hl, l2, settings).problem(&w);
        let cal = solve_problem(model, &problem, settings, true);
        let prior = problem.prior().clone();
        let ident =
            diagnostics::identifiability(&problem, &cal.links_mm, &diagnostics::Unmodelled::from_settings(settings));
        let failed = super::checks::failed_checks(model, &data, &prior, &ident, &flat.path, &mcp.path);
        check_failures.extend(failed.iter().map(|m| format!("{digit}: {m}")));
        summary.push(DigitSummary {
            digit,
            cost: cal.solve.cost,
            iterations: cal.solve.iterations,
            termination: cal.solve.termination,
            near_null: ident.near_null.iter().map(|d| d.description.clone()).collect(),
            not_closed: cal.not_closed,
        });
        // The residual the calibrated links leave on these recordings: `track --adapt` follows
        // only the change from it (crate::adapt).
        let baseline = crate::calibration::Baseline::fit(model, &cal.links_mm, l2, &data);
        let record = CalibrationRecord {
            adapt_baseline: Some(baseline),
            checks_failed: failed,
            cost: cal.solve.cost,
            cost_by_iteration: cal.solve.cost_trace.clone(),
            data_cost: cal.data_cost,
            evaluations: cal.solve.evaluations,
            identifiability: ident,
            initial_cost: cal.solve.initial_cost,
            iterations: cal.solve.iterations,
            not_closed_samples: cal.not_closed,
            prior,
            samples: PhaseSamples { flat: data.flat.sensors.len(), mcp: data.mcp.sensors.len() },
            termination: cal.solve.termination,
            termination_text: cal.solve.termination.to_string(),
            weights: w,
        };
        out.insert(digit, DigitLinks::calibrated(cal.links_mm, segments_mm, record));
    }
    let used: Vec<f64> = hand_lengths.values().copied().collect();
    let hand_length_used = match hand_length_cm {
        Some(hl) => HandLength::One(hl),
        None if used.windows(2).all(|p| p[0] == p[1]) => HandLength::One(used.first().copied().unwrap_or(f64::NAN)),
        None => HandLength::PerDigit(hand_lengths),
    };
    let notice = hand_length_cm.is_none().then(|| {
        let shown = match &hand_length_used {
            HandLength::One(hl) => serde_json::Value::from(*hl).to_string(),
            HandLength::PerDigit(m) => m.iter().map(|(d, hl)| format!("{d} {hl}")).collect::<Vec<_>>().join(", "),
        };
        format!(
            "calibrate: no --hand-length-cm given; assumed the device's reference hand length {shown} cm (segments and x2 prior)"
        )
    });
    let provenance = CalibrateProvenance {
        calibration_settings: CalibrationSettingsRecord {
            decimate_hz: settings.decimate_hz,
            normalisation: settings.normalisation,
            prior: settings.prior.clone(),
            prior_lambda_scaled_by_mean_weight: true,
            solver: settings.solver.clone(),
        },
        flat_recording: flat.path.display().to_string(),
        hand_length_cm: hand_length_used,
        hand_length_default: hand_length_cm.is_none(),
        mcp_recording: mcp.path.display().to_string(),
        pipeline: pipeline.map(|p| p.display().to_string()),
        tool: Tool { name: "exocal".into(), version: env!("CARGO_PKG_VERSION").into() },
        weights_file: weights_source.as_ref().map(|w| w.file.clone()),
        weights_sha256: weights_source.as_ref().map(|w| w.sha256.clone()),
    };
    let links = LinksFile {
        device: device.name.clone(),
        digits: out,
        provenance: Provenance::Calibrate(Box::new(provenance)),
        unknown: serde_json::Map::new(),
    };
    Ok(CalibrateOutput { links, summary, check_failures, notice })
}
