//! Tracking errors of a set of links on a subject's tracking trials (docs/protocol.md §4): per
//! joint MAE \[deg\] and fingertip MAE \[mm\], each the mean over trials of the per-trial
//! mean absolute error over the trial's (valid) mocap frames.
//!
//! Evaluated joints: index MCP and PIP (slots 0, 1), thumb MCP and IP (slots 1, 2). The
//! search's score is the mean of the evaluated joints' MAE.

use crate::model::fast::{self, Links, Need, SamplePre};
use crate::model::{DigitKind, DigitModel, Forward, Sensors};
use crate::protocol::{SubjectData, TrackingTrial};
use serde::{Deserialize, Serialize};

/// The scored digits (docs/protocol.md §4: thumb on task (i), index on tasks (ii) and (iii)).
pub const SCORED_DIGITS: [&str; 2] = ["index", "thumb"];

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
    trials: Vec<(Vec<SamplePre>, Vec<[f64; 2]>)>,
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

/// [`score`] on prepared trials: the same score, computed by the fast kernel.
pub fn score_prepared(model: &DigitModel, trials: &PreparedTrials, links: &[f64], l2: f64) -> f64 {
    let slots = evaluated_slots(model.kind);
    let mut need = [false; 5];
    need[slots[0]] = true;
    need[slots[1]] = true;
    let need = Need(need);
    let lk = Links::<0>::new(model, links, l2);
    let (mut sum, mut n) = ([0.0; 2], 0usize);
    for (pre, mocap) in &trials.trials {
        let mut acc = [0.0; 2];
        for (s, m) in pre.iter().zip(mocap) {
            let o = fast::eval(&lk, s, need);
            acc[0] += (o.theta[slots[0]].v - m[0]).abs();
            acc[1] += (o.theta[slots[1]].v - m[1]).abs();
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
pub fn errors<'a>(
    model: &DigitModel,
    links: &[f64],
    l2: f64,
    segments: &[f64; 3],
    trials: impl Iterator<Item = &'a TrackingTrial>,
) -> DigitErrors {
    errors_by(model, segments, trials, |_, _, s| model.forward(links, l2, s))
}

/// [`errors`] with the forward solve of each frame given by `estimate(trial, time, sensors)`,
/// called in trial and frame order (an online estimator such as `crate::adapt` keeps its
/// state across calls).
pub fn errors_by<'a>(
    model: &DigitModel,
    segments: &[f64; 3],
    trials: impl Iterator<Item = &'a TrackingTrial>,
    mut estimate: impl FnMut(&TrackingTrial, f64, &Sensors) -> Forward<f64>,
) -> DigitErrors {
    let slots = evaluated_slots(model.kind);
    let mut out = DigitErrors::default();
    for t in trials {
        let (mut acc, mut tip) = ([0.0; 2], 0.0);
        for (((s, m), mt), &time) in t.sensors.iter().zip(&t.mocap_theta).zip(&t.mocap_tip).zip(&t.time_s) {
            let f = estimate(t, time, s);
            out.frames_not_closed += usize::from(!f.closed);
            for (a, &j) in acc.iter_mut().zip(&slots) {
                *a += (f.theta[j] - m[j]).abs();
            }
            let p = model.fingertip(&f.theta, segments);
            tip += (p.x - mt[0]).hypot(p.y - mt[1]);
        }
        let frames = t.sensors.len().max(1) as f64;
        for k in 0..2 {
            out.joint_mae_deg[k] += (acc[k] / frames).to_degrees();
        }
        out.tip_mae_mm += tip / frames;
        out.trials += 1;
    }
    let n = out.trials.max(1) as f64;
    out.joint_mae_deg[0] /= n;
    out.joint_mae_deg[1] /= n;
    out.tip_mae_mm /= n;
    out
}

/// The subject's segment lengths for a digit (from the static mocap trial), else from
/// the hand length.
pub fn segments(subject: &SubjectData, model: &DigitModel) -> [f64; 3] {
    subject.segments_mm.get(&model.name).copied().unwrap_or_else(|| model.segments_for_hand(subject.hand_length_cm))
}
