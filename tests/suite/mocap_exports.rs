//! The motion-capture text exports (QTM TSV, OpenSim TRC, Vicon Nexus CSV) read on real
//! files written outside exocal (`tests/data/{qtm-tsv,trc,nexus-csv}/`, provenance beside
//! them), values checked against the files' own text; and each writer read back by its
//! reader to the same numbers.

use exocal::formats::c3d::C3d;
use exocal::formats::mocap_recording::{MocapFormat, MocapRecording};
use std::path::{Path, PathBuf};

fn data(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data").join(p)
}

fn read(p: &str) -> MocapRecording {
    MocapRecording::read(&data(p)).unwrap_or_else(|e| panic!("{p}: {e}"))
}

fn at(r: &MocapRecording, frame: usize, label: &str) -> Option<[f64; 3]> {
    let m = r.marker_index(label).unwrap_or_else(|| panic!("no marker {label}"));
    r.point(frame, m)
}

fn close(a: Option<[f64; 3]>, b: [f64; 3]) {
    let a = a.expect("a point, not a gap");
    for k in 0..3 {
        assert!((a[k] - b[k]).abs() <= 1e-9 * b[k].abs().max(1.0), "{a:?} vs {b:?}");
    }
}

#[test]
fn qtm_tsv_without_file_version_reads_markers_rate_and_rows() {
    let r = read("qtm-tsv/imusim_stand_3D.tsv");
    assert_eq!(r.format, MocapFormat::QtmTsv);
    assert_eq!((r.labels.len(), r.frames, r.rate_hz, r.units.as_str()), (14, 513, 256.0, "mm"));
    assert_eq!(r.labels[2], "Knee Hinge");
    assert_eq!(r.labels[13], "Lower Leg IMU - 3");
    // Line 11, the first row: Hip, then Thigh; line 12: Hip again.
    close(at(&r, 0, "Hip"), [-804.935, 123.585, -978.146]);
    close(at(&r, 0, "Thigh"), [-711.506, 179.124, -797.948]);
    close(at(&r, 1, "Hip"), [-804.937, 123.658, -978.293]);
    // The last line (523) begins -808.676, 126.929, -978.674.
    close(at(&r, 512, "Hip"), [-808.676, 126.929, -978.674]);
    assert!(r.gaps_per_marker().iter().all(|g| *g == 0));
    assert!(r.analog.is_empty() && r.sidecars.is_empty());
}

#[test]
fn trc_in_metres_with_blank_and_nan_gaps() {
    let r = read("trc/opensim_exampleFormat.trc");
    assert_eq!(
        (r.labels.clone(), r.frames, r.rate_hz, r.units.as_str()),
        (vec!["marker1".into(), "marker2".into(), "marker3".into()], 5, 100.0, "m")
    );
    // Line 6: marker1 blank (a gap); line 7: marker1 = (-0.273, 0.0745, -1.57) m.
    assert_eq!(at(&r, 0, "marker1"), None);
    close(at(&r, 1, "marker1"), [-273.0, 74.5, -1570.0]);
    // Line 8: marker2 is `Nan nan NAN`.
    assert_eq!(at(&r, 2, "marker2"), None);
    close(at(&r, 2, "marker3"), [-51.7, 305.0, -1700.0]);
    assert_eq!(r.gaps_per_marker(), vec![1, 1, 0]);
}

#[test]
fn trc_with_blank_markers_a_blank_line_and_a_trailing_space() {
    let r = read("trc/opensim_dataWithBlanksForMissingMarkers.trc");
    assert_eq!((r.labels.len(), r.frames, r.rate_hz), (40, 464, 250.0));
    assert_eq!((r.labels[0].as_str(), r.labels[39].as_str()), ("LTH3", "RKJC"));
    // Frames 1–57 hold no marker; line 64 (frame 58) has LTH3 only.
    assert!((0..57).all(|f| (0..40).all(|m| r.point(f, m).is_none())));
    close(at(&r, 57, "LTH3"), [4302.32861, 491.92059, 671.67871]);
    assert_eq!(at(&r, 57, "T10"), None);
    // Line 106 (frame 100): T10 appears.
    close(at(&r, 99, "T10"), [4094.10596, 607.20599, 1277.88489]);
}

#[test]
fn trc_with_padded_header_counts() {
    let r = read("trc/opensim_gait10dof18musc_walk.trc");
    assert_eq!((r.labels.len(), r.frames, r.rate_hz), (41, 10, 60.0));
    close(at(&r, 0, "R.ASIS"), [617.24762, 1055.27502, 170.78198]);
    close(at(&r, 0, "L.ASIS"), [639.60638, 1044.25842, -88.90979]);
    close(at(&r, 1, "R.ASIS"), [617.99811, 1053.21753, 168.51317]);
}

#[test]
fn nexus_trajectories_with_subject_labels_and_gaps() {
    let r = read("nexus-csv/pyomeca_markers.csv");
    assert_eq!(r.format, MocapFormat::NexusCsv);
    assert_eq!((r.labels.len(), r.frames, r.rate_hz, r.units.as_str()), (51, 150, 100.0, "mm"));
    assert_eq!(r.labels[0], "boite:gauche_ext");
    // Line 6 (frame 1) and line 7 (frame 2), first marker.
    close(at(&r, 0, "boite:gauche_ext"), [44.1628, -276.862, 675.697]);
    close(at(&r, 1, "boite:gauche_ext"), [44.1667, -276.862, 675.699]);
    // The marker is found without its subject too.
    assert_eq!(r.marker_index("gauche_ext"), r.marker_index("boite:gauche_ext"));
    // Line 124 (frame 119): Daphnee:LASTC is three empty cells.
    assert_eq!(at(&r, 118, "LASTC"), None);
    assert!(at(&r, 117, "LASTC").is_some());
    assert!(r.analog.is_empty());
}

#[test]
fn nexus_devices_section_reads_channels_at_their_rate() {
    let r = read("nexus-csv/pyomeca_analogs.csv");
    assert_eq!(r.analog_labels.len(), 38);
    assert_eq!((r.analog_labels[0].as_str(), r.analog_labels[6].as_str()), ("1", "EMG1"));
    assert_eq!(r.analog_rate_hz, 2000.0);
    assert_eq!(r.analog[0].len(), 200);
    // Line 6 and line 7 (frame 1, sub-frames 0 and 1); line 205 (frame 10, sub-frame 19).
    assert_eq!(r.analog[0][0], -0.0220516);
    assert_eq!(r.analog[6][0], -2.61e-5);
    assert_eq!(r.analog[0][1], -0.0199153);
    assert_eq!(r.analog[0][199], -0.0208309);
    // No Trajectories section: no markers, 10 frames at 2000 Hz / 20 sub-frames.
    assert_eq!((r.labels.len(), r.frames, r.rate_hz), (0, 10, 100.0));
}

/// A recording with a gap, negative and tiny values, an analog channel, as a C3D holds it.
fn sample() -> MocapRecording {
    let frames = 6;
    let labels: Vec<String> = ["HAND_O", "IDX_TIP", "S1:THB_MCP"].iter().map(|s| s.to_string()).collect();
    let mut points = Vec::new();
    for f in 0..frames {
        for m in 0..labels.len() {
            let v = |k: usize| ((f * 31 + m * 7 + k) as f64 * 0.7391).sin() * 150.0 + 1e-4 * k as f64;
            points.push(if (f, m) == (2, 1) { None } else { Some([v(0), v(1), -v(2)]) });
        }
    }
    let c = C3d {
        labels,
        point_rate_hz: 120.0,
        first_frame: 1,
        frames,
        points,
        units: "mm".into(),
        units_assumed: false,
        analog_labels: vec!["SYNC".into()],
        analog_rate_hz: 1200.0,
        analog: vec![(0..frames * 10).map(|k| if k > 23 { 3.3 } else { 0.01 * k as f64 }).collect()],
        processor: exocal::formats::c3d::Processor::Intel,
        manufacturer: None,
    };
    // Through the C3D bytes: the values the twin's native files give (f32 coordinates).
    MocapRecording::from_c3d(C3d::from_bytes(&c.to_bytes(), "memory").unwrap())
}

#[test]
fn every_writer_reads_back_to_the_same_numbers() {
    let r = sample();
    let dir = tempfile::tempdir().unwrap();
    for format in [MocapFormat::QtmTsv, MocapFormat::Trc, MocapFormat::NexusCsv, MocapFormat::C3d] {
        let path = dir.path().join(format!("t.{}", format.extension()));
        r.write(&path, format).unwrap();
        let back = MocapRecording::read(&path).unwrap();
        assert_eq!(back.format, format);
        assert_eq!((back.frames, back.rate_hz), (r.frames, r.rate_hz), "{format:?}");
        assert_eq!(back.labels, r.labels, "{format:?}");
        assert_eq!(back.points, r.points, "{format:?}: coordinates must read back bit for bit");
        if format == MocapFormat::Trc {
            assert!(back.analog.is_empty(), "a TRC file has no analog channels");
        } else {
            assert_eq!((back.analog_labels.clone(), back.analog_rate_hz), (r.analog_labels.clone(), r.analog_rate_hz));
            assert_eq!(back.analog, r.analog, "{format:?}");
        }
    }
    assert!(dir.path().join("t_a.tsv").is_file(), "the QTM export's analog file beside it");
}

#[test]
fn a_trc_in_metres_reads_back_in_millimetres() {
    let mut r = sample();
    r.units = "m".into();
    let text = r.to_trc_string("m.trc").unwrap();
    assert!(text.lines().nth(2).unwrap().split('\t').nth(4) == Some("m"));
    let back = MocapRecording::from_trc_str(&text, "m.trc").unwrap();
    for (a, b) in back.points.iter().zip(&r.points) {
        match (a, b) {
            (Some(a), Some(b)) => (0..3).for_each(|k| assert!((a[k] - b[k]).abs() <= 1e-12 * b[k].abs().max(1.0))),
            (None, None) => {}
            other => panic!("gap mismatch {other:?}"),
        }
    }
}

#[test]
fn the_same_recording_gives_the_same_bytes() {
    let r = sample();
    let dir = tempfile::tempdir().unwrap();
    for format in [MocapFormat::QtmTsv, MocapFormat::Trc, MocapFormat::NexusCsv] {
        let (a, b) = (
            dir.path().join(format!("a.{}", format.extension())),
            dir.path().join(format!("b/a.{}", format.extension())),
        );
        std::fs::create_dir_all(b.parent().unwrap()).unwrap();
        r.write(&a, format).unwrap();
        r.write(&b, format).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap(), "{format:?}");
    }
}

#[test]
fn an_unknown_extension_is_named() {
    let e = MocapRecording::read(Path::new("trial.xyz")).unwrap_err().to_string();
    assert!(e.contains("trial.xyz") && e.contains("'xyz'") && e.contains(".trc"), "{e}");
}
