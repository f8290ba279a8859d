//! Helpers shared by the integration tests (`crate::common` in the modules that use them).

use exocal::device::Device;
use exocal::formats::links::LinksFile;
use exocal::model::{Digit, DigitKind, Sensors};
use std::path::{Path, PathBuf};
use std::process::Command;

#[allow(dead_code)]
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The twin's default cohort (`datasets/maestro-twin/cohort.toml`) with the device path
/// `device` and, when `subjects` is not empty, only those subjects (the list of subjects
/// recorded without a sync line is filtered the same way).
#[allow(dead_code)]
pub fn cohort_subset(device: &Path, subjects: &[&str]) -> toml::Table {
    let text = std::fs::read_to_string(Path::new(ROOT).join("datasets/maestro-twin/cohort.toml")).unwrap();
    let mut v: toml::Table = toml::from_str(&text).unwrap();
    v.insert("device".into(), toml::Value::String(device.display().to_string()));
    if subjects.is_empty() {
        return v;
    }
    let keep = |x: &toml::Value| subjects.contains(&x.as_str().unwrap_or_else(|| x["id"].as_str().unwrap()));
    let subs = v["subjects"].as_array().unwrap().iter().filter(|x| keep(x)).cloned().collect();
    v.insert("subjects".into(), toml::Value::Array(subs));
    let streams = v.get_mut("streams").unwrap().as_table_mut().unwrap();
    let without = streams["subjects_without_sync"].as_array().unwrap().iter().filter(|x| keep(x)).cloned().collect();
    streams.insert("subjects_without_sync".into(), toml::Value::Array(without));
    v
}

/// Copy the folder `from` into `to`, recursively (created as needed).
#[allow(dead_code)]
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// Poses along a flex–extend path for every digit, and the recording built from them
/// with the inverse model and the given links.
#[allow(dead_code)]
pub fn build_recording(dev: &Device, links: &LinksFile, n: usize, out: &Path) -> Vec<(String, Vec<[f64; 3]>)> {
    let mut poses = Vec::new();
    let mut readings: Vec<(Digit, DigitKind, Vec<Sensors>)> = Vec::new();
    for (name, dl) in &links.digits {
        let m = dev.digit(*name).unwrap();
        let mut th = Vec::new();
        let mut rs = Vec::new();
        for i in 0..n {
            let u = i as f64 / (n - 1) as f64;
            let theta: Vec<f64> = m
                .rom
                .iter()
                .enumerate()
                .map(|(j, &(lo, hi))| {
                    lo + (hi - lo) * (0.5 - 0.5 * (std::f64::consts::PI * (u * (1.0 + j as f64))).cos())
                })
                .collect();
            let s = m.inverse(&dl.links_mm, dl.segments_mm[1], &theta).unwrap();
            let mut t3 = [0.0; 3];
            t3[..theta.len()].copy_from_slice(&theta);
            th.push(t3);
            rs.push(s);
        }
        poses.push((name.to_string(), th));
        readings.push((m.digit, m.kind, rs));
    }
    let time: Vec<f64> = (0..n).map(|i| i as f64 * 0.002).collect();
    let sync: Vec<f64> = (0..n).map(|i| if i > n / 2 { 1.0 } else { 0.0 }).collect();
    let refs: Vec<(Digit, DigitKind, &[Sensors])> = readings.iter().map(|(a, k, r)| (*a, *k, r.as_slice())).collect();
    exocal::formats::recording::write_exo_csv(out, &time, Some(&sync), &refs, dev).unwrap();
    poses
}

/// A path as the `&str` a command line takes.
pub fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `exocal ARGS` from the repository root; a failure fails the test with exocal's stderr.
pub fn exocal(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_exocal")).current_dir(ROOT).args(args).output().expect("run exocal");
    assert!(o.status.success(), "exocal {args:?} failed:\n{}", String::from_utf8_lossy(&o.stderr));
}

/// A JSON file, read whole.
pub fn load_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Where [`reduced_study`] put its recordings, BUILD folder and results.
pub struct StudyRun {
    pub recordings: PathBuf,
    pub build: PathBuf,
    pub search: PathBuf,
    pub summary: PathBuf,
}

/// The study stage by stage through the binary, into `dir`: simulate `cohort` (in
/// `format` when given) → ingest → sync with `device` → search → average → validate with
/// `pipeline`.
pub fn reduced_study(dir: &Path, cohort: &Path, device: &str, pipeline: &str, format: Option<&str>) -> StudyRun {
    let s = path_str;
    let (recordings, build) = (dir.join("recordings"), dir.join("build"));
    let (search, average, summary) = (dir.join("search.json"), dir.join("average.json"), dir.join("summary.json"));
    let mut simulate = vec!["simulate", "--cohort", s(cohort), "--out", s(&recordings)];
    if let Some(f) = format {
        simulate.extend(["--format", f]);
    }
    exocal(&simulate);
    exocal(&["ingest", "--dataset", s(&recordings), "--out", s(&build), "--device", device]);
    exocal(&["sync", "--build", s(&build), "--device", device]);
    exocal(&["search", "--build", s(&build), "--pipeline", pipeline, "--out", s(&search), "--quiet"]);
    exocal(&["average", "--search", s(&search), "--out", s(&average)]);
    let validate = dir.join("validate.json");
    exocal(&[
        "validate",
        "--build",
        s(&build),
        "--pipeline",
        pipeline,
        "--search",
        s(&search),
        "--average",
        s(&average),
        "--out",
        s(&validate),
        "--summary",
        s(&summary),
    ]);
    StudyRun { recordings, build, search, summary }
}
