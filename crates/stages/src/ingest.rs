//! `exocal ingest` (docs/formats.md §6): a dataset directory → checked, typed per-trial artifacts
//! under `BUILD/<subject>/` ([`crate::artifacts`]).
//!
//! Dataset layout (what the twin writes and what a lab provides for its own recordings):
//! `DIR/<subject>/subject.json` ([`SubjectFile`]) lists the trials, each with an exo CSV
//! (docs/formats.md §7) and a mocap recording: C3D or a lab system's text export (QTM TSV,
//! OpenSim TRC, Vicon Nexus CSV), read by its extension
//! ([`crate::formats::mocap_recording`], docs/formats.md §6.2); or it names one LabRecorder
//! XDF session and each trial's start and end events in it ([`crate::session`]). Per trial ingest
//! - reads the exo CSV with [`ExoRecording::read`] (or the session's exo samples with
//!   [`ExoRecording::from_columns`]: the same schema, strictly increasing time, finite
//!   values) and checks every sensor against the device's mechanical range;
//! - reads the mocap recording, maps our marker names to the file's labels (`marker_map`), refuses a
//!   missing marker or one missing in more than half the frames, fills gaps ≤ 10 frames
//!   and computes joint angles and fingertips ([`crate::mocap`]);
//! - keeps the raw analog `SYNC` channel for `sync` (none in a TRC file: `sync` then
//!   cross-correlates).
//!
//! A subject is written into a temporary sibling directory and renamed into place only
//! when all its trials passed, so a failed subject leaves no artifact. Subjects run in
//! parallel (rayon, results in subject order). Without `--keep-going` nothing is
//! committed unless every subject passed; with it, the good subjects are committed and
//! the run still fails (exit 2) when any subject failed. The subject folder `truth/`
//! that the twin writes is never read.

use crate::artifacts::{
    self, IngestSummary, Role, Table, TrialSummary, HAND_LENGTH_CM, HAND_WIDTH_CM, MAX_REPETITION, MAX_TRIALS,
};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::mocap_recording::{MocapFormat, MocapRecording};
use crate::formats::recording::ExoRecording;
pub use crate::formats::subject_file::{SessionEntry, TrialEntry};
use crate::hand_geometry;
use crate::mocap::{self, DigitSetup, GapStats, DIGIT_MARKERS, HAND_MARKERS, P3};
use crate::model::Digit;
use crate::session::{Session, SessionTrial};
use crate::settings::MocapSettings;
use nalgebra::{Rotation3, Vector3};
use rayon::prelude::*;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Gaps up to this many frames are filled (docs/formats.md §6).
pub const MAX_FILL_FRAMES: usize = 10;
/// Name of the analog sync channel in the mocap files unless `subject.json` says otherwise.
pub const DEFAULT_SYNC_CHANNEL: &str = "SYNC";

/// A digit plane entry of `subject.json` (hand frame H). The normal is, in order of
/// precedence: `normal`; `x_axis × y_axis` (the twin writes these); the H XY plane
/// turned by `tilt_about_x_deg` (or `tilt_deg`) about H's X axis; +Z_H. Other keys
/// (`origin_mm`) are ignored: only the plane's orientation is used.
#[derive(Clone, Debug, Default, Deserialize)]
pub struct PlaneEntry {
    #[serde(default)]
    pub normal: Option<[f64; 3]>,
    #[serde(default)]
    pub x_axis: Option<[f64; 3]>,
    #[serde(default)]
    pub y_axis: Option<[f64; 3]>,
    #[serde(default, alias = "tilt_deg")]
    pub tilt_about_x_deg: Option<f64>,
}

impl PlaneEntry {
    /// The plane normal in H (see the type docs).
    pub fn normal(&self) -> Vector3<f64> {
        let v = |a: [f64; 3]| Vector3::new(a[0], a[1], a[2]);
        if let Some(n) = self.normal.map(v).and_then(|n| n.try_normalize(1e-12)) {
            return n;
        }
        if let (Some(x), Some(y)) = (self.x_axis, self.y_axis) {
            if let Some(n) = v(x).cross(&v(y)).try_normalize(1e-12) {
                return n;
            }
        }
        let tilt = self.tilt_about_x_deg.unwrap_or(0.0).to_radians();
        Rotation3::from_axis_angle(&Vector3::x_axis(), tilt) * Vector3::z()
    }
}

/// `DIR/<subject>/subject.json`.
#[derive(Clone, Debug, Deserialize)]
pub struct SubjectFile {
    pub subject: String,
    /// Hand length \[cm\]; `null` (a draft of `dataset init`) reads as not set.
    #[serde(deserialize_with = "null_as_nan")]
    pub hand_length_cm: f64,
    /// Hand width \[cm\]; `null` reads as not set.
    #[serde(deserialize_with = "null_as_nan")]
    pub hand_width_cm: f64,
    /// Device: a path (relative to the subject folder, else to the dataset) or a name.
    #[serde(default)]
    pub device: Option<String>,
    /// Our marker name → the label in the mocap files (identity for names not listed).
    #[serde(default)]
    pub marker_map: BTreeMap<String, String>,
    /// Cluster placement in H \[mm\]: `HAND_O`, `HAND_X`, `HAND_Y`; derived from the
    /// calibration trials when absent ([`resolve_geometry`]).
    #[serde(default)]
    pub hand_markers_mm: Option<BTreeMap<String, [f64; 3]>>,
    /// Digit planes in H by digit name (required; a digit with markers that is not
    /// listed gets H's XY plane, with a warning).
    /// Derived from the calibration trials when absent.
    #[serde(default)]
    pub digit_planes: Option<BTreeMap<String, PlaneEntry>>,
    /// Skin offset of the joint markers \[mm\] (required).
    /// Derived from the calibration trials when absent.
    #[serde(default)]
    pub skin_offset_mm: Option<f64>,
    /// Analog sync channel label.
    #[serde(default)]
    pub sync_channel: Option<String>,
    /// A LabRecorder XDF session holding every trial (instead of a file pair per trial).
    #[serde(default)]
    pub session: Option<SessionEntry>,
    pub trials: Vec<TrialEntry>,
}

/// A number, or `null` read as NaN (not set; [`subject_file_problems`] says so).
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// Largest skin offset of a joint marker \[mm\].
pub const MAX_SKIN_OFFSET_MM: f64 = 30.0;

/// Outcome of an ingest run.
#[derive(Debug)]
pub struct IngestReport {
    /// Subjects written.
    pub ingested: Vec<String>,
    /// Subjects that failed, with their error.
    pub failed: Vec<(String, Error)>,
    /// Warnings (one line each).
    pub warnings: Vec<String>,
}

/// Subject folders of a dataset (those holding a `subject.json`), sorted.
pub fn dataset_subjects(dataset: &Path) -> Result<Vec<String>> {
    let rd = std::fs::read_dir(dataset).map_err(|e| Error::io(dataset, e))?;
    let mut v: Vec<String> = rd
        .flatten()
        .filter(|e| e.path().join("subject.json").is_file())
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect();
    v.sort();
    if v.is_empty() {
        return Err(Error::bad_input(dataset, "no subject folders: expected DIR/<subject>/subject.json"));
    }
    Ok(v)
}

/// Resolve the device: `--device`, else `subject.json`'s `device` as a path relative to
/// the subject folder, the dataset, or the working directory, else as a device name
/// `pipelines/devices/<name>.toml` (relative to the working directory).
pub fn resolve_device(
    cli: Option<&Path>,
    sf: &SubjectFile,
    subject_dir: &Path,
    dataset: &Path,
    sj: &Path,
) -> Result<PathBuf> {
    if let Some(p) = cli {
        return Ok(p.to_path_buf());
    }
    let Some(d) = &sf.device else {
        return Err(Error::bad_input(sj, "no 'device' key: pass --device FILE"));
    };
    let cands = [
        subject_dir.join(d),
        dataset.join(d),
        PathBuf::from(d),
        Path::new("pipelines/devices").join(format!("{d}.toml")),
    ];
    cands.into_iter().find(|p| p.is_file()).ok_or_else(|| {
        Error::bad_input(sj, format!("'device': \"{d}\" is not a device file (looked beside subject.json, in the dataset, the working directory and pipelines/devices/); pass --device FILE"))
    })
}

/// Run `exocal ingest`.
pub fn run(
    dataset: &Path,
    out: &Path,
    device: Option<&Path>,
    keep_going: bool,
    mocap: &MocapSettings,
) -> Result<IngestReport> {
    let subjects = dataset_subjects(dataset)?;
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut devices: BTreeMap<PathBuf, Device> = BTreeMap::new();
    if let Some(p) = device {
        devices.insert(p.to_path_buf(), Device::load(p)?);
    }
    let devices = std::sync::Mutex::new(devices);
    let bar = crate::progress::bar(subjects.len() as u64, "ingest", "subjects");
    let results: Vec<(String, Result<(crate::files::AtomicDir, IngestSummary)>)> = subjects
        .par_iter()
        .map(|s| {
            let r = ingest_subject(dataset, s, out, device, &devices, mocap);
            bar.inc(1);
            (s.clone(), r)
        })
        .collect();
    bar.finish_and_clear();
    let any_failed = results.iter().any(|(_, r)| r.is_err());
    let mut report = IngestReport { ingested: vec![], failed: vec![], warnings: vec![] };
    let mut staged = Vec::new();
    for (s, r) in results {
        match r {
            Ok((tmp, summary)) => {
                report.warnings.extend(summary.warnings.iter().map(|w| format!("{s}: {w}")));
                staged.push((s, tmp));
            }
            Err(e) => report.failed.push((s, e)),
        }
    }
    if any_failed && !keep_going {
        drop(staged); // removes the temporary subject folders
        let (s, e) = report.failed.remove(0);
        let more = if report.failed.is_empty() {
            String::new()
        } else {
            format!(" (and {} more subject(s) failed)", report.failed.len())
        };
        return Err(prefix_error(e, &format!("subject {s}"), &more));
    }
    for (s, tmp) in staged {
        tmp.commit()?;
        report.ingested.push(s);
    }
    Ok(report)
}

/// Keep the error kind (and exit status) while adding context.
fn prefix_error(e: Error, pre: &str, post: &str) -> Error {
    match e {
        Error::BadInput { path, message } => Error::BadInput { path, message: format!("{pre}: {message}{post}") },
        Error::Invalid { path, source } => Error::BadInput { path, message: format!("{pre}: {source}{post}") },
        other if post.is_empty() => other,
        other => Error::Usage(format!("{pre}: {other}{post}")),
    }
}

/// Ingest one subject into a temporary folder; returns it and the summary.
fn ingest_subject(
    dataset: &Path,
    subject: &str,
    out: &Path,
    device_cli: Option<&Path>,
    devices: &std::sync::Mutex<BTreeMap<PathBuf, Device>>,
    mocap: &MocapSettings,
) -> Result<(crate::files::AtomicDir, IngestSummary)> {
    let sdir = dataset.join(subject);
    let sj = sdir.join("subject.json");
    let sf: SubjectFile = crate::files::load_json(&sj)?;
    let device_file = resolve_device(device_cli, &sf, &sdir, dataset, &sj)?;
    let device = {
        let mut g = devices.lock().unwrap_or_else(|p| p.into_inner());
        if !g.contains_key(&device_file) {
            let d = Device::load(&device_file)?;
            g.insert(device_file.clone(), d);
        }
        g[&device_file].clone()
    };
    check_subject_file(&sf, &sj, subject)?;
    // Built in a hidden temporary folder, removed on any error (and by the next run if
    // this one is killed), renamed onto BUILD/<subject> only when every subject passed.
    let tmp = crate::files::AtomicDir::create(&artifacts::subject_dir(out, subject))?;
    let s = ingest_into(&sf, &sdir, &device, &device_file, tmp.path(), mocap)?;
    Ok((tmp, s))
}

fn check_subject_file(sf: &SubjectFile, sj: &Path, folder: &str) -> Result<()> {
    match subject_file_problems(sf, sj, folder).into_iter().next() {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Every problem of a loaded `subject.json` (`sj`, in folder `folder`), each naming its
/// key: the id against its folder, hand size, geometry values, trials. Ingest stops at the
/// first; `dataset check` lists them all.
pub fn subject_file_problems(sf: &SubjectFile, sj: &Path, folder: &str) -> Vec<Error> {
    let mut out = Vec::new();
    let bad = |m: String| Error::bad_input(sj, m);
    if sf.subject != folder {
        out.push(bad(format!(
            "subject: \"{}\" differs from its folder name \"{folder}\" (the BUILD folder and the study use one id)",
            sf.subject
        )));
    }
    for (key, v, (lo, hi)) in
        [("hand_length_cm", sf.hand_length_cm, HAND_LENGTH_CM), ("hand_width_cm", sf.hand_width_cm, HAND_WIDTH_CM)]
    {
        if v.is_nan() {
            out.push(bad(format!("{key}: not set; measure the hand ({lo}–{hi} cm)")));
        } else if let Err(e) = crate::files::check_range(key, v, lo, hi, " cm") {
            out.push(Error::invalid(sj, e));
        }
    }
    for h in HAND_MARKERS.iter().filter(|_| sf.hand_markers_mm.is_some()) {
        match sf.hand_markers_mm.as_ref().and_then(|m| m.get(*h)) {
            None => out.push(bad(format!(
                "hand_markers_mm: missing '{h}' (expected HAND_O, HAND_X, HAND_Y in mm in the hand frame)"
            ))),
            Some(p) if p.iter().any(|v| !v.is_finite()) => {
                out.push(bad(format!("hand_markers_mm.{h}: expected finite coordinates, found {p:?}")))
            }
            Some(_) => {}
        }
    }
    for (d, pl) in sf.digit_planes.iter().flatten() {
        let vals = pl.normal.iter().chain(&pl.x_axis).chain(&pl.y_axis).flatten().chain(&pl.tilt_about_x_deg);
        if vals.clone().any(|v| !v.is_finite()) {
            out.push(bad(format!("digit_planes.{d}: expected finite numbers")));
        }
    }
    if let Some(s) = sf.skin_offset_mm {
        if let Err(e) = crate::files::check_range("skin_offset_mm", s, 0.0, MAX_SKIN_OFFSET_MM, " mm") {
            out.push(Error::invalid(sj, e));
        }
    }
    if sf.trials.is_empty() {
        out.push(Error::bad_input(sj, "trials: empty list"));
    } else if let Err(e) =
        crate::files::check_count("trials (their number)", sf.trials.len() as u64, 1, MAX_TRIALS as u64)
    {
        out.push(Error::invalid(sj, e));
    }
    let mut seen = std::collections::HashSet::new();
    for (i, t) in sf.trials.iter().enumerate() {
        if !seen.insert(&t.name) {
            out.push(Error::bad_input(sj, format!("trials[{i}]: duplicated trial name '{}'", t.name)));
        }
        if !artifacts::valid_trial_name(&t.name) {
            out.push(Error::bad_input(sj, format!("trials[{i}]: trial name '{}' cannot be a file name", t.name)));
        }
        let rep = crate::files::check_count(
            &format!("trials[{i}].repetition"),
            t.repetition as u64,
            1,
            MAX_REPETITION as u64,
        );
        if let Err(e) = rep {
            out.push(Error::invalid(sj, e));
        }
        if t.role == Role::Task && t.task.is_none() {
            out.push(Error::bad_input(sj, format!("trials[{i}] '{}': role \"task\" needs a 'task'", t.name)));
        }
        let files = (t.exo.is_some(), t.mocap.is_some());
        let events = (t.start_event.is_some(), t.end_event.is_some());
        let wrong = match &sf.session {
            Some(_) if events != (true, true) => Some("with a 'session', 'start_event' and 'end_event'"),
            Some(_) if files != (false, false) => {
                Some("with a 'session', no 'exo' or 'mocap' (the session holds them)")
            }
            None if files != (true, true) => Some("'exo' and 'mocap' (or a 'session' with events)"),
            None if events != (false, false) => Some("'start_event' and 'end_event' only with a 'session'"),
            _ => None,
        };
        if let Some(w) = wrong {
            out.push(Error::bad_input(sj, format!("trials[{i}] '{}': expected {w}", t.name)));
        }
    }
    out
}

/// The hand geometry a subject's trials are processed with: `subject.json`'s, and what it
/// omits derived from the calibration trials ([`resolve_geometry`]).
pub struct Geometry {
    /// The cluster `HAND_O`, `HAND_X`, `HAND_Y` in H \[mm\].
    pub hand_model: [P3; 3],
    /// The reference normal in H of each digit with markers that has one (the others
    /// use H's XY plane, with a warning).
    pub normals: BTreeMap<Digit, Vector3<f64>>,
    /// The joint markers' skin offset \[mm\].
    pub skin_offset_mm: f64,
    /// What was derived, as `geometry.json` states it; `None` when `subject.json` gives all.
    pub derived: Option<artifacts::GeometryFile>,
}

/// The geometry keys `subject.json` omits, in its own names.
fn omitted_geometry(sf: &SubjectFile) -> Vec<String> {
    let mut v = Vec::new();
    if sf.hand_markers_mm.is_none() {
        v.push("hand_markers_mm".to_string());
    }
    if sf.digit_planes.is_none() {
        v.push("digit_planes".to_string());
    }
    if sf.skin_offset_mm.is_none() {
        v.push("skin_offset_mm".to_string());
    }
    v
}

/// The markers a hand geometry is derived from, by our names (`HAND_*`, index, thumb), in
/// a trial's mocap file or, with a session, its mocap samples cut between its events.
fn trial_markers(
    sf: &SubjectFile,
    t: &TrialEntry,
    sdir: &Path,
    session: Option<&Session>,
) -> Result<hand_geometry::TrialMarkers> {
    let (rec, path, labels_key) = match session {
        Some(s) => {
            let cut = cut_trial(s, t, "time_s")?;
            (session_mocap(s, t, cut.mocap)?, s.mocap_name(&t.name), SESSION_LABELS)
        }
        None => {
            let rec = read_mocap(t, sdir)?;
            let key = labels_place(rec.format);
            (rec, sdir.join(t.mocap.as_deref().unwrap_or(Path::new(""))), key)
        }
    };
    let get = |ours: &str| marker_series_in(&sf.marker_map, &rec, &path, labels_key, ours).map(|(s, _)| s);
    let [(_, index), (_, thumb)] = &DIGIT_MARKERS;
    Ok(hand_geometry::TrialMarkers {
        hand: [get(HAND_MARKERS[0])?, get(HAND_MARKERS[1])?, get(HAND_MARKERS[2])?],
        index: [get(index[0])?, get(index[1])?, get(index[2])?, get(index[3])?],
        thumb: [get(thumb[0])?, get(thumb[1])?, get(thumb[2])?, get(thumb[3])?],
    })
}

/// The subject's hand geometry (docs/hand_geometry.md): what `subject.json` gives is used as
/// given; what it omits (`hand_markers_mm`, `digit_planes`, `skin_offset_mm`) is derived from
/// the markers of its first flat-hand and first MCP-flexion trial
/// ([`hand_geometry::derive`]): their mocap files, or with a `session` (opened by the
/// caller) their mocap samples cut between their events. Nothing is derived, and nothing
/// more read, when it gives all three.
pub fn resolve_geometry(
    sf: &SubjectFile,
    sdir: &Path,
    session: Option<&Session>,
    mocap: &MocapSettings,
) -> Result<Geometry> {
    let given_normals = |planes: &BTreeMap<String, PlaneEntry>| -> BTreeMap<Digit, Vector3<f64>> {
        DIGIT_MARKERS.iter().filter_map(|(d, _)| planes.get(d.as_str()).map(|p| (*d, p.normal()))).collect()
    };
    let hand_given = sf.hand_markers_mm.as_ref().map(|m| [m["HAND_O"], m["HAND_X"], m["HAND_Y"]]);
    let omitted = omitted_geometry(sf);
    if omitted.is_empty() {
        return Ok(Geometry {
            hand_model: hand_given.expect("given"),
            normals: given_normals(sf.digit_planes.as_ref().expect("given")),
            skin_offset_mm: sf.skin_offset_mm.expect("given"),
            derived: None,
        });
    }
    let sj = sdir.join("subject.json");
    let find = |role: Role| sf.trials.iter().find(|t| t.role == role);
    let (Some(flat), Some(mcp)) = (find(Role::Flat), find(Role::Mcp)) else {
        return Err(Error::bad_input(
            &sj,
            format!(
                "{} omitted, and no flat and MCP-flexion trial (roles \"flat\", \"mcp\") to derive them from; give them (docs/hand_geometry.md)",
                omitted.join(", ")
            ),
        ));
    };
    let given = hand_geometry::GivenGeometry {
        hand_markers_mm: hand_given,
        digit_normals: sf.digit_planes.as_ref().map(given_normals),
        skin_offset_mm: sf.skin_offset_mm,
    };
    let (fm, mm) = (trial_markers(sf, flat, sdir, session)?, trial_markers(sf, mcp, sdir, session)?);
    let g = hand_geometry::derive(&given, &fm, &mm, mocap.min_plane_spread_mm).map_err(|e| {
        Error::bad_input(
            &sj,
            format!(
                "{} omitted and not derivable from trials '{}' and '{}': {e}; give them (docs/hand_geometry.md)",
                omitted.join(", "),
                flat.name,
                mcp.name
            ),
        )
    })?;
    let file = artifacts::GeometryFile {
        derived: omitted,
        flat_trial: flat.name.clone(),
        mcp_trial: mcp.name.clone(),
        hand_markers_mm: HAND_MARKERS.iter().zip(g.hand_markers_mm).map(|(k, p)| (k.to_string(), p)).collect(),
        digit_planes: g
            .digit_normals
            .iter()
            .map(|(d, n)| (*d, artifacts::PlaneNormal { normal: [n.x, n.y, n.z] }))
            .collect(),
        skin_offset_mm: g.skin_offset_mm,
        residuals: g.residuals,
    };
    Ok(Geometry {
        hand_model: g.hand_markers_mm,
        normals: g.digit_normals,
        skin_offset_mm: g.skin_offset_mm,
        derived: Some(file),
    })
}

/// The ingested content of one trial (before writing).
struct TrialOut {
    summary: TrialSummary,
    exo: Table,
    mocap: Table,
    sync: Option<Table>,
    tracks: BTreeMap<Digit, mocap::DigitTrack>,
    warnings: Vec<String>,
    /// Other files the mocap recording was read from, relative to the subject folder.
    mocap_sidecars: Vec<PathBuf>,
}

fn ingest_into(
    sf: &SubjectFile,
    sdir: &Path,
    device: &Device,
    device_file: &Path,
    tmp: &Path,
    mocap: &MocapSettings,
) -> Result<IngestSummary> {
    let session = sf.session.as_ref().map(|e| Session::open(sdir, e)).transpose()?;
    let geometry = resolve_geometry(sf, sdir, session.as_ref(), mocap)?;
    let settings = MocapSettings { skin_offset_mm: geometry.skin_offset_mm, ..*mocap };
    let trials: Vec<Result<TrialOut>> = sf
        .trials
        .par_iter()
        .map(|t| {
            let rec = match &session {
                Some(s) => trial_from_session(s, t, device)?,
                None => trial_from_files(t, sdir, device)?,
            };
            ingest_trial(sf, t, rec, device, &geometry, &settings)
        })
        .collect();
    let mut outs = Vec::with_capacity(trials.len());
    for r in trials {
        outs.push(r?);
    }
    // Files a mocap recording was read from beside its own (a QTM export's `_a.tsv`).
    let outs_files: Vec<Vec<PathBuf>> = outs.iter().map(|o| o.mocap_sidecars.clone()).collect();
    let mut warnings = Vec::new();
    let mut segments = BTreeMap::new();
    let mut source = BTreeMap::new();
    let flat = outs.iter().find(|o| o.summary.role == Role::Flat);
    for (name, model) in &device.digits {
        let from_static = flat.and_then(|o| o.tracks.get(name)).and_then(|t| t.median_segments());
        match from_static {
            Some(s) => {
                segments.insert(*name, s);
                source.insert(*name, format!("static:{}", flat.map(|o| o.summary.name.as_str()).unwrap_or("")));
            }
            None => {
                segments.insert(*name, model.segments_for_hand(sf.hand_length_cm));
                source.insert(*name, "anthropometry".into());
                if DIGIT_MARKERS.iter().any(|(d, _)| d == name) {
                    warnings.push(format!(
                        "digit '{name}': no static (flat) trial with valid markers; segment lengths from hand length"
                    ));
                }
            }
        }
    }
    for (digit, _) in DIGIT_MARKERS {
        if !geometry.normals.contains_key(&digit) {
            warnings.push(format!("digit_planes has no '{digit}': its reference plane is H's XY plane"));
        }
    }
    if let Some(g) = &geometry.derived {
        warnings.push(format!(
            "{} derived from trials '{}' and '{}' (geometry.json; docs/hand_geometry.md)",
            g.derived.join(", "),
            g.flat_trial,
            g.mcp_trial
        ));
    }
    for o in &outs {
        warnings.extend(o.warnings.iter().cloned());
    }
    write_trial_tables(sf, tmp, &outs)?;
    // The device travels with the artifacts, so `sync` and the study find it from anywhere.
    let device_text = crate::files::read_to_string(device_file)?;
    crate::files::write_atomic(&tmp.join(artifacts::DEVICE_FILE), device_text.as_bytes())?;
    let mut inputs = BTreeMap::new();
    inputs.insert("subject.json".to_string(), crate::files::sha256_file(&sdir.join("subject.json"))?);
    inputs.insert("device".to_string(), crate::files::sha256_hex(device_text.as_bytes()));
    for (t, o) in sf.trials.iter().zip(&outs_files) {
        for f in [&t.exo, &t.mocap].into_iter().flatten().chain(o) {
            inputs.insert(f.display().to_string(), crate::files::sha256_file(&sdir.join(f))?);
        }
    }
    if let Some(s) = &sf.session {
        inputs.insert(s.xdf.display().to_string(), crate::files::sha256_file(&sdir.join(&s.xdf))?);
    }
    let summary = IngestSummary {
        provenance: artifacts::IngestProvenance {
            tool: format!("exocal {}", env!("CARGO_PKG_VERSION")),
            dataset: dataset_description(sdir.parent().unwrap_or(Path::new(""))),
            inputs_sha256: inputs,
        },
        subject: sf.subject.clone(),
        hand_length_cm: sf.hand_length_cm,
        hand_width_cm: sf.hand_width_cm,
        device: device.name.clone(),
        device_file: PathBuf::from(artifacts::DEVICE_FILE),
        segments_mm: segments,
        segments_source: source,
        trials: outs.into_iter().map(|o| o.summary).collect(),
        warnings,
    };
    if let Some(g) = &geometry.derived {
        crate::files::write_json(&artifacts::geometry_path(tmp), g)?;
    }
    crate::files::write_json(&artifacts::summary_path(tmp), &summary)?;
    Ok(summary)
}

/// The exo, mocap and (when recorded) mocap sync tables of each ingested trial, into `tmp`.
fn write_trial_tables(sf: &SubjectFile, tmp: &Path, outs: &[TrialOut]) -> Result<()> {
    for o in outs {
        let n = &o.summary.name;
        let meta = |kind: &str, units: &str| -> Vec<(String, String)> {
            vec![
                ("exocal.tool".into(), format!("exocal {}", env!("CARGO_PKG_VERSION"))),
                ("exocal.table".into(), kind.into()),
                ("exocal.subject".into(), sf.subject.clone()),
                ("exocal.trial".into(), n.clone()),
                ("exocal.units".into(), units.into()),
                ("exocal.nulls".into(), "null = not recorded (exo sync) or a mocap gap".into()),
            ]
        };
        o.exo.write(&artifacts::exo_path(tmp, n), &meta("exo", "time_s s; sync 0/1; *_deg degrees"))?;
        let mocap_units = "time_s s (mocap clock); *_deg degrees; *_mm millimetres (digit plane, from the base joint)";
        o.mocap.write(&artifacts::mocap_path(tmp, n), &meta("mocap", mocap_units))?;
        if let Some(s) = &o.sync {
            s.write(&artifacts::mocap_sync_path(tmp, n), &meta("mocap_sync", "time_s s (mocap clock); sync_v volts"))?;
        }
    }
    Ok(())
}

/// What a dataset is, for the report: its folder name, and for the digital twin (whose
/// `manifest.json` holds the cohort seed) that it is synthetic, with the seed.
fn dataset_description(dataset: &Path) -> String {
    let name = std::fs::canonicalize(dataset)
        .ok()
        .and_then(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .unwrap_or_else(|| dataset.display().to_string());
    let seed = std::fs::read_to_string(dataset.join("manifest.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("seed").and_then(serde_json::Value::as_u64));
    match seed {
        Some(seed) => format!(
            "the digital twin: synthetic subjects standing in for human recordings, cohort seed {seed} (dataset '{name}')"
        ),
        None => format!("recorded dataset '{name}'"),
    }
}

/// Check every sensor against the device's mechanical range (rows are 1-based data rows).
pub fn check_sensor_ranges(rec: &ExoRecording, device: &Device) -> Result<()> {
    for (name, readings) in &rec.digits {
        let model = device.digit(*name).map_err(|e| Error::invalid(&rec.path, e))?;
        for (i, s) in readings.iter().enumerate() {
            for (k, v) in s.to_vec(model.kind).into_iter().enumerate() {
                let (lo, hi) = model.sensor_range[k];
                if !model.sensor_in_range(k, v) {
                    return Err(Error::bad_input(
                        &rec.path,
                        format!(
                            "line {} (data row {}, time_s = {}), column '{name}_{}': {:.3}° is outside the device's mechanical range [{:.1}°, {:.1}°]",
                            i + 2,
                            i + 1,
                            rec.time_s[i],
                            model.sensors[k],
                            v.to_degrees(),
                            lo.to_degrees(),
                            hi.to_degrees()
                        ),
                    ));
                }
            }
        }
    }
    Ok(())
}

/// A trial's exo recording, read and checked as ingest reads it: schema, strictly
/// increasing time, finite values, every sensor within the device's mechanical range.
pub fn read_exo(t: &TrialEntry, sdir: &Path, device: &Device) -> Result<ExoRecording> {
    let Some(exo_file) = &t.exo else {
        return Err(Error::bad_input(
            sdir.join("subject.json"),
            format!("trial '{}': no exo file (its samples lie in the session)", t.name),
        ));
    };
    let exo_path = sdir.join(exo_file);
    if !exo_path.is_file() {
        return Err(Error::bad_input(&exo_path, format!("trial '{}': exo recording not found", t.name)));
    }
    let rec = ExoRecording::read(&exo_path, device)?;
    check_sensor_ranges(&rec, device)?;
    Ok(rec)
}

/// A trial's motion capture (C3D or a lab export, by extension), read and checked as
/// ingest reads it: a positive frame rate and at least one frame.
pub fn read_mocap(t: &TrialEntry, sdir: &Path) -> Result<MocapRecording> {
    let Some(mocap_file) = &t.mocap else {
        return Err(Error::bad_input(
            sdir.join("subject.json"),
            format!("trial '{}': no mocap file (its samples lie in the session)", t.name),
        ));
    };
    let mocap_path = sdir.join(mocap_file);
    if !mocap_path.is_file() {
        return Err(Error::bad_input(&mocap_path, format!("trial '{}': mocap recording not found", t.name)));
    }
    let rec = MocapRecording::read(&mocap_path)?;
    check_mocap(&rec, &mocap_path, rate_place(rec.format))?;
    Ok(rec)
}

/// A positive frame rate and at least one frame; `rate_key` says where the file keeps it.
fn check_mocap(rec: &MocapRecording, mocap_path: &Path, rate_key: &str) -> Result<()> {
    if !(rec.rate_hz > 0.0 && rec.rate_hz.is_finite()) {
        return Err(Error::bad_input(
            mocap_path,
            format!("{rate_key}: expected a positive frame rate, found {}", rec.rate_hz),
        ));
    }
    if rec.frames == 0 {
        return Err(Error::bad_input(mocap_path, "no frames"));
    }
    Ok(())
}

/// One of our markers (`ours`, e.g. `IDX_MCP`) in a trial's motion capture, through
/// `marker_map`: refused when missing or missing in more than half the frames, gaps of
/// at most [`MAX_FILL_FRAMES`] filled ([`mocap::fill_gaps`]); with its gap statistics.
pub fn marker_series(
    marker_map: &BTreeMap<String, String>,
    rec: &MocapRecording,
    mocap_path: &Path,
    ours: &str,
) -> Result<(Vec<Option<P3>>, GapStats)> {
    marker_series_in(marker_map, rec, mocap_path, labels_place(rec.format), ours)
}

/// [`marker_series`] with the place the labels are kept named by the caller.
pub fn marker_series_in(
    marker_map: &BTreeMap<String, String>,
    rec: &MocapRecording,
    mocap_path: &Path,
    labels_key: &str,
    ours: &str,
) -> Result<(Vec<Option<P3>>, GapStats)> {
    let label = marker_map.get(ours).map(String::as_str).unwrap_or(ours);
    let idx = rec.marker_index(label).ok_or_else(|| {
        let via = if label != ours { format!(" (label '{label}' via marker_map)") } else { String::new() };
        Error::bad_input(
            mocap_path,
            format!("{labels_key}: required marker '{ours}'{via} not found; the file has: {}", rec.labels.join(", ")),
        )
    })?;
    let mut s: Vec<Option<P3>> = (0..rec.frames).map(|f| rec.point(f, idx)).collect();
    let missing = s.iter().filter(|p| p.is_none()).count();
    if 2 * missing > rec.frames {
        return Err(Error::bad_input(
            mocap_path,
            format!(
                "marker '{ours}' (label '{label}'): missing in {missing} of {} frames; expected valid in at least half",
                rec.frames
            ),
        ));
    }
    let st = mocap::fill_gaps(&mut s, MAX_FILL_FRAMES);
    Ok((s, st))
}

/// A trial's recordings, read and checked, whatever they came from (per-trial files or
/// a session).
struct TrialRecordings {
    /// The files as `summary.json` names them (relative to the subject folder).
    exo_file: PathBuf,
    mocap_file: PathBuf,
    /// Where the exo and mocap samples came from, for messages.
    exo_path: PathBuf,
    mocap_path: PathBuf,
    exo: ExoRecording,
    mocap: MocapRecording,
    /// Mocap sample times \[s\], 0 at the first frame (a file: frame / rate).
    mocap_time_s: Vec<f64>,
    /// Mocap start − exo start from the shared clock of a session \[s\].
    lsl_offset_s: Option<f64>,
    /// Where the mocap keeps its marker labels, for messages.
    labels_key: &'static str,
    /// Files read beside the mocap file (a QTM `_a.tsv`), relative to the subject folder.
    mocap_sidecars: Vec<PathBuf>,
}

fn trial_from_files(t: &TrialEntry, sdir: &Path, device: &Device) -> Result<TrialRecordings> {
    let (Some(exo_file), Some(mocap_file)) = (&t.exo, &t.mocap) else {
        return Err(Error::bad_input(
            sdir.join("subject.json"),
            format!("trial '{}': needs `exo` and `mocap` files, or a `session`", t.name),
        ));
    };
    let exo = read_exo(t, sdir, device)?;
    let mocap = read_mocap(t, sdir)?;
    let rate = mocap.rate_hz;
    let mocap_time_s = (0..mocap.frames).map(|f| f as f64 / rate).collect();
    let mocap_sidecars = mocap
        .sidecars
        .iter()
        .map(|p| p.strip_prefix(sdir).map(Path::to_path_buf).unwrap_or_else(|_| p.clone()))
        .collect();
    Ok(TrialRecordings {
        exo_file: exo_file.clone(),
        mocap_file: mocap_file.clone(),
        exo_path: sdir.join(exo_file),
        mocap_path: sdir.join(mocap_file),
        labels_key: labels_place(mocap.format),
        exo,
        mocap,
        mocap_time_s,
        lsl_offset_s: None,
        mocap_sidecars,
    })
}

/// Where a session keeps its marker labels, for messages.
pub const SESSION_LABELS: &str = "desc/channels (<marker>_X|Y|Z)";

/// Trial `t` cut from session `s` between its `start_event` and `end_event`, the exo time
/// column labelled `time_label`.
pub fn cut_trial(s: &Session, t: &TrialEntry, time_label: &str) -> Result<SessionTrial> {
    let (Some(start), Some(end)) = (&t.start_event, &t.end_event) else {
        return Err(Error::bad_input(
            s.file(),
            format!("trial '{}': needs `start_event` and `end_event` in a session", t.name),
        ));
    };
    s.trial(&t.name, start, end, time_label)
}

/// A trial's exo samples cut from its session, read and checked as an exo CSV is
/// ([`read_exo`]): schema, strictly increasing time, finite values, mechanical ranges.
pub fn session_exo(
    s: &Session,
    t: &TrialEntry,
    columns: &[(String, Vec<f64>)],
    device: &Device,
) -> Result<ExoRecording> {
    let exo = ExoRecording::from_columns(&s.exo_name(&t.name), columns, device)?;
    check_sensor_ranges(&exo, device)?;
    Ok(exo)
}

/// A trial's mocap samples cut from its session, checked as a file is ([`read_mocap`]).
pub fn session_mocap(s: &Session, t: &TrialEntry, mocap: crate::formats::c3d::C3d) -> Result<MocapRecording> {
    let rec = MocapRecording::from_c3d(mocap);
    check_mocap(&rec, &s.mocap_name(&t.name), "nominal_srate")?;
    Ok(rec)
}

fn trial_from_session(s: &Session, t: &TrialEntry, device: &Device) -> Result<TrialRecordings> {
    let SessionTrial { exo_columns, mocap, mocap_time_s, lsl_offset_s } = cut_trial(s, t, device.time_label())?;
    let exo = session_exo(s, t, &exo_columns, device)?;
    let mocap = session_mocap(s, t, mocap)?;
    let file = s.file().to_path_buf();
    Ok(TrialRecordings {
        exo_file: file.clone(),
        mocap_file: file,
        exo_path: s.exo_name(&t.name),
        mocap_path: s.mocap_name(&t.name),
        exo,
        mocap,
        mocap_time_s,
        lsl_offset_s: Some(lsl_offset_s),
        labels_key: SESSION_LABELS,
        mocap_sidecars: Vec::new(),
    })
}

fn ingest_trial(
    sf: &SubjectFile,
    t: &TrialEntry,
    recordings: TrialRecordings,
    device: &Device,
    geometry: &Geometry,
    settings: &MocapSettings,
) -> Result<TrialOut> {
    let TrialRecordings {
        exo_file,
        mocap_file,
        exo_path,
        mocap_path,
        exo: rec,
        mocap: mocap_rec,
        mocap_time_s,
        lsl_offset_s,
        labels_key,
        mocap_sidecars,
    } = recordings;
    let mut warnings = Vec::new();
    if !rec.ignored.is_empty() {
        warnings.push(format!("{}: ignored columns {}", exo_path.display(), rec.ignored.join(", ")));
    }
    let mut exo = Table::default();
    exo.push_f64("time_s", rec.time_s.clone());
    // One schema for every subject: `sync` is always there, null when not recorded.
    exo.push_f64("sync", rec.sync.clone().unwrap_or_else(|| vec![f64::NAN; rec.time_s.len()]));
    for (name, readings) in &rec.digits {
        let model = device.digit(*name).map_err(|e| Error::invalid(&exo_path, e))?;
        for (k, sensor) in model.sensors.iter().enumerate() {
            let deg = readings.iter().map(|s| s.to_vec(model.kind)[k].to_degrees()).collect();
            exo.push_f64(format!("{name}_{sensor}_deg"), deg);
        }
    }

    let mut gaps: BTreeMap<String, GapStats> = BTreeMap::new();
    let mut series = |ours: &str| -> Result<Vec<Option<P3>>> {
        let (s, st) = marker_series_in(&sf.marker_map, &mocap_rec, &mocap_path, labels_key, ours)?;
        gaps.insert(ours.to_string(), st);
        Ok(s)
    };
    let hand: [Vec<Option<P3>>; 3] = [series(HAND_MARKERS[0])?, series(HAND_MARKERS[1])?, series(HAND_MARKERS[2])?];
    let mut setups = Vec::new();
    for (digit, names) in DIGIT_MARKERS {
        let psi0 = device.digit(digit).map_err(|e| Error::invalid(&mocap_path, e))?.psi0;
        let markers = [series(names[0])?, series(names[1])?, series(names[2])?, series(names[3])?];
        let reference_normal = geometry.normals.get(&digit).copied().unwrap_or_else(Vector3::z);
        setups.push(DigitSetup { digit, markers, reference_normal, psi0 });
    }
    let hand_model = geometry.hand_model;
    let tracks = mocap::track_trial(&hand_model, &hand, &setups, settings);

    let mut mocap_t = Table::default();
    let rate = mocap_rec.rate_hz;
    mocap_t.push_f64("time_s", mocap_time_s);
    let mut valid_frames = BTreeMap::new();
    let mut plane_fitted = BTreeMap::new();
    for (digit, tr) in &tracks {
        let model = device.digit(*digit).map_err(|e| Error::invalid(&mocap_path, e))?;
        let joints = artifacts::joint_columns(model);
        // A frame without a valid marker set is null in every column of the digit.
        let gap = |i: usize, v: f64| if tr.valid[i] { v } else { f64::NAN };
        for (k, j) in joints.iter().enumerate() {
            let deg = tr.theta.iter().enumerate().map(|(i, th)| gap(i, th[k].to_degrees())).collect();
            mocap_t.push_f64(format!("{digit}_{j}_deg"), deg);
        }
        mocap_t.push_f64(format!("{digit}_tip_x_mm"), tr.tip.iter().enumerate().map(|(i, p)| gap(i, p[0])).collect());
        mocap_t.push_f64(format!("{digit}_tip_y_mm"), tr.tip.iter().enumerate().map(|(i, p)| gap(i, p[1])).collect());
        let nv = tr.valid.iter().filter(|v| **v).count();
        valid_frames.insert(*digit, nv);
        plane_fitted.insert(*digit, tr.plane.map(|p| p.fitted).unwrap_or(false));
        if nv == 0 {
            warnings.push(format!("{}: digit '{digit}' has no valid frame", mocap_path.display()));
        }
    }
    let sync_label = sf.sync_channel.as_deref().unwrap_or(DEFAULT_SYNC_CHANNEL);
    let sync = match mocap_rec.analog_channel(sync_label) {
        Some(v) if mocap_rec.analog_rate_hz > 0.0 => {
            let v = v.to_vec();
            let mut s = Table::default();
            s.push_f64("time_s", (0..v.len()).map(|k| k as f64 / mocap_rec.analog_rate_hz).collect());
            s.push_f64("sync_v", v);
            Some(s)
        }
        _ => None,
    };
    let summary = TrialSummary {
        name: t.name.clone(),
        role: t.role,
        task: t.task,
        repetition: t.repetition,
        exo_file,
        mocap_file,
        exo_rows: rec.len(),
        exo_has_sync: rec.sync.is_some(),
        mocap_frames: mocap_rec.frames,
        mocap_rate_hz: rate,
        mocap_units: mocap_rec.units.clone(),
        mocap_has_sync: sync.is_some(),
        lsl_offset_s,
        valid_frames,
        plane_fitted,
        gaps,
    };
    Ok(TrialOut { summary, exo, mocap: mocap_t, sync, tracks, warnings, mocap_sidecars })
}

/// Where a format keeps its marker labels, for messages.
pub fn labels_place(f: MocapFormat) -> &'static str {
    match f {
        MocapFormat::C3d => "POINT:LABELS",
        MocapFormat::QtmTsv => "MARKER_NAMES",
        MocapFormat::Trc => "line 4 (marker labels)",
        MocapFormat::NexusCsv => "Trajectories",
    }
}

/// Where a format keeps its frame rate, for messages.
fn rate_place(f: MocapFormat) -> &'static str {
    match f {
        MocapFormat::C3d => "POINT:RATE",
        MocapFormat::QtmTsv => "FREQUENCY",
        MocapFormat::Trc => "DataRate",
        MocapFormat::NexusCsv => "Trajectories rate",
    }
}
