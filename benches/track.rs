//! `track` throughput (target: ≥ 1,000,000 rows/s of 3 digits from a file):
//! index, middle and thumb readings (inverse model over a smooth motion, written by
//! `write_exo_csv` as the twin writes them), tracked from memory to a sink — sequential
//! ([`track_stream`], the live-input path) and chunked in parallel ([`track_chunked`], the
//! file-input path) — so the bench times parsing, the forward model and formatting, not
//! the disk. It also leaves `target/bench-track/input_1m.csv` (1,000,000 rows) and
//! `target/bench-track/links.json` (nominal links) for timing the CLI:
//! `time target/release/exocal track --device pipelines/devices/maestro-twin.toml
//! --links target/bench-track/links.json --input target/bench-track/input_1m.csv
//! --output /tmp/track_1m.csv`.

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use exocal::device::Device;
use exocal::formats::links::LinksFile;
use exocal::formats::recording::write_exo_csv;
use exocal::model::{Digit, Sensors};
use exocal::stages::track::{track_chunked, track_stream, TrackOptions, TrackStats, DEFAULT_CHUNK_BYTES};
use std::path::{Path, PathBuf};

/// Write `rows` rows of 3-digit readings to `path` (once: an existing file is kept).
fn write_input(dev: &Device, rows: usize, path: &Path) {
    if path.exists() {
        return;
    }
    let time: Vec<f64> = (0..rows).map(|i| i as f64 / 120.0).collect();
    let mut readings: Vec<(Digit, exocal::model::DigitKind, Vec<Sensors>)> = Vec::new();
    for name in Digit::ALL {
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
    let digits: Vec<(Digit, exocal::model::DigitKind, &[Sensors])> =
        readings.iter().map(|(n, k, v)| (*n, *k, v.as_slice())).collect();
    write_exo_csv(path, &time, None, &digits, dev).unwrap();
}

fn bench(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let dir = root.join("target/bench-track");
    std::fs::create_dir_all(&dir).unwrap();
    let links = LinksFile::nominal(&dev, None);
    links.save(&dir.join("links.json")).unwrap();
    let inputs: Vec<(usize, PathBuf)> = vec![(100_000, dir.join("input.csv")), (1_000_000, dir.join("input_1m.csv"))];
    let mut g = c.benchmark_group("track");
    g.sample_size(10);
    for (rows, csv) in &inputs {
        // Rewritten each run for the small case (cheap), kept for the large one.
        if *rows == 100_000 {
            let _ = std::fs::remove_file(csv);
        }
        write_input(&dev, *rows, csv);
        let input = std::fs::read(csv).unwrap();
        let k = rows / 1000;
        g.throughput(Throughput::Elements(*rows as u64));
        let mut bench = |name: String, run: &dyn Fn(&mut std::io::Sink) -> exocal::error::Result<TrackStats>| {
            g.bench_function(name, |b| {
                b.iter(|| {
                    let stats = run(&mut std::io::sink()).unwrap();
                    assert_eq!(stats.rows, *rows);
                })
            });
        };
        let input = input.as_slice();
        let opts = TrackOptions::file(Path::new("input.csv"), Path::new("<sink>"));
        bench(format!("track_{k}k_rows_3_digits"), &|sink| track_stream(&dev, &links, black_box(input), sink, &opts));
        bench(format!("track_chunked_{k}k_rows_3_digits"), &|sink| {
            track_chunked(&dev, &links, black_box(input), sink, &opts, DEFAULT_CHUNK_BYTES)
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
