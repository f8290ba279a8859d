//! The README's "Running the study on a lab's own recordings" section, run as written:
//! its pipeline template and its shell block, from a folder that is neither the
//! repository nor the dataset, on a lab-style copy of two twin subjects (renamed
//! markers through `marker_map`, one C3D in metres, no `truth/`, no cohort file, and no
//! hand geometry in `subject.json`: ingest derives it, docs/hand_geometry.md).

use exocal::formats::c3d::C3d;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The fenced block that follows `marker` in the README.
fn readme_block(marker: &str) -> String {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let after = &readme[readme.find(marker).unwrap_or_else(|| panic!("README lacks {marker}"))..];
    let start = after.find("```").unwrap();
    let body = &after[start..];
    let body = &body[body.find('\n').unwrap() + 1..];
    body[..body.find("```").unwrap()].to_string()
}

/// Copy the twin's subject folder as a lab would lay it out: markers renamed, `truth/` left
/// behind, the first task's C3D rewritten in metres. Returns the renamed-label function's map.
fn lab_subject(twin: &Path, lab: &Path, id: &str, new_id: &str) {
    let (from, to) = (twin.join(id), lab.join(new_id));
    let mut sj: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(from.join("subject.json")).unwrap()).unwrap();
    let rename = |l: &str| format!("{new_id}:{}", l.to_lowercase());
    std::fs::create_dir_all(to.join("exo")).unwrap();
    std::fs::create_dir_all(to.join("mocap")).unwrap();
    let mut metres_done = false;
    for t in sj["trials"].as_array().unwrap() {
        let (exo, mocap) = (t["exo"].as_str().unwrap(), t["mocap"].as_str().unwrap());
        std::fs::copy(from.join(exo), to.join(exo)).unwrap();
        let mut c = C3d::read(&from.join(mocap)).unwrap();
        c.labels = c.labels.iter().map(|l| rename(l)).collect();
        if !metres_done && t["role"] == "task" {
            c.units = "m".into();
            metres_done = true;
        }
        c.write(&to.join(mocap)).unwrap();
    }
    assert!(metres_done);
    let map: serde_json::Map<String, serde_json::Value> = sj["marker_map"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| (k.clone(), serde_json::Value::String(rename(k))))
        .collect();
    sj["marker_map"] = serde_json::Value::Object(map);
    sj["subject"] = serde_json::Value::String(new_id.into());
    sj.as_object_mut().unwrap().remove("device");
    for k in ["hand_markers_mm", "digit_planes", "skin_offset_mm"] {
        sj.as_object_mut().unwrap().remove(k);
    }
    std::fs::write(to.join("subject.json"), serde_json::to_string_pretty(&sj).unwrap()).unwrap();
}

#[test]
fn readme_lab_section_runs_as_written_from_any_folder() {
    let tmp = tempfile::tempdir().unwrap();
    // Two twin subjects (LOSO needs two), simulated from a copy of the cohort file.
    let text = std::fs::read_to_string(root().join("datasets/maestro-twin/cohort.toml")).unwrap();
    let mut v: toml::Table = toml::from_str(&text).unwrap();
    let device_src = root().join("pipelines/devices/maestro-twin.toml");
    v.insert("device".into(), toml::Value::String(device_src.display().to_string()));
    let keep = ["S1", "S4"];
    let subs = v["subjects"].as_array().unwrap().iter().filter(|s| keep.contains(&s["id"].as_str().unwrap())).cloned();
    v.insert("subjects".into(), toml::Value::Array(subs.collect()));
    let cohort = tmp.path().join("cohort.toml");
    std::fs::write(&cohort, toml::to_string(&v).unwrap()).unwrap();
    let twin = tmp.path().join("twin");
    exocal::twin::run(&cohort, &twin, &Default::default()).unwrap();

    let dataset = tmp.path().join("lab data");
    lab_subject(&twin, &dataset, "S1", "P01");
    lab_subject(&twin, &dataset, "S4", "P02");
    // The lab's settings folder: the README's pipeline template beside a device copy.
    let settings = tmp.path().join("settings");
    std::fs::create_dir_all(&settings).unwrap();
    std::fs::copy(&device_src, settings.join("maestro-twin.toml")).unwrap();
    let pipeline = readme_block("<!-- lab-pipeline -->");
    assert!(pipeline.contains("samples = 500"), "{pipeline}");
    std::fs::write(settings.join("lab.toml"), pipeline.replace("samples = 500", "samples = 8")).unwrap();

    // The shell block, with the three paths set to ours, run from a third folder.
    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    let block = readme_block("<!-- lab-commands -->");
    let mut script = String::new();
    for line in block.lines() {
        let set = |name: &str, p: &Path| format!("{name}='{}'", p.display());
        script.push_str(&match line.split('=').next() {
            Some("DATASET") => set("DATASET", &dataset),
            Some("DEVICE") => set("DEVICE", &settings.join("maestro-twin.toml")),
            Some("PIPELINE") => set("PIPELINE", &settings.join("lab.toml")),
            _ => line.to_string(),
        });
        script.push('\n');
    }
    assert!(script.contains("exocal report"), "{script}");
    let bin_dir = Path::new(env!("CARGO_BIN_EXE_exocal")).parent().unwrap().to_path_buf();
    let path = format!("{}:{}", bin_dir.display(), std::env::var("PATH").unwrap_or_default());
    let o = Command::new("bash")
        .args(["-euo", "pipefail", "-c", &script])
        .current_dir(&work)
        .env("PATH", path)
        .output()
        .unwrap();
    assert!(o.status.success(), "README lab block failed:\n{script}\n{}", String::from_utf8_lossy(&o.stderr));

    // What it produced: both lab subjects through every stage, the metres C3D in mm.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(work.join("reports/summary.json")).unwrap()).unwrap();
    let ids: Vec<&str> = summary["subjects"].as_array().unwrap().iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["P01", "P02"]);
    for s in summary["subjects"].as_array().unwrap() {
        let mae = s["mae"]["optimal"]["index_mcp_deg"].as_f64().unwrap();
        assert!(mae > 0.5 && mae < 15.0, "{}: index MCP MAE {mae}°", s["id"]);
    }
    let text = serde_json::to_string(&summary).unwrap();
    assert!(!text.contains(&tmp.path().display().to_string()), "the summary holds an absolute path");
    let page = std::fs::read_to_string(work.join("reports/index.html")).unwrap();
    assert!(page.contains("Fig. 4 section is omitted") && page.contains("comparisons with the paper are omitted"));
    assert!(page.contains("<b>Data: recorded dataset 'lab data'.</b>"), "the page must say what the data are");
    assert!(work.join("reports/table2.md").is_file() && !work.join("reports/table2_vs_paper.md").exists());
    let bsum: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(work.join("build/subjects/P01/summary.json")).unwrap()).unwrap();
    let units: Vec<&str> =
        bsum["trials"].as_array().unwrap().iter().map(|t| t["mocap_units"].as_str().unwrap().trim()).collect();
    assert!(units.contains(&"m") && units.contains(&"mm"), "{units:?}");
    // BUILD summaries: provenance, no absolute path, the device copied beside them.
    let btext = serde_json::to_string(&bsum).unwrap();
    assert!(!btext.contains(&tmp.path().display().to_string()), "BUILD summary holds an absolute path");
    assert!(bsum["provenance"]["tool"].as_str().unwrap().starts_with("exocal "));
    let hashes = bsum["provenance"]["inputs_sha256"].as_object().unwrap();
    let flat = std::fs::read(dataset.join("P01/exo/flat.csv")).unwrap();
    assert_eq!(hashes["exo/flat.csv"].as_str().unwrap(), exocal::files::sha256_hex(&flat));
    assert!(work.join("build/subjects/P01/device.toml").is_file());
    let g = exocal::artifacts::GeometryFile::load(&work.join("build/subjects/P01/geometry.json")).unwrap();
    assert_eq!(g.derived, ["hand_markers_mm", "digit_planes", "skin_offset_mm"]);
    // One exo schema across subjects: P02 (the twin's S4) has no sync line, yet a `sync` column.
    let cols = |s: &str| {
        let p = work.join(format!("build/subjects/{s}/exo/flat.parquet"));
        let t = exocal::artifacts::Table::read(&p).unwrap();
        let sync_recorded = t.present("sync", &p).unwrap().iter().any(|v| *v);
        (t.columns.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>(), sync_recorded)
    };
    let ((c1, s1), (c2, s2)) = (cols("P01"), cols("P02"));
    assert_eq!(c1, c2);
    assert!(s1 && !s2, "P01 sync recorded {s1}, P02 {s2}");
}
