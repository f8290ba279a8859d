//! A trial of a BUILD folder (docs/formats.md §6.4) for the replay: the exo table as the
//! CSV bytes `exocal track` reads, the mocap table on the exo clock (mocap time +
//! `sync.json`'s `offset_s`) with the subject's segment lengths, and the subject's
//! calibration recordings (roles `flat` and `mcp`) for the `even` and `optimal` methods.

use crate::{csv_from_columns, mocap_from_columns, MocapTrial};
use exocal_artifacts::{self as artifacts, Col, IngestSummary, Role, Table};
use exocal_core::device::Device;
use exocal_core::error::{Error, Result};
use exocal_core::model::{Digit, DigitModel};
use exocal_formats::recording::ExoRecording;
use std::path::{Path, PathBuf};

/// One trial of a subject in a BUILD folder, ready for [`crate::replay`].
#[derive(Clone, Debug)]
pub struct BuildTrial {
    /// The exo table's path (its name in messages) and its rows as exo CSV bytes.
    pub exo_name: PathBuf,
    pub exo_csv: Vec<u8>,
    /// The mocap of the trial, when the trial has a synced mocap table.
    pub mocap: Option<MocapTrial>,
    pub hand_length_cm: f64,
    /// The subject's flat-hand and MCP-flexion recordings, when ingested.
    pub calibration: Option<(ExoRecording, ExoRecording)>,
}

/// The columns of an exo table as the device's exo recording has them: its time column,
/// then each sensor under its label, `<digit>_<sensor>` in degrees or, with an
/// `[exo_channels]` table, the lab's label in its unit (the ingested angle turned back by
/// [`SensorChannel::value_for`](exocal_core::exo_channels::SensorChannel::value_for), the
/// very count it was read from), so the device's readers take them as they take its CSV.
fn exo_columns(exo: &Table, device: &Device, path: &Path) -> Result<Vec<(String, Vec<f64>)>> {
    let mut cols = vec![(device.time_label().to_string(), exo.f64("time_s", path)?.to_vec())];
    for (digit, model) in &device.digits {
        if model.sensors.iter().all(|s| exo.f64_opt(&format!("{digit}_{s}_deg")).is_none()) {
            continue;
        }
        let labels = device.sensor_labels(*digit).map_err(|e| Error::invalid(path, e))?;
        let channels = device.sensor_channels(*digit);
        for (k, s) in model.sensors.iter().enumerate() {
            let deg = exo.f64(&format!("{digit}_{s}_deg"), path)?;
            let values = match channels {
                Some(ch) => deg.iter().map(|d| ch[k].value_for(*d)).collect(),
                None => deg.to_vec(),
            };
            cols.push((labels[k].clone(), values));
        }
    }
    Ok(cols)
}

/// Load trial `trial` of `subject` (module docs).
pub fn load_trial(build: &Path, subject: &str, trial: &str, device: &Device) -> Result<BuildTrial> {
    let dir = artifacts::subject_dir(build, subject);
    let summary = IngestSummary::load(build, subject)?;
    let sp = artifacts::summary_path(&dir);
    check_device(build, subject, &summary, device)?;
    let Some(t) = summary.trials.iter().find(|t| t.name == trial) else {
        let names: Vec<&str> = summary.trials.iter().map(|t| t.name.as_str()).collect();
        return Err(Error::bad_input(&sp, format!("no trial '{trial}' (trials: {})", names.join(", "))));
    };
    let exo_name = artifacts::exo_path(&dir, &t.name);
    let exo = Table::read(&exo_name)?;
    let exo_csv = csv_from_columns(&exo_columns(&exo, device, &exo_name)?);
    let mocap = match t.role {
        Role::Flat | Role::Mcp => None,
        _ => Some(load_mocap(build, &summary, &dir, &t.name, device)?),
    };
    let calibration = calibration_phases(&summary, &dir, device)?;
    Ok(BuildTrial { exo_name, exo_csv, mocap, hand_length_cm: summary.hand_length_cm, calibration })
}

/// A subject's calibration phases in a BUILD folder: its flat-hand and MCP-flexion trials
/// (roles `flat` and `mcp`) as exo recordings, and its hand length.
#[derive(Clone, Debug)]
pub struct Calibration {
    pub flat: ExoRecording,
    pub mcp: ExoRecording,
    pub hand_length_cm: f64,
}

/// The calibration phases of `subject` in `build` (`exocal calibrate --build --subject`).
pub fn calibration(build: &Path, subject: &str, device: &Device) -> Result<Calibration> {
    let summary = IngestSummary::load(build, subject)?;
    check_device(build, subject, &summary, device)?;
    let dir = artifacts::subject_dir(build, subject);
    match calibration_phases(&summary, &dir, device)? {
        Some((flat, mcp)) => Ok(Calibration { flat, mcp, hand_length_cm: summary.hand_length_cm }),
        None => Err(Error::bad_input(
            artifacts::summary_path(&dir),
            "trials: no trial with role 'flat' and one with role 'mcp' (the calibration phases)",
        )),
    }
}

fn check_device(build: &Path, subject: &str, summary: &IngestSummary, device: &Device) -> Result<()> {
    if summary.device != device.name {
        let sp = artifacts::summary_path(&artifacts::subject_dir(build, subject));
        return Err(Error::bad_input(
            &sp,
            format!("device: ingested with device '{}', the given device is '{}'", summary.device, device.name),
        ));
    }
    Ok(())
}

/// The flat-hand and MCP-flexion recordings of an ingested subject, when it has both.
fn calibration_phases(
    summary: &IngestSummary,
    dir: &Path,
    device: &Device,
) -> Result<Option<(ExoRecording, ExoRecording)>> {
    let phase = |role: Role| -> Result<Option<ExoRecording>> {
        let Some(t) = summary.trials.iter().find(|t| t.role == role) else { return Ok(None) };
        let p = artifacts::exo_path(dir, &t.name);
        let table = Table::read(&p)?;
        ExoRecording::from_columns(&p, &exo_columns(&table, device, &p)?, device).map(Some)
    };
    Ok(match (phase(Role::Flat)?, phase(Role::Mcp)?) {
        (Some(f), Some(m)) => Some((f, m)),
        _ => None,
    })
}

/// The mocap table of `trial` on the exo clock, every digit whose tip column has a value.
fn load_mocap(build: &Path, summary: &IngestSummary, dir: &Path, trial: &str, device: &Device) -> Result<MocapTrial> {
    let sync = artifacts::load_sync(build, summary)?;
    let offset = sync.iter().find(|s| s.trial == trial).map(|s| s.offset_s).ok_or_else(|| {
        Error::bad_input(artifacts::sync_path(dir), format!("no sync result for trial '{trial}' (run `exocal sync`)"))
    })?;
    let mp = artifacts::mocap_path(dir, trial);
    let segments = |d: Digit, m: &DigitModel| summary.segments_mm.get(&d).copied().unwrap_or(m.nominal_segments);
    mocap_table(&Table::read(&mp)?, &mp, offset, device, &segments)
}

/// A mocap table's float columns, for [`mocap_from_columns`].
pub fn mocap_table(
    table: &Table,
    path: &Path,
    offset_s: f64,
    device: &Device,
    segments: &dyn Fn(Digit, &DigitModel) -> [f64; 3],
) -> Result<MocapTrial> {
    let columns: Vec<(String, Vec<f64>)> = table
        .columns
        .iter()
        .filter_map(|(n, c)| match c {
            Col::F64(v) => Some((n.clone(), v.clone())),
            Col::Bool(_) => None,
        })
        .collect();
    mocap_from_columns(path, &columns, offset_s, device, segments)
}
