//! What the study can claim, as tables drawn from the summary: the paired
//! comparisons with their bootstrap intervals and tests, the Table II Avg row with its
//! subject-bootstrap interval beside the paper's value, the uncalibrated baseline under
//! each thumb-L2 choice, the MAEs during motion beside all frames, and the frames that do
//! not close per method. Every table says the cohort is the synthetic twin.

use super::published::Published;
use super::tables::{Cell, Column, ReportTable};
use crate::model::Digit;
use crate::study::metrics::{Method, Metric};
use crate::study::summary::Summary;

/// The reading of one comparison: "tie" when the 95 % interval contains 0 or the
/// Wilcoxon test does not resolve it (`Comparison::resolved`).
pub fn verdict(c: &crate::study::statistics::Comparison) -> String {
    let (a, b) = c.comparison.side_keys();
    if c.ci95[0] <= 0.0 && c.ci95[1] >= 0.0 {
        "tie (CI contains 0)".into()
    } else if !c.resolved() {
        "tie (Wilcoxon p ≥ 0.05)".into()
    } else if c.ci95[1] < 0.0 {
        format!("{a} better")
    } else {
        format!("{b} better")
    }
}

/// `statistics.{md,csv}`: every paired comparison.
pub fn statistics(s: &Summary) -> ReportTable {
    let columns = vec![
        Column::text("Comparison", "comparison"),
        Column::text("Quantity", "metric"),
        Column::text("Unit", "unit"),
        Column::num("mean diff", "mean_diff", 3),
        Column::num("CI95 low", "ci95_lo", 3),
        Column::num("CI95 high", "ci95_hi", 3),
        Column::num("sign test p", "sign_test_p", 4),
        Column::num("Wilcoxon p", "wilcoxon_p", 4),
        Column::num("n", "n", 0),
        Column::text("Reading", "reading"),
    ];
    let rows = s
        .statistics
        .iter()
        .map(|c| {
            vec![
                c.comparison.key().into(),
                c.metric.key().into(),
                c.metric.unit().into(),
                c.mean_diff.into(),
                c.ci95[0].into(),
                c.ci95[1].into(),
                c.sign_test_p.into(),
                c.wilcoxon_p.into(),
                (c.n as f64).into(),
                verdict(c).into(),
            ]
        })
        .collect();
    ReportTable {
        title: format!(
            "Paired per-subject MAE differences (twin cohort, synthetic; {} subjects; {} bootstrap resamples, seed {})",
            s.subjects.len(),
            s.settings.bootstrap_resamples,
            s.settings.seed
        ),
        columns,
        rows,
        footer: vec![],
    }
}

/// `table2_avg_ci.{md,csv}`: every Avg-row cell with its 95 % interval and the paper's value.
pub fn avg_ci(s: &Summary, p: &Published) -> ReportTable {
    let columns = vec![
        Column::text("Method", "method"),
        Column::text("Quantity", "metric"),
        Column::pct("", "Avg (%)", "avg_pct"),
        Column::pct("", "CI95 low (%)", "ci95_lo"),
        Column::pct("", "CI95 high (%)", "ci95_hi"),
        Column::pct("", "paper (%)", "paper_pct"),
        Column::text("Paper inside CI", "paper_inside"),
    ];
    let mut rows = Vec::new();
    for m in Method::CALIBRATED {
        for k in Metric::ALL {
            let v = s.cohort.pct_change.get(m).map_or(f64::NAN, |x| x.get(k));
            let ci = s.table2_avg_ci95.get(m).map_or([f64::NAN; 2], |c| c.get(k));
            let paper = match m {
                Method::Even => p.table2.avg.even.get(k),
                Method::Optimal => p.table2.avg.optimal.get(k),
                _ => f64::NAN,
            };
            let inside = if paper.is_finite() {
                if ci[0] <= paper && paper <= ci[1] {
                    "yes"
                } else {
                    "no"
                }
            } else {
                "—"
            };
            rows.push(vec![
                m.label().into(),
                k.label().into(),
                v.into(),
                ci[0].into(),
                ci[1].into(),
                paper.into(),
                inside.into(),
            ]);
        }
    }
    ReportTable {
        title: "Table II Avg row with subject-bootstrap 95 % intervals (twin cohort, synthetic)".into(),
        columns,
        rows,
        footer: vec![],
    }
}

/// `baselines.md`: the uncalibrated thumb under each thumb-L2 choice and the Opt. Avg row
/// it gives.
pub fn baselines(s: &Summary) -> ReportTable {
    let thumb = [Metric::ThumbMcp, Metric::ThumbIp, Metric::ThumbTip];
    let mut columns = vec![Column::text("Baseline thumb L2", "thumb_l2"), Column::text("Used", "default")];
    for k in thumb {
        columns.push(Column {
            group: "uncalibrated MAE".into(),
            ..Column::num(&k.label(), &format!("uncal_{}", k.key()), 2)
        });
    }
    for k in thumb {
        columns.push(Column::pct("Opt. Avg (%)", &k.label(), &format!("opt_pct_{}", k.key())));
    }
    let c = &s.cohort_scoring;
    let rows = crate::settings::ThumbL2::ALL
        .into_iter()
        .map(|choice| {
            let used = if choice == s.settings.baseline_thumb_l2 { "default" } else { "" };
            let mut r: Vec<Cell> = vec![choice.key().into(), used.into()];
            for k in thumb {
                r.push(c.uncalibrated_by_thumb_l2.get(&choice).map_or(f64::NAN, |m| m.get(k)).into());
            }
            for k in thumb {
                r.push(c.optimal_pct_change_by_thumb_l2.get(&choice).map_or(f64::NAN, |m| m.get(k)).into());
            }
            r
        })
        .collect();
    ReportTable {
        title: "Uncalibrated thumb baseline by its L2: measured (static mocap), anthropometric (ratio × hand length), nominal (device); twin cohort, synthetic".into(),
        columns,
        rows,
        footer: vec![],
    }
}

/// `mae_motion.{md,csv}`: cohort-mean MAE over all frames and during motion only.
pub fn mae_motion(s: &Summary) -> ReportTable {
    let mut columns = vec![Column::text("Quantity", "quantity"), Column::text("Unit", "unit")];
    for m in Method::ALL {
        columns.push(Column { group: m.label().into(), ..Column::num("all", &format!("{}_all", m.key()), 2) });
        columns.push(Column { group: m.label().into(), ..Column::num("motion", &format!("{}_motion", m.key()), 2) });
    }
    columns.push(Column::pct("Opt. Avg (%)", "all", "opt_pct_all"));
    columns.push(Column::pct("Opt. Avg (%)", "motion", "opt_pct_motion"));
    let frac = |digit: Digit| {
        let (mut all, mut mv) = (0usize, 0usize);
        for x in &s.subjects {
            let (a, m) = (*x.scoring.frames.get(digit), *x.scoring.motion_frames.get(digit));
            all += a;
            mv += m;
        }
        100.0 * mv as f64 / all.max(1) as f64
    };
    let rows = Metric::ALL
        .iter()
        .map(|&k| {
            let mut r: Vec<Cell> = vec![k.label().into(), k.unit().into()];
            for m in Method::ALL {
                r.push(s.cohort.mae.get(m).get(k).into());
                r.push(s.cohort_scoring.mae_motion.get(m).get(k).into());
            }
            r.push(s.cohort.pct_change.optimal.get(k).into());
            r.push(s.cohort_scoring.optimal_pct_change_motion.get(k).into());
            r
        })
        .collect();
    ReportTable {
        title: format!(
            "Cohort-mean MAE, all frames and during motion only (twin cohort, synthetic; motion = {}; {:.0} % of thumb and {:.0} % of index frames)",
            s.settings.motion_rule,
            frac(Digit::Thumb),
            frac(Digit::Index)
        ),
        columns,
        rows,
        footer: vec![],
    }
}

/// `frames_not_closed.{md,csv}`: per subject and method, the scored frames whose linkage
/// does not close (their clamped estimate is scored), thumb and index.
pub fn frames_not_closed(s: &Summary) -> ReportTable {
    let mut columns = vec![
        Column::text("Sub", "subject"),
        Column::num("thumb frames", "thumb_frames", 0),
        Column::num("index frames", "index_frames", 0),
    ];
    for m in Method::ALL {
        columns.push(Column { group: m.label().into(), ..Column::num("thumb", &format!("{}_thumb", m.key()), 0) });
        columns.push(Column { group: m.label().into(), ..Column::num("index", &format!("{}_index", m.key()), 0) });
    }
    let mut total = vec![0.0; 2 + 2 * Method::ALL.len()];
    let mut rows = Vec::new();
    for x in &s.subjects {
        let mut v = vec![x.scoring.frames.thumb as f64, x.scoring.frames.index as f64];
        for m in Method::ALL {
            let c = x.scoring.frames_not_closed.get(&m);
            v.push(c.map_or(f64::NAN, |c| c.thumb as f64));
            v.push(c.map_or(f64::NAN, |c| c.index as f64));
        }
        for (t, a) in total.iter_mut().zip(&v) {
            *t += a;
        }
        let mut r: Vec<Cell> = vec![x.id.as_str().into()];
        r.extend(v.into_iter().map(Cell::from));
        rows.push(r);
    }
    let mut foot: Vec<Cell> = vec!["Total".into()];
    foot.extend(total.into_iter().map(Cell::from));
    ReportTable {
        title: "Scored tracking frames whose linkage does not close, per method (clamped estimates, still scored; twin cohort, synthetic)".into(),
        columns,
        rows,
        footer: vec![foot],
    }
}
