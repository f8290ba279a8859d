//! Tests of the study stages on small synthetic cohorts built with the inverse model.

use super::average::run_average;
use super::metrics::Metrics;
use super::results::SearchResults;
use super::search::{draw_weights, run_search};
use super::validate::run_validate;
use crate::calibrate::synthetic::{protocol, tracking_trials, Perturbation, ProtocolShape};
use crate::device::Device;
use crate::model::Digit;
use crate::protocol::SubjectData;
use crate::settings::CalibrationSettings;
use crate::settings::StudySettings;
use std::collections::BTreeMap;

fn device() -> Device {
    exocal_testkit::twin_device()
}

/// A subject whose donning is offset from nominal by `k`-dependent amounts, with a flat
/// pose that is not exactly the reference and PIP/IP co-flexion (so weights matter).
fn subject(dev: &Device, k: usize) -> SubjectData {
    let hl = 17.0 + 0.6 * k as f64;
    let mut calibration = BTreeMap::new();
    let mut segments_mm = BTreeMap::new();
    let mut tracking = Vec::new();
    for d in [Digit::Index, Digit::Thumb] {
        let m = dev.digit(d).unwrap();
        let seg = m.segments_for_hand(hl);
        let sign = if k.is_multiple_of(2) { 1.0 } else { -1.0 };
        let mut links: Vec<f64> = m
            .nominal_links
            .iter()
            .enumerate()
            .map(|(i, v)| v + sign * (0.5 + 0.3 * k as f64) * ((i * 7 + k) as f64).sin())
            .collect();
        links[2] = seg[0];
        let pert = Perturbation {
            flat_offset: [
                (-2.0 - k as f64).to_radians() * if d == Digit::Index { 1.0 } else { 0.0 },
                1f64.to_radians(),
                0.5f64.to_radians(),
            ],
            coflex: 0.08,
            noise_rad: 0.1f64.to_radians(),
            seed: 100 + k as u64,
        };
        calibration.insert(d, protocol(m, &links, seg[1], &ProtocolShape::for_kind(m.kind), &pert).unwrap());
        tracking.extend(tracking_trials(m, &links, seg[1], &seg, 4, 2.0, 60.0).unwrap());
        segments_mm.insert(d, seg);
    }
    SubjectData {
        id: format!("S{}", k + 1),
        hand_length_cm: hl,
        hand_width_cm: 8.0 + 0.2 * k as f64,
        calibration,
        segments_mm,
        tracking,
        sync: Vec::new(),
        pinch: Vec::new(),
    }
}

fn settings(samples: usize) -> StudySettings {
    StudySettings {
        seed: 42,
        samples,
        weight_range: [0.0, 10.0],
        subjects: None,
        calibration: CalibrationSettings::default(),
        adapt: Default::default(),
        baseline: Default::default(),
        scoring: Default::default(),
    }
}

fn strip_time(mut r: SearchResults) -> SearchResults {
    r.wall_time_s = 0.0;
    r
}

#[test]
fn search_is_independent_of_the_thread_count() {
    let dev = device();
    let subjects: Vec<SubjectData> = (0..2).map(|k| subject(&dev, k)).collect();
    let s = settings(6);
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| strip_time(run_search(&subjects, &dev, &s, false).unwrap()))
    };
    let one = run(1);
    let two = run(2);
    assert_eq!(one, two);
    // The winner is the argmin (lowest index on ties) and the curve is its running minimum.
    for subj in &one.subjects {
        for (d, ds) in &subj.digits {
            let min = ds.scores_deg.iter().copied().fold(f64::INFINITY, f64::min);
            assert_eq!(ds.best_score_deg, min, "{d}");
            assert_eq!(ds.best_draw, ds.scores_deg.iter().position(|v| *v == min).unwrap());
            assert!(ds.best_so_far_deg.windows(2).all(|w| w[1] <= w[0]));
            assert_eq!(*ds.best_so_far_deg.last().unwrap(), min);
            assert_eq!(
                ds.best_weights,
                draw_weights(42, &subj.subject, *d, ds.best_weights.len(), 6, [0.0, 10.0])[ds.best_draw]
            );
            // The scores differ between draws: the weights matter with these errors.
            let max = ds.scores_deg.iter().copied().fold(0.0, f64::max);
            assert!(max - min > 1e-3, "{d}: {:?}", ds.scores_deg);
        }
    }
}

#[test]
fn draws_depend_only_on_seed_subject_digit_and_index() {
    let a = draw_weights(1, "S1", Digit::Index, 6, 10, [0.0, 10.0]);
    let b = draw_weights(1, "S1", Digit::Index, 6, 20, [0.0, 10.0]);
    assert_eq!(a[..], b[..10]);
    assert_ne!(a, draw_weights(1, "S2", Digit::Index, 6, 10, [0.0, 10.0]));
    assert_ne!(a, draw_weights(1, "S1", Digit::Thumb, 6, 10, [0.0, 10.0]));
    assert_ne!(a, draw_weights(2, "S1", Digit::Index, 6, 10, [0.0, 10.0]));
    let all: Vec<f64> = b.concat();
    assert!(all.iter().all(|w| (0.0..=10.0).contains(w)));
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    assert!((mean - 5.0).abs() < 1.0, "{mean}");
}

#[test]
fn average_and_loso_are_means_of_the_optima() {
    let dev = device();
    let subjects: Vec<SubjectData> = (0..3).map(|k| subject(&dev, k)).collect();
    let search = run_search(&subjects, &dev, &settings(4), false).unwrap();
    let avg = run_average(&search).unwrap();
    for (d, w) in &avg.weights {
        let opt: Vec<&Vec<f64>> = search.subjects.iter().map(|s| &s.digits[d].best_weights).collect();
        for k in 0..opt[0].len() {
            let m = (opt[0][k] + opt[1][k] + opt[2][k]) / 3.0;
            assert!((w.mean[k] - m).abs() < 1e-12);
            let l1 = (opt[1][k] + opt[2][k]) / 2.0;
            assert!((w.loso["S1"][k] - l1).abs() < 1e-12);
        }
        assert_eq!(w.per_subject.iter().map(|p| p.subject.as_str()).collect::<Vec<_>>(), ["S1", "S2", "S3"]);
    }
    let mut one = search.clone();
    one.subjects.truncate(1);
    assert!(run_average(&one).is_err());
}

#[test]
fn validation_improves_on_uncalibrated_and_table_ii_uses_cohort_means() {
    let dev = device();
    let subjects: Vec<SubjectData> = (0..3).map(|k| subject(&dev, k)).collect();
    let s = settings(4);
    let search = run_search(&subjects, &dev, &s, false).unwrap();
    let avg = run_average(&search).unwrap();
    let v = run_validate(&subjects, &dev, &s, &avg).unwrap();
    assert_eq!(v.subjects.len(), 3);
    let c = &v.cohort_mean_mae;
    // Calibration with the known protocol errors still beats the nominal links here.
    assert!(c.even.index_tip_mm < c.uncalibrated.index_tip_mm, "{c:#?}");
    assert!(c.optimal.thumb_ip_deg < c.uncalibrated.thumb_ip_deg, "{c:#?}");
    // Avg row: percent change of the cohort-mean MAEs.
    let want = 100.0 * (c.uncalibrated.index_pip_deg - c.optimal.index_pip_deg) / c.uncalibrated.index_pip_deg;
    assert!((v.cohort_percent_change.optimal.index_pip_deg - want).abs() < 1e-9);
    let s0 = &v.subjects[0];
    let want =
        100.0 * (s0.mae.uncalibrated.thumb_mcp_deg - s0.mae.even.thumb_mcp_deg) / s0.mae.uncalibrated.thumb_mcp_deg;
    assert!((s0.percent_change.even.thumb_mcp_deg - want).abs() < 1e-9);
    // The even-weights calibration is the one `calibrate` makes with even weights.
    assert_eq!(s0.calibrations[&crate::study::metrics::Method::Even][&Digit::Index].weights, vec![1.0; 6]);
    // Results pass through JSON unchanged (stages hand them over as files).
    let back: super::validate::ValidationResults = serde_json::from_str(&serde_json::to_string(&v).unwrap()).unwrap();
    assert_eq!(back.subjects.len(), v.subjects.len());
    let json = serde_json::to_value(v.subjects[0].mae).unwrap();
    for m in ["uncalibrated", "even", "optimal", "loso"] {
        for k in ["thumb_mcp_deg", "thumb_ip_deg", "thumb_tip_mm", "index_mcp_deg", "index_pip_deg", "index_tip_mm"] {
            assert!(json[m][k].is_number(), "{m}.{k}");
        }
    }
}

#[test]
fn percent_change_is_relative_to_uncalibrated() {
    let u = Metrics {
        thumb_mcp_deg: 10.0,
        thumb_ip_deg: 20.0,
        thumb_tip_mm: 4.0,
        index_mcp_deg: 5.0,
        index_pip_deg: 8.0,
        index_tip_mm: 2.0,
    };
    let m = Metrics {
        thumb_mcp_deg: 5.0,
        thumb_ip_deg: 25.0,
        thumb_tip_mm: 1.0,
        index_mcp_deg: 5.0,
        index_pip_deg: 2.0,
        index_tip_mm: 0.5,
    };
    let p = Metrics::pct_change(&u, &m);
    assert_eq!(
        [p.thumb_mcp_deg, p.thumb_ip_deg, p.thumb_tip_mm, p.index_mcp_deg, p.index_pip_deg, p.index_tip_mm],
        [50.0, -25.0, 75.0, 0.0, 75.0, 75.0]
    );
}

#[test]
fn missing_data_and_unknown_subjects_are_errors() {
    let dev = device();
    let mut s = subject(&dev, 0);
    let mut st = settings(2);
    st.subjects = Some(vec!["S9".into()]);
    let e = run_search(std::slice::from_ref(&s), &dev, &st, false).unwrap_err().to_string();
    assert!(e.contains("S9") && e.contains("S1"), "{e}");
    s.calibration.remove(&Digit::Thumb);
    let e = run_search(std::slice::from_ref(&s), &dev, &settings(2), false).unwrap_err().to_string();
    assert!(e.contains("S1") && e.contains("thumb"), "{e}");
}

/// The search's prepared scoring (fast kernel) equals `score` (the model's
/// `joint_angles`) to 1e-12 deg, for index and thumb, at nominal and perturbed links.
#[test]
fn prepared_score_equals_score() {
    use super::evaluate::{score, score_prepared, PreparedTrials};
    let dev = device();
    for digit in [Digit::Index, Digit::Thumb] {
        let m = dev.digit(digit).unwrap();
        let seg = m.segments_for_hand(18.0);
        let mut truth = m.nominal_links.clone();
        truth[0] += 1.5;
        truth[5] -= 1.0;
        let trials = tracking_trials(m, &truth, seg[1], &seg, 3, 2.0, 60.0).unwrap();
        let pre = PreparedTrials::new(m, trials.iter());
        for (k, dx) in [0.0, 0.7, -1.3, 2.9].iter().enumerate() {
            let mut links = m.nominal_links.clone();
            let n = links.len();
            links[k % n] += dx;
            links[(3 * k + 1) % n] -= 0.5 * dx;
            let want = score(m, &links, seg[1], trials.iter());
            let got = score_prepared(m, &pre, &links, seg[1]);
            assert!(want > 0.01, "{digit}: score {want} too small to tell");
            assert!((got - want).abs() < 1e-12, "{digit} {k}: {got} vs {want}");
        }
    }
}

#[test]
fn a_pinch_trial_enters_no_search_score_or_validation() {
    let dev = device();
    let plain: Vec<SubjectData> = (0..3).map(|k| subject(&dev, k)).collect();
    // The same subjects with a pinch trial whose readings and mocap are far from the truth:
    // were it scored anywhere, the numbers below would move.
    let with_pinch: Vec<SubjectData> = plain
        .iter()
        .map(|s| {
            let mut s = s.clone();
            let t = &s.tracking[0];
            let digit = t.task.digit();
            let mut p =
                crate::protocol::PinchTrial { name: "pinch".into(), time_s: t.time_s.clone(), ..Default::default() };
            p.sensors.insert(
                digit,
                t.sensors.iter().map(|x| crate::model::Sensors { alpha2: x.alpha2 + 0.5, ..*x }).collect(),
            );
            p.mocap_theta.insert(digit, t.mocap_theta.iter().map(|m| [m[0] + 1.0, m[1] - 1.0, m[2]]).collect());
            s.pinch.push(p);
            s
        })
        .collect();
    let s = settings(4);
    let run = |subjects: &[SubjectData]| {
        let search = strip_time(run_search(subjects, &dev, &s, false).unwrap());
        let avg = run_average(&search).unwrap();
        let mut v = run_validate(subjects, &dev, &s, &avg).unwrap();
        v.wall_time_s = 0.0;
        (serde_json::to_value(&search).unwrap(), serde_json::to_value(&v).unwrap())
    };
    assert_eq!(run(&plain), run(&with_pinch));
}
