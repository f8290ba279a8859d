//! The example lab dataset, `datasets/example-lab/`: two twin subjects as a lab would hand
//! them over, generated here from the twin and checked byte for byte against the committed
//! copy (`make example-lab`, i.e. `EXOCAL_BLESS=1 cargo test --release --test suite -- example_lab::`,
//! writes it anew), then run as the README says: `exocal dataset check`, the study through
//! `make reproduce DATASET=… OUT=…` with few draws, and `exocal view` on its build.
//!
//! The subjects are `P01` and `P02` (the twin's S1 and S4; S4 has no sync line, so its
//! streams are aligned by cross-correlation), recorded with the twin's device in raw
//! 12-bit counts (`maestro-lab.toml`, its `[exo_channels]`: the lab's labels `POT_01`, …,
//! zeros and signs), each in the format its lab uses (`exocal simulate --format`, one run
//! per format, the subject taken from it): P01 one LabRecorder XDF session
//! (`session.xdf`: exo counts, mocap in metres and the trials' start/end events, each
//! stream on its own clock), P02 raw-count exo CSVs beside QTM TSV exports. The markers
//! carry the lab's labels (`P01:IDX_MCP`, …). `subject.json` is what `exocal dataset init`
//! drafts with the measured hand size filled in, so it has no hand geometry (ingest
//! derives it, and the test holds the derivation against the twin's placement), and
//! there is no `truth/` and no `manifest.json`. Two repetitions per task and no pinch
//! keep it to a few MB.

use exocal::twin::{DatasetFormat, SimulateOptions};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The twin subjects the example holds, their lab ids and the format of their recordings.
const SUBJECTS: [(&str, &str, DatasetFormat); 2] =
    [("S1", "P01", DatasetFormat::Xdf), ("S4", "P02", DatasetFormat::QtmTsv)];

/// The device the example's recordings are in, and its name in the dataset.
const DEVICE: &str = "pipelines/devices/maestro-lab.toml";
const DEVICE_FILE: &str = "maestro-lab.toml";

/// The twin's `subject.json` of each lab subject (hand size and the true hand geometry).
type TwinSubjects = BTreeMap<String, serde_json::Value>;

/// Simulate the example's twin subjects (both, so each keeps its place in the cohort and
/// with it its random draws), their markers labelled `<lab_id>:<marker>`, in `format`,
/// into `dir`.
fn simulate(lab_id: &str, format: DatasetFormat, dir: &Path) {
    let text = std::fs::read_to_string(root().join("datasets/maestro-twin/cohort.toml")).unwrap();
    let mut v: toml::Table = toml::from_str(&text).unwrap();
    v.insert("device".into(), toml::Value::String(root().join(DEVICE).display().to_string()));
    let keep: Vec<&str> = SUBJECTS.iter().map(|(s, _, _)| *s).collect();
    let subs = v["subjects"].as_array().unwrap().iter().filter(|s| keep.contains(&s["id"].as_str().unwrap())).cloned();
    v.insert("subjects".into(), toml::Value::Array(subs.collect()));
    let traj = v.get_mut("trajectories").unwrap().as_table_mut().unwrap();
    traj.insert("repetitions".into(), toml::Value::Integer(2));
    traj.get_mut("pinch").unwrap().as_table_mut().unwrap().insert("enabled".into(), toml::Value::Boolean(false));
    let markers = v.get_mut("markers").unwrap().as_table_mut().unwrap();
    markers.insert("label_prefix".into(), toml::Value::String(format!("{lab_id}:")));
    let cohort = dir.join(format!("cohort-{lab_id}.toml"));
    std::fs::write(&cohort, toml::to_string(&v).unwrap()).unwrap();
    exocal::twin::run(&cohort, &dir.join(lab_id), &SimulateOptions { format, ..Default::default() }).unwrap();
}

/// Write the example lab dataset into `out` (which must not exist); returns the twin's
/// `subject.json` per lab subject.
fn generate(out: &Path) -> TwinSubjects {
    let tmp = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(out).unwrap();
    std::fs::copy(root().join(DEVICE), out.join(DEVICE_FILE)).unwrap();
    std::fs::write(out.join("lab.toml"), LAB_PIPELINE).unwrap();
    let mut twins = TwinSubjects::new();
    for (twin_id, lab_id, format) in SUBJECTS {
        simulate(lab_id, format, tmp.path());
        let from = tmp.path().join(lab_id).join(twin_id);
        // Everything the twin wrote for the subject but its metadata and its truth.
        for f in files(&from) {
            if f == Path::new("subject.json") || f.starts_with("truth") {
                continue;
            }
            let to = out.join(lab_id).join(&f);
            std::fs::create_dir_all(to.parent().unwrap()).unwrap();
            if f.extension().is_some_and(|e| e == "tsv") {
                std::fs::write(to, qtm_decimals(&std::fs::read_to_string(from.join(&f)).unwrap())).unwrap();
            } else {
                std::fs::copy(from.join(&f), to).unwrap();
            }
        }
        let sj = std::fs::read_to_string(from.join("subject.json")).unwrap();
        twins.insert(lab_id.to_string(), serde_json::from_str(&sj).unwrap());
    }
    // subject.json as `dataset init` drafts it, with the hand size the lab measured.
    let drafts = exocal::stages::dataset::init(out, out).unwrap();
    for d in &drafts {
        let p = d.written.as_ref().expect("a draft per subject");
        let mut sj: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap();
        for k in ["hand_length_cm", "hand_width_cm"] {
            sj[k] = twins[&d.id][k].clone();
        }
        let mut text = serde_json::to_string_pretty(&sj).unwrap();
        text.push('\n');
        std::fs::write(p, text).unwrap();
    }
    twins
}

/// A QTM TSV export with its coordinates in three decimals, as QTM writes them (the twin
/// prints every digit of the f32 its C3D would store): every cell after `Frame` and
/// `Time` of the data lines, which follow the `Frame` header line.
fn qtm_decimals(text: &str) -> String {
    let mut out = String::with_capacity(text.len() / 2);
    let mut data = false;
    for line in text.lines() {
        if data {
            let cells: Vec<String> = line
                .split('\t')
                .enumerate()
                .map(|(k, c)| match c.parse::<f64>() {
                    Ok(v) if k >= 2 && c.contains('.') => format!("{v:.3}"),
                    _ => c.to_string(),
                })
                .collect();
            out.push_str(&cells.join("\t"));
        } else {
            out.push_str(line);
            data = line.starts_with("Frame\t");
        }
        out.push('\n');
    }
    out
}

/// The example's pipeline file: the paper study's settings (`pipelines/paper.toml`).
const LAB_PIPELINE: &str = "# The study settings for the example lab dataset (docs/formats.md §6.1); every key not
# given takes the default of pipelines/paper.toml.
device = \"maestro-lab.toml\"
[study]
seed = 1
samples = 500
weight_range = [0.0, 10.0]
";

/// Every file under `dir`, relative, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                out.push(e.path().strip_prefix(dir).unwrap().to_path_buf());
            }
        }
    }
    out.sort();
    out
}

fn exocal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).output().unwrap()
}

fn ok(o: &std::process::Output, what: &str) -> String {
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    assert_eq!(o.status.code(), Some(0), "{what}:\n{text}\n{}", String::from_utf8_lossy(&o.stderr));
    text
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The angle between two directions [deg].
fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
    let n = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (dot / (n(a) * n(b))).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The hand geometry ingest derived for each subject of `build` against the twin's
/// placement (its `subject.json`): cluster within 2 mm, planes within 2°, skin offset within
/// 2 mm. Returns per subject the largest cluster error [mm], plane error [deg] and skin
/// offset error [mm].
fn geometry_errors(build: &Path, twins: &TwinSubjects) -> BTreeMap<String, [f64; 3]> {
    let mut out = BTreeMap::new();
    for (id, truth) in twins {
        let g = exocal::artifacts::GeometryFile::load(&build.join(id).join("geometry.json")).unwrap();
        assert_eq!(g.derived, ["hand_markers_mm", "digit_planes", "skin_offset_mm"], "{id}");
        assert_eq!((g.flat_trial.as_str(), g.mcp_trial.as_str()), ("flat", "mcp_flexion"), "{id}");
        let mut cluster: f64 = 0.0;
        for (m, p) in &g.hand_markers_mm {
            let t: Vec<f64> =
                truth["hand_markers_mm"][m].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
            let d = p.iter().zip(&t).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            assert!(d < 2.0, "{id}: {m} derived at {p:?}, the twin's is {t:?}");
            cluster = cluster.max(d);
        }
        let mut plane: f64 = 0.0;
        for (d, pl) in &g.digit_planes {
            let t = &truth["digit_planes"][d.as_str()];
            let v = |k: &str| -> [f64; 3] {
                let a: Vec<f64> = t[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
                [a[0], a[1], a[2]]
            };
            let (x, y) = (v("x_axis"), v("y_axis"));
            let normal = [x[1] * y[2] - x[2] * y[1], x[2] * y[0] - x[0] * y[2], x[0] * y[1] - x[1] * y[0]];
            let a = angle_deg(pl.normal, normal);
            assert!(a < 2.0, "{id}: {d} plane normal {:?} is {a:.3}° from the twin's", pl.normal);
            plane = plane.max(a);
        }
        let skin = (g.skin_offset_mm - truth["skin_offset_mm"].as_f64().unwrap()).abs();
        assert!(skin < 2.0, "{id}: skin offset {} mm", g.skin_offset_mm);
        out.insert(id.clone(), [cluster, plane, skin]);
    }
    out
}

#[test]
fn example_lab_dataset_is_what_the_generator_writes() {
    let tmp = tempfile::tempdir().unwrap();
    let fresh = tmp.path().join("example-lab");
    let twins = generate(&fresh);
    let committed = root().join("datasets/example-lab");
    if std::env::var_os("EXOCAL_BLESS").is_some() {
        if committed.exists() {
            std::fs::remove_dir_all(&committed).unwrap();
        }
        generate(&committed);
        return;
    }
    let (want, have) = (files(&fresh), files(&committed));
    assert_eq!(have, want, "datasets/example-lab/ holds other files than the generator writes (make example-lab)");
    let total: u64 = want.iter().map(|f| std::fs::metadata(fresh.join(f)).unwrap().len()).sum();
    assert!(total < 8_000_000, "the example lab dataset is {total} bytes");
    for f in &want {
        let (a, b) = (std::fs::read(fresh.join(f)).unwrap(), std::fs::read(committed.join(f)).unwrap());
        assert!(
            a == b,
            "datasets/example-lab/{} differs from what the generator writes (make example-lab)",
            f.display()
        );
    }
    // What the lab hands over: P01 one session, P02 raw counts beside QTM exports, and
    // no hand geometry in either subject.json.
    assert!(want.contains(&PathBuf::from("P01/session.xdf")) && !want.iter().any(|f| f.starts_with("P01/exo")));
    assert!(want.iter().any(|f| f.starts_with("P02/mocap") && f.extension().is_some_and(|e| e == "tsv")));
    let xdf = exocal::formats::xdf::Xdf::read(&committed.join("P01/session.xdf")).unwrap();
    let exo = xdf.stream("ExoSensors").unwrap();
    assert_eq!(exo.format.name(), "int16");
    assert_eq!(&exo.channel_labels()[..3], ["TTL", "POT_01", "POT_02"]);
    assert_eq!(exo.channel_field("unit")[1], "counts");
    let p02_flat = std::fs::read_to_string(committed.join("P02/exo/flat.csv")).unwrap();
    assert!(p02_flat.starts_with("TIME,POT_01,POT_02,POT_03,POT_04,"), "{}", &p02_flat[..80]);
    for id in ["P01", "P02"] {
        let sj = std::fs::read_to_string(committed.join(id).join("subject.json")).unwrap();
        for k in ["hand_markers_mm", "digit_planes", "skin_offset_mm", "truth"] {
            assert!(!sj.contains(k), "{id}/subject.json holds {k}");
        }
    }

    // Ingest derives the hand geometry of both, the session subject's from its events.
    let build = tmp.path().join("build");
    let device = committed.join(DEVICE_FILE);
    ok(
        &exocal(&["ingest", "--dataset", s(&committed), "--out", s(&build), "--device", s(&device)]),
        "exocal ingest datasets/example-lab",
    );
    let errors = geometry_errors(&build, &twins);
    for (id, [c, p, k]) in &errors {
        println!("{id}: derived cluster within {c:.3} mm, planes within {p:.3}°, skin offset within {k:.3} mm");
    }
}

#[test]
fn example_lab_dataset_checks_clean_and_reproduces_into_its_own_folder() {
    let data = root().join("datasets/example-lab");
    let device = data.join(DEVICE_FILE);
    let text = ok(&exocal(&["dataset", "check", s(&data), "--device", s(&device)]), "exocal dataset check");
    assert!(text.contains("no problems") && text.contains("subject P02"), "{text}");
    assert_eq!(text.matches("hand_markers_mm, digit_planes, skin_offset_mm derived").count(), 2, "{text}");
    // The session subject: its streams, trials from its events, the shared clock.
    assert!(text.contains("session session.xdf: exo stream 'ExoSensors' (14 channels, 500 Hz)"), "{text}");
    assert!(text.contains("from events 'index_mcp_r1 start' … 'index_mcp_r1 end'"), "{text}");
    let p01 = &text[text.find("subject P01").unwrap()..text.find("subject P02").unwrap()];
    let p02 = &text[text.find("subject P02").unwrap()..];
    let flat_row = |block: &str| block.lines().find(|l| l.trim_start().starts_with("flat ")).unwrap().to_string();
    let (r1, r2) = (flat_row(p01), flat_row(p02));
    assert!(r1.contains("11/11") && r1.contains("index 4, middle 4, thumb 5") && r1.ends_with("lsl, xcorr"), "{r1}");
    assert!(r2.contains("11/11") && r2.ends_with("xcorr") && !r2.contains("lsl"), "{r2}");
    assert!(p02.contains("from exo/flat.csv + mocap/flat.tsv"), "{p02}");

    // `make reproduce DATASET=…` with a few draws, into a folder of its own.
    let tmp = tempfile::tempdir().unwrap();
    let pipeline = tmp.path().join("lab.toml");
    std::fs::write(
        &pipeline,
        LAB_PIPELINE
            .replace("samples = 500", "samples = 8")
            .replace("device = \"maestro-lab.toml\"", &format!("device = \"{}\"", device.display())),
    )
    .unwrap();
    let out = tmp.path().join("out");
    let bin = env!("CARGO_BIN_EXE_exocal");
    let o = Command::new("make")
        .current_dir(root())
        .args([
            "--no-print-directory",
            "-o",
            bin,
            "reproduce",
            &format!("EXOCAL={bin}"),
            &format!("DATASET={}", data.display()),
            &format!("DEVICE={}", device.display()),
            &format!("PIPELINE={}", pipeline.display()),
            &format!("OUT={}", out.display()),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "make reproduce DATASET=…:\n{}", String::from_utf8_lossy(&o.stderr));
    let page = std::fs::read_to_string(out.join("reports/index.html")).unwrap();
    assert!(page.contains("recorded dataset 'example-lab'"), "the page must say what the data are");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reports/summary.json")).unwrap()).unwrap();
    let ids: Vec<&str> = summary["subjects"].as_array().unwrap().iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["P01", "P02"]);
    assert!(out.join("build/subjects/P01/geometry.json").is_file());
    assert!(!root().join("build/subjects/P01").exists() || !out.starts_with(root()), "wrote into the twin's build/");

    // The session subject calibrated from its ingested flat-hand and MCP-flexion trials,
    // with the subject's hand length, then the replay page of one of its task trials.
    let links = tmp.path().join("links.json");
    let build = out.join("build/subjects");
    ok(
        &exocal(&[
            "-q",
            "calibrate",
            "--device",
            s(&device),
            "--build",
            s(&build),
            "--subject",
            "P01",
            "-o",
            s(&links),
        ]),
        "exocal calibrate --build … --subject P01",
    );
    let cal: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&links).unwrap()).unwrap();
    let p01: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(data.join("P01/subject.json")).unwrap()).unwrap();
    assert_eq!(cal["hand_length_cm"], p01["hand_length_cm"], "the subject's hand length");
    let dev = exocal::device::Device::load(&device).unwrap();
    let nominal = exocal::formats::links::LinksFile::nominal(&dev, None);
    let calibrated = exocal::formats::links::LinksFile::load(&links, &dev).unwrap();
    assert_ne!(
        serde_json::to_value(&calibrated.digits).unwrap(),
        serde_json::to_value(&nominal.digits).unwrap(),
        "calibrated links differ from the nominal ones"
    );
    let html = tmp.path().join("P01.html");
    ok(
        &exocal(&[
            "view",
            "--device",
            s(&device),
            "--links",
            s(&links),
            "--build",
            s(&build),
            "--subject",
            "P01",
            "--trial",
            "index_mcp_pip_r1",
            "-o",
            s(&html),
        ]),
        "exocal view --build … --subject P01",
    );
    let data = exocal::view::read_data(&std::fs::read_to_string(&html).unwrap()).unwrap();
    assert!(data.rows.len() > 100 && !data.methods.is_empty(), "{} rows", data.rows.len());
    assert!(data.methods.iter().all(|m| m.rows.len() == data.rows.len()));
}

/// `exocal dataset init` on P01 and P02 without their `subject.json`: the drafts equal the
/// committed files but for the hand size (null until measured), and it prints every
/// guess it drafted (streams, trials with their events or files, roles, tasks,
/// repetitions, markers).
#[test]
fn dataset_init_drafts_the_example_from_its_session_and_its_exports() {
    let tmp = tempfile::tempdir().unwrap();
    let lab = tmp.path().join("lab");
    let data = root().join("datasets/example-lab");
    for f in files(&data) {
        if f.file_name().is_some_and(|n| n == "subject.json") {
            continue;
        }
        let to = lab.join(&f);
        std::fs::create_dir_all(to.parent().unwrap()).unwrap();
        std::fs::copy(data.join(&f), to).unwrap();
    }
    let text = ok(&exocal(&["dataset", "init", s(&lab)]), "exocal dataset init");
    let load = |p: &Path| -> serde_json::Value { serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap() };
    for id in ["P01", "P02"] {
        let mut draft = load(&lab.join(id).join("subject.json"));
        let committed = load(&data.join(id).join("subject.json"));
        for k in ["hand_length_cm", "hand_width_cm"] {
            assert_eq!(draft[k], serde_json::Value::Null, "{id}: {k}");
            draft[k] = committed[k].clone();
        }
        assert_eq!(draft, committed, "{id}: the draft differs from the committed subject.json beyond the hand size");
        let block = &text[text.find(&format!("{id}: wrote")).unwrap()..];
        let block = &block[..block[1..].find("\nP0").map_or(block.len(), |k| k + 1)];
        for t in committed["trials"].as_array().unwrap() {
            let (name, role) = (t["name"].as_str().unwrap(), t["role"].as_str().unwrap());
            let task = t.get("task").and_then(|v| v.as_str()).map(|t| format!(", task {t}")).unwrap_or_default();
            let line = format!("trial {name}: role {role}{task}, repetition {}", t["repetition"]);
            assert!(block.contains(&line), "{id}: no guess '{line}' in:\n{block}");
            let source = match t.get("start_event").and_then(|v| v.as_str()) {
                Some(a) => format!("trial {name}: between events '{a}' and '{}'", t["end_event"].as_str().unwrap()),
                None => format!("trial {name}: {} with {}", t["exo"].as_str().unwrap(), t["mocap"].as_str().unwrap()),
            };
            assert!(block.contains(&source), "{id}: no '{source}' in:\n{block}");
        }
        for (ours, label) in committed["marker_map"].as_object().unwrap() {
            assert!(block.contains(&format!("marker {ours} = '{}'", label.as_str().unwrap())), "{id}: {ours}");
        }
    }
    assert!(text.contains("exo_stream 'ExoSensors'") && text.contains("events_stream 'TrialEvents'"), "{text}");
    // With the hand measured the drafts are the committed files, which the test above checks clean.
}
