//! The study's summary assembled and checked: [`Summary::from_parts`] fills a
//! [`Summary`] from the stages' plain Rust inputs (the percent changes, the cohort means,
//! the mean weights and the statistics are computed here, once); [`Summary::load`] reads
//! `reports/summary.json` back strictly and [`Summary::check`]s its internal consistency:
//! the percent changes must be those of the MAEs, the cohort block that of the subjects,
//! the mean weights the mean of the per-subject optima, and the statistics those the
//! subjects give (recomputed). The schema itself, the nouns, is [`super::summary`]; this
//! file sits above it and above the statistics.

use super::metrics::{mean, ByDigit, MaeByMethod, Method, Metric, Metrics, PctByMethod};
use super::scoring::{CohortScoring, SubjectScoring};
use super::statistics::{AvgRowCi, Comparison};
use super::summary::{CohortSummary, Curve, Settings, StudyParts, SubjectSummary, Summary, WeightSet, SCHEMA};
use crate::error::{Error, Result};
use crate::settings::ThumbL2;
use std::collections::BTreeMap;
use std::path::Path;

const TOL: f64 = 1e-6;

/// A study summary that is not consistent in itself; the message names the key and what
/// was expected. [`Summary::load`] converts it into [`Error::Invalid`] naming the file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum StudySummaryError {
    /// Another schema than this version's.
    #[error("schema is \"{found}\", expected \"{SCHEMA}\"")]
    Schema { found: String },
    /// No subjects.
    #[error("subjects: empty, expected at least one subject")]
    NoSubjects,
    /// A value that is not the one recomputed from the rest of the summary.
    #[error("{key} is {found}, expected {expected}")]
    Mismatch { key: String, found: String, expected: String },
    /// A key whose value breaks a rule (a count, a duplicate); `message` says how.
    #[error("{key} {message}")]
    At { key: String, message: String },
}

impl StudySummaryError {
    fn mismatch(key: impl Into<String>, found: impl ToString, expected: impl Into<String>) -> Self {
        StudySummaryError::Mismatch { key: key.into(), found: found.to_string(), expected: expected.into() }
    }

    fn at(key: impl Into<String>, message: impl Into<String>) -> Self {
        StudySummaryError::At { key: key.into(), message: message.into() }
    }
}

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= TOL * (1.0 + a.abs().max(b.abs()))
}

impl Summary {
    /// Assemble a summary: per-subject percent changes, the cohort means and their
    /// percent changes, and the mean weights are computed here. The result passes
    /// [`Summary::check`]; inconsistent inputs (no subjects, weight vectors of unequal
    /// length, …) are [`Error::Inconsistent`].
    pub fn from_parts(parts: StudyParts) -> Result<Summary> {
        let mean_weights = |get: fn(&ByDigit<Vec<f64>>) -> &Vec<f64>| -> Vec<f64> {
            let k = parts.subjects.first().map_or(0, |s| get(&s.optimal_weights).len());
            (0..k)
                .map(|i| {
                    mean(parts.subjects.iter().map(|s| get(&s.optimal_weights).get(i).copied().unwrap_or(f64::NAN)))
                })
                .collect()
        };
        let weights = ByDigit {
            thumb: WeightSet {
                per_subject: parts.subjects.iter().map(|s| s.optimal_weights.thumb.clone()).collect(),
                mean: mean_weights(|w| &w.thumb),
            },
            index: WeightSet {
                per_subject: parts.subjects.iter().map(|s| s.optimal_weights.index.clone()).collect(),
                mean: mean_weights(|w| &w.index),
            },
        };
        let subjects: Vec<SubjectSummary> = parts
            .subjects
            .into_iter()
            .map(|s| SubjectSummary {
                pct_change: s.mae.pct_change(),
                id: s.id,
                hand_length_cm: s.hand_length_cm,
                hand_width_cm: s.hand_width_cm,
                mae: s.mae,
                sync: s.sync,
                best_score_by_draw: ByDigit {
                    thumb: Curve(s.best_score_by_draw.thumb),
                    index: Curve(s.best_score_by_draw.index),
                },
                identifiability: s.identifiability,
                links: s.links,
                scoring: s.scoring,
            })
            .collect();
        let (statistics, table2_avg_ci95, cohort_scoring) = derived_statistics(&parts.settings, &subjects);
        let summary = Summary {
            provenance: parts.provenance,
            schema: SCHEMA.into(),
            settings: parts.settings,
            cohort: cohort_of(&subjects),
            subjects,
            weights,
            trajectories: parts.trajectories,
            pinch: parts.pinch,
            pinch_gesture: parts.pinch_gesture,
            statistics,
            table2_avg_ci95,
            cohort_scoring,
            adaptive: parts.adaptive,
        };
        summary.check().map_err(|m| Error::inconsistent(format!("summary from the study stages: {m}")))?;
        Ok(summary)
    }

    /// Read and check `reports/summary.json`; every error names the file.
    pub fn load(path: &Path) -> Result<Summary> {
        let s: Summary = crate::files::load_json(path)?;
        s.check().map_err(|e| Error::invalid(path, e))?;
        Ok(s)
    }

    /// Internal consistency; the message says which key and what was expected.
    pub fn check(&self) -> std::result::Result<(), StudySummaryError> {
        if self.schema != SCHEMA {
            return Err(StudySummaryError::Schema { found: self.schema.clone() });
        }
        if self.subjects.is_empty() {
            return Err(StudySummaryError::NoSubjects);
        }
        let mut ids = std::collections::BTreeSet::new();
        for (i, s) in self.subjects.iter().enumerate() {
            if !ids.insert(&s.id) {
                return Err(StudySummaryError::at(format!("subjects[{i}].id"), format!("\"{}\" appears twice", s.id)));
            }
            check_pct(&s.mae, &s.pct_change, &format!("subjects[{i}] ({})", s.id))?;
        }
        let expected = cohort_of(&self.subjects);
        for (name, a, b) in [
            ("hand_length_cm", self.cohort.hand_length_cm, expected.hand_length_cm),
            ("hand_width_cm", self.cohort.hand_width_cm, expected.hand_width_cm),
        ] {
            if !close(a, b) {
                return Err(StudySummaryError::mismatch(
                    format!("cohort.{name}"),
                    a,
                    format!("the subjects' mean {b}"),
                ));
            }
        }
        for m in Method::ALL {
            for k in Metric::ALL {
                let (a, b) = (self.cohort.mae.get(m).get(k), expected.mae.get(m).get(k));
                if !close(a, b) {
                    return Err(StudySummaryError::mismatch(
                        format!("cohort.mae.{}.{}", m.key(), k.key()),
                        a,
                        format!("the subjects' mean {b}"),
                    ));
                }
            }
        }
        check_pct(&self.cohort.mae, &self.cohort.pct_change, "cohort")?;
        let n = self.subjects.len();
        for (digit, w) in self.weights.iter() {
            if w.per_subject.len() != n {
                return Err(StudySummaryError::at(
                    format!("weights.{digit}.per_subject"),
                    format!("has {} rows for {n} subjects", w.per_subject.len()),
                ));
            }
            for (i, row) in w.per_subject.iter().enumerate() {
                if row.len() != w.mean.len() {
                    return Err(StudySummaryError::at(
                        format!("weights.{digit}.per_subject[{i}]"),
                        format!("has {} weights, mean has {}", row.len(), w.mean.len()),
                    ));
                }
            }
            for (k, &m) in w.mean.iter().enumerate() {
                let e = mean(w.per_subject.iter().map(|r| r[k]));
                if !close(m, e) {
                    return Err(StudySummaryError::mismatch(
                        format!("weights.{digit}.mean[{k}]"),
                        m,
                        format!("the per-subject mean {e}"),
                    ));
                }
            }
        }
        self.check_statistics()?;
        for (t, task) in self.trajectories.tasks.iter().enumerate() {
            let n = task.time_s.len();
            for j in &task.joints {
                for (name, v) in [
                    ("mocap_deg", &j.mocap_deg),
                    ("uncalibrated_deg", &j.uncalibrated_deg),
                    ("even_deg", &j.even_deg),
                    ("optimal_deg", &j.optimal_deg),
                    ("adaptive_deg", &j.adaptive_deg),
                ] {
                    if v.len() != n && !(name == "adaptive_deg" && v.is_empty()) {
                        return Err(StudySummaryError::at(
                            format!("trajectories.tasks[{t}] ({}) joint {} {name}", task.trial, j.joint),
                            format!("has {} samples for {n} times", v.len()),
                        ));
                    }
                }
            }
            for (method, frames) in &task.frames_not_closed {
                if let Some(&k) = frames.iter().find(|&&k| k >= n) {
                    return Err(StudySummaryError::at(
                        format!("trajectories.tasks[{t}] ({}) frames_not_closed.{method}", task.trial),
                        format!("names frame {k} of {n}"),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// The statistics, Avg-row intervals and cohort scoring of `subjects`.
fn derived_statistics(settings: &Settings, subjects: &[SubjectSummary]) -> (Vec<Comparison>, AvgRowCi, CohortScoring) {
    let maes: Vec<&MaeByMethod> = subjects.iter().map(|s| &s.mae).collect();
    let (seed, n) = (settings.seed, settings.bootstrap_resamples);
    let scoring: Vec<(&MaeByMethod, &SubjectScoring)> = subjects.iter().map(|s| (&s.mae, &s.scoring)).collect();
    (
        super::statistics::comparisons(seed, n, &maes),
        super::statistics::avg_row_ci(seed, n, &maes),
        CohortScoring::of(&scoring),
    )
}

impl Summary {
    /// `statistics`, `table2_avg_ci95` and `cohort_scoring` must be those of the subjects
    /// (recomputed with the recorded seed and resamples), and each subject's uncalibrated
    /// MAEs those of the recorded baseline choice.
    fn check_statistics(&self) -> std::result::Result<(), StudySummaryError> {
        let (stats, ci, scoring) = derived_statistics(&self.settings, &self.subjects);
        if stats.len() != self.statistics.len() {
            return Err(StudySummaryError::at(
                "statistics",
                format!("has {} entries, expected {}", self.statistics.len(), stats.len()),
            ));
        }
        for (i, (a, b)) in self.statistics.iter().zip(&stats).enumerate() {
            let same = a.comparison == b.comparison
                && a.metric == b.metric
                && a.n == b.n
                && [(a.mean_diff, b.mean_diff), (a.ci95[0], b.ci95[0]), (a.ci95[1], b.ci95[1])]
                    .iter()
                    .chain(&[(a.sign_test_p, b.sign_test_p), (a.wilcoxon_p, b.wilcoxon_p)])
                    .all(|(x, y)| close(*x, *y));
            if !same {
                return Err(StudySummaryError::mismatch(
                    format!("statistics[{i}] ({} {})", a.comparison, a.metric),
                    format!("{a:?}"),
                    format!("from the subjects {b:?}"),
                ));
            }
        }
        for m in Method::CALIBRATED {
            for k in Metric::ALL {
                let (a, b) = (self.table2_avg_ci95.get(m).map(|c| c.get(k)), ci.get(m).map(|c| c.get(k)));
                let ok = match (a, b) {
                    (Some(a), Some(b)) => close(a[0], b[0]) && close(a[1], b[1]),
                    (None, None) => true, // a method without an Avg-row interval (adaptive)
                    _ => false,
                };
                if !ok {
                    return Err(StudySummaryError::mismatch(
                        format!("table2_avg_ci95.{}.{}", m.key(), k.key()),
                        format!("{a:?}"),
                        format!("{b:?}"),
                    ));
                }
            }
        }
        let same_metrics = |a: &Metrics, b: &Metrics| Metric::ALL.iter().all(|&k| close(a.get(k), b.get(k)));
        let maps_same = |a: &BTreeMap<ThumbL2, Metrics>, b: &BTreeMap<ThumbL2, Metrics>| {
            a.len() == b.len() && a.iter().zip(b).all(|((ka, va), (kb, vb))| ka == kb && same_metrics(va, vb))
        };
        let c = &self.cohort_scoring;
        let ok = Method::ALL.iter().all(|&m| same_metrics(c.mae_motion.get(m), scoring.mae_motion.get(m)))
            && maps_same(&c.uncalibrated_by_thumb_l2, &scoring.uncalibrated_by_thumb_l2)
            && maps_same(&c.optimal_pct_change_by_thumb_l2, &scoring.optimal_pct_change_by_thumb_l2)
            && same_metrics(&c.optimal_pct_change_motion, &scoring.optimal_pct_change_motion);
        if !ok {
            return Err(StudySummaryError::at("cohort_scoring", "is not the subjects' means (recomputed)"));
        }
        for (i, s) in self.subjects.iter().enumerate() {
            match s.scoring.uncalibrated_by_thumb_l2.get(&self.settings.baseline_thumb_l2) {
                Some(u) if same_metrics(u, &s.mae.uncalibrated) => {}
                other => {
                    return Err(StudySummaryError::mismatch(
                        format!(
                            "subjects[{i}] ({}).scoring.uncalibrated_by_thumb_l2.{}",
                            s.id, self.settings.baseline_thumb_l2
                        ),
                        format!("{other:?}"),
                        "mae.uncalibrated (the baseline the settings name)",
                    ))
                }
            }
        }
        Ok(())
    }
}

fn check_pct(mae: &MaeByMethod, pct: &PctByMethod, place: &str) -> std::result::Result<(), StudySummaryError> {
    let expected = mae.pct_change();
    for m in Method::CALIBRATED {
        for k in Metric::ALL {
            let (a, b) = (pct.get(m).map_or(f64::NAN, |p| p.get(k)), expected.get(m).map_or(f64::NAN, |p| p.get(k)));
            if !close(a, b) {
                return Err(StudySummaryError::mismatch(
                    format!("{place}.pct_change.{}.{}", m.key(), k.key()),
                    a,
                    format!("100·(uncal − {})/uncal of its MAEs = {b}", m.key()),
                ));
            }
        }
    }
    Ok(())
}

/// The cohort block of `subjects`: mean hand size, mean MAEs, percent change of the means.
pub fn cohort_of(subjects: &[SubjectSummary]) -> CohortSummary {
    let maes: Vec<&MaeByMethod> = subjects.iter().map(|s| &s.mae).collect();
    let m = |f: fn(&MaeByMethod) -> &Metrics| Metrics::mean(maes.iter().map(|x| f(x)));
    let mae = MaeByMethod {
        uncalibrated: m(|x| &x.uncalibrated),
        even: m(|x| &x.even),
        optimal: m(|x| &x.optimal),
        loso: m(|x| &x.loso),
        adaptive: m(|x| &x.adaptive),
    };
    CohortSummary {
        hand_length_cm: mean(subjects.iter().map(|s| s.hand_length_cm)),
        hand_width_cm: mean(subjects.iter().map(|s| s.hand_width_cm)),
        pct_change: mae.pct_change(),
        mae,
    }
}
