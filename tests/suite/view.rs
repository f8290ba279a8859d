//! `exocal view` against `exocal track`: the data a replay page embeds is track's output
//! for the same links, read back from the page (docs/formats.md §7, "exocal view").

use exocal::device::Device;
use exocal::formats::links::LinksFile;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn exocal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_exocal")).args(args).output().expect("run exocal")
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), String::from_utf8_lossy(&o.stderr));
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect())
}

#[test]
fn the_page_embeds_track_output_for_each_method_to_1e_6() {
    let dir = tempfile::tempdir().unwrap();
    let device = root().join("pipelines/devices/maestro-twin.toml");
    let dev = Device::load(&device).unwrap();
    // "Calibrated" links 2 mm off the nominal v1 (the recording is built with them).
    let mut links = LinksFile::nominal(&dev, None);
    for dl in links.digits.values_mut() {
        dl.links_mm[0] += 2.0;
        dl.links_mm[1] -= 1.0;
    }
    let links_path = dir.path().join("links.json");
    links.save(&links_path).unwrap();
    let rec = dir.path().join("trial.csv");
    crate::common::build_recording(&dev, &links, 1500, &rec);
    let html = dir.path().join("view.html");
    ok(&exocal(&[
        "view",
        "--device",
        p(&device),
        "--links",
        p(&links_path),
        "--exo",
        p(&rec),
        "--compare",
        "nominal",
        "-o",
        p(&html),
    ]));
    // The nominal method is track with the nominal links and the calibrated segments.
    let mut nominal = LinksFile::nominal(&dev, None);
    for (d, dl) in &mut nominal.digits {
        dl.segments_mm = links.digits[d].segments_mm;
    }
    let nominal_path = dir.path().join("nominal.json");
    nominal.save(&nominal_path).unwrap();
    let data = exocal::view::read_data(&std::fs::read_to_string(&html).unwrap()).unwrap();
    // 1500 rows at 500 Hz shown at 60 Hz: every 8th row.
    assert_eq!(data.rows, (0..1500).step_by(8).collect::<Vec<_>>());
    assert_eq!(data.methods.iter().map(|m| m.key.as_str()).collect::<Vec<_>>(), ["calibrated", "nominal"]);
    for (method, l) in data.methods.iter().zip([&links_path, &nominal_path]) {
        let out = dir.path().join(format!("{}.csv", method.key));
        ok(&exocal(&["track", "--device", p(&device), "--links", p(l), "--input", p(&rec), "--out", p(&out)]));
        let (header, rows) = read_csv(&out);
        assert_eq!(method.columns, header);
        for (k, &row) in data.rows.iter().enumerate() {
            assert_eq!(data.time_s[k], rows[row][0]);
            for (c, (a, b)) in method.rows[k].iter().zip(&rows[row]).enumerate() {
                assert!((a - b).abs() <= 1e-6, "{} row {row} column {}: page {a}, track {b}", method.key, header[c]);
            }
        }
    }
    // The two methods differ: the nominal hand is not the calibrated one.
    let tip = data.methods[0].columns.iter().position(|c| c == "index_tip_x_mm").unwrap();
    let gap = data.methods[0].rows.iter().zip(&data.methods[1].rows).map(|(a, b)| (a[tip] - b[tip]).abs());
    assert!(gap.fold(0.0, f64::max) > 0.5);
}
