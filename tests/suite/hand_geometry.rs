//! The hand geometry derived from the calibration trials (docs/hand_geometry.md §6.6.3) on
//! the twin: every subject ingested once with `subject.json`'s geometry (the twin's
//! placement, docs/twin.md §5.6) and once without it. The derived cluster, planes and skin
//! offset must lie within 2 mm and 2° of the twin's; the mocap joint angles of every task
//! trial must move by less than 0.1° on average and the fingertips by less than 0.2 mm
//! (which bounds how far any MAE can move: |mean|a| − mean|b|| ≤ mean|a − b|); and the
//! reduced study (`pipelines/ci.toml`) must give every MAE within 0.1° / 0.1 mm of the run
//! with the given geometry, per subject and for the cohort mean.

use exocal::artifacts::{self, Table};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn exocal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).output().expect("run exocal")
}

fn ok(o: &std::process::Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

/// Copy the twin dataset to `to` with the geometry keys removed from every `subject.json`.
fn without_geometry(from: &Path, to: &Path) {
    for s in exocal::stages::ingest::dataset_subjects(from).unwrap() {
        let (a, b) = (from.join(&s), to.join(&s));
        for sub in ["exo", "mocap"] {
            std::fs::create_dir_all(b.join(sub)).unwrap();
            for e in std::fs::read_dir(a.join(sub)).unwrap().flatten() {
                std::fs::copy(e.path(), b.join(sub).join(e.file_name())).unwrap();
            }
        }
        let mut sj: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(a.join("subject.json")).unwrap()).unwrap();
        for k in ["hand_markers_mm", "digit_planes", "skin_offset_mm"] {
            assert!(sj.as_object_mut().unwrap().remove(k).is_some(), "{s}: the twin's subject.json lacks {k}");
        }
        std::fs::write(b.join("subject.json"), serde_json::to_string_pretty(&sj).unwrap()).unwrap();
    }
}

/// Mean |a − b| over the frames valid in both, per column (time_s aside).
fn mean_abs_diff(a: &Table, b: &Table, path: &Path) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    for (name, _) in &a.columns {
        if name == "time_s" {
            continue;
        }
        let (x, y) = (a.f64(name, path).unwrap(), b.f64(name, path).unwrap());
        let d: Vec<f64> = x
            .iter()
            .zip(y.iter())
            .filter(|(p, q)| p.is_finite() && q.is_finite())
            .map(|(p, q)| (p - q).abs())
            .collect();
        assert!(!d.is_empty(), "{}: {name} has no frame valid in both", path.display());
        out.push((name.clone(), d.iter().sum::<f64>() / d.len() as f64));
    }
    out
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = (0..3).map(|k| a[k] * b[k]).sum();
    let n = |v: [f64; 3]| (0..3).map(|k| v[k] * v[k]).sum::<f64>().sqrt();
    (dot / (n(a) * n(b))).clamp(-1.0, 1.0).acos().to_degrees()
}

#[test]
fn derived_geometry_matches_the_twins_placement_and_leaves_the_mocap_angles() {
    let tmp = tempfile::tempdir().unwrap();
    let twin = tmp.path().join("twin");
    exocal::twin::run(&root().join("datasets/maestro-twin/cohort.toml"), &twin, &Default::default()).unwrap();
    let bare = tmp.path().join("bare");
    without_geometry(&twin, &bare);
    let device = root().join("pipelines/devices/maestro-twin.toml");
    let (given, derived) = (tmp.path().join("given"), tmp.path().join("derived"));
    for (data, build) in [(&twin, &given), (&bare, &derived)] {
        let args = ["ingest", "--dataset", data.to_str().unwrap(), "-o", build.to_str().unwrap(), "--device"];
        ok(&exocal(&[&args[..], &[device.to_str().unwrap()]].concat()));
    }
    let mut worst = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for s in exocal::stages::ingest::dataset_subjects(&twin).unwrap() {
        // What the twin placed (its subject.json) against what ingest derived.
        let truth: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(twin.join(&s).join("subject.json")).unwrap()).unwrap();
        let g =
            artifacts::GeometryFile::load(&artifacts::geometry_path(&artifacts::subject_dir(&derived, &s))).unwrap();
        assert!(!artifacts::geometry_path(&artifacts::subject_dir(&given, &s)).exists(), "{s}: nothing to derive");
        for (m, p) in &g.hand_markers_mm {
            let t: Vec<f64> =
                truth["hand_markers_mm"][m].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let d = (0..3).map(|k| (p[k] - t[k]).powi(2)).sum::<f64>().sqrt();
            assert!(d < 2.0, "{s}: {m} derived {p:?}, twin {t:?}: {d:.3} mm apart");
            worst.0 = worst.0.max(d);
        }
        let twin_normal = |d: &str| -> [f64; 3] {
            let pl = &truth["digit_planes"][d];
            let v = |k: &str| -> [f64; 3] { std::array::from_fn(|i| pl[k][i].as_f64().unwrap()) };
            let (x, y) = (v("x_axis"), v("y_axis"));
            [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]]
        };
        for (d, plane) in &g.digit_planes {
            let a = angle_deg(plane.normal, twin_normal(d.as_str()));
            assert!(a < 2.0, "{s}: {d} plane normal {:?} is {a:.3}° from the twin's", plane.normal);
            worst.1 = worst.1.max(a);
        }
        let ds = (g.skin_offset_mm - truth["skin_offset_mm"].as_f64().unwrap()).abs();
        assert!(ds < 2.0, "{s}: skin offset derived {} mm", g.skin_offset_mm);
        worst.2 = worst.2.max(ds);
        // The mocap angles and tips of every task trial, with either geometry.
        let summary: artifacts::IngestSummary =
            exocal::files::load_json(&artifacts::summary_path(&artifacts::subject_dir(&derived, &s))).unwrap();
        for t in summary.trials.iter().filter(|t| t.role == artifacts::Role::Task) {
            let pa = artifacts::mocap_path(&artifacts::subject_dir(&given, &s), &t.name);
            let pb = artifacts::mocap_path(&artifacts::subject_dir(&derived, &s), &t.name);
            let (a, b) = (Table::read(&pa).unwrap(), Table::read(&pb).unwrap());
            for (col, d) in mean_abs_diff(&a, &b, &pa) {
                let (bound, w) = if col.ends_with("_mm") { (0.2, &mut worst.4) } else { (0.1, &mut worst.3) };
                assert!(d < bound, "{s} {}: {col} moves by {d:.4} on average with the derived geometry", t.name);
                *w = w.max(d);
            }
        }
    }
    // The reduced study on both BUILDs: every MAE within 0.1° / 0.1 mm.
    let pipeline = root().join("pipelines/ci.toml");
    let pl = pipeline.to_str().unwrap();
    let mut summaries = Vec::new();
    for build in [&given, &derived] {
        let (b, w) = (build.to_str().unwrap(), PathBuf::from(format!("{}-study", build.display())));
        std::fs::create_dir_all(&w).unwrap();
        let f = |n: &str| w.join(n).display().to_string();
        ok(&exocal(&["-q", "sync", "--build", b]));
        ok(&exocal(&["-q", "search", "--build", b, "--pipeline", pl, "-o", &f("search.json")]));
        ok(&exocal(&["-q", "average", "--search", &f("search.json"), "-o", &f("average.json")]));
        let v = ["-q", "validate", "--build", b, "--pipeline", pl, "--search", &f("search.json")];
        let more = ["--average", &f("average.json"), "-o", &f("validate.json"), "--summary", &f("summary.json")];
        ok(&exocal(&[&v[..], &more[..]].concat()));
        let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(f("summary.json")).unwrap()).unwrap();
        summaries.push(s);
    }
    let (a, b) = (&summaries[0]["subjects"], &summaries[1]["subjects"]);
    let mut means: std::collections::BTreeMap<(String, String), (f64, f64)> = Default::default();
    let n = a.as_array().unwrap().len();
    assert!(n >= 3, "the reduced study has {n} subjects");
    for (sa, sb) in a.as_array().unwrap().iter().zip(b.as_array().unwrap()) {
        for (method, qs) in sa["mae"].as_object().unwrap() {
            for (q, v) in qs.as_object().unwrap() {
                let (Some(x), Some(y)) = (v.as_f64(), sb["mae"][method][q].as_f64()) else { continue };
                assert!((x - y).abs() < 0.1, "{} {method} {q}: MAE {x:.4} given, {y:.4} derived", sa["id"]);
                worst.5 = worst.5.max((x - y).abs());
                let m = means.entry((method.clone(), q.clone())).or_default();
                m.0 += x / n as f64;
                m.1 += y / n as f64;
            }
        }
    }
    let cohort = means.values().map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    eprintln!(
        "reduced study: MAE with the derived geometry within {:.4} per subject, {cohort:.4} for the cohort mean",
        worst.5
    );
    eprintln!(
        "derived geometry, worst over the cohort: cluster {:.3} mm, planes {:.3}°, skin offset {:.3} mm; \
         task-trial mocap mean |Δ| {:.4}° / {:.4} mm",
        worst.0, worst.1, worst.2, worst.3, worst.4
    );
}
