//! The reduced study (`pipelines/ci.toml`: 3 subjects, 50 draws) run end to end through
//! the binary, stage by stage as `make reproduce` runs them, and checked against golden
//! values produced by this code and committed in `tests/golden/ci_summary.json`.
//!
//! Regenerate the golden file after an intended change of results with
//! `EXOCAL_BLESS=1 cargo test --release --test suite -- pipeline::` and commit it with the change.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn run(args: &[&str], threads: Option<&str>) {
    run_in(&root(), args, threads)
}

/// `exocal ARGS` with `cwd` as the working folder.
fn run_in(cwd: &Path, args: &[&str], threads: Option<&str>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_exocal"));
    cmd.current_dir(cwd).args(args);
    if let Some(t) = threads {
        cmd.env("RAYON_NUM_THREADS", t);
    }
    let o = cmd.output().expect("run exocal");
    assert!(o.status.success(), "exocal {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Drop the keys that are allowed to differ between runs (wall times).
fn strip_timings(v: &mut Value) {
    match v {
        Value::Object(m) => {
            m.remove("timings_s");
            // Provenance (tool version, input hashes) is not a result.
            m.remove("provenance");
            m.remove("wall_time_s");
            for x in m.values_mut() {
                strip_timings(x);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(strip_timings),
        _ => {}
    }
}

/// Field-by-field comparison with a relative tolerance on numbers; collects readable
/// differences (`subjects[2].mae.even.index_pip_deg: 7.81 vs golden 7.79`).
fn compare(path: &str, got: &Value, want: &Value, tol: f64, diffs: &mut Vec<String>) {
    match (got, want) {
        (Value::Number(a), Value::Number(b)) => {
            let (a, b) = (a.as_f64().unwrap(), b.as_f64().unwrap());
            if (a - b).abs() > tol * (1.0 + a.abs().max(b.abs())) {
                diffs.push(format!("{path}: {a} vs golden {b}"));
            }
        }
        (Value::Object(a), Value::Object(b)) => {
            for (k, bv) in b {
                match a.get(k) {
                    Some(av) => compare(&format!("{path}.{k}"), av, bv, tol, diffs),
                    None => diffs.push(format!("{path}.{k}: missing")),
                }
            }
            for k in a.keys().filter(|k| !b.contains_key(*k)) {
                diffs.push(format!("{path}.{k}: not in the golden file"));
            }
        }
        (Value::Array(a), Value::Array(b)) if a.len() == b.len() => {
            for (i, (av, bv)) in a.iter().zip(b).enumerate() {
                compare(&format!("{path}[{i}]"), av, bv, tol, diffs);
            }
        }
        (a, b) if a == b => {}
        (a, b) => diffs.push(format!("{path}: {} vs golden {}", short(a), short(b))),
    }
}

fn short(v: &Value) -> String {
    let t = v.to_string();
    if t.len() > 80 {
        format!("{}…", &t[..80])
    } else {
        t
    }
}

fn load(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn reduced_study_matches_golden_values_and_ignores_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (rec, build) = (d.join("recordings"), d.join("build"));
    let device = "pipelines/devices/maestro-twin.toml";
    let pipeline = "pipelines/ci.toml";
    run(&["simulate", "--cohort", "datasets/maestro-twin/cohort.toml", "--out", s(&rec)], None);
    run(&["ingest", "--dataset", s(&rec), "--out", s(&build), "--device", device], None);
    run(&["sync", "--build", s(&build), "--device", device], None);
    let mut searches = Vec::new();
    for threads in ["1", "2"] {
        let out = d.join(format!("search{threads}.json"));
        run(&["search", "--build", s(&build), "--pipeline", pipeline, "--out", s(&out), "--quiet"], Some(threads));
        searches.push(out);
    }
    let (mut a, mut b) = (load(&searches[0]), load(&searches[1]));
    strip_timings(&mut a);
    strip_timings(&mut b);
    assert!(a == b, "search results differ between 1 and 2 threads");
    let average = d.join("average.json");
    run(&["average", "--search", s(&searches[1]), "--out", s(&average)], None);
    let mut summaries = Vec::new();
    for threads in ["1", "2"] {
        let summary = d.join(format!("summary{threads}.json"));
        let validate = d.join(format!("validate{threads}.json"));
        run(
            &[
                "validate",
                "--build",
                s(&build),
                "--pipeline",
                pipeline,
                "--search",
                s(&searches[1]),
                "--average",
                s(&average),
                "--out",
                s(&validate),
                "--summary",
                s(&summary),
            ],
            Some(threads),
        );
        summaries.push(summary);
    }
    let (mut got, mut other) = (load(&summaries[1]), load(&summaries[0]));
    strip_timings(&mut got);
    strip_timings(&mut other);
    assert!(got == other, "summary.json differs between 1 and 2 threads (timings aside)");

    // The report renders from it.
    let reports = d.join("reports");
    run(&["sensitivity", "--device", device, "--pipeline", pipeline, "--out", s(&d.join("sensitivity.json"))], None);
    run(
        &[
            "report",
            "--summary",
            s(&summaries[1]),
            "--sensitivity",
            s(&d.join("sensitivity.json")),
            "--published",
            "pipelines/paper-published.toml",
            "--out",
            s(&reports),
        ],
        None,
    );
    let html = std::fs::read_to_string(reports.join("index.html")).unwrap();
    assert!(html.contains("Table II"));

    let golden_path = root().join("tests/golden/ci_summary.json");
    if std::env::var_os("EXOCAL_BLESS").is_some() {
        std::fs::create_dir_all(golden_path.parent().unwrap()).unwrap();
        std::fs::write(&golden_path, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
        return;
    }
    let want = load(&golden_path);
    let mut diffs = Vec::new();
    compare("summary", &got, &want, 1e-6, &mut diffs);
    assert!(diffs.is_empty(), "{} differences from {}:\n{}", diffs.len(), golden_path.display(), diffs.join("\n"));
    assert_eq!(got["subjects"].as_array().unwrap().len(), 3);
}

/// Every stage of the reduced study, `make reproduce`'s chain from simulate to report, with
/// paths relative to `cwd` and every output under `out` (relative to `cwd` too).
fn reduced_chain(cwd: &Path, out: &str, threads: &str) {
    let device = "pipelines/devices/maestro-twin.toml";
    let pipeline = "pipelines/ci.toml";
    let o = |name: &str| format!("{out}/{name}");
    let steps: Vec<Vec<String>> = vec![
        vec![
            "simulate".into(),
            "--cohort".into(),
            "datasets/maestro-twin/cohort.toml".into(),
            "--out".into(),
            o("recordings"),
        ],
        vec![
            "ingest".into(),
            "--dataset".into(),
            o("recordings"),
            "--out".into(),
            o("build"),
            "--device".into(),
            device.into(),
        ],
        vec!["sync".into(), "--build".into(), o("build"), "--device".into(), device.into()],
        vec![
            "search".into(),
            "--build".into(),
            o("build"),
            "--pipeline".into(),
            pipeline.into(),
            "--out".into(),
            o("search.json"),
            "--quiet".into(),
        ],
        vec!["average".into(), "--search".into(), o("search.json"), "--out".into(), o("average.json")],
        [
            "validate",
            "--build",
            &o("build"),
            "--pipeline",
            pipeline,
            "--search",
            &o("search.json"),
            "--average",
            &o("average.json"),
        ]
        .iter()
        .map(|x| x.to_string())
        .chain(["--out".into(), o("validate.json"), "--summary".into(), o("reports/summary.json")])
        .collect(),
        vec![
            "sensitivity".into(),
            "--device".into(),
            device.into(),
            "--pipeline".into(),
            pipeline.into(),
            "--out".into(),
            o("reports/sensitivity.json"),
        ],
        ["report", "--summary", &o("reports/summary.json"), "--sensitivity", &o("reports/sensitivity.json")]
            .iter()
            .map(|x| x.to_string())
            .chain(["--published".into(), "pipelines/paper-published.toml".into(), "--out".into(), o("reports")])
            .collect(),
    ];
    for step in &steps {
        let args: Vec<&str> = step.iter().map(|x| x.as_str()).collect();
        run_in(cwd, &args, Some(threads));
    }
}

/// Every file below `dir`, by its path relative to `dir`, with its bytes; the wall-time
/// files (`timings.json`, `*.timings.json`) left out, the one thing two runs may differ in.
fn tree(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    fn walk(base: &Path, d: &Path, out: &mut std::collections::BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                walk(base, &p, out);
            } else if name != "timings.json" && !name.ends_with(".timings.json") {
                out.insert(p.strip_prefix(base).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = Default::default();
    walk(dir, dir, &mut out);
    out
}

/// Same inputs, same bytes: the reduced study from the repository with 2
/// threads, and again from a copy of its inputs in another folder whose path holds a
/// space, with 1 thread and another output folder, writes every file (recordings, build,
/// search, average, validation, summary, report, figures) byte for byte the same; only the
/// wall-time files differ, and they exist.
#[test]
fn reduced_study_writes_the_same_bytes_from_another_folder() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(root().join("target")).unwrap();
    let here = tempfile::tempdir_in(root().join("target")).unwrap();
    let copy = dir.path().join("a copy").join("exocal");
    crate::common::copy_dir(&root().join("pipelines"), &copy.join("pipelines"));
    std::fs::create_dir_all(copy.join("datasets/maestro-twin")).unwrap();
    std::fs::copy(root().join("datasets/maestro-twin/cohort.toml"), copy.join("datasets/maestro-twin/cohort.toml"))
        .unwrap();
    let rel = here.path().strip_prefix(root()).unwrap().display().to_string();
    reduced_chain(&root(), &rel, "2");
    reduced_chain(&copy, "elsewhere/study", "1");
    let (a, b) = (tree(here.path()), tree(&copy.join("elsewhere/study")));
    assert!(
        a.len() > 20 && a.contains_key("reports/index.html") && a.contains_key("build/S1/summary.json"),
        "{:?}",
        a.keys()
    );
    // Fig. 2 finds the summary's device (relative to the pipeline's folder) from either folder.
    for digit in ["index", "thumb"] {
        assert!(a.contains_key(&format!("reports/figures/fig2_linkage_{digit}.svg")), "no Fig. 2 ({digit})");
    }
    let names = |t: &std::collections::BTreeMap<String, Vec<u8>>| t.keys().cloned().collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b), "the two runs wrote different files");
    let differ: Vec<&String> = a.iter().filter(|(k, v)| b[*k] != **v).map(|(k, _)| k).collect();
    assert!(differ.is_empty(), "{} file(s) differ between the two folders: {differ:?}", differ.len());
    for t in ["search.timings.json", "average.timings.json", "reports/timings.json"] {
        assert!(here.path().join(t).is_file() && copy.join("elsewhere/study").join(t).is_file(), "{t} missing");
    }
}

/// `exocal solver-sweep` on the reduced study: two configurations (LM and the
/// fminunc-like BFGS with a loose optimality tolerance) at 4 draws, the same bytes with 1
/// and 2 threads, every quantity present, LM at its own minimum; then the report and the
/// figure from it.
#[test]
fn solver_sweep_runs_the_reduced_study_and_ignores_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (rec, build) = (d.join("recordings"), d.join("build"));
    let device = "pipelines/devices/maestro-twin.toml";
    run(&["simulate", "--cohort", "datasets/maestro-twin/cohort.toml", "--out", s(&rec)], None);
    run(&["ingest", "--dataset", s(&rec), "--out", s(&build), "--device", device], None);
    run(&["sync", "--build", s(&build), "--device", device], None);
    let ci = root().join("pipelines/ci.toml");
    let sweep = d.join("sweep.toml");
    std::fs::write(
        &sweep,
        format!(
            "draws = 4\n[reference]\ngtol = 1e-12\nxtol = 1e-10\nftol = 1e-11\nmax_iter = 400\n\
             [[configuration]]\nname = \"lm\"\ndescription = \"ci.toml as it is\"\npipeline = {ci:?}\n\
             [[configuration]]\nname = \"bfgs-loose\"\ndescription = \"BFGS, tolerance 1e-3\"\npipeline = {ci:?}\n\
             method = \"bfgs\"\noptimality_tolerance = 1e-3\n"
        ),
    )
    .unwrap();
    let mut outs = Vec::new();
    for threads in ["1", "2"] {
        let out = d.join(format!("sweep{threads}.json"));
        run(&["solver-sweep", "--build", s(&build), "--sweep", s(&sweep), "--out", s(&out), "--quiet"], Some(threads));
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(outs[0] == outs[1], "solver_sweep.json differs between 1 and 2 threads");
    let v: Value = serde_json::from_slice(&outs[1]).unwrap();
    let configs = v["configurations"].as_array().unwrap();
    assert_eq!(configs.len(), 2);
    let metrics = ["thumb_mcp_deg", "thumb_ip_deg", "thumb_tip_mm", "index_mcp_deg", "index_pip_deg", "index_tip_mm"];
    for c in configs {
        assert_eq!(c["draws"], 4);
        for m in metrics {
            let d = &c["opt_minus_even"][m];
            assert_eq!(d["n"], 3, "{}: {m}", c["name"]);
            assert!(d["mean_diff"].as_f64().unwrap().is_finite(), "{}: {m}", c["name"]);
            assert!(c["avg_row_pct"]["optimal"][m].as_f64().unwrap().is_finite());
        }
        for digit in ["index", "thumb"] {
            let f = c["stopped_short_fraction"][digit].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&f), "{}: stopped short {f}", c["name"]);
        }
    }
    assert_eq!(configs[0]["solver"], "lm");
    assert_eq!(configs[1]["solver"], "bfgs");
    assert_eq!(configs[1]["optimality_tolerance"], 1e-3);
    // LM with the prior stops at the minimum of its own cost.
    for digit in ["index", "thumb"] {
        assert_eq!(configs[0]["stopped_short_fraction"][digit], 0.0, "lm {digit}");
        let f = configs[0]["median_fraction_to_minimum"][digit].as_f64().unwrap();
        assert!((f - 1.0).abs() < 0.05, "lm {digit}: fraction to the minimum {f}");
    }

    let json = d.join("sweep2.json");
    run(&["solver-sweep-report", "--sweep", s(&json), "--out", s(&d.join("reports"))], None);
    let md = std::fs::read_to_string(d.join("reports/solver_sweep.md")).unwrap();
    assert!(md.contains("## Conclusion") && md.contains("`bfgs-loose`"), "{md}");
    assert!(d.join("reports/figures/solver_sweep.svg").is_file());
}
