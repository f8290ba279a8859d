use super::*;
use exocal_core::model::Digit;
use std::path::PathBuf;

fn device() -> Device {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap()
}

/// A recording at `rate_hz` of every digit along a flex–extend path, built with the
/// inverse model and the nominal links, as exo CSV columns; and its poses \[rad\].
/// Exo CSV columns and the poses they were built from.
type Recording = (Vec<(String, Vec<f64>)>, BTreeMap<Digit, Vec<[f64; 3]>>);

fn recording(dev: &Device, rate_hz: f64, n: usize) -> Recording {
    let mut cols = vec![("time_s".to_string(), (0..n).map(|i| i as f64 / rate_hz).collect::<Vec<f64>>())];
    let mut poses = BTreeMap::new();
    for (digit, m) in &dev.digits {
        let mut readings: Vec<Vec<f64>> = vec![Vec::new(); m.sensors.len()];
        let mut th = Vec::new();
        for i in 0..n {
            let u = i as f64 / (n - 1) as f64;
            let theta: Vec<f64> = m
                .rom
                .iter()
                .map(|&(lo, hi)| lo + (hi - lo) * (0.3 + 0.4 * (0.5 - 0.5 * (std::f64::consts::TAU * u).cos())))
                .collect();
            let s = m.inverse(&m.nominal_links, m.nominal_segments[1], &theta).unwrap();
            for (k, v) in s.to_vec(m.kind).iter().enumerate() {
                readings[k].push(v.to_degrees());
            }
            let mut t3 = [0.0; 3];
            t3[..theta.len()].copy_from_slice(&theta);
            th.push(t3);
        }
        for (s, v) in m.sensors.iter().zip(readings) {
            cols.push((format!("{digit}_{s}"), v));
        }
        poses.insert(*digit, th);
    }
    (cols, poses)
}

#[test]
fn rows_are_decimated_to_the_display_rate() {
    let t: Vec<f64> = (0..1001).map(|i| i as f64 / 500.0).collect();
    let rows = shown_rows(&t, 60.0);
    assert_eq!(rows[1], 8, "500 Hz shown at 60 Hz: every 8th row (62.5 Hz)");
    assert_eq!(rows.len(), 126);
    assert_eq!(shown_rows(&t, 1000.0)[1], 1, "never more frames than rows");
    assert_eq!(shown_rows(&t[..1], 60.0), vec![0]);
}

#[test]
fn the_replay_places_each_digit_at_its_pose_in_the_hand_frame() {
    let dev = device();
    let (cols, poses) = recording(&dev, 500.0, 400);
    let csv = csv_from_columns(&cols);
    let links = LinksFile::nominal(&dev, None);
    let report = ReportSettings::default();
    let name = Path::new("synthetic.csv");
    let r = Replay {
        device: &dev,
        exo_csv: &csv,
        exo_name: name,
        methods: vec![MethodInput { method: Method::Calibrated, links: &links, links_name: name, adapt: None }],
        mocap: None,
        placement: &report,
        display_hz: 60.0,
    };
    let data = replay(&r).unwrap();
    assert_eq!(data.rows.len(), 50);
    let m = &data.methods[0];
    for (digit, model) in &dev.digits {
        let plane = report.digit_plane(*digit);
        let dl = &links.digits[digit];
        for (k, &row) in data.rows.iter().enumerate() {
            let truth = poses[digit][row];
            // The rows are track's: the joint angles the recording was built from.
            for (j, joint) in model.joints.iter().enumerate() {
                let c = m.columns.iter().position(|c| *c == format!("{digit}_{joint}_deg")).unwrap();
                assert!((m.rows[k][c] - truth[j].to_degrees()).abs() < 1e-6, "{digit} {joint} frame {k}");
            }
            // The skeleton is the pose's, in H.
            let want: Vec<f64> =
                model.skeleton(&truth, &dl.segments_mm).iter().flat_map(|v| plane.point_to_h(*v)).collect();
            for (a, b) in m.skeleton[digit.as_str()][k].iter().zip(&want) {
                assert!((a - b).abs() <= 0.006, "{digit} frame {k}: {a} vs {b}");
            }
            // The linkage's J2 is the link L1 = x2 from B along the skeleton's segment 1.
            let lk = &data.linkage.as_ref().unwrap().digits[digit.as_str()];
            let p = |i: usize| -> [f64; 3] { std::array::from_fn(|c| lk.points[k][3 * i + c].unwrap()) };
            let (b, j2) = (p(0), p(lk.names.iter().position(|n| n == "J2").unwrap()));
            let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
            let (u, w) = (std::array::from_fn(|c| j2[c] - b[c]), std::array::from_fn(|c| want[3 + c] - want[c]));
            let l1 = norm(u);
            assert!((l1 - dl.links_mm[2]).abs() < 0.02, "{digit}: |B J2| {l1} vs L1 {}", dl.links_mm[2]);
            let (nw, nu) = (norm(w), l1);
            for c in 0..3 {
                assert!((u[c] / nu - w[c] / nw).abs() < 1e-3, "{digit} frame {k}: J2 off segment 1");
            }
        }
    }
}

#[test]
fn the_page_holds_its_data_and_no_script_end_in_it() {
    let dev = device();
    let (cols, _) = recording(&dev, 100.0, 30);
    let csv = csv_from_columns(&cols);
    let links = LinksFile::nominal(&dev, None);
    let report = ReportSettings::default();
    let name = Path::new("x.csv");
    let mocap_cols: Vec<(String, Vec<f64>)> = vec![
        ("time_s".into(), (0..40).map(|i| i as f64 / 100.0 - 0.05).collect()),
        ("index_mcp_deg".into(), (0..40).map(|i| if i == 10 { f64::NAN } else { 20.0 }).collect()),
        ("index_pip_deg".into(), vec![30.0; 40]),
        ("index_tip_x_mm".into(), vec![80.0; 40]),
        ("index_tip_y_mm".into(), vec![-20.0; 40]),
    ];
    let seg = |_: Digit, m: &DigitModel| m.nominal_segments;
    let mocap = mocap_from_columns(Path::new("m"), &mocap_cols, 0.0, &dev, &seg).unwrap();
    assert_eq!(mocap.digits.keys().collect::<Vec<_>>(), vec![&Digit::Index]);
    let r = Replay {
        device: &dev,
        exo_csv: &csv,
        exo_name: name,
        methods: vec![
            MethodInput { method: Method::Calibrated, links: &links, links_name: name, adapt: None },
            MethodInput { method: Method::Nominal, links: &links, links_name: name, adapt: None },
        ],
        mocap: Some(&mocap),
        placement: &report,
        display_hz: 100.0,
    };
    let data = replay(&r).unwrap();
    let md = &data.mocap.as_ref().unwrap().digits["index"];
    // Frame k is at k/100 s; mocap frame 10 (a gap) is at 0.05 s, between frames 5 and 6.
    assert_eq!(md.joints_deg[5], None, "interpolating into a gap gives a gap");
    assert_eq!(md.joints_deg[0], Some(vec![20.0, 30.0]));
    assert_eq!(md.tip_mm[3], Some([80.0, -20.0]));
    let text = PageText { title: "a </script> title".into(), subtitle: "s & t".into(), notes: vec!["<b>".into()] };
    let mut labelled = data.clone();
    labelled.methods[1].label = "</script><script>alert(1)</script>".into();
    let html = page(&labelled, &text).unwrap();
    assert_eq!(html.matches("</script>").count(), 3, "the data, three.js and the view script each end once");
    assert!(html.contains("<title>a &lt;/script&gt; title</title>"));
    assert_eq!(read_data(&html).unwrap(), labelled);
    assert!(!html.contains("{{"), "every placeholder filled");
}

#[test]
fn a_mocap_table_without_a_joint_column_names_it() {
    let dev = device();
    let cols: Vec<(String, Vec<f64>)> = vec![
        ("time_s".into(), vec![0.0, 0.1]),
        ("thumb_tip_x_mm".into(), vec![1.0, 1.0]),
        ("thumb_tip_y_mm".into(), vec![1.0, 1.0]),
    ];
    let seg = |_: Digit, m: &DigitModel| m.nominal_segments;
    let e = mocap_from_columns(Path::new("m.parquet"), &cols, 0.0, &dev, &seg).unwrap_err().to_string();
    assert_eq!(e, "m.parquet: missing column 'thumb_cmc_deg'");
    let back = vec![("time_s".into(), vec![0.0, 0.0])];
    let e = mocap_from_columns(Path::new("m.parquet"), &back, 0.0, &dev, &seg).unwrap_err().to_string();
    assert!(e.contains("row 2, column 'time_s'"), "{e}");
}
