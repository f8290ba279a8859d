//! `track` throughput (issue 11 target: ≥ 1,000,000 rows/s of 3 digits from a file):
//! 100,000 rows of index, middle and thumb readings (inverse model over a smooth motion,
//! written by `write_exo_csv` as the twin writes them), tracked from memory to a sink,
//! so the bench times parsing, the forward model and formatting, not the disk.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use exocal::device::Device;
use exocal::links::{DigitLinks, LinksFile};
use exocal::model::Sensors;
use exocal::recording::write_exo_csv;
use exocal::track::track_stream;
use std::path::Path;

const ROWS: usize = 100_000;

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let time: Vec<f64> = (0..ROWS).map(|i| i as f64 / 120.0).collect();
    let mut readings: Vec<(&str, exocal::model::DigitKind, Vec<Sensors>)> = Vec::new();
    for name in ["index", "middle", "thumb"] {
        let m = dev.digit(name).unwrap();
        let l2 = m.nominal_segments[1];
        let v: Vec<Sensors> = time
            .iter()
            .map(|t| {
                let theta: Vec<f64> = m
                    .rom
                    .iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| {
                        let u = 0.5 + 0.45 * (t * (1.0 + 0.3 * j as f64)).sin();
                        lo + (hi - lo) * (0.1 + 0.8 * u)
                    })
                    .collect();
                m.inverse(&m.nominal_links, l2, &theta).unwrap()
            })
            .collect();
        readings.push((name, m.kind, v));
    }
    let dir = root.join("target/bench-track");
    std::fs::create_dir_all(&dir).unwrap();
    let csv = dir.join("input.csv");
    let digits: Vec<(&str, exocal::model::DigitKind, &[Sensors])> =
        readings.iter().map(|(n, k, v)| (*n, *k, v.as_slice())).collect();
    write_exo_csv(&csv, &time, None, &digits, &dev).unwrap();
    let input = std::fs::read(&csv).unwrap();
    let links = LinksFile {
        device: dev.name.clone(),
        digits: dev
            .digits
            .iter()
            .map(|(n, m)| {
                let dl = DigitLinks {
                    links_mm: m.nominal_links.clone(),
                    segments_mm: m.nominal_segments,
                    extra: Default::default(),
                };
                (n.clone(), dl)
            })
            .collect(),
        extra: Default::default(),
    };
    let mut g = c.benchmark_group("track");
    g.throughput(Throughput::Elements(ROWS as u64));
    g.sample_size(10);
    g.bench_function("track_100k_rows_3_digits", |b| {
        b.iter(|| {
            let mut sink = std::io::sink();
            let stats = track_stream(
                &dev,
                &links,
                black_box(input.as_slice()),
                Path::new("input.csv"),
                &mut sink,
                Path::new("<sink>"),
                false,
            )
            .unwrap();
            assert_eq!(stats.rows, ROWS);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
