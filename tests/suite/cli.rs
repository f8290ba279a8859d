//! Integration tests that run the `exocal` binary (a temp dir plus a command
//! runner that checks exit codes and output).

// Clippy: the case tables are tuples of a mutation and the expected message.
#![allow(clippy::type_complexity)]

use exocal::device::Device;
use exocal::formats::links::LinksFile;
use exocal::model::Digit;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn device_path() -> PathBuf {
    root().join("pipelines/devices/maestro-twin.toml")
}

fn exocal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).output().expect("run exocal")
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// `exocal track` with the twin device, file in and file out.
fn track(links: &Path, input: &Path, output: &Path) -> std::process::Output {
    exocal(&["track", "--device", p(&device_path()), "--links", p(links), "--input", p(input), "--out", p(output)])
}

/// A links file with only the index's nominal links, in `dir`.
fn index_only_links(dir: &Path, dev: &Device) -> PathBuf {
    let path = dir.join("links.json");
    let mut links = LinksFile::nominal(dev, None);
    links.digits.retain(|k, _| *k == Digit::Index);
    links.save(&path).unwrap();
    path
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(str::to_string).collect();
    let rows = lines.map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect();
    (header, rows)
}

#[test]
fn track_returns_the_poses_the_recording_was_built_from() {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let mut links = LinksFile::nominal(&dev, Some(18.5));
    // Not the nominal links: track must use the file's links.
    links.digits.get_mut(&Digit::Index).unwrap().links_mm[0] += 2.0;
    links.digits.get_mut(&Digit::Thumb).unwrap().links_mm[5] -= 1.0;
    let links_path = dir.path().join("links.json");
    links.save(&links_path).unwrap();
    let rec = dir.path().join("rec.csv");
    let poses = crate::common::build_recording(&dev, &links, 400, &rec);
    let out = dir.path().join("out.csv");
    let o = track(&links_path, &rec, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (header, rows) = read_csv(&out);
    assert_eq!(rows.len(), 400);
    assert_eq!(header[0], "time_s");
    for (name, th) in &poses {
        let m = dev.digit_named(name).unwrap();
        let segs = links.digits[&m.digit].segments_mm;
        for (j, joint) in m.joints.iter().enumerate() {
            let col = header.iter().position(|h| *h == format!("{name}_{joint}_deg")).unwrap();
            for (r, row) in rows.iter().enumerate() {
                assert!(
                    (row[col] - th[r][j].to_degrees()).abs() < 1e-6,
                    "{name} {joint} row {r}: {} vs {}",
                    row[col],
                    th[r][j].to_degrees()
                );
            }
        }
        let cx = header.iter().position(|h| *h == format!("{name}_tip_x_mm")).unwrap();
        let closed = header.iter().position(|h| *h == format!("{name}_closed")).unwrap();
        let res = header.iter().position(|h| *h == format!("{name}_delta1_res_deg")).unwrap();
        for (r, row) in rows.iter().enumerate() {
            let tip = m.fingertip(&th[r], &segs);
            assert!((row[cx] - tip.x).abs() < 1e-6 && (row[cx + 1] - tip.y).abs() < 1e-6);
            assert_eq!(row[closed], 1.0);
            // Readings written to shortest round-trip degrees: residuals are rounding only.
            assert!(row[res].abs() < 1e-9 && row[res + 1].abs() < 1e-9);
        }
    }
}

#[test]
fn track_streams_a_row_out_per_row_in() {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let links_path = index_only_links(dir.path(), &dev);
    let rec = dir.path().join("rec.csv");
    crate::common::build_recording(&dev, &LinksFile::nominal(&dev, None), 5, &rec);
    let text = std::fs::read_to_string(&rec).unwrap();
    let mut lines = text.lines();
    let mut child = Command::new(env!("CARGO_BIN_EXE_exocal"))
        .args(["track", "--device", p(&device_path()), "--links", p(&links_path), "--input", "-", "--digits", "index"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = std::io::BufReader::new(child.stdout.take().unwrap());
    use std::io::BufRead;
    writeln!(stdin, "{}", lines.next().unwrap()).unwrap();
    for _ in 0..3 {
        writeln!(stdin, "{}", lines.next().unwrap()).unwrap();
        stdin.flush().unwrap();
    }
    // Header plus three rows must arrive while stdin is still open.
    let mut got = Vec::new();
    for _ in 0..4 {
        let mut l = String::new();
        stdout.read_line(&mut l).unwrap();
        got.push(l);
    }
    assert!(got[0].starts_with("time_s,index_mcp_deg,index_pip_deg,index_tip_x_mm"));
    assert!(!got[0].contains("thumb"), "only the digits named by --digits are tracked");
    assert_eq!(got[3].split(',').count(), 8);
    drop(stdin);
    let status = child.wait().unwrap();
    assert!(status.success());
}

/// Run track on a recording with a corrupted cell and check exit 2, the message, and no output.
fn expect_track_error(csv: &str, want: &[&str]) {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let links_path = index_only_links(dir.path(), &dev);
    let rec = dir.path().join("bad.csv");
    std::fs::write(&rec, csv).unwrap();
    let out = dir.path().join("out.csv");
    let o = track(&links_path, &rec, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("bad.csv"), "{err}");
    for w in want {
        assert!(err.contains(w), "expected '{w}' in: {err}");
    }
    assert!(!out.exists(), "nothing may be written on bad input");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2, "no temporary file left behind");
}

const HEADER: &str = "time_s,sync,index_alpha2,index_beta2,index_delta1,index_delta2";

#[test]
fn track_rejects_bad_recordings_naming_file_row_and_column() {
    let good = "0.000,0,-0.87,34.37,117.70,61.20\n0.002,0,-0.80,34.40,117.70,61.20\n";
    expect_track_error(
        "time_s,sync,index_alpha2,index_beta2,index_delta1\n0,0,1,2,3\n",
        &["missing column 'index_delta2'"],
    );
    expect_track_error(&format!("{HEADER},index_beta2\n0,0,1,2,3,4,5\n"), &["line 1", "column 7", "duplicated"]);
    expect_track_error(
        &format!("{HEADER}\n{good}0.004,0,abc,34.4,117.7,61.2\n"),
        &["line 4", "column 3 'index_alpha2'", "expected a number"],
    );
    expect_track_error(&format!("{HEADER}\n{good}0.004,0,NaN,34.4,117.7,61.2\n"), &["line 4", "finite"]);
    expect_track_error(&format!("{HEADER}\n{good}0.004,0,inf,34.4,117.7,61.2\n"), &["line 4", "finite"]);
    expect_track_error(&format!("{HEADER}\n{good}0.001,0,-0.8,34.4,117.7,61.2\n"), &["line 4", "time_s", "increase"]);
    expect_track_error(&format!("{HEADER}\n{good}0.004,0,-0.8,34.4\n"), &["line 4", "cells"]);
    expect_track_error("time_s,thumb_alpha2\n0,1\n", &["missing column"]);
    // The links file has index; the recording has only the thumb's columns: the recorded
    // digit the links lack is refused (policy), naming both sides.
    expect_track_error(
        "time_s,thumb_alpha2,thumb_beta2,thumb_gamma2,thumb_delta1,thumb_delta2p\n0,1,2,3,4,5\n",
        &["links.json", "digit 'thumb'", "links: index"],
    );
}

#[test]
fn track_rejects_bad_links_files() {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let rec = dir.path().join("rec.csv");
    crate::common::build_recording(&dev, &LinksFile::nominal(&dev, None), 5, &rec);
    let cases: Vec<(Box<dyn Fn(&mut LinksFile)>, &str)> = vec![
        (
            Box::new(|l| {
                l.digits.get_mut(&Digit::Index).unwrap().links_mm.pop();
            }),
            "links_mm must have 6 values",
        ),
        (
            Box::new(|l| l.digits.get_mut(&Digit::Thumb).unwrap().links_mm[2] = -4.0),
            "x2 (segment-1 length) must be a positive length",
        ),
        (
            Box::new(|l| l.digits.get_mut(&Digit::Index).unwrap().segments_mm[1] = -1.0),
            "segments_mm[1] must be a positive length",
        ),
    ];
    for (i, (edit, want)) in cases.iter().enumerate() {
        let mut links = LinksFile::nominal(&dev, None);
        edit(&mut links);
        let lp = dir.path().join(format!("links{i}.json"));
        links.save(&lp).unwrap();
        let out = dir.path().join("out.csv");
        let o = track(&lp, &rec, &out);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(&format!("links{i}.json")) && err.contains(want), "case {i}: {err}");
        assert!(!out.exists());
    }
    // A digit the links file cannot name: the file and the digit.
    let mut v: serde_json::Value =
        serde_json::from_slice(&LinksFile::nominal(&dev, None).to_json_bytes().unwrap()).unwrap();
    v["digits"]["pinky"] = v["digits"]["index"].clone();
    let lp = dir.path().join("pinky.json");
    std::fs::write(&lp, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let out = dir.path().join("out.csv");
    let o = track(&lp, &rec, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("pinky.json") && err.contains("unknown variant `pinky`"), "{err}");
    assert!(!out.exists());
}

#[test]
fn track_ignores_extra_columns_with_one_notice() {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let links_path = index_only_links(dir.path(), &dev);
    let rec = dir.path().join("rec.csv");
    std::fs::write(&rec, format!("{HEADER},index_abduction,motor_current_1\n0,0,-0.87,34.37,117.7,61.2,3.5,n/a\n0.002,1,-0.87,34.37,117.7,61.2,3.5,0.1\n")).unwrap();
    let out = dir.path().join("out.csv");
    let o = track(&links_path, &rec, &out);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert_eq!(err.matches("notice").count(), 1, "{err}");
    assert!(err.contains("index_abduction") && err.contains("motor_current_1"));
    let (_, rows) = read_csv(&out);
    assert_eq!(rows.len(), 2);
    assert!(rows[0][1].abs() < 0.05, "flat nominal readings give MCP ≈ 0°, got {}", rows[0][1]);
}

fn samples() -> PathBuf {
    root().join("tests/data/c3d")
}

#[test]
fn inspect_and_export_a_vendor_file_in_metres_come_out_in_millimetres() {
    let dir = tempfile::tempdir().unwrap();
    let file = samples().join("ist_motionmonitor_GaitWithEMG.c3d");
    let o = exocal(&["inspect", p(&file), "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["markers"], 24);
    assert_eq!(v["frames"], 134);
    assert_eq!(v["point_rate_hz"], 60.0);
    assert_eq!(v["analog_rate_hz"], 1080.0);
    assert_eq!(v["analog_channels"].as_array().unwrap().len(), 32);
    let out = dir.path().join("m.csv");
    let o = exocal(&["export", p(&file), "--out", p(&out)]);
    assert!(o.status.success());
    let c3d = exocal::formats::c3d::C3d::read(&file).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.len(), 1 + 3 * 24);
    assert!(header[1].ends_with("_x_mm"));
    // Row 10, the first marker with a value: the CSV holds the reader's millimetres,
    // and those are 1000 × the metres a person reads off the file (hip markers ~ 1 m up).
    let row: Vec<&str> = lines.nth(10).unwrap().split(',').collect();
    let m = (0..24).find(|&k| c3d.point(10, k).is_some()).unwrap();
    let want = c3d.point(10, m).unwrap();
    for (axis, w) in want.iter().enumerate() {
        let got: f64 = row[1 + 3 * m + axis].parse().unwrap();
        assert!((got - w).abs() < 1e-9);
    }
    assert!(want.iter().any(|c| c.abs() > 100.0), "millimetres, not metres: {want:?}");
}

#[test]
fn bad_c3d_files_exit_2_naming_the_file_and_section() {
    let dir = tempfile::tempdir().unwrap();
    let bytes = std::fs::read(samples().join("vicon370_pc_real.c3d")).unwrap();
    let truncated = dir.path().join("truncated.c3d");
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    let mut bad_pointer = bytes.clone();
    bad_pointer[0] = 200;
    let pointer = dir.path().join("pointer.c3d");
    std::fs::write(&pointer, &bad_pointer).unwrap();
    let not_c3d = dir.path().join("notes.c3d");
    std::fs::write(&not_c3d, b"this is not a motion capture file at all, just text").unwrap();
    for (file, want) in [(&truncated, "C3D data section"), (&pointer, "C3D"), (&not_c3d, "C3D header")] {
        let o = exocal(&["inspect", p(file)]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains(file.file_name().unwrap().to_str().unwrap()) && err.contains(want), "{err}");
        let out = dir.path().join("out.csv");
        let o = exocal(&["export", p(file), "--out", p(&out)]);
        assert_eq!(o.status.code(), Some(2));
        assert!(!out.exists());
    }
}

/// A file of more than one parallel chunk (1 MiB each): the same bytes with 1 or 2
/// threads and to stdout, and a bad row in the last chunk is reported by its line with
/// no output file left behind.
#[test]
fn track_of_a_multi_chunk_file_is_thread_count_independent() {
    let dir = tempfile::tempdir().unwrap();
    let dev = Device::load(&device_path()).unwrap();
    let links = LinksFile::nominal(&dev, None);
    let links_path = dir.path().join("links.json");
    links.save(&links_path).unwrap();
    let rec = dir.path().join("rec.csv");
    crate::common::build_recording(&dev, &links, 12_000, &rec);
    assert!(std::fs::metadata(&rec).unwrap().len() > 2 << 20, "at least three chunks");
    let d = device_path();
    let run = |threads: &str, out: &str| {
        let o =
            exocal(&["-j", threads, "track", "--device", p(&d), "--links", p(&links_path), "-i", p(&rec), "-o", out]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        o.stdout
    };
    let (one, two) = (dir.path().join("one.csv"), dir.path().join("two.csv"));
    run("1", p(&one));
    run("2", p(&two));
    let want = std::fs::read(&one).unwrap();
    assert_eq!(want.iter().filter(|&&b| b == b'\n').count(), 12_001);
    assert!(std::fs::read(&two).unwrap() == want, "1 vs 2 threads");
    assert!(run("2", "-") == want, "stdout");
    // A repeated time in the last chunk.
    let text = std::fs::read_to_string(&rec).unwrap();
    let last = text.lines().last().unwrap().to_string();
    std::fs::write(&rec, format!("{text}{last}\n")).unwrap();
    let out = dir.path().join("bad.csv");
    let o = exocal(&["-j", "2", "track", "--device", p(&d), "--links", p(&links_path), "-i", p(&rec), "-o", p(&out)]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("line 12002") && err.contains("increase"), "{err}");
    assert!(!out.exists(), "no output on error");
}

/// `exocal design-protocol` on one twin subject's two phase recordings (exo data only):
/// per digit the paper protocol's free direction is the documented one (docs/protocol.md
/// §3.1), the paper's two phases leave it worse determined than every candidate that
/// moves the digit, and the stderr ranking puts a candidate first.
#[test]
fn design_protocol_ranks_candidates_above_the_paper_protocol() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("recordings");
    let o = exocal(&["simulate", "--cohort", "datasets/maestro-twin/cohort.toml", "--out", p(&rec), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.path().join("design.json");
    let (flat, mcp) = (rec.join("S1/exo/flat.csv"), rec.join("S1/exo/mcp_flexion.csv"));
    let dev = device_path();
    let o = exocal(&[
        "design-protocol",
        "--device",
        p(&dev),
        "--flat",
        p(&flat),
        "--mcp",
        p(&mcp),
        "--hand-length-cm",
        "17",
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let digits = v["digits"].as_array().unwrap();
    let names: Vec<&str> = digits.iter().map(|d| d["digit"].as_str().unwrap()).collect();
    assert!(names.contains(&"index") && names.contains(&"thumb"), "{names:?}");
    for d in digits {
        let digit = d["digit"].as_str().unwrap();
        let free = d["free_direction"].as_str().unwrap();
        let expected = if digit == "thumb" { "x1 + " } else { "x2 − x3" };
        assert!(free.contains(expected), "{digit}: free direction {free}");
        let designs = d["designs"].as_array().unwrap();
        assert_eq!(designs[0]["phases"], "paper");
        let paper = designs[0]["free_direction_se_mm"].as_f64().unwrap();
        assert!(designs.len() >= 2, "{digit}: no candidate applies");
        // The single-digit candidates beat the paper's phases; the pinch (the twin device file
        // has its base frames) is there for index and thumb and never loses information, but
        // its standard error need not fall (docs/protocol.md §3.3).
        for c in designs[1..].iter().filter(|c| c["phases"] != "pinch") {
            let se = c["free_direction_se_mm"].as_f64().unwrap();
            assert!(se < paper, "{digit} {}: SE {se} mm not below the paper protocol's {paper} mm", c["phases"]);
        }
        if digit == "middle" {
            continue;
        }
        let pinch = designs.iter().find(|c| c["phases"] == "pinch").expect("the pinch's design");
        assert!(pinch["free_direction_se_mm"].as_f64().is_some_and(f64::is_finite), "{digit}: pinch SE");
        let sv = |c: &serde_json::Value| c["min_singular_value"].as_f64().unwrap();
        assert!(sv(pinch) >= sv(&designs[0]), "{digit}: pinch σ_min {} < paper {}", sv(pinch), sv(&designs[0]));
    }
    let ranking = String::from_utf8_lossy(&o.stderr);
    let first_index = ranking.lines().find(|l| l.starts_with("index #1:")).expect("ranking of the index");
    assert!(!first_index.contains("paper"), "{first_index}");
}
