//! The study stages as files in, files out (docs/formats.md §6), so `make` can track them:
//!
//! - `exocal search --build BUILD --pipeline P --out build/search.json`, or split:
//!   `exocal search … --shard I/N --out shard-I.json` for each `I`, then
//!   `exocal merge shard-*.json --out build/search.json` ([`super::merge`])
//! - `exocal average --search build/search.json --out build/average.json`
//! - `exocal validate --build BUILD --pipeline P --search … --average … --out build/validate.json
//!   --summary reports/summary.json` (also `reports/optimal_weights.json`, the averaged
//!   weights in the form `exocal calibrate --weights` reads)
//!
//! The subjects come from the ingest/sync artifacts (`BUILD/<subject>/…`, loaded with
//! [`super::load::load_subject`]); no stage reads the twin's `truth/`. `validate` also
//! assembles `reports/summary.json` (the report's [`Summary`]): per-subject MAEs and
//! Table II numbers, weights, sync, identifiability at the optimal-weight calibration,
//! the weight-search convergence curves, the trajectories of one subject (Fig. 9) and
//! the virtual-hand pinch frame (Fig. 10), with the wall time of each study stage.

use super::adaptive::FrameEstimate;
use super::average::{run_average, AverageResults};
use super::evaluate::segments;
use super::load::{list_subjects, load_subject};
use super::results::SearchResults;
use super::scoring::SubjectScoring;
use super::search::{run_search, run_search_shard};
use super::shard::{SearchShard, Shard, ShardProvenance};
use super::validate::{run_validate, ValidationResults};
use crate::calibrate::diagnostics;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::{Digit, DigitModel};
use crate::protocol::{SubjectData, Task, TrackingTrial};
use crate::settings::{PinchPlane, Pipeline, ReportSettings};
use crate::study::metrics::{ByDigit, Method};
use crate::study::summary::{
    IdentifiabilitySummary, JointTrace, LinksByMethod, Pinch, PinchDigit, PinchGesture, PinchHand, Settings,
    StudyParts, SubjectParts, Summary, TaskTrajectory, Trajectories,
};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// Every subject of a BUILD folder (or the pipeline's selection), loaded in parallel,
/// in name order.
pub fn load_subjects(build: &Path, pipeline: &Pipeline, device: &Device) -> Result<Vec<SubjectData>> {
    let mut ids = list_subjects(build);
    if ids.is_empty() {
        return Err(Error::bad_input(build, "no ingested subjects (run `exocal ingest` and `exocal sync` first)"));
    }
    if let Some(sel) = &pipeline.study.subjects {
        for id in sel {
            if !ids.contains(id) {
                return Err(Error::bad_input(
                    build,
                    format!("the pipeline selects subject '{id}' but BUILD has {}", ids.join(", ")),
                ));
            }
        }
        ids.retain(|i| sel.contains(i));
    }
    let decimate = pipeline.study.calibration.decimate_hz;
    ids.par_iter().map(|id| load_subject(build, id, device, decimate)).collect()
}

/// `exocal search`.
pub fn search(build: &Path, pipeline_path: &Path, out: &Path, progress: bool) -> Result<SearchResults> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let device = Device::load(pipeline.device()?)?;
    let subjects = load_subjects(build, &pipeline, &device)?;
    let results = run_search(&subjects, &device, &pipeline.study, progress)?;
    crate::files::write_json_timed(out, &results, "search", results.wall_time_s)?;
    Ok(results)
}

/// `exocal search --shard I/N`: the shard's work units ([`super::shard`]) → a partial
/// result file for `exocal merge`.
pub fn search_shard(
    build: &Path,
    pipeline_path: &Path,
    shard: Shard,
    out: &Path,
    progress: bool,
) -> Result<SearchShard> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let device = Device::load(pipeline.device()?)?;
    let subjects = load_subjects(build, &pipeline, &device)?;
    // The provenance hashes every BUILD file of the selected subjects and the binary
    // (≈ 110 MB for the twin cohort): alongside the search, not after it.
    let ids: Vec<String> = super::load::select(&subjects, &pipeline.study)?.iter().map(|s| s.id.clone()).collect();
    let (part, provenance) = rayon::join(
        || run_search_shard(&subjects, &device, &pipeline.study, shard, progress),
        || ShardProvenance::compute(&pipeline, build, &ids),
    );
    let mut part = part?;
    debug_assert_eq!(part.subjects, ids);
    part.provenance = provenance?;
    crate::files::write_json_timed(out, &part, "search", part.wall_time_s)?;
    Ok(part)
}

/// `exocal average`.
pub fn average(search_path: &Path, out: &Path) -> Result<AverageResults> {
    let search = super::checks::load_search(search_path, None)?;
    let results = run_average(&search).map_err(|e| Error::bad_input(search_path, e.to_string()))?;
    crate::files::write_json_timed(out, &results, "average", results.wall_time_s)?;
    Ok(results)
}

/// The calibrated links of `method` for `digit` in a validation row.
fn method_links(v: &super::validate::SubjectValidation, method: Method, digit: Digit) -> Result<&[f64]> {
    v.calibrations.get(&method).and_then(|m| m.get(&digit)).map(|c| c.links_mm.as_slice()).ok_or_else(|| {
        Error::inconsistent(format!("validation of {} has no '{method}' calibration for {digit}", v.subject))
    })
}

/// IdentifiabilitySummary at the optimal-weight calibration, in the summary's form.
fn identifiability(
    model: &DigitModel,
    s: &SubjectData,
    pipeline: &Pipeline,
    weights: &[f64],
    links: &[f64],
) -> Result<IdentifiabilitySummary> {
    let data = s
        .calibration
        .get(&model.digit)
        .ok_or_else(|| Error::inconsistent(format!("subject {}: no calibration data for {}", s.id, model.digit)))?;
    let l2 = segments(s, model)[1];
    let problem = crate::calibrate::DigitInput::new(model, data, s.hand_length_cm, l2, &pipeline.study.calibration)
        .problem(weights);
    let d = diagnostics::identifiability(
        &problem,
        links,
        &diagnostics::Unmodelled::from_settings(&pipeline.study.calibration),
    );
    let standard_errors_mm = match &d.standard_errors_mm {
        Some(se) => d.links.iter().cloned().zip(se.iter().copied()).collect(),
        None => BTreeMap::new(),
    };
    Ok(IdentifiabilitySummary {
        links: d.links.clone(),
        singular_values: d.singular_values.clone(),
        condition_number: d.condition_number,
        standard_errors_mm,
        correlated_pairs: d.correlated_pairs.clone(),
        near_null: d.near_null.iter().map(|n| n.description.clone()).collect(),
    })
}

/// One estimate of a trial: the forward solve of every frame with `links`.
fn solve_frames(model: &DigitModel, links: &[f64], l2: f64, trial: &TrackingTrial) -> Vec<FrameEstimate> {
    trial
        .sensors
        .iter()
        .map(|s| {
            let f = model.forward(links, l2, s);
            (f.theta, f.closed)
        })
        .collect()
}

/// Joint `slot` of per-frame estimates, in degrees.
fn slot_deg(frames: &[FrameEstimate], slot: usize) -> Vec<f64> {
    frames.iter().map(|(t, _)| t[slot].to_degrees()).collect()
}

/// Fig. 9: one repetition of each task of `subject`, mocap and the estimates of the
/// uncalibrated model (with the study's baseline L2, as scored), even and optimal
/// weights and the adaptive method (the optimal-weight calibration with v1 followed
/// online over the subject's trials, as validate scores it); per method, the frames
/// whose linkage did not close.
fn trajectories(
    s: &SubjectData,
    device: &Device,
    v: &super::validate::SubjectValidation,
    study: &crate::settings::StudySettings,
    rs: &ReportSettings,
) -> Result<Trajectories> {
    let mut tasks = Vec::new();
    let mut adaptive: BTreeMap<Digit, super::adaptive::AdaptiveRun> = BTreeMap::new();
    for task in [Task::ThumbFlexion, Task::IndexMcp, Task::IndexMcpPip] {
        let Some(trial) = s.tracking.iter().find(|t| t.task == task && t.repetition == rs.trajectory_repetition) else {
            continue;
        };
        let digit = task.digit();
        let model = device.digit(digit)?;
        let l2 = segments(s, model)[1];
        let optimal = method_links(v, Method::Optimal, digit)?;
        if let std::collections::btree_map::Entry::Vacant(slot) = adaptive.entry(digit) {
            let seg = segments(s, model);
            slot.insert(super::adaptive::run(model, s, optimal, l2, &seg, &study.scoring, &study.adapt)?);
        }
        let adaptive_frames = adaptive
            .get(&digit)
            .and_then(|r| r.estimates.iter().find(|(name, _)| *name == trial.name))
            .map(|(_, f)| f.clone())
            .filter(|f| f.len() == trial.sensors.len())
            .unwrap_or_default();
        let baseline = super::validate::baseline_l2(s, model, study.baseline.thumb_l2);
        let methods = [
            (Method::Uncalibrated, solve_frames(model, &model.nominal_links, baseline, trial)),
            (Method::Even, solve_frames(model, method_links(v, Method::Even, digit)?, l2, trial)),
            (Method::Optimal, solve_frames(model, optimal, l2, trial)),
            (Method::Adaptive, adaptive_frames),
        ];
        let frames_not_closed = methods
            .iter()
            .map(|(method, f)| (*method, f.iter().enumerate().filter(|(_, x)| !x.1).map(|(k, _)| k).collect()))
            .filter(|(_, k): &(Method, Vec<usize>)| !k.is_empty())
            .collect();
        let joints = super::evaluate::evaluated_slots(model.kind)
            .iter()
            .map(|&slot| JointTrace {
                joint: model.joints[slot].clone(),
                mocap_deg: trial.mocap_theta.iter().map(|t| t[slot].to_degrees()).collect(),
                uncalibrated_deg: slot_deg(&methods[0].1, slot),
                even_deg: slot_deg(&methods[1].1, slot),
                optimal_deg: slot_deg(&methods[2].1, slot),
                adaptive_deg: slot_deg(&methods[3].1, slot),
            })
            .collect();
        tasks.push(TaskTrajectory {
            task,
            trial: trial.name.clone(),
            repetition: trial.repetition,
            time_s: trial.time_s.clone(),
            joints,
            frames_not_closed,
        });
    }
    Ok(Trajectories { subject: s.id.clone(), tasks })
}

/// Fig. 10: each digit at the frame of its task where the mocap shows the most flexion.
fn pinch_digit(
    s: &SubjectData,
    model: &DigitModel,
    task: Task,
    calibrated: &[f64],
    plane: &PinchPlane,
    rs: &ReportSettings,
) -> Result<PinchDigit> {
    let trial =
        s.tracking.iter().find(|t| t.task == task && t.repetition == rs.trajectory_repetition).ok_or_else(|| {
            Error::inconsistent(format!(
                "subject {}: no {task:?} trial repetition {} for the pinch figure",
                s.id, rs.trajectory_repetition
            ))
        })?;
    let flexion =
        |t: &[f64; 3]| t.iter().sum::<f64>() - if model.kind == crate::model::DigitKind::Thumb { t[0] } else { 0.0 };
    let k = (0..trial.mocap_theta.len())
        .max_by(|&a, &b| flexion(&trial.mocap_theta[a]).total_cmp(&flexion(&trial.mocap_theta[b])))
        .ok_or_else(|| Error::inconsistent(format!("subject {}: trial {} has no valid frame", s.id, trial.name)))?;
    let seg = segments(s, model);
    let sk = |theta: &[f64; 3]| plane.project_skeleton(&model.skeleton(theta, &seg));
    let est = |links: &[f64]| model.forward(links, seg[1], &trial.sensors[k]).theta;
    Ok(PinchDigit {
        trial: trial.name.clone(),
        time_s: trial.time_s[k],
        mocap_mm: sk(&trial.mocap_theta[k]),
        uncalibrated_mm: sk(&est(&model.nominal_links)),
        calibrated_mm: sk(&est(calibrated)),
    })
}

/// Fig. 10 from the recorded pinch (docs/protocol.md §4.1): at the pinch trial's valid mocap
/// frame with the smallest mocap thumb–index tip distance (the tips only come together in
/// the hold), every digit's skeleton in the hand frame H for mocap, uncalibrated (nominal
/// links) and calibrated (averaged optimal weights; the middle finger, which has no mocap to
/// search with, the index's) estimates, with each source's tip-to-tip distance. `None`
/// when the subject has no pinch trial with index and thumb mocap.
fn pinch_gesture(
    s: &SubjectData,
    device: &Device,
    v: &super::validate::SubjectValidation,
    average: &AverageResults,
    pipeline: &Pipeline,
) -> Result<Option<PinchGesture>> {
    let Some(trial) = s.pinch.first() else { return Ok(None) };
    let rs = &pipeline.report;
    let plane = |d: Digit| rs.digit_plane(d);
    let (Ok(index), Ok(thumb)) = (device.digit(Digit::Index), device.digit(Digit::Thumb)) else { return Ok(None) };
    let (Some(mi), Some(mt)) = (trial.mocap_theta.get(&Digit::Index), trial.mocap_theta.get(&Digit::Thumb)) else {
        return Ok(None);
    };
    let skeleton = |m: &DigitModel, theta: &[f64; 3]| plane(m.digit).to_h(&m.skeleton(theta, &segments(s, m)));
    let distance =
        |a: [f64; 3], b: [f64; 3]| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    let Some(k) = (0..mi.len().min(mt.len()))
        .map(|f| (f, distance(skeleton(index, &mi[f])[3], skeleton(thumb, &mt[f])[3])))
        .filter(|(_, d)| d.is_finite())
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(f, _)| f)
    else {
        return Ok(None);
    };
    let hand = |digits_mm: BTreeMap<Digit, [[f64; 3]; 4]>| {
        let tip_distance_mm = match (digits_mm.get(&Digit::Index), digits_mm.get(&Digit::Thumb)) {
            (Some(i), Some(t)) => Some(distance(i[3], t[3])).filter(|d| d.is_finite()),
            _ => None,
        };
        PinchHand { digits_mm, tip_distance_mm }
    };
    let mocap = hand(
        trial
            .mocap_theta
            .iter()
            .filter_map(|(d, th)| Some((*d, skeleton(device.digit(*d).ok()?, th.get(k)?))))
            .collect(),
    );
    let (mut uncalibrated, mut calibrated) = (BTreeMap::new(), BTreeMap::new());
    let index_weights = average.weights.get(&Digit::Index).map(|w| w.mean.clone());
    for (&d, readings) in &trial.sensors {
        let (Ok(m), Some(r)) = (device.digit(d), readings.get(k)) else { continue };
        let l2 = super::load::l2_for(s, m);
        let base_l2 = super::validate::baseline_l2(s, m, pipeline.study.baseline.thumb_l2);
        uncalibrated.insert(d, skeleton(m, &m.forward(&m.nominal_links, base_l2, r).theta));
        let links = match method_links(v, Method::Optimal, d) {
            Ok(l) => l.to_vec(),
            Err(_) => match (s.calibration.get(&d), &index_weights) {
                (Some(data), Some(w)) if m.kind == crate::model::DigitKind::Finger => {
                    crate::calibrate::DigitInput::new(m, data, s.hand_length_cm, l2, &pipeline.study.calibration)
                        .calibrate(w)
                        .links_mm
                }
                _ => continue,
            },
        };
        calibrated.insert(d, skeleton(m, &m.forward(&links, l2, r).theta));
    }
    Ok(Some(PinchGesture {
        subject: s.id.clone(),
        trial: trial.name.clone(),
        time_s: trial.time_s[k],
        note: format!(
            "the valid mocap frame of trial '{}' with the smallest mocap thumb-index tip distance (in the hold); skeletons from each source's joint angles and the static-trial segment lengths, placed in the hand frame by the report's digit planes (index z = 0 mm, middle z = {} mm, thumb through {:?} mm turned {}° about X); uncalibrated = nominal links, calibrated = averaged optimal weights (middle: the index's weights); the mocap has no middle-finger markers",
            trial.name, rs.middle_plane_z_mm, rs.thumb_plane_origin_mm, rs.thumb_plane_tilt_deg
        ),
        mocap,
        uncalibrated: hand(uncalibrated),
        calibrated: hand(calibrated),
    }))
}

/// The averaged optimal weights in the form `exocal calibrate --weights` reads:
/// `{"index": [6], "middle": [6], "thumb": [8]}`. The middle finger has the index's model
/// and no mocap to search with, so it gets the index's weights.
pub fn weights_file(average: &AverageResults) -> BTreeMap<Digit, Vec<f64>> {
    let mut w: BTreeMap<Digit, Vec<f64>> = average.weights.iter().map(|(d, dw)| (*d, dw.mean.clone())).collect();
    if let Some(index) = w.get(&Digit::Index).cloned() {
        w.entry(Digit::Middle).or_insert(index);
    }
    w
}

/// A validation row's scoring details in the summary's form.
fn subject_scoring(v: &super::validate::SubjectValidation) -> SubjectScoring {
    let per_digit = |m: &BTreeMap<Digit, usize>| ByDigit {
        thumb: m.get(&Digit::Thumb).copied().unwrap_or(0),
        index: m.get(&Digit::Index).copied().unwrap_or(0),
    };
    SubjectScoring {
        mae_motion: v.mae_motion,
        frames: per_digit(&v.frames),
        motion_frames: per_digit(&v.motion_frames),
        frames_not_closed: v.frames_not_closed.iter().map(|(k, m)| (*k, per_digit(m))).collect(),
        uncalibrated_by_thumb_l2: v.uncalibrated_by_thumb_l2.clone(),
    }
}

/// What `validate` reads beside the subjects, each file with its path for messages.
struct Loaded<'a> {
    pipeline: &'a Pipeline,
    device: &'a Device,
    search: &'a SearchResults,
    search_path: &'a Path,
    average: &'a AverageResults,
    average_path: &'a Path,
}

/// One subject's part of the summary: MAEs, sync, the search's convergence and winning
/// weights, identifiability at the optimal-weight calibration, and the links.
fn subject_parts(inp: &Loaded, v: &super::validate::SubjectValidation, s: &SubjectData) -> Result<SubjectParts> {
    let ss = inp
        .search
        .subjects
        .iter()
        .find(|x| x.subject == v.subject)
        .ok_or_else(|| Error::bad_input(inp.search_path, format!("no search results for subject {}", v.subject)))?;
    let digit_search = |d: Digit| {
        ss.digits
            .get(&d)
            .ok_or_else(|| Error::bad_input(inp.search_path, format!("subject {}: no search for {d}", v.subject)))
    };
    let ident = |d: Digit| -> Result<IdentifiabilitySummary> {
        let model = inp.device.digit(d)?;
        let w = &inp
            .average
            .weights
            .get(&d)
            .ok_or_else(|| Error::bad_input(inp.average_path, format!("no weights for {d}")))?
            .mean;
        identifiability(model, s, inp.pipeline, w, method_links(v, Method::Optimal, d)?)
    };
    let thumb_ident = ident(Digit::Thumb)?;
    let index_ident = ident(Digit::Index)?;
    let links = |method: Method| -> Result<ByDigit<Vec<f64>>> {
        Ok(ByDigit {
            thumb: method_links(v, method, Digit::Thumb)?.to_vec(),
            index: method_links(v, method, Digit::Index)?.to_vec(),
        })
    };
    Ok(SubjectParts {
        id: v.subject.clone(),
        hand_length_cm: v.hand_length_cm,
        hand_width_cm: v.hand_width_cm,
        mae: v.mae,
        sync: s.sync.clone(),
        best_score_by_draw: ByDigit {
            thumb: digit_search(Digit::Thumb)?.best_so_far_deg.clone(),
            index: digit_search(Digit::Index)?.best_so_far_deg.clone(),
        },
        identifiability: ByDigit { thumb: thumb_ident, index: index_ident },
        links: LinksByMethod { even: links(Method::Even)?, optimal: links(Method::Optimal)? },
        optimal_weights: ByDigit {
            thumb: digit_search(Digit::Thumb)?.best_weights.clone(),
            index: digit_search(Digit::Index)?.best_weights.clone(),
        },
        scoring: subject_scoring(v),
    })
}

/// Fig. 10's frame: each digit of the focus subject at its task's greatest mocap flexion.
fn focus_pinch(
    focus: &SubjectData,
    device: &Device,
    fv: &super::validate::SubjectValidation,
    rs: &ReportSettings,
) -> Result<Pinch> {
    let thumb_plane = PinchPlane::tilted(rs.thumb_plane_origin_mm, rs.thumb_plane_tilt_deg);
    Ok(Pinch {
        subject: focus.id.clone(),
        note: format!(
            "each digit at the frame of greatest mocap flexion in repetition {} of its task (thumb: thumb flexion; index: MCP+PIP flexion); calibrated = averaged optimal weights",
            rs.trajectory_repetition
        ),
        index: pinch_digit(focus, device.digit(Digit::Index)?, Task::IndexMcpPip, method_links(fv, Method::Optimal, Digit::Index)?, &PinchPlane::INDEX, rs)?,
        thumb: pinch_digit(focus, device.digit(Digit::Thumb)?, Task::ThumbFlexion, method_links(fv, Method::Optimal, Digit::Thumb)?, &thumb_plane, rs)?,
    })
}

/// `exocal validate`: the validation, then `summary.json` from every study stage.
pub fn validate(
    build: &Path,
    pipeline_path: &Path,
    search_path: &Path,
    average_path: &Path,
    out: &Path,
    summary_path: &Path,
) -> Result<ValidationResults> {
    let pipeline = Pipeline::load(pipeline_path)?;
    let device = Device::load(pipeline.device()?)?;
    // The outputs are created first (a bad path fails before minutes of work) and
    // committed together at the end, all or none.
    let optimal_path = summary_path.with_file_name("optimal_weights.json");
    let timings_path = summary_path.with_file_name("timings.json");
    if out == summary_path || out == optimal_path.as_path() || out == timings_path.as_path() {
        return Err(Error::Usage(format!(
            "validate: --out {} would overwrite the study summary, optimal_weights.json or timings.json beside it",
            out.display()
        )));
    }
    let mut outputs = [out, summary_path, optimal_path.as_path(), timings_path.as_path()]
        .into_iter()
        .map(crate::files::AtomicFile::create)
        .collect::<Result<Vec<_>>>()?;
    let range = pipeline.study.weight_range;
    let search = super::checks::load_search(search_path, Some(&device))?;
    let average = super::checks::load_average(average_path, Some(&device), range)?;
    let validated: Vec<String> = match &pipeline.study.subjects {
        Some(ids) => ids.clone(),
        None => list_subjects(build),
    };
    super::checks::check_consistent(&search, search_path, &average, average_path, range, &validated)?;
    let subjects = load_subjects(build, &pipeline, &device)?;
    let results = run_validate(&subjects, &device, &pipeline.study, &average)?;
    let inputs =
        Loaded { pipeline: &pipeline, device: &device, search: &search, search_path, average: &average, average_path };
    let parts = results
        .subjects
        .iter()
        .map(|v| {
            let s = subjects
                .iter()
                .find(|s| s.id == v.subject)
                .ok_or_else(|| Error::inconsistent(format!("validated subject {} not loaded", v.subject)))?;
            subject_parts(&inputs, v, s)
        })
        .collect::<Result<Vec<_>>>()?;
    let rs = &pipeline.report;
    let focus_id = if results.subjects.iter().any(|v| v.subject == rs.trajectory_subject) {
        rs.trajectory_subject.clone()
    } else {
        results.subjects[0].subject.clone()
    };
    let focus = subjects.iter().find(|s| s.id == focus_id).expect("validated subject is loaded");
    let fv = results.subjects.iter().find(|v| v.subject == focus_id).expect("focus subject validated");
    let pinch = focus_pinch(focus, &device, fv, rs)?;
    // Wall times go to a file of their own (`timings.json` beside the summary), gathered
    // from the inputs' own timing files when they have them: every other output is a
    // function of the inputs only.
    let mut timings_s = crate::files::read_timings(search_path)?;
    timings_s.extend(crate::files::read_timings(average_path)?);
    timings_s.insert("validate".to_string(), results.wall_time_s);
    let name = pipeline_path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let summary = Summary::from_parts(StudyParts {
        settings: Settings {
            pipeline: name,
            seed: pipeline.study.seed,
            draws: pipeline.study.samples,
            device: crate::files::relative_to(pipeline.device()?, pipeline.source.parent().unwrap_or(Path::new(""))),
            linkage_pose_deg: ByDigit {
                thumb: rs.linkage_pose_deg.thumb.clone(),
                index: rs.linkage_pose_deg.index.clone(),
            },
            bootstrap_resamples: pipeline.statistics.bootstrap_resamples,
            baseline_thumb_l2: pipeline.study.baseline.thumb_l2,
            motion_rule: pipeline.study.scoring.describe(),
        },
        subjects: parts,
        trajectories: trajectories(focus, &device, fv, &pipeline.study, rs)?,
        pinch,
        pinch_gesture: pinch_gesture(focus, &device, fv, &average, &pipeline)?,
        adaptive: crate::study::summary::AdaptiveSummary {
            settings: pipeline.study.adapt.clone(),
            subjects: results
                .subjects
                .iter()
                .map(|v| crate::study::summary::AdaptiveSubject {
                    id: v.subject.clone(),
                    observability: v.observability.clone(),
                    states: ByDigit {
                        thumb: v.adaptive_states.get(&Digit::Thumb).cloned().unwrap_or_default(),
                        index: v.adaptive_states.get(&Digit::Index).cloned().unwrap_or_default(),
                    },
                })
                .collect(),
        },
        provenance: study_provenance(
            build,
            &pipeline,
            &[("pipeline", pipeline_path), ("search", search_path), ("average", average_path)],
            &subjects,
        )?,
    })?;
    let bytes = [
        crate::files::json_bytes(out, &results)?,
        crate::files::json_bytes(summary_path, &summary)?,
        crate::files::json_bytes(&optimal_path, &weights_file(&average))?,
        crate::files::json_bytes(&timings_path, &timings_s)?,
    ];
    for (f, b) in outputs.iter_mut().zip(&bytes) {
        let target = f.target().to_path_buf();
        std::io::Write::write_all(f.writer(), b).map_err(|e| Error::io(target, e))?;
    }
    crate::files::commit_all(outputs)?;
    Ok(results)
}

/// The study summary's provenance: tool, dataset (from the BUILD summaries), the pipeline's
/// settings and the sha256 of every input, a function of the inputs only (docs/formats.md
/// §7): each input is named by its role (`pipeline`, `search`, `average`, `device`,
/// `BUILD/<subject>/summary.json`), never by a path that depends on where the command ran,
/// and the JSON inputs are hashed without their wall times ([`crate::files::sha256_json_timeless`]),
/// so two runs on the same inputs, from any folder or machine, write the same provenance.
fn study_provenance(
    build: &Path,
    pipeline: &Pipeline,
    files: &[(&str, &Path)],
    subjects: &[SubjectData],
) -> Result<crate::study::summary::Provenance> {
    let mut inputs = BTreeMap::new();
    for &(role, f) in files {
        let sha = if f.extension().is_some_and(|e| e == "json") {
            crate::files::sha256_json_timeless(f)?
        } else {
            crate::files::sha256_file(f)?
        };
        inputs.insert(role.to_string(), sha);
    }
    inputs.insert("device".to_string(), crate::files::sha256_file(pipeline.device()?)?);
    let mut datasets = Vec::new();
    for s in subjects {
        let p = crate::artifacts::summary_path(&crate::artifacts::subject_dir(build, &s.id));
        inputs.insert(format!("BUILD/{}/summary.json", s.id), crate::files::sha256_file(&p)?);
        let b: crate::artifacts::IngestSummary = crate::files::load_json(&p)?;
        if !b.provenance.dataset.is_empty() && !datasets.contains(&b.provenance.dataset) {
            datasets.push(b.provenance.dataset);
        }
    }
    // The pipeline's paths as the file has them: relative to its own folder.
    let mut shown = pipeline.clone();
    let folder = pipeline.source.parent().unwrap_or(Path::new(""));
    for f in [&mut shown.device, &mut shown.cohort].into_iter().flatten() {
        *f = std::path::PathBuf::from(crate::files::relative_to(f, folder));
    }
    let settings = serde_json::to_value(&shown).map_err(|e| Error::internal(format!("pipeline settings: {e}")))?;
    Ok(crate::study::summary::Provenance {
        tool: format!("exocal {}", env!("CARGO_PKG_VERSION")),
        dataset: datasets.join("; "),
        pipeline: settings,
        inputs_sha256: inputs,
    })
}
