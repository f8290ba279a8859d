//! Validation (docs/protocol.md §4): per subject, calibrate with even weights (all 1), the averaged
//! optimal weights and the leave-one-subject-out weights; with those and the uncalibrated
//! (nominal) links, estimate the tracking trials; per joint MAE \[deg\] and fingertip MAE
//! \[mm\], averaged over the repetitions: thumb MCP, IP, tip; index MCP, PIP, tip.
//!
//! Table II numbers: percent change `100·(MAE_uncal − MAE_method)/MAE_uncal` per subject;
//! the Avg row is the percent change of the cohort-mean MAEs (not the mean of the rows).
//! The calibrated methods use the subject's measured thumb L2 (a subject constant, not a
//! virtual link); the uncalibrated baseline uses `[study.baseline] thumb_l2` (measured by
//! default) and is also scored with each of the three choices. Every MAE is also computed
//! over the frames during motion only, and the frames that do not close are counted.

use super::adaptive::{Observability, TrialState};
use super::average::AverageResults;
use super::evaluate::{self, SCORED_DIGITS};
use super::load::{check_subject, l2_for, select};
use super::metrics::{MaeByMethod, Method, Metrics, PctByMethod};
use crate::calibrate::{problem::n_terms, DigitInput};
use crate::calibration::Termination;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::Digit;
use crate::protocol::SubjectData;
use crate::settings::{StudySettings, ThumbL2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// One calibration made for the validation.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct MethodCalibration {
    pub weights: Vec<f64>,
    pub links_mm: Vec<f64>,
    pub cost: f64,
    pub iterations: usize,
    pub termination: Termination,
}

/// One subject's validation.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SubjectValidation {
    pub subject: String,
    pub hand_length_cm: f64,
    pub hand_width_cm: f64,
    pub mae: MaeByMethod,
    /// Table II entries \[%\].
    pub percent_change: PctByMethod,
    /// Calibrations per method (`even`, `optimal`, `loso`) and digit.
    pub calibrations: BTreeMap<Method, BTreeMap<Digit, MethodCalibration>>,
    /// Tracking frames whose linkage did not close, per method and digit.
    pub frames_not_closed: BTreeMap<Method, BTreeMap<Digit, usize>>,
    /// MAE per method over the frames during motion only (`[study.scoring]`).
    pub mae_motion: MaeByMethod,
    /// Tracking frames scored, per digit.
    pub frames: BTreeMap<Digit, usize>,
    /// Of those, frames during motion, per digit.
    pub motion_frames: BTreeMap<Digit, usize>,
    /// The uncalibrated MAEs with each choice of the baseline's thumb L2
    /// (`measured`, `anthropometric`, `nominal`); `mae.uncalibrated` is the pipeline's choice.
    pub uncalibrated_by_thumb_l2: BTreeMap<ThumbL2, Metrics>,
    /// The adaptive filter's state at the end of each trial, per digit.
    #[serde(default)]
    pub adaptive_states: BTreeMap<Digit, Vec<TrialState>>,
    /// Observability of the links from the redundant residuals (per digit, task, phase).
    #[serde(default)]
    pub observability: Vec<Observability>,
}

/// The validation stage's output.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ValidationResults {
    pub subjects: Vec<SubjectValidation>,
    /// Cohort-mean MAE per method.
    pub cohort_mean_mae: MaeByMethod,
    /// Table II Avg row: percent change of the cohort-mean MAEs \[%\].
    pub cohort_percent_change: PctByMethod,
    /// Mean hand length and width of the subjects \[cm\].
    pub mean_hand_length_cm: f64,
    pub mean_hand_width_cm: f64,
    /// Wall time of the stage \[s\]: written to `timings.json` beside the summary, not into the file.
    #[serde(skip_serializing, default)]
    pub wall_time_s: f64,
}

fn put(mae: &mut Metrics, digit: Digit, joints: [f64; 2], tip: f64) {
    match digit {
        Digit::Thumb => {
            mae.thumb_mcp_deg = joints[0];
            mae.thumb_ip_deg = joints[1];
            mae.thumb_tip_mm = tip;
        }
        _ => {
            mae.index_mcp_deg = joints[0];
            mae.index_pip_deg = joints[1];
            mae.index_tip_mm = tip;
        }
    }
}

/// The thumb L2 a baseline choice gives the uncalibrated model \[mm\] (fingers ignore L2).
pub fn baseline_l2(s: &SubjectData, m: &crate::model::DigitModel, choice: ThumbL2) -> f64 {
    match choice {
        ThumbL2::Measured => l2_for(s, m),
        ThumbL2::Anthropometric => m.segments_for_hand(s.hand_length_cm)[1],
        ThumbL2::Nominal => m.nominal_segments[1],
    }
}

/// Every chosen subject has the recordings each scored digit needs and leave-one-out
/// weights in `average`.
fn check_average(chosen: &[&SubjectData], average: &AverageResults) -> Result<()> {
    for s in chosen {
        for d in SCORED_DIGITS {
            check_subject(s, d)?;
            let w = average
                .weights
                .get(&d)
                .ok_or_else(|| Error::inconsistent(format!("average results have no digit '{d}'")))?;
            if !w.loso.contains_key(&s.id) {
                return Err(Error::inconsistent(format!(
                    "average results have no leave-one-out weights for subject {} ({d})",
                    s.id
                )));
            }
        }
    }
    Ok(())
}

/// One subject's validation: the uncalibrated model under each thumb L2 baseline, then
/// each method's links (calibrated with its weights) scored on the subject's trials, and
/// the adaptive filter from the optimal links.
fn validate_subject(
    s: &SubjectData,
    device: &Device,
    settings: &StudySettings,
    average: &AverageResults,
) -> Result<SubjectValidation> {
    let mut mae = MaeByMethod::default();
    let mut mae_motion = MaeByMethod::default();
    let mut calibrations: BTreeMap<Method, BTreeMap<Digit, MethodCalibration>> = BTreeMap::new();
    let mut not_closed: BTreeMap<Method, BTreeMap<Digit, usize>> = BTreeMap::new();
    let (mut frames, mut motion_frames) = (BTreeMap::new(), BTreeMap::new());
    let mut by_l2: BTreeMap<ThumbL2, Metrics> = BTreeMap::new();
    let scoring = &settings.scoring;
    let mut adaptive_states = BTreeMap::new();
    let mut observability = Vec::new();
    for d in SCORED_DIGITS {
        let m = device.digit(d)?;
        let aw = &average.weights[&d];
        let l2 = l2_for(s, m);
        let seg = evaluate::segments(s, m);
        for choice in ThumbL2::ALL {
            let e = evaluate::errors(m, &m.nominal_links, baseline_l2(s, m, choice), &seg, scoring, s.trials_for(d));
            put(by_l2.entry(choice).or_default(), d, e.joint_mae_deg, e.tip_mae_mm);
        }
        let methods: [(Method, Option<Vec<f64>>); 4] = [
            (Method::Uncalibrated, None),
            (Method::Even, Some(vec![1.0; n_terms(m.kind)])),
            (Method::Optimal, Some(aw.mean.clone())),
            (Method::Loso, Some(aw.loso[&s.id].clone())),
        ];
        for (method, w) in methods {
            let links = match w {
                None => m.nominal_links.clone(),
                Some(w) => {
                    let c = DigitInput::new(m, &s.calibration[&d], s.hand_length_cm, l2, &settings.calibration)
                        .calibrate(&w);
                    calibrations.entry(method).or_default().insert(
                        d,
                        MethodCalibration {
                            weights: w,
                            links_mm: c.links_mm.clone(),
                            cost: c.solve.cost,
                            iterations: c.solve.iterations,
                            termination: c.solve.termination,
                        },
                    );
                    c.links_mm
                }
            };
            let l2 = if method == Method::Uncalibrated { baseline_l2(s, m, settings.baseline.thumb_l2) } else { l2 };
            let e = evaluate::errors(m, &links, l2, &seg, scoring, s.trials_for(d));
            not_closed.entry(method).or_default().insert(d, e.frames_not_closed);
            frames.insert(d, e.frames);
            motion_frames.insert(d, e.motion_frames);
            put(mae.get_mut(method), d, e.joint_mae_deg, e.tip_mae_mm);
            put(mae_motion.get_mut(method), d, e.motion_joint_mae_deg, e.motion_tip_mae_mm);
            if method == Method::Optimal {
                let run = super::adaptive::run(m, s, &links, l2, &seg, scoring, &settings.adapt)?;
                let a = &run.errors;
                not_closed.entry(Method::Adaptive).or_default().insert(d, a.frames_not_closed);
                put(mae.get_mut(Method::Adaptive), d, a.joint_mae_deg, a.tip_mae_mm);
                put(mae_motion.get_mut(Method::Adaptive), d, a.motion_joint_mae_deg, a.motion_tip_mae_mm);
                adaptive_states.insert(d, run.states);
                observability.extend(super::adaptive::observability_of(m, s, &links, l2, &settings.adapt));
            }
        }
    }
    Ok(SubjectValidation {
        subject: s.id.clone(),
        hand_length_cm: s.hand_length_cm,
        hand_width_cm: s.hand_width_cm,
        percent_change: mae.pct_change(),
        mae,
        calibrations,
        frames_not_closed: not_closed,
        adaptive_states,
        observability,
        mae_motion,
        frames,
        motion_frames,
        uncalibrated_by_thumb_l2: by_l2,
    })
}

/// Validate every selected subject with even, optimal (averaged) and LOSO weights.
pub fn run_validate(
    subjects: &[SubjectData],
    device: &Device,
    settings: &StudySettings,
    average: &AverageResults,
) -> Result<ValidationResults> {
    let start = std::time::Instant::now();
    settings.check().map_err(Error::inconsistent)?;
    let chosen = select(subjects, settings)?;
    check_average(&chosen, average)?;
    let bar = crate::progress::bar(chosen.len() as u64, "validate", "subjects");
    let rows: Vec<Result<SubjectValidation>> =
        chosen.par_iter().inspect(|_| bar.inc(1)).map(|s| validate_subject(s, device, settings, average)).collect();
    bar.finish_and_clear();
    let subjects_out = rows.into_iter().collect::<Result<Vec<_>>>()?;
    let cohort = MaeByMethod {
        uncalibrated: Metrics::mean(subjects_out.iter().map(|s| &s.mae.uncalibrated)),
        even: Metrics::mean(subjects_out.iter().map(|s| &s.mae.even)),
        optimal: Metrics::mean(subjects_out.iter().map(|s| &s.mae.optimal)),
        loso: Metrics::mean(subjects_out.iter().map(|s| &s.mae.loso)),
        adaptive: Metrics::mean(subjects_out.iter().map(|s| &s.mae.adaptive)),
    };
    let n = subjects_out.len().max(1) as f64;
    Ok(ValidationResults {
        mean_hand_length_cm: subjects_out.iter().map(|s| s.hand_length_cm).sum::<f64>() / n,
        mean_hand_width_cm: subjects_out.iter().map(|s| s.hand_width_cm).sum::<f64>() / n,
        cohort_percent_change: cohort.pct_change(),
        cohort_mean_mae: cohort,
        subjects: subjects_out,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}
