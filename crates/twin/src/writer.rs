//! Writing the twin's dataset (docs/formats.md §7 `exocal simulate`): per subject `subject.json`,
//! `exo/*.csv`, `mocap/*.c3d` (or the lab format of [`DatasetFormat`]; as
//! [`DatasetFormat::Xdf`], one `session.xdf`: the `xdf` module), `truth/*`, and `DIR/manifest.json` (every file written,
//! relative path with `/`, size and SHA-256, sorted by path). Each file goes through a
//! temporary sibling and a rename (`AtomicFile`), so nothing is ever half-written.

use super::cohort::Cohort;
use super::exports::{write_mocap, DatasetFormat};
use super::mocap::MARKERS;
use super::trajectories::JOINTS;
use super::{xdf, SubjectOut, TrialOut, DIGITS};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::recording::{push_f64, write_exo_csv};
use crate::formats::subject_file::{SessionEntry, TrialEntry};
use crate::model::Digit;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One line of the manifest.
#[derive(Clone, Debug, Serialize, PartialEq, Eq)]
pub struct ManifestEntry {
    /// Path relative to the output folder, `/`-separated.
    pub path: String,
    pub bytes: u64,
    /// Lower-case hex SHA-256 of the contents.
    pub sha256: String,
}

#[derive(Serialize)]
struct Manifest<'a> {
    seed: u64,
    files: &'a [ManifestEntry],
}

/// What `simulate` did.
#[derive(Clone, Debug)]
pub struct SimulationSummary {
    pub subjects: usize,
    /// Files written, manifest excluded.
    pub files: usize,
    /// Their total size \[bytes\].
    pub bytes: u64,
    /// Re-donnings per subject.
    pub redraws: Vec<(String, u32)>,
}

#[derive(Serialize)]
struct Plane {
    origin_mm: [f64; 3],
    x_axis: [f64; 3],
    y_axis: [f64; 3],
    tilt_about_x_deg: f64,
}

#[derive(Serialize)]
struct SubjectMeta {
    subject: String,
    hand_length_cm: f64,
    hand_width_cm: f64,
    device: String,
    marker_map: BTreeMap<String, String>,
    hand_markers_mm: BTreeMap<String, [f64; 3]>,
    digit_planes: BTreeMap<Digit, Plane>,
    skin_offset_mm: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    session: Option<SessionEntry>,
    trials: Vec<TrialEntry>,
    /// The extended protocol's new phases (exo only; docs/twin.md §5.8), absent otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    calibration_phases: Vec<PhaseEntry>,
}

#[derive(Serialize)]
struct PhaseEntry {
    name: String,
    candidate: String,
    exo: String,
}

/// One digit in a trial's `truth/<trial>.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DigitTruth {
    /// The true virtual links during the trial \[mm\].
    pub links_mm: Vec<f64>,
    pub segments_mm: [f64; 3],
    /// Links at donning, before slippage \[mm\].
    pub donning_links_mm: Vec<f64>,
}

/// A trial's `truth/<trial>.json`: what the twin drew for it. For tests and the labelled
/// self-check (`exocal twin-check`) only; no pipeline stage reads it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialTruth {
    pub device: String,
    pub subject: String,
    pub trial: String,
    pub mocap_offset_s: f64,
    pub ttl_exo_time_s: Option<f64>,
    pub redraws: u32,
    pub flat_pose_deg: [f64; 7],
    pub digits: BTreeMap<Digit, DigitTruth>,
}

impl TrialTruth {
    /// Reads `DATASET/<subject>/truth/<trial>.json`; errors name the file.
    pub fn load(dataset: &Path, subject: &str, trial: &str) -> Result<TrialTruth> {
        crate::files::load_json(&dataset.join(subject).join("truth").join(format!("{trial}.json")))
    }
}

fn json_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    let mut b = serde_json::to_vec_pretty(v).expect("twin metadata serialises");
    b.push(b'\n');
    b
}

fn subject_meta(cohort: &Cohort, device: &Device, s: &SubjectOut, format: DatasetFormat) -> SubjectMeta {
    let xdf = format == DatasetFormat::Xdf;
    let m = &cohort.spec.markers;
    let tau = m.thumb_plane_tilt_deg.to_radians();
    let flat_plane = |z: f64| Plane {
        origin_mm: [0.0, 0.0, z],
        x_axis: [1.0, 0.0, 0.0],
        y_axis: [0.0, 1.0, 0.0],
        tilt_about_x_deg: 0.0,
    };
    let mut digit_planes = BTreeMap::new();
    digit_planes.insert(Digit::Index, flat_plane(m.index_plane_z_mm));
    digit_planes.insert(Digit::Middle, flat_plane(m.middle_plane_z_mm));
    digit_planes.insert(
        Digit::Thumb,
        Plane {
            origin_mm: m.thumb_cmc_mm,
            x_axis: [1.0, 0.0, 0.0],
            y_axis: [0.0, tau.cos(), tau.sin()],
            tilt_about_x_deg: m.thumb_plane_tilt_deg,
        },
    );
    SubjectMeta {
        subject: s.spec.id.clone(),
        hand_length_cm: s.spec.hand_length_cm,
        hand_width_cm: s.spec.hand_width_cm,
        device: device.name.clone(),
        marker_map: MARKERS
            .iter()
            .map(|n| (n.to_string(), format.label(&s.spec.id, &format!("{}{n}", m.label_prefix))))
            .collect(),
        hand_markers_mm: [("HAND_O", m.hand_o_mm), ("HAND_X", m.hand_x_mm), ("HAND_Y", m.hand_y_mm)]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect(),
        digit_planes,
        skin_offset_mm: m.skin_offset_mm,
        session: xdf.then(|| SessionEntry {
            xdf: xdf::SESSION_FILE.into(),
            exo_stream: xdf::EXO_STREAM.into(),
            mocap_stream: xdf::MOCAP_STREAM.into(),
            events_stream: xdf::EVENTS_STREAM.into(),
        }),
        trials: s
            .trials
            .iter()
            .map(|t| {
                let n = &t.plan.name;
                TrialEntry {
                    name: n.clone(),
                    role: t.plan.role,
                    task: t.plan.task,
                    repetition: t.plan.repetition as usize,
                    exo: (!xdf).then(|| format!("exo/{n}.csv").into()),
                    mocap: format.mocap().map(|m| format!("mocap/{n}.{}", m.extension()).into()),
                    start_event: xdf.then(|| xdf::start_event(n)),
                    end_event: xdf.then(|| xdf::end_event(n)),
                }
            })
            .collect(),
        calibration_phases: s
            .phases
            .iter()
            .map(|p| PhaseEntry { name: p.name.clone(), candidate: p.name.clone(), exo: format!("exo/{}.csv", p.name) })
            .collect(),
    }
}

fn trial_truth(device: &Device, s: &SubjectOut, t: &TrialOut, exo_hz: f64) -> TrialTruth {
    TrialTruth {
        device: device.name.clone(),
        subject: s.spec.id.clone(),
        trial: t.plan.name.clone(),
        mocap_offset_s: t.timing.offset_s,
        ttl_exo_time_s: t.timing.ttl.map(|(row, _)| row as f64 / exo_hz),
        redraws: s.redraws,
        flat_pose_deg: t.plan.flat.map(f64::to_degrees),
        digits: DIGITS
            .iter()
            .enumerate()
            .map(|(d, name)| {
                (
                    *name,
                    DigitTruth {
                        links_mm: t.links_mm[d].clone(),
                        segments_mm: s.truth[d].segments_mm,
                        donning_links_mm: s.truth[d].links_mm.clone(),
                    },
                )
            })
            .collect(),
    }
}

fn angles_csv(t: &TrialOut) -> Vec<u8> {
    pose_csv(&t.time_s, &t.angles)
}

fn pose_csv(time_s: &[f64], angles: &[super::trajectories::Pose]) -> Vec<u8> {
    let mut b = Vec::with_capacity(angles.len() * 100);
    b.extend_from_slice(b"time_s");
    for j in JOINTS {
        b.extend_from_slice(format!(",{j}_deg").as_bytes());
    }
    b.push(b'\n');
    for (time, pose) in time_s.iter().zip(angles) {
        push_f64(&mut b, *time);
        for v in pose {
            b.push(b',');
            push_f64(&mut b, v.to_degrees());
        }
        b.push(b'\n');
    }
    b
}

/// Write one subject's files; returns their paths relative to `out`.
fn write_subject(
    cohort: &Cohort,
    device: &Device,
    s: &SubjectOut,
    out: &Path,
    format: DatasetFormat,
) -> Result<Vec<String>> {
    let id = &s.spec.id;
    let dir = out.join(id);
    let mut written = Vec::new();
    let mut put = |rel: String, bytes: &[u8]| -> Result<()> {
        crate::files::write_atomic(&dir.join(&rel), bytes)?;
        written.push(format!("{id}/{rel}"));
        Ok(())
    };
    put("subject.json".into(), &json_bytes(&subject_meta(cohort, device, s, format)))?;
    if format == DatasetFormat::Xdf {
        let bytes = xdf::session_bytes(s, device, &dir.join(xdf::SESSION_FILE).display().to_string())?;
        put(xdf::SESSION_FILE.into(), &bytes)?;
    }
    let mut mocap_files = Vec::new();
    for t in &s.trials {
        let name = &t.plan.name;
        if format != DatasetFormat::Xdf {
            let digits: Vec<(Digit, crate::model::DigitKind, &[crate::model::Sensors])> =
                DIGITS.iter().enumerate().map(|(d, n)| (*n, device.digits[n].kind, t.readings[d].as_slice())).collect();
            write_exo_csv(&dir.join(format!("exo/{name}.csv")), &t.time_s, t.sync.as_deref(), &digits, device)?;
            mocap_files.extend(write_mocap(&t.mocap, id, &dir, &format!("mocap/{name}"), format)?);
        }
        put(format!("truth/{name}.json"), &json_bytes(&trial_truth(device, s, t, cohort.spec.streams.exo_hz)))?;
        put(format!("truth/{name}_angles.csv"), &angles_csv(t))?;
    }
    for p in &s.phases {
        let digits: Vec<(Digit, crate::model::DigitKind, &[crate::model::Sensors])> =
            DIGITS.iter().enumerate().map(|(d, n)| (*n, device.digits[n].kind, p.readings[d].as_slice())).collect();
        write_exo_csv(&dir.join(format!("exo/{}.csv", p.name)), &p.time_s, None, &digits, device)?;
        put(format!("truth/{}_angles.csv", p.name), &pose_csv(&p.time_s, &p.angles))?;
    }
    for p in &s.phases {
        written.push(format!("{id}/exo/{}.csv", p.name));
    }
    for t in s.trials.iter().filter(|_| format != DatasetFormat::Xdf) {
        written.push(format!("{id}/exo/{}.csv", t.plan.name));
    }
    for f in mocap_files {
        written.push(format!("{id}/{f}"));
    }
    Ok(written)
}

/// Hash one written file.
fn entry(out: &Path, rel: &str) -> Result<ManifestEntry> {
    let path = out.join(rel);
    let bytes = std::fs::read(&path).map_err(|e| Error::io(&path, e))?;
    let sha256 = crate::files::sha256_hex(&bytes);
    Ok(ManifestEntry { path: rel.to_string(), bytes: bytes.len() as u64, sha256 })
}

/// Write every subject (in parallel, its mocap recordings in `format`) and the manifest.
pub fn write_all(
    cohort: &Cohort,
    device: &Device,
    subjects: &[SubjectOut],
    out: &Path,
    format: DatasetFormat,
) -> Result<SimulationSummary> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let lists: Vec<Result<Vec<String>>> =
        subjects.par_iter().map(|s| write_subject(cohort, device, s, out, format)).collect();
    let mut rels = Vec::new();
    for l in lists {
        rels.extend(l?);
    }
    rels.sort();
    let entries: Vec<Result<ManifestEntry>> = rels.par_iter().map(|r| entry(out, r)).collect();
    let entries: Vec<ManifestEntry> = entries.into_iter().collect::<Result<_>>()?;
    crate::files::write_atomic(
        &out.join("manifest.json"),
        &json_bytes(&Manifest { seed: cohort.spec.seed, files: &entries }),
    )?;
    Ok(SimulationSummary {
        subjects: subjects.len(),
        files: entries.len(),
        bytes: entries.iter().map(|e| e.bytes).sum(),
        redraws: subjects.iter().map(|s| (s.spec.id.clone(), s.redraws)).collect(),
    })
}
