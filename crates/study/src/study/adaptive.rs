//! The study's "adaptive" method (beyond the paper): the optimal-weight calibration,
//! then [`crate::adapt`] following v1 online from the redundant sensors over the
//! donning's tracking trials in recording order (no mocap); and the observability of the
//! links from the redundant residuals, per task, at rest and in motion.
//!
//! Between two trials of a digit the filter adds one slippage step per tracking trial
//! recorded in between (any digit's, in `SubjectData::tracking` order; the first trial
//! counts the steps since the calibration). The scored estimate of a frame is the
//! filter's after that frame's update (causal: no later frame is used), at the adapted
//! links where the guard follows and at the static Opt. links where it holds; each
//! trial's [`TrialState`] says how often and why it held.

use super::evaluate::{self, DigitErrors};
use crate::adapt::{observability, Adapter, GuardCounts};
use crate::calibration::Baseline;
use crate::error::Result;
use crate::model::{Digit, DigitModel, Sensors};
use crate::protocol::{SubjectData, Task, TrackingTrial};
use crate::settings::AdaptSettings;
use serde::{Deserialize, Serialize};

/// The filter's state at the end of one trial.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TrialState {
    pub trial: String,
    /// Offset of the adapted links from calibration \[mm\] (x1, y1).
    pub offset_mm: [f64; 2],
    /// Its standard deviation \[mm\].
    pub sd_mm: [f64; 2],
    /// Frames seen and frames that updated the state (the others lay outside the
    /// calibrated poses or did not close).
    pub frames: usize,
    pub updates: usize,
    /// Frames whose estimate used the adapted links, and frames the guard held at the
    /// static links, by reason (`crate::adapt::guard`): following v1 explained no
    /// significantly more (`held_no_change`), or the residuals' change was not explained
    /// by v1 (`held_unexplained`). The three add up to `frames`.
    #[serde(default)]
    pub followed: usize,
    #[serde(default)]
    pub held_no_change: usize,
    #[serde(default)]
    pub held_unexplained: usize,
}

/// One frame's estimate: joint angles \[rad\] and whether the linkage closed.
pub type FrameEstimate = ([f64; 3], bool);

/// One digit's adaptive run over a subject's trials.
#[derive(Clone, Debug, Default)]
pub struct AdaptiveRun {
    pub errors: DigitErrors,
    /// Per-frame estimate of the adapted links' offsets and sd, per trial \[mm\].
    pub frames: Vec<(String, Vec<[f64; 4]>)>,
    /// Per-frame estimate per trial (the adaptive trace of the report's Fig. 9).
    pub estimates: Vec<(String, Vec<FrameEstimate>)>,
    pub states: Vec<TrialState>,
}

/// Run the filter over `subject`'s trials of `model.digit`, starting at `links`.
pub fn run(
    model: &DigitModel,
    subject: &SubjectData,
    links: &[f64],
    l2: f64,
    segments: &[f64; 3],
    scoring: &crate::settings::ScoringSettings,
    settings: &AdaptSettings,
) -> Result<AdaptiveRun> {
    let d = model.digit;
    let baseline = Baseline::fit(model, links, l2, &subject.calibration[&d]);
    let prior = [settings.prior_sd_mm; 2];
    let mut ad =
        Adapter::new(model, links, l2, baseline, &prior, 0.0, settings).map_err(crate::error::Error::inconsistent)?;
    // Steps before each of this digit's trials.
    let mut steps = Vec::new();
    let mut last: isize = -1;
    for (pos, t) in subject.tracking.iter().enumerate() {
        if t.task.digit() == d {
            steps.push((pos as isize - last) as f64);
            last = pos as isize;
        }
    }
    let mut out = AdaptiveRun::default();
    let mut k = 0usize;
    let mut current: Option<String> = None;
    let mut counts = ((0usize, 0usize), GuardCounts::default());
    let finish = |ad: &Adapter, name: String, counts: ((usize, usize), GuardCounts), out: &mut AdaptiveRun| {
        let (a, sd) = ad.offset_and_sd();
        let (rows, ups) = ad.counts();
        let g = ad.guard_counts();
        out.states.push(TrialState {
            trial: name,
            offset_mm: a,
            sd_mm: sd,
            frames: rows - counts.0 .0,
            updates: ups - counts.0 .1,
            followed: g.followed - counts.1.followed,
            held_no_change: g.no_change - counts.1.no_change,
            held_unexplained: g.unexplained - counts.1.unexplained,
        });
    };
    let errors = evaluate::errors_by(model, segments, scoring, subject.trials_for(d), |t: &TrackingTrial, time, s| {
        if current.as_deref() != Some(t.name.as_str()) {
            if let Some(name) = current.take() {
                finish(&ad, name, counts, &mut out);
            }
            ad.new_recording(steps.get(k).copied().unwrap_or(1.0), settings);
            k += 1;
            counts = (ad.counts(), ad.guard_counts());
            current = Some(t.name.clone());
            out.frames.push((t.name.clone(), Vec::with_capacity(t.sensors.len())));
            out.estimates.push((t.name.clone(), Vec::with_capacity(t.sensors.len())));
        }
        let r = ad.step(time, s);
        let (a, sd) = ad.offset_and_sd();
        if let Some((_, v)) = out.frames.last_mut() {
            v.push([a[0], a[1], sd[0], sd[1]]);
        }
        if let Some((_, v)) = out.estimates.last_mut() {
            v.push((r.forward.theta, r.forward.closed));
        }
        r.forward
    });
    if let Some(name) = current.take() {
        finish(&ad, name, counts, &mut out);
    }
    out.errors = errors;
    Ok(out)
}

/// Whether a window of readings is at rest: every driving sensor (α2, β2, γ2) moves by
/// less than `tol` \[rad\].
fn at_rest(rows: &[Sensors], tol: f64) -> bool {
    let range = |f: fn(&Sensors) -> f64| {
        let (lo, hi) = rows.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), s| (l.min(f(s)), h.max(f(s))));
        hi - lo
    };
    range(|s| s.alpha2) < tol && range(|s| s.beta2) < tol && range(|s| s.gamma2) < tol
}

/// Observability of one digit, task and phase on one subject: medians over 1-s windows.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Observability {
    pub digit: Digit,
    pub task: Task,
    /// `rest` or `motion`.
    pub phase: String,
    pub windows: usize,
    /// Standard deviation \[mm\] to which one window determines each direction of the
    /// adapted links (best first), from the filter's own weighting (σ_r, τ).
    pub adapted_sd_mm: Vec<f64>,
    /// The same for every link (all n directions, best first).
    pub all_sd_mm: Vec<f64>,
    /// The best-determined direction of all links over the phase (pooled), components
    /// per link.
    pub best_direction: Vec<f64>,
    /// The weakest-determined direction of the adapted links (pooled), (x1, y1).
    pub weakest_adapted_direction: Vec<f64>,
}

/// The standard deviation a singular value `s` gives \[mm\], at most [`UNDETERMINED_MM`].
fn sd_of(s: f64, scale: f64) -> f64 {
    let sd = 1.0 / (s * scale);
    if sd.is_finite() {
        sd.min(UNDETERMINED_MM)
    } else {
        UNDETERMINED_MM
    }
}

/// The largest standard deviation reported (a direction the residuals do not see) \[mm\].
pub const UNDETERMINED_MM: f64 = 1e4;

/// Window length of the observability analysis \[s\] and the rest threshold \[deg\].
pub const WINDOW_S: f64 = 1.0;
pub const REST_DEG: f64 = 1.0;

/// The observability of the links of `model` from the redundant residuals on a
/// subject's trials, at the calibrated `links`.
pub fn observability_of(
    model: &DigitModel,
    subject: &SubjectData,
    links: &[f64],
    l2: f64,
    settings: &AdaptSettings,
) -> Vec<Observability> {
    let d = model.digit;
    let adapted = crate::adapt::adapted_indices(model, &settings.links).unwrap_or_else(|_| vec![0, 1]);
    let all: Vec<usize> = (0..model.kind.n_links()).collect();
    let mut tasks: Vec<Task> = subject.trials_for(d).map(|t| t.task).collect();
    tasks.dedup();
    let mut out = Vec::new();
    for task in tasks {
        for phase in ["rest", "motion"] {
            let (mut a_sd, mut all_sd) = (vec![Vec::new(); adapted.len()], vec![Vec::new(); all.len()]);
            let mut pooled = Vec::new();
            let mut windows = 0;
            for t in subject.trials_for(d).filter(|t| t.task == task) {
                let (Some(t0), Some(t1)) = (t.time_s.first(), t.time_s.last()) else { continue };
                let n = t.time_s.len();
                let rate = if t1 > t0 { (n - 1) as f64 / (t1 - t0) } else { continue };
                let w = ((WINDOW_S * rate).round() as usize).max(2);
                for chunk in t.sensors.chunks_exact(w) {
                    if at_rest(chunk, REST_DEG.to_radians()) != (phase == "rest") {
                        continue;
                    }
                    windows += 1;
                    pooled.extend_from_slice(chunk);
                    // The filter weights a row by dt/τ: scale the singular values so.
                    let scale = ((1.0 / rate) / settings.residual_correlation_s).sqrt();
                    let (sa, _) = observability(model, links, l2, chunk, &adapted, settings.residual_sd_deg);
                    let (sl, _) = observability(model, links, l2, chunk, &all, settings.residual_sd_deg);
                    for (v, s) in a_sd.iter_mut().zip(&sa) {
                        v.push(sd_of(*s, scale));
                    }
                    for (v, s) in all_sd.iter_mut().zip(&sl) {
                        v.push(sd_of(*s, scale));
                    }
                }
            }
            if windows == 0 {
                continue;
            }
            let (_, va) = observability(model, links, l2, &pooled, &adapted, settings.residual_sd_deg);
            let (_, vl) = observability(model, links, l2, &pooled, &all, settings.residual_sd_deg);
            let sign = |v: Vec<f64>| {
                let k = v.iter().enumerate().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs())).map_or(0, |x| x.0);
                let s = if v.get(k).copied().unwrap_or(0.0) < 0.0 { -1.0 } else { 1.0 };
                v.into_iter().map(|x| x * s).collect::<Vec<_>>()
            };
            out.push(Observability {
                digit: d,
                task,
                phase: phase.to_string(),
                windows,
                adapted_sd_mm: a_sd.into_iter().map(|v| crate::stats::median(&v).unwrap_or(f64::NAN)).collect(),
                all_sd_mm: all_sd.into_iter().map(|v| crate::stats::median(&v).unwrap_or(f64::NAN)).collect(),
                best_direction: vl.first().cloned().map(sign).unwrap_or_default(),
                weakest_adapted_direction: va.last().cloned().map(sign).unwrap_or_default(),
            });
        }
    }
    out
}
