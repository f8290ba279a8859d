//! The BUILD artifacts that `ingest` writes and `sync` and the study read (docs/formats.md §6, §7):
//! their layout, the Parquet tables (polars) and `summary.json`.
//!
//! ```text
//! BUILD/<subject>/summary.json            IngestSummary
//! BUILD/<subject>/exo/<trial>.parquet     time_s, sync (null when not recorded), <digit>_<sensor>_deg
//! BUILD/<subject>/mocap/<trial>.parquet   time_s (mocap clock), per digit with markers:
//!                                         <digit>_<joint>_deg (finger mcp, pip, dip; thumb cmc,
//!                                         mcp, ip), <digit>_tip_x_mm, <digit>_tip_y_mm; null where
//!                                         the markers had a gap
//! BUILD/<subject>/mocap/<trial>_sync.parquet  time_s (mocap clock), sync_v (raw analog SYNC)
//! BUILD/<subject>/sync.json               [SyncResult]
//! BUILD/<subject>/geometry.json           GeometryFile: the hand geometry ingest derived
//!                                         (only when subject.json omits some of it)
//! ```
//!
//! Every float column is nullable: a NaN in memory is a null in the file and back, so a
//! gap is never a number (docs/formats.md §6). Angles are degrees in the files, as in the
//! CSVs; [`Table::radians`] reads them for the model. Each file carries key-value
//! metadata: the tool and its version, the subject, the trial and the units. The tables are
//! written uncompressed: BUILD is a local scratch directory (77 MB for the twin cohort
//! against 22 MB with zstd), and every stage that loads the subjects (sync, search,
//! validate, …) then spends no time creating zstd contexts and decompressing pages
//! (`sync` 0.40 → 0.33 s, `validate` 0.60 → 0.46 s on the twin cohort).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_core::error;
use exocal_core::files;
use exocal_core::hand_geometry;
use exocal_core::mocap;
use exocal_core::model;
use exocal_core::protocol;

pub mod parquet_kv;

use crate::error::{Error, Result};
use crate::mocap::GapStats;
use crate::model::Digit;
pub use crate::protocol::Role;
use crate::protocol::Task;
use polars::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `BUILD/<subject>`.
pub fn subject_dir(build: &Path, subject: &str) -> PathBuf {
    build.join(subject)
}
/// `<subject dir>/exo/<trial>.parquet`.
pub fn exo_path(dir: &Path, trial: &str) -> PathBuf {
    dir.join("exo").join(format!("{trial}.parquet"))
}
/// `<subject dir>/mocap/<trial>.parquet`.
pub fn mocap_path(dir: &Path, trial: &str) -> PathBuf {
    dir.join("mocap").join(format!("{trial}.parquet"))
}
/// `<subject dir>/mocap/<trial>_sync.parquet`.
pub fn mocap_sync_path(dir: &Path, trial: &str) -> PathBuf {
    dir.join("mocap").join(format!("{trial}_sync.parquet"))
}
/// `<subject dir>/summary.json`.
pub fn summary_path(dir: &Path) -> PathBuf {
    dir.join("summary.json")
}
/// `<subject dir>/sync.json`.
pub fn sync_path(dir: &Path) -> PathBuf {
    dir.join("sync.json")
}
/// `<subject dir>/geometry.json`.
pub fn geometry_path(dir: &Path) -> PathBuf {
    dir.join("geometry.json")
}

/// A digit plane as `geometry.json` (and `subject.json`) state it: its unit normal in H.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneNormal {
    pub normal: [f64; 3],
}

/// `BUILD/<subject>/geometry.json`: the hand geometry ingest derived from the calibration
/// trials for a subject whose `subject.json` omits some of it (docs/hand_geometry.md).
/// The geometry keys are those of `subject.json`, so they can be copied into it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeometryFile {
    /// The keys derived (`hand_markers_mm`, `digit_planes`, `skin_offset_mm`); the others
    /// are `subject.json`'s, repeated here.
    pub derived: Vec<String>,
    /// The flat-hand trial the derivation used.
    pub flat_trial: String,
    /// The MCP-flexion trial the derivation used.
    pub mcp_trial: String,
    /// The cluster in H \[mm\].
    pub hand_markers_mm: BTreeMap<String, [f64; 3]>,
    /// The index and thumb planes in H.
    pub digit_planes: BTreeMap<Digit, PlaneNormal>,
    /// The joint markers' skin offset \[mm\].
    pub skin_offset_mm: f64,
    /// How well each fit explains the markers.
    pub residuals: hand_geometry::GeometryResiduals,
}

impl GeometryFile {
    /// Load a `geometry.json`.
    pub fn load(path: &Path) -> Result<GeometryFile> {
        crate::files::load_json(path)
    }
}

/// One trial in `summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrialSummary {
    pub name: String,
    pub role: Role,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub task: Option<Task>,
    pub repetition: usize,
    /// Source files (as found in the dataset).
    pub exo_file: PathBuf,
    pub mocap_file: PathBuf,
    /// Exo rows and whether the exo recorded the sync line.
    pub exo_rows: usize,
    pub exo_has_sync: bool,
    /// Mocap frames, frame rate \[Hz\], units in the C3D file, analog SYNC present.
    pub mocap_frames: usize,
    pub mocap_rate_hz: f64,
    pub mocap_units: String,
    pub mocap_has_sync: bool,
    /// Mocap start − exo start from the shared clock of an XDF session \[s\] (absent
    /// for a file pair): `sync`'s method `lsl`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lsl_offset_s: Option<f64>,
    /// Valid frames per digit after gap filling.
    pub valid_frames: BTreeMap<Digit, usize>,
    /// Whether each digit's plane came from the fit (false: reference plane).
    pub plane_fitted: BTreeMap<Digit, bool>,
    /// Gap statistics per marker (our marker names).
    pub gaps: BTreeMap<String, GapStats>,
}

/// The copy of the device description in `BUILD/<subject>/`.
pub const DEVICE_FILE: &str = "device.toml";

/// Where a summary's numbers came from: the tool and the sha256 of every input file.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct IngestProvenance {
    /// `exocal <version>`.
    pub tool: String,
    /// What the recordings are: the dataset folder's name, and for the digital twin (a
    /// `manifest.json` with a `seed` beside the subjects) its cohort seed.
    #[serde(default)]
    pub dataset: String,
    /// Input file (relative to the subject folder; `device`, `subject.json`) → sha256 hex.
    pub inputs_sha256: BTreeMap<String, String>,
}

/// `BUILD/<subject>/summary.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct IngestSummary {
    /// Tool version and input hashes.
    #[serde(default)]
    pub provenance: IngestProvenance,
    pub subject: String,
    pub hand_length_cm: f64,
    pub hand_width_cm: f64,
    /// Device name and the device file ingest validated against: its copy in the
    /// subject folder ([`DEVICE_FILE`]), relative to it.
    pub device: String,
    pub device_file: PathBuf,
    /// Segment lengths (L1, L2, L3) per digit \[mm\]: from the static trial (median
    /// inter-joint distance after the skin-offset correction) for digits with markers,
    /// anthropometry otherwise.
    pub segments_mm: BTreeMap<Digit, [f64; 3]>,
    /// Where each digit's segments came from: `"static:<trial>"` or `"anthropometry"`.
    pub segments_source: BTreeMap<Digit, String>,
    pub trials: Vec<TrialSummary>,
    pub warnings: Vec<String>,
}

/// Plausible hand length \[cm\] (adult hands are 15–22 cm; margins both ways), checked in
/// `subject.json` by ingest and in `summary.json` on every load.
pub const HAND_LENGTH_CM: (f64, f64) = (8.0, 30.0);
/// Plausible hand width \[cm\].
pub const HAND_WIDTH_CM: (f64, f64) = (4.0, 15.0);
/// Most trials one subject may have.
pub const MAX_TRIALS: usize = 10_000;
/// Largest repetition number of a trial.
pub const MAX_REPETITION: usize = 1_000;
/// Largest plausible clock offset between the streams \[s\].
pub const MAX_OFFSET_S: f64 = 3600.0;

/// A trial name that can be a file name (no separator, not hidden, not empty).
pub fn valid_trial_name(name: &str) -> bool {
    !name.is_empty() && !name.contains(['/', '\\', '\0']) && !name.starts_with('.')
}

/// A `summary.json` whose content breaks a check of [`IngestSummary::check`]; the message
/// names the field. [`IngestSummary::load`] converts it into [`Error::Invalid`] naming the file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SummaryError {
    /// A count or number outside its allowed range.
    #[error(transparent)]
    Range(#[from] crate::files::RangeError),
    /// A field (`subject`, `trials[3].name`, …) whose value is not what was expected.
    #[error("{field}: {message}")]
    Field { field: String, message: String },
}

impl SummaryError {
    fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        SummaryError::Field { field: field.into(), message: message.into() }
    }
}

impl IngestSummary {
    /// Load `BUILD/<subject>/summary.json` and check it like user input: the subject id
    /// matches its folder, hand size plausible, segment lengths finite and positive, trial
    /// names unique file names, counts and rates in range. Errors name the file and field.
    pub fn load(build: &Path, subject: &str) -> Result<IngestSummary> {
        let path = summary_path(&subject_dir(build, subject));
        let s: IngestSummary = crate::files::load_json(&path)?;
        s.check(subject).map_err(|e| Error::invalid(&path, e))?;
        Ok(s)
    }

    /// The checks of [`IngestSummary::load`]; the message names the field.
    pub fn check(&self, folder: &str) -> std::result::Result<(), SummaryError> {
        use crate::files::{check_count, check_range};
        if self.subject != folder {
            return Err(SummaryError::field(
                "subject",
                format!("\"{}\" differs from its folder \"{folder}\"", self.subject),
            ));
        }
        check_range("hand_length_cm", self.hand_length_cm, HAND_LENGTH_CM.0, HAND_LENGTH_CM.1, " cm")?;
        check_range("hand_width_cm", self.hand_width_cm, HAND_WIDTH_CM.0, HAND_WIDTH_CM.1, " cm")?;
        for (d, seg) in &self.segments_mm {
            if !seg.iter().all(|v| v.is_finite() && *v > 0.0 && *v < 1000.0) {
                return Err(SummaryError::field(
                    format!("segments_mm.{d}"),
                    format!("expected three lengths in (0, 1000) mm, found {seg:?}"),
                ));
            }
        }
        check_count("trials (their number)", self.trials.len() as u64, 1, MAX_TRIALS as u64)?;
        let mut names = std::collections::HashSet::new();
        for (i, t) in self.trials.iter().enumerate() {
            if !valid_trial_name(&t.name) {
                return Err(SummaryError::field(
                    format!("trials[{i}].name"),
                    format!("'{}' cannot be a file name", t.name),
                ));
            }
            if !names.insert(t.name.as_str()) {
                return Err(SummaryError::field(format!("trials[{i}].name"), format!("duplicated trial '{}'", t.name)));
            }
            check_count(&format!("trials[{i}].repetition"), t.repetition as u64, 1, MAX_REPETITION as u64)?;
            check_range(&format!("trials[{i}].mocap_rate_hz"), t.mocap_rate_hz, 1e-3, 1e5, " Hz")?;
            if t.role == Role::Task && t.task.is_none() {
                return Err(SummaryError::field(format!("trials[{i}] '{}'", t.name), "role \"task\" needs a 'task'"));
            }
        }
        Ok(())
    }
}

/// Load `BUILD/<subject>/sync.json` and check it against the subject's trials: one
/// result per trial name known to `summary`, offsets finite and within ±[`MAX_OFFSET_S`],
/// method `ttl`, `xcorr` or `none`, quality finite in \[−1, 1\].
pub fn load_sync(build: &Path, summary: &IngestSummary) -> Result<Vec<crate::protocol::SyncResult>> {
    let path = sync_path(&subject_dir(build, &summary.subject));
    let v: Vec<crate::protocol::SyncResult> = crate::files::load_json(&path)?;
    let mut seen = std::collections::HashSet::new();
    for (i, r) in v.iter().enumerate() {
        let bad = |m: String| Error::bad_input(&path, format!("[{i}] (trial '{}'): {m}", r.trial));
        if !summary.trials.iter().any(|t| t.name == r.trial) {
            return Err(bad(format!("trial: not a trial of subject {} (summary.json)", summary.subject)));
        }
        if !seen.insert(r.trial.as_str()) {
            return Err(bad("trial: listed twice".into()));
        }
        crate::files::check_range("offset_s", r.offset_s, -MAX_OFFSET_S, MAX_OFFSET_S, " s")
            .map_err(|e| bad(e.to_string()))?;
        crate::files::check_range("quality", r.quality, -1.0, 1.0, "").map_err(|e| bad(e.to_string()))?;
    }
    Ok(v)
}

/// Check a time column read from a BUILD table: finite and strictly increasing.
pub fn check_time(time: &[f64], path: &Path) -> Result<()> {
    for (i, w) in time.windows(2).enumerate() {
        if !(w[0].is_finite() && w[1].is_finite() && w[1] > w[0]) {
            return Err(Error::bad_input(
                path,
                format!(
                    "column 'time_s', rows {} and {}: expected finite, strictly increasing times, found {} then {}",
                    i + 1,
                    i + 2,
                    w[0],
                    w[1]
                ),
            ));
        }
    }
    if time.len() == 1 && !time[0].is_finite() {
        return Err(Error::bad_input(path, "column 'time_s', row 1: expected a finite time"));
    }
    Ok(())
}

/// A column of a [`Table`].
#[derive(Clone, Debug, PartialEq)]
pub enum Col {
    F64(Vec<f64>),
    Bool(Vec<bool>),
}

/// Named columns of equal length, written to / read from Parquet.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub columns: Vec<(String, Col)>,
}

impl Table {
    /// Append a float column.
    pub fn push_f64(&mut self, name: impl Into<String>, v: Vec<f64>) {
        self.columns.push((name.into(), Col::F64(v)));
    }
    /// Append a boolean column.
    pub fn push_bool(&mut self, name: impl Into<String>, v: Vec<bool>) {
        self.columns.push((name.into(), Col::Bool(v)));
    }
    /// A float column, or an error naming `path` and the column.
    pub fn f64(&self, name: &str, path: &Path) -> Result<&[f64]> {
        match self.columns.iter().find(|(n, _)| n == name) {
            Some((_, Col::F64(v))) => Ok(v),
            Some(_) => Err(Error::bad_input(path, format!("column '{name}': expected float values"))),
            None => Err(Error::bad_input(path, format!("missing column '{name}'"))),
        }
    }
    /// A float column if present.
    pub fn f64_opt(&self, name: &str) -> Option<&[f64]> {
        self.columns.iter().find_map(|(n, c)| match c {
            Col::F64(v) if n == name => Some(v.as_slice()),
            _ => None,
        })
    }
    /// A `<name>_deg` column in radians (the files store degrees), or an error naming
    /// `path` and the column.
    pub fn radians(&self, name: &str, path: &Path) -> Result<Vec<f64>> {
        Ok(self.f64(&format!("{name}_deg"), path)?.iter().map(|d| d.to_radians()).collect())
    }
    /// Whether each row of a float column holds a value (false: null, a gap).
    pub fn present(&self, name: &str, path: &Path) -> Result<Vec<bool>> {
        Ok(self.f64(name, path)?.iter().map(|v| !v.is_nan()).collect())
    }
    /// A boolean column, or an error naming `path` and the column.
    pub fn bool(&self, name: &str, path: &Path) -> Result<&[bool]> {
        match self.columns.iter().find(|(n, _)| n == name) {
            Some((_, Col::Bool(v))) => Ok(v),
            Some(_) => Err(Error::bad_input(path, format!("column '{name}': expected boolean values"))),
            None => Err(Error::bad_input(path, format!("missing column '{name}'"))),
        }
    }
    /// Row count (0 without columns).
    pub fn rows(&self) -> usize {
        self.columns
            .first()
            .map(|(_, c)| match c {
                Col::F64(v) => v.len(),
                Col::Bool(v) => v.len(),
            })
            .unwrap_or(0)
    }

    /// Write as Parquet, atomically; NaN floats are written as nulls, `metadata` as the
    /// file's key-value metadata.
    pub fn write(&self, path: &Path, metadata: &[(String, String)]) -> Result<()> {
        let cols: Vec<Column> = self
            .columns
            .iter()
            .map(|(n, c)| match c {
                Col::F64(v) => {
                    let opt: Vec<Option<f64>> = v.iter().map(|x| (!x.is_nan()).then_some(*x)).collect();
                    Column::new(n.as_str().into(), opt)
                }
                Col::Bool(v) => Column::new(n.as_str().into(), v.as_slice()),
            })
            .collect();
        let df = DataFrame::new(cols).map_err(|e| Error::bad_input(path, format!("cannot build table: {e}")))?;
        let buf = crate::parquet_kv::encode(df, metadata)
            .map_err(|e| Error::bad_input(path, format!("cannot encode Parquet: {e}")))?;
        crate::files::write_atomic(path, &buf)
    }

    /// Read a Parquet file of float and boolean columns (float nulls read as NaN; boolean
    /// nulls are refused).
    pub fn read(path: &Path) -> Result<Table> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        // The Parquet decoder asserts on some malformed files instead of returning an
        // error; such a file is bad input like any other, not a crash.
        let decoded = std::panic::catch_unwind(|| ParquetReader::new(std::io::Cursor::new(bytes)).finish())
            .map_err(|_| Error::bad_input(path, "invalid Parquet: the decoder failed on malformed data"))?;
        let df = decoded.map_err(|e| Error::bad_input(path, format!("invalid Parquet: {e}")))?;
        let mut t = Table::default();
        for c in df.get_columns() {
            let name = c.name().to_string();
            let nulls = || Error::bad_input(path, format!("column '{name}': null values"));
            match c.dtype() {
                DataType::Float64 => {
                    let ca = c.f64().map_err(|e| Error::bad_input(path, e.to_string()))?;
                    t.push_f64(name.clone(), ca.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect());
                }
                DataType::Boolean => {
                    let ca = c.bool().map_err(|e| Error::bad_input(path, e.to_string()))?;
                    let v: Option<Vec<bool>> = ca.into_iter().collect();
                    t.push_bool(name.clone(), v.ok_or_else(nulls)?);
                }
                other => return Err(Error::bad_input(path, format!("column '{name}': unexpected type {other}"))),
            }
        }
        Ok(t)
    }
}

/// Subjects in a BUILD directory (folders with a `summary.json`), sorted.
pub fn list_subjects(build: &Path) -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(build)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("summary.json").is_file())
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| !n.starts_with('.'))
        .collect();
    out.sort();
    out
}

/// Joint column names of a digit in the mocap table: the device's joints, plus `dip` for
/// a finger (reported, not modelled).
pub fn joint_columns(model: &crate::model::DigitModel) -> Vec<String> {
    let mut j = model.joints.clone();
    if model.kind == crate::model::DigitKind::Finger {
        j.push("dip".into());
    }
    j
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parquet_table_round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a/t.parquet");
        let mut t = Table::default();
        t.push_f64("time_s", vec![0.0, 0.5, 1.0 / 3.0]);
        t.push_bool("index_valid", vec![true, false, true]);
        t.push_f64("x", vec![-1e-300, 7.25, f64::MAX]);
        t.write(&p, &[]).unwrap();
        let back = Table::read(&p).unwrap();
        assert_eq!(back, t);
        assert_eq!(back.rows(), 3);
        assert!(back.f64("missing", &p).unwrap_err().to_string().contains("missing column 'missing'"));
    }

    #[test]
    fn nan_is_written_as_null_and_metadata_travels_in_the_footer() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let mut t = Table::default();
        t.push_f64("index_mcp_deg", vec![1.5, f64::NAN, -2.0, f64::NAN]);
        let meta = vec![("exocal.subject".to_string(), "S4".to_string()), ("exocal.units".into(), "deg".into())];
        t.write(&p, &meta).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        let df = ParquetReader::new(std::io::Cursor::new(bytes.clone())).finish().unwrap();
        let col = df.column("index_mcp_deg").unwrap();
        assert_eq!(col.null_count(), 2, "gaps must be nulls in the file");
        assert_eq!(col.f64().unwrap().get(2), Some(-2.0));
        let kv = parquet_kv::read_metadata(&bytes).unwrap();
        for (k, v) in &meta {
            assert!(kv.iter().any(|(a, b)| a == k && b == v), "{k} missing from {kv:?}");
        }
        let back = Table::read(&p).unwrap();
        let v = back.f64("index_mcp_deg", &p).unwrap();
        assert!(v[1].is_nan() && v[3].is_nan() && v[0] == 1.5);
        assert_eq!(back.present("index_mcp_deg", &p).unwrap(), vec![true, false, true, false]);
    }
}
