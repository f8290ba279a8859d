//! The pipeline file (SPEC.md §6, `pipelines/paper.toml`): which cohort and device, the
//! study's seed, sample count and weight range (§4), and the calibration settings (§3).
//! Parsed with `deny_unknown_fields`: a misspelt key is an error naming the file.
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
//! [study.calibration.solver]  # gtol, xtol, ftol, max_iter, initial_damping
//! [study.calibration.prior]   # x2_sigma_fraction, x2_lambda, other_sigma_mm, other_lambda
//! [study.calibration.checks]  # min_duration_s, min_samples, flat_max_alpha2_range_deg
//! ```
//! Paths are relative to the working directory (`make` runs from the repository root).

use crate::calibrate::CalibrationSettings;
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
    pub fn check(&self) -> std::result::Result<(), String> {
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
    pub sensitivity: crate::sensitivity::SensitivitySettings,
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
