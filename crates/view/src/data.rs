//! The data block of a replay page (`<script type="application/json" id="exocal-data">`):
//! plain data, written by [`crate::replay`] and read by the page's script and by tests
//! (docs/formats.md §7, "exocal view"). Every point is in the hand frame H \[mm\]; every
//! row of a method is a row of `exocal track`'s output for that method's links.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The version written as `format`.
pub const FORMAT: &str = "exocal-view/1";

/// Everything the page shows, frame by frame (frame k of every list is the same instant).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ViewData {
    /// [`FORMAT`].
    pub format: String,
    /// The exo recording's time of each shown frame \[s\] (its own clock, as `track` writes it).
    pub time_s: Vec<f64>,
    /// The exo recording's row of each shown frame (0 = the first data row).
    pub rows: Vec<usize>,
    /// The tracked digits, in the links file's order, with their joint names.
    pub digits: Vec<DigitInfo>,
    /// The estimates, the calibrated one first.
    pub methods: Vec<MethodData>,
    /// The exoskeleton's linkage at the first method's links.
    pub linkage: Option<LinkageData>,
    /// The motion capture on the same frames, when given.
    pub mocap: Option<MocapData>,
}

/// A digit and its joints (device names, e.g. `mcp`, `pip`).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DigitInfo {
    pub name: String,
    pub joints: Vec<String>,
}

/// One estimate of the hand: `exocal track`'s columns and rows, and the skeletons.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MethodData {
    /// `calibrated`, `nominal`, `even`, `optimal` or `adaptive`.
    pub key: String,
    pub label: String,
    /// `#rrggbb`.
    pub color: String,
    /// `exocal track`'s header (`time_s`, then per digit its columns).
    pub columns: Vec<String>,
    /// `exocal track`'s rows at the shown frames, rounded to 1e-6.
    pub rows: Vec<Vec<f64>>,
    /// Per digit and frame: base, J2, J3, tip as 12 numbers (x, y, z each) in H \[mm\].
    pub skeleton: BTreeMap<String, Vec<Vec<f64>>>,
}

/// The linkage of each digit (docs/model.md §2), frame by frame.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinkageData {
    pub label: String,
    pub exo_color: String,
    pub virtual_color: String,
    pub digits: BTreeMap<String, LinkageDigit>,
}

/// One digit's linkage: named points, the exo links and the virtual links between them
/// (pairs of point indices), and the points per frame (3 numbers each, in H \[mm\]; null
/// where the frame's linkage did not close).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinkageDigit {
    pub names: Vec<String>,
    pub exo: Vec<[usize; 2]>,
    pub virtual_links: Vec<[usize; 2]>,
    pub points: Vec<Vec<Option<f64>>>,
}

/// The motion capture on the shown frames: per digit with markers, its joint angles in
/// the device's joint order \[deg\] and fingertip in the digit plane \[mm\] (null in a
/// gap), and its skeleton in H.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MocapData {
    pub label: String,
    pub color: String,
    pub digits: BTreeMap<String, MocapDigitData>,
    pub skeleton: BTreeMap<String, Vec<Option<Vec<f64>>>>,
}

/// One digit of [`MocapData`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MocapDigitData {
    pub joints_deg: Vec<Option<Vec<f64>>>,
    pub tip_mm: Vec<Option<[f64; 2]>>,
}
