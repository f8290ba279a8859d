//! Calibration benches (targets: index ≤ 5 ms, thumb ≤ 10 ms, one candidate's scoring on
//! a subject's tracking trials ≤ 2 ms). Synthetic data from the inverse model: flat 3 s,
//! MCP flexion 3 cycles over 8 s, 100 Hz; tracking 12 trials × 4 s × 120 Hz.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use exocal::calibrate::synthetic::{protocol, tracking_trials, Perturbation, ProtocolShape};
use exocal::calibrate::{calibrate_digit, CalibrationSettings};
use exocal::device::Device;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let dev = Device::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/devices/maestro-twin.toml")).unwrap();
    let pert = Perturbation {
        flat_offset: [(-3f64).to_radians(), 1.5f64.to_radians(), 0.5f64.to_radians()],
        coflex: 0.08,
        noise_rad: 0.15f64.to_radians(),
        seed: 3,
    };
    let settings = CalibrationSettings::default();
    let hl = 18.0;
    for (digit, k) in [("index", 6), ("thumb", 8)] {
        let m = dev.digit(digit).unwrap();
        let seg = m.segments_for_hand(hl);
        let mut links = m.nominal_links.clone();
        links[0] += 2.0;
        links[1] -= 1.5;
        links[2] = seg[0];
        links[5] -= 1.0;
        let data = protocol(m, &links, seg[1], &ProtocolShape::for_kind(m.kind), &pert).unwrap();
        let w: Vec<f64> = (0..k).map(|i| 1.0 + (i as f64 * 1.7) % 9.0).collect();
        let r = calibrate_digit(m, &data, &w, hl, seg[1], &settings);
        eprintln!(
            "{digit}: {} iterations ({} accepted), {}",
            r.solve.iterations, r.solve.accepted, r.solve.termination
        );
        c.bench_function(&format!("calibrate_{digit}"), |b| {
            b.iter(|| calibrate_digit(m, black_box(&data), black_box(&w), hl, seg[1], &settings))
        });
        // argmin's overhead (issue 12): the same LM through argmin's Executor and as a plain loop.
        let p = exocal::calibrate::problem_for(m, &data, &w, hl, seg[1], &settings);
        c.bench_function(&format!("lm_argmin_{digit}"), |b| {
            b.iter(|| exocal::calibrate::lm::solve(&p, black_box(&m.nominal_links), &settings.solver, false))
        });
        c.bench_function(&format!("lm_direct_{digit}"), |b| {
            b.iter(|| exocal::calibrate::lm::solve_direct(&p, black_box(&m.nominal_links), &settings.solver))
        });
    }
    let m = dev.digit("index").unwrap();
    let seg = m.segments_for_hand(hl);
    let trials = tracking_trials(m, &m.nominal_links, seg[1], &seg, 12, 4.0, 120.0).unwrap();
    let mut cand = m.nominal_links.clone();
    cand[0] += 1.0;
    c.bench_function("score_index_12x4s_120hz", |b| {
        b.iter(|| exocal::study::evaluate::score(m, black_box(&cand), seg[1], trials.iter()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
