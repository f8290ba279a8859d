//! The weight search of docs/protocol.md §4: per subject and scored digit, `samples` weight
//! vectors `w_k ~ U[low, high]`; calibrate with each, estimate the subject's tracking
//! trials of that digit, score = mean over the evaluated joints of the MAE \[deg\]; the
//! lowest score wins (ties: the lowest draw index).
//!
//! Determinism: the draws of (subject, digit) come from `ChaCha8Rng::seed_from_u64(seed)`
//! on stream `u64(sha256("<subject id>/<digit>")[..8])`, the `samples` vectors drawn
//! in sequence, so each draw's weights depend only on (seed, subject id, digit, draw
//! index) — not on the thread count, the cohort's order, which subjects run or how the
//! search is split into shards (a shard seeks to its first draw). The calibrations run
//! in parallel (rayon) and are collected in draw order; [`run_search`] is the whole
//! search as one shard ([`run_search_shard`]), assembled as `exocal merge` assembles
//! many.

use super::evaluate::{self, SCORED_DIGITS};
use super::shard::{Provenance, SearchShard, Shard, UnitResult};
use crate::calibrate::{calibrate_prepared, problem::n_terms, PreparedData};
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
    /// Final cost of every draw's calibration (where its solver stopped) \[rad²\].
    #[serde(default)]
    pub draw_costs: Vec<f64>,
    /// Calibrated links of every draw \[mm\] (the solver-gap stage compares them with the
    /// minimum of the same cost).
    #[serde(default)]
    pub draw_links_mm: Vec<Vec<f64>>,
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
    draw_weights_range(seed, subject, digit, k, 0..n, range)
}

/// The weight vectors `draws` of (subject, digit): the same as `draw_weights(…)[draws]`
/// without generating the draws before them. Each weight takes one `u64` (two ChaCha
/// words) of the stream, so draw `j` starts at word `2·k·j`.
pub fn draw_weights_range(
    seed: u64,
    subject: &str,
    digit: &str,
    k: usize,
    draws: std::ops::Range<usize>,
    range: [f64; 2],
) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream_id(subject, digit));
    rng.set_word_pos(2 * k as u128 * draws.start as u128);
    let u = Uniform::new_inclusive(range[0], range[1]).expect("range checked by StudySettings::check");
    draws.map(|_| (0..k).map(|_| u.sample(&mut rng)).collect()).collect()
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

/// Run the weight search over the selected subjects (docs/protocol.md §4): the whole search as
/// one shard, assembled exactly as [`super::merge`] assembles a set of shards.
pub fn run_search(
    subjects: &[SubjectData],
    device: &Device,
    settings: &StudySettings,
    progress: bool,
) -> Result<SearchResults> {
    let start = std::time::Instant::now();
    let part = run_search_shard(subjects, device, settings, Shard::WHOLE, progress)?;
    let units: Vec<&UnitResult> = part.units.iter().collect();
    let mut results = super::merge::assemble(&part, &units).map_err(Error::Usage)?;
    results.wall_time_s = start.elapsed().as_secs_f64();
    Ok(results)
}

/// The winning draw of `scores` and the best score so far per draw: NaN never wins,
/// ties keep the lower index (all NaN: draw 0).
pub fn best_so_far(scores: &[f64]) -> (usize, Vec<f64>) {
    let mut best = 0;
    let mut curve = Vec::with_capacity(scores.len());
    for (k, &v) in scores.iter().enumerate() {
        if v < scores[best] || scores[best].is_nan() && !v.is_nan() {
            best = k;
        }
        curve.push(scores[best]);
    }
    (best, curve)
}

/// Run the work units of one shard of the search (module [`super::shard`]): every
/// selected subject is checked, only the shard's draws are calibrated and scored.
pub fn run_search_shard(
    subjects: &[SubjectData],
    device: &Device,
    settings: &StudySettings,
    shard: Shard,
    progress: bool,
) -> Result<SearchShard> {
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
    let ids: Vec<String> = chosen.iter().map(|s| s.id.clone()).collect();
    let units = super::shard::plan(&ids, &SCORED_DIGITS, n, shard);
    // (subject, model) of each unit and its draws, then one flat parallel map over
    // (unit, draw).
    let at: Vec<(usize, usize)> = units
        .iter()
        .map(|u| {
            let si = ids.iter().position(|i| *i == u.subject).expect("planned from ids");
            let di = SCORED_DIGITS.iter().position(|d| *d == u.digit).expect("planned from SCORED_DIGITS");
            (si, di)
        })
        .collect();
    let draws: Vec<Vec<Vec<f64>>> = units
        .iter()
        .zip(&at)
        .map(|(u, &(si, di))| {
            let m = models[di];
            draw_weights_range(
                settings.seed,
                &chosen[si].id,
                &m.name,
                n_terms(m.kind),
                u.start..u.end,
                settings.weight_range,
            )
        })
        .collect();
    let jobs: Vec<(usize, usize)> =
        (0..units.len()).flat_map(|ui| (0..units[ui].end - units[ui].start).map(move |k| (ui, k))).collect();
    // Sensor-only terms once per unit (subject, digit): the recordings do not change per draw.
    let prepared: Vec<(PreparedData, evaluate::PreparedTrials)> = at
        .par_iter()
        .map(|&(si, di)| {
            let (s, m) = (chosen[si], models[di]);
            // Every draw starts from the nominal links: their unweighted rows there once.
            let pre = PreparedData::new(m, &s.calibration[&m.name]).with_start(m, &m.nominal_links, l2_for(s, m));
            (pre, evaluate::PreparedTrials::new(m, s.trials_for(&m.name)))
        })
        .collect();
    let bar = progress_bar(jobs.len() as u64, progress);
    let cal = &settings.calibration;
    let outcomes: Vec<(f64, bool, f64, Vec<f64>)> = jobs
        .par_iter()
        .map(|&(ui, k)| {
            let (si, di) = at[ui];
            let s = chosen[si];
            let m = models[di];
            let l2 = l2_for(s, m);
            let (pre, trials) = &prepared[ui];
            let c = calibrate_prepared(m, &s.calibration[&m.name], pre, &draws[ui][k], s.hand_length_cm, l2, cal);
            let score = evaluate::score_prepared(m, trials, &c.links_mm, l2);
            bar.inc(1);
            (score, c.solve.termination.converged(), c.solve.cost, c.links_mm)
        })
        .collect();
    bar.finish_and_clear();
    let mut out = Vec::new();
    let mut it = outcomes.into_iter();
    for (ui, u) in units.iter().enumerate() {
        let block: Vec<(f64, bool, f64, Vec<f64>)> = it.by_ref().take(u.end - u.start).collect();
        let scores: Vec<f64> = block.iter().map(|b| b.0).collect();
        let (best, _) = best_so_far(&scores);
        let w = draws[ui][best].clone();
        out.push(UnitResult {
            subject: u.subject.clone(),
            digit: u.digit.clone(),
            start: u.start,
            end: u.end,
            scores_deg: scores,
            not_converged: block.iter().filter(|b| !b.1).count(),
            best_draw: u.start + best,
            best_weights: w,
            best_links_mm: block[best].3.clone(),
            draw_costs: block.iter().map(|b| b.2).collect(),
            draw_links_mm: block.into_iter().map(|b| b.3).collect(),
        });
    }
    Ok(SearchShard {
        format: super::shard::FORMAT.to_string(),
        shard,
        provenance: Provenance::default(),
        seed: settings.seed,
        samples: n,
        weight_range: settings.weight_range,
        subjects: ids,
        digits: SCORED_DIGITS.iter().map(|d| d.to_string()).collect(),
        units: out,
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
