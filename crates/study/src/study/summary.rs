//! `reports/summary.json`: every number the report's tables and figures show (docs/formats.md §7).
//!
//! The schema: the nouns of the study's output, and nothing computed. The study stages
//! fill a [`Summary`] through [`Summary::from_parts`] and `exocal report` reads it back
//! with [`Summary::load`], which parses strictly (a missing or unknown key is an error
//! naming the file) and checks it; both are in [`super::assembly`], above this file and
//! above the statistics whose types the summary holds.
//!
//! Numbers that are not finite (a percent change against a zero baseline, a draw that
//! could not be scored) are written as JSON `null` and read back as NaN.

use super::metrics::{nan_null, ByDigit, MaeByMethod, Method, PctByMethod};
use super::scoring::{CohortScoring, SubjectScoring};
use super::statistics::{AvgRowCi, Comparison};
use crate::calibration::CorrelatedPair;
use crate::error::Result;
use crate::model::Digit;
use crate::protocol::{SyncResult, Task};
use crate::settings::{Pipeline, ThumbL2};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The schema tag written into every summary.
pub const SCHEMA: &str = "exocal-summary/1";

/// `Vec<f64>` fields whose entries may be NaN (see [`nan_null`]).
mod nan_null_vec {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};
    pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
        v.iter().map(|x| x.is_finite().then_some(*x)).collect::<Vec<_>>().serialize(s)
    }
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }
}

/// Best-so-far score after each draw (deg), NaN-safe in JSON.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(transparent)]
pub struct Curve(#[serde(with = "nan_null_vec")] pub Vec<f64>);

/// The identifiability summary of one digit's calibration (docs/protocol.md §3), at the
/// validation's optimal-weight calibration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct IdentifiabilitySummary {
    /// Link names in parameter order (`x1`, `y1`, …).
    pub links: Vec<String>,
    /// Singular values of the weighted data Jacobian, descending.
    pub singular_values: Vec<f64>,
    /// `σ_max/σ_min`; `null` when σ_min = 0.
    pub condition_number: Option<f64>,
    /// Parameter standard errors (mm) by link name; empty when `JᵀJ` is singular.
    pub standard_errors_mm: BTreeMap<String, f64>,
    /// Pairs with |correlation| > 0.95.
    pub correlated_pairs: Vec<CorrelatedPair>,
    /// Near-null directions as text, e.g. `x2 − x3`.
    pub near_null: Vec<String>,
}

/// Calibrated virtual links (mm): `links.{even, optimal}.{index, thumb}`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct LinksByMethod {
    pub even: ByDigit<Vec<f64>>,
    pub optimal: ByDigit<Vec<f64>>,
}

/// One subject's results.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SubjectSummary {
    pub id: String,
    pub hand_length_cm: f64,
    pub hand_width_cm: f64,
    /// MAE per method (deg | mm), averaged over the repetitions.
    pub mae: MaeByMethod,
    /// Percent change per calibrated method (%).
    pub pct_change: PctByMethod,
    /// Sync result per trial.
    pub sync: Vec<SyncResult>,
    /// Best-so-far weight-search score after each draw (deg).
    pub best_score_by_draw: ByDigit<Curve>,
    pub identifiability: ByDigit<IdentifiabilitySummary>,
    pub links: LinksByMethod,
    /// Motion-only MAEs, frame counts, baselines.
    pub scoring: SubjectScoring,
}

/// Cohort block: means over subjects, and the percent change of the means (docs/protocol.md §4:
/// the Avg row is NOT the mean of the per-subject percent changes).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CohortSummary {
    #[serde(with = "nan_null")]
    pub hand_length_cm: f64,
    #[serde(with = "nan_null")]
    pub hand_width_cm: f64,
    /// Cohort-mean MAE per method.
    pub mae: MaeByMethod,
    /// `100·(mean MAE_uncal − mean MAE_method)/mean MAE_uncal`.
    pub pct_change: PctByMethod,
}

/// One digit's weights: each subject's optimum (in `subjects` order) and their mean.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct WeightSet {
    pub per_subject: Vec<Vec<f64>>,
    pub mean: Vec<f64>,
}

/// One evaluated joint of one trial, per method (deg), on the trial's frames.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct JointTrace {
    /// `mcp`, `ip`, `pip`.
    pub joint: String,
    #[serde(with = "nan_null_vec")]
    pub mocap_deg: Vec<f64>,
    #[serde(with = "nan_null_vec")]
    pub uncalibrated_deg: Vec<f64>,
    #[serde(with = "nan_null_vec")]
    pub even_deg: Vec<f64>,
    #[serde(with = "nan_null_vec")]
    pub optimal_deg: Vec<f64>,
    /// The adaptive method's estimate; empty in summaries written before it.
    #[serde(default, with = "nan_null_vec", skip_serializing_if = "Vec::is_empty")]
    pub adaptive_deg: Vec<f64>,
}

/// One repetition of one task (paper Fig. 9).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TaskTrajectory {
    pub task: Task,
    pub trial: String,
    pub repetition: usize,
    /// Frame times (s) from the trial start.
    pub time_s: Vec<f64>,
    pub joints: Vec<JointTrace>,
    /// Per method key (`uncalibrated`, `even`, `optimal`, `adaptive`), the indices of the
    /// frames whose linkage did not close (the model clamped the estimate); methods with
    /// none are absent. Empty in summaries written before it.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub frames_not_closed: BTreeMap<Method, Vec<usize>>,
}

/// The trajectories of one subject (default S6), one repetition per task.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct Trajectories {
    pub subject: String,
    pub tasks: Vec<TaskTrajectory>,
}

/// One digit's finger skeleton (base, J2, J3, tip) in the hand frame's XY plane (mm),
/// per source, at one frame (paper Fig. 10).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PinchDigit {
    /// Trial the frame comes from.
    pub trial: String,
    /// Frame time in that trial (s).
    pub time_s: f64,
    pub mocap_mm: [[f64; 2]; 4],
    pub uncalibrated_mm: [[f64; 2]; 4],
    pub calibrated_mm: [[f64; 2]; 4],
}

/// The virtual hand in a pinch: index and thumb skeletons for mocap, uncalibrated and
/// calibrated (optimal weights) estimates, in the hand frame H (docs/twin.md §5).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Pinch {
    pub subject: String,
    /// How the frame was chosen (e.g. "peak flexion of each digit's task").
    pub note: String,
    pub index: PinchDigit,
    pub thumb: PinchDigit,
}

/// One source's hand at the pinch instant, in the hand frame H (docs/twin.md §5.6).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct PinchHand {
    /// Per digit (`index`, `middle`, `thumb`), its base joint, J2, J3 and tip in H \[mm\];
    /// a digit the source does not have (mocap: the middle finger has no markers) is absent.
    pub digits_mm: BTreeMap<Digit, [[f64; 3]; 4]>,
    /// Distance from the thumb tip to the index tip \[mm\] (absent without both).
    #[serde(default)]
    pub tip_distance_mm: Option<f64>,
}

/// The recorded pinch gesture at one instant (paper Fig. 10): mocap, uncalibrated and
/// calibrated (averaged optimal weights) hands in H, with their tip-to-tip distances.
/// Never scored.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PinchGesture {
    pub subject: String,
    /// The pinch trial.
    pub trial: String,
    /// Mocap frame time in that trial \[s\].
    pub time_s: f64,
    /// How the instant was chosen and what each source is.
    pub note: String,
    pub mocap: PinchHand,
    pub uncalibrated: PinchHand,
    pub calibrated: PinchHand,
}

/// Study settings the report states.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Settings {
    /// Pipeline name (e.g. `paper`).
    pub pipeline: String,
    pub seed: u64,
    /// Weight draws per subject and digit.
    pub draws: usize,
    /// Device description file, for the linkage drawing (relative to the working folder).
    pub device: String,
    /// Pose of the linkage drawing (paper Fig. 2) per digit (deg), device joint order.
    pub linkage_pose_deg: ByDigit<Vec<f64>>,
    /// Subject-bootstrap resamples of every interval in `statistics` and `table2_avg_ci95`.
    pub bootstrap_resamples: usize,
    /// The uncalibrated baseline's thumb L2: `measured`, `anthropometric` or `nominal`.
    pub baseline_thumb_l2: ThumbL2,
    /// The rule that selects the frames during motion.
    pub motion_rule: String,
}

/// Where a study summary's numbers came from (docs/formats.md §6).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// `exocal <version>`.
    pub tool: String,
    /// What the data are (from ingest): the twin with its cohort seed, or the lab dataset.
    pub dataset: String,
    /// The pipeline file's settings as the study used them.
    pub pipeline: serde_json::Value,
    /// Input file → sha256: the pipeline file, the device, the search and average results
    /// and every subject's BUILD summary (which holds its own inputs' hashes).
    pub inputs_sha256: BTreeMap<String, String>,
}

impl Provenance {
    /// The pipeline settings it records, read back as the typed [`Pipeline`] (paths as
    /// the pipeline file has them).
    pub fn pipeline_settings(&self) -> serde_json::Result<Pipeline> {
        Pipeline::deserialize(&self.pipeline)
    }
}

/// The whole summary (docs/formats.md §7).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Summary {
    /// Always [`SCHEMA`].
    pub schema: String,
    /// Tool version, dataset, settings and input hashes (absent in older summaries).
    #[serde(default)]
    pub provenance: Provenance,
    pub settings: Settings,
    pub subjects: Vec<SubjectSummary>,
    pub cohort: CohortSummary,
    pub weights: ByDigit<WeightSet>,
    pub trajectories: Trajectories,
    pub pinch: Pinch,
    /// The recorded pinch gesture (Fig. 10), when the data have a pinch trial (absent in
    /// older summaries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pinch_gesture: Option<PinchGesture>,
    /// Paired comparisons per metric (field names are a contract):
    /// `{comparison, metric, mean_diff, ci95, sign_test_p, wilcoxon_p, n}`.
    pub statistics: Vec<Comparison>,
    /// Subject-bootstrap 95 % intervals of every Table II Avg-row cell (%).
    pub table2_avg_ci95: AvgRowCi,
    /// Cohort means of the subjects' scoring details.
    pub cohort_scoring: CohortScoring,
    /// Beyond the paper: the adaptive method's settings, observability and filter states.
    #[serde(default)]
    pub adaptive: AdaptiveSummary,
}

/// The adaptive method's block of the summary (`crate::adapt`, `study::adaptive`).
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSummary {
    pub settings: crate::settings::AdaptSettings,
    pub subjects: Vec<AdaptiveSubject>,
}

/// One subject's observability rows and end-of-trial filter states.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveSubject {
    pub id: String,
    pub observability: Vec<super::adaptive::Observability>,
    pub states: ByDigit<Vec<super::adaptive::TrialState>>,
}

/// One subject's inputs to [`Summary::from_parts`].
#[derive(Clone, Debug)]
pub struct SubjectParts {
    pub id: String,
    pub hand_length_cm: f64,
    pub hand_width_cm: f64,
    /// MAE per method (deg | mm).
    pub mae: MaeByMethod,
    pub sync: Vec<SyncResult>,
    /// Best-so-far score after each draw (deg).
    pub best_score_by_draw: ByDigit<Vec<f64>>,
    pub identifiability: ByDigit<IdentifiabilitySummary>,
    pub links: LinksByMethod,
    /// This subject's optimal weights per digit (the weight-search winner).
    pub optimal_weights: ByDigit<Vec<f64>>,
    /// Motion-only MAEs, frame counts, baselines.
    pub scoring: SubjectScoring,
}

/// Everything the study stages hand to [`Summary::from_parts`].
#[derive(Clone, Debug)]
pub struct StudyParts {
    pub settings: Settings,
    pub subjects: Vec<SubjectParts>,
    pub trajectories: Trajectories,
    pub pinch: Pinch,
    /// The recorded pinch gesture, when there is one.
    pub pinch_gesture: Option<PinchGesture>,
    pub adaptive: AdaptiveSummary,
    /// Tool version, dataset, settings and input hashes.
    pub provenance: Provenance,
}

impl Summary {
    /// Write atomically as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::files::write_json(path, self)
    }

    /// The subject with `id`.
    pub fn subject(&self, id: &str) -> Option<&SubjectSummary> {
        self.subjects.iter().find(|s| s.id == id)
    }
}
