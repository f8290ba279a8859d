//! The twin's recordings as a lab's acquisition writes them (docs/formats.md §6.1,
//! docs/twin.md §5.9): the reduced study (`pipelines/ci.toml`'s subjects S1, S4, S6 and
//! its 50 draws) run stage by stage through the binary twice — the twin wearing
//! `maestro-twin.toml` (degrees under `<digit>_<sensor>`) and wearing
//! `maestro-lab.toml` (raw 12-bit counts under the lab's labels, non-zero zeros, negative
//! signs, counts that wrap at 4096) — must give the same links (within 1e-6 mm) and the
//! same MAEs (within 1e-6): the counts are read back to the degree run's angles, up to
//! the last bit of their decimal text. `make lab-formats-counts` runs the same comparison
//! on the seven subjects and the paper's pipeline.

use crate::common::{exocal as run, load_json as load, path_str as s};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// simulate → ingest → sync → search → average → validate with `device` in `dir`;
/// returns the search results and the summary.
fn study(dir: &Path, device: &str) -> (Value, Value) {
    let dev = root().join(device);
    let cohort = dir.join("cohort.toml");
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(&cohort, toml::to_string(&crate::common::cohort_subset(&dev, &["S1", "S4", "S6"])).unwrap())
        .unwrap();
    // The reduced study's pipeline for this device (the build's device must be the
    // pipeline's), its paths made absolute for the copy's folder.
    let text = std::fs::read_to_string(root().join("pipelines/ci.toml")).unwrap();
    let text = text
        .replace("device = \"devices/maestro-twin.toml\"", &format!("device = {:?}", s(&dev)))
        .replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", &format!("cohort = {:?}", s(&cohort)));
    assert!(text.contains(s(&dev)), "ci.toml names its device as expected");
    let pipeline = dir.join("pipeline.toml");
    std::fs::write(&pipeline, text).unwrap();
    let run = crate::common::reduced_study(dir, &cohort, device, s(&pipeline), None);
    (load(&run.search), load(&run.summary))
}

/// The largest differences found, by what the number is.
#[derive(Default, Debug)]
struct Diffs {
    links_mm: f64,
    mae: f64,
    other: f64,
    numbers: usize,
    mismatches: Vec<String>,
}

/// Compare two result files number by number (provenance, wall times and the settings'
/// device and cohort paths aside: they name the inputs and the clock, not results);
/// anything but a number must be equal.
fn compare(path: &str, a: &Value, b: &Value, d: &mut Diffs) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let e = (x.as_f64().unwrap() - y.as_f64().unwrap()).abs();
            let slot = if path.contains("links") {
                &mut d.links_mm
            } else if path.contains("mae") {
                &mut d.mae
            } else {
                &mut d.other
            };
            *slot = slot.max(e);
            d.numbers += 1;
        }
        (Value::Object(x), Value::Object(y)) => {
            let inputs = path.ends_with(".settings");
            let keys = |m: &serde_json::Map<String, Value>| -> Vec<String> {
                m.keys()
                    .filter(|k| !matches!(k.as_str(), "provenance" | "timings_s" | "wall_time_s"))
                    .filter(|k| !(inputs && matches!(k.as_str(), "device" | "cohort")))
                    .cloned()
                    .collect()
            };
            if keys(x) != keys(y) {
                d.mismatches.push(format!("{path}: keys {:?} vs {:?}", keys(x), keys(y)));
                return;
            }
            for k in keys(x) {
                compare(&format!("{path}.{k}"), &x[&k], &y[&k], d);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                compare(&format!("{path}[{i}]"), p, q, d);
            }
        }
        (x, y) if x == y => {}
        (x, y) => d.mismatches.push(format!("{path}: {x} vs {y}")),
    }
}

#[test]
fn raw_counts_give_the_links_and_maes_of_the_degree_recordings() {
    let dir = tempfile::tempdir().unwrap();
    let (native_search, native_summary) = study(&dir.path().join("native"), "pipelines/devices/maestro-twin.toml");
    let (counts_search, counts_summary) = study(&dir.path().join("counts"), "pipelines/devices/maestro-lab.toml");

    // The counts run really read counts: the lab's labels, whole numbers, some wrapped.
    let flat = std::fs::read_to_string(dir.path().join("counts/recordings/S1/exo/flat.csv")).unwrap();
    assert!(flat.starts_with("TIME,TTL,POT_01,POT_02,"), "{}", &flat[..60]);
    let cells: Vec<i64> = flat
        .lines()
        .skip(1)
        .flat_map(|l| l.split(',').skip(2).map(|c| c.parse::<i64>().unwrap_or_else(|_| panic!("'{c}' is not a count"))))
        .collect();
    assert!(cells.iter().all(|c| (0..4096).contains(c)));
    assert!(
        cells.iter().any(|c| *c > 4000) && cells.iter().any(|c| *c < 96),
        "the flat hand has counts either side of the wrap"
    );

    let mut d = Diffs::default();
    compare("search", &counts_search, &native_search, &mut d);
    compare("summary", &counts_summary, &native_summary, &mut d);
    eprintln!(
        "counts vs degrees over {} numbers: links {:e} mm, MAE {:e}, other {:e}",
        d.numbers, d.links_mm, d.mae, d.other
    );
    assert!(d.mismatches.is_empty(), "{:#?}", d.mismatches);
    assert!(d.numbers > 1000, "the comparison saw the results ({} numbers)", d.numbers);
    assert!(d.links_mm <= 1e-6, "links differ by {:e} mm", d.links_mm);
    assert!(d.mae <= 1e-6, "MAEs differ by {:e}", d.mae);
    let mae = &native_summary["subjects"][0]["mae"]["optimal"]["index_mcp_deg"];
    assert!(mae.as_f64().is_some_and(|m| m > 0.0), "the summary holds the MAEs compared ({mae})");
}

/// `exocal track` reading raw counts from stdin (a live stream through the device's
/// channels) gives the rows it gives for the same recording in degrees from a file.
#[test]
fn track_from_stdin_reads_counts_as_the_degree_file_reads() {
    use exocal::device::Device;
    use exocal::formats::recording::{write_exo_csv, ExoRecording};
    use std::io::Write;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (twin_path, lab_path) =
        (root().join("pipelines/devices/maestro-twin.toml"), root().join("pipelines/devices/maestro-lab.toml"));
    let cohort = d.join("cohort.toml");
    std::fs::write(&cohort, toml::to_string(&crate::common::cohort_subset(&twin_path, &["S1"])).unwrap()).unwrap();
    run(&["simulate", "--cohort", s(&cohort), "--out", s(&d.join("rec"))]);
    let (twin, lab) = (Device::load(&twin_path).unwrap(), Device::load(&lab_path).unwrap());
    let degrees = d.join("rec/S1/exo/index_mcp_pip_r1.csv");
    let rec = ExoRecording::read(&degrees, &twin).unwrap();
    let digits: Vec<_> = rec.digits.iter().map(|(g, r)| (*g, g.kind(), r.as_slice())).collect();
    let counts = d.join("counts.csv");
    write_exo_csv(&counts, &rec.time_s, rec.sync.as_deref(), &digits, &lab).unwrap();
    let (twin_links, lab_links) = (d.join("twin-links.json"), d.join("lab-links.json"));
    run(&["links", "--device", s(&twin_path), "--nominal", "--out", s(&twin_links)]);
    run(&["links", "--device", s(&lab_path), "--nominal", "--out", s(&lab_links)]);
    let from_file = d.join("from-file.csv");
    run(&[
        "track",
        "--device",
        s(&twin_path),
        "--links",
        s(&twin_links),
        "--input",
        s(&degrees),
        "--output",
        s(&from_file),
    ]);
    let mut child = Command::new(env!("CARGO_BIN_EXE_exocal"))
        .args(["track", "--device", s(&lab_path), "--links", s(&lab_links), "--input", "-"])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let bytes = std::fs::read(&counts).unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || stdin.write_all(&bytes).unwrap());
    let o = child.wait_with_output().unwrap();
    writer.join().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (a, b) = (std::fs::read_to_string(&from_file).unwrap(), String::from_utf8(o.stdout).unwrap());
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(la.len(), rec.len() + 1);
    assert_eq!((la.len(), la[0]), (lb.len(), lb[0]), "same rows, same columns");
    let mut worst = 0.0f64;
    for (x, y) in la.iter().zip(&lb).skip(1) {
        for (p, q) in x.split(',').zip(y.split(',')) {
            worst = worst.max((p.parse::<f64>().unwrap() - q.parse::<f64>().unwrap()).abs());
        }
    }
    assert!(worst <= 1e-9, "stdin counts vs degree file: {worst:e}");
}
