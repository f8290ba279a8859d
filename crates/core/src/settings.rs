//! The settings files' schema (docs/formats.md §6): the pipeline file (`pipelines/*.toml`) with
//! the study's seed, sample count and weight range (§4), the calibration settings (§3:
//! solver, prior, input checks), the sensitivity analysis and the report's choices.
//!
//! This module owns the schema, its defaults and its range checks, and no logic of the
//! stages that read it (`calibrate`, `sensitivity`, `study`, `report`): it imports none
//! of them. Parsed with `deny_unknown_fields`: a misspelt key is an error naming the file.
//!
//! ```toml
//! cohort = "../datasets/maestro-twin/cohort.toml"   # optional: no stage reads it
//! device = "devices/maestro-twin.toml"              # required by search and validate
//! [study]
//! seed = 20260201
//! samples = 500
//! weight_range = [0.0, 10.0]
//! [study.calibration]
//! decimate_hz = 100.0
//! normalisation = "per_phase_mean"   # or "single_mean" (the paper's one 1/N)
//! [study.calibration.solver]  # method = "lm" | "bfgs"; LM: gtol, xtol, ftol, max_iter, initial_damping
//! [study.calibration.solver.bfgs]  # fminunc-like: optimality/step/function tolerances, limits, gradient, line_search
//! [study.calibration.prior]   # x2_sigma_fraction, x2_lambda, other_sigma_mm, other_lambda
//! [study.calibration.checks]  # min_duration_s, min_samples, flat_max_alpha2_range_deg
//! ```
//! Paths inside the file are relative to the file's own folder (absolute paths are kept),
//! so a pipeline runs the same from any working directory.

use crate::error::{Error, Result};
use crate::geometry::V2;
use crate::model::Digit;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A pipeline setting outside its range or inconsistent with another; the message names
/// the key (with its table, `study.calibration.solver.max_iter`) and what was expected.
/// [`Pipeline::load`] converts it into [`Error::Invalid`] naming the file (exit status 2).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SettingsError {
    /// A count or number outside its allowed range.
    #[error(transparent)]
    Range(#[from] crate::files::RangeError),
    /// A number that breaks its bound; `expected` is e.g. `">= 0"` or `"a finite number >= 0"`.
    #[error("{key} must be {expected}, found {found}")]
    Bound { key: String, expected: String, found: f64 },
    /// A value (a count, a flag) that breaks its bound; `expected` is e.g. `">= 1"`.
    #[error("{key} must be {expected}")]
    Unmet { key: String, expected: String },
    /// A list of numbers with one that is not finite.
    #[error("{key}: expected finite numbers, found {found}")]
    NotFinite { key: String, found: f64 },
    /// `weight_range` is not `[low, high]` with `0 <= low < high`.
    #[error("{key} must be [low, high] with 0 <= low < high, found [{lo}, {hi}]")]
    WeightRange { key: String, lo: f64, hi: f64 },
    /// `adapt.links` names too few or too many links.
    #[error("{key} must name one or two links, found {found}")]
    LinkCount { key: String, found: usize },
    /// `cohorts.seeds` does not list one seed per cohort.
    #[error("cohorts.seeds has {seeds} seeds for cohorts.count = {count}")]
    SeedCount { seeds: usize, count: usize },
    /// `extended.phases` is empty.
    #[error("extended.phases is empty: expected [\"chosen\"] or candidate names")]
    NoPhases,
    /// `extended.phases` names a phase that is not a candidate.
    #[error("extended.phases: unknown phase '{phase}' (expected \"chosen\" or one of {})", EXTENDED_PHASES.join(", "))]
    UnknownPhase { phase: String },
}

impl SettingsError {
    fn bound(key: impl Into<String>, expected: impl Into<String>, found: f64) -> Self {
        SettingsError::Bound { key: key.into(), expected: expected.into(), found }
    }

    fn unmet(key: impl Into<String>, expected: impl Into<String>) -> Self {
        SettingsError::Unmet { key: key.into(), expected: expected.into() }
    }

    /// The same error with `prefix` put before its key (`"study.calibration."` + `"solver.max_iter"`).
    pub fn within(self, prefix: &str) -> Self {
        let pre = |key: String| format!("{prefix}{key}");
        match self {
            SettingsError::Range(e) => SettingsError::Range(e.within(prefix)),
            SettingsError::Bound { key, expected, found } => SettingsError::Bound { key: pre(key), expected, found },
            SettingsError::Unmet { key, expected } => SettingsError::Unmet { key: pre(key), expected },
            SettingsError::NotFinite { key, found } => SettingsError::NotFinite { key: pre(key), found },
            SettingsError::WeightRange { key, lo, hi } => SettingsError::WeightRange { key: pre(key), lo, hi },
            SettingsError::LinkCount { key, found } => SettingsError::LinkCount { key: pre(key), found },
            other
            @ (SettingsError::SeedCount { .. } | SettingsError::NoPhases | SettingsError::UnknownPhase { .. }) => other,
        }
    }
}

/// Most weight vectors a study may draw per subject and digit (`study.samples`): the paper
/// draws 500 (≈ 24 s for 7 subjects on 2 cores), so this bounds a search to about a day.
pub const MAX_SAMPLES: usize = 100_000;
/// Most subjects a pipeline may select.
pub const MAX_SUBJECTS: usize = 10_000;
/// Most solver iterations (`solver.max_iter`).
pub const MAX_ITER: usize = 100_000;
/// Highest decimation rate \[Hz\].
pub const MAX_RATE_HZ: f64 = 100_000.0;
/// Most poses and perturbations of the sensitivity analysis.
pub const MAX_SENSITIVITY_SAMPLES: usize = 1_000_000;
pub const MAX_PERTURBATIONS: usize = 1_000;

/// Settings of the weight search, averaging and validation (docs/protocol.md §4).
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
    /// Calibration settings; the defaults (those of `pipelines/paper.toml`) when absent.
    #[serde(default)]
    pub calibration: CalibrationSettings,
    /// The adaptive tracker (method "adaptive"); defaults when absent.
    #[serde(default)]
    pub adapt: AdaptSettings,
    /// The uncalibrated baseline (`[study.baseline]`); defaults when absent.
    #[serde(default)]
    pub baseline: BaselineSettings,
    /// How tracking frames are scored (`[study.scoring]`); defaults when absent.
    #[serde(default)]
    pub scoring: ScoringSettings,
}

/// Which thumb L2 (segment 2, which places J3) the uncalibrated baseline is given
/// (`[study.baseline] thumb_l2`). The calibrated methods always use the measured one.
/// It orders by its name ([`ThumbL2::key`], not in declaration order), so a map keyed by
/// `ThumbL2` is written as one keyed by the name was.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq, Hash, Default)]
#[serde(rename_all = "lowercase")]
pub enum ThumbL2 {
    /// The subject's L2 from the static mocap trial (the default: what every method knows).
    #[default]
    Measured,
    /// The anthropometric ratio of the device file × hand length (0.196 × HL).
    Anthropometric,
    /// The device's nominal L2 for its reference hand (35 mm).
    Nominal,
}

impl ThumbL2 {
    /// All three, in report order.
    pub const ALL: [ThumbL2; 3] = [ThumbL2::Measured, ThumbL2::Anthropometric, ThumbL2::Nominal];
    /// The setting's spelling.
    pub fn key(self) -> &'static str {
        match self {
            ThumbL2::Measured => "measured",
            ThumbL2::Anthropometric => "anthropometric",
            ThumbL2::Nominal => "nominal",
        }
    }
}

impl Ord for ThumbL2 {
    fn cmp(&self, other: &ThumbL2) -> std::cmp::Ordering {
        self.key().cmp(other.key())
    }
}

impl PartialOrd for ThumbL2 {
    fn partial_cmp(&self, other: &ThumbL2) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl std::fmt::Display for ThumbL2 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}

/// The uncalibrated baseline (`[study.baseline]`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct BaselineSettings {
    /// `"measured"` (default), `"anthropometric"` or `"nominal"`.
    #[serde(default)]
    pub thumb_l2: ThumbL2,
}

/// Scoring of tracking frames (`[study.scoring]`): besides all frames, the MAE "during
/// motion" counts only the frames where the digit's MCP (mocap) is more than
/// `motion_threshold_deg` from its median over the trial's first `rest_window_s` seconds
/// of mocap (the rest before the motion).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ScoringSettings {
    /// \[deg\], default 5.
    pub motion_threshold_deg: f64,
    /// \[s\], default 1.
    pub rest_window_s: f64,
}

impl Default for ScoringSettings {
    fn default() -> Self {
        ScoringSettings { motion_threshold_deg: 5.0, rest_window_s: 1.0 }
    }
}

impl ScoringSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        if !(self.motion_threshold_deg.is_finite() && self.motion_threshold_deg >= 0.0) {
            return Err(SettingsError::bound("study.scoring.motion_threshold_deg", ">= 0", self.motion_threshold_deg));
        }
        if !(self.rest_window_s.is_finite() && self.rest_window_s > 0.0) {
            return Err(SettingsError::bound("study.scoring.rest_window_s", "> 0", self.rest_window_s));
        }
        Ok(())
    }

    /// The rule in words (for the report).
    pub fn describe(&self) -> String {
        format!(
            "frames whose mocap MCP angle (thumb: MCP, index: MCP) differs by more than {}° from its median over the first {} s of the trial's mocap",
            self.motion_threshold_deg, self.rest_window_s
        )
    }
}

/// The statistics of the study (`[statistics]`); defaults when absent.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StatisticsSettings {
    /// Subject-bootstrap resamples per interval (seeded by `study.seed`), default 10000.
    pub bootstrap_resamples: usize,
}

impl Default for StatisticsSettings {
    fn default() -> Self {
        StatisticsSettings { bootstrap_resamples: 10_000 }
    }
}

/// Several twin cohorts that differ only in the cohort seed (`[cohorts]`), and the
/// error budget (`[error_budget]`); defaults when absent.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohortsSettings {
    /// Number of cohorts N (default 5).
    pub count: usize,
    /// Their seeds; default (empty): the cohort file's seed + k, k = 0 … N−1 (cohort 0 is
    /// the main study's cohort).
    #[serde(default)]
    pub seeds: Vec<u64>,
    /// Weight draws per subject and digit in these runs; absent: `study.samples`.
    #[serde(default)]
    pub samples: Option<usize>,
}

impl Default for CohortsSettings {
    fn default() -> Self {
        CohortsSettings { count: 5, seeds: Vec::new(), samples: None }
    }
}

impl CohortsSettings {
    /// The seeds of the N cohorts, given the cohort file's seed.
    pub fn seeds_for(&self, base: u64) -> Vec<u64> {
        if self.seeds.is_empty() {
            (0..self.count as u64).map(|k| base.wrapping_add(k)).collect()
        } else {
            self.seeds.clone()
        }
    }
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        if self.count == 0 {
            return Err(SettingsError::unmet("cohorts.count", ">= 1"));
        }
        if !self.seeds.is_empty() && self.seeds.len() != self.count {
            return Err(SettingsError::SeedCount { seeds: self.seeds.len(), count: self.count });
        }
        if self.samples == Some(0) {
            return Err(SettingsError::unmet("cohorts.samples", ">= 1"));
        }
        Ok(())
    }
}

/// The error budget (`[error_budget]`): the study re-run with each unmodelled twin error
/// source off and each alone.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ErrorBudgetSettings {
    /// Weight draws per subject and digit in these runs (default 100).
    pub samples: usize,
}

impl Default for ErrorBudgetSettings {
    fn default() -> Self {
        ErrorBudgetSettings { samples: 100 }
    }
}

impl StudySettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        if self.samples == 0 {
            return Err(SettingsError::unmet("study.samples", ">= 1"));
        }
        crate::files::check_count("study.samples", self.samples as u64, 1, MAX_SAMPLES as u64)?;
        if let Some(ids) = &self.subjects {
            crate::files::check_count("study.subjects (their number)", ids.len() as u64, 1, MAX_SUBJECTS as u64)?;
        }
        let [lo, hi] = self.weight_range;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && lo < hi) {
            return Err(SettingsError::WeightRange { key: "study.weight_range".into(), lo, hi });
        }
        self.scoring.check()?;
        self.calibration.check().map_err(|e| e.within("study.calibration."))?;
        self.adapt.check().map_err(|e| e.within("study."))
    }
}

/// The pipeline file.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pipeline {
    /// Cohort description (TOML) the recordings were simulated from; documentation only,
    /// optional (a lab's dataset has none). Resolved against the pipeline file's folder.
    #[serde(default)]
    pub cohort: Option<PathBuf>,
    /// Device description (TOML), resolved against the pipeline file's folder; required
    /// by the stages that model the device (`search`, `validate`), see [`Pipeline::device`].
    #[serde(default)]
    pub device: Option<PathBuf>,
    /// The file this pipeline was read from (not a key of the file).
    #[serde(skip)]
    pub source: PathBuf,
    /// Study settings.
    pub study: StudySettings,
    /// The sensitivity analysis (docs/model.md §2.6); defaults when absent.
    #[serde(default)]
    pub sensitivity: SensitivitySettings,
    /// What the report shows (subject of Fig. 9/10, poses, planes); defaults when absent.
    #[serde(default)]
    pub report: ReportSettings,
    /// Bootstrap and tests; defaults when absent.
    #[serde(default)]
    pub statistics: StatisticsSettings,
    /// Several twin cohorts; defaults when absent.
    #[serde(default)]
    pub cohorts: CohortsSettings,
    /// The error budget; defaults when absent.
    #[serde(default)]
    pub error_budget: ErrorBudgetSettings,
    /// The sync stage; defaults when absent (and not written when default).
    #[serde(default, skip_serializing_if = "SyncSettings::is_default")]
    pub sync: SyncSettings,
    /// The ingest stage's marker processing; defaults when absent (and not written when default).
    #[serde(default, skip_serializing_if = "MocapSettings::is_default")]
    pub mocap: MocapSettings,
    /// The extended protocol's design and study (docs/protocol.md §3.3); defaults
    /// when absent, and then not written into a summary's provenance (so files without the
    /// table keep their bytes).
    #[serde(default, skip_serializing_if = "ExtendedSettings::is_default")]
    pub extended: ExtendedSettings,
}

/// The `[sync]` table: how `exocal sync` finds the exo–mocap offsets (docs/formats.md §6).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SyncSettings {
    /// Analog crossing level \[V\] (half of the 5 V TTL).
    pub ttl_level_v: f64,
    /// Cross-correlation search window \[s\].
    pub lag_min_s: f64,
    pub lag_max_s: f64,
    /// Add the mocap distal joint (index PIP, thumb IP) as a second regressor of the
    /// cross-correlation (`false`: the MCP alone).
    pub distal_regressor: bool,
    /// Lowest acceptable cross-correlation peak r; below it `sync` fails its check
    /// (exit status 1). The twin's trials reach r > 0.999.
    pub min_quality: f64,
}

impl SyncSettings {
    fn is_default(&self) -> bool {
        *self == SyncSettings::default()
    }
}

impl Default for SyncSettings {
    fn default() -> Self {
        SyncSettings { ttl_level_v: 2.5, lag_min_s: -3.0, lag_max_s: 3.0, distal_regressor: true, min_quality: 0.9 }
    }
}

/// The `[mocap]` table: the marker processing of `exocal ingest` (docs/formats.md §6). The
/// skin offset of the joint markers is the subject's (`subject.json`), not a setting.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct MocapSettings {
    /// Skin offset of the joint markers \[mm\] (set per subject by ingest).
    #[serde(skip)]
    pub skin_offset_mm: f64,
    /// Offset-correction iterations.
    pub iterations: usize,
    /// Below this second principal spread \[mm\] the plane fit is undetermined.
    pub min_plane_spread_mm: f64,
}

impl MocapSettings {
    fn is_default(&self) -> bool {
        *self == MocapSettings::default()
    }
}

impl Default for MocapSettings {
    fn default() -> Self {
        MocapSettings { skin_offset_mm: 3.0, iterations: 3, min_plane_spread_mm: 3.0 }
    }
}

/// The `[extended]` table (docs/protocol.md §3.3): the planned motions of the candidate
/// phases, the sizes of the errors the design assumes for them, and the extended study.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ExtendedSettings {
    /// Isolated PIP flexion: peak PIP angle above the flat pose, MCP held at 0 \[deg\].
    pub pip_flexion_peak_deg: f64,
    /// Full fist: peak (MCP, PIP) above the flat pose \[deg\].
    pub fist_peak_deg: [f64; 2],
    /// Thumb opposition: peak (CMC, MCP) above the flat pose, IP held at 0 \[deg\].
    pub opposition_peak_deg: [f64; 2],
    /// Flex–extend cycles of a planned phase.
    pub cycles: usize,
    /// Length of a planned phase \[s\].
    pub duration_s: f64,
    /// Sample rate of a planned phase (the calibration's decimated rate) \[Hz\].
    pub rate_hz: f64,
    /// sd of each new phase's joint reference (a held joint is not exactly where the
    /// protocol says) \[deg\].
    pub reference_sd_deg: f64,
    /// sd of the gain of an error proportional to the moving joint's angle in each new
    /// term (the held joint drifting, co-flexion, the interface tilting) \[rad/rad\].
    pub gain_sd: f64,
    /// Sensor noise assumed for a planned phase, white \[deg\].
    pub sensor_sd_deg: f64,
    /// Which candidates the extended study calibrates with: `"chosen"` (per digit, the one
    /// whose design gives the smallest free-direction standard error) or a list of names.
    pub phases: Vec<String>,
    /// Weight vectors drawn per subject and digit in the extended search.
    pub samples: usize,
    /// The thumb–index pinch's planned holds and assumed errors (`[extended.pinch]`).
    pub pinch: PinchSettings,
}

/// The `[extended.pinch]` table: the pinch phase's planned holds and the sizes of its errors
/// the design assumes (docs/twin.md §5.8.1, pre-registered; docs/protocol.md §3.3).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct PinchSettings {
    /// The index MCP of each planned hold, above flat \[deg\] (the thumb CMC at its flat angle).
    pub index_mcp_deg: Vec<f64>,
    /// Length of each hold \[s\] (sampled at `[extended] rate_hz`).
    pub hold_s: f64,
    /// sd of the tips' contact offset, per axis, one draw per hold \[mm\].
    pub contact_sd_mm: f64,
    /// sd of the measured thumb base origin relative to the index's, per axis \[mm\].
    pub base_origin_sd_mm: f64,
    /// sd of the measured thumb plane orientation, about each axis \[deg\].
    pub base_rotation_sd_deg: f64,
    /// sd of each digit's exo base per in-plane axis, the bases not being rigid (donning,
    /// slippage) \[mm\].
    pub digit_base_sd_mm: f64,
    /// sd of the segment lengths the calibration does not fit, as a fraction of each.
    pub segment_sd_fraction: f64,
    /// sd of the coincidence residual per axis and sample, white (tremor, sensor noise) \[mm\].
    pub noise_sd_mm: f64,
}

impl Default for PinchSettings {
    fn default() -> Self {
        PinchSettings {
            index_mcp_deg: vec![8.0, 12.0, 16.0],
            hold_s: 2.0,
            contact_sd_mm: 4.0,
            base_origin_sd_mm: 1.0,
            base_rotation_sd_deg: 1.0,
            digit_base_sd_mm: 4.1,
            segment_sd_fraction: 0.04,
            noise_sd_mm: 0.5,
        }
    }
}

impl PinchSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        use crate::files::{check_count, check_range};
        check_count("extended.pinch.index_mcp_deg (holds)", self.index_mcp_deg.len() as u64, 1, 100)?;
        for (k, v) in self.index_mcp_deg.iter().enumerate() {
            check_range(&format!("extended.pinch.index_mcp_deg[{k}]"), *v, -30.0, 120.0, "°")?;
        }
        check_range("extended.pinch.hold_s", self.hold_s, 1e-3, 3_600.0, " s")?;
        check_range("extended.pinch.contact_sd_mm", self.contact_sd_mm, 1e-3, 100.0, " mm")?;
        check_range("extended.pinch.base_origin_sd_mm", self.base_origin_sd_mm, 0.0, 100.0, " mm")?;
        check_range("extended.pinch.base_rotation_sd_deg", self.base_rotation_sd_deg, 0.0, 90.0, "°")?;
        check_range("extended.pinch.digit_base_sd_mm", self.digit_base_sd_mm, 0.0, 100.0, " mm")?;
        check_range("extended.pinch.segment_sd_fraction", self.segment_sd_fraction, 0.0, 1.0, "")?;
        check_range("extended.pinch.noise_sd_mm", self.noise_sd_mm, 0.0, 100.0, " mm")?;
        Ok(())
    }
}

impl Default for ExtendedSettings {
    fn default() -> Self {
        ExtendedSettings {
            pip_flexion_peak_deg: 80.0,
            fist_peak_deg: [75.0, 85.0],
            opposition_peak_deg: [25.0, 35.0],
            cycles: 3,
            duration_s: 8.0,
            rate_hz: 100.0,
            reference_sd_deg: 3.0,
            gain_sd: 0.1,
            sensor_sd_deg: 0.15,
            phases: vec!["chosen".into()],
            samples: 500,
            pinch: PinchSettings::default(),
        }
    }
}

/// The candidate phases `[extended] phases` may name beside `"chosen"` (the names of
/// `calibrate::extended::Candidate`).
pub const EXTENDED_PHASES: [&str; 4] = ["pip_flexion", "fist", "opposition", "pinch"];

impl ExtendedSettings {
    /// Check ranges and phase names; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        use crate::files::{check_count, check_range};
        check_range("extended.pip_flexion_peak_deg", self.pip_flexion_peak_deg, 0.0, 180.0, "°")?;
        for (k, v) in self.fist_peak_deg.iter().enumerate() {
            check_range(&format!("extended.fist_peak_deg[{k}]"), *v, 0.0, 180.0, "°")?;
        }
        for (k, v) in self.opposition_peak_deg.iter().enumerate() {
            check_range(&format!("extended.opposition_peak_deg[{k}]"), *v, 0.0, 180.0, "°")?;
        }
        check_count("extended.cycles", self.cycles as u64, 1, 1_000)?;
        check_range("extended.duration_s", self.duration_s, 1e-3, 3_600.0, " s")?;
        check_range("extended.rate_hz", self.rate_hz, 1e-3, 100_000.0, " Hz")?;
        check_range("extended.reference_sd_deg", self.reference_sd_deg, 0.0, 90.0, "°")?;
        check_range("extended.gain_sd", self.gain_sd, 0.0, 10.0, "")?;
        check_range("extended.sensor_sd_deg", self.sensor_sd_deg, 0.0, 90.0, "°")?;
        check_count("extended.samples", self.samples as u64, 1, MAX_SAMPLES as u64)?;
        self.pinch.check()?;
        if self.phases.is_empty() {
            return Err(SettingsError::NoPhases);
        }
        for ph in &self.phases {
            if ph != "chosen" && !EXTENDED_PHASES.contains(&ph.as_str()) {
                return Err(SettingsError::UnknownPhase { phase: ph.clone() });
            }
        }
        Ok(())
    }

    /// True when every setting is its default.
    pub fn is_default(&self) -> bool {
        *self == ExtendedSettings::default()
    }
}

/// Joint angles per drawn digit \[deg\].
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PosePerDigit {
    pub index: Vec<f64>,
    pub thumb: Vec<f64>,
}

/// A digit plane placed in the hand frame H: points `(x, y)` of the digit frame map to
/// `origin + x·x_axis + y·y_axis` in H (mm) (docs/twin.md §5 "Default placement").
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinchPlane {
    pub origin_mm: [f64; 3],
    pub x_axis: [f64; 3],
    pub y_axis: [f64; 3],
}

impl PinchPlane {
    /// The index plane: H's XY plane through the index MCP (the origin of H).
    pub const INDEX: PinchPlane = PinchPlane { origin_mm: [0.0; 3], x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, 1.0, 0.0] };

    /// A plane through `origin_mm` whose X axis is H's X and whose Y axis is H's Y turned
    /// by `tilt_deg` about H's X axis (the thumb: CMC (−55, −5, 25), 40°).
    pub fn tilted(origin_mm: [f64; 3], tilt_deg: f64) -> PinchPlane {
        let t = tilt_deg.to_radians();
        PinchPlane { origin_mm, x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, t.cos(), t.sin()] }
    }

    /// A plane parallel to the index plane at height `z_mm` along H's Z (the middle finger).
    pub fn parallel(z_mm: f64) -> PinchPlane {
        PinchPlane { origin_mm: [0.0, 0.0, z_mm], x_axis: [1.0, 0.0, 0.0], y_axis: [0.0, 1.0, 0.0] }
    }

    /// A digit-frame point → H, in 3-D \[mm\].
    pub fn point_to_h(&self, v: V2<f64>) -> [f64; 3] {
        std::array::from_fn(|k| self.origin_mm[k] + v.x * self.x_axis[k] + v.y * self.y_axis[k])
    }

    /// Digit-frame points → H, in 3-D \[mm\].
    pub fn to_h(&self, skeleton: &[V2<f64>; 4]) -> [[f64; 3]; 4] {
        skeleton.map(|v| self.point_to_h(v))
    }

    /// [`PinchPlane::project`] for the output of `DigitModel::skeleton`.
    pub fn project_skeleton(&self, skeleton: &[V2<f64>; 4]) -> [[f64; 2]; 4] {
        self.project(&skeleton.map(|v| [v.x, v.y]))
    }

    /// Digit-frame points (base, J2, J3, tip) → their orthogonal projection on H's XY
    /// plane (mm), as drawn in Fig. 10.
    pub fn project(&self, points: &[[f64; 2]; 4]) -> [[f64; 2]; 4] {
        points.map(|[x, y]| {
            [
                self.origin_mm[0] + x * self.x_axis[0] + y * self.y_axis[0],
                self.origin_mm[1] + x * self.x_axis[1] + y * self.y_axis[1],
            ]
        })
    }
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
    /// The thumb plane in the hand frame for the pinch figure (docs/twin.md §5): through this
    /// point \[mm\], H's XY plane turned by the tilt about H's X axis \[deg\].
    pub thumb_plane_origin_mm: [f64; 3],
    pub thumb_plane_tilt_deg: f64,
    /// The middle finger's plane for the pinch figure: parallel to the index plane at this
    /// z in the hand frame \[mm\] (docs/twin.md §5.6: −20).
    #[serde(default = "default_middle_plane_z_mm")]
    pub middle_plane_z_mm: f64,
}

fn default_middle_plane_z_mm() -> f64 {
    -20.0
}

impl Default for ReportSettings {
    fn default() -> Self {
        ReportSettings {
            trajectory_subject: "S6".into(),
            trajectory_repetition: 1,
            linkage_pose_deg: PosePerDigit { index: vec![40.0, 50.0], thumb: vec![70.0, 30.0, 40.0] },
            thumb_plane_origin_mm: [-55.0, -5.0, 25.0],
            thumb_plane_tilt_deg: 40.0,
            middle_plane_z_mm: default_middle_plane_z_mm(),
        }
    }
}

impl ReportSettings {
    /// Where the plane of `digit` sits in the hand frame H (the pinch figure and the
    /// replay): index H's XY plane, middle parallel to it at `middle_plane_z_mm`, thumb
    /// through `thumb_plane_origin_mm` turned `thumb_plane_tilt_deg` about H's X.
    pub fn digit_plane(&self, digit: Digit) -> PinchPlane {
        match digit {
            Digit::Thumb => PinchPlane::tilted(self.thumb_plane_origin_mm, self.thumb_plane_tilt_deg),
            Digit::Middle => PinchPlane::parallel(self.middle_plane_z_mm),
            Digit::Index => PinchPlane::INDEX,
        }
    }
}

impl ReportSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        crate::files::check_count("report.trajectory_repetition", self.trajectory_repetition as u64, 1, 1_000)?;
        let finite = |key: &str, v: &[f64]| match v.iter().find(|x| !x.is_finite()) {
            Some(x) => Err(SettingsError::NotFinite { key: format!("report.{key}"), found: *x }),
            None => Ok(()),
        };
        finite("linkage_pose_deg.index", &self.linkage_pose_deg.index)?;
        finite("linkage_pose_deg.thumb", &self.linkage_pose_deg.thumb)?;
        finite("thumb_plane_origin_mm", &self.thumb_plane_origin_mm)?;
        finite("thumb_plane_tilt_deg", &[self.thumb_plane_tilt_deg])?;
        finite("middle_plane_z_mm", &[self.middle_plane_z_mm])
    }
}

impl Pipeline {
    /// Load and check a pipeline file.
    pub fn load(path: &Path) -> Result<Pipeline> {
        let mut p: Pipeline = crate::files::load_toml(path)?;
        p.study.check().map_err(|e| Error::invalid(path, e))?;
        p.sensitivity.check().map_err(|e| Error::invalid(path, e))?;
        p.report.check().map_err(|e| Error::invalid(path, e))?;
        let base = path.parent().unwrap_or(Path::new(""));
        let resolve = |f: &mut Option<PathBuf>| {
            if let Some(rel) = f.as_mut().filter(|f| f.is_relative()) {
                *rel = base.join(&*rel);
            }
        };
        resolve(&mut p.cohort);
        resolve(&mut p.device);
        p.source = path.to_path_buf();
        p.cohorts.check().map_err(|e| Error::invalid(path, e))?;
        p.extended.check().map_err(|e| Error::invalid(path, e))?;
        if p.statistics.bootstrap_resamples == 0 {
            return Err(Error::invalid(path, SettingsError::unmet("statistics.bootstrap_resamples", ">= 1")));
        }
        if p.error_budget.samples == 0 {
            return Err(Error::invalid(path, SettingsError::unmet("error_budget.samples", ">= 1")));
        }
        Ok(p)
    }

    /// The device file, or an error naming the pipeline file and the missing key.
    pub fn device(&self) -> Result<&Path> {
        self.device.as_deref().ok_or_else(|| {
            Error::bad_input(&self.source, "key 'device' (the device description TOML) is required by this stage")
        })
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
    /// Uncertainty (sd) of the gain of an unmodelled error proportional to the MCP angle in
    /// each φ2 term (co-flexion, interface tilting, tissue compression), used only by the
    /// standard errors \[rad/rad\] (default 0.1).
    #[serde(default = "default_mcp_gain_sd")]
    pub mcp_gain_sd: f64,
    /// Solver choice and tolerances.
    pub solver: SolverSettings,
    /// The prior on the links (docs/protocol.md §3).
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
            mcp_gain_sd: default_mcp_gain_sd(),
            solver: SolverSettings::default(),
            prior: PriorSettings::default(),
            checks: InputChecks::default(),
        }
    }
}

fn default_reference_sd_deg() -> f64 {
    3.0
}

fn default_mcp_gain_sd() -> f64 {
    0.1
}

impl CalibrationSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        if !(self.reference_sd_deg.is_finite() && self.reference_sd_deg >= 0.0) {
            return Err(SettingsError::bound("reference_sd_deg", "a finite number >= 0", self.reference_sd_deg));
        }
        if !(self.mcp_gain_sd.is_finite() && (0.0..=10.0).contains(&self.mcp_gain_sd)) {
            return Err(SettingsError::bound("mcp_gain_sd", "a finite number in [0, 10]", self.mcp_gain_sd));
        }
        if !(self.decimate_hz.is_finite() && self.decimate_hz > 0.0 && self.decimate_hz <= MAX_RATE_HZ) {
            return Err(SettingsError::bound(
                "decimate_hz",
                format!("a rate in (0, {MAX_RATE_HZ}] Hz"),
                self.decimate_hz,
            ));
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
    /// (docs/protocol.md §3; a longer recording does not outweigh the other phase). The default.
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

/// The BFGS solver's line search (`[study.calibration.solver.bfgs] line_search`); both
/// are documented, with the evidence for each, in `calibrate::bfgs`.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum LineSearchKind {
    /// argmin's Moré–Thuente (strong Wolfe, c1 = 1e-4, c2 = 0.9; a gradient at every
    /// trial point, first trial α = 1). The default.
    #[default]
    MoreThuente,
    /// exocal's cost-only backtracking with quadratic then cubic interpolation, the first
    /// trial step from the previous iteration's decrease, and a curvature safeguard on the
    /// BFGS update (closer to `fminunc`'s documented line search).
    Interpolating,
}

/// `as_str` (the serde name, as the pipeline file and the outputs write it) and `Display`
/// for a setting's enum; a test checks every name against serde.
macro_rules! setting_names {
    ($($ty:ident { $($variant:ident => $name:literal),+ $(,)? })+) => {$(
        impl $ty {
            /// Every value, in declaration order.
            pub const ALL: &'static [$ty] = &[$($ty::$variant),+];

            /// The name in the pipeline file and in outputs.
            pub fn as_str(self) -> &'static str {
                match self {
                    $($ty::$variant => $name),+
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }
    )+};
}

setting_names! {
    Normalisation { PerPhaseMean => "per_phase_mean", SingleMean => "single_mean" }
    SolverMethod { Lm => "lm", Bfgs => "bfgs" }
    GradientSource { Exact => "exact", ForwardDifference => "forward_difference" }
    LineSearchKind { MoreThuente => "more_thuente", Interpolating => "interpolating" }
}

impl LineSearchKind {
    /// True for the default (kept out of serialized settings, so outputs written before
    /// the key existed keep their bytes).
    pub fn is_default(&self) -> bool {
        *self == LineSearchKind::default()
    }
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
    /// `"more_thuente"` (default) or `"interpolating"`.
    #[serde(default, skip_serializing_if = "LineSearchKind::is_default")]
    pub line_search: LineSearchKind,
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
            line_search: LineSearchKind::MoreThuente,
        }
    }
}

impl BfgsSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        for (name, v) in [
            ("optimality_tolerance", self.optimality_tolerance),
            ("step_tolerance", self.step_tolerance),
            ("function_tolerance", self.function_tolerance),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::bound(format!("solver.bfgs.{name}"), "a finite number >= 0", v));
            }
        }
        if self.max_iterations == 0 {
            return Err(SettingsError::unmet("solver.bfgs.max_iterations", ">= 1"));
        }
        if self.max_function_evaluations_per_param == 0 {
            return Err(SettingsError::unmet("solver.bfgs.max_function_evaluations_per_param", ">= 1"));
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
    pub fn check(&self) -> Result<(), SettingsError> {
        for (name, v) in
            [("gtol", self.gtol), ("xtol", self.xtol), ("ftol", self.ftol), ("initial_damping", self.initial_damping)]
        {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::bound(format!("solver.{name}"), "a finite number >= 0", v));
            }
        }
        if self.initial_damping == 0.0 {
            return Err(SettingsError::unmet("solver.initial_damping", "> 0"));
        }
        if self.max_iter == 0 {
            return Err(SettingsError::unmet("solver.max_iter", ">= 1"));
        }
        crate::files::check_count("solver.max_iter", self.max_iter as u64, 1, MAX_ITER as u64)?;
        self.bfgs.check()
    }
}

/// Prior settings (pipeline file `[study.calibration.prior]`, docs/protocol.md §3).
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
    pub fn check(&self) -> Result<(), SettingsError> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(SettingsError::bound(format!("prior.{name}"), "> 0", v))
            }
        };
        let nonneg = |name: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(SettingsError::bound(format!("prior.{name}"), ">= 0", v))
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
    pub fn check(&self) -> Result<(), SettingsError> {
        if !(self.min_duration_s.is_finite() && self.min_duration_s >= 0.0) {
            return Err(SettingsError::bound("checks.min_duration_s", ">= 0", self.min_duration_s));
        }
        crate::files::check_range("checks.min_duration_s", self.min_duration_s, 0.0, 86_400.0, " s")?;
        crate::files::check_count("checks.min_samples", self.min_samples as u64, 0, 100_000_000)?;
        if !(self.flat_max_alpha2_range_deg.is_finite() && self.flat_max_alpha2_range_deg > 0.0) {
            return Err(SettingsError::bound(
                "checks.flat_max_alpha2_range_deg",
                "> 0",
                self.flat_max_alpha2_range_deg,
            ));
        }
        Ok(())
    }
}

/// Settings of the analysis (a `[sensitivity]` table of the pipeline file).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SensitivitySettings {
    /// Digit to analyse (`index`, `middle` or `thumb`).
    pub digit: crate::model::Digit,
    /// Perturbations \[%\], e.g. −10 … 10.
    pub perturbations_pct: Vec<f64>,
    /// End of the MCP ramp \[deg\] (from 0).
    pub mcp_end_deg: f64,
    /// End of the PIP ramp \[deg\] (from 0).
    pub pip_end_deg: f64,
    /// Number of poses along the motion.
    pub samples: usize,
}

impl SensitivitySettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        crate::files::check_count("sensitivity.samples", self.samples as u64, 2, MAX_SENSITIVITY_SAMPLES as u64)?;
        crate::files::check_count(
            "sensitivity.perturbations_pct (their number)",
            self.perturbations_pct.len() as u64,
            1,
            MAX_PERTURBATIONS as u64,
        )?;
        for (i, v) in self.perturbations_pct.iter().enumerate() {
            crate::files::check_range(&format!("sensitivity.perturbations_pct[{i}]"), *v, -99.0, 1000.0, " %")?;
        }
        crate::files::check_range("sensitivity.mcp_end_deg", self.mcp_end_deg, -360.0, 360.0, "°")?;
        crate::files::check_range("sensitivity.pip_end_deg", self.pip_end_deg, -360.0, 360.0, "°")?;
        Ok(())
    }
}

impl Default for SensitivitySettings {
    fn default() -> Self {
        SensitivitySettings {
            digit: crate::model::Digit::Index,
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
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join(p)
    }

    #[test]
    fn setting_names_are_their_serde_names() {
        fn check<T: Serialize + Copy + std::fmt::Display>(all: &[T]) {
            assert!(all.len() >= 2);
            for v in all {
                assert_eq!(serde_json::to_value(v).unwrap(), serde_json::Value::String(v.to_string()));
            }
        }
        check(Normalisation::ALL);
        check(SolverMethod::ALL);
        check(GradientSource::ALL);
        check(LineSearchKind::ALL);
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

    /// A setting out of range is a `SettingsError` carrying the full key (the table the
    /// check ran in prefixed), kept as the source of an error that names the file and
    /// exits with status 2; the message is the one the string errors had.
    #[test]
    fn a_settings_error_names_the_file_and_the_full_key_and_exits_2() {
        let dir = tempfile::tempdir().unwrap();
        let text = std::fs::read_to_string(repo("pipelines/paper.toml")).unwrap();
        let f = dir.path().join("p.toml");
        std::fs::write(&f, text.replace("max_iter = 200", "max_iter = 0")).unwrap();
        let e = Pipeline::load(&f).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert_eq!(e.to_string(), format!("{}: study.calibration.solver.max_iter must be >= 1", f.display()));
        let Error::Invalid { path, source } = &e else { panic!("not Error::Invalid: {e:?}") };
        assert_eq!(path, &f);
        assert_eq!(
            source.downcast_ref::<SettingsError>(),
            Some(&SettingsError::Unmet { key: "study.calibration.solver.max_iter".into(), expected: ">= 1".into() })
        );
        // A range check's numbers travel too, and `within` prefixes its key.
        let mut s = Pipeline::load(&repo("pipelines/paper.toml")).unwrap().study;
        s.calibration.solver.max_iter = MAX_ITER + 1;
        let e = s.check().unwrap_err();
        let key = "study.calibration.solver.max_iter".to_string();
        let (found, hi) = (MAX_ITER as u64 + 1, MAX_ITER as u64);
        assert_eq!(e, SettingsError::Range(crate::files::RangeError::Count { key, found, lo: 1, hi }));
        assert_eq!(
            e.to_string(),
            format!("study.calibration.solver.max_iter must be in 1..={MAX_ITER}, found {}", MAX_ITER + 1)
        );
    }
}

/// The adaptive tracker's settings (pipeline file `[study.adapt]`, and `track --adapt`
/// with the defaults; see `crate::adapt` for the derivation). Defaults are the twin's
/// slippage model (docs/twin.md §5 source 6) and residual sizes measured on twin tracking.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptSettings {
    /// Links the filter adapts (one or two names), default `["x1", "y1"]` (v1).
    pub links: Vec<String>,
    /// Slippage random-walk step per axis per trial \[mm\] (twin: 0.7).
    pub step_sd_mm: f64,
    /// Duration over which one step accrues \[s\] (a tracking trial, 6.5 s).
    pub step_interval_s: f64,
    /// Standard error of an adapted link at calibration when the links file has none \[mm\].
    pub prior_sd_mm: f64,
    /// Residual noise of δ1 and δ2 (δ2') as seen by the filter \[deg\].
    pub residual_sd_deg: [f64; 2],
    /// Correlation time of the residuals \[s\]: one residual's worth of information per τ.
    pub residual_correlation_s: f64,
    /// Rows whose innovation is beyond this many standard deviations do not update.
    pub gate_sigma: f64,
    /// Rows update only where every joint lies within its calibration range widened by
    /// this margin \[deg\] (the residual baseline is known only there).
    pub pose_margin_deg: f64,
    /// The guard (`crate::adapt::guard`): a row's estimate uses the adapted links only
    /// while following v1 is both significant and consistent, else the static links.
    pub guard: bool,
    /// The guard's window of evaluated rows \[s\] (the slippage step interval, one trial).
    pub guard_window_s: f64,
    /// One-sided normal quantile of the guard's tests (2.326: 1 % false alarms).
    pub guard_z: f64,
}

impl Default for AdaptSettings {
    fn default() -> Self {
        AdaptSettings {
            links: vec!["x1".into(), "y1".into()],
            step_sd_mm: 0.7,
            step_interval_s: 6.5,
            prior_sd_mm: 0.5,
            residual_sd_deg: [1.0, 1.0],
            residual_correlation_s: 2.0,
            gate_sigma: 6.0,
            pose_margin_deg: 0.0,
            guard: true,
            guard_window_s: 6.5,
            guard_z: 2.326,
        }
    }
}

impl AdaptSettings {
    /// Check ranges; the message names the key.
    pub fn check(&self) -> Result<(), SettingsError> {
        if self.links.is_empty() || self.links.len() > 2 {
            return Err(SettingsError::LinkCount { key: "adapt.links".into(), found: self.links.len() });
        }
        for (name, v) in [
            ("step_sd_mm", self.step_sd_mm),
            ("prior_sd_mm", self.prior_sd_mm),
            ("residual_sd_deg[0]", self.residual_sd_deg[0]),
            ("residual_sd_deg[1]", self.residual_sd_deg[1]),
            ("pose_margin_deg", self.pose_margin_deg),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::bound(format!("adapt.{name}"), "a finite number >= 0", v));
            }
        }
        for (name, v) in [
            ("step_interval_s", self.step_interval_s),
            ("residual_correlation_s", self.residual_correlation_s),
            ("gate_sigma", self.gate_sigma),
            ("guard_window_s", self.guard_window_s),
            ("guard_z", self.guard_z),
            ("residual_sd_deg (smallest)", self.residual_sd_deg[0].min(self.residual_sd_deg[1])),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingsError::bound(format!("adapt.{name}"), "> 0", v));
            }
        }
        Ok(())
    }
}
