//! `ingest` → `sync` → `study::load` against the digital twin's truth (read here only,
//! never by a stage), a lab's own dataset layout, and bad input through the binary.

use exocal::artifacts::{self, IngestSummary, Table};
use exocal::device::Device;
use exocal::formats::c3d::C3d;
use exocal::model::Digit;
use exocal::protocol::SyncResult;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn device_path() -> PathBuf {
    Path::new(ROOT).join("pipelines/devices/maestro-twin.toml")
}

fn device() -> Device {
    Device::load(&device_path()).unwrap()
}

/// Write the twin's default cohort (device path made absolute) and simulate it into `dir`.
/// `subjects`: keep only these ids (all when empty).
fn simulate(dir: &Path, subjects: &[&str]) -> PathBuf {
    let v = crate::common::cohort_subset(&device_path(), subjects);
    let cohort = dir.join("cohort.toml");
    std::fs::write(&cohort, toml::to_string(&v).unwrap()).unwrap();
    let data = dir.join("data");
    exocal::twin::run(&cohort, &data, &Default::default()).unwrap();
    data
}

/// A CSV of floats with a header → columns by name.
fn read_csv(path: &Path) -> BTreeMap<String, Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let mut cols: Vec<Vec<f64>> = vec![vec![]; names.len()];
    for l in lines {
        for (c, x) in cols.iter_mut().zip(l.split(',')) {
            c.push(x.parse().unwrap());
        }
    }
    names.into_iter().zip(cols).collect()
}

fn truth_json(data: &Path, subject: &str, trial: &str) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(data.join(subject).join("truth").join(format!("{trial}.json"))).unwrap(),
    )
    .unwrap()
}

#[test]
fn twin_cohort_sync_and_mocap_angles_match_truth() {
    let tmp = tempfile::tempdir().unwrap();
    let data = simulate(tmp.path(), &[]);
    let build = tmp.path().join("build");
    let t0 = std::time::Instant::now();
    let rep = exocal::stages::ingest::run(&data, &build, Some(&device_path()), false, &Default::default()).unwrap();
    let t_ingest = t0.elapsed();
    assert_eq!(rep.ingested.len(), 7);
    assert!(rep.failed.is_empty());
    let t1 = std::time::Instant::now();
    exocal::stages::sync::run(&build, None, &Default::default()).unwrap();
    eprintln!(
        "ingest {:.2} s, sync {:.2} s (7 subjects x 40 files)",
        t_ingest.as_secs_f64(),
        t1.elapsed().as_secs_f64()
    );
    let dev = device();
    let (mut max_ttl, mut max_xcorr): (f64, f64) = (0.0, 0.0);
    let (mut n_xcorr, mut n_xcorr_5ms) = (0, 0);
    for s in exocal::study::load::list_subjects(&build) {
        let dir = artifacts::subject_dir(&build, &s);
        let summary: IngestSummary = exocal::files::load_json(&artifacts::summary_path(&dir)).unwrap();
        let sync: Vec<SyncResult> = exocal::files::load_json(&artifacts::sync_path(&dir)).unwrap();
        // Sync offsets against the truth.
        for r in &sync {
            let truth = truth_json(&data, &s, &r.trial)["mocap_offset_s"].as_f64().unwrap();
            let err = (r.offset_s - truth).abs();
            match (s.as_str(), r.trial.as_str()) {
                ("S4", "flat") => assert_eq!((r.method.as_str(), r.offset_s), ("none", 0.0)),
                ("S4", _) => {
                    assert_eq!(r.method.as_str(), "xcorr", "{s} {}", r.trial);
                    eprintln!("{s} {}: xcorr error {:.3} ms r {:.5}", r.trial, err * 1e3, r.quality);
                    // Issue 4: within 5 ms by cross-correlation (the tasks' rest lead-in lets
                    // the mocap see every motion whole).
                    assert!(err < 5e-3, "{s} {}: xcorr offset {} vs truth {truth}", r.trial, r.offset_s);
                    n_xcorr += 1;
                    if err < 5e-3 {
                        n_xcorr_5ms += 1;
                    }
                    assert!(r.quality > 0.95, "{s} {}: r = {}", r.trial, r.quality);
                    max_xcorr = max_xcorr.max(err);
                }
                _ => {
                    assert_eq!(r.method.as_str(), "ttl", "{s} {}", r.trial);
                    assert!(err < 1e-3, "{s} {}: TTL offset {} vs truth {truth}", r.trial, r.offset_s);
                    max_ttl = max_ttl.max(err);
                }
            }
        }
        // Mocap joint angles and fingertips against the truth (true offset, true segments).
        let mut abs_err: BTreeMap<String, (f64, usize)> = BTreeMap::new();
        let mut add = |k: String, e: f64| {
            let a = abs_err.entry(k).or_insert((0.0, 0));
            a.0 += e;
            a.1 += 1;
        };
        for t in &summary.trials {
            let tj = truth_json(&data, &s, &t.name);
            let offset = tj["mocap_offset_s"].as_f64().unwrap();
            let ang = read_csv(&data.join(&s).join("truth").join(format!("{}_angles.csv", t.name)));
            let mp = artifacts::mocap_path(&dir, &t.name);
            let m = Table::read(&mp).unwrap();
            let mt = m.f64("time_s", &mp).unwrap();
            for (digit, joints) in [(Digit::Index, vec!["mcp", "pip"]), (Digit::Thumb, vec!["cmc", "mcp", "ip"])] {
                let model = &dev.digits[&digit];
                let seg: Vec<f64> = tj["digits"][digit.as_str()]["segments_mm"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                let seg = [seg[0], seg[1], seg[2]];
                // Gaps are nulls (NaN in memory) in every column of the digit, never numbers.
                let valid = m.present(&format!("{digit}_tip_x_mm"), &mp).unwrap();
                for j in joints.iter() {
                    assert_eq!(m.present(&format!("{digit}_{j}_deg"), &mp).unwrap(), valid, "{digit}_{j}_deg gaps");
                }
                assert_eq!(valid.iter().filter(|v| **v).count(), t.valid_frames[&digit]);
                for f in 0..mt.len() {
                    if !valid[f] {
                        continue;
                    }
                    let te = mt[f] + offset;
                    let Some(truth): Option<Vec<f64>> = joints
                        .iter()
                        .map(|j| exocal::series::interp(&ang["time_s"], &ang[&format!("{digit}_{j}_deg")], te))
                        .collect()
                    else {
                        continue;
                    };
                    let mut th = [0.0; 3];
                    for (k, j) in joints.iter().enumerate() {
                        let est = m.f64(&format!("{digit}_{j}_deg"), &mp).unwrap()[f];
                        add(format!("{digit}_{j}_deg"), (est - truth[k]).abs());
                        th[k] = truth[k].to_radians();
                    }
                    let tip = model.fingertip(&th, &seg);
                    let (x, y) = (
                        m.f64(&format!("{digit}_tip_x_mm"), &mp).unwrap()[f],
                        m.f64(&format!("{digit}_tip_y_mm"), &mp).unwrap()[f],
                    );
                    add(format!("{digit}_tip_mm"), ((x - tip.x).powi(2) + (y - tip.y).powi(2)).sqrt());
                }
            }
        }
        let mut line = format!("{s}:");
        for (k, (sum, n)) in &abs_err {
            let mae = sum / *n as f64;
            line += &format!(" {k} {mae:.3}");
            let tol = if k.ends_with("_tip_mm") { 1.5 } else { 1.0 };
            assert!(mae < tol, "{s} {k}: MAE {mae} (tolerance {tol})");
        }
        eprintln!("{line}");
        // Segment lengths from the static trial against the truth.
        let tj = truth_json(&data, &s, "flat");
        for digit in [Digit::Index, Digit::Thumb] {
            for k in 0..3 {
                let want = tj["digits"][digit.as_str()]["segments_mm"][k].as_f64().unwrap();
                let got = summary.segments_mm[&digit][k];
                assert!((got - want).abs() < 0.5, "{s} {digit} L{}: {got} vs {want}", k + 1);
            }
        }
    }
    eprintln!(
        "max |offset - truth|: TTL {:.3} ms, xcorr {:.3} ms; xcorr within 5 ms: {n_xcorr_5ms}/{n_xcorr}",
        max_ttl * 1e3,
        max_xcorr * 1e3
    );
    // S4: the φ2 trial, 18 task repetitions and the pinch.
    assert_eq!(n_xcorr, 20);
    assert_eq!(n_xcorr_5ms, n_xcorr, "xcorr within 5 ms: {n_xcorr_5ms}/{n_xcorr}");

    // The loader: calibration phases decimated to 100 Hz, tracking trials on valid frames.
    let sd = exocal::study::load::load_subject(&build, "S1", &dev, 100.0).unwrap();
    assert_eq!(sd.id, "S1");
    for d in Digit::ALL {
        let c = &sd.calibration[&d];
        let dt = c.flat.time_s[1] - c.flat.time_s[0];
        assert!((dt - 0.01).abs() < 1e-9, "{d}: decimated step {dt}");
        assert!(c.mcp.time_s.len() > 700, "{d}: {} mcp samples", c.mcp.time_s.len());
    }
    assert_eq!(sd.tracking.len(), 18);
    assert_eq!(sd.trials_for(Digit::Thumb).count(), 6);
    // The pinch is carried beside the tracking trials, never among them: every exo digit,
    // the mocap of the digits with markers, on the frames where both are valid.
    assert!(sd.tracking.iter().all(|t| t.name != "pinch"));
    assert_eq!(sd.pinch.len(), 1);
    let p = &sd.pinch[0];
    assert_eq!(p.sensors.keys().copied().collect::<Vec<_>>(), Digit::ALL);
    assert_eq!(p.mocap_theta.keys().copied().collect::<Vec<_>>(), [Digit::Index, Digit::Thumb]);
    assert!(p.time_s.len() > 300, "{} pinch frames", p.time_s.len());
    assert!(p.sensors.values().all(|v| v.len() == p.time_s.len()));
    assert!(p.mocap_theta.values().all(|v| v.len() == p.time_s.len()));
    // Interpolated sensors agree with the exo table at exo time = mocap time + offset.
    let tr = &sd.tracking[0];
    let off = sd.sync.iter().find(|r| r.trial == tr.name).unwrap().offset_s;
    let ep = artifacts::exo_path(&artifacts::subject_dir(&build, "S1"), &tr.name);
    let exo = Table::read(&ep).unwrap();
    let digit = tr.task.digit();
    let alpha = exo.radians(&format!("{digit}_alpha2"), &ep).unwrap();
    let et = exo.f64("time_s", &ep).unwrap();
    let mid = tr.time_s.len() / 2;
    let want = exocal::series::interp(et, &alpha, tr.time_s[mid] + off).unwrap();
    assert!((tr.sensors[mid].alpha2 - want).abs() < 1e-12);
    assert!(tr.time_s.len() > 200 && tr.time_s.len() == tr.mocap_theta.len() && tr.mocap_tip.len() == tr.time_s.len());
    assert!(tr.time_s.iter().all(|&t| t + off >= et[0] && t + off <= *et.last().unwrap()));
    assert_eq!(sd.segments_mm.len(), 3);
}

fn exocal_bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_exocal"))
}

/// Run the binary; (status, stderr).
fn run(args: &[&str]) -> (i32, String) {
    let out = exocal_bin().args(args).output().unwrap();
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Edit a subject's C3D file in place.
fn edit_c3d(path: &Path, f: impl FnOnce(&mut C3d)) {
    let mut c = C3d::read(path).unwrap();
    f(&mut c);
    c.write(path).unwrap();
}

/// Replace one cell of an exo CSV (data row `row`, 1-based; column by name).
fn edit_exo(path: &Path, row: usize, col: &str, value: &str) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let k = lines[0].split(',').position(|c| c == col).unwrap();
    let mut cells: Vec<String> = lines[row].split(',').map(str::to_string).collect();
    cells[k] = value.to_string();
    lines[row] = cells.join(",");
    std::fs::write(path, lines.join("\n") + "\n").unwrap();
}

#[test]
fn bad_input_names_file_and_place_and_leaves_no_artifact() {
    let tmp = tempfile::tempdir().unwrap();
    let clean = simulate(tmp.path(), &["S1", "S2"]);
    let dev = device_path();
    let dev = dev.to_str().unwrap();
    type Breaker = Box<dyn Fn(&Path)>;
    let cases: Vec<(&str, Breaker, Vec<&str>)> = vec![
        (
            "missing exo",
            Box::new(|d: &Path| std::fs::remove_file(d.join("S1/exo/index_mcp_r2.csv")).unwrap()),
            vec!["index_mcp_r2.csv", "exo recording not found"],
        ),
        (
            "missing marker",
            Box::new(|d: &Path| edit_c3d(&d.join("S1/mocap/thumb_flex_r1.c3d"), |c| c.labels[3] = "XYZ".into())),
            vec!["thumb_flex_r1.c3d", "POINT:LABELS", "required marker"],
        ),
        (
            "marker mostly missing",
            Box::new(|d: &Path| {
                edit_c3d(&d.join("S1/mocap/index_mcp_pip_r3.c3d"), |c| {
                    let m = c.marker_index("IDX_PIP").unwrap();
                    let n = c.labels.len();
                    for f in 0..(c.frames * 6 / 10) {
                        c.points[f * n + m] = None;
                    }
                })
            }),
            vec!["index_mcp_pip_r3.c3d", "IDX_PIP", "at least half"],
        ),
        (
            "time backwards",
            Box::new(|d: &Path| edit_exo(&d.join("S1/exo/flat.csv"), 11, "time_s", "0.001")),
            vec!["flat.csv", "line 12", "time_s", "increase"],
        ),
        (
            "NaN sensor",
            Box::new(|d: &Path| edit_exo(&d.join("S1/exo/mcp_flexion.csv"), 20, "thumb_beta2", "NaN")),
            vec!["mcp_flexion.csv", "line 21", "thumb_beta2", "finite"],
        ),
        (
            "out of range",
            Box::new(|d: &Path| edit_exo(&d.join("S1/exo/index_mcp_r1.csv"), 30, "index_delta1", "250")),
            vec!["index_mcp_r1.csv", "data row 30", "index_delta1", "mechanical range"],
        ),
    ];
    for (what, breaker, needles) in cases {
        let case = tmp.path().join(what.replace(' ', "_"));
        let data = case.join("data");
        crate::common::copy_dir(&clean, &data);
        breaker(&data);
        let build = case.join("build");
        let b = build.to_str().unwrap();
        let d = data.to_str().unwrap();
        let (code, err) = run(&["ingest", "--dataset", d, "--out", b, "--device", dev]);
        assert_eq!(code, 2, "{what}: {err}");
        for n in &needles {
            assert!(err.contains(n), "{what}: '{n}' not in: {err}");
        }
        assert!(
            !build.join("S1").exists() && !build.join("S2").exists(),
            "{what}: artifacts written without --keep-going"
        );
        assert!(std::fs::read_dir(&build).unwrap().next().is_none(), "{what}: leftovers in BUILD");
        let (code, err) = run(&["ingest", "--dataset", d, "--out", b, "--device", dev, "--keep-going"]);
        assert_eq!(code, 2, "{what} --keep-going: {err}");
        assert!(err.contains("subject S1") && err.contains(needles[0]), "{what}: {err}");
        assert!(!build.join("S1").exists(), "{what}: failed subject has artifacts");
        assert!(
            build.join("S2/summary.json").is_file() && build.join("S2/mocap/flat.parquet").is_file(),
            "{what}: S2 not ingested"
        );
        assert_eq!(artifacts::list_subjects(&build), vec!["S2".to_string()]);
    }
}

/// A lab's own recordings: renamed markers through `marker_map`, one C3D in metres, only
/// a flat and one task trial, hand-written subject.json. Built from the twin's S3 files.
#[test]
fn lab_layout_with_renamed_markers_and_metres() {
    let tmp = tempfile::tempdir().unwrap();
    let twin = simulate(tmp.path(), &["S3"]);
    let lab = tmp.path().join("lab");
    let sdir = lab.join("P01");
    std::fs::create_dir_all(sdir.join("rec")).unwrap();
    let rename = |l: &str| format!("P01:{}", l.to_lowercase());
    for (trial, metres) in [("flat", false), ("index_mcp_pip_r2", true)] {
        std::fs::copy(twin.join(format!("S3/exo/{trial}.csv")), sdir.join(format!("rec/{trial}_exo.csv"))).unwrap();
        let mut c = C3d::read(&twin.join(format!("S3/mocap/{trial}.c3d"))).unwrap();
        c.labels = c.labels.iter().map(|l| rename(l)).collect();
        let out = sdir.join(format!("rec/{trial}.c3d"));
        if metres {
            // Written in metres: the writer converts the in-memory millimetres.
            c.units = "m".into();
        }
        c.write(&out).unwrap();
        if metres {
            let back = C3d::read(&out).unwrap();
            assert_eq!(back.units, "m", "the C3D writer must keep POINT:UNITS");
        }
    }
    let markers = [
        "HAND_O", "HAND_X", "HAND_Y", "IDX_MCP", "IDX_PIP", "IDX_DIP", "IDX_TIP", "THB_CMC", "THB_MCP", "THB_IP",
        "THB_TIP",
    ];
    let map: serde_json::Map<String, serde_json::Value> =
        markers.iter().map(|m| (m.to_string(), serde_json::Value::String(rename(m)))).collect();
    let sj = serde_json::json!({
        "subject": "P01", "hand_length_cm": 18.0, "hand_width_cm": 9.5,
        "marker_map": map,
        "hand_markers_mm": {"HAND_O": [-60.0, 12.0, -10.0], "HAND_X": [-20.0, 14.0, -10.0], "HAND_Y": [-50.0, 12.0, 20.0]},
        "digit_planes": {"thumb": {"tilt_about_x_deg": 40.0}},
        "skin_offset_mm": 3.0,
        "trials": [
            {"name": "static", "role": "flat", "exo": "rec/flat_exo.csv", "mocap": "rec/flat.c3d"},
            {"name": "pinch2", "role": "task", "task": "index_mcp_pip", "repetition": 2, "exo": "rec/index_mcp_pip_r2_exo.csv", "mocap": "rec/index_mcp_pip_r2.c3d"}
        ]
    });
    std::fs::write(sdir.join("subject.json"), serde_json::to_string_pretty(&sj).unwrap()).unwrap();
    let build = tmp.path().join("build");
    let rep = exocal::stages::ingest::run(&lab, &build, Some(&device_path()), false, &Default::default()).unwrap();
    assert_eq!(rep.ingested, vec!["P01".to_string()]);
    let bdir = build.join("P01");
    let summary: IngestSummary = exocal::files::load_json(&artifacts::summary_path(&bdir)).unwrap();
    assert_eq!(summary.trials[1].mocap_units.trim(), "m");
    // The lab's ingest equals the twin's ingest of the same recordings (mm vs m, names).
    let tb = tmp.path().join("twin_build");
    exocal::stages::ingest::run(&twin, &tb, Some(&device_path()), false, &Default::default()).unwrap();
    let a = Table::read(&artifacts::mocap_path(&bdir, "pinch2")).unwrap();
    let b = Table::read(&artifacts::mocap_path(&tb.join("S3"), "index_mcp_pip_r2")).unwrap();
    let (pa, pb) = (bdir.join("a"), bdir.join("b"));
    for col in ["index_mcp_deg", "index_pip_deg", "index_tip_x_mm", "thumb_ip_deg"] {
        let (x, y) = (a.f64(col, &pa).unwrap(), b.f64(col, &pb).unwrap());
        assert_eq!(a.present(col, &pa).unwrap(), b.present(col, &pb).unwrap(), "{col}: gaps differ");
        let max = x.iter().zip(y).filter(|(p, _)| !p.is_nan()).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max);
        let tol = if col.ends_with("_mm") { 1e-3 } else { 6e-3 };
        assert!(max < tol, "{col}: max difference {max}");
    }
    // The static trial named "static" gives the segments.
    assert_eq!(summary.segments_source[&Digit::Index], "static:static");
    let tw: IngestSummary = exocal::files::load_json(&artifacts::summary_path(&tb.join("S3"))).unwrap();
    for k in 0..3 {
        assert!((summary.segments_mm[&Digit::Index][k] - tw.segments_mm[&Digit::Index][k]).abs() < 1e-3);
    }
    // Sync + load work on the lab layout.
    exocal::stages::sync::run(&build, None, &Default::default()).unwrap();
    let sd = exocal::study::load::load_subject(&build, "P01", &device(), 100.0).unwrap();
    assert_eq!(sd.tracking.len(), 1);
    assert_eq!(sd.tracking[0].repetition, 2);
    assert!(
        sd.calibration[&Digit::Index].mcp.time_s.is_empty() && !sd.calibration[&Digit::Index].flat.time_s.is_empty()
    );
}
