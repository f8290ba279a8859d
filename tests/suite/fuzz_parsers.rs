//! Property tests: random bytes and mutations of real files fed to every parser
//! — the exo CSV reader, the C3D reader, the TOML files (device, pipeline, cohort), the
//! JSON files (links, subject.json, BUILD summary, search, average) and the Parquet
//! tables — must give a value or an error, never a panic. proptest reports the shrunk
//! input of any panic.

use exocal::device::{Device, DeviceSpec};
use exocal::formats::recording::ExoReader;
use exocal::model::Digit;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn device() -> &'static Device {
    static D: OnceLock<Device> = OnceLock::new();
    D.get_or_init(|| Device::load(&Path::new(ROOT).join("pipelines/devices/maestro-twin.toml")).unwrap())
}

/// Seed files: a short exo CSV, a C3D and a Parquet table made by the library, and the
/// repository's TOML files.
struct Seeds {
    csv: Vec<u8>,
    c3d: Vec<u8>,
    parquet: Vec<u8>,
    dir: PathBuf,
}

fn seeds() -> &'static Seeds {
    static S: OnceLock<Seeds> = OnceLock::new();
    S.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("exocal-fuzz-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let dev = device();
        let mut csv = String::from("time_s,sync");
        for (name, m) in &dev.digits {
            for s in &m.sensors {
                csv.push_str(&format!(",{name}_{s}"));
            }
        }
        csv.push('\n');
        for i in 0..6 {
            csv.push_str(&format!("{},{}", i as f64 * 0.002, i % 2));
            for _ in 0..13 {
                csv.push_str(&format!(",{}", 10.0 + i as f64));
            }
            csv.push('\n');
        }
        let c = exocal::formats::c3d::C3d {
            labels: vec!["A".into(), "B".into()],
            point_rate_hz: 100.0,
            first_frame: 1,
            frames: 3,
            points: vec![Some([1.0, 2.0, 3.0]); 6],
            units: "mm".into(),
            units_assumed: false,
            analog_labels: vec!["SYNC".into()],
            analog_rate_hz: 200.0,
            analog: vec![vec![0.0, 5.0, 5.0, 0.0, 0.0, 0.0]],
            processor: exocal::formats::c3d::Processor::Intel,
            manufacturer: None,
        };
        let c3d = c.to_bytes();
        let mut t = exocal::artifacts::Table::default();
        t.push_f64("time_s", vec![0.0, 0.1, 0.2]);
        t.push_bool("index_valid", vec![true, false, true]);
        let pq = dir.join("seed.parquet");
        t.write(&pq, &[]).unwrap();
        let parquet = std::fs::read(&pq).unwrap();
        Seeds { csv: csv.into_bytes(), c3d, parquet, dir }
    })
}

fn repo_text(rel: &str) -> String {
    std::fs::read_to_string(Path::new(ROOT).join(rel)).unwrap()
}

/// A mutation of `seed`: flip, insert, delete or truncate at positions drawn by proptest.
fn mutate(seed: &[u8], ops: &[(u8, usize, u8)]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for &(op, pos, byte) in ops {
        let at = if b.is_empty() { 0 } else { pos % (b.len() + 1) };
        match op % 4 {
            0 if at < b.len() => b[at] = byte,
            1 => b.insert(at, byte),
            2 if at < b.len() => {
                b.remove(at);
            }
            3 => b.truncate(at),
            _ => {}
        }
    }
    b
}

fn ops() -> impl Strategy<Value = Vec<(u8, usize, u8)>> {
    proptest::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 0..8)
}

fn parse_csv(bytes: &[u8]) {
    if let Ok(mut r) = ExoReader::new(std::io::Cursor::new(bytes), device(), Path::new("fuzz.csv")) {
        let mut n = 0;
        while let Some(row) = r.next_row() {
            let _ = row.map(|v| v.len());
            n += 1;
            if n > 10_000 {
                break;
            }
        }
    }
}

fn parse_c3d(bytes: &[u8]) {
    if let Ok(c) = exocal::formats::c3d::C3d::from_bytes(bytes, "fuzz.c3d") {
        let _ = (c.frames, c.labels.len());
    }
}

fn parse_toml(text: &str) {
    if let Ok(spec) = toml::from_str::<DeviceSpec>(text) {
        let _ = Device::from_spec(spec);
    }
    if let Ok(p) = toml::from_str::<exocal::settings::Pipeline>(text) {
        let _ = (p.study.check(), p.sensitivity.check(), p.report.check());
    }
    if let Ok(c) = toml::from_str::<exocal::twin::cohort::CohortSpec>(text) {
        let _ = c.check();
    }
}

fn parse_json(text: &str) {
    let dev = device();
    if let Ok(l) = serde_json::from_str::<exocal::formats::links::LinksFile>(text) {
        for (name, d) in &l.digits {
            if let Ok(m) = dev.digit(*name) {
                let _ = d.check(m);
            }
        }
    }
    let _ = serde_json::from_str::<exocal::stages::ingest::SubjectFile>(text);
    if let Ok(s) = serde_json::from_str::<exocal::artifacts::IngestSummary>(text) {
        let _ = s.check("S1");
    }
    if let Ok(s) = serde_json::from_str::<exocal::study::results::SearchResults>(text) {
        let _ = exocal::study::checks::check_search(&s, Some(dev));
        if exocal::study::checks::check_search(&s, Some(dev)).is_ok() {
            let _ = exocal::study::average::run_average(&s);
        }
    }
    if let Ok(a) = serde_json::from_str::<exocal::study::average::AverageResults>(text) {
        let _ = exocal::study::checks::check_average(&a, Some(dev), [0.0, 10.0]);
    }
}

fn parse_parquet(bytes: &[u8], name: &str) {
    let p = seeds().dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    let _ = exocal::artifacts::Table::read(&p);
}

/// A small search result as JSON, the seed of the JSON mutations.
fn search_json() -> String {
    let w6 = "[1,2,3,4,5,6]";
    let w8 = "[1,2,3,4,5,6,7,8]";
    let d = |w: &str| {
        format!(
            r#"{{"best_draw":0,"best_score_deg":1.5,"best_weights":{w},"best_links_mm":[1,2,3,4,5,6],"scores_deg":[1.5,2.0],"best_so_far_deg":[1.5,1.5],"not_converged":0}}"#
        )
    };
    format!(
        r#"{{"seed":1,"samples":2,"weight_range":[0,10],"subjects":[{{"subject":"S1","digits":{{"index":{},"thumb":{}}}}},{{"subject":"S2","digits":{{"index":{},"thumb":{}}}}}],"wall_time_s":0.1}}"#,
        d(w6),
        d(w8),
        d(w6),
        d(w8)
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn csv_reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400), o in ops()) {
        parse_csv(&bytes);
        parse_csv(&mutate(&seeds().csv, &o));
    }

    #[test]
    fn c3d_reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..2048), o in ops()) {
        parse_c3d(&bytes);
        parse_c3d(&mutate(&seeds().c3d, &o));
    }

    #[test]
    fn toml_files_never_panic(o in ops(), which in 0usize..3, junk in "\\PC{0,200}") {
        let seed = [
            repo_text("pipelines/devices/maestro-twin.toml"),
            repo_text("pipelines/paper.toml"),
            repo_text("datasets/maestro-twin/cohort.toml"),
        ][which].clone();
        parse_toml(&junk);
        let m = mutate(seed.as_bytes(), &o);
        parse_toml(&String::from_utf8_lossy(&m));
    }

    #[test]
    fn json_files_never_panic(o in ops(), junk in "\\PC{0,200}") {
        parse_json(&junk);
        let m = mutate(search_json().as_bytes(), &o);
        parse_json(&String::from_utf8_lossy(&m));
    }

    #[test]
    fn parquet_reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..600), o in ops(), k in 0u32..1_000_000) {
        parse_parquet(&bytes, &format!("r{k}.parquet"));
        parse_parquet(&mutate(&seeds().parquet, &o), &format!("m{k}.parquet"));
    }
}

/// The JSON seed itself is a valid search result (so the mutations start from one).
#[test]
fn json_seed_is_a_valid_search() {
    let s: exocal::study::results::SearchResults = serde_json::from_str(&search_json()).unwrap();
    exocal::study::checks::check_search(&s, Some(device())).unwrap();
    let a = exocal::study::average::run_average(&s).unwrap();
    assert_eq!(a.weights[&Digit::Index].mean, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    exocal::study::checks::check_average(&a, Some(device()), [0.0, 10.0]).unwrap();
    // …and a mutation the checks must refuse: a negative weight.
    let bad = search_json().replacen("[1,2,3,4,5,6]", "[-1,2,3,4,5,6]", 1);
    let s: exocal::study::results::SearchResults = serde_json::from_str(&bad).unwrap();
    let e = exocal::study::checks::check_search(&s, Some(device())).unwrap_err().to_string();
    assert!(e.contains("best_weights[0]") && e.contains("outside the weight range"), "{e}");
}
