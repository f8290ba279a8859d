//! The links file (docs/formats.md §7) read and written back: the files under
//! `tests/data/links/` (written by `exocal calibrate` and `exocal links --nominal`, one with
//! keys nobody knows) come back byte for byte, with their calibration records typed.

use exocal::device::Device;
use exocal::formats::links::{LinksFile, LinksSource};
use exocal::model::Digit;
use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn device() -> Device {
    Device::load(&root().join("pipelines/devices/maestro-twin.toml")).unwrap()
}

fn data(name: &str) -> PathBuf {
    root().join("tests/data/links").join(name)
}

#[test]
fn committed_links_files_read_and_write_back_the_same_bytes() {
    let dev = device();
    for name in ["calibrated.json", "failed-checks.json", "nominal.json", "unknown-keys.json"] {
        let path = data(name);
        let bytes = std::fs::read(&path).unwrap();
        let links = LinksFile::load(&path, &dev).unwrap();
        let back = links.to_json_bytes().unwrap();
        assert!(back == bytes, "{name}: written back differs:\n{}", String::from_utf8_lossy(&back));
        let again: LinksFile = serde_json::from_slice(&back).unwrap();
        assert_eq!(again, links, "{name}: read again");
    }
}

#[test]
fn calibrated_links_carry_their_typed_record() {
    let dev = device();
    let links = LinksFile::load(&data("calibrated.json"), &dev).unwrap();
    assert_eq!(links.digits.keys().copied().collect::<Vec<_>>(), [Digit::Index, Digit::Thumb]);
    for (digit, dl) in &links.digits {
        assert_eq!(dl.source, Some(LinksSource::Calibrate), "{digit}");
        let r = dl.calibration.as_ref().unwrap_or_else(|| panic!("{digit}: no record"));
        assert!(r.checks_failed.is_empty() && dl.checks_failed().is_empty(), "{digit}: {:?}", r.checks_failed);
        assert!(r.cost.is_finite() && r.data_cost <= r.cost && r.cost <= r.initial_cost, "{digit}: {r:?}");
        assert_eq!(r.cost_by_iteration.last(), Some(&r.cost), "{digit}: the trace ends at the final cost");
        assert_eq!(r.termination_text, r.termination.to_string(), "{digit}");
        let n = digit.kind().n_links();
        assert_eq!(r.prior.mean_mm.len(), n, "{digit}");
        assert_eq!(r.identifiability.standard_errors_mm.as_ref().map(Vec::len), Some(n), "{digit}");
        assert!(r.adapt_baseline.is_some(), "{digit}");
        assert!(dl.unknown.is_empty(), "{digit}: {:?}", dl.unknown);
    }
    let failed = LinksFile::load(&data("failed-checks.json"), &dev).unwrap();
    for (digit, dl) in &failed.digits {
        assert!(dl.checks_failed().iter().any(|m| m.contains("has no motion")), "{digit}: {:?}", dl.checks_failed());
    }
    let nominal = LinksFile::load(&data("nominal.json"), &dev).unwrap();
    assert_eq!(nominal, LinksFile::nominal(&dev, Some(18.5)), "nominal links are what `links --nominal` makes");
    assert!(nominal.digits.values().all(|d| d.source == Some(LinksSource::Nominal) && d.calibration.is_none()));
}

#[test]
fn keys_nobody_knows_are_kept() {
    let links = LinksFile::load(&data("unknown-keys.json"), &device()).unwrap();
    let index = &links.digits[&Digit::Index];
    assert_eq!(index.unknown.keys().collect::<Vec<_>>(), ["comment"]);
    assert!(index.calibration.is_some());
    assert_eq!(links.unknown["lab_note"], "session 2, left hand");
}

/// A standard error written `null` (not a number) reads back as NaN and is written `null`
/// again.
#[test]
fn a_null_standard_error_reads_as_nan() {
    let text = std::fs::read_to_string(data("calibrated.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["digits"]["index"]["identifiability"]["standard_errors_mm"][1] = serde_json::Value::Null;
    let links = LinksFile::from_json(&v.to_string(), Path::new("se.json"), &device()).unwrap();
    let se = links.digits[&Digit::Index].calibration.as_ref().unwrap().identifiability.standard_errors_mm.clone();
    let se = se.unwrap();
    assert!(se[1].is_nan() && se[0].is_finite(), "{se:?}");
    let back: serde_json::Value = serde_json::from_slice(&links.to_json_bytes().unwrap()).unwrap();
    assert_eq!(back, v);
}

/// What calibrate recorded about its run, read as typed provenance; links made by
/// `links --nominal --hand-length-cm` record that hand length.
#[test]
fn provenance_is_typed() {
    let dev = device();
    let calibrated = LinksFile::load(&data("calibrated.json"), &dev).unwrap();
    let exocal::formats::links::Provenance::Calibrate(p) = &calibrated.provenance else {
        panic!("calibrated.json has calibrate's provenance: {:?}", calibrated.provenance)
    };
    assert_eq!(p.tool.name, "exocal");
    assert!(p.calibration_settings.prior_lambda_scaled_by_mean_weight);
    assert!(calibrated.unknown.is_empty(), "{:?}", calibrated.unknown.keys());
    let nominal = LinksFile::load(&data("nominal.json"), &dev).unwrap();
    assert_eq!(nominal.provenance, exocal::formats::links::Provenance::Nominal { hand_length_cm: 18.5 });
}
