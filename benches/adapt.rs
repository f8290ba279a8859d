//! The adaptive filter per row (target ≥ 200,000 rows/s per digit, i.e. ≤ 5 µs per row):
//! one `Adapter::step` (dual forward for the update, real forward for the output) on a
//! synthetic MCP flexion recording at 500 Hz whose v1 slipped by (1.5, −1.0) mm; static
//! `forward` alongside for comparison. Throughput is reported in rows (elements).

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use exocal::adapt::Adapter;
use exocal::calibrate::synthetic::{protocol, tracking_trials, Perturbation, ProtocolShape};
use exocal::calibration::Baseline;
use exocal::device::Device;
use exocal::model::Digit;
use exocal::settings::AdaptSettings;
use std::path::Path;

fn bench(c: &mut Criterion) {
    let dev = Device::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/devices/maestro-twin.toml")).unwrap();
    let settings = AdaptSettings::default();
    let mut g = c.benchmark_group("adapt");
    for digit in [Digit::Index, Digit::Thumb] {
        let m = dev.digit(digit).unwrap();
        let seg = m.nominal_segments;
        let links = m.nominal_links.clone();
        let pert = Perturbation { flat_offset: [0.0; 3], coflex: 0.0, noise_rad: 0.1f64.to_radians(), seed: 5 };
        let cal = protocol(m, &links, seg[1], &ProtocolShape::for_kind(m.kind), &pert).unwrap();
        let base = Baseline::fit(m, &links, seg[1], &cal);
        let mut moved = links.clone();
        moved[0] += 1.5;
        moved[1] -= 1.0;
        let trial = tracking_trials(m, &moved, seg[1], &seg, 1, 4.0, 500.0).unwrap().remove(0);
        let rows: Vec<(f64, exocal::model::Sensors)> =
            trial.time_s.iter().copied().zip(trial.sensors.iter().copied()).collect();
        g.throughput(Throughput::Elements(rows.len() as u64));
        g.bench_function(format!("step_{digit}_{}_rows", rows.len()), |b| {
            b.iter(|| {
                let mut ad = Adapter::new(m, &links, seg[1], base, &[0.3, 0.3], 4.0, &settings).unwrap();
                let mut acc = 0.0;
                for (t, s) in &rows {
                    acc += ad.step(*t, black_box(s)).forward.theta[1];
                }
                acc
            })
        });
        g.bench_function(format!("static_forward_{digit}_{}_rows", rows.len()), |b| {
            b.iter(|| rows.iter().map(|(_, s)| m.forward(&links, seg[1], black_box(s)).theta[1]).sum::<f64>())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
