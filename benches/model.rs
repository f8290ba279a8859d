//! Forward-model throughput: one whole hand (index + middle + thumb: joint angles,
//! redundant-sensor predictions and fingertips) per iteration. Target:
//! ≥ 1,000,000 hand-frames/s on one core.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use exocal::device::Device;
use exocal::formats::links::LinksFile;
use exocal::model::Sensors;
use std::path::Path;

fn hand_frames(c: &mut Criterion) {
    let dev = Device::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/devices/maestro-twin.toml")).unwrap();
    let links = LinksFile::nominal(&dev, Some(18.0));
    // 1000 poses along a flex–extend path, converted to sensor readings once.
    let digits: Vec<_> = links
        .digits
        .iter()
        .map(|(name, dl)| {
            let m = dev.digit(*name).unwrap().clone();
            let frames: Vec<Sensors> = (0..1000)
                .map(|i| {
                    let u = i as f64 / 999.0;
                    let theta: Vec<f64> = m
                        .rom
                        .iter()
                        .map(|&(lo, hi)| lo + (hi - lo) * (0.5 - 0.5 * (std::f64::consts::TAU * u).cos()))
                        .collect();
                    m.inverse(&dl.links_mm, dl.segments_mm[1], &theta).unwrap()
                })
                .collect();
            (m, dl.clone(), frames)
        })
        .collect();
    let mut g = c.benchmark_group("forward");
    g.throughput(Throughput::Elements(1000));
    g.bench_function("whole_hand_x1000", |b| {
        b.iter(|| {
            let mut acc = 0.0;
            for i in 0..1000 {
                for (m, dl, frames) in &digits {
                    let f = m.forward(&dl.links_mm, dl.segments_mm[1], black_box(&frames[i]));
                    let tip = m.fingertip(&f.theta, &dl.segments_mm);
                    acc += f.theta[0] + f.theta[1] + f.theta[2] + f.delta_hat[0] + f.delta_hat[1] + tip.x + tip.y;
                }
            }
            black_box(acc)
        })
    });
    g.finish();
}

criterion_group!(benches, hand_frames);
criterion_main!(benches);
