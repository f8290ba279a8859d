//! Report tests on a small synthetic summary whose numbers come from simple formulas.

use super::*;
use crate::model::Digit;
use crate::settings::PinchPlane;
use crate::settings::ThumbL2;
use crate::study::metrics::{ByDigit, MaeByMethod, Method, Metric, Metrics};
use crate::study::summary::*;
use exocal_core::calibration::CorrelatedPair;
use exocal_core::protocol::{SyncMethod, SyncResult, Task};
use std::collections::BTreeMap;

fn root() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

/// Uncalibrated MAE of subject `i`, metric number `k`: `5 + k + 2i` (deg | mm).
fn uncal(i: usize, k: usize) -> f64 {
    5.0 + k as f64 + 2.0 * i as f64
}
/// Even: `uncal·(0.8 − 0.25i)` (subject 2 gets worse than uncalibrated: a red entry).
fn even(i: usize, k: usize) -> f64 {
    uncal(i, k) * (0.8 + 0.25 * i as f64 * if i == 2 { 1.0 } else { -0.5 })
}
fn optimal(i: usize, k: usize) -> f64 {
    uncal(i, k) * (0.5 + 0.05 * (i * k) as f64)
}
fn adaptive(i: usize, k: usize) -> f64 {
    optimal(i, k) * 0.8
}
fn loso(i: usize, k: usize) -> f64 {
    optimal(i, k) * 1.1
}

fn metrics(f: impl Fn(usize) -> f64) -> Metrics {
    let mut k = 0;
    Metrics::from_fn(|_| {
        k += 1;
        f(k - 1)
    })
}

fn skeleton(base: [f64; 2], angle_deg: f64, scale: f64) -> [[f64; 2]; 4] {
    let mut p = [base; 4];
    let mut a = 0.0f64;
    for s in 1..4 {
        a -= angle_deg.to_radians();
        p[s] = [p[s - 1][0] + scale * 40.0 / s as f64 * a.cos(), p[s - 1][1] + scale * 40.0 / s as f64 * a.sin()];
    }
    p
}

fn ident(links: &[&str], null: &[&str]) -> IdentifiabilitySummary {
    IdentifiabilitySummary {
        links: links.iter().map(|s| s.to_string()).collect(),
        singular_values: (0..links.len()).map(|j| 10f64.powi(-(j as i32))).collect(),
        condition_number: if null.is_empty() { Some(10f64.powi(links.len() as i32 - 1)) } else { None },
        standard_errors_mm: links.iter().enumerate().map(|(j, l)| (l.to_string(), 0.1 * (j + 1) as f64)).collect(),
        correlated_pairs: vec![CorrelatedPair { a: "x2".into(), b: "x3".into(), correlation: -0.99 }],
        near_null: null.iter().map(|s| s.to_string()).collect(),
    }
}

/// Scoring details of synthetic subject `i`: motion MAEs 10 % above the all-frames ones,
/// the measured baseline equal to `mae.uncalibrated`, the others 20 % / 50 % worse on the thumb.
pub(crate) fn synthetic_scoring(i: usize) -> crate::study::scoring::SubjectScoring {
    let up = |f: fn(usize, usize) -> f64, x: f64| metrics(move |k| x * f(i, k));
    // Metric numbers 0..3 are the thumb's (ReportTable II order).
    let thumb_worse = |x: f64| metrics(move |k| if k < 3 { x * uncal(i, k) } else { uncal(i, k) });
    crate::study::scoring::SubjectScoring {
        mae_motion: MaeByMethod {
            uncalibrated: up(uncal, 1.1),
            even: up(even, 1.1),
            optimal: up(optimal, 1.1),
            loso: up(loso, 1.1),
            adaptive: up(optimal, 1.1),
        },
        frames: ByDigit { thumb: 2000, index: 4000 },
        motion_frames: ByDigit { thumb: 1500, index: 3000 },
        frames_not_closed: [
            (Method::Uncalibrated, 100 * i),
            (Method::Even, 0),
            (Method::Optimal, i),
            (Method::Loso, 0),
        ]
        .into_iter()
        .map(|(k, n)| (k, ByDigit { thumb: n, index: n / 2 }))
        .collect(),
        uncalibrated_by_thumb_l2: BTreeMap::from([
            (ThumbL2::Measured, thumb_worse(1.0)),
            (ThumbL2::Anthropometric, thumb_worse(1.2)),
            (ThumbL2::Nominal, thumb_worse(1.5)),
        ]),
    }
}

pub(crate) fn synthetic_parts() -> StudyParts {
    let ids = ["S1", "S2", "S3"];
    let subjects = (0..3)
        .map(|i| SubjectParts {
            id: ids[i].into(),
            hand_length_cm: 17.0 + i as f64,
            hand_width_cm: 8.0 + 0.5 * i as f64,
            mae: MaeByMethod {
                uncalibrated: metrics(|k| uncal(i, k)),
                even: metrics(|k| even(i, k)),
                optimal: metrics(|k| optimal(i, k)),
                loso: metrics(|k| loso(i, k)),
                adaptive: metrics(|k| adaptive(i, k)),
            },
            sync: (1..=2)
                .map(|r| SyncResult {
                    trial: format!("index_mcp_r{r}"),
                    offset_s: 0.5 + 0.1 * i as f64 + 0.01 * r as f64,
                    method: if i == 1 { SyncMethod::Xcorr } else { SyncMethod::Ttl },
                    quality: if i == 1 { 0.9 } else { 1.0 },
                    check: None,
                })
                .collect(),
            best_score_by_draw: ByDigit {
                thumb: (0..40).map(|d| 8.0 + i as f64 + 20.0 / (1 + d / 4) as f64).collect(),
                index: (0..40).map(|d| 4.0 + i as f64 + 10.0 / (1 + d / 5) as f64).collect(),
            },
            identifiability: ByDigit {
                thumb: ident(&["x1", "y1", "x2", "y2", "x3", "y3", "x4", "y4"], &["x1 − x2"]),
                index: ident(&["x1", "y1", "x2", "y2", "x3", "y3"], &["x2 − x3"]),
            },
            links: LinksByMethod {
                even: ByDigit { thumb: vec![-38.0; 8], index: vec![-38.0 + i as f64; 6] },
                optimal: ByDigit { thumb: vec![-37.0; 8], index: vec![-37.0 + i as f64; 6] },
            },
            optimal_weights: ByDigit {
                thumb: (0..8).map(|k| ((i + k) % 10) as f64 + 0.5).collect(),
                index: (0..6).map(|k| ((2 * i + k) % 10) as f64 + 0.25).collect(),
            },
            scoring: synthetic_scoring(i),
        })
        .collect();
    // 480 frames at 120 Hz with 30 frames dropped after frame 199 (a mocap gap).
    let time_s: Vec<f64> = (0..480).map(|f| (f + if f >= 200 { 30 } else { 0 }) as f64 / 120.0).collect();
    let trace = |joint: &str, amp: f64| {
        let mocap: Vec<f64> = time_s.iter().map(|t| amp * (std::f64::consts::PI * t / 4.0).sin().powi(2)).collect();
        JointTrace {
            joint: joint.into(),
            uncalibrated_deg: mocap.iter().map(|v| 1.2 * v + 3.0).collect(),
            even_deg: mocap.iter().map(|v| 1.1 * v).collect(),
            optimal_deg: mocap.iter().map(|v| 1.02 * v).collect(),
            adaptive_deg: mocap.iter().map(|v| 1.01 * v).collect(),
            mocap_deg: mocap,
        }
    };
    let trajectories = Trajectories {
        subject: "S3".into(),
        tasks: vec![
            TaskTrajectory {
                task: Task::ThumbFlexion,
                trial: "thumb_flexion_r1".into(),
                repetition: 1,
                time_s: time_s.clone(),
                joints: vec![trace("mcp", 47.0), trace("ip", 65.0)],
                frames_not_closed: BTreeMap::new(),
            },
            TaskTrajectory {
                task: Task::IndexMcpPip,
                trial: "index_mcp_pip_r1".into(),
                repetition: 1,
                time_s: time_s.clone(),
                joints: vec![trace("mcp", 60.0), trace("pip", 75.0)],
                // The uncalibrated linkage opens at the peak (frames 300–339).
                frames_not_closed: BTreeMap::from([(Method::Uncalibrated, (300..340).collect())]),
            },
        ],
    };
    let thumb_plane = PinchPlane::tilted([-55.0, -5.0, 25.0], 40.0);
    let pinch = Pinch {
        subject: "S3".into(),
        note: "Synthetic test frame.".into(),
        index: PinchDigit {
            trial: "index_mcp_pip_r1".into(),
            time_s: 2.0,
            mocap_mm: skeleton([0.0, 0.0], 30.0, 1.0),
            uncalibrated_mm: skeleton([0.0, 0.0], 20.0, 1.0),
            calibrated_mm: skeleton([0.0, 0.0], 28.0, 1.0),
        },
        thumb: PinchDigit {
            trial: "thumb_flexion_r1".into(),
            time_s: 2.0,
            mocap_mm: thumb_plane.project(&skeleton([0.0, 0.0], -10.0, 1.2)),
            uncalibrated_mm: thumb_plane.project(&skeleton([0.0, 0.0], -2.0, 1.2)),
            calibrated_mm: thumb_plane.project(&skeleton([0.0, 0.0], -8.0, 1.2)),
        },
    };
    // A recorded pinch: each source's skeletons placed in H by the report's planes; the
    // tip distances come from the points (the study stage computes them the same way).
    let to_h = |plane: &PinchPlane, pts: [[f64; 2]; 4]| plane.to_h(&pts.map(|[x, y]| crate::geometry::V2::new(x, y)));
    let hand = |index_deg: f64, thumb_deg: f64, with_middle: bool| {
        let mut digits_mm = BTreeMap::new();
        digits_mm.insert(Digit::Index, to_h(&PinchPlane::INDEX, skeleton([0.0, 0.0], index_deg, 1.0)));
        digits_mm.insert(Digit::Thumb, to_h(&thumb_plane, skeleton([0.0, 0.0], thumb_deg, 1.2)));
        if with_middle {
            digits_mm.insert(Digit::Middle, to_h(&PinchPlane::parallel(-20.0), skeleton([0.0, 0.0], 5.0, 1.1)));
        }
        let (i, t) = (digits_mm[&Digit::Index][3], digits_mm[&Digit::Thumb][3]);
        let d = ((i[0] - t[0]).powi(2) + (i[1] - t[1]).powi(2) + (i[2] - t[2]).powi(2)).sqrt();
        PinchHand { digits_mm, tip_distance_mm: Some(d) }
    };
    let pinch_gesture = Some(PinchGesture {
        subject: "S3".into(),
        trial: "pinch".into(),
        time_s: 4.25,
        note: "Synthetic test instant.".into(),
        mocap: hand(30.0, 20.0, false),
        uncalibrated: hand(20.0, 10.0, true),
        calibrated: hand(28.0, 18.0, true),
    });
    StudyParts {
        settings: Settings {
            pipeline: "synthetic".into(),
            seed: 7,
            draws: 40,
            device: root().join("pipelines/devices/maestro-twin.toml").display().to_string(),
            linkage_pose_deg: ByDigit { thumb: vec![70.0, 30.0, 40.0], index: vec![40.0, 50.0] },
            bootstrap_resamples: 200,
            baseline_thumb_l2: ThumbL2::Measured,
            motion_rule: "synthetic".into(),
        },
        subjects,
        trajectories,
        pinch,
        pinch_gesture,
        adaptive: Default::default(),
        provenance: Default::default(),
    }
}

fn synthetic() -> Summary {
    Summary::from_parts(synthetic_parts()).unwrap()
}

fn small_sensitivity() -> Sensitivity {
    let dev = exocal_testkit::twin_device();
    let settings = crate::settings::SensitivitySettings { samples: 20, ..Default::default() };
    crate::stages::sensitivity::analyse(&dev.name, dev.digit(Digit::Index).unwrap(), &settings).unwrap()
}

/// Write the synthetic inputs into `dir` and run the report into `dir/out`.
fn run_in(dir: &Path) -> (Summary, Vec<PathBuf>) {
    let s = synthetic();
    let sp = dir.join("summary.json");
    s.save(&sp).unwrap();
    let sens = dir.join("sensitivity.json");
    crate::files::write_json(&sens, &small_sensitivity()).unwrap();
    let files = run(&sp, Some(&sens), &dir.join("out"), Some(&root().join("pipelines/paper-published.toml"))).unwrap();
    (s, files)
}

#[test]
fn from_parts_computes_percent_changes_cohort_means_and_mean_weights() {
    let s = synthetic();
    for (i, x) in s.subjects.iter().enumerate() {
        for (k, m) in Metric::ALL.iter().enumerate() {
            let want = 100.0 * (uncal(i, k) - even(i, k)) / uncal(i, k);
            assert!((x.pct_change.even.get(*m) - want).abs() < 1e-12, "{} {m:?}", x.id);
            let want = 100.0 * (uncal(i, k) - loso(i, k)) / uncal(i, k);
            assert!((x.pct_change.loso.get(*m) - want).abs() < 1e-12);
        }
    }
    // Subject S3 is worse with even weights than uncalibrated: a negative entry.
    assert!(s.subjects[2].pct_change.even.thumb_mcp_deg < 0.0);
    for (k, m) in Metric::ALL.iter().enumerate() {
        let mu = (0..3).map(|i| uncal(i, k)).sum::<f64>() / 3.0;
        let mo = (0..3).map(|i| optimal(i, k)).sum::<f64>() / 3.0;
        assert!((s.cohort.mae.uncalibrated.get(*m) - mu).abs() < 1e-12);
        let avg = 100.0 * (mu - mo) / mu;
        assert!((s.cohort.pct_change.optimal.get(*m) - avg).abs() < 1e-9);
        // … which is not the mean of the rows (docs/protocol.md §4) for these numbers.
        let rows = s.subjects.iter().map(|x| x.pct_change.optimal.get(*m)).sum::<f64>() / 3.0;
        if k > 0 {
            assert!((rows - avg).abs() > 0.1, "{m:?}: {rows} vs {avg}");
        }
    }
    assert!((s.cohort.hand_length_cm - 18.0).abs() < 1e-12 && (s.cohort.hand_width_cm - 8.5).abs() < 1e-12);
    // Thumb w1 of the three subjects: 0.5, 1.5, 2.5.
    assert!((s.weights.thumb.mean[0] - 1.5).abs() < 1e-12);
    assert_eq!(s.weights.index.per_subject.len(), 3);
    assert_eq!(s.weights.index.mean.len(), 6);
}

#[test]
fn summary_round_trips_and_keeps_the_contract_keys() {
    let s = synthetic();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summary.json");
    s.save(&p).unwrap();
    // serde_json parses floats to within an ulp (no `float_roundtrip` feature): compare
    // the two as JSON values, numbers to a relative 1e-14.
    let back = serde_json::to_value(Summary::load(&p).unwrap()).unwrap();
    assert_json_close(&back, &serde_json::to_value(&s).unwrap(), "");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
    for ptr in [
        "/subjects/0/mae/uncalibrated/thumb_mcp_deg",
        "/subjects/0/mae/loso/index_tip_mm",
        "/subjects/1/pct_change/optimal/index_pip_deg",
        "/subjects/1/sync/0/offset_s",
        "/subjects/1/sync/0/method",
        "/subjects/2/best_score_by_draw/thumb/39",
        "/subjects/2/identifiability/index/near_null/0",
        "/subjects/2/links/optimal/thumb/7",
        "/cohort/pct_change/even/thumb_ip_deg",
        "/weights/thumb/per_subject/2/7",
        "/weights/index/mean/5",
        "/trajectories/tasks/0/joints/1/optimal_deg/479",
        "/pinch/thumb/calibrated_mm/3/1",
        "/pinch_gesture/calibrated/digits_mm/middle/3/2",
        "/pinch_gesture/mocap/tip_distance_mm",
        "/settings/seed",
    ] {
        assert!(v.pointer(ptr).is_some_and(|x| !x.is_null()), "missing {ptr}");
    }
    assert_eq!(v.pointer("/trajectories/tasks/1/task").unwrap(), "index_mcp_pip");
}

#[test]
fn nan_is_written_as_null_and_read_back() {
    let mut parts = synthetic_parts();
    parts.subjects[0].mae.uncalibrated.thumb_ip_deg = 0.0; // percent change undefined
    parts.subjects[0].scoring.uncalibrated_by_thumb_l2.get_mut(&ThumbL2::Measured).unwrap().thumb_ip_deg = 0.0;
    parts.subjects[0].best_score_by_draw.index[0] = f64::INFINITY;
    let s = Summary::from_parts(parts).unwrap();
    assert!(s.subjects[0].pct_change.even.thumb_ip_deg.is_nan());
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summary.json");
    s.save(&p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    assert!(text.contains("\"thumb_ip_deg\": null"));
    let back = Summary::load(&p).unwrap();
    assert!(back.subjects[0].pct_change.optimal.thumb_ip_deg.is_nan());
    assert!(back.subjects[0].best_score_by_draw.index.0[0].is_nan());
    // The table shows it as a dash, the CSV as an empty cell.
    let t = tables::table2(&back);
    assert!(t.to_markdown().lines().nth(2).unwrap().contains("—"));
}

#[test]
fn bad_summary_is_an_error_naming_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken-summary.json");
    let mut v = serde_json::to_value(synthetic()).unwrap();
    v["subjects"][1]["mae"]["even"].as_object_mut().unwrap().remove("index_pip_deg");
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let e = Summary::load(&p).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("broken-summary.json") && msg.contains("index_pip_deg"), "{msg}");
    assert_eq!(e.exit_code(), 2);

    // A hand-edited percent change that no longer matches its MAEs.
    let mut v = serde_json::to_value(synthetic()).unwrap();
    v["subjects"][0]["pct_change"]["optimal"]["thumb_tip_mm"] = serde_json::json!(99.0);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let msg = Summary::load(&p).unwrap_err().to_string();
    assert!(
        msg.contains("broken-summary.json") && msg.contains("subjects[0] (S1).pct_change.optimal.thumb_tip_mm"),
        "{msg}"
    );

    // Nothing is written when the summary is bad.
    let out = dir.path().join("out");
    let sens = dir.path().join("sensitivity.json");
    crate::files::write_json(&sens, &small_sensitivity()).unwrap();
    assert!(run(&p, Some(&sens), &out, Some(&root().join("pipelines/paper-published.toml"))).is_err());
    assert!(!out.exists());
}

#[test]
fn published_numbers_load_and_match_the_papers_table() {
    let p = Published::load(&root().join("pipelines/paper-published.toml")).unwrap();
    assert_eq!(p.table2.subjects.len(), 7);
    let s1 = p.row("S1").unwrap();
    assert_eq!((s1.hand_length_cm, s1.even.thumb_mcp_deg, s1.optimal.index_tip_mm), (17.0, -74.7, 78.1));
    assert_eq!((p.table2.avg.hand_length_cm, p.table2.avg.optimal.index_tip_mm), (17.6, 71.5));
    // docs/protocol.md §4: the printed Avg hand length is not the rows' mean (17.9 cm).
    let mean_len = p.table2.subjects.iter().map(|r| r.hand_length_cm).sum::<f64>() / 7.0;
    assert!((mean_len - 17.857).abs() < 1e-3);
    assert_eq!(p.claims.len(), 3);
}

fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value as V;
    match (a, b) {
        (V::Number(x), V::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-14 * x.abs().max(y.abs()), "{at}: {x} vs {y}");
        }
        (V::Array(x), V::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                assert_json_close(u, v, &format!("{at}/{i}"));
            }
        }
        (V::Object(x), V::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{at}");
            for (k, u) in x {
                assert_json_close(u, &y[k], &format!("{at}/{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn parse_csv(text: &str) -> Vec<Vec<String>> {
    text.lines().map(|l| l.split(',').map(str::to_string).collect()).collect()
}

#[test]
fn report_writes_every_table_figure_and_a_page_whose_links_resolve() {
    let dir = tempfile::tempdir().unwrap();
    let (s, files) = run_in(dir.path());
    let out = dir.path().join("out");
    for f in &files {
        assert!(f.exists(), "{f:?} listed but missing");
    }

    // Table II CSV: the Avg row is the percent change of the cohort means, computed here
    // from the formulas, and one row per subject.
    let csv = parse_csv(&std::fs::read_to_string(out.join("table2.csv")).unwrap());
    assert_eq!(csv.len(), 1 + 3 + 1);
    assert_eq!(
        csv[0][..5],
        ["subject", "hand_length_cm", "hand_width_cm", "thumb_mcp_even_pct", "thumb_mcp_optimal_pct"]
    );
    let avg = &csv[4];
    assert_eq!(avg[0], "Avg");
    assert!((avg[1].parse::<f64>().unwrap() - 18.0).abs() < 1e-12);
    for k in 0..6 {
        let mu = (0..3).map(|i| uncal(i, k)).sum::<f64>() / 3.0;
        let me = (0..3).map(|i| even(i, k)).sum::<f64>() / 3.0;
        let mo = (0..3).map(|i| optimal(i, k)).sum::<f64>() / 3.0;
        let got_e: f64 = avg[3 + 2 * k].parse().unwrap();
        let got_o: f64 = avg[4 + 2 * k].parse().unwrap();
        assert!((got_e - 100.0 * (mu - me) / mu).abs() < 1e-9, "metric {k}: {got_e}");
        assert!((got_o - 100.0 * (mu - mo) / mu).abs() < 1e-9, "metric {k}: {got_o}");
    }
    // Subject rows carry their own values.
    let s3_even_mcp: f64 = csv[3][3].parse().unwrap();
    assert!((s3_even_mcp - 100.0 * (uncal(2, 0) - even(2, 0)) / uncal(2, 0)).abs() < 1e-9);

    // LaTeX: a tabular, a row per subject and method (Even, Opt.) so that it fits an
    // article's text width, the Avg rows bold, the red entry.
    let tex = std::fs::read_to_string(out.join("table2.tex")).unwrap();
    assert!(tex.contains("\\begin{tabular}") && tex.contains("\\end{tabular}"));
    for id in ["S1", "S2", "S3"] {
        for method in ["Even", "Opt."] {
            assert_eq!(
                tex.lines().filter(|l| l.starts_with(&format!("{id} & {method} &"))).count(),
                1,
                "{id} {method}"
            );
        }
    }
    assert!(tex.contains("\\textbf{Avg}") && tex.contains("\\textcolor{red}{-"));
    let md = std::fs::read_to_string(out.join("table2.md")).unwrap();
    assert_eq!(md.lines().filter(|l| l.starts_with("| S") && !l.starts_with("| Sub")).count(), 3);
    assert!(md.contains("| **Avg** | **18.0** | **8.5** |"));

    // Beside the paper: our entry and the paper's published one in the same row.
    let vs = std::fs::read_to_string(out.join("table2_vs_paper.md")).unwrap();
    let row = |sub: &str, method: &str, source: &str| {
        let head = format!("| {sub} | {method} | {source} |");
        vs.lines().find(|l| l.starts_with(&head)).unwrap_or_else(|| panic!("no row {head}")).to_string()
    };
    assert!(row("S1", "Even", "paper").contains("| -74.7 |"));
    let ours = tables::fmt_num(s.subjects[0].pct_change.even.thumb_mcp_deg, 1);
    assert!(row("S1", "Even", "ours").contains(&format!("| 17.0 | 8.0 | {ours} |")));
    assert!(row("**Avg**", "**Even**", "**paper**").contains("**17.6**"));
    assert_eq!(vs.lines().filter(|l| l.starts_with("| S")).count(), 1 + 3 * 4);
    let claims = std::fs::read_to_string(out.join("paper_claims.md")).unwrap();
    assert!(claims.contains("71.5") && claims.contains(&tables::fmt_num(s.cohort.pct_change.optimal.index_tip_mm, 1)));

    let ident = std::fs::read_to_string(out.join("identifiability.md")).unwrap();
    assert!(ident.contains("x2 − x3") && ident.contains("x1 − x2") && ident.contains("x2–x3 (-0.990)"));
    let sync = std::fs::read_to_string(out.join("sync.md")).unwrap();
    assert_eq!(sync.lines().filter(|l| l.starts_with("| S") && !l.starts_with("| Subject")).count(), 6);
    assert!(sync.contains("| S2 | index_mcp_r1 | 0.6100 | xcorr | 0.900 |"));
    let cohort = parse_csv(&std::fs::read_to_string(out.join("cohort_mae.csv")).unwrap());
    let mean_uncal_thumb_mcp: f64 = cohort[1][2].parse().unwrap();
    assert!((mean_uncal_thumb_mcp - 7.0).abs() < 1e-12); // (5 + 7 + 9)/3

    // Figures: valid SVG and PNG, non-trivial, with titles and legend entries.
    let figs = out.join("figures");
    let expect: &[(&str, &[&str])] = &[
        ("fig2_linkage_index", &["Index linkage", "MCP 40°", "virtual links"]),
        ("fig2_linkage_thumb", &["Thumb linkage", "CMC 70°", "A3"]),
        (
            "fig4_sensitivity",
            &["Fingertip sensitivity", "one y-scale", "x1, nominal", "Perturbation of the link (%)", "mean", "max"],
        ),
        (
            "fig6_weights",
            &["Thumb weights", "Index weights", "Cost term", "θ1 flat", "δ2′ MCP", "δ1 MCP", "S1", "S3", "mean"],
        ),
        (
            "fig7_mae_average",
            &[
                "Joint angle MAE",
                "Fingertip position MAE",
                "MAE (deg)",
                "MAE (mm)",
                "Uncalibrated",
                "Even",
                "Opt.",
                "Thumb IP",
                "Index PIP",
            ],
        ),
        ("fig8_mae_subjects", &["Thumb MCP MAE per subject", "Index Tip MAE per subject", "S2", "Opt."]),
        (
            "fig9_trajectories",
            &[
                "subject S3",
                "Time (s)",
                "IP angle (deg)",
                "PIP angle (deg)",
                "mocap",
                "Uncalibrated",
                "Even",
                "Opt.",
                "Adaptive",
                "Uncalibrated: linkage not closed (clamped)",
            ],
        ),
        (
            "fig10_pinch",
            &[
                "Pinch gesture, subject S3 at 4.25 s, digital twin (synthetic)",
                "side view (x-y)",
                "top view (x-z)",
                "mocap: thumb-index tips",
                "uncalibrated: thumb-index tips",
                "calibrated (optimal weights): thumb-index tips",
                "index tip",
                "thumb tip",
                "middle tip",
                "z, radial (mm)",
                " mm",
            ],
        ),
        ("convergence", &["Thumb weight search", "Weight draws", "Best score so far"]),
        ("loso_vs_insample", &["leave-one-subject-out", "LOSO", "MAE change vs uncalibrated (%)"]),
    ];
    for (stem, texts) in expect {
        let svg = std::fs::read_to_string(figs.join(format!("{stem}.svg"))).unwrap();
        assert!(svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}");
        assert!(svg.len() > 5_000, "{stem}: {} bytes", svg.len());
        for t in *texts {
            assert!(svg.contains(t), "{stem}.svg lacks {t:?}");
        }
        let png = std::fs::read(figs.join(format!("{stem}.png"))).unwrap();
        assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000, "{stem}.png: {} bytes", png.len());
    }

    // index.html: self-contained, every src/href resolves to a file.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(!html.contains("http://") && !html.contains("https://") && html.contains("<style>"));
    let mut refs = 0;
    for attr in ["src=\"", "href=\""] {
        for piece in html.split(attr).skip(1) {
            let target = &piece[..piece.find('"').unwrap()];
            if let Some(anchor) = target.strip_prefix('#') {
                assert!(html.contains(&format!("id=\"{anchor}\"")), "anchor {target}");
                continue;
            }
            assert!(out.join(target).is_file(), "index.html references missing {target}");
            refs += 1;
        }
    }
    assert!(refs >= 20, "{refs}");
    for (stem, _) in expect {
        assert!(html.contains(&format!("src=\"figures/{stem}.svg\"")), "{stem}");
    }
    assert!(html.contains("<td class=\"num neg\">") && html.contains("-74.7"));
}

#[test]
fn same_summary_gives_byte_identical_tables_and_page() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let (_, fa) = run_in(a.path());
    let (_, fb) = run_in(b.path());
    assert_eq!(fa.len(), fb.len());
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!(x.file_name(), y.file_name());
        let ext = x.extension().unwrap().to_string_lossy();
        if ["md", "csv", "tex", "svg"].contains(&ext.as_ref()) {
            assert!(std::fs::read(x).unwrap() == std::fs::read(y).unwrap(), "{x:?} differs");
        }
    }
    // The page differs only where it names the input paths (different temp folders);
    // both link the inputs beside them.
    let page = std::fs::read_to_string(a.path().join("out/index.html")).unwrap();
    assert!(!page.contains("href=\"summary.json\"")); // the summary is not in out/
}

#[test]
fn digit_plane_projects_the_thumb_plane_onto_the_hand_xy_plane() {
    let p = PinchPlane::tilted([-55.0, -5.0, 25.0], 40.0);
    let q = p.project(&[[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [3.0, 4.0]]);
    assert_eq!(q[0], [-55.0, -5.0]);
    assert_eq!(q[1], [-45.0, -5.0]);
    assert!((q[2][1] - (-5.0 + 10.0 * 40f64.to_radians().cos())).abs() < 1e-12);
    assert_eq!(PinchPlane::INDEX.project(&[[1.0, 2.0]; 4])[3], [1.0, 2.0]);
    let dev = exocal_testkit::twin_device();
    let m = dev.digit(Digit::Thumb).unwrap();
    let sk = m.skeleton(&[70f64.to_radians(), 0.0, 0.0], &m.nominal_segments);
    let q = p.project_skeleton(&sk);
    assert!(
        (q[3][0] - (-55.0 + sk[3].x)).abs() < 1e-12
            && (q[3][1] - (-5.0 + sk[3].y * 40f64.to_radians().cos())).abs() < 1e-12
    );
}

/// booktabs style: no vertical rule anywhere, group headings with \cmidrule, every row
/// with one cell per column; and the page says what the data are and folds long tables.
#[test]
fn latex_tables_have_no_vertical_rules_and_rows_fill_the_columns() {
    let s = synthetic();
    for t in [tables::table2(&s), tables::table2_loso(&s), tables::cohort_mae(&s)] {
        let tex = t.to_latex();
        let spec_line = tex.lines().find(|l| l.starts_with("\\begin{tabular}")).unwrap();
        assert!(!spec_line.contains('|'), "vertical rule in {spec_line}");
        assert!(!tex.contains("{c|}") && !tex.contains("|}"), "vertical rule in a \\multicolumn:\n{tex}");
        let ncols = t.columns.len();
        assert_eq!(spec_line.trim_start_matches("\\begin{tabular}{").trim_end_matches('}').len(), ncols);
        for line in tex.lines().filter(|l| l.ends_with("\\\\") && !l.contains("\\multicolumn")) {
            assert_eq!(line.matches(" & ").count(), ncols - 1, "{line}");
        }
        assert!(tex.contains("\\toprule") && tex.contains("\\bottomrule"));
    }
    assert!(tables::table2(&s).to_latex().contains("\\cmidrule(lr){4-5}"));
}

#[test]
fn statistics_are_in_the_summary_and_recomputed_on_load() {
    let s = synthetic();
    assert_eq!(s.statistics.len(), crate::study::statistics::ComparisonKind::ALL.len() * 6);
    let oe = s
        .statistics
        .iter()
        .find(|c| c.comparison == crate::study::statistics::ComparisonKind::OptEven && c.metric == Metric::IndexPip)
        .unwrap();
    let want: f64 = (0..3).map(|i| optimal(i, 4) - even(i, 4)).sum::<f64>() / 3.0;
    assert!((oe.mean_diff - want).abs() < 1e-12, "{} vs {want}", oe.mean_diff);
    assert_eq!(oe.n, 3);
    assert!(oe.ci95[0] <= oe.mean_diff && oe.mean_diff <= oe.ci95[1]);
    // The measured baseline is the default, the nominal one the worst (1.5 × uncal).
    let b = super::uncertainty::baselines(&s);
    assert_eq!(b.rows[0][1], super::tables::Cell::from("default"));
    let nominal_ip = s.cohort_scoring.uncalibrated_by_thumb_l2[&ThumbL2::Nominal].thumb_ip_deg;
    assert!((nominal_ip - 1.5 * s.cohort.mae.uncalibrated.thumb_ip_deg).abs() < 1e-9);
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summary.json");
    s.save(&p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["statistics"][3]["wilcoxon_p"] = serde_json::json!(0.123);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let msg = Summary::load(&p).unwrap_err().to_string();
    assert!(msg.contains("summary.json") && msg.contains("statistics[3]"), "{msg}");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["table2_avg_ci95"]["optimal"]["index_tip_mm"][0] = serde_json::json!(-99.0);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let msg = Summary::load(&p).unwrap_err().to_string();
    assert!(msg.contains("table2_avg_ci95.optimal.index_tip_mm"), "{msg}");
}

/// Fig. 9: dropped frames break every trace, clamped frames are marked and
/// named in the legend, all four methods are drawn (Opt. under Even and Adaptive, in
/// different strokes) and the legend sits in a band of its own, off the panels.
#[test]
fn fig9_breaks_at_gaps_marks_clamped_frames_and_keeps_the_legend_off_the_data() {
    let s = synthetic();
    let fig = figures::trajectories(&s);
    assert_eq!(fig.panels.len(), 4);
    assert!(fig.panels.iter().all(|p| !p.legend), "a legend box inside a panel covers data");
    let labels: Vec<&str> = fig.legend.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(
        labels,
        ["mocap", "Uncalibrated", "Opt.", "Even", "Adaptive", "Uncalibrated: linkage not closed (clamped)"]
    );
    for p in &fig.panels {
        let traces: Vec<_> = p.series.iter().filter(|x| !x.label.is_empty()).collect();
        assert_eq!(traces.len(), 5, "{}", p.title);
        for t in &traces {
            // 480 samples and one break, after the 200th (t = 199/120 s, next 230/120 s).
            assert_eq!(t.points.len(), 481, "{} {}", p.title, t.label);
            let breaks: Vec<usize> = (0..t.points.len()).filter(|&k| t.points[k].0.is_nan()).collect();
            assert_eq!(breaks, [200], "{} {}", p.title, t.label);
            assert!(t.points[199].0 < t.points[201].0);
        }
        let at = |l: &str| p.series.iter().position(|x| x.label == l).unwrap();
        assert!(at("Opt.") < at("Even") && at("Opt.") < at("Adaptive"), "Opt. must be drawn under Even");
        let (opt, even) = (&p.series[at("Opt.")], &p.series[at("Even")]);
        assert!(opt.width > even.width && opt.style != even.style);
    }
    // The index task has 40 clamped uncalibrated frames: one unlabelled marker series
    // per joint panel at exactly those frames; the thumb panels have none.
    let task = &s.trajectories.tasks[1];
    for p in &fig.panels[2..] {
        let marks: Vec<_> = p.series.iter().filter(|x| x.label.is_empty()).collect();
        assert_eq!(marks.len(), 1, "{}", p.title);
        assert_eq!(marks[0].style, crate::plot::LineStyle::MarkersOnly);
        assert_eq!(marks[0].points.len(), 40);
        assert_eq!(marks[0].points[0].0, task.time_s[300]);
        assert_eq!(marks[0].color, figures::method_color(Method::Uncalibrated));
    }
    assert!(fig.panels[..2].iter().all(|p| p.series.iter().all(|x| !x.label.is_empty())));

    // The SVG: each trace is two polylines (one per side of the gap), not one.
    let dir = tempfile::tempdir().unwrap();
    let files = crate::plot::save_figure(&fig, &dir.path().join("fig9")).unwrap();
    let svg = std::fs::read_to_string(&files[0]).unwrap();
    let opt = format!("stroke=\"#{:02X}{:02X}{:02X}\"", 0, 158, 115);
    let polylines = svg.lines().filter(|l| l.contains("<polyline") && l.contains(&opt)).count();
    // Two per panel, plus the legend glyph.
    assert_eq!(polylines, 2 * fig.panels.len() + 1, "Opt. polylines in the SVG");
}

/// `points_with_gaps` breaks only where frames are missing, whatever the frame rate.
#[test]
fn points_with_gaps_breaks_at_dropped_frames_only() {
    let t: Vec<f64> = [0.0, 0.01, 0.02, 0.03, 0.10, 0.11, 0.12].to_vec();
    let v = vec![1.0; t.len()];
    let p = figures::points_with_gaps(&t, &v);
    assert_eq!(p.len(), 8);
    assert!(p[4].0.is_nan() && p[5] == (0.10, 1.0));
    assert_eq!(figures::points_with_gaps(&t[..4], &v[..4]).len(), 4);
    assert!(figures::points_with_gaps(&[], &[]).is_empty());
    assert_eq!(figures::points_with_gaps(&[1.0], &[2.0]), [(1.0, 2.0)]);
}

/// Fig. 6: a category per named cost term, subjects as points (no line joins
/// two categories), the mean as a bar within each category; the legend off the panels.
#[test]
fn fig6_draws_named_terms_as_categories_without_joining_lines() {
    let s = synthetic();
    let fig = figures::weights(&s);
    let names: Vec<Vec<&str>> = fig.panels.iter().map(|p| p.x_ticks.iter().map(|t| t.1.as_str()).collect()).collect();
    // The paper's w1…w8 first (its text names weights by number), then the term.
    assert_eq!(
        names[0],
        ["w1 θ1 flat", "w2 θ2 flat", "w3 θ3 flat", "w4 δ1 flat", "w5 δ2′ flat", "w6 θ3 MCP", "w7 δ1 MCP", "w8 δ2′ MCP"]
    );
    assert_eq!(names[1], ["w1 θ1 flat", "w2 θ2 flat", "w3 δ1 flat", "w4 δ2 flat", "w5 θ2 MCP", "w6 δ1 MCP"]);
    for p in &fig.panels {
        assert!(!p.legend);
        for x in &p.series {
            if x.style == crate::plot::LineStyle::MarkersOnly {
                continue;
            }
            // A drawn line never spans from one category to the next.
            for w in x.points.windows(2).filter(|w| w[0].0.is_finite() && w[1].0.is_finite()) {
                assert!((w[1].0 - w[0].0).abs() < 1.0, "{}: {} joins {:?}", p.title, x.label, w);
                assert_eq!(w[0].0.round(), w[1].0.round(), "{}: {} crosses a category", p.title, x.label);
            }
        }
        let subjects: Vec<_> = p.series.iter().filter(|x| x.label.starts_with('S')).collect();
        assert_eq!(subjects.len(), 3);
        assert!(subjects.iter().all(|x| x.style == crate::plot::LineStyle::MarkersOnly));
        // Subjects sit side by side within a category, not on top of each other.
        assert!(subjects[0].points[0].0 < subjects[1].points[0].0 && subjects[1].points[0].0 < subjects[2].points[0].0);
        assert!(subjects.iter().all(|x| (x.points[0].0 - 1.0).abs() < 0.5));
    }
    let legend: Vec<&str> = fig.legend.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(legend, ["S1", "S2", "S3", "mean"]);
    assert_eq!(figures::term_label("phi2 delta2p"), "δ2′ MCP");
}

/// Fig. 4: one y-scale for all six panels, holding every value, and the
/// nominal link length in each panel title.
#[test]
fn fig4_panels_share_one_axis_range_and_state_the_nominal_links() {
    let sens = small_sensitivity();
    let fig = figures::sensitivity(&sens);
    assert_eq!(fig.panels.len(), 6);
    let ranges: Vec<_> = fig.panels.iter().map(|p| p.ranges().1).collect();
    assert!(ranges.iter().all(|r| *r == ranges[0]), "{ranges:?}");
    let top = sens.links.iter().flat_map(|c| c.points.iter().map(|p| p.max_mm)).fold(0.0, f64::max);
    assert!(ranges[0].0 <= 0.0 && ranges[0].1 >= top && ranges[0].1 < 1.1 * top, "{:?} vs {top}", ranges[0]);
    for (p, c) in fig.panels.iter().zip(&sens.links) {
        assert!(p.title.starts_with(&format!("{}, nominal {:.1} mm", c.link, c.nominal_mm)), "{}", p.title);
    }
}

/// Every `.tex` the report writes: booktabs rules, no vertical rule, balanced braces,
/// one cell per column in every row; and it compiles in a minimal document with
/// pdflatex when pdflatex is installed (else the compile step is skipped, saying so).
#[test]
fn every_latex_table_is_booktabs_and_compiles_in_a_minimal_document() {
    let dir = tempfile::tempdir().unwrap();
    let (_, files) = run_in(dir.path());
    let tex: Vec<&PathBuf> = files.iter().filter(|f| f.extension().is_some_and(|e| e == "tex")).collect();
    assert!(tex.len() >= 2, "{tex:?}");
    for f in &tex {
        let src = std::fs::read_to_string(f).unwrap();
        let name = f.display();
        let spec_line = src.lines().find(|l| l.starts_with("\\begin{tabular}")).unwrap();
        let spec = spec_line.trim_start_matches("\\begin{tabular}{").trim_end_matches('}');
        assert!(!spec.contains('|') && !src.contains("|}") && !src.contains("\\hline"), "{name}: vertical rule");
        if f.ends_with("table2_vs_paper.tex") {
            // Was 29 (a column per quantity, method and source).
            assert_eq!(spec.len(), 11, "{name}: {} columns", spec.len());
        }
        for rule in ["\\toprule", "\\midrule", "\\bottomrule", "\\end{tabular}"] {
            assert!(src.contains(rule), "{name} lacks {rule}");
        }
        let body: String = src.lines().filter(|l| !l.starts_with('%')).collect::<Vec<_>>().join("\n");
        let mut depth = 0i64;
        let mut prev = ' ';
        for c in body.chars() {
            if prev != '\\' {
                depth += match c {
                    '{' => 1,
                    '}' => -1,
                    _ => 0,
                };
            }
            assert!(depth >= 0, "{name}: unbalanced braces");
            prev = if prev == '\\' { ' ' } else { c };
        }
        assert_eq!(depth, 0, "{name}: unbalanced braces");
        for line in body.lines().filter(|l| l.ends_with("\\\\") && !l.contains("\\multicolumn")) {
            assert_eq!(line.matches(" & ").count() + 1, spec.len(), "{name}: {line}");
        }
    }
    let have = std::process::Command::new("pdflatex").arg("--version").output().is_ok_and(|o| o.status.success());
    if !have {
        println!("SKIPPED the pdflatex compile of {} tables: pdflatex is not installed (source checks ran)", tex.len());
        return;
    }
    for sty in ["booktabs.sty", "xcolor.sty"] {
        let found = std::process::Command::new("kpsewhich")
            .arg(sty)
            .output()
            .is_ok_and(|o| o.status.success() && !o.stdout.is_empty());
        if !found {
            println!(
                "SKIPPED the pdflatex compile: {sty} is not installed (texlive-latex-recommended; source checks ran)"
            );
            return;
        }
    }
    let work = dir.path().join("latex");
    std::fs::create_dir_all(&work).unwrap();
    let mut doc =
        String::from("\\documentclass{article}\n\\usepackage{booktabs}\n\\usepackage{xcolor}\n\\begin{document}\n");
    for f in &tex {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        std::fs::copy(f, work.join(&name)).unwrap();
        doc.push_str(&format!("\\noindent\\input{{{name}}}\n\n"));
    }
    doc.push_str("\\end{document}\n");
    std::fs::write(work.join("doc.tex"), doc).unwrap();
    let o = std::process::Command::new("pdflatex")
        .current_dir(&work)
        .args(["-interaction=nonstopmode", "-halt-on-error", "-no-shell-escape", "doc.tex"])
        .output()
        .unwrap();
    let log = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && work.join("doc.pdf").is_file(), "pdflatex failed:\n{log}");
    assert!(!log.contains("Undefined control sequence") && !log.contains("Missing"), "{log}");
    // Every table fits the article's text width (table2.tex was 394 pt too wide).
    assert!(!log.contains("Overfull \\hbox"), "a table is wider than the text:\n{log}");
}

/// A summary written before the adaptive method existed (no adaptive trace, no clamped frames) still loads
/// and draws Fig. 9 without the adaptive method; inconsistent new fields are refused.
#[test]
fn fig9_fields_are_optional_and_checked() {
    let s = synthetic();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("summary.json");
    s.save(&p).unwrap();
    let text = std::fs::read_to_string(&p).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for task in v["trajectories"]["tasks"].as_array_mut().unwrap() {
        task.as_object_mut().unwrap().remove("frames_not_closed");
        for j in task["joints"].as_array_mut().unwrap() {
            j.as_object_mut().unwrap().remove("adaptive_deg");
        }
    }
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let old = Summary::load(&p).unwrap();
    let fig = figures::trajectories(&old);
    let labels: Vec<&str> = fig.legend.iter().map(|e| e.label.as_str()).collect();
    assert_eq!(labels, ["mocap", "Uncalibrated", "Opt.", "Even"]);

    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["trajectories"]["tasks"][1]["frames_not_closed"]["uncalibrated"][0] = serde_json::json!(480);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let msg = Summary::load(&p).unwrap_err().to_string();
    assert!(msg.contains("frames_not_closed.uncalibrated names frame 480 of 480"), "{msg}");
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["trajectories"]["tasks"][0]["joints"][0]["adaptive_deg"] = serde_json::json!([1.0, 2.0]);
    std::fs::write(&p, serde_json::to_string(&v).unwrap()).unwrap();
    let msg = Summary::load(&p).unwrap_err().to_string();
    assert!(msg.contains("adaptive_deg has 2 samples for 480 times"), "{msg}");
}

#[test]
fn fig10_falls_back_to_the_task_frames_without_a_recorded_pinch() {
    let mut parts = synthetic_parts();
    parts.pinch_gesture = None;
    let s = Summary::from_parts(parts).unwrap();
    let row = figures::pinch(&s);
    assert_eq!(row.scenes.len(), 1);
    assert!(row.title.contains("Virtual hand in a pinch, subject S3"), "{}", row.title);
    // An older summary (no `pinch_gesture` key) still loads, and writes no such key back.
    let mut v = serde_json::to_value(&s).unwrap();
    assert!(v.get("pinch_gesture").is_none());
    v.as_object_mut().unwrap().remove("pinch_gesture");
    let back: Summary = serde_json::from_value(v).unwrap();
    assert_eq!(back.pinch_gesture, None);
}

#[test]
fn fig10_shows_the_recorded_pinch_in_two_views_with_its_distances() {
    let s = synthetic();
    let g = s.pinch_gesture.as_ref().unwrap();
    let row = figures::pinch(&s);
    assert_eq!(row.scenes.len(), 2);
    // Every source's distance, as computed, in its legend entry.
    for (entry, hand) in row.legend.iter().zip([&g.mocap, &g.uncalibrated, &g.calibrated]) {
        assert!(entry.label.ends_with(&format!("{:.1} mm", hand.tip_distance_mm.unwrap())), "{}", entry.label);
    }
    // The three sources differ in colour, and the uncalibrated one also in line style.
    let colours: std::collections::BTreeSet<_> = row.legend.iter().map(|e| (e.color.0, e.color.1, e.color.2)).collect();
    assert_eq!(colours.len(), 3);
    assert!(row.scenes[0].lines.iter().any(|l| l.dashed) && row.scenes[0].lines.iter().any(|l| !l.dashed));
}

#[test]
fn fig10b_draws_the_middle_finger_of_the_recorded_pinch_and_says_it_has_no_mocap() {
    let s = synthetic();
    let row = figures::pinch_middle(&s).expect("the synthetic pinch has a middle finger");
    assert_eq!(row.scenes.len(), 2);
    let labels: Vec<&str> = row.scenes[0].points.iter().map(|p| p.label.as_str()).filter(|l| !l.is_empty()).collect();
    assert!(labels.contains(&"middle tip") && labels.contains(&"thumb tip"), "{labels:?}");
    assert!(row.legend.iter().any(|e| e.label == "mocap (thumb only)"));
    let text = reading::text(finding::Fig10b::of(&s).map(reading::Reading::Fig10b));
    assert!(text.contains("no markers") && text.contains("estimates only"), "{text}");
    // No recorded pinch: no Fig. 10b.
    let mut parts = synthetic_parts();
    parts.pinch_gesture = None;
    assert!(figures::pinch_middle(&Summary::from_parts(parts).unwrap()).is_none());
}

#[test]
fn every_figure_of_the_paper_and_table_ii_have_a_reading_under_them() {
    let dir = tempfile::tempdir().unwrap();
    let (s, _) = run_in(dir.path());
    let page = std::fs::read_to_string(dir.path().join("out/index.html")).unwrap();
    for id in [
        "fig-fig4_sensitivity",
        "fig-fig6_weights",
        "fig-fig7_mae_average",
        "fig-fig8_mae_subjects",
        "fig-fig9_trajectories",
        "fig-fig10_pinch",
        "fig-fig10b_pinch_middle",
        "table2",
        "statistics",
        "table2_avg_ci",
        "paper_claims",
    ] {
        let at = page.find(&format!("id=\"{id}\"")).unwrap_or_else(|| panic!("no section {id}"));
        let next = page[at + 1..].find("<h2").map_or(page.len(), |n| at + 1 + n);
        assert!(page[at..next].contains("<p class=\"reading\"><b>Reading.</b>"), "{id} has no reading");
    }
    // The .md of Table II carries the same reading, from the same numbers.
    let md = std::fs::read_to_string(dir.path().join("out/table2.md")).unwrap();
    assert!(md.trim_end().ends_with(reading::Reading::Table2(finding::Table2::of(&s)).render().trim_end()), "{md}");
}

/// Every legend box of every figure the report writes, on the synthetic summary and on
/// the study's own `reports/summary.json` (with the cohorts and error-budget files beside
/// it), touches no drawn mark: no point, line segment, bar, whisker or band edge. The
/// plot layer records what each saved figure drew ([`crate::plot::layout::collect`]), so
/// a figure added to the report later is checked without being named here.
#[test]
fn no_legend_covers_data_in_any_report_figure() {
    let dir = tempfile::tempdir().unwrap();
    let (_, synthetic_layouts) = crate::plot::layout::collect(|| run_in(dir.path()));
    let study = tempfile::tempdir().unwrap();
    for name in ["summary.json", "sensitivity.json", "cohorts.json", "error_budget.json"] {
        std::fs::copy(root().join("reports").join(name), study.path().join(name)).unwrap();
    }
    let (written, study_layouts) = crate::plot::layout::collect(|| {
        run(
            &study.path().join("summary.json"),
            Some(&study.path().join("sensitivity.json")),
            &study.path().join("out"),
            Some(&root().join("pipelines/paper-published.toml")),
        )
    });
    let written = written.unwrap();
    let pngs = written.iter().filter(|p| p.extension().is_some_and(|e| e == "png")).count();
    assert_eq!(study_layouts.len(), pngs, "one layout per figure written");
    assert!(
        study_layouts.iter().any(|l| l.name == "cohorts_avg") && study_layouts.iter().any(|l| l.name == "error_budget")
    );
    let mut with_legend = 0;
    for l in synthetic_layouts.iter().chain(&study_layouts) {
        assert!(!l.marks.is_empty(), "{}: no marks recorded", l.name);
        with_legend += usize::from(!l.legends.is_empty());
        let hits = l.legend_overlaps();
        assert!(hits.is_empty(), "{}: {} marks under a legend, first {:?}", l.name, hits.len(), hits.first());
    }
    assert!(with_legend >= 20, "only {with_legend} figures have a legend");
}

/// The check itself fails on a legend that covers data: a panel whose every corner holds
/// data gets its legend beside the plot, and a layout with a box over a mark is reported.
#[test]
fn a_legend_over_data_is_moved_beside_the_plot_and_would_be_caught() {
    use crate::plot::layout::{Layout, Mark, PixelRect};
    use crate::plot::{palette, Figure, Panel, Series};
    // Lines through all four corners: no corner is free.
    let cross = |a: f64| vec![(0.0, a), (1.0, 1.0 - a)];
    let p = Panel::new("crossed", "x (-)", "y (-)")
        .with(Series::line("rising", cross(0.0), palette(0)))
        .with(Series::line("falling", cross(1.0), palette(1)))
        .with(Series::line("top", vec![(0.0, 1.0), (1.0, 1.0)], palette(2)))
        .with(Series::line("bottom", vec![(0.0, 0.0), (1.0, 0.0)], palette(3)));
    let dir = tempfile::tempdir().unwrap();
    let (_, layouts) = crate::plot::layout::collect(|| {
        crate::plot::save_figure(&Figure::new("X", vec![p], 1), &dir.path().join("x")).unwrap()
    });
    let l = &layouts[0];
    assert_eq!(l.legends.len(), 1);
    assert!(l.legend_overlaps().is_empty());
    let right_of_data = l.marks.iter().all(|m| match m {
        Mark::Segment { a, b, .. } => a.0.max(b.0) < l.legends[0].x0,
        Mark::Area(r) => r.x1 < l.legends[0].x0,
    });
    assert!(right_of_data, "the legend stands right of every mark: {:?}", l.legends[0]);
    let bad = Layout {
        name: "bad".into(),
        size: (100, 100),
        marks: vec![Mark::Segment { a: (0.0, 50.0), b: (100.0, 50.0), half_width: 1.0 }],
        legends: vec![PixelRect { x0: 10.0, y0: 40.0, x1: 30.0, y1: 49.5 }],
    };
    assert_eq!(bad.legend_overlaps().len(), 1, "a stroke 1 px wide reaches 49");
}

#[test]
fn guard_reading_shares_frames_by_reason_and_finds_the_largest_offset() {
    use crate::study::adaptive::TrialState;
    use crate::study::summary::AdaptiveSubject;
    let state = |trial: &str, followed: usize, no_change: usize, offset: [f64; 2]| TrialState {
        trial: trial.into(),
        offset_mm: offset,
        sd_mm: [0.1, 0.1],
        frames: 100,
        updates: 50,
        followed,
        held_no_change: no_change,
        held_unexplained: 100 - followed - no_change,
    };
    let mut s = synthetic();
    let empty = s.clone();
    let mut sub = AdaptiveSubject { id: "S1".into(), ..Default::default() };
    sub.states.thumb = vec![state("thumb_flex_r1", 0, 100, [0.3, 0.4]), state("thumb_flex_r2", 50, 40, [1.2, 1.6])];
    sub.states.index = vec![state("index_mcp_r1", 100, 0, [0.0, 1.0])];
    s.adaptive.subjects.push(sub);
    let t = reading::text(finding::AdaptiveGuard::of(&s).map(reading::Reading::AdaptiveGuard));
    assert!(t.contains("Thumb: the adapted v1 in 25.0 % of 200 frames, held 70.0 % for no significant change and 5.0 % for a change v1 does not explain; 1 of 2 trials held throughout"), "{t}");
    assert!(t.contains("index: the adapted v1 in 100.0 % of 100 frames") && t.contains("0 of 1 trials"), "{t}");
    assert!(t.contains("largest v1 offset at a trial's end is 2.00 mm (S1 thumb thumb_flex_r2)"), "{t}");
    assert_eq!(
        reading::text(finding::AdaptiveGuard::of(&empty).map(reading::Reading::AdaptiveGuard)),
        "",
        "no adaptive run: no reading"
    );
}

/// On the study's own summary, with every file the other commands write beside it, each
/// section of the page that shows a table or a figure carries a reading (the timing lines
/// aside, which are not a result).
#[test]
fn every_table_and_figure_of_the_study_page_has_a_reading() {
    let study = tempfile::tempdir().unwrap();
    for name in [
        "summary.json",
        "sensitivity.json",
        "cohorts.json",
        "error_budget.json",
        "protocol.json",
        "adaptive_no_slippage.json",
    ] {
        std::fs::copy(root().join("reports").join(name), study.path().join(name)).unwrap();
    }
    let out = study.path().join("out");
    run(
        &study.path().join("summary.json"),
        Some(&study.path().join("sensitivity.json")),
        &out,
        Some(&root().join("pipelines/paper-published.toml")),
    )
    .unwrap();
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    let starts: Vec<(usize, &str)> = page
        .match_indices("<h2 id=\"")
        .chain(page.match_indices("<h3 id=\""))
        .map(|(at, tag)| (at, &page[at + tag.len()..]))
        .map(|(at, rest)| (at, &rest[..rest.find('"').unwrap()]))
        .collect();
    let mut starts = starts;
    starts.sort();
    let mut shown = 0;
    for (k, (at, id)) in starts.iter().enumerate() {
        let end = starts.get(k + 1).map_or(page.len(), |n| n.0);
        let section = &page[*at..end];
        if *id == "timings" || !(section.contains("<table") || section.contains("<img")) {
            continue;
        }
        shown += 1;
        assert!(section.contains("<p class=\"reading\"><b>Reading.</b>"), "section {id} has no reading");
    }
    assert!(shown >= 30, "only {shown} sections with a table or figure");
}
