//! `exocal calibrate` end to end (docs/formats.md §7): recordings written from known links,
//! calibrated back through the binary; bad inputs exit 2 naming the file.

use exocal::calibrate::synthetic::{protocol, Perturbation, ProtocolShape};
use exocal::device::Device;
use exocal::formats::links::LinksFile;
use exocal::formats::recording::write_exo_csv;
use exocal::model::Digit;
use std::path::{Path, PathBuf};
use std::process::Command;

fn device_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("pipelines/devices/maestro-twin.toml")
}

/// Writes flat.csv and mcp.csv (index + thumb, 500 Hz) from links offset from nominal.
fn write_recordings(dir: &Path, flat_motion_deg: f64, flat_seconds: f64) -> Device {
    let dev = Device::load(&device_path()).unwrap();
    let mut phases = Vec::new();
    for (name, off) in [
        (Digit::Index, vec![2.0, -1.5, 0.0, 0.8, 1.0, -1.0]),
        (Digit::Thumb, vec![1.5, -1.0, 0.0, 0.5, 0.8, -0.8, 0.6, -0.6]),
    ] {
        let m = dev.digit(name).unwrap();
        let mut links: Vec<f64> = m.nominal_links.iter().zip(&off).map(|(a, b)| a + b).collect();
        links[2] = m.segments_for_hand(18.5)[0];
        let mut shape = ProtocolShape::for_kind(m.kind);
        shape.rate_hz = 500.0;
        shape.flat_s = flat_seconds;
        let l2 = m.segments_for_hand(18.5)[1];
        let mut data = protocol(m, &links, l2, &shape, &Perturbation::default()).unwrap();
        for (i, s) in data.flat.sensors.iter_mut().enumerate() {
            s.alpha2 += flat_motion_deg.to_radians() * (i as f64 / 100.0).sin();
        }
        phases.push((name, m.kind, data));
    }
    for (file, flat) in [("flat.csv", true), ("mcp.csv", false)] {
        let p = |d: &exocal::protocol::CalibrationData| if flat { d.flat.clone() } else { d.mcp.clone() };
        let ph: Vec<_> = phases.iter().map(|(n, k, d)| (*n, *k, p(d))).collect();
        let digits: Vec<_> = ph.iter().map(|(n, k, d)| (*n, *k, d.sensors.as_slice())).collect();
        write_exo_csv(&dir.join(file), &ph[0].2.time_s, None, &digits, &dev).unwrap();
    }
    dev
}

fn calibrate(dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_exocal"));
    c.arg("calibrate").arg("--device").arg(device_path());
    c.arg("--flat").arg(dir.join("flat.csv")).arg("--mcp").arg(dir.join("mcp.csv"));
    c.arg("--hand-length-cm").arg("18.5").arg("--out").arg(dir.join("links.json"));
    c.args(extra);
    c.output().unwrap()
}

#[test]
fn calibrate_writes_links_with_diagnostics() {
    let dir = tempfile::tempdir().unwrap();
    let dev = write_recordings(dir.path(), 0.0, 3.0);
    let out = calibrate(dir.path(), &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("index:") && stderr.contains("x2 − x3"), "{stderr}");
    let links = LinksFile::load(&dir.path().join("links.json"), &dev).unwrap();
    assert_eq!(links.digits.keys().copied().collect::<Vec<_>>(), vec![Digit::Index, Digit::Thumb]);
    let idx = &links.digits[&Digit::Index];
    let m = dev.digit(Digit::Index).unwrap();
    // True y1 = nominal − 1.5 mm comes back.
    assert!((idx.links_mm[1] - (m.nominal_links[1] - 1.5)).abs() < 0.05, "{:?}", idx.links_mm);
    // (to 1 ulp: serde_json without `float_roundtrip` may parse the last bit differently)
    let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs());
    assert!(close(idx.segments_mm, m.segments_for_hand(18.5)), "{:?}", idx.segments_mm);
    let record = idx.calibration.as_ref().expect("calibrate writes the calibration record");
    assert!(record.cost.is_finite() && record.data_cost <= record.cost && record.iterations > 0, "{record:?}");
    assert!(record.identifiability.standard_errors_mm.is_some(), "{:?}", record.identifiability);
    assert_eq!(record.samples.flat, 300, "500 Hz decimated to 100 Hz");
    assert_eq!(record.weights, vec![1.0; 6]);
    assert!(close(links.digits[&Digit::Thumb].segments_mm, dev.digit(Digit::Thumb).unwrap().segments_for_hand(18.5)));
}

#[test]
fn calibrate_refuses_bad_weights_short_and_moving_recordings() {
    let dir = tempfile::tempdir().unwrap();
    write_recordings(dir.path(), 0.0, 3.0);
    let w = dir.path().join("weights.json");
    std::fs::write(&w, r#"{"thumb": [1, 1, 1, 1, 1, 1, 1]}"#).unwrap();
    let out = calibrate(dir.path(), &["--weights", w.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("weights.json") && stderr.contains("thumb"), "{stderr}");
    assert!(!dir.path().join("links.json").exists(), "nothing written on error");

    // A digit the device does not have.
    std::fs::write(&w, r#"{"pinky": [1, 1, 1, 1, 1, 1]}"#).unwrap();
    let out = calibrate(dir.path(), &["--weights", w.to_str().unwrap()]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("weights.json") && stderr.contains("no digit 'pinky'"), "{stderr}");
    // Negative weights.
    std::fs::write(&w, r#"{"index": [1, 1, -1, 1, 1, 1]}"#).unwrap();
    let out = calibrate(dir.path(), &["--weights", w.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(!dir.path().join("links.json").exists());

    write_recordings(dir.path(), 0.0, 0.5);
    let out = calibrate(dir.path(), &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("flat.csv") && stderr.contains("too short"), "{stderr}");

    write_recordings(dir.path(), 5.0, 3.0);
    let out = calibrate(dir.path(), &[]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("flat.csv") && stderr.contains("not static"), "{stderr}");
    assert!(!dir.path().join("links.json").exists());
}

#[test]
fn links_file_records_provenance_and_the_assumed_hand_length() {
    let dir = tempfile::tempdir().unwrap();
    let dev = write_recordings(dir.path(), 0.0, 3.0);
    let w = dir.path().join("weights.json");
    let text = r#"{"index": [1, 2, 1, 2, 1, 2]}"#;
    std::fs::write(&w, text).unwrap();
    // With --hand-length-cm: recorded, not the default; the weights file and its sha256.
    let out = calibrate(dir.path(), &["--weights", w.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("links.json")).unwrap()).unwrap();
    assert_eq!(v["tool"]["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!((v["hand_length_cm"].as_f64(), v["hand_length_default"].as_bool()), (Some(18.5), Some(false)));
    assert_eq!(v["weights_file"], w.to_str().unwrap());
    // sha256 of the bytes above (independently: `printf '%s' '{"index": [1, 2, 1, 2, 1, 2]}' | sha256sum`).
    let sha = v["weights_sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64);
    use sha2::Digest;
    let want: String = sha2::Sha256::digest(text.as_bytes()).iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(sha, want);
    assert_eq!(v["calibration_settings"]["solver"]["method"], "lm");
    assert_eq!(v["calibration_settings"]["normalisation"], "per_phase_mean");
    // The prior as applied: λ scaled by the mean weight 1.5.
    assert_eq!(v["digits"]["index"]["prior"]["lambda"][2].as_f64(), Some(1.5));
    assert!(v["digits"]["index"]["cost_by_iteration"].as_array().is_some_and(|a| !a.is_empty()));
    // Without --hand-length-cm: stderr says which hand length was assumed.
    let mut c = Command::new(env!("CARGO_BIN_EXE_exocal"));
    c.arg("calibrate").arg("--device").arg(device_path());
    c.arg("--flat").arg(dir.path().join("flat.csv")).arg("--mcp").arg(dir.path().join("mcp.csv"));
    c.arg("--out").arg(dir.path().join("links2.json"));
    let out = c.output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let reference = dev.digit(Digit::Index).unwrap().reference_hand_length_cm;
    assert!(
        stderr.contains("assumed the device's reference hand length") && stderr.contains(&format!("{reference}")),
        "{stderr}"
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("links2.json")).unwrap()).unwrap();
    assert_eq!((v["hand_length_cm"].as_f64(), v["hand_length_default"].as_bool()), (Some(reference), Some(true)));
    assert_eq!(v["weights_sha256"], serde_json::Value::Null);
}
