//! The device description (SPEC.md §2.6, §6): exo link lengths, nominal virtual links,
//! ψ0, the DIP coupling, range of motion, sensor channel names and mechanical ranges.
//!
//! Loaded from TOML (`pipelines/devices/*.toml`) and checked once here ("validate at
//! the edge"): code past [`Device::load`] relies on the invariants (link counts match
//! the digit kind, lengths positive, ranges ordered). The code holds no device numbers.

use crate::error::{Error, Result};
use crate::model::{DigitKind, DigitModel};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One digit as written in the TOML file (degrees, millimetres).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DigitSpec {
    /// `"finger"` (index, middle: RRPR + one RRRR) or `"thumb"` (RRPR + two RRRR).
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
    /// Digits by name (`index`, `middle`, `thumb`).
    pub digits: BTreeMap<String, DigitSpec>,
}

/// A checked device: one [`DigitModel`] per digit.
#[derive(Clone, Debug)]
pub struct Device {
    /// Device name.
    pub name: String,
    /// Digit models by name, in name order.
    pub digits: BTreeMap<String, DigitModel>,
}

/// Sensor names each digit kind must have, in order.
pub fn required_sensors(kind: DigitKind) -> &'static [&'static str] {
    match kind {
        DigitKind::Finger => &["alpha2", "beta2", "delta1", "delta2"],
        DigitKind::Thumb => &["alpha2", "beta2", "gamma2", "delta1", "delta2p"],
    }
}

impl Device {
    /// Load and check a device TOML file.
    pub fn load(path: &Path) -> Result<Device> {
        let spec: DeviceSpec = crate::util::load_toml(path)?;
        Device::from_spec(spec).map_err(|m| Error::bad_input(path, m))
    }

    /// Check a parsed description. Errors name the digit and key.
    pub fn from_spec(spec: DeviceSpec) -> std::result::Result<Device, String> {
        let mut digits = BTreeMap::new();
        if spec.digits.is_empty() {
            return Err("no [digits.*] table".into());
        }
        for (name, d) in spec.digits {
            let model = DigitModel::from_spec(&name, &d).map_err(|m| format!("digit '{name}': {m}"))?;
            digits.insert(name, model);
        }
        Ok(Device { name: spec.name, digits })
    }

    /// The digit called `name`, or an error naming the device file's digits.
    pub fn digit(&self, name: &str) -> std::result::Result<&DigitModel, String> {
        self.digits.get(name).ok_or_else(|| {
            format!(
                "device '{}' has no digit '{name}' (it has: {})",
                self.name,
                self.digits.keys().cloned().collect::<Vec<_>>().join(", ")
            )
        })
    }
}
