//! Tier-2 (exact Jacobian vs finite differences) and tier-3 (recovery) tests of the
//! calibration, plus a comparison with a quasi-Newton solve (the
//! paper's fminunc) and the input checks.

use super::solver::LeastSquares;
use super::synthetic::{protocol, Perturbation, ProtocolShape};
use super::*;
use crate::calibration::Termination;
use crate::device::Device;
use crate::model::Digit;
use crate::model::DigitModel;
use crate::settings::{InputChecks, PriorSettings, SolverSettings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::Path;

pub(crate) fn twin_device() -> Device {
    Device::load(&Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join("pipelines/devices/maestro-twin.toml"))
        .unwrap()
}

/// True links of a synthetic donning (nominal plus offsets of a few mm).
pub(crate) fn true_links(m: &DigitModel) -> Vec<f64> {
    let off: &[f64] = match m.kind {
        crate::model::DigitKind::Finger => &[2.5, -2.0, 1.5, 0.8, 1.2, -1.2],
        crate::model::DigitKind::Thumb => &[2.0, -1.5, 1.0, 0.6, 1.0, -1.0, 0.8, -1.0],
    };
    m.nominal_links.iter().zip(off).map(|(a, b)| a + b).collect()
}

fn settings(prior: PriorSettings) -> CalibrationSettings {
    CalibrationSettings { prior, ..CalibrationSettings::default() }
}

fn noisy() -> Perturbation {
    Perturbation {
        flat_offset: [(-3f64).to_radians(), 1.5f64.to_radians(), 0.0],
        coflex: 0.08,
        noise_rad: 0.15f64.to_radians(),
        seed: 7,
    }
}

const L2: f64 = 35.0;
const HL: f64 = 18.5;

#[test]
fn index_recovery_without_prior_fixes_all_but_x2_minus_x3() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let truth = true_links(m);
    let data = protocol(m, &truth, L2, &ProtocolShape::for_kind(m.kind), &Perturbation::default()).unwrap();
    let cal = DigitInput::new(m, &data, HL, L2, &settings(PriorSettings::none())).calibrate(&[1.0; 6]);
    let x = &cal.links_mm;
    assert!(cal.solve.cost < 1e-10, "cost {} ({:?})", cal.solve.cost, cal.solve);
    assert!(cal.solve.termination.converged(), "{:?}", cal.solve.termination);
    for i in [0, 1, 3, 5] {
        assert!((x[i] - truth[i]).abs() < 0.05, "link {i}: {} vs {}", x[i], truth[i]);
    }
    assert!(((x[2] + x[4]) - (truth[2] + truth[4])).abs() < 0.05, "x2 + x3: {x:?} vs {truth:?}");
    let problem = CalibrationProblem::new(m, &data, &[1.0; 6], Prior::none(m), L2);
    let id = diagnostics::identifiability(&problem, x, &diagnostics::Unmodelled::NONE);
    assert_eq!(id.near_null.len(), 1, "{id:#?}");
    assert_eq!(id.near_null[0].description, "x2 − x3", "{id:#?}");
    assert!(id.standard_errors_mm.is_none(), "singular without a prior: {id:#?}");
    // Every other direction is well determined.
    let sv = &id.singular_values;
    assert!(sv[4] / sv[0] > 1e-4, "{sv:?}");
}

#[test]
fn thumb_recovery_without_prior_fixes_all_but_x1_plus_x2() {
    let dev = twin_device();
    let m = dev.digit(Digit::Thumb).unwrap();
    let truth = true_links(m);
    let data = protocol(m, &truth, L2, &ProtocolShape::for_kind(m.kind), &Perturbation::default()).unwrap();
    let cal = DigitInput::new(m, &data, HL, L2, &settings(PriorSettings::none())).calibrate(&[1.0; 8]);
    let x = &cal.links_mm;
    assert!(cal.solve.cost < 1e-10, "cost {} ({:?})", cal.solve.cost, cal.solve);
    for i in [1, 3, 4, 5, 6, 7] {
        assert!((x[i] - truth[i]).abs() < 0.05, "link {i}: {x:?} vs {truth:?}");
    }
    assert!(((x[0] - x[2]) - (truth[0] - truth[2])).abs() < 0.05, "x1 − x2: {x:?} vs {truth:?}");
    let problem = CalibrationProblem::new(m, &data, &[1.0; 8], Prior::none(m), L2);
    let id = diagnostics::identifiability(&problem, x, &diagnostics::Unmodelled::NONE);
    assert_eq!(id.near_null.len(), 1, "{id:#?}");
    assert_eq!(id.near_null[0].description, "x1 + x2", "{id:#?}");
}

#[test]
fn default_prior_anchors_x2_and_keeps_determined_combinations() {
    let dev = twin_device();
    for (digit, k) in [(Digit::Index, 6), (Digit::Thumb, 8)] {
        let m = dev.digit(digit).unwrap();
        let truth = true_links(m);
        let data = protocol(m, &truth, L2, &ProtocolShape::for_kind(m.kind), &Perturbation::default()).unwrap();
        let w = vec![1.0; k];
        let cal = DigitInput::new(m, &data, HL, L2, &CalibrationSettings::default()).calibrate(&w);
        let x = &cal.links_mm;
        let anthro = m.segments_for_hand(HL)[0];
        assert!((x[2] - anthro).abs() < 0.5, "{digit}: x2 {} vs anthropometric {anthro}", x[2]);
        assert!(cal.solve.termination.converged(), "{digit}: {:?}", cal.solve);
        type Combination = Box<dyn Fn(&[f64]) -> f64>;
        let (det, combo): (Vec<usize>, Combination) = if k == 6 {
            (vec![0, 1, 3, 5], Box::new(|v: &[f64]| v[2] + v[4]))
        } else {
            (vec![1, 3, 4, 5, 6, 7], Box::new(|v: &[f64]| v[0] - v[2]))
        };
        for i in det {
            assert!((x[i] - truth[i]).abs() < 0.05, "{digit} link {i}: {x:?} vs {truth:?}");
        }
        assert!((combo(x) - combo(&truth)).abs() < 0.05, "{digit}: {x:?} vs {truth:?}");
        // With the prior rows the standard errors exist; the data Jacobian still has the
        // free direction.
        let problem = CalibrationProblem::new(m, &data, &w, Prior::new(m, HL, &PriorSettings::default()), L2);
        let id = diagnostics::identifiability(&problem, x, &diagnostics::Unmodelled::NONE);
        let se = id.standard_errors_mm.as_ref().expect("invertible with the prior");
        assert!(se.iter().all(|v| v.is_finite()), "{digit}: {se:?}");
        let free = if k == 6 { "x2 − x3" } else { "x1 + x2" };
        assert_eq!(id.near_null.iter().map(|d| d.description.as_str()).collect::<Vec<_>>(), vec![free], "{digit}");
        eprintln!("{digit}: correlated pairs {:?}, sv {:?}", id.correlated_pairs, id.singular_values);
        // The stated unmodelled errors only add to B (positive semi-definite terms), so no
        // standard error shrinks, and the MCP-proportional term widens at least one link.
        let widen = |u: diagnostics::Unmodelled| {
            diagnostics::identifiability(&problem, x, &u).standard_errors_mm.expect("invertible with the prior")
        };
        let gain = widen(diagnostics::Unmodelled { reference_sd_rad: 0.0, mcp_gain_sd: 0.1 });
        let both = widen(diagnostics::Unmodelled { reference_sd_rad: 3f64.to_radians(), mcp_gain_sd: 0.1 });
        for j in 0..k.min(se.len()) {
            assert!(gain[j] >= se[j] * (1.0 - 1e-12), "{digit} link {j}: {} < {}", gain[j], se[j]);
            assert!(both[j] >= gain[j] * (1.0 - 1e-12), "{digit} link {j}: {} < {}", both[j], gain[j]);
        }
        assert!(gain.iter().zip(se).any(|(g, s)| *g > 1.1 * s), "{digit}: {gain:?} vs {se:?}");
    }
}

#[test]
fn exact_jacobian_matches_finite_differences() {
    let dev = twin_device();
    for digit in [Digit::Index, Digit::Thumb] {
        let m = dev.digit(digit).unwrap();
        let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
        let k = problem::n_terms(m.kind);
        let w: Vec<f64> = (0..k).map(|i| 0.5 + i as f64).collect();
        let p = CalibrationProblem::new(m, &data, &w, Prior::new(m, HL, &PriorSettings::default()), L2);
        let x = m.nominal_links.clone();
        let j = p.jacobian(&x);
        let nr = p.n_residuals();
        let h = 1e-5;
        let mut worst: f64 = 0.0;
        for c in 0..x.len() {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[c] += h;
            xm[c] -= h;
            let (mut rp, mut rm) = (vec![0.0; nr], vec![0.0; nr]);
            p.residuals(&xp, &mut rp);
            p.residuals(&xm, &mut rm);
            let col_scale = (0..nr).map(|r| j[(r, c)].abs()).fold(0.0, f64::max);
            for r in 0..nr {
                let fd = (rp[r] - rm[r]) / (2.0 * h);
                worst = worst.max((fd - j[(r, c)]).abs() / col_scale);
            }
        }
        assert!(worst < 1e-6, "{digit}: worst relative Jacobian error {worst}");
        // The normal equations agree with the full Jacobian.
        let n = x.len();
        let mut a = nalgebra::DMatrix::zeros(n, n);
        let mut g = nalgebra::DVector::zeros(n);
        let (cost, _) = p.normal_equations(&x, &mut a, &mut g);
        let mut r = vec![0.0; nr];
        p.residuals(&x, &mut r);
        let rv = nalgebra::DVector::from_vec(r);
        assert!((cost - rv.norm_squared()).abs() < 1e-12 * cost.max(1e-300));
        assert!((a - j.transpose() * &j).amax() < 1e-9 * (j.transpose() * &j).amax());
        assert!((g - j.transpose() * rv).amax() < 1e-12);
    }
}

#[test]
#[ignore = "slow (minutes): tight-tolerance BFGS on 6 problems; cargo test --release -- --ignored lm_is_never_beaten"]
fn lm_is_never_beaten_by_bfgs_from_the_same_start() {
    // argmin's BFGS (the paper's solver family) with tolerances far tighter than fminunc's.
    let tight = crate::settings::BfgsSettings {
        optimality_tolerance: 1e-14,
        step_tolerance: 1e-14,
        function_tolerance: 0.0,
        max_iterations: 300,
        max_function_evaluations_per_param: 200,
        gradient: crate::settings::GradientSource::Exact,
        line_search: crate::settings::LineSearchKind::MoreThuente,
    };
    let dev = twin_device();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut worst_gain: f64 = f64::NEG_INFINITY;
    for draw in 0..6 {
        let digit = if draw % 2 == 0 { Digit::Index } else { Digit::Thumb };
        let m = dev.digit(digit).unwrap();
        let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
        let w: Vec<f64> = (0..problem::n_terms(m.kind)).map(|_| rng.random_range(0.0..10.0)).collect();
        let s = CalibrationSettings::default();
        let ours = DigitInput::new(m, &data, HL, L2, &s).calibrate(&w);
        let p = DigitInput::new(m, &data, HL, L2, &s).problem(&w);
        let res = super::bfgs::solve(&p, &m.nominal_links, &tight, false);
        assert!(res.iterations > 0, "draw {draw}: BFGS did not iterate: {res:?}");
        // How much lower BFGS got, relative to our cost (positive = BFGS better).
        let gain = (ours.solve.cost - res.cost) / ours.solve.cost;
        worst_gain = worst_gain.max(gain);
        assert!(
            gain <= 1e-8,
            "draw {draw} ({digit}, w = {w:?}): BFGS {:e} < LM {:e} ({:?})",
            res.cost,
            ours.solve.cost,
            ours.solve
        );
    }
    eprintln!("largest relative BFGS improvement over LM: {worst_gain:e}");
}

#[test]
fn lm_rejects_steps_that_do_not_close_and_reports_status() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
    let s = CalibrationSettings {
        solver: SolverSettings { max_iter: 2, ..SolverSettings::default() },
        ..CalibrationSettings::default()
    };
    let cal = DigitInput::new(m, &data, HL, L2, &s).calibrate(&[1.0; 6]);
    assert_eq!(cal.solve.termination, Termination::MaxIterations);
    assert_eq!(cal.solve.iterations, 2);
    assert!(cal.solve.cost < cal.solve.initial_cost);
    // Every accepted point closes (the start closes).
    let full = DigitInput::new(m, &data, HL, L2, &CalibrationSettings::default()).calibrate(&[1.0; 6]);
    assert_eq!(full.not_closed, 0);
    assert!(full.solve.cost <= cal.solve.cost);
}

#[test]
fn bad_weights_are_refused_naming_the_digit() {
    let dev = twin_device();
    let m = dev.digit(Digit::Thumb).unwrap();
    let e = problem::check_weights(m, &[1.0; 6]).unwrap_err().to_string();
    assert!(e.contains("thumb") && e.contains("expected 8"), "{e}");
    let e = problem::check_weights(m, &[1.0, 1.0, -0.5, 1.0, 1.0, 1.0, 1.0, 1.0]).unwrap_err().to_string();
    assert!(e.contains("w3") && e.contains("-0.5"), "{e}");
    assert!(problem::check_weights(m, &[0.0; 8]).is_ok());
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("w.json");
    std::fs::write(&f, r#"{"index": [1, 2, 3, 4, 5, 6], "thumb": [1, 2, 3]}"#).unwrap();
    let e = run::load_weights(&f, &dev).unwrap_err().to_string();
    assert!(e.contains("w.json") && e.contains("thumb") && e.contains("found 3"), "{e}");
    std::fs::write(&f, r#"{"index": [1, 2, 3, 4, 5, 6]}"#).unwrap();
    assert_eq!(run::load_weights(&f, &dev).unwrap()[&Digit::Index], vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
}

#[test]
fn input_checks_refuse_short_and_moving_flat_phases() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &Perturbation::default()).unwrap();
    let c = InputChecks::default();
    assert!(input::check_phase(&data.flat, &c, true).is_ok());
    assert!(input::check_phase(&data.mcp, &c, false).is_ok());
    let e = input::check_phase(&data.mcp, &c, true).unwrap_err().to_string();
    assert!(e.contains("not static"), "{e}");
    let mut short = data.flat.clone();
    short.time_s.truncate(40);
    short.sensors.truncate(40);
    let e = input::check_phase(&short, &c, true).unwrap_err().to_string();
    assert!(e.contains("too short") && e.contains("40 samples"), "{e}");
}

/// Issue 5's recovery test on the twin's own calibration trials: with every twin error
/// off and λ = 0, the flat and MCP-flexion recordings give back the true links that the
/// protocol determines (index x1, y1, y2, y3, x2 + x3; thumb y1, y2, x3, y3, x4, y4,
/// x1 − x2) within 0.05 mm, at a cost below 1e-10.
#[test]
fn recovery_from_the_twins_error_free_calibration_trials() {
    use crate::protocol::{CalibrationData, PhaseData};
    use crate::twin::cohort::Cohort;
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let mut c = Cohort::load(&root.join("datasets/maestro-twin/cohort.toml")).unwrap();
    c.spec.errors.disable_all();
    c.spec.subjects.truncate(2);
    let ids: Vec<String> = c.spec.subjects.iter().map(|s| s.id.clone()).collect();
    c.spec.streams.subjects_without_sync.retain(|id| ids.contains(id));
    let dev = Device::load(&c.device_path).unwrap();
    let subjects = crate::twin::simulate_cohort(&c, &dev).unwrap();
    let decimate = 5; // 500 Hz → 100 Hz
    for s in &subjects {
        let trial = |name: &str| s.trials.iter().find(|t| t.plan.name == name).unwrap();
        let (flat, mcp) = (trial("flat"), trial("mcp_flexion"));
        for (d, digit) in crate::twin::DIGITS.iter().enumerate() {
            let m = dev.digit(*digit).unwrap();
            let phase = |t: &crate::twin::TrialOut| PhaseData {
                time_s: t.time_s.iter().step_by(decimate).copied().collect(),
                sensors: t.readings[d].iter().step_by(decimate).copied().collect(),
            };
            let data = CalibrationData { flat: phase(flat), mcp: phase(mcp) };
            let truth = &flat.links_mm[d];
            assert_eq!(truth, &mcp.links_mm[d], "no slippage between the two calibration trials");
            let l2 = s.truth[d].segments_mm[1];
            let w = vec![1.0; problem::n_terms(m.kind)];
            let cal =
                DigitInput::new(m, &data, s.spec.hand_length_cm, l2, &settings(PriorSettings::none())).calibrate(&w);
            let x = &cal.links_mm;
            assert!(cal.solve.cost < 1e-10, "{} {digit}: cost {}", s.spec.id, cal.solve.cost);
            let (exact, combo): (&[usize], f64) = match m.kind {
                crate::model::DigitKind::Finger => (&[0, 1, 3, 5], (x[2] + x[4]) - (truth[2] + truth[4])),
                crate::model::DigitKind::Thumb => (&[1, 3, 4, 5, 6, 7], (x[0] - x[2]) - (truth[0] - truth[2])),
            };
            for &i in exact {
                assert!((x[i] - truth[i]).abs() < 0.05, "{} {digit} link {i}: {} vs {}", s.spec.id, x[i], truth[i]);
            }
            assert!(combo.abs() < 0.05, "{} {digit}: determined combination off by {combo}", s.spec.id);
        }
    }
}

/// The solver's fast normal equations equal `JᵀJ`, `Jᵀr` and `‖r‖²` built from the
/// dual-number Jacobian (the oracle) to 1e-12 relative, at the nominal links and at
/// perturbed ones; DigitInput gives calibrate_digit's result exactly.
#[test]
fn fast_normal_equations_match_the_dual_number_oracle() {
    let dev = twin_device();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for digit in [Digit::Index, Digit::Middle, Digit::Thumb] {
        let m = dev.digit(digit).unwrap();
        let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
        let k = problem::n_terms(m.kind);
        let w: Vec<f64> = (0..k).map(|_| rng.random_range(0.0..10.0)).collect();
        let p = CalibrationProblem::new(m, &data, &w, Prior::new(m, HL, &PriorSettings::default()), L2);
        let n = m.nominal_links.len();
        for trial in 0..5 {
            let x: Vec<f64> = m.nominal_links.iter().map(|v| v + rng.random_range(-1.5..1.5) * trial as f64).collect();
            let j = p.jacobian(&x);
            let mut r = vec![0.0; p.n_residuals()];
            let open_r = p.residuals(&x, &mut r);
            let rv = nalgebra::DVector::from_vec(r);
            // Residuals from the dual-number forward model, too.
            let f = |s: &crate::model::Sensors| m.forward(&x, L2, s);
            let open_dual = data.flat.sensors.iter().chain(&data.mcp.sensors).filter(|s| !f(s).closed).count();
            assert_eq!(open_r, open_dual, "{digit} trial {trial}");
            let mut a = nalgebra::DMatrix::zeros(n, n);
            let mut g = nalgebra::DVector::zeros(n);
            let (cost, open) = p.normal_equations(&x, &mut a, &mut g);
            assert_eq!(open, open_dual);
            let jtj = j.transpose() * &j;
            let jtr = j.transpose() * &rv;
            assert!((cost - rv.norm_squared()).abs() <= 1e-12 * cost, "{digit}: cost {cost} vs {}", rv.norm_squared());
            assert!((&a - &jtj).amax() <= 1e-12 * jtj.amax(), "{digit}: JtJ off by {}", (&a - &jtj).amax());
            assert!((&g - &jtr).amax() <= 1e-12 * jtr.amax().max(1e-300), "{digit}: Jtr off by {}", (&g - &jtr).amax());
        }
        let settings = CalibrationSettings::default();
        let a = DigitInput::new(m, &data, HL, L2, &settings).calibrate(&w);
        let pre = PreparedData::new(m, &data);
        let b = DigitInput::new(m, &data, HL, L2, &settings).calibrate_prepared(&pre, &w);
        assert_eq!(a.links_mm, b.links_mm);
        assert_eq!(a.solve.cost, b.solve.cost);
        // The rows kept at the start give the same normal equations there, bit for bit, and
        // so the same calibration; another point or another l2 does not use them.
        let started = PreparedData::new(m, &data).with_start(m, &m.nominal_links, L2);
        assert!(started.has_start(&m.nominal_links, L2));
        assert!(!started.has_start(&m.nominal_links, L2 + 1.0));
        assert!(!pre.has_start(&m.nominal_links, L2));
        let mut x1 = m.nominal_links.clone();
        x1[0] += 1e-9;
        assert!(!started.has_start(&x1, L2));
        let prior = Prior::new(m, HL, &PriorSettings::default());
        let plain = CalibrationProblem::with_prepared(m, &data, &pre, &w, prior.clone(), L2);
        let kept = CalibrationProblem::with_prepared(m, &data, &started, &w, prior, L2);
        let eq = |p: &CalibrationProblem<'_>| {
            let mut a = nalgebra::DMatrix::zeros(n, n);
            let mut g = nalgebra::DVector::zeros(n);
            let (cost, open) = p.normal_equations(&m.nominal_links, &mut a, &mut g);
            (a, g, cost.to_bits(), open)
        };
        assert_eq!(eq(&plain), eq(&kept), "{digit}");
        let c = DigitInput::new(m, &data, HL, L2, &settings).calibrate_prepared(&started, &w);
        assert_eq!((&a.links_mm, a.solve.cost.to_bits()), (&c.links_mm, c.solve.cost.to_bits()), "{digit}");
        // The data cost (final cost less the prior) equals a fresh pass.
        let (dc, open) = p.data_cost(&a.links_mm);
        assert!((a.data_cost - dc).abs() <= 1e-12 * a.solve.cost, "{digit}: {} vs {dc}", a.data_cost);
        assert_eq!(open, a.not_closed);
    }
}

#[test]
fn prior_strength_does_not_depend_on_the_scale_of_the_weights() {
    // w and 5·w are the same weighting: with the prior scaled by the mean weight they give
    // the same links.
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
    let s = CalibrationSettings::default();
    let w = vec![1.0, 2.0, 0.5, 3.0, 1.5, 0.8];
    let w5: Vec<f64> = w.iter().map(|v| 5.0 * v).collect();
    let a = DigitInput::new(m, &data, HL, L2, &s).calibrate(&w);
    let b = DigitInput::new(m, &data, HL, L2, &s).calibrate(&w5);
    for (x, y) in a.links_mm.iter().zip(&b.links_mm) {
        assert!((x - y).abs() < 1e-5, "{:?} vs {:?}", a.links_mm, b.links_mm);
    }
    assert!((b.data_cost / a.data_cost - 5.0).abs() < 1e-6, "data cost keeps the weights as drawn");
    let (l1, l5) = (prior_for(m, HL, &w, &s).lambda[2], prior_for(m, HL, &w5, &s).lambda[2]);
    assert!((l1 - mean_weight(&w)).abs() < 1e-12 && (l5 - 5.0 * l1).abs() < 1e-12, "{l1} {l5}");
}

#[test]
fn single_mean_normalisation_is_one_over_the_total_sample_count() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
    let (nf, nm) = (data.flat.sensors.len() as f64, data.mcp.sensors.len() as f64);
    assert!(nf != nm, "the test needs phases of different length");
    let w = vec![1.0, 2.0, 0.5, 3.0, 1.5, 0.8];
    let s = CalibrationSettings::default();
    let x = m.nominal_links.clone();
    let per_phase = DigitInput::new(m, &data, HL, L2, &s).problem(&w);
    let s_single = CalibrationSettings { normalisation: Normalisation::SingleMean, ..s.clone() };
    let single = DigitInput::new(m, &data, HL, L2, &s_single).problem(&w);
    // Split per phase with weights of one phase only: per-phase mean × N_phase/N.
    let wf = vec![1.0, 2.0, 0.5, 3.0, 0.0, 0.0];
    let wm = vec![0.0, 0.0, 0.0, 0.0, 1.5, 0.8];
    let cf = DigitInput::new(m, &data, HL, L2, &s).problem(&wf).data_cost(&x).0;
    let cm = DigitInput::new(m, &data, HL, L2, &s).problem(&wm).data_cost(&x).0;
    assert!((per_phase.data_cost(&x).0 - (cf + cm)).abs() < 1e-12);
    let want = (cf * nf + cm * nm) / (nf + nm);
    assert!((single.data_cost(&x).0 - want).abs() < 1e-12 * want, "{} vs {want}", single.data_cost(&x).0);
}

#[test]
fn effective_sample_size_of_bias_noise_and_alternation() {
    use super::diagnostics::effective_sample_size;
    // A constant bias over a static phase is about one observation.
    assert!(effective_sample_size(&[0.01; 400]) < 1.01);
    // Alternating residuals: no positive correlation, every sample counts.
    let alt: Vec<f64> = (0..400).map(|i| if i % 2 == 0 { 1.0 } else { -1.0 }).collect();
    assert_eq!(effective_sample_size(&alt), 400.0);
    // White noise: close to N; AR(1) with φ = 0.9: about N·(1 − φ)/(1 + φ) ≈ N/19.
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let white: Vec<f64> = (0..4000).map(|_| rng.random_range(-1.0..1.0)).collect();
    let nw = effective_sample_size(&white);
    assert!(nw > 2500.0, "{nw}");
    let mut ar = vec![0.0f64; 4000];
    for i in 1..ar.len() {
        ar[i] = 0.9 * ar[i - 1] + white[i];
    }
    let na = effective_sample_size(&ar);
    assert!((100.0..420.0).contains(&na), "{na}");
}

#[test]
fn bfgs_runs_through_argmin_with_fminunc_limits_and_lm_logs_its_costs() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
    let w = vec![1.0; 6];
    let mut s = CalibrationSettings::default();
    let lm = solve_problem(m, &DigitInput::new(m, &data, HL, L2, &s).problem(&w), &s, true);
    assert!(lm.solve.termination.converged());
    assert_eq!(lm.solve.cost_trace.len(), lm.solve.iterations, "one observed cost per argmin iteration");
    assert!((lm.solve.cost_trace.last().unwrap() - lm.solve.cost).abs() <= 1e-15);
    let ev = lm.solve.evaluations as usize;
    assert!(ev >= lm.solve.iterations && ev <= lm.solve.iterations + 1, "{:?}", lm.solve);
    s.solver.method = SolverMethod::Bfgs;
    s.solver.bfgs.max_function_evaluations_per_param = 2; // 12 evaluations
    let b = DigitInput::new(m, &data, HL, L2, &s).calibrate(&w);
    assert_eq!(b.solve.termination, Termination::MaxEvaluations, "{:?}", b.solve);
    assert!(b.solve.evaluations >= 12 && b.solve.cost < b.solve.initial_cost);
    s.solver.bfgs.max_function_evaluations_per_param = 100;
    s.solver.bfgs.max_iterations = 3;
    let c = DigitInput::new(m, &data, HL, L2, &s).calibrate(&w);
    assert_eq!((c.solve.termination, c.solve.iterations), (Termination::MaxIterations, 3));
}

/// Why argmin's BFGS with Moré–Thuente spends 2n + 1 evaluations per iteration with
/// forward differences although it takes about one trial per iteration: every trial
/// evaluates cost and gradient, and argmin's BFGS evaluates the gradient again at the
/// accepted point. The interpolating line search evaluates only the cost at trials, so
/// the accepted point's gradient is the one gradient of the iteration.
#[test]
fn line_searches_spend_evaluations_as_documented() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let data = protocol(m, &true_links(m), L2, &ProtocolShape::for_kind(m.kind), &noisy()).unwrap();
    let s = CalibrationSettings::default();
    let p = DigitInput::new(m, &data, HL, L2, &s).problem(&[1.0, 2.0, 3.0, 1.0, 2.0, 3.0]);
    let n = m.nominal_links.len() as u64;
    let mut b = crate::settings::BfgsSettings {
        gradient: crate::settings::GradientSource::ForwardDifference,
        max_function_evaluations_per_param: 40,
        ..Default::default()
    };
    let (mt, c) = super::bfgs::solve_counted(&p, &m.nominal_links, &b, false);
    let it = mt.iterations as u64;
    assert!(it > 3 && mt.cost < mt.initial_cost, "{mt:?}");
    assert_eq!(c.gradient_calls, c.cost_calls + it, "a gradient per trial plus one per iteration: {c:?}");
    assert_eq!(mt.evaluations, c.cost_calls + n * c.gradient_calls);
    assert!(mt.evaluations >= (2 * n + 1) * it, "{mt:?}");
    b.line_search = crate::settings::LineSearchKind::Interpolating;
    let (ip, c) = super::bfgs::solve_counted(&p, &m.nominal_links, &b, false);
    let it = ip.iterations as u64;
    assert_eq!(c.gradient_calls, 1 + it, "one gradient per iteration: {c:?}");
    assert!(c.cost_calls > it, "at least one trial per iteration: {c:?}");
    assert_eq!(ip.evaluations, c.cost_calls + n * c.gradient_calls);
    // Same budget: about twice the iterations, and a cost no worse than Moré–Thuente's.
    assert!(ip.iterations as f64 >= 1.5 * mt.iterations as f64, "{} vs {}", ip.iterations, mt.iterations);
    assert!(ip.cost <= mt.cost * (1.0 + 1e-9) && ip.cost < ip.initial_cost, "{} vs {}", ip.cost, mt.cost);
}
