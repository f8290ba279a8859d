//! The XDF reader against pyxdf on the xdf-modules example files (`tests/data/xdf/`,
//! provenance there): the same streams, header fields, ClockOffset chunks, clock segments
//! and values, and corrected timestamps within 1e-9 s of pyxdf's. The golden file
//! `tests/golden/xdf_pyxdf.json` is pyxdf's own output, written by
//! `tests/data/xdf/pyxdf_dump.py` (see its docstring).

use exocal::formats::xdf::{ReadOptions, Values, Xdf};
use serde_json::Value;
use std::path::PathBuf;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn reader_agrees_with_pyxdf_on_the_example_files() {
    let golden: Value =
        serde_json::from_str(&std::fs::read_to_string(root().join("tests/golden/xdf_pyxdf.json")).unwrap()).unwrap();
    let files = golden["files"].as_object().unwrap();
    assert_eq!(files.len(), 3);
    let mut worst: f64 = 0.0;
    for (file, want) in files {
        let x = Xdf::read(&root().join("tests/data/xdf").join(file)).unwrap_or_else(|e| panic!("{e}"));
        let want = want.as_array().unwrap();
        assert_eq!(x.streams.len(), want.len(), "{file}: stream count");
        for (s, w) in x.streams.iter().zip(want) {
            let at = format!("{file}, stream {}", s.name);
            assert_eq!(s.id as u64, w["id"].as_u64().unwrap(), "{at}: id");
            assert_eq!(s.name, w["name"].as_str().unwrap(), "{at}");
            assert_eq!(s.kind, w["type"].as_str().unwrap(), "{at}: type");
            assert_eq!(s.format.name(), w["channel_format"].as_str().unwrap(), "{at}: format");
            assert_eq!(s.channel_count as u64, w["channel_count"].as_u64().unwrap(), "{at}: channels");
            assert_eq!(s.nominal_srate_hz, w["nominal_srate"].as_f64().unwrap(), "{at}: rate");
            assert_eq!(s.len() as u64, w["samples"].as_u64().unwrap(), "{at}: samples");
            assert_eq!(s.clock_times, floats(&w["clock_times"]), "{at}: clock times");
            assert_eq!(s.clock_values, floats(&w["clock_values"]), "{at}: clock values");
            let segs: Vec<(usize, usize)> = w["clock_segments"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| (p[0].as_u64().unwrap() as usize, p[1].as_u64().unwrap() as usize))
                .collect();
            assert_eq!(s.clock_segments, segs, "{at}: clock segments");
            let stamps = floats(&w["time_stamps"]);
            for (k, (a, b)) in s.time_stamps.iter().zip(&stamps).enumerate() {
                assert!((a - b).abs() <= 1e-9, "{at}: sample {k}: timestamp {a} vs pyxdf {b}");
                worst = worst.max((a - b).abs());
            }
            match &s.values {
                Values::Text(v) => {
                    let want: Vec<String> = w["values"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .flat_map(|row| row.as_array().unwrap().iter().map(|c| c.as_str().unwrap().to_string()))
                        .collect();
                    assert_eq!(v, &want, "{at}: values");
                }
                Values::Numeric(v) => {
                    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
                    let first: Vec<f64> = w["first_values"].as_array().unwrap().iter().flat_map(floats).collect();
                    assert_eq!(&v[..first.len()], &first[..], "{at}: first values");
                    assert_eq!(exocal::files::sha256_hex(&bytes), w["values_sha256"].as_str().unwrap(), "{at}: values");
                }
            }
        }
    }
    // The clock-reset file exercises two clock segments with a robust fit each.
    assert!(worst < 1e-9, "worst timestamp difference {worst} s");
}

#[test]
fn without_synchronisation_the_timestamps_are_the_recorded_ones() {
    let path = root().join("tests/data/xdf/minimal.xdf");
    let raw = Xdf::read_with(&path, &ReadOptions { synchronize_clocks: false, ..ReadOptions::default() }).unwrap();
    let synced = Xdf::read(&path).unwrap();
    // minimal.xdf: stream 0 has ClockOffset chunks of −0.1 s (README of the example files),
    // its first sample is stamped 5.1 (the header's first_timestamp).
    assert_eq!(raw.streams[0].time_stamps[0], 5.1);
    assert!((synced.streams[0].time_stamps[0] - 5.0).abs() < 1e-12);
    assert!(synced.streams[0].clock_segments == vec![(0, 8)] && raw.streams[0].clock_segments.is_empty());
}
