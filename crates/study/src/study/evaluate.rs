//! Tracking errors of a set of links on a subject's tracking trials (docs/protocol.md §4): per
//! joint MAE \[deg\] and fingertip MAE \[mm\], each the mean over trials of the per-trial
//! mean absolute error over the trial's (valid) mocap frames.
//!
//! Evaluated joints: index MCP and PIP (slots 0, 1), thumb MCP and IP (slots 1, 2). The
//! search's score is the mean of the evaluated joints' MAE. [`errors`] also reports the
//! MAEs over the frames during motion only ([`in_motion`]) and counts the frames whose
//! linkage does not close.

use crate::model::fast::{self, Need, Values};
use crate::model::{Digit, DigitKind, DigitModel, Forward, Sensors};
use crate::protocol::{SubjectData, TrackingTrial};
use crate::settings::ScoringSettings;
use serde::{Deserialize, Serialize};

/// The scored digits (docs/protocol.md §4: thumb on task (i), index on tasks (ii) and (iii)).
pub const SCORED_DIGITS: [Digit; 2] = [Digit::Index, Digit::Thumb];

/// Joint slots evaluated for a digit kind.
pub fn evaluated_slots(kind: DigitKind) -> [usize; 2] {
    match kind {
        DigitKind::Finger => [0, 1],
        DigitKind::Thumb => [1, 2],
    }
}

/// Errors of one set of links on one digit's trials.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct DigitErrors {
    /// MAE per evaluated joint (index: MCP, PIP; thumb: MCP, IP) \[deg\].
    pub joint_mae_deg: [f64; 2],
    /// Fingertip MAE \[mm\].
    pub tip_mae_mm: f64,
    /// Trials averaged.
    pub trials: usize,
    /// Frames whose linkage did not close (their clamped estimate is still scored).
    pub frames_not_closed: usize,
    /// Frames scored (all trials).
    pub frames: usize,
    /// The same MAEs over the frames during motion only ([`in_motion`]); trials without
    /// such frames are left out of the mean \[deg\].
    pub motion_joint_mae_deg: [f64; 2],
    /// Fingertip MAE during motion \[mm\].
    pub motion_tip_mae_mm: f64,
    /// Frames during motion (all trials).
    pub motion_frames: usize,
}

/// The mocap joint slot whose motion marks a digit as moving: the MCP (finger θ1, thumb θ2).
pub fn motion_slot(kind: DigitKind) -> usize {
    match kind {
        DigitKind::Finger => 0,
        DigitKind::Thumb => 1,
    }
}

/// Which frames of a trial are during motion: the digit's mocap MCP differs by
/// more than `motion_threshold_deg` from its median over the first `rest_window_s` of the
/// trial's mocap frames (the rest before the task's motion).
pub fn in_motion(kind: DigitKind, trial: &TrackingTrial, scoring: &ScoringSettings) -> Vec<bool> {
    let slot = motion_slot(kind);
    let Some(&t0) = trial.time_s.first() else { return Vec::new() };
    let mut rest: Vec<f64> = trial
        .time_s
        .iter()
        .zip(&trial.mocap_theta)
        .filter(|(t, _)| **t - t0 < scoring.rest_window_s)
        .map(|(_, m)| m[slot])
        .collect();
    rest.sort_by(f64::total_cmp);
    let median = match rest.len() {
        0 => trial.mocap_theta[0][slot],
        n if n % 2 == 1 => rest[n / 2],
        n => 0.5 * (rest[n / 2 - 1] + rest[n / 2]),
    };
    let threshold = scoring.motion_threshold_deg.to_radians();
    trial.mocap_theta.iter().map(|m| (m[slot] - median).abs() > threshold).collect()
}

/// Score only: mean over evaluated joints of the joint MAE \[deg\] (no fingertip).
pub fn score<'a>(model: &DigitModel, links: &[f64], l2: f64, trials: impl Iterator<Item = &'a TrackingTrial>) -> f64 {
    let slots = evaluated_slots(model.kind);
    let (mut sum, mut n) = ([0.0; 2], 0usize);
    for t in trials {
        let mut acc = [0.0; 2];
        for (s, m) in t.sensors.iter().zip(&t.mocap_theta) {
            let theta = model.joint_angles(links, l2, s);
            for (a, &j) in acc.iter_mut().zip(&slots) {
                *a += (theta[j] - m[j]).abs();
            }
        }
        let frames = t.sensors.len().max(1) as f64;
        for k in 0..2 {
            sum[k] += acc[k] / frames;
        }
        n += 1;
    }
    let n = n.max(1) as f64;
    0.5 * (sum[0] + sum[1]).to_degrees() / n
}

/// A digit's tracking trials with the sensor-only terms precomputed and the mocap angles
/// of the evaluated joints, for scoring many candidate links ([`score_prepared`]).
#[derive(Clone, Debug)]
pub struct PreparedTrials {
    trials: Vec<(fast::Prepared, Vec<[f64; 2]>)>,
}

impl PreparedTrials {
    /// Precompute `trials` for `model`.
    pub fn new<'a>(model: &DigitModel, trials: impl Iterator<Item = &'a TrackingTrial>) -> PreparedTrials {
        let slots = evaluated_slots(model.kind);
        let trials = trials
            .map(|t| {
                (fast::prepare(model, &t.sensors), t.mocap_theta.iter().map(|m| [m[slots[0]], m[slots[1]]]).collect())
            })
            .collect();
        PreparedTrials { trials }
    }
}

/// [`score`] on prepared trials: the same score, computed by the fast kernel (compiled
/// for AVX2 where the CPU has it; the same result either way).
pub fn score_prepared(model: &DigitModel, trials: &PreparedTrials, links: &[f64], l2: f64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { score_prepared_avx2(model, trials, links, l2) };
    }
    score_prepared_generic(model, trials, links, l2)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn score_prepared_avx2(model: &DigitModel, trials: &PreparedTrials, links: &[f64], l2: f64) -> f64 {
    score_prepared_generic(model, trials, links, l2)
}

#[inline(always)]
fn score_prepared_generic(model: &DigitModel, trials: &PreparedTrials, links: &[f64], l2: f64) -> f64 {
    let slots = evaluated_slots(model.kind);
    let mut need = [false; 5];
    need[slots[0]] = true;
    need[slots[1]] = true;
    let need = Need(need);
    let lk = Values::new(model, links, l2);
    let (mut sum, mut n) = ([0.0; 2], 0usize);
    for (pre, mocap) in &trials.trials {
        let mut acc = [0.0; 2];
        // Lanes in frame order: the sums are those of a per-frame loop.
        for ((b, lanes), m) in pre.blocks().zip(mocap.chunks(fast::LANES)) {
            let o = fast::eval(&lk, b, need);
            for (l, m) in m.iter().enumerate().take(lanes) {
                acc[0] += (o.theta[slots[0]].v.0[l] - m[0]).abs();
                acc[1] += (o.theta[slots[1]].v.0[l] - m[1]).abs();
            }
        }
        let frames = pre.len().max(1) as f64;
        for k in 0..2 {
            sum[k] += acc[k] / frames;
        }
        n += 1;
    }
    let n = n.max(1) as f64;
    0.5 * (sum[0] + sum[1]).to_degrees() / n
}

/// Joint and fingertip errors; the fingertip uses `segments` (the subject's, docs/model.md §2.5).
/// Also the MAEs during motion only ([`in_motion`] with `scoring`).
pub fn errors<'a>(
    model: &DigitModel,
    links: &[f64],
    l2: f64,
    segments: &[f64; 3],
    scoring: &ScoringSettings,
    trials: impl Iterator<Item = &'a TrackingTrial>,
) -> DigitErrors {
    errors_by(model, segments, scoring, trials, |_, _, s| model.forward(links, l2, s))
}

/// [`errors`] with the forward solve of each frame given by `estimate(trial, time, sensors)`,
/// called in trial and frame order (an online estimator such as `crate::adapt` keeps its
/// state across calls).
pub fn errors_by<'a>(
    model: &DigitModel,
    segments: &[f64; 3],
    scoring: &ScoringSettings,
    trials: impl Iterator<Item = &'a TrackingTrial>,
    mut estimate: impl FnMut(&TrackingTrial, f64, &Sensors) -> Forward<f64>,
) -> DigitErrors {
    let slots = evaluated_slots(model.kind);
    let mut out = DigitErrors::default();
    let mut motion_trials = 0usize;
    for t in trials {
        let moving = in_motion(model.kind, t, scoring);
        let (mut acc, mut tip) = ([0.0; 2], 0.0);
        let (mut macc, mut mtip, mut mn) = ([0.0; 2], 0.0, 0usize);
        for ((((s, m), mt), &time), &mv) in
            t.sensors.iter().zip(&t.mocap_theta).zip(&t.mocap_tip).zip(&t.time_s).zip(&moving)
        {
            let f = estimate(t, time, s);
            out.frames_not_closed += usize::from(!f.closed);
            let p = model.fingertip(&f.theta, segments);
            let e_tip = (p.x - mt[0]).hypot(p.y - mt[1]);
            tip += e_tip;
            for (k, &j) in slots.iter().enumerate() {
                let e = (f.theta[j] - m[j]).abs();
                acc[k] += e;
                if mv {
                    macc[k] += e;
                }
            }
            if mv {
                mtip += e_tip;
                mn += 1;
            }
        }
        let frames = t.sensors.len().max(1) as f64;
        for k in 0..2 {
            out.joint_mae_deg[k] += (acc[k] / frames).to_degrees();
        }
        out.tip_mae_mm += tip / frames;
        out.trials += 1;
        out.frames += t.sensors.len();
        if mn > 0 {
            for k in 0..2 {
                out.motion_joint_mae_deg[k] += (macc[k] / mn as f64).to_degrees();
            }
            out.motion_tip_mae_mm += mtip / mn as f64;
            out.motion_frames += mn;
            motion_trials += 1;
        }
    }
    let n = out.trials.max(1) as f64;
    out.joint_mae_deg[0] /= n;
    out.joint_mae_deg[1] /= n;
    out.tip_mae_mm /= n;
    let nm = if motion_trials == 0 { f64::NAN } else { motion_trials as f64 };
    out.motion_joint_mae_deg[0] /= nm;
    out.motion_joint_mae_deg[1] /= nm;
    out.motion_tip_mae_mm /= nm;
    out
}

/// The subject's segment lengths for a digit (from the static mocap trial), else from
/// the hand length.
pub fn segments(subject: &SubjectData, model: &DigitModel) -> [f64; 3] {
    subject.segments_mm.get(&model.digit).copied().unwrap_or_else(|| model.segments_for_hand(subject.hand_length_cm))
}
