//! The settings files' schema (SPEC.md §6): the pipeline file (`pipelines/*.toml`) with
//! the study's seed, sample count and weight range (§4), the calibration settings (§3:
//! solver, prior, input checks), the sensitivity analysis and the report's choices.
//!
//! This module owns the schema, its defaults and its range checks, and no logic of the
//! stages that read it (`calibrate`, `sensitivity`, `study`, `report`): it imports none
//! of them. Parsed with `deny_unknown_fields`: a misspelt key is an error naming the file.
//!
//! ```toml
//! cohort = "datasets/maestro-twin/cohort.toml"
//! device = "pipelines/devices/maestro-twin.toml"
//! [study]
//! seed = 20260201
//! samples = 500
//! weight_range = [0.0, 10.0]
//! [study.calibration]
//! decimate_hz = 100.0
//! normalisation = "per_phase_mean"   # or "single_mean" (the paper's one 1/N)
//! [study.calibration.solver]  # method = "lm" | "bfgs"; LM: gtol, xtol, ftol, max_iter, initial_damping
//! [study.calibration.solver.bfgs]  # fminunc-like: optimality/step/function tolerances, limits, gradient
//! [study.calibration.prior]   # x2_sigma_fraction, x2_lambda, other_sigma_mm, other_lambda
//! [study.calibration.checks]  # min_duration_s, min_samples, flat_max_alpha2_range_deg
//! ```
//! Paths are relative to the working directory (`make` runs from the repository root).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Settings of the weight search, averaging and validation (SPEC.md §4).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StudySettings {
    /// Seed of every random draw of the study.
    pub seed: u64,
    /// Weight vectors drawn per subject and digit.
    pub samples: usize,
    /// Each weight is drawn uniformly in [low, high].
    pub weight_range: [f64; 2],
    /// Subjects to run (ids); absent = every subject of the cohort.
    #[serde(default)]
    pub subjects: Option<Vec<String>>,
    /// Calibration settings.
    pub calibration: CalibrationSettings,
}

impl StudySettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        if self.samples == 0 {
            return Err("study.samples must be >= 1".into());
        }
        let [lo, hi] = self.weight_range;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            return Err(format!("study.weight_range must be [low, high] with 0 <= low < high, found [{lo}, {hi}]"));
        }
        self.calibration.check().map_err(|m| format!("study.calibration.{m}"))
    }
}

/// The pipeline file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Cohort description (TOML).
    pub cohort: PathBuf,
    /// Device description (TOML).
    pub device: PathBuf,
    /// Study settings.
    pub study: StudySettings,
    /// The sensitivity analysis (SPEC.md §6); defaults when absent.
    #[serde(default)]
    pub sensitivity: SensitivitySettings,
    /// What the report shows (subject of Fig. 9/10, poses, planes); defaults when absent.
    #[serde(default)]
    pub report: ReportSettings,
}

/// Joint angles per drawn digit \[deg\].
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PosePerDigit {
    pub index: Vec<f64>,
    pub thumb: Vec<f64>,
}

/// The `[report]` table: choices of what the figures show.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ReportSettings {
    /// Subject of the trajectory and pinch figures (paper Fig. 9, 10); the first
    /// validated subject when absent from the data.
    pub trajectory_subject: String,
    /// Repetition shown in those figures.
    pub trajectory_repetition: usize,
    /// Pose of the linkage drawing (paper Fig. 2) \[deg\], device joint order.
    pub linkage_pose_deg: PosePerDigit,
    /// The thumb plane in the hand frame for the pinch figure (SPEC.md §5): through this
    /// point \[mm\], H's XY plane turned by the tilt about H's X axis \[deg\].
    pub thumb_plane_origin_mm: [f64; 3],
    pub thumb_plane_tilt_deg: f64,
}

impl Default for ReportSettings {
    fn default() -> Self {
        ReportSettings {
            trajectory_subject: "S6".into(),
            trajectory_repetition: 1,
            linkage_pose_deg: PosePerDigit { index: vec![40.0, 50.0], thumb: vec![70.0, 30.0, 40.0] },
            thumb_plane_origin_mm: [-55.0, -5.0, 25.0],
            thumb_plane_tilt_deg: 40.0,
        }
    }
}

impl Pipeline {
    /// Load and check a pipeline file.
    pub fn load(path: &Path) -> Result<Pipeline> {
        let p: Pipeline = crate::util::load_toml(path)?;
        p.study.check().map_err(|m| Error::bad_input(path, m))?;
        Ok(p)
    }
}

/// Everything a calibration needs besides its data and weights (pipeline file,
/// `[study.calibration]`; the defaults equal `pipelines/paper.toml`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CalibrationSettings {
    /// Rate the calibration recordings are decimated to \[Hz\].
    pub decimate_hz: f64,
    /// How the data rows are averaged (default: per-phase means).
    #[serde(default)]
    pub normalisation: Normalisation,
    /// Uncertainty (sd) of the protocol's joint references — flat hand 0°, thumb CMC ψ0,
    /// extended PIP/IP 0° — used only by the standard errors \[deg\] (default 3).
    #[serde(default = "default_reference_sd_deg")]
    pub reference_sd_deg: f64,
    /// Solver choice and tolerances.
    pub solver: SolverSettings,
    /// The prior on the links (SPEC.md §3).
    pub prior: PriorSettings,
    /// Checks on the calibration recordings.
    pub checks: InputChecks,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            decimate_hz: 100.0,
            normalisation: Normalisation::default(),
            reference_sd_deg: default_reference_sd_deg(),
            solver: SolverSettings::default(),
            prior: PriorSettings::default(),
            checks: InputChecks::default(),
        }
    }
}

fn default_reference_sd_deg() -> f64 {
    3.0
}

impl CalibrationSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        if !(self.reference_sd_deg.is_finite() && self.reference_sd_deg >= 0.0) {
            return Err(format!("reference_sd_deg must be a finite number >= 0, found {}", self.reference_sd_deg));
        }
        if !(self.decimate_hz.is_finite() && self.decimate_hz > 0.0) {
            return Err(format!("decimate_hz must be a positive rate, found {}", self.decimate_hz));
        }
        self.solver.check()?;
        self.prior.check()?;
        self.checks.check()
    }
}

/// How the data rows of the cost are averaged (`[study.calibration] normalisation`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Normalisation {
    /// Each phase contributes the mean over its own samples: `Σ_k w_k·mean_{i∈φ(k)} Δ²`
    /// (SPEC.md §3; a longer recording does not outweigh the other phase). The default.
    #[default]
    PerPhaseMean,
    /// The paper's single `1/N` over both phases' samples, `N = N_φ1 + N_φ2`:
    /// `(1/N)·Σ_k w_k·Σ_{i∈φ(k)} Δ²` (paper Eqs. 3–4 read with one sum over all samples).
    SingleMean,
}

/// Which solver minimises the calibration cost (`[study.calibration.solver] method`).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SolverMethod {
    /// exocal's Levenberg–Marquardt with closure-aware step rejection (the default).
    #[default]
    Lm,
    /// argmin's BFGS with a Moré–Thuente line search, stopped like MATLAB `fminunc`'s
    /// quasi-Newton algorithm (the paper's solver family).
    Bfgs,
}

/// How the BFGS solver gets its gradient.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum GradientSource {
    /// Exact (dual numbers), each evaluation counted once.
    #[default]
    Exact,
    /// Forward differences with fminunc's default step `sqrt(eps)·max(|x_j|, 1)`; each
    /// gradient costs `n` extra cost evaluations, counted against the evaluation limit
    /// (fminunc's default when no gradient is supplied).
    ForwardDifference,
}

/// The BFGS solver's stopping rules (`[study.calibration.solver.bfgs]`), named after
/// MATLAB `fminunc`'s options; the defaults are fminunc's quasi-Newton defaults. The
/// mapping is documented where they are applied (`calibrate::bfgs`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BfgsSettings {
    /// `OptimalityTolerance`: stop when `‖∇f‖∞ ≤ tol·max(1, ‖∇f(x0)‖∞)` (default 1e-6).
    pub optimality_tolerance: f64,
    /// `StepTolerance`: stop when `‖x_k − x_{k−1}‖₂ < tol·(1 + ‖x_{k−1}‖₂)` (default 1e-6).
    pub step_tolerance: f64,
    /// `FunctionTolerance`: stop when `|f_k − f_{k−1}| < tol·max(1, |f_{k−1}|)`; 0 turns
    /// the test off (default 0: the brief's four fminunc limits; see `calibrate::bfgs`).
    pub function_tolerance: f64,
    /// `MaxIterations` (default 400).
    pub max_iterations: usize,
    /// `MaxFunctionEvaluations` per parameter: the limit is this × n (default 100).
    pub max_function_evaluations_per_param: usize,
    /// Exact or forward-difference gradient (default exact).
    pub gradient: GradientSource,
}

impl Default for BfgsSettings {
    fn default() -> Self {
        BfgsSettings {
            optimality_tolerance: 1e-6,
            step_tolerance: 1e-6,
            function_tolerance: 0.0,
            max_iterations: 400,
            max_function_evaluations_per_param: 100,
            gradient: GradientSource::Exact,
        }
    }
}

impl BfgsSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("optimality_tolerance", self.optimality_tolerance),
            ("step_tolerance", self.step_tolerance),
            ("function_tolerance", self.function_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("solver.bfgs.{name} must be a finite number >= 0, found {v}"));
            }
        }
        if self.max_iterations == 0 {
            return Err("solver.bfgs.max_iterations must be >= 1".into());
        }
        if self.max_function_evaluations_per_param == 0 {
            return Err("solver.bfgs.max_function_evaluations_per_param must be >= 1".into());
        }
        Ok(())
    }
}

/// Solver choice and tolerances (pipeline file `[study.calibration.solver]`). `gtol` …
/// `initial_damping` are the Levenberg–Marquardt solver's; `bfgs` the BFGS solver's.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverSettings {
    /// `"lm"` (default) or `"bfgs"`.
    #[serde(default)]
    pub method: SolverMethod,
    /// Gradient tolerance on `‖Jᵀr‖∞`.
    pub gtol: f64,
    /// Relative step tolerance.
    pub xtol: f64,
    /// Relative cost-decrease tolerance.
    pub ftol: f64,
    /// Maximum number of trial steps.
    pub max_iter: usize,
    /// Initial damping μ0 (relative to the Marquardt scaling).
    pub initial_damping: f64,
    /// BFGS stopping rules (used when `method = "bfgs"`); fminunc's defaults when absent.
    #[serde(default)]
    pub bfgs: BfgsSettings,
}

impl Default for SolverSettings {
    fn default() -> Self {
        SolverSettings {
            method: SolverMethod::Lm,
            gtol: 1e-12,
            xtol: 1e-8,
            ftol: 1e-9,
            max_iter: 200,
            initial_damping: 1e-3,
            bfgs: BfgsSettings::default(),
        }
    }
}

impl SolverSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in
            [("gtol", self.gtol), ("xtol", self.xtol), ("ftol", self.ftol), ("initial_damping", self.initial_damping)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("solver.{name} must be a finite number >= 0, found {v}"));
            }
        }
        if self.initial_damping == 0.0 {
            return Err("solver.initial_damping must be > 0".into());
        }
        if self.max_iter == 0 {
            return Err("solver.max_iter must be >= 1".into());
        }
        self.bfgs.check()
    }
}

/// Prior settings (pipeline file `[study.calibration.prior]`, SPEC.md §3).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PriorSettings {
    /// σ of the x2 (segment-1 length) prior as a fraction of its anthropometric mean.
    pub x2_sigma_fraction: f64,
    /// λ of the x2 prior.
    pub x2_lambda: f64,
    /// σ of every other link's prior, around its nominal value \[mm\].
    pub other_sigma_mm: f64,
    /// λ of every other link's prior.
    pub other_lambda: f64,
}

impl Default for PriorSettings {
    fn default() -> Self {
        PriorSettings { x2_sigma_fraction: 0.04, x2_lambda: 1.0, other_sigma_mm: 5.0, other_lambda: 1e-6 }
    }
}

impl PriorSettings {
    /// The paper's cost exactly: no prior.
    pub fn none() -> Self {
        PriorSettings { x2_lambda: 0.0, other_lambda: 0.0, ..Self::default() }
    }

    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), String> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(format!("prior.{name} must be > 0, found {v}"))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(format!("prior.{name} must be >= 0, found {v}"))
            }
        };
        pos("x2_sigma_fraction", self.x2_sigma_fraction)?;
        pos("other_sigma_mm", self.other_sigma_mm)?;
        nonneg("x2_lambda", self.x2_lambda)?;
        nonneg("other_lambda", self.other_lambda)
    }
}

/// Checks on calibration recordings (pipeline file `[study.calibration.checks]`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct InputChecks {
    /// Minimum duration of each phase \[s\].
    pub min_duration_s: f64,
    /// Minimum samples of each phase after decimation.
    pub min_samples: usize,
    /// Maximum range (max − min) of the α2 sensor over the flat phase \[deg\].
    pub flat_max_alpha2_range_deg: f64,
}

impl Default for InputChecks {
    fn default() -> Self {
        InputChecks { min_duration_s: 1.0, min_samples: 50, flat_max_alpha2_range_deg: 3.0 }
    }
}

impl InputChecks {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> std::result::Result<(), String> {
        if !(self.min_duration_s.is_finite() && self.min_duration_s >= 0.0) {
            return Err(format!("checks.min_duration_s must be >= 0, found {}", self.min_duration_s));
        }
        if !(self.flat_max_alpha2_range_deg.is_finite() && self.flat_max_alpha2_range_deg > 0.0) {
            return Err(format!(
                "checks.flat_max_alpha2_range_deg must be > 0, found {}",
                self.flat_max_alpha2_range_deg
            ));
        }
        Ok(())
    }
}

/// Settings of the analysis (a `[sensitivity]` table of the pipeline file).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySettings {
    /// Digit to analyse.
    pub digit: String,
    /// Perturbations \[%\], e.g. −10 … 10.
    pub perturbations_pct: Vec<f64>,
    /// End of the MCP ramp \[deg\] (from 0).
    pub mcp_end_deg: f64,
    /// End of the PIP ramp \[deg\] (from 0).
    pub pip_end_deg: f64,
    /// Number of poses along the motion.
    pub samples: usize,
}

impl Default for SensitivitySettings {
    fn default() -> Self {
        SensitivitySettings {
            digit: "index".into(),
            perturbations_pct: (-5..=5).map(|k| 2.0 * k as f64).collect(),
            mcp_end_deg: 70.0,
            pip_end_deg: 80.0,
            samples: 200,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo(p: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
    }

    #[test]
    fn pipeline_files_parse_and_paper_calibration_equals_defaults() {
        let paper = Pipeline::load(&repo("pipelines/paper.toml")).unwrap();
        assert_eq!(paper.study.samples, 500);
        assert_eq!(paper.study.weight_range, [0.0, 10.0]);
        assert_eq!(paper.study.subjects, None);
        // The CLI's defaults (no --pipeline) are the paper's settings.
        assert_eq!(paper.study.calibration, CalibrationSettings::default());
        let ci = Pipeline::load(&repo("pipelines/ci.toml")).unwrap();
        assert_eq!(ci.study.samples, 50);
        assert_eq!(ci.study.subjects.as_ref().map(Vec::len), Some(3));
        assert_eq!(ci.study.calibration, paper.study.calibration);
        assert_eq!((ci.study.seed, &ci.cohort, &ci.device), (paper.study.seed, &paper.cohort, &paper.device));
    }

    #[test]
    fn unknown_keys_and_bad_ranges_are_refused_naming_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string(repo("pipelines/paper.toml")).unwrap();
        let f = dir.path().join("p.toml");
        std::fs::write(&f, text.replace("samples = 500", "sample = 500")).unwrap();
        let e = Pipeline::load(&f).unwrap_err().to_string();
        assert!(e.contains("p.toml") && e.contains("sample"), "{e}");
        std::fs::write(&f, text.replace("weight_range = [0.0, 10.0]", "weight_range = [5.0, 1.0]")).unwrap();
        let e = Pipeline::load(&f).unwrap_err().to_string();
        assert!(e.contains("p.toml") && e.contains("weight_range"), "{e}");
        std::fs::write(&f, text.replace("max_iter = 200", "max_iter = 0")).unwrap();
        let e = Pipeline::load(&f).unwrap_err().to_string();
        assert!(e.contains("solver.max_iter"), "{e}");
    }
}
