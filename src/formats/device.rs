//! The device description (docs/model.md §2.6, docs/formats.md §6): exo link lengths, nominal virtual links,
//! ψ0, the DIP coupling, range of motion, sensor channel names and mechanical ranges, and
//! optionally the digits' exo base frames in one device frame (`[base_frames]`, what the
//! thumb–index pinch of docs/protocol.md §3.3 needs).
//!
//! Loaded from TOML (`pipelines/devices/*.toml`) and checked once here ("validate at
//! the edge"): code past [`Device::load`] relies on the invariants (link counts match
//! the digit kind, lengths positive, ranges ordered). The code holds no device numbers.

use crate::error::{Error, Result};
use crate::model::frames::BaseFrame;
use crate::model::{Digit, DigitKind, DigitModel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One digit as written in the TOML file (degrees, millimetres).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DigitSpec {
    /// `"finger"` (index, middle: RRPR + one RRRR) or `"thumb"` (RRPR + two RRRR); must be
    /// the digit's own ([`Digit::kind`]).
    pub kind: DigitKind,
    /// ψ0: absolute angle of segment 1 at θ1 = 0 \[deg\].
    pub psi0_deg: f64,
    /// Exo link b1 \[mm\].
    pub b1_mm: f64,
    /// (d_k, a_k) of each RRRR loop, k = 2 (and 3 for the thumb) \[mm\].
    pub loops_mm: Vec<[f64; 2]>,
    /// Nominal virtual links (x1, y1, x2, y2, x3, y3[, x4, y4]) \[mm\].
    pub nominal_links_mm: Vec<f64>,
    /// Nominal segment lengths (L1, L2, L3) for the device's reference hand \[mm\].
    pub nominal_segments_mm: [f64; 3],
    /// Hand length of the reference hand the nominal values are for \[cm\].
    pub reference_hand_length_cm: f64,
    /// Anthropometric segment lengths as fractions of hand length (Buchholz et al. 1992).
    pub segment_ratios: [f64; 3],
    /// DIP/PIP coupling of the fingertip model (fingers only; ignored for the thumb).
    #[serde(default)]
    pub k_dip: f64,
    /// Joint names in model order (finger: mcp, pip; thumb: cmc, mcp, ip).
    pub joints: Vec<String>,
    /// Range of motion per joint \[deg\].
    pub rom_deg: Vec<[f64; 2]>,
    /// Sensor channel names in recording order (finger: alpha2, beta2, delta1, delta2;
    /// thumb: alpha2, beta2, gamma2, delta1, delta2p).
    pub sensors: Vec<String>,
    /// Mechanical range of each sensor \[deg\]; a recording outside it is rejected by ingest.
    pub sensor_range_deg: Vec<[f64; 2]>,
}

/// The device file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DeviceSpec {
    /// Device name, copied into links files.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Digits by name as written (`index`, `middle`, `thumb`; parsed into [`Digit`] by
    /// [`Device::from_spec`]).
    pub digits: BTreeMap<String, DigitSpec>,
    /// Optional: each digit's exo base frame in one device frame, by digit name.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub base_frames: BTreeMap<String, BaseFrameSpec>,
}

/// One digit's exo base frame as written in the device file (docs/formats.md §6): the exo
/// base joint O in the device frame and the orientation of the digit's plane.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BaseFrameSpec {
    /// O in the device frame \[mm\].
    pub origin_mm: [f64; 3],
    /// `[a, b, c]`: the plane's axes are the device's turned by a about X, then b about Y,
    /// then c about Z (fixed axes) \[deg\].
    pub rotation_deg: [f64; 3],
}

/// A checked device: one [`DigitModel`] per digit.
#[derive(Clone, Debug)]
pub struct Device {
    /// Device name.
    pub name: String,
    /// Digit models, in name order.
    pub digits: BTreeMap<Digit, DigitModel>,
    /// Exo base frames by digit (empty: the file has no `[base_frames]`).
    pub base_frames: BTreeMap<Digit, BaseFrame>,
}

impl Device {
    /// Load and check a device TOML file.
    pub fn load(path: &Path) -> Result<Device> {
        let spec: DeviceSpec = crate::files::load_toml(path)?;
        Device::from_spec(spec).map_err(|m| Error::bad_input(path, m))
    }

    /// Check a parsed description: every `[digits.<name>]` and `[base_frames.<name>]` key
    /// must name a [`Digit`], each digit's `kind` must be its own. Errors name the digit
    /// and key.
    pub fn from_spec(spec: DeviceSpec) -> std::result::Result<Device, String> {
        let mut digits = BTreeMap::new();
        if spec.digits.is_empty() {
            return Err("no [digits.*] table".into());
        }
        if spec.digits.len() > MAX_DIGITS {
            return Err(format!("digits: at most {MAX_DIGITS} [digits.*] tables, found {}", spec.digits.len()));
        }
        for (name, d) in spec.digits {
            let digit: Digit = name.parse().map_err(|e| format!("digits.{name}: {e}"))?;
            if d.kind != digit.kind() {
                return Err(format!(
                    "digits.{name}.kind must be \"{}\" for the {digit}, found \"{}\"",
                    kind_name(digit.kind()),
                    kind_name(d.kind)
                ));
            }
            let model = digit_model(digit, &d).map_err(|m| format!("digit '{name}': {m}"))?;
            digits.insert(digit, model);
        }
        let mut base_frames = BTreeMap::new();
        for (name, f) in spec.base_frames {
            let Some(digit) = name.parse::<Digit>().ok().filter(|d| digits.contains_key(d)) else {
                return Err(format!(
                    "base_frames.{name}: the device has no digit '{name}' (it has: {})",
                    names(digits.keys())
                ));
            };
            base_frames.insert(digit, base_frame(&name, &f)?);
        }
        Ok(Device { name: spec.name, digits, base_frames })
    }

    /// The exo base frames of `a` and `b`, or why the device file cannot give them.
    pub fn base_frames_of(&self, a: Digit, b: Digit) -> std::result::Result<(BaseFrame, BaseFrame), String> {
        match (self.base_frames.get(&a), self.base_frames.get(&b)) {
            (Some(fa), Some(fb)) => Ok((*fa, *fb)),
            _ if self.base_frames.is_empty() => Err("the device file has no base transform ([base_frames])".into()),
            _ => Err(format!("the device file's [base_frames] lacks '{a}' or '{b}'")),
        }
    }

    /// The model of `digit`, or an error naming the device file's digits.
    pub fn digit(&self, digit: Digit) -> std::result::Result<&DigitModel, String> {
        self.digits.get(&digit).ok_or_else(|| {
            format!("device '{}' has no digit '{digit}' (it has: {})", self.name, names(self.digits.keys()))
        })
    }

    /// The model of the digit called `name` (a name read from a file or the command line),
    /// or an error naming the device file's digits.
    pub fn digit_named(&self, name: &str) -> std::result::Result<&DigitModel, String> {
        match name.parse::<Digit>() {
            Ok(d) => self.digit(d),
            Err(_) => {
                Err(format!("device '{}' has no digit '{name}' (it has: {})", self.name, names(self.digits.keys())))
            }
        }
    }
}

/// `index, thumb`: digit names joined for a message.
fn names<'a>(digits: impl Iterator<Item = &'a Digit>) -> String {
    digits.map(|d| d.as_str()).collect::<Vec<_>>().join(", ")
}

/// A kind as the device file writes it.
fn kind_name(kind: DigitKind) -> &'static str {
    match kind {
        DigitKind::Finger => "finger",
        DigitKind::Thumb => "thumb",
    }
}

/// Most digits a device may describe.
pub const MAX_DIGITS: usize = 16;
/// Every length of a device (links, loops, segments) is below this \[mm\].
pub const MAX_LENGTH_MM: f64 = 1000.0;
/// Plausible reference hand length \[cm\] (the range `subject.json` allows).
pub const HAND_LENGTH_CM: (f64, f64) = (8.0, 30.0);

/// Check one digit's description and build its model.
fn digit_model(digit: Digit, d: &DigitSpec) -> std::result::Result<DigitModel, String> {
    let kind = d.kind;
    check_positive("b1_mm", d.b1_mm)?;
    let want_loops = kind.n_joints() - 1;
    if d.loops_mm.len() != want_loops {
        return Err(format!(
            "loops_mm must list {want_loops} (d, a) pair(s) for a {kind:?}, found {}",
            d.loops_mm.len()
        ));
    }
    for (k, l) in d.loops_mm.iter().enumerate() {
        check_positive(&format!("loops_mm[{k}] d"), l[0])?;
        check_positive(&format!("loops_mm[{k}] a"), l[1])?;
    }
    if d.nominal_links_mm.len() != kind.n_links() {
        return Err(format!(
            "nominal_links_mm must have {} values for a {kind:?}, found {}",
            kind.n_links(),
            d.nominal_links_mm.len()
        ));
    }
    if d.nominal_links_mm.iter().any(|v| !v.is_finite()) {
        return Err("nominal_links_mm has a non-finite value".into());
    }
    check_positive("nominal_links_mm x2 (segment-1 length)", d.nominal_links_mm[2])?;
    for (i, s) in d.nominal_segments_mm.iter().enumerate() {
        check_positive(&format!("nominal_segments_mm[{i}]"), *s)?;
    }
    for (i, s) in d.segment_ratios.iter().enumerate() {
        check_positive(&format!("segment_ratios[{i}]"), *s)?;
    }
    check_positive("reference_hand_length_cm", d.reference_hand_length_cm)?;
    if d.joints.len() != kind.n_joints() || d.rom_deg.len() != kind.n_joints() {
        return Err(format!("joints and rom_deg must have {} entries", kind.n_joints()));
    }
    let want = kind.sensor_names();
    if d.sensors.iter().map(String::as_str).ne(want.iter().copied()) {
        return Err(format!("sensors must be {want:?}, found {:?}", d.sensors));
    }
    if d.sensor_range_deg.len() != want.len() {
        return Err(format!("sensor_range_deg must have {} entries", want.len()));
    }
    let ordered = |r: &[f64; 2]| r[0].is_finite() && r[1].is_finite() && r[0] < r[1];
    if !d.rom_deg.iter().all(ordered) || !d.sensor_range_deg.iter().all(ordered) {
        return Err("every range must be [low, high] with low < high".into());
    }
    if kind == DigitKind::Finger && !(d.k_dip.is_finite() && d.k_dip >= 0.0) {
        return Err(format!("k_dip must be >= 0, found {}", d.k_dip));
    }
    let lengths = std::iter::once(("b1_mm", d.b1_mm))
        .chain(d.loops_mm.iter().flatten().map(|v| ("loops_mm", *v)))
        .chain(d.nominal_links_mm.iter().map(|v| ("nominal_links_mm", *v)))
        .chain(d.nominal_segments_mm.iter().map(|v| ("nominal_segments_mm", *v)));
    for (key, v) in lengths {
        if v.abs() >= MAX_LENGTH_MM {
            return Err(format!("{key}: every length must be below {MAX_LENGTH_MM} mm, found {v}"));
        }
    }
    let (lo, hi) = HAND_LENGTH_CM;
    if !(d.reference_hand_length_cm >= lo && d.reference_hand_length_cm <= hi) {
        return Err(format!(
            "reference_hand_length_cm must be in [{lo}, {hi}] cm, found {}",
            d.reference_hand_length_cm
        ));
    }
    if !d.psi0_deg.is_finite() || !(d.k_dip.abs() <= 10.0) && kind == DigitKind::Finger {
        return Err(format!("psi0_deg must be finite and k_dip in [0, 10], found {} and {}", d.psi0_deg, d.k_dip));
    }
    let in_turn = |r: &[f64; 2]| r[0] >= -720.0 && r[1] <= 720.0;
    if !d.rom_deg.iter().all(in_turn) || !d.sensor_range_deg.iter().all(in_turn) {
        return Err("rom_deg and sensor_range_deg must lie within [-720°, 720°]".into());
    }
    let rad = |r: &[f64; 2]| (r[0].to_radians(), r[1].to_radians());
    Ok(DigitModel {
        digit,
        kind,
        psi0: d.psi0_deg.to_radians(),
        b1: d.b1_mm,
        loop2: (d.loops_mm[0][0], d.loops_mm[0][1]),
        loop3: d.loops_mm.get(1).map(|l| (l[0], l[1])),
        k_dip: d.k_dip,
        nominal_links: d.nominal_links_mm.clone(),
        nominal_segments: d.nominal_segments_mm,
        reference_hand_length_cm: d.reference_hand_length_cm,
        segment_ratios: d.segment_ratios,
        joints: d.joints.clone(),
        rom: d.rom_deg.iter().map(rad).collect(),
        sensors: d.sensors.clone(),
        sensor_range: d.sensor_range_deg.iter().map(rad).collect(),
    })
}

/// Most a base frame's rotation angle may be \[deg\].
pub const MAX_ROTATION_DEG: f64 = 360.0;

/// Check one `[base_frames.<digit>]` table; errors name the key.
fn base_frame(name: &str, f: &BaseFrameSpec) -> std::result::Result<BaseFrame, String> {
    for (k, v) in f.origin_mm.iter().enumerate() {
        if !(v.is_finite() && v.abs() < MAX_LENGTH_MM) {
            return Err(format!(
                "base_frames.{name}.origin_mm[{k}] must be finite and below {MAX_LENGTH_MM} mm in magnitude, found {v}"
            ));
        }
    }
    for (k, v) in f.rotation_deg.iter().enumerate() {
        if !(v.is_finite() && v.abs() <= MAX_ROTATION_DEG) {
            return Err(format!(
                "base_frames.{name}.rotation_deg[{k}] must be finite and within ±{MAX_ROTATION_DEG}°, found {v}"
            ));
        }
    }
    Ok(BaseFrame::from_deg(f.origin_mm, f.rotation_deg))
}

fn check_positive(what: &str, v: f64) -> std::result::Result<(), String> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(format!("{what} must be a positive length, found {v}"))
    }
}
