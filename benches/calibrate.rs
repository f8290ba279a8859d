//! Calibration benches (targets: one index calibration ≤ 0.75 ms, one thumb
//! ≤ 1.5 ms; scoring one candidate on a subject's tracking trials). Synthetic data from
//! the inverse model: flat 3 s, MCP flexion 3 cycles over 8 s, 100 Hz (index 300 + 800
//! samples); tracking 12 trials × 4 s × 120 Hz.
//!
//! Each run also writes the two calibration problems it times to
//! `target/bench-problems/{index,thumb}.json` (device constants, samples, weights, prior,
//! and exocal's solution), which `benches/scipy_peer.sh` solves with SciPy's LM.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use exocal::calibrate::problem::PreparedData;
use exocal::calibrate::synthetic::{protocol, tracking_trials, Perturbation, ProtocolShape};
use exocal::calibrate::DigitInput;
use exocal::device::Device;
use exocal::model::Digit;
use exocal::settings::CalibrationSettings;
use exocal::study::evaluate::{score, score_prepared, PreparedTrials};
use serde_json::json;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let pert = Perturbation {
        flat_offset: [(-3f64).to_radians(), 1.5f64.to_radians(), 0.5f64.to_radians()],
        coflex: 0.08,
        noise_rad: 0.15f64.to_radians(),
        seed: 3,
    };
    let settings = CalibrationSettings::default();
    let hl = 18.0;
    let out_dir = root.join("target/bench-problems");
    std::fs::create_dir_all(&out_dir).unwrap();
    for (digit, k) in [(Digit::Index, 6), (Digit::Thumb, 8)] {
        let m = dev.digit(digit).unwrap();
        let seg = m.segments_for_hand(hl);
        let mut links = m.nominal_links.clone();
        links[0] += 2.0;
        links[1] -= 1.5;
        links[2] = seg[0];
        links[5] -= 1.0;
        let data = protocol(m, &links, seg[1], &ProtocolShape::for_kind(m.kind), &pert).unwrap();
        let w: Vec<f64> = (0..k).map(|i| 1.0 + (i as f64 * 1.7) % 9.0).collect();
        let r = DigitInput::new(m, &data, hl, seg[1], &settings).calibrate(&w);
        eprintln!(
            "{digit}: {} iterations ({} accepted), {}, cost {:.6e}",
            r.solve.iterations, r.solve.accepted, r.solve.termination, r.solve.cost
        );
        let sensors = |v: &[exocal::model::Sensors]| -> Vec<[f64; 5]> {
            v.iter().map(|s| [s.alpha2, s.beta2, s.gamma2, s.delta1, s.delta2]).collect()
        };
        let problem = json!({
            "digit": digit,
            "kind": if k == 6 { "finger" } else { "thumb" },
            "b1": m.b1, "psi0": m.psi0, "loop2": [m.loop2.0, m.loop2.1],
            "loop3": m.loop3.map(|(d, a)| vec![d, a]),
            "l2": seg[1],
            "nominal_links": m.nominal_links,
            "weights": w,
            // The prior the calibration uses (scaled by the mean weight), not the unscaled one.
            "prior": exocal::calibrate::prior_for(m, hl, &w, &settings),
            "flat": sensors(&data.flat.sensors),
            "mcp": sensors(&data.mcp.sensors),
            "solver": settings.solver,
            "exocal": {"links": r.links_mm, "cost": r.solve.cost, "iterations": r.solve.iterations},
        });
        std::fs::write(out_dir.join(format!("{digit}.json")), serde_json::to_string(&problem).unwrap()).unwrap();
        c.bench_function(&format!("calibrate_{digit}"), |b| {
            b.iter(|| DigitInput::new(m, black_box(&data), hl, seg[1], &settings).calibrate(black_box(&w)))
        });
        let pre = PreparedData::new(m, &data);
        c.bench_function(&format!("calibrate_prepared_{digit}"), |b| {
            b.iter(|| {
                DigitInput::new(m, black_box(&data), hl, seg[1], &settings).calibrate_prepared(&pre, black_box(&w))
            })
        });
        // The LM solve alone, through argmin's Executor.
        let p = exocal::calibrate::DigitInput::new(m, &data, hl, seg[1], &settings).problem(&w);
        c.bench_function(&format!("lm_argmin_{digit}"), |b| {
            b.iter(|| exocal::calibrate::lm::solve(&p, black_box(&m.nominal_links), &settings.solver, false))
        });
    }
    let m = dev.digit(Digit::Index).unwrap();
    let seg = m.segments_for_hand(hl);
    let trials = tracking_trials(m, &m.nominal_links, seg[1], &seg, 12, 4.0, 120.0).unwrap();
    let mut cand = m.nominal_links.clone();
    cand[0] += 1.0;
    c.bench_function("score_index_12x4s_120hz", |b| b.iter(|| score(m, black_box(&cand), seg[1], trials.iter())));
    let pre = PreparedTrials::new(m, trials.iter());
    c.bench_function("score_prepared_index_12x4s_120hz", |b| {
        b.iter(|| score_prepared(m, &pre, black_box(&cand), seg[1]))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
