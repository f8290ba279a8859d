//! `exocal search --shard I/N` + `exocal merge` through the binary, on a small built
//! cohort (twin subjects S1 and S4, 5 draws per digit: 20 calibrations): any split merged
//! in any order gives the single-process `search.json` byte for byte (wall times are in
//! `search.timings.json` beside it), and merge refuses an incomplete set, a set mixing two splits, two pipelines or
//! two versions of the input data — exit status 2, naming what is wrong, nothing written.

use std::ffi::OsStr;
use std::fmt::Debug;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn exocal<A: AsRef<OsStr>>(args: &[A]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_exocal")).current_dir(root()).args(args).output().expect("run exocal")
}

fn ok<A: AsRef<OsStr> + Debug>(args: &[A]) {
    let o = exocal(args);
    assert!(o.status.success(), "exocal {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

/// Runs that must fail with exit status 2 and a message containing every `needle`.
fn refused<A: AsRef<OsStr> + Debug>(args: &[A], needles: &[&str]) {
    let o = exocal(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "exocal {args:?}: expected exit 2, stderr:\n{err}");
    for n in needles {
        assert!(err.contains(n), "exocal {args:?}: stderr lacks '{n}':\n{err}");
    }
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The whole file: no wall time in it (it is in the timing file beside it, which must exist).
fn whole_file(p: &Path) -> Vec<u8> {
    let timings = p.with_file_name(format!("{}.timings.json", p.file_stem().unwrap().to_str().unwrap()));
    let t: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&timings).unwrap()).unwrap();
    assert!(t["search"].as_f64().is_some_and(|s| s >= 0.0), "{}: no search wall time", timings.display());
    let bytes = std::fs::read(p).unwrap();
    assert!(!String::from_utf8_lossy(&bytes).contains("wall_time_s"), "{} carries a wall time", p.display());
    bytes
}

fn pipeline(dir: &Path, name: &str, seed: u64) -> PathBuf {
    let ci = std::fs::read_to_string(root().join("pipelines/ci.toml")).unwrap();
    let text = ci
        .replace("samples = 50", "samples = 5")
        .replace("subjects = [\"S1\", \"S4\", \"S6\"]", "subjects = [\"S4\", \"S1\"]")
        .replace("seed = 20260201", &format!("seed = {seed}"))
        // Paths in a pipeline file are relative to it: point the copy at the repo's device.
        .replace(
            "device = \"devices/maestro-twin.toml\"",
            &format!("device = {:?}", root().join("pipelines/devices/maestro-twin.toml").display().to_string()),
        );
    assert!(text.contains("samples = 5\n") && text.contains("[\"S4\", \"S1\"]"), "pipelines/ci.toml changed shape");
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn any_split_merged_in_any_order_equals_the_single_process_search() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (rec, data, build) = (d.join("recordings"), d.join("dataset"), d.join("build"));
    let device = "pipelines/devices/maestro-twin.toml";
    ok(&["simulate", "--cohort", "datasets/maestro-twin/cohort.toml", "--out", s(&rec)]);
    std::fs::create_dir(&data).unwrap();
    for id in ["S1", "S4"] {
        std::fs::rename(rec.join(id), data.join(id)).unwrap();
    }
    ok(&["ingest", "--dataset", s(&data), "--out", s(&build), "--device", device]);
    ok(&["sync", "--build", s(&build), "--device", device]);
    let p = pipeline(d, "small.toml", 20260201);

    let whole = d.join("whole.json");
    ok(&["search", "--build", s(&build), "--pipeline", s(&p), "--out", s(&whole), "--quiet"]);
    let want = whole_file(&whole);
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&whole).unwrap()).unwrap();
    assert_eq!(v["subjects"][0]["subject"], "S4");
    assert_eq!(v["subjects"][1]["digits"]["thumb"]["scores_deg"].as_array().unwrap().len(), 5);

    let shard = |i: usize, n: usize, pipeline: &Path| {
        let out = d.join(format!("{}-{i}of{n}.json", pipeline.file_stem().unwrap().to_string_lossy()));
        ok(&[
            "search",
            "--build",
            s(&build),
            "--pipeline",
            s(pipeline),
            "--shard",
            &format!("{i}/{n}"),
            "--out",
            s(&out),
            "--quiet",
        ]);
        out
    };
    let merge = |files: &[&PathBuf], out: &Path| {
        let mut args = vec!["merge".to_string()];
        args.extend(files.iter().map(|f| s(f).to_string()));
        args.extend(["--out".to_string(), s(out).to_string()]);
        args
    };

    // N = 3 (units cut inside a (subject, digit)) merged back to front; N = 7 shuffled.
    let three: Vec<PathBuf> = (1..=3).map(|i| shard(i, 3, &p)).collect();
    let seven: Vec<PathBuf> = (1..=7).map(|i| shard(i, 7, &p)).collect();
    for (files, name) in [
        (vec![&three[2], &three[1], &three[0]], "merged3.json"),
        (vec![&seven[4], &seven[0], &seven[6], &seven[2], &seven[1], &seven[5], &seven[3]], "merged7.json"),
    ] {
        let out = d.join(name);
        ok(&merge(&files, &out));
        assert_eq!(whole_file(&out), want, "{name} differs from the single-process search");
    }
    // A shard of 3 holds a cut unit: 20 calibrations → [0, 6) = S4 index 0..5 and thumb 0..1.
    let part: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&three[0]).unwrap()).unwrap();
    let units: Vec<(String, u64, u64)> = part["units"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| (u["digit"].as_str().unwrap().to_string(), u["start"].as_u64().unwrap(), u["end"].as_u64().unwrap()))
        .collect();
    assert_eq!(units, vec![("index".to_string(), 0, 5), ("thumb".to_string(), 0, 1)]);

    // Refusals: exit 2, the problem named, no output file.
    let out = d.join("refused.json");
    refused(&merge(&[&seven[0], &seven[2], &seven[3], &seven[5], &seven[6]], &out), &["missing shard(s) 2/7, 5/7"]);
    refused(&merge(&[&three[0], &three[1], &seven[2]], &out), &["shard count 7 differs", "small-3of7.json"]);
    refused(&merge(&[&three[0], &three[0], &three[1], &three[2]], &out), &["shard 1/3 is given twice"]);
    let other = pipeline(d, "other.toml", 7);
    refused(&merge(&[&three[0], &three[1], &shard(3, 3, &other)], &out), &["pipeline hash", "other-3of3.json"]);
    std::fs::write(build.join("S1").join("notes.txt"), "a file added to the input data").unwrap();
    let changed = shard(2, 3, &p);
    refused(&merge(&[&three[0], &changed, &three[2]], &out), &["input data hash"]);
    assert!(!out.exists(), "a refused merge wrote {}", out.display());

    refused(
        &["search", "--build", s(&build), "--pipeline", s(&p), "--shard", "4/3", "--out", s(&out)],
        &["--shard '4/3'"],
    );
    refused(&["merge", s(&whole), "--out", s(&out)], &[s(&whole)]);
    assert!(!out.exists());
}
