//! The weight search of SPEC.md §4: per subject and scored digit, `samples` weight
//! vectors `w_k ~ U[low, high]`; calibrate with each, estimate the subject's tracking
//! trials of that digit, score = mean over the evaluated joints of the MAE \[deg\]; the
//! lowest score wins (ties: the lowest draw index).
//!
//! Determinism: the draws of (subject, digit) come from `ChaCha8Rng::seed_from_u64(seed)`
//! on stream `u64(sha256("<subject id>/<digit>")[..8])`, all `samples` vectors generated
//! sequentially up front, so each draw's weights depend only on (seed, subject id, digit,
//! draw index) — not on the thread count, the cohort's order, or which subjects run.
//! The calibrations run in parallel (rayon) and are collected in draw order.

use super::evaluate::{self, SCORED_DIGITS};
use crate::calibrate::{calibrate_digit, problem::n_terms};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::protocol::SubjectData;
use crate::settings::StudySettings;
use rand::distr::{Distribution, Uniform};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;

/// The search of one subject and digit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DigitSearch {
    /// Index of the winning draw (0-based).
    pub best_draw: usize,
    /// Its score \[deg\].
    pub best_score_deg: f64,
    /// Its weights.
    pub best_weights: Vec<f64>,
    /// The links it calibrates to \[mm\].
    pub best_links_mm: Vec<f64>,
    /// Score of every draw \[deg\].
    pub scores_deg: Vec<f64>,
    /// Best score so far per draw index \[deg\] (convergence curve).
    pub best_so_far_deg: Vec<f64>,
    /// Draws whose calibration did not converge (still scored).
    pub not_converged: usize,
}

/// One subject's searches, per digit.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SubjectSearch {
    pub subject: String,
    pub digits: BTreeMap<String, DigitSearch>,
}

/// The search stage's output.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct SearchResults {
    pub seed: u64,
    pub samples: usize,
    pub weight_range: [f64; 2],
    pub subjects: Vec<SubjectSearch>,
    /// Wall time of the stage \[s\] (not part of the comparison of two runs).
    pub wall_time_s: f64,
}

/// The ChaCha stream of a (subject, digit).
pub fn stream_id(subject: &str, digit: &str) -> u64 {
    let h = Sha256::digest(format!("{subject}/{digit}").as_bytes());
    u64::from_le_bytes(h[..8].try_into().expect("sha256 has 32 bytes"))
}

/// The `n` weight vectors of (subject, digit), `k` weights each, uniform in `range`.
pub fn draw_weights(seed: u64, subject: &str, digit: &str, k: usize, n: usize, range: [f64; 2]) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream_id(subject, digit));
    let u = Uniform::new_inclusive(range[0], range[1]).expect("range checked by StudySettings::check");
    (0..n).map(|_| (0..k).map(|_| u.sample(&mut rng)).collect()).collect()
}

/// The subjects the settings select, in the given order; an unknown id is an error.
pub fn select<'a>(subjects: &'a [SubjectData], settings: &StudySettings) -> Result<Vec<&'a SubjectData>> {
    match &settings.subjects {
        None => Ok(subjects.iter().collect()),
        Some(ids) => ids
            .iter()
            .map(|id| {
                subjects.iter().find(|s| &s.id == id).ok_or_else(|| {
                    Error::Usage(format!(
                        "the pipeline selects subject '{id}', the data have {}",
                        subjects.iter().map(|s| s.id.as_str()).collect::<Vec<_>>().join(", ")
                    ))
                })
            })
            .collect(),
    }
}

/// Check a subject has what the study needs for a digit.
pub(crate) fn check_subject(s: &SubjectData, digit: &str) -> Result<()> {
    if !s.calibration.contains_key(digit) {
        return Err(Error::Usage(format!("subject {}: no calibration recordings for digit '{digit}'", s.id)));
    }
    if s.trials_for(digit).next().is_none() {
        return Err(Error::Usage(format!("subject {}: no tracking trials scored on digit '{digit}'", s.id)));
    }
    Ok(())
}

/// L2 of the thumb (subject's segment 2), or the segment from hand length.
pub(crate) fn l2_for(s: &SubjectData, model: &crate::model::DigitModel) -> f64 {
    evaluate::segments(s, model)[1]
}

/// Run the weight search over the selected subjects (SPEC.md §4).
pub fn run_search(
    subjects: &[SubjectData],
    device: &Device,
    settings: &StudySettings,
    progress: bool,
) -> Result<SearchResults> {
    let start = std::time::Instant::now();
    settings.check().map_err(Error::Usage)?;
    let chosen = select(subjects, settings)?;
    let mut models = Vec::new();
    for d in SCORED_DIGITS {
        models.push(device.digit(d).map_err(Error::Usage)?);
    }
    for s in &chosen {
        for d in SCORED_DIGITS {
            check_subject(s, d)?;
        }
    }
    let n = settings.samples;
    // All draws up front, then one flat parallel map over (subject, digit, draw).
    let draws: Vec<Vec<Vec<Vec<f64>>>> = chosen
        .iter()
        .map(|s| {
            models
                .iter()
                .map(|m| draw_weights(settings.seed, &s.id, &m.name, n_terms(m.kind), n, settings.weight_range))
                .collect()
        })
        .collect();
    let jobs: Vec<(usize, usize, usize)> = (0..chosen.len())
        .flat_map(|si| (0..models.len()).flat_map(move |di| (0..n).map(move |k| (si, di, k))))
        .collect();
    let bar = progress_bar(jobs.len() as u64, progress);
    let cal = &settings.calibration;
    let outcomes: Vec<(f64, bool)> = jobs
        .par_iter()
        .map(|&(si, di, k)| {
            let s = chosen[si];
            let m = models[di];
            let l2 = l2_for(s, m);
            let c = calibrate_digit(m, &s.calibration[&m.name], &draws[si][di][k], s.hand_length_cm, l2, cal);
            let score = evaluate::score(m, &c.links_mm, l2, s.trials_for(&m.name));
            bar.inc(1);
            (score, c.solve.termination.converged())
        })
        .collect();
    bar.finish_and_clear();
    let mut out = Vec::new();
    let mut it = outcomes.into_iter();
    for (si, s) in chosen.iter().enumerate() {
        let mut digits = BTreeMap::new();
        for (di, m) in models.iter().enumerate() {
            let block: Vec<(f64, bool)> = it.by_ref().take(n).collect();
            let scores: Vec<f64> = block.iter().map(|b| b.0).collect();
            let mut best = 0;
            let mut best_so_far = Vec::with_capacity(n);
            for (k, &v) in scores.iter().enumerate() {
                // NaN never wins; ties keep the lower index.
                if v < scores[best] || scores[best].is_nan() && !v.is_nan() {
                    best = k;
                }
                best_so_far.push(scores[best]);
            }
            let w = draws[si][di][best].clone();
            let l2 = l2_for(s, m);
            let c = calibrate_digit(m, &s.calibration[&m.name], &w, s.hand_length_cm, l2, cal);
            digits.insert(
                m.name.clone(),
                DigitSearch {
                    best_draw: best,
                    best_score_deg: scores[best],
                    best_weights: w,
                    best_links_mm: c.links_mm,
                    scores_deg: scores,
                    best_so_far_deg: best_so_far,
                    not_converged: block.iter().filter(|b| !b.1).count(),
                },
            );
        }
        out.push(SubjectSearch { subject: s.id.clone(), digits });
    }
    Ok(SearchResults {
        seed: settings.seed,
        samples: n,
        weight_range: settings.weight_range,
        subjects: out,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// A progress bar on stderr, hidden when not wanted, when `-q` or when stderr is not a terminal.
pub(crate) fn progress_bar(len: u64, progress: bool) -> indicatif::ProgressBar {
    if !progress {
        return indicatif::ProgressBar::hidden();
    }
    crate::progress::bar(len, "search", "calibrations")
}
