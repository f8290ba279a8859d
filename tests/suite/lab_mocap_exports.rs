//! A lab's own session in its own mocap format: the twin's subjects written as QTM TSV,
//! OpenSim TRC and Vicon Nexus CSV (`simulate --format`) run ingest → sync → search →
//! average → validate and give the native (C3D) run's links and MAEs within 1e-6 (mm,
//! degrees) where the format carries the TTL line (QTM's `_a.tsv`, Nexus's Devices
//! section), with the very same sync offsets. Where sync falls back to cross-correlation
//! (a TRC has no analog channel) the even-weight links (from the exo alone) are the same
//! and the uncalibrated and even-weight MAEs, which the sync offset alone moves, within
//! 0.05; the optimal, LOSO and adaptive numbers also go through the weight search's
//! choice among draws and are printed, not checked. Reduced study: `pipelines/ci.toml`
//! on two subjects (S1 with a sync line, S4 without), few draws. `make lab-formats` runs
//! the same comparison on all seven subjects.

use crate::common::path_str as s;
use serde_json::Value;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The study on the twin written in `format`; returns its summary.
fn study(dir: &Path, cohort: &Path, pipeline: &Path, format: &str) -> Value {
    let device = format!("{ROOT}/pipelines/devices/maestro-twin.toml");
    let run = crate::common::reduced_study(&dir.join(format), cohort, &device, s(pipeline), Some(format));
    crate::common::load_json(&run.summary)
}

/// The largest |a − b| over the numbers of two JSON values of the same shape, and where.
fn max_diff(a: &Value, b: &Value, path: String, worst: &mut (f64, String)) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let d = (x.as_f64().unwrap() - y.as_f64().unwrap()).abs();
            if d >= worst.0 {
                *worst = (d, path);
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{path}: keys differ");
            for (k, v) in x {
                max_diff(v, &y[k], format!("{path}.{k}"), worst);
            }
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: lengths differ");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                max_diff(u, v, format!("{path}[{i}]"), worst);
            }
        }
        (x, y) => assert_eq!(x, y, "{path}"),
    }
}

/// Over the subjects, the largest difference from the native summary of the part `pick`
/// chooses of a subject.
fn compare(native: &Value, other: &Value, pick: impl Fn(&Value) -> Value) -> (f64, String) {
    let mut worst = (0.0, String::new());
    let (a, b) = (native["subjects"].as_array().unwrap(), other["subjects"].as_array().unwrap());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x["id"], y["id"]);
        max_diff(&pick(x), &pick(y), x["id"].to_string(), &mut worst);
    }
    worst
}

/// The uncalibrated and even-weight MAEs of a subject.
fn sync_only_mae(s: &Value) -> Value {
    serde_json::json!({"uncalibrated": s["mae"]["uncalibrated"], "even": s["mae"]["even"]})
}

#[test]
fn every_lab_format_gives_the_native_links_and_maes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let device = PathBuf::from(ROOT).join("pipelines/devices/maestro-twin.toml");
    let cohort = d.join("cohort.toml");
    std::fs::write(&cohort, toml::to_string(&crate::common::cohort_subset(&device, &["S1", "S4"])).unwrap()).unwrap();
    let text = std::fs::read_to_string(Path::new(ROOT).join("pipelines/ci.toml")).unwrap();
    let text = text
        .replace("\nsamples = 50\n", "\nsamples = 4\n")
        .replace("subjects = [\"S1\", \"S4\", \"S6\"]", "subjects = [\"S1\", \"S4\"]")
        .replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", &format!("cohort = {:?}", s(&cohort)))
        .replace("device = \"devices/maestro-twin.toml\"", &format!("device = {:?}", s(&device)));
    assert!(text.contains("samples = 4") && text.contains("[\"S1\", \"S4\"]"), "pipelines/ci.toml changed shape");
    let pipeline = d.join("pipeline.toml");
    std::fs::write(&pipeline, text).unwrap();

    let native = study(d, &cohort, &pipeline, "native");
    // The twin's S1 has its sync line, S4 none: both sync methods are exercised.
    let methods: Vec<String> = native["subjects"].as_array().unwrap().iter().map(|x| x["sync"].to_string()).collect();
    assert!(methods[0].contains("ttl") && !methods[1].contains("ttl"), "sync: {methods:?}");
    for format in ["qtm-tsv", "nexus-csv", "trc"] {
        let other = study(d, &cohort, &pipeline, format);
        let (dl, at_l) = compare(&native, &other, |s| s["links"].clone());
        let (dm, at_m) = compare(&native, &other, |s| s["mae"].clone());
        eprintln!("{format}: max |Δ link| {dl:.3e} mm ({at_l}), max |Δ MAE| {dm:.3e} ({at_m})");
        if format == "trc" {
            let (de, at_e) = compare(&native, &other, |s| s["links"]["even"].clone());
            let (ds, at_s) = compare(&native, &other, sync_only_mae);
            eprintln!("{format}: even-weight links {de:.3e} mm, uncalibrated and even MAEs {ds:.3e} ({at_s})");
            assert!(de <= 1e-6, "{format}: even-weight links differ by {de} mm at {at_e}");
            assert!(ds <= 0.05, "{format}: uncalibrated or even MAEs differ by {ds} at {at_s} (tolerance 0.05)");
        } else {
            assert!(dl <= 1e-6, "{format}: links differ from the native run by {dl} mm at {at_l}");
            assert!(dm <= 1e-6, "{format}: MAEs differ from the native run by {dm} at {at_m}");
        }
        let sync = |v: &Value| v["subjects"].as_array().unwrap().iter().map(|x| x["sync"].clone()).collect::<Vec<_>>();
        if format == "trc" {
            // No analog channel: S1's trials are synced by cross-correlation too.
            assert!(!sync(&other)[0].to_string().contains("\"ttl\""), "{format}: {}", sync(&other)[0]);
        } else {
            // The TTL line came through: the same methods and the very same offsets.
            assert_eq!(sync(&other), sync(&native), "{format}: sync differs from the native run");
        }
        let rec = d.join(format).join("recordings/S1/mocap");
        let ext = match format {
            "qtm-tsv" => "tsv",
            "nexus-csv" => "csv",
            _ => "trc",
        };
        assert!(rec.join(format!("flat.{ext}")).is_file(), "{format}: no mocap/flat.{ext}");
        assert!(!rec.join("flat.c3d").exists(), "{format}: a C3D beside the export");
    }
}
