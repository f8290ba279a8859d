//! The virtual-links file (docs/formats.md §7): JSON written by `calibrate` (and by
//! `links --nominal`), read by `track`.
//!
//! ```json
//! {"device": "maestro-twin",
//!  "digits": {"index": {"links_mm": [x1, y1, x2, y2, x3, y3], "segments_mm": [L1, L2, L3]},
//!             "thumb": {"links_mm": [x1, y1, x2, y2, x3, y3, x4, y4], "segments_mm": [L1, L2, L3]}}}
//! ```
//! The digits are keyed by [`Digit`]. Beside its links a digit records what produced them
//! (`source`: `"calibrate"` or `"nominal"`) and, from `calibrate`, the calibration's record
//! ([`CalibrationRecord`]: cost, solver, identifiability, weights, prior, checks, adaptive
//! baseline), read once here: a record key that is missing or not of its type is an error
//! naming the digit and the key. At the top level the file records what wrote it
//! ([`Provenance`]: calibrate's run, or the hand length of nominal links), read the same
//! way. Keys nobody knows yet, per digit and at the top level, are kept and written back. A digit's keys are written `links_mm`,
//! `segments_mm`, then every other key in name order, whichever of them are known. A
//! recorded digit absent from the file is an error of `track` unless `--digits` leaves it
//! out (docs/formats.md §7.1). For the thumb `segments_mm[1]` is the L2 that places J3.

use crate::calibration::{null_as_nan, Baseline, Identifiability, Prior, Termination};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::{Digit, DigitKind, DigitModel};
use crate::settings::{Normalisation, PriorSettings, SolverSettings};
use serde::de::DeserializeOwned;
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use std::collections::BTreeMap;
use std::path::Path;

/// What produced a digit's links (`source`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum LinksSource {
    /// `exocal calibrate`: the digit carries its [`CalibrationRecord`].
    Calibrate,
    /// The device's nominal links (`exocal links --nominal`).
    Nominal,
}

/// Samples of each calibration phase the calibration used, after decimation (`samples`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
pub struct PhaseSamples {
    /// Flat-hand phase (φ1).
    pub flat: usize,
    /// MCP-flexion phase (φ2).
    pub mcp: usize,
}

/// What `exocal calibrate` records beside a digit's links (docs/formats.md §7), one key
/// per field, written by serde and read back key by key ([`DigitLinks`]' reader, so a
/// message names the key). Costs that are not numbers are written `null` and read back
/// as NaN.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CalibrationRecord {
    /// The residual the calibrated links leave on the calibration recordings, which
    /// `track --adapt` follows the change from (absent in files that predate it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub adapt_baseline: Option<Baseline>,
    /// The identifiability checks that failed (empty: the links can be trusted).
    pub checks_failed: Vec<String>,
    /// Final cost (data + prior).
    pub cost: f64,
    /// Cost after each iteration.
    pub cost_by_iteration: Vec<f64>,
    /// Final cost of the data terms alone.
    pub data_cost: f64,
    /// Cost evaluations.
    pub evaluations: u64,
    /// Identifiability summary: singular values, standard errors, correlated pairs.
    pub identifiability: Identifiability,
    /// Cost at the start.
    pub initial_cost: f64,
    /// Trial steps taken.
    pub iterations: usize,
    /// Calibration samples whose linkage did not close at the calibrated links.
    pub not_closed_samples: usize,
    /// The resolved prior.
    pub prior: Prior,
    /// Samples per phase.
    pub samples: PhaseSamples,
    /// Why the solver stopped.
    pub termination: Termination,
    /// [`CalibrationRecord::termination`] in words.
    pub termination_text: String,
    /// The cost terms' weights.
    pub weights: Vec<f64>,
}

/// One digit's links.
#[derive(Clone, Debug, PartialEq)]
pub struct DigitLinks {
    /// Virtual links (x1, y1, x2, y2, x3, y3[, x4, y4]) \[mm\].
    pub links_mm: Vec<f64>,
    /// Segment lengths (L1, L2, L3) \[mm\], for the fingertip (and the thumb's J3).
    pub segments_mm: [f64; 3],
    /// What produced the links (`source`; absent in a file written by hand).
    pub source: Option<LinksSource>,
    /// The calibration's record: present when `source` is `"calibrate"` (read from that
    /// digit's keys then, and only then).
    pub calibration: Option<CalibrationRecord>,
    /// Keys nobody knows yet, kept and written back.
    pub unknown: Map<String, Value>,
}

/// What wrote a links file: its top-level keys beside `device` and `digits`, written in
/// name order with the unknown keys.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Provenance {
    /// A file written by hand, or one whose writer is not known.
    #[default]
    None,
    /// `exocal links --nominal --hand-length-cm X`: the hand length the segments are for.
    Nominal { hand_length_cm: f64 },
    /// `exocal calibrate` (recognised by its `tool` key).
    Calibrate(Box<CalibrateProvenance>),
}

/// The tool that wrote a file (`tool`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tool {
    pub name: String,
    pub version: String,
}

/// The hand length the calibration used (`hand_length_cm`): one for every digit, or,
/// when the subjects' digits were given different ones, one per digit \[cm\].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum HandLength {
    One(#[serde(deserialize_with = "null_as_nan::f64")] f64),
    PerDigit(BTreeMap<Digit, f64>),
}

/// The calibration settings a calibrated file records (`calibration_settings`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSettingsRecord {
    pub decimate_hz: f64,
    pub normalisation: Normalisation,
    pub prior: PriorSettings,
    /// Always true: the prior's λ is scaled by the mean weight (docs/model.md §4).
    pub prior_lambda_scaled_by_mean_weight: bool,
    pub solver: SolverSettings,
}

/// What `exocal calibrate` records about its run at the top of the links file
/// (docs/formats.md §7): the tool, the hand length and whether it was the device's
/// default, the weights file and its hash (null: even weights), the pipeline file, the
/// settings and the two recordings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrateProvenance {
    pub calibration_settings: CalibrationSettingsRecord,
    pub flat_recording: String,
    pub hand_length_cm: HandLength,
    pub hand_length_default: bool,
    pub mcp_recording: String,
    pub pipeline: Option<String>,
    pub tool: Tool,
    pub weights_file: Option<String>,
    pub weights_sha256: Option<String>,
}

impl Provenance {
    /// The provenance's keys as JSON (name order).
    fn to_map(&self) -> std::result::Result<Map<String, Value>, serde_json::Error> {
        let mut keys = Map::new();
        match self {
            Provenance::None => {}
            Provenance::Nominal { hand_length_cm } => {
                keys.insert("hand_length_cm".into(), serde_json::to_value(hand_length_cm)?);
            }
            Provenance::Calibrate(c) => {
                if let Value::Object(m) = serde_json::to_value(c)? {
                    keys = m;
                }
            }
        }
        Ok(keys)
    }

    /// Read the provenance out of the top-level keys (taking them out of `keys`): a file
    /// with a `tool` key must carry every key of [`CalibrateProvenance`], each of its type.
    fn take(keys: &mut Map<String, Value>) -> std::result::Result<Provenance, LinksError> {
        if keys.contains_key("tool") {
            fn get<T: DeserializeOwned>(
                keys: &mut Map<String, Value>,
                key: &str,
            ) -> std::result::Result<T, LinksError> {
                let v = keys.remove(key).ok_or_else(|| LinksError::Provenance {
                    key: key.to_string(),
                    message: "missing (the file has calibrate's `tool` key)".into(),
                })?;
                serde_json::from_value(v)
                    .map_err(|e| LinksError::Provenance { key: key.to_string(), message: e.to_string() })
            }
            return Ok(Provenance::Calibrate(Box::new(CalibrateProvenance {
                calibration_settings: get(keys, "calibration_settings")?,
                flat_recording: get(keys, "flat_recording")?,
                hand_length_cm: get(keys, "hand_length_cm")?,
                hand_length_default: get(keys, "hand_length_default")?,
                mcp_recording: get(keys, "mcp_recording")?,
                pipeline: get(keys, "pipeline")?,
                tool: get(keys, "tool")?,
                weights_file: get(keys, "weights_file")?,
                weights_sha256: get(keys, "weights_sha256")?,
            })));
        }
        match keys.get("hand_length_cm") {
            Some(Value::Number(n)) => {
                let hand_length_cm = n.as_f64().unwrap_or(f64::NAN);
                keys.remove("hand_length_cm");
                Ok(Provenance::Nominal { hand_length_cm })
            }
            _ => Ok(Provenance::None),
        }
    }
}

/// The links file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(try_from = "RawLinksFile")]
pub struct LinksFile {
    /// Name of the device these links are for.
    pub device: String,
    /// Links per digit (checked against the device's digits by [`LinksFile::check`]).
    pub digits: BTreeMap<Digit, DigitLinks>,
    /// What wrote the file.
    pub provenance: Provenance,
    /// Other top-level keys, kept and written back.
    pub unknown: Map<String, Value>,
}

/// The links file as JSON gives it, before each digit's keys are read.
#[derive(Deserialize)]
struct RawLinksFile {
    device: String,
    digits: BTreeMap<Digit, Map<String, Value>>,
    #[serde(flatten)]
    extra: Map<String, Value>,
}

impl TryFrom<RawLinksFile> for LinksFile {
    type Error = LinksError;
    fn try_from(raw: RawLinksFile) -> std::result::Result<LinksFile, LinksError> {
        let digits = raw
            .digits
            .into_iter()
            .map(|(d, m)| Ok((d, DigitLinks::from_map(d, m)?)))
            .collect::<std::result::Result<_, _>>()?;
        let mut unknown = raw.extra;
        let provenance = Provenance::take(&mut unknown)?;
        Ok(LinksFile { device: raw.device, digits, provenance, unknown })
    }
}

impl Serialize for LinksFile {
    /// `device`, `digits`, then the provenance's and the unknown keys in name order.
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let rest = self.top_level_keys().map_err(serde::ser::Error::custom)?;
        let mut map = s.serialize_map(Some(2 + rest.len()))?;
        map.serialize_entry("device", &self.device)?;
        map.serialize_entry("digits", &self.digits)?;
        for (k, v) in &rest {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

/// Take `key` out of a digit's keys as a `T`: `None` when absent.
fn take<T: DeserializeOwned>(
    digit: Digit,
    keys: &mut Map<String, Value>,
    key: &str,
) -> std::result::Result<Option<T>, LinksError> {
    keys.remove(key)
        .map(|v| {
            serde_json::from_value(v).map_err(|e| LinksError::Key {
                digit,
                key: key.to_string(),
                message: e.to_string(),
            })
        })
        .transpose()
}

/// [`take`] of a key that must be there.
fn require<T: DeserializeOwned>(
    digit: Digit,
    keys: &mut Map<String, Value>,
    key: &str,
) -> std::result::Result<T, LinksError> {
    take(digit, keys, key)?.ok_or_else(|| LinksError::Key { digit, key: key.to_string(), message: "missing".into() })
}

/// A number, `null` (NaN or infinite when written) as NaN.
#[derive(Deserialize)]
struct MaybeNan(#[serde(deserialize_with = "null_as_nan::f64")] f64);

/// Numbers, each `null` as NaN.
#[derive(Deserialize)]
struct MaybeNans(#[serde(deserialize_with = "null_as_nan::vec")] Vec<f64>);

impl DigitLinks {
    /// A digit's links with no record (nominal links, or links made in code).
    pub fn new(links_mm: Vec<f64>, segments_mm: [f64; 3], source: Option<LinksSource>) -> DigitLinks {
        DigitLinks { links_mm, segments_mm, source, calibration: None, unknown: Map::new() }
    }

    /// The links `exocal calibrate` found, with its record.
    pub fn calibrated(links_mm: Vec<f64>, segments_mm: [f64; 3], record: CalibrationRecord) -> DigitLinks {
        DigitLinks {
            links_mm,
            segments_mm,
            source: Some(LinksSource::Calibrate),
            calibration: Some(record),
            unknown: Map::new(),
        }
    }

    /// The calibration checks that failed (none for links without a record).
    pub fn checks_failed(&self) -> &[String] {
        self.calibration.as_ref().map_or(&[], |c| c.checks_failed.as_slice())
    }

    /// Read one digit's keys (module documentation): a key that is missing or not of its
    /// type is a [`LinksError::Key`].
    fn from_map(digit: Digit, mut keys: Map<String, Value>) -> std::result::Result<DigitLinks, LinksError> {
        let links_mm = require(digit, &mut keys, "links_mm")?;
        let segments_mm = require(digit, &mut keys, "segments_mm")?;
        let source = take(digit, &mut keys, "source")?;
        let calibration = if source == Some(LinksSource::Calibrate) {
            Some(CalibrationRecord {
                adapt_baseline: take(digit, &mut keys, "adapt_baseline")?,
                checks_failed: require(digit, &mut keys, "checks_failed")?,
                cost: require::<MaybeNan>(digit, &mut keys, "cost")?.0,
                cost_by_iteration: require::<MaybeNans>(digit, &mut keys, "cost_by_iteration")?.0,
                data_cost: require::<MaybeNan>(digit, &mut keys, "data_cost")?.0,
                evaluations: require(digit, &mut keys, "evaluations")?,
                identifiability: require(digit, &mut keys, "identifiability")?,
                initial_cost: require::<MaybeNan>(digit, &mut keys, "initial_cost")?.0,
                iterations: require(digit, &mut keys, "iterations")?,
                not_closed_samples: require(digit, &mut keys, "not_closed_samples")?,
                prior: require(digit, &mut keys, "prior")?,
                samples: require(digit, &mut keys, "samples")?,
                termination: require(digit, &mut keys, "termination")?,
                termination_text: require(digit, &mut keys, "termination_text")?,
                weights: require(digit, &mut keys, "weights")?,
            })
        } else {
            None
        };
        Ok(DigitLinks { links_mm, segments_mm, source, calibration, unknown: keys })
    }
}
/// A digit's links that do not fit its model; the message names the digit and the link.
/// [`LinksFile::check`] converts it into [`Error::Invalid`] naming the file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LinksError {
    /// Not one value per link of the digit's kind.
    #[error("digit '{digit}': links_mm must have {} values ({}), found {found}", kind.n_links(), kind.link_names().join(", "))]
    Count { digit: String, kind: DigitKind, found: usize },
    /// A link that is not a finite number.
    #[error("digit '{digit}': link {link} is not finite ({found})")]
    NotFinite { digit: String, link: &'static str, found: f64 },
    /// A link that is a length (x2, y2) and not positive.
    #[error("digit '{digit}': link {link} must be a positive length, found {found}")]
    NotPositive { digit: String, link: &'static str, found: f64 },
    /// A segment length that is not a positive finite number.
    #[error("digit '{digit}': segments_mm[{index}] must be a positive length, found {found}")]
    Segment { digit: String, index: usize, found: f64 },
    /// A key of a digit's entry that is missing or not of its type.
    #[error("digit '{digit}': key {key}: {message}")]
    Key { digit: Digit, key: String, message: String },
    /// A top-level provenance key that is missing or not of its type.
    #[error("key {key}: {message}")]
    Provenance { key: String, message: String },
}

impl Serialize for DigitLinks {
    /// `links_mm`, `segments_mm`, then `source`, the record's keys and the unknown keys
    /// in name order (module documentation).
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let mut rest = self.unknown.clone();
        if let Some(source) = self.source {
            rest.insert("source".into(), serde_json::to_value(source).map_err(serde::ser::Error::custom)?);
        }
        if let Some(record) = &self.calibration {
            match serde_json::to_value(record).map_err(serde::ser::Error::custom)? {
                Value::Object(keys) => rest.extend(keys),
                other => {
                    return Err(serde::ser::Error::custom(format!("calibration record is not an object: {other}")))
                }
            }
        }
        let mut map = s.serialize_map(Some(2 + rest.len()))?;
        map.serialize_entry("links_mm", &self.links_mm)?;
        map.serialize_entry("segments_mm", &self.segments_mm)?;
        for (k, v) in &rest {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

impl DigitLinks {
    /// Check against the digit model: link count, finite values, positive lengths
    /// (x2 = L1, y2 = c1, segments).
    pub fn check(&self, model: &DigitModel) -> std::result::Result<(), LinksError> {
        let digit = || model.digit.to_string();
        if self.links_mm.len() != model.kind.n_links() {
            return Err(LinksError::Count { digit: digit(), kind: model.kind, found: self.links_mm.len() });
        }
        let names = model.kind.link_names();
        for (v, name) in self.links_mm.iter().zip(names) {
            if !v.is_finite() {
                return Err(LinksError::NotFinite { digit: digit(), link: name, found: *v });
            }
        }
        for (i, name) in [(2, "x2 (segment-1 length)"), (3, "y2 (track offset)")] {
            if self.links_mm[i] <= 0.0 {
                return Err(LinksError::NotPositive { digit: digit(), link: name, found: self.links_mm[i] });
            }
        }
        for (index, s) in self.segments_mm.iter().enumerate() {
            if !(s.is_finite() && *s > 0.0) {
                return Err(LinksError::Segment { digit: digit(), index, found: *s });
            }
        }
        Ok(())
    }
}

impl LinksFile {
    /// Read and check a links file against the device: every digit must exist in the
    /// device and pass [`DigitLinks::check`].
    pub fn load(path: &Path, device: &Device) -> Result<LinksFile> {
        let file: LinksFile = crate::files::load_json(path)?;
        file.check(device, path)?;
        Ok(file)
    }

    /// Links file text (as [`LinksFile::load`] reads it, from memory), checked the same
    /// way; `name` stands for the file in messages.
    pub fn from_json(text: &str, name: &Path, device: &Device) -> Result<LinksFile> {
        let file: LinksFile = serde_json::from_str(text).map_err(|e| Error::bad_input(name, e.to_string()))?;
        file.check(device, name)?;
        Ok(file)
    }

    /// The checks of [`LinksFile::load`]: some digits, made for `device`, every digit
    /// in the device and passing [`DigitLinks::check`]. `path` names the file in messages.
    pub fn check(&self, device: &Device, path: &Path) -> Result<()> {
        if self.digits.is_empty() {
            return Err(Error::bad_input(path, "the links file has no digits"));
        }
        if self.device != device.name {
            return Err(Error::bad_input(
                path,
                format!("device: the links are for device '{}', the device file is '{}'", self.device, device.name),
            ));
        }
        for (digit, d) in &self.digits {
            let model = device.digit(*digit).map_err(|e| Error::invalid(path, e))?;
            d.check(model).map_err(|e| Error::invalid(path, e))?;
        }
        Ok(())
    }

    /// The top-level keys beside `device` and `digits` (the provenance's and the unknown
    /// ones) as JSON, in name order: what `track` and the Python package pass on.
    pub fn top_level_keys(&self) -> std::result::Result<Map<String, Value>, serde_json::Error> {
        let mut keys = self.unknown.clone();
        keys.extend(self.provenance.to_map()?);
        Ok(keys)
    }

    /// The file's bytes as [`LinksFile::save`] writes them (pretty JSON, final newline).
    pub fn to_json_bytes(&self) -> Result<Vec<u8>> {
        crate::files::json_bytes(Path::new("links"), self)
    }

    /// The nominal (uncalibrated) links of every digit of the device, with segment
    /// lengths from the hand length (Buchholz ratios in the device file), or the device's
    /// reference segments when no hand length is given.
    pub fn nominal(device: &Device, hand_length_cm: Option<f64>) -> LinksFile {
        let digits = device
            .digits
            .iter()
            .map(|(digit, m)| {
                let segments_mm = match hand_length_cm {
                    Some(hl) => m.segments_for_hand(hl),
                    None => m.nominal_segments,
                };
                (*digit, DigitLinks::new(m.nominal_links.clone(), segments_mm, Some(LinksSource::Nominal)))
            })
            .collect();
        let provenance = match hand_length_cm {
            Some(hand_length_cm) => Provenance::Nominal { hand_length_cm },
            None => Provenance::None,
        };
        LinksFile { device: device.name.clone(), digits, provenance, unknown: Map::new() }
    }

    /// Write atomically as pretty JSON.
    pub fn save(&self, path: &Path) -> Result<()> {
        crate::files::write_json(path, self)
    }
}

/// `exocal links --device FILE --nominal [--hand-length-cm X] --out FILE`.
pub fn run_nominal(device_path: &Path, hand_length_cm: Option<f64>, out: &Path) -> Result<()> {
    let device = Device::load(device_path)?;
    if let Some(hl) = hand_length_cm {
        if !(hl.is_finite() && hl > 0.0) {
            return Err(Error::Usage(format!("--hand-length-cm must be a positive number, found {hl}")));
        }
    }
    LinksFile::nominal(&device, hand_length_cm).save(out)
}
