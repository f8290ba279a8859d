//! The adaptive method on small twin cohorts (beyond the paper), through the binary for
//! simulate/ingest/sync and the library for calibration and tracking:
//! - with the slippage error source disabled (`[errors.slippage] enabled = false`), the
//!   adaptive MAE is no worse than the static calibration's by more than 0.1° (0.1 mm) on
//!   every subject, evaluated joint and tip (no drift of its own);
//! - with slippage on (S1, S3), the filter's v1 follows the twin's true slip (truth read
//!   here, in a test) to within 60 % of the slip's size (MAE changes printed, not bounded);
//! - `track --adapt` adds the adapted-link columns and refuses a links file without the
//!   calibration's residual baseline.

// Clippy: the per-subject tuples are read in place by small closures.
#![allow(clippy::type_complexity)]

use exocal::calibrate::{problem::n_terms, DigitInput};
use exocal::device::Device;
use exocal::model::Digit;
use exocal::settings::AdaptSettings;
use exocal::settings::CalibrationSettings;
use exocal::study::{adaptive, evaluate, load::load_subject};
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn exocal(args: &[&str]) -> std::process::Output {
    let out = Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).output().expect("run exocal");
    assert!(out.status.success(), "exocal {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    out
}

/// The bundled cohort (all seven subjects, or reduced to S1 and S3), the slippage switch
/// set, simulated, ingested and synced under `dir`.
fn cohort(dir: &Path, slippage: bool, all: bool) -> (PathBuf, PathBuf) {
    let text = std::fs::read_to_string(root().join("datasets/maestro-twin/cohort.toml")).unwrap();
    let device = root().join("pipelines/devices/maestro-twin.toml");
    let mut out = String::new();
    for block in text.split("\n\n") {
        let skip = block.starts_with("[[subjects]]") && !(all || block.contains("\"S1\"") || block.contains("\"S3\""));
        if !skip {
            out.push_str(block);
            out.push_str("\n\n");
        }
    }
    let out = out
        .replace(
            "device = \"../../pipelines/devices/maestro-twin.toml\"",
            &format!("device = {:?}", device.display().to_string()),
        )
        .replace("subjects_without_sync = [\"S4\"]", "subjects_without_sync = []")
        .replace("[errors.slippage]\nenabled = true", &format!("[errors.slippage]\nenabled = {slippage}"));
    assert!(out.contains(&format!("[errors.slippage]\nenabled = {slippage}")));
    std::fs::create_dir_all(dir).unwrap();
    let c = dir.join("cohort.toml");
    std::fs::write(&c, out).unwrap();
    let (rec, build) = (dir.join("rec"), dir.join("build"));
    let d = device.display().to_string();
    exocal(&["simulate", "--cohort", c.to_str().unwrap(), "--out", rec.to_str().unwrap()]);
    exocal(&["ingest", "--dataset", rec.to_str().unwrap(), "--out", build.to_str().unwrap(), "--device", &d]);
    exocal(&["sync", "--build", build.to_str().unwrap(), "--device", &d]);
    (rec, build)
}

/// Per subject and digit: (static MAE, adaptive MAE, adaptive run).
fn compare(build: &Path, ids: &[&str]) -> Vec<(String, String, evaluate::DigitErrors, adaptive::AdaptiveRun)> {
    let dev = Device::load(&root().join("pipelines/devices/maestro-twin.toml")).unwrap();
    let weights: std::collections::BTreeMap<String, Vec<f64>> =
        serde_json::from_str(&std::fs::read_to_string(root().join("reports/optimal_weights.json")).unwrap()).unwrap();
    let mut out = Vec::new();
    for &sid in ids {
        let s = load_subject(build, sid, &dev, 100.0).unwrap();
        for d in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(d).unwrap();
            let seg = evaluate::segments(&s, m);
            let l2 = seg[1];
            let w = weights[d.as_str()].clone();
            assert_eq!(w.len(), n_terms(m.kind));
            let cal = DigitInput::new(m, &s.calibration[&d], s.hand_length_cm, l2, &CalibrationSettings::default())
                .calibrate(&w);
            let stat = evaluate::errors(m, &cal.links_mm, l2, &seg, &Default::default(), s.trials_for(d));
            let run =
                adaptive::run(m, &s, &cal.links_mm, l2, &seg, &Default::default(), &AdaptSettings::default()).unwrap();
            out.push((sid.to_string(), d.to_string(), stat, run));
        }
    }
    out
}

#[test]
fn without_slippage_the_adaptive_method_does_not_drift() {
    let dir = std::env::temp_dir().join(format!("exocal-adapt-noslip-{}", std::process::id()));
    let (_, build) = cohort(&dir, false, true);
    let ids = ["S1", "S2", "S3", "S4", "S5", "S6", "S7"];
    let rows = compare(&build, &ids);
    let mut moved = 0.0f64;
    for (sid, d, stat, run) in &rows {
        for k in 0..2 {
            let diff = run.errors.joint_mae_deg[k] - stat.joint_mae_deg[k];
            eprintln!(
                "{sid} {d} joint {k}: static {:.3}°, adaptive {:.3}°",
                stat.joint_mae_deg[k], run.errors.joint_mae_deg[k]
            );
            // Issue 27: no drift of its own on any subject (the guard holds the static links
            // unless following v1 is significant and consistent).
            assert!(diff <= 0.1, "{sid} {d} joint {k}: adaptive worse by {diff:.3}°");
        }
        let tip = run.errors.tip_mae_mm - stat.tip_mae_mm;
        eprintln!("{sid} {d} tip: static {:.3} mm, adaptive {:.3} mm", stat.tip_mae_mm, run.errors.tip_mae_mm);
        assert!(tip <= 0.1, "{sid} {d} tip: adaptive worse by {tip:.3} mm");
        for st in &run.states {
            moved = moved.max(st.offset_mm[0].abs()).max(st.offset_mm[1].abs());
        }
        // The filter did run (not a filter that never updates).
        assert!(run.states.iter().map(|s| s.updates).sum::<usize>() > 1000, "{sid} {d}");
    }
    // Cohort mean over the two subjects, every evaluated joint.
    for d in ["index", "thumb"] {
        for k in 0..2 {
            let mean = |f: &dyn Fn(&(String, String, evaluate::DigitErrors, adaptive::AdaptiveRun)) -> f64| {
                rows.iter().filter(|r| r.1 == d).map(f).sum::<f64>() / ids.len() as f64
            };
            let diff = mean(&|r| r.3.errors.joint_mae_deg[k]) - mean(&|r| r.2.joint_mae_deg[k]);
            eprintln!("cohort mean {d} joint {k}: adaptive − static = {diff:+.3}°");
            assert!(diff <= 0.1, "{d} joint {k}: cohort-mean adaptive worse by {diff:.3}°");
        }
    }
    // Without slip the filter still moves v1 by up to 1.7 mm (S1 index: the residual
    // baseline does not explain every pose), so the largest offset is bounded loosely.
    eprintln!("largest |offset| without slippage: {moved:.2} mm");
    assert!(moved < 2.5, "without slippage v1 moved {moved} mm");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn with_slippage_the_filter_follows_the_true_slip() {
    let dir = std::env::temp_dir().join(format!("exocal-adapt-slip-{}", std::process::id()));
    let (rec, build) = cohort(&dir, true, false);
    let rows = compare(&build, &["S1", "S3"]);
    let (mut err_sum, mut slip_sum, mut n) = (0.0, 0.0, 0.0);
    for (sid, d, _, run) in &rows {
        for st in &run.states {
            let truth: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(rec.join(format!("{sid}/truth/{}.json", st.trial))).unwrap(),
            )
            .unwrap();
            let at = |k: &str, i: usize| truth["digits"][d.as_str()][k][i].as_f64().unwrap();
            for i in 0..2 {
                let slip = at("links_mm", i) - at("donning_links_mm", i);
                err_sum += (st.offset_mm[i] - slip).abs();
                slip_sum += slip.abs();
                n += 1.0;
            }
        }
    }
    eprintln!("mean |slip| {:.2} mm, mean |estimate − slip| {:.2} mm", slip_sum / n, err_sum / n);
    assert!(slip_sum / n > 0.8, "the cohort slipped too little to test");
    assert!(err_sum < 0.6 * slip_sum, "the estimate follows the slip poorly: {err_sum} vs {slip_sum}");
    let pip = |f: &dyn Fn(&(String, String, evaluate::DigitErrors, adaptive::AdaptiveRun)) -> f64| {
        rows.iter().filter(|r| r.1 == "index").map(f).sum::<f64>()
    };
    let (stat, adapt) = (pip(&|r| r.2.joint_mae_deg[1]), pip(&|r| r.3.errors.joint_mae_deg[1]));
    eprintln!("index PIP, sum over S1 and S3: static {stat:.2}°, adaptive {adapt:.2}°");

    // track --adapt on one recording: extra columns, one row out per row in.
    let d = root().join("pipelines/devices/maestro-twin.toml").display().to_string();
    let exo = rec.join("S1/exo");
    let links = dir.join("links.json");
    exocal(&[
        "calibrate",
        "--device",
        &d,
        "--flat",
        exo.join("flat.csv").to_str().unwrap(),
        "--mcp",
        exo.join("mcp_flexion.csv").to_str().unwrap(),
        "--hand-length-cm",
        "17.0",
        "--out",
        links.to_str().unwrap(),
    ]);
    let input = exo.join("index_mcp_r3.csv");
    let out = dir.join("adapted.csv");
    exocal(&[
        "track",
        "--device",
        &d,
        "--links",
        links.to_str().unwrap(),
        "--input",
        input.to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
        "--adapt",
        "--adapt-trials",
        "9",
    ]);
    let text = std::fs::read_to_string(&out).unwrap();
    let header = text.lines().next().unwrap();
    assert!(
        header
            .contains("index_closed,index_x1_mm,index_y1_mm,index_x1_sd_mm,index_y1_sd_mm,index_follow,middle_mcp_deg"),
        "{header}"
    );
    let n_in = std::fs::read_to_string(&input).unwrap().lines().count();
    assert_eq!(text.lines().count(), n_in);
    // --pipeline: the filter takes [study.adapt] from the pipeline file. The paper pipeline
    // holds the defaults (same output); a pipeline that adapts x1 only drops the y1 columns;
    // a bad [study.adapt] is exit 2 naming the file.
    let track_with = |pipeline: &Path, out: &Path| {
        Command::new(env!("CARGO_BIN_EXE_exocal"))
            .args(["track", "--device", &d, "--links", links.to_str().unwrap(), "--input"])
            .arg(&input)
            .arg("--out")
            .arg(out)
            .args(["--adapt", "--adapt-trials", "9", "--pipeline"])
            .arg(pipeline)
            .output()
            .unwrap()
    };
    let same = dir.join("same.csv");
    let o = track_with(&root().join("pipelines/paper.toml"), &same);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(&same).unwrap(), text, "paper.toml's [study.adapt] are the defaults");
    let paper = std::fs::read_to_string(root().join("pipelines/paper.toml")).unwrap();
    let x1_only = root().join("pipelines").join(format!(".adapt-x1-{}.toml", std::process::id()));
    let bad = root().join("pipelines").join(format!(".adapt-bad-{}.toml", std::process::id()));
    std::fs::write(&x1_only, format!("{paper}\n[study.adapt]\nlinks = [\"x1\"]\n")).unwrap();
    std::fs::write(&bad, format!("{paper}\n[study.adapt]\nlinks = []\n")).unwrap();
    let x1_out = dir.join("x1.csv");
    let o = track_with(&x1_only, &x1_out);
    let o_bad = track_with(&bad, &dir.join("bad.csv"));
    std::fs::remove_file(&x1_only).ok();
    std::fs::remove_file(&bad).ok();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h = std::fs::read_to_string(&x1_out).unwrap().lines().next().unwrap().to_string();
    assert!(h.contains("index_x1_mm") && !h.contains("index_y1_mm"), "{h}");
    assert_eq!(o_bad.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&o_bad.stderr);
    assert!(msg.contains(".adapt-bad-") && msg.contains("adapt.links"), "{msg}");
    assert!(!dir.join("bad.csv").exists());
    // A links file without the residual baseline (nominal links): exit 2, file named.
    let nominal = dir.join("nominal.json");
    exocal(&["links", "--device", &d, "--nominal", "--out", nominal.to_str().unwrap()]);
    let bad = Command::new(env!("CARGO_BIN_EXE_exocal"))
        .args([
            "track",
            "--device",
            &d,
            "--links",
            nominal.to_str().unwrap(),
            "--input",
            input.to_str().unwrap(),
            "--output",
            dir.join("x.csv").to_str().unwrap(),
            "--adapt",
        ])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    let msg = String::from_utf8_lossy(&bad.stderr);
    assert!(msg.contains("nominal.json") && msg.contains("adapt_baseline"), "{msg}");
    assert!(!dir.join("x.csv").exists());
    std::fs::remove_dir_all(&dir).ok();
}
