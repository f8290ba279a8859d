//! The twin self-check: standard errors that mean what they say. On the twin's
//! own recordings (tests may read `truth/`), the calibrated links of every subject and
//! digit against the true links. Issue 12's target is ≥ 80 % within 2 standard errors;
//! the sandwich standard errors with the stated unmodelled errors (reference and
//! MCP-proportional gain) reach ~99 % (66 % with the reference error alone, 41 % with
//! `s²(JᵀJ)⁻¹` on scaled residuals), and ~61 % within 1 SE, so they are not merely inflated.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).current_dir(root()).output().unwrap();
    assert!(out.status.success(), "exocal {args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn calibrated_links_are_within_two_standard_errors_of_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (rec, build) = (d.join("recordings"), d.join("build"));
    let device = "pipelines/devices/maestro-twin.toml";
    run(&["simulate", "--cohort", "datasets/maestro-twin/cohort.toml", "--out", s(&rec)]);
    run(&["ingest", "--dataset", s(&rec), "--out", s(&build), "--device", device]);
    run(&["sync", "--build", s(&build), "--device", device]);
    let out = d.join("twin_check.json");
    run(&[
        "twin-check",
        "--build",
        s(&build),
        "--dataset",
        s(&rec),
        "--pipeline",
        "pipelines/ci.toml",
        "--out",
        s(&out),
    ]);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let total = v["overall"]["total"].as_u64().unwrap();
    // 3 subjects × (index 6 + middle 6 + thumb 8 links).
    assert_eq!(total, 3 * 20, "{}", v["overall"]);
    let fraction = v["overall"]["fraction"].as_f64().unwrap();
    eprintln!("twin self-check coverage: {fraction} ({})", v["overall"]);
    assert!(fraction >= 0.8, "coverage {fraction} < 0.8: {}", v["by_link"]);
    // Not inflated: within one standard error no more often than exact standard errors of
    // normal errors would be by a wide margin (68 %).
    let one = v["overall"]["covered_1se"].as_f64().unwrap() / total as f64;
    assert!(one <= 0.85, "{one} of the links within 1 SE: standard errors inflated");
    // The sweep holds the pipeline's own assumption and shows what the coverage owes to it.
    let sweep = v["assumptions"].as_array().unwrap();
    let own = sweep.iter().find(|a| a["pipeline"].as_bool() == Some(true)).unwrap();
    assert_eq!(own["covered"].as_u64(), v["overall"]["covered"].as_u64());
    let none = sweep.iter().find(|a| a["reference_sd_deg"] == 0.0 && a["mcp_gain_sd"] == 0.0).unwrap();
    assert!(none["covered"].as_u64() < own["covered"].as_u64(), "{sweep:?}");
    // True, not merely huge: the median standard error stays within a few times the
    // median error (a covariance inflated to cover everything would fail this).
    let (se, err) =
        (v["overall"]["median_se_mm"].as_f64().unwrap(), v["overall"]["median_abs_error_mm"].as_f64().unwrap());
    assert!(se < 4.0 * err.max(0.1), "median SE {se} mm vs median error {err} mm");
    let md = std::fs::read_to_string(out.with_extension("md")).unwrap();
    assert!(md.contains("not available for real recordings"));
}
