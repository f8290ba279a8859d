//! The digital twin (docs/twin.md §5, docs/formats.md §7 `exocal simulate`): a deterministic simulator of the
//! whole experiment — a cohort of hands wearing the exoskeleton, recorded by the exo
//! (CSV, §7) and by motion capture (C3D, §6), with the errors the model does not know.
//!
//! Files ([`cohort`] the cohort TOML, [`trajectories`] protocol and true motion with error
//! sources 1–2, [`pinch`] the pinch pose where the true tips meet, [`errors`] true hand,
//! donning and error sources 3–6, [`mocap`] markers and the sync channel, `writer` files and
//! manifest):
//!
//! ```text
//! DIR/manifest.json                      every file written: path, bytes, SHA-256 (sorted)
//! DIR/<subject>/subject.json             what a lab writes: hand size, device, marker map,
//!                                        marker placement, digit planes, trial list
//! DIR/<subject>/exo/<trial>.csv          docs/formats.md §7 exo recording (`sync` column unless the
//!                                        subject has no sync line)
//! DIR/<subject>/mocap/<trial>.c3d        markers \[mm\] + analog SYNC \[V\]
//! DIR/<subject>/truth/<trial>.json       tests only: mocap_offset_s, true links and
//!                                        segments per digit, redraws
//! DIR/<subject>/truth/<trial>_angles.csv tests only: true joint angles at the exo samples
//! ```
//! No pipeline stage may read `truth/`.
//!
//! # Determinism
//! Every draw comes from a ChaCha8 generator whose 32-byte seed is
//! (cohort seed, subject index, stream, trial·digit, donning attempt), one stream per
//! purpose ([`Stream`]). Subjects are therefore independent of each other and of the
//! thread count (rayon, collected in input order), and turning one error source off
//! leaves every other draw unchanged (the tests rely on this). Same seed → byte-identical
//! files.
//!
//! # Modelling choices where docs/twin.md is silent
//! - Segment lengths: each of L1, L2, L3 of each digit gets its own (1 + N(0, 0.04)) draw.
//!   Middle finger: its own segments, links and errors, recorded in every exo CSV, no markers.
//! - y2 uses the same model (14 mm × HW/84 mm + N(0, 0.8 mm)) for every digit.
//! - Flat offsets (source 1) are drawn independently for index and middle; the true flat
//!   pose is the start and rest pose of every trial.
//! - Trajectories: each cycle is a minimum-jerk flex then extend with the peak at its
//!   middle, filling the whole cycle (φ2: 3 equal cycles of 8/3 s; task: one 4 s cycle);
//!   peaks drawn uniformly per cycle and digit (φ2) or per repetition (tasks). In
//!   `index_mcp` the PIP stays at its flat value (no co-flexion outside φ2). Digits not
//!   asked to move stay in their flat pose. The hand motion in the lab is its own draw per
//!   trial.
//! - Co-flexion (source 2): per φ2 cycle the distal joint's peak is `ratio·A_MCP + N(0, 1°)`,
//!   so the PIP (IP) follows `ratio × MCP flexion` plus a per-cycle deviation that rises and
//!   falls with the motion (a smooth joint, not per-sample jitter). Also for the middle finger.
//! - Tilting (source 3): `gain × (MCP − flat MCP)`, so it vanishes in the flat trial, plus
//!   N(0, 0.5°) white noise on δ2 (δ2') in every sample of every trial.
//! - Compression (source 4) uses the absolute true MCP angle, `c1 − 1.5·sin(θ_MCP)`.
//! - Sensor noise and quantisation (source 5) act on all 4 (5) channels of every digit,
//!   noise first, then `q·round(x/q)` in degrees, q = 360°/4096. A device that records raw
//!   counts (its `[exo_channels]`, docs/twin.md §5.9) sets q to its `degrees_per_count`,
//!   rounds even with source 5 off, and its recordings are written in whole counts under
//!   its labels.
//! - Slippage (source 6): recording order is flat, mcp_flexion, thumb_flex_r1..6,
//!   index_mcp_r1..6, index_mcp_pip_r1..6, pinch; the first step comes before thumb_flex_r1,
//!   independent steps per digit (the pinch gets one more step).
//! - Pinch ([`pinch`]): recorded last so that every earlier trial keeps its index in the
//!   per-trial streams; its index MCP comes from its own stream ([`Stream::Pinch`]). Its
//!   poses count for the donning's reachability like every other trial's.
//! - Redraws: a donning (links and slippage walk, all three digits together) is drawn
//!   again when any exo sample of any trial cannot close (inverse refuses) or a reading
//!   falls outside the sensor's mechanical range (ingest would reject the file). Readings
//!   are written in the sensor's own range (`sensor_range_deg` of the device file), not
//!   wrapped to (−180°, 180°]: a δ1 of 190° is written as 190°, not −170°.
//! - Streams: the exo records `round(duration·500)` samples at `i/500 s`. The mocap starts
//!   at D ~ U(0.2, 2.0) s (own draw per trial) and records until the last exo sample, so
//!   it misses the first D seconds of every trial. The TTL target `D + U(0.3, 0.8) s` is
//!   rounded up to the next exo sample; the pulse lasts `round(0.1·500)` exo samples. The
//!   analog rise is centred on the edge (2.5 V crossing = edge).
//! - Markers: see [`mocap`]. Gaps by a Poisson count per marker (0.1/s hand and index,
//!   0.3/s thumb), lengths uniform in 3–30 frames.
//! - `subject.json` names the device by its `name` (the lab's metadata does not know the
//!   path on the reader's disk).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_artifacts as artifacts;
use exocal_core::device;
use exocal_core::error;
use exocal_core::exo_channels;
use exocal_core::files;
use exocal_core::geometry;
use exocal_core::model;
use exocal_core::progress;
use exocal_core::protocol;
use exocal_formats as formats;

pub mod cohort;
pub mod errors;
pub mod exports;
pub mod extended;
pub mod mocap;
pub mod pinch;
pub mod trajectories;
mod writer;
pub mod xdf;

#[cfg(test)]
mod tests;

use crate::device::Device;
use crate::error::{Error, Result};
use crate::exo_channels::ChannelUnit;
use crate::formats::c3d::C3d;
use crate::model::{Digit, DigitModel, Sensors};
use cohort::{Cohort, CohortSpec, SubjectSpec};
use errors::{ReadingModel, TrueDigit, Unreachable};
pub use exports::DatasetFormat;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::Path;
use trajectories::{uniform, Pose, TrialPlan, INDEX, MIDDLE, THUMB};

pub use writer::{DigitTruth, ManifestEntry, SimulationSummary, TrialTruth};

/// The digits the twin simulates, in column order.
pub const DIGITS: [Digit; 3] = [Digit::Index, Digit::Middle, Digit::Thumb];

/// One random stream per purpose (the third part of every generator seed).
#[derive(Clone, Copy, Debug)]
#[repr(u64)]
pub enum Stream {
    Anatomy = 1,
    FlatPose = 2,
    Amplitudes = 3,
    Coflexion = 4,
    Donning = 5,
    Slippage = 6,
    Tilt = 7,
    SensorNoise = 8,
    Timing = 9,
    LabMotion = 10,
    MarkerNoise = 11,
    Gaps = 12,
    Analog = 13,
    /// The pinch trial's index MCP (its own stream, so that adding the pinch left every
    /// other draw unchanged).
    Pinch = 14,
    /// The extended protocol's new phases (docs/twin.md §5.8), each its own stream so that
    /// every paper trial's draws are unchanged: peaks, held-joint drift, strap slip, tremor.
    ExtendedAmplitudes = 15,
    ExtendedDrift = 16,
    ExtendedSlip = 17,
    ExtendedTremor = 18,
}

/// The generator of one stream: seed bytes = (seed, subject, stream, item, attempt).
pub fn stream_rng(seed: u64, subject: usize, stream: Stream, item: u32, attempt: u32) -> ChaCha8Rng {
    let mut s = [0u8; 32];
    s[0..8].copy_from_slice(&seed.to_le_bytes());
    s[8..16].copy_from_slice(&(subject as u64).to_le_bytes());
    s[16..24].copy_from_slice(&(stream as u64).to_le_bytes());
    s[24..28].copy_from_slice(&item.to_le_bytes());
    s[28..32].copy_from_slice(&attempt.to_le_bytes());
    ChaCha8Rng::from_seed(s)
}

/// The step \[deg\] of a device that records raw counts (`[exo_channels]` with unit
/// counts): the twin's readings are whole counts of it (docs/twin.md §5.9).
pub fn count_step_deg(device: &Device) -> Option<f64> {
    match device.exo_channels.as_ref()?.unit {
        ChannelUnit::Counts { degrees_per_count } => Some(degrees_per_count),
        ChannelUnit::Degrees => None,
    }
}

/// The three digit models of the device, in [`DIGITS`] order (their kinds are the
/// digits' own: [`Device::from_spec`] checks them).
pub fn digit_models<'a>(device: &'a Device, device_path: &Path) -> Result<[&'a DigitModel; 3]> {
    let mut out = Vec::new();
    for name in DIGITS {
        let m = device
            .digit(name)
            .map_err(|m| Error::bad_input(device_path, format!("the twin needs digit '{name}': {m}")))?;
        out.push(m);
    }
    Ok([out[0], out[1], out[2]])
}

/// Timing of one trial: exo samples, mocap start, TTL.
#[derive(Clone, Debug)]
pub struct Timing {
    /// Number of exo samples.
    pub n: usize,
    /// Mocap start minus exo start \[s\].
    pub offset_s: f64,
    /// Exo row where the TTL goes high, and its length in rows (sync subjects).
    pub ttl: Option<(usize, usize)>,
}

/// Everything simulated for one trial.
pub struct TrialOut {
    pub plan: TrialPlan,
    pub timing: Timing,
    /// Exo sample times \[s\].
    pub time_s: Vec<f64>,
    /// The `sync` column (sync subjects).
    pub sync: Option<Vec<f64>>,
    /// Exo readings \[rad\] per digit, [`DIGITS`] order.
    pub readings: [Vec<Sensors>; 3],
    /// True joint angles at the exo samples \[rad\].
    pub angles: Vec<Pose>,
    /// True links of this trial (slippage applied, before compression) per digit \[mm\].
    pub links_mm: [Vec<f64>; 3],
    pub mocap: C3d,
}

/// Everything simulated for one subject.
pub struct SubjectOut {
    pub spec: SubjectSpec,
    pub has_sync: bool,
    /// Re-donnings needed before every pose could be reached.
    pub redraws: u32,
    /// The true hand and donning per digit (links at donning).
    pub truth: [TrueDigit; 3],
    pub trials: Vec<TrialOut>,
    /// The extended protocol's new phases (docs/twin.md §5.8; empty with `protocol = "paper"`).
    pub phases: Vec<extended::PhaseOut>,
}

/// Who is simulated: the cohort, the subject's index in it and the device's three digits
/// (index, middle, thumb).
struct Wearer<'a> {
    spec: &'a CohortSpec,
    subject: usize,
    models: &'a [&'a DigitModel; 3],
    /// The device's count step \[deg\] when it records raw counts ([`count_step_deg`]).
    count_step_deg: Option<f64>,
}

/// One digit per stream of a trial: its readings and the poses they were taken at.
type TrialStreams = ([Vec<Sensors>; 3], Vec<Pose>);

/// Exo stream of one trial (`n` samples) for one donning (`links`, `l2` per digit); `Err`
/// when the donning cannot reach a pose.
fn exo_trial(
    wearer: &Wearer<'_>,
    trial_index: usize,
    plan: &TrialPlan,
    links: &[Vec<f64>; 3],
    l2: [f64; 3],
    n: usize,
) -> std::result::Result<TrialStreams, (String, Unreachable)> {
    let Wearer { spec, subject, models, count_step_deg } = *wearer;
    let seed = spec.seed;
    let rate = spec.streams.exo_hz;
    let mut readings: [Vec<Sensors>; 3] = Default::default();
    let angles: Vec<Pose> = (0..n).map(|i| plan.pose(i as f64 / rate)).collect();
    for d in 0..3 {
        let item = (trial_index * 3 + d) as u32;
        let mut tilt = stream_rng(seed, subject, Stream::Tilt, item, 0);
        let mut noise = stream_rng(seed, subject, Stream::SensorNoise, item, 0);
        let rm = ReadingModel { spec, model: models[d], links: links[d].clone(), l2: l2[d], count_step_deg };
        let mut out = Vec::with_capacity(n);
        for (i, pose) in angles.iter().enumerate() {
            let flex = plan.mcp_flexion(pose)[d];
            let theta: Vec<f64> = match d {
                0 => INDEX.iter().map(|&j| pose[j]).collect(),
                1 => MIDDLE.iter().map(|&j| pose[j]).collect(),
                _ => THUMB.iter().map(|&j| pose[j]).collect(),
            };
            let r = rm
                .reading(&theta, flex, &mut tilt, &mut noise)
                .map_err(|u| (format!("{} sample {i} digit {}", plan.name, DIGITS[d]), u))?;
            out.push(r);
        }
        readings[d] = out;
    }
    Ok((readings, angles))
}

/// Why one subject of a cohort cannot be simulated; [`simulate_cohort`] converts it into
/// [`Error::Invalid`] naming the cohort file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("subject {subject}: {reason}")]
pub struct SimulationError {
    pub subject: String,
    #[source]
    pub reason: TwinError,
}

/// What in a subject's draw makes the protocol impossible.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TwinError {
    /// The pinch trial's tips cannot meet for any index MCP tried (docs/twin.md §5).
    #[error(
        "the pinch: the true thumb and index tips cannot meet (index segments {index_segments_mm:?} mm, thumb {thumb_segments_mm:?} mm) for an index MCP in {index_mcp_deg:?}° or 0–40° above flat"
    )]
    PinchUnreachable { index_segments_mm: [f64; 3], thumb_segments_mm: [f64; 3], index_mcp_deg: [f64; 2] },
    /// Every donning redraw leaves some protocol pose out of reach.
    #[error("none of {donnings} donnings reaches every protocol pose (last: {last_failure}); check [donning] and the device")]
    NoDonning { donnings: u32, last_failure: String },
    /// An extended-protocol phase cannot be reached by a digit even at the flat pose.
    #[error("phase {phase} digit {digit}: the donning cannot close even at the flat pose")]
    PhaseUnreachable { phase: String, digit: String },
}

/// The clocks of each planned trial (docs/twin.md): its exo rows, the mocap's start
/// offset and, when the subject records sync, the TTL pulse's first row and length.
fn trial_timings(spec: &CohortSpec, subject: usize, has_sync: bool, plans: &[TrialPlan]) -> Vec<Timing> {
    let (seed, st) = (spec.seed, &spec.streams);
    plans
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let mut r = stream_rng(seed, subject, Stream::Timing, k as u32, 0);
            let n = (p.duration_s * st.exo_hz).round() as usize;
            let offset_s = uniform(&mut r, st.mocap_delay_s);
            let target = offset_s + uniform(&mut r, st.sync_after_mocap_s);
            let row = (target * st.exo_hz - 1e-9).ceil().max(0.0) as usize;
            let len = ((st.sync_pulse_s * st.exo_hz).round() as usize).max(1);
            Timing { n, offset_s, ttl: has_sync.then_some((row, len)) }
        })
        .collect()
}

/// Donning `attempt` of a subject (docs/twin.md): each digit's true links (drawn for
/// its segments and the hand width) and its strap slippage walk over the planned trials.
fn draw_donning(
    spec: &CohortSpec,
    models: &[&DigitModel; 3],
    segments: &[[f64; 3]; 3],
    hand_width_cm: f64,
    subject: usize,
    attempt: u32,
    plans: &[TrialPlan],
) -> ([TrueDigit; 3], Vec<Vec<[f64; 2]>>) {
    let seed = spec.seed;
    let mut rd = stream_rng(seed, subject, Stream::Donning, 0, attempt);
    let truth: [TrueDigit; 3] = std::array::from_fn(|d| TrueDigit {
        segments_mm: segments[d],
        links_mm: errors::draw_links(spec, models[d], &segments[d], hand_width_cm, &mut rd),
    });
    let walks: Vec<Vec<[f64; 2]>> = (0..3)
        .map(|d| {
            errors::slippage_walk(
                spec,
                &plans.iter().map(|p| p.task).collect::<Vec<_>>(),
                &mut stream_rng(seed, subject, Stream::Slippage, d as u32, attempt),
            )
        })
        .collect();
    (truth, walks)
}

/// Simulate one subject (index into the cohort's subject list) in memory.
///
/// `count_step_deg`: the device's count step when it records raw counts
/// ([`count_step_deg`]; docs/twin.md §5.9), else `None`.
pub fn simulate_subject(
    cohort: &Cohort,
    models: &[&DigitModel; 3],
    count_step_deg: Option<f64>,
    subject: usize,
) -> std::result::Result<SubjectOut, SimulationError> {
    let spec = &cohort.spec;
    let seed = spec.seed;
    let s = &spec.subjects[subject];
    let has_sync = cohort.has_sync(&s.id);
    let a = &spec.anthropometry;
    let mut rng = stream_rng(seed, subject, Stream::Anatomy, 0, 0);
    let segments =
        [a.index, a.middle, a.thumb].map(|r| errors::draw_segments(&r, s.hand_length_cm, a.variation_sd, &mut rng));
    let flat = trajectories::flat_pose(spec, &mut stream_rng(seed, subject, Stream::FlatPose, 0, 0));
    let mut plans = trajectories::plan_trials(
        spec,
        flat,
        &mut stream_rng(seed, subject, Stream::Amplitudes, 0, 0),
        &mut stream_rng(seed, subject, Stream::Coflexion, 0, 0),
    );
    if spec.trajectories.pinch.enabled {
        // Recorded last, so every earlier trial keeps its index in the per-trial streams.
        plans.push(
            pinch::plan(
                spec,
                flat,
                (models[0], models[2]),
                (&segments[0], &segments[2]),
                &mut stream_rng(seed, subject, Stream::Pinch, 0, 0),
            )
            .map_err(|reason| SimulationError { subject: s.id.clone(), reason })?,
        );
    }
    let st = &spec.streams;
    let timings = trial_timings(spec, subject, has_sync, &plans);
    let l2 = [segments[0][1], segments[1][1], segments[2][1]];
    let max = spec.donning.max_redraws;
    let mut last_failure = String::new();
    for attempt in 0..=max {
        let (truth, walks) = draw_donning(spec, models, &segments, s.hand_width_cm, subject, attempt, &plans);
        let mut trials = Vec::with_capacity(plans.len());
        let mut failed = None;
        for (k, plan) in plans.iter().enumerate() {
            let links: [Vec<f64>; 3] = std::array::from_fn(|d| {
                let mut l = truth[d].links_mm.clone();
                l[0] += walks[d][k][0];
                l[1] += walks[d][k][1];
                l
            });
            match exo_trial(&Wearer { spec, subject, models, count_step_deg }, k, plan, &links, l2, timings[k].n) {
                Ok((readings, angles)) => trials.push((readings, angles, links)),
                Err(e) => {
                    failed = Some(e);
                    break;
                }
            }
        }
        if let Some((at, why)) = failed {
            last_failure = format!("{at}: {why:?}");
            continue;
        }
        // This donning reaches every pose: add time, sync and mocap.
        let trials = trials
            .into_iter()
            .zip(plans.iter().zip(&timings))
            .enumerate()
            .map(|(k, ((readings, angles, links), (plan, timing)))| {
                let time_s: Vec<f64> = (0..timing.n).map(|i| i as f64 / st.exo_hz).collect();
                let sync = timing.ttl.map(|(row, len)| {
                    (0..timing.n).map(|i| if i >= row && i < row + len { 1.0 } else { 0.0 }).collect()
                });
                let item = k as u32;
                let inp = mocap::MocapInput {
                    spec,
                    plan,
                    index: models[0],
                    thumb: models[2],
                    true_index: &truth[0],
                    true_thumb: &truth[2],
                    offset_s: timing.offset_s,
                    exo_end_s: (timing.n.max(1) - 1) as f64 / st.exo_hz,
                    ttl_exo_s: timing.ttl.map(|(row, _)| row as f64 / st.exo_hz),
                    pulse_s: timing.ttl.map(|(_, len)| len as f64 / st.exo_hz).unwrap_or(0.0),
                };
                let mocap = mocap::simulate(
                    &inp,
                    &mut stream_rng(seed, subject, Stream::LabMotion, item, 0),
                    &mut stream_rng(seed, subject, Stream::MarkerNoise, item, 0),
                    &mut stream_rng(seed, subject, Stream::Gaps, item, 0),
                    &mut stream_rng(seed, subject, Stream::Analog, item, 0),
                );
                TrialOut {
                    plan: plan.clone(),
                    timing: timing.clone(),
                    time_s,
                    sync,
                    readings,
                    angles,
                    links_mm: links,
                    mocap,
                }
            })
            .collect();
        let mut out = SubjectOut { spec: s.clone(), has_sync, redraws: attempt, truth, trials, phases: vec![] };
        if spec.protocol == cohort::Protocol::Extended {
            out.phases = extended::simulate_phases(spec, models, count_step_deg, subject, &out)
                .map_err(|reason| SimulationError { subject: s.id.clone(), reason })?;
        }
        return Ok(out);
    }
    Err(SimulationError { subject: s.id.clone(), reason: TwinError::NoDonning { donnings: max + 1, last_failure } })
}

/// Simulate every subject of a checked cohort in memory (parallel, in subject order).
pub fn simulate_cohort(cohort: &Cohort, device: &Device) -> Result<Vec<SubjectOut>> {
    let models = digit_models(device, &cohort.device_path)?;
    let bar = crate::progress::bar(cohort.spec.subjects.len() as u64, "simulate", "subjects");
    let out: Vec<std::result::Result<SubjectOut, SimulationError>> = (0..cohort.spec.subjects.len())
        .into_par_iter()
        .inspect(|_| bar.inc(1))
        .map(|k| simulate_subject(cohort, &models, count_step_deg(device), k))
        .collect();
    bar.finish_and_clear();
    out.into_iter().map(|r| r.map_err(|e| Error::invalid(&cohort.path, e))).collect()
}

/// `exocal simulate --cohort FILE --out DIR`: load and check the cohort and its device,
/// simulate everything in memory, then write the files and the manifest into a hidden
/// temporary folder beside DIR that is renamed onto DIR at the end
/// ([`crate::files::AtomicDir`]). On bad input, an error or a full disk nothing is left
/// behind (a killed run's temporary folder is removed by the next run). An existing DIR
/// is replaced only when it is an earlier simulation (it holds `manifest.json`) or empty.
///
/// `options` may override the cohort file's `protocol` key (docs/twin.md §5.8) and pick
/// the dataset's file format ([`DatasetFormat`]).
pub fn run(cohort_path: &Path, out: &Path, options: &SimulateOptions) -> Result<SimulationSummary> {
    let mut cohort = Cohort::load(cohort_path)?;
    if let Some(p) = options.protocol {
        cohort.spec.protocol = p;
    }
    check_out_dir(out)?;
    write_cohort(&cohort, out, options.format)
}

/// What `exocal simulate` may set beside the cohort file.
#[derive(Clone, Copy, Debug, Default)]
pub struct SimulateOptions {
    /// Overrides the cohort file's `protocol` when given.
    pub protocol: Option<cohort::Protocol>,
    /// The file formats of the dataset (native: exo CSV and C3D).
    pub format: DatasetFormat,
}

/// [`run`] for a cohort already loaded (and possibly varied in memory: another seed,
/// other error sources enabled), e.g. by the multi-cohort study and the error budget;
/// native files. The dataset is written into a temporary folder renamed into place at
/// the end.
pub fn run_cohort(cohort: &Cohort, out: &Path) -> Result<SimulationSummary> {
    write_cohort(cohort, out, DatasetFormat::Native)
}

/// Simulate `cohort` and write it in `format` (see [`run_cohort`]).
fn write_cohort(cohort: &Cohort, out: &Path, format: DatasetFormat) -> Result<SimulationSummary> {
    cohort.spec.check().map_err(|e| Error::invalid(&cohort.path, e))?;
    let device = Device::load(&cohort.device_path)?;
    let subjects = simulate_cohort(cohort, &device)?;
    let dir = crate::files::AtomicDir::create(out)?;
    let summary = writer::write_all(cohort, &device, &subjects, dir.path(), format)?;
    dir.commit()?;
    Ok(summary)
}

/// Refuse to replace a folder that is not an earlier simulation.
fn check_out_dir(out: &Path) -> Result<()> {
    if out.is_file() {
        return Err(Error::bad_input(out, "is a file; expected the folder to simulate into"));
    }
    if out.is_dir() && !out.join("manifest.json").is_file() {
        let mut rd = std::fs::read_dir(out).map_err(|e| Error::io(out, e))?;
        if rd.next().is_some() {
            return Err(Error::bad_input(
                out,
                "is a folder that is not an earlier simulation (no manifest.json): refusing to replace it; choose a new or empty folder",
            ));
        }
    }
    Ok(())
}
