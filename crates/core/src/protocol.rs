//! The protocol's nouns (docs/protocol.md §3–docs/twin.md §5), shared by every stage below the study: the
//! tracking [`Task`]s, the calibration phases ([`PhaseData`], [`CalibrationData`], exo
//! only), the tracking trials with their mocap references ([`TrackingTrial`]), the exo–mocap
//! [`SyncResult`] and everything one subject contributes to the study ([`SubjectData`]).
//!
//! Produced by the ingest/sync stages (`BUILD/<subject>/…` artifacts → [`SubjectData`]) and
//! the twin; consumed by calibration, the weight search and the validation. This module
//! holds types only and imports nothing above the model. No pipeline stage reads the twin's
//! `truth/`.

use crate::model::{Digit, Sensors};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One calibration phase of one digit: exo readings only \[rad\], decimated (100 Hz default).
#[derive(Clone, Debug, Default)]
pub struct PhaseData {
    /// Sample times on the exo clock \[s\].
    pub time_s: Vec<f64>,
    /// Sensor readings \[rad\].
    pub sensors: Vec<Sensors>,
}

/// One digit's calibration recordings.
#[derive(Clone, Debug, Default)]
pub struct CalibrationData {
    /// Phase φ1: flat hand, static.
    pub flat: PhaseData,
    /// Phase φ2: isolated MCP flexion.
    pub mcp: PhaseData,
}

/// Role of a trial in the protocol.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Role {
    /// Phase φ1: flat hand, static (also the static trial for segment lengths).
    Flat,
    /// Phase φ2: isolated MCP flexion.
    Mcp,
    /// A tracking task.
    Task,
    /// A pinch gesture (thumb and index tips meet): carried for the figures, never scored.
    Pinch,
}

/// Which tracking task a trial is (docs/protocol.md §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    /// (i) thumb MCP + IP flexion.
    ThumbFlexion,
    /// (ii) index MCP flexion with PIP extended.
    IndexMcp,
    /// (iii) index MCP + PIP flexion.
    IndexMcpPip,
}

impl Task {
    /// The digit the task is scored on.
    pub fn digit(self) -> Digit {
        match self {
            Task::ThumbFlexion => Digit::Thumb,
            Task::IndexMcp | Task::IndexMcpPip => Digit::Index,
        }
    }
}

/// One tracking trial of one digit, on the mocap frames where the mocap is valid.
#[derive(Clone, Debug)]
pub struct TrackingTrial {
    /// Trial name (e.g. `index_mcp_pip_r3`).
    pub name: String,
    /// The task.
    pub task: Task,
    /// Repetition number (1-based).
    pub repetition: usize,
    /// Mocap frame times on the mocap clock \[s\] (valid frames only).
    pub time_s: Vec<f64>,
    /// Exo sensor readings interpolated to those frames (exo time = mocap time + offset) \[rad\].
    pub sensors: Vec<Sensors>,
    /// Mocap joint angles at those frames \[rad\]: finger (MCP, PIP, 0), thumb (CMC, MCP, IP).
    pub mocap_theta: Vec<[f64; 3]>,
    /// Mocap fingertip in the digit plane relative to the base joint \[mm\].
    pub mocap_tip: Vec<[f64; 2]>,
}

/// A pinch trial (docs/twin.md §5.4): every digit's exo readings and the mocap joint angles
/// of the digits with markers, on the mocap frames where all of those are valid. Carried for
/// the figures only: no score, weight search or statistic reads it.
#[derive(Clone, Debug, Default)]
pub struct PinchTrial {
    /// Trial name (`pinch`).
    pub name: String,
    /// Mocap frame times on the mocap clock \[s\] (valid frames only).
    pub time_s: Vec<f64>,
    /// Exo readings interpolated to those frames, per digit (`index`, `middle`, `thumb`) \[rad\].
    pub sensors: BTreeMap<Digit, Vec<Sensors>>,
    /// Mocap joint angles at those frames per digit with markers (`index`, `thumb`) \[rad\]:
    /// finger (MCP, PIP, 0), thumb (CMC, MCP, IP).
    pub mocap_theta: BTreeMap<Digit, Vec<[f64; 3]>>,
}

/// How a trial's mocap clock was put on the exo clock (docs/protocol.md, sync), as
/// `sync.json` names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SyncMethod {
    /// The shared clock of an XDF session.
    Lsl,
    /// The TTL pulse in both recordings.
    Ttl,
    /// Cross-correlation of the exo and mocap angle traces.
    Xcorr,
    /// A static trial without TTL: offset 0.
    None,
}

impl SyncMethod {
    /// The name in `sync.json` and in messages.
    pub fn as_str(self) -> &'static str {
        match self {
            SyncMethod::Lsl => "lsl",
            SyncMethod::Ttl => "ttl",
            SyncMethod::Xcorr => "xcorr",
            SyncMethod::None => "none",
        }
    }
}

impl std::fmt::Display for SyncMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Sync result of one trial (also written to `BUILD/<subject>/sync.json`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SyncResult {
    /// Trial name.
    pub trial: String,
    /// Mocap start minus exo start \[s\].
    pub offset_s: f64,
    /// `"lsl"` (the shared clock of an XDF session), `"ttl"`, `"xcorr"` or `"none"`
    /// (static trial without TTL: offset 0).
    pub method: SyncMethod,
    /// Quality figure: TTL edge count agreement (1.0) or peak normalised correlation
    /// (1.0 for `lsl`).
    pub quality: f64,
    /// With method `lsl`: the TTL or cross-correlation estimate beside the clock's offset.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub check: Option<SyncCheck>,
}

/// The streams' own estimate of an offset taken from the shared clock (`sync.json`'s
/// `check`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SyncCheck {
    /// `"ttl"` or `"xcorr"`.
    pub method: SyncMethod,
    /// Its offset \[s\] and quality, as a `SyncResult` of that method has them.
    pub offset_s: f64,
    pub quality: f64,
    /// Its offset minus the clock's \[s\].
    pub difference_s: f64,
}

/// Everything the study needs from one subject.
#[derive(Clone, Debug)]
pub struct SubjectData {
    /// Subject id (e.g. `S1`).
    pub id: String,
    /// Hand length \[cm\].
    pub hand_length_cm: f64,
    /// Hand width \[cm\].
    pub hand_width_cm: f64,
    /// Calibration recordings per digit (`index`, `middle`, `thumb`).
    pub calibration: BTreeMap<Digit, CalibrationData>,
    /// Segment lengths per digit from the static mocap trial (median inter-marker
    /// distance) \[mm\]; digits without markers (middle) use anthropometry.
    pub segments_mm: BTreeMap<Digit, [f64; 3]>,
    /// Tracking trials, all digits, in recording order.
    pub tracking: Vec<TrackingTrial>,
    /// Sync results per trial.
    pub sync: Vec<SyncResult>,
    /// Pinch trials (role `pinch`), in recording order; never scored.
    pub pinch: Vec<PinchTrial>,
}

impl SubjectData {
    /// The tracking trials scored for `digit`.
    pub fn trials_for(&self, digit: Digit) -> impl Iterator<Item = &TrackingTrial> + '_ {
        self.tracking.iter().filter(move |t| t.task.digit() == digit)
    }
}
