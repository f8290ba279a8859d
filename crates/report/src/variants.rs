//! Tables and figures of the multi-cohort study and the error budget, drawn
//! from `reports/cohorts.json` and `reports/error_budget.json` when they sit beside the
//! summary (`make cohorts`, `make error-budget`):
//!
//! - `cohorts.{md,csv}` and `figures/cohorts_avg`: every Table II Avg cell (Even, Opt.) per
//!   cohort seed, their mean and range, beside the paper's value;
//! - `error_budget.{md,csv}` and `figures/error_budget`: cohort-mean MAE per digit and joint
//!   for every variant (each error source off, each alone), per method.

use super::figures::{method_color, ChartGrid, FigureEntry, FigureKind};
use super::published::Published;
use super::tables::{Cell, Column, ReportTable};
use crate::error::Result;
use crate::plot::{palette, BarChart, BarGroup, Corner, RGBColor};
use crate::study::metrics::{Method, Metric};
use crate::study::variants::{CohortsFile, ErrorBudgetFile};
use std::path::Path;

/// `cohorts.{md,csv}`.
pub fn cohorts_table(c: &CohortsFile, p: &Published) -> ReportTable {
    let mut columns = vec![Column::text("Method", "method"), Column::text("Quantity", "metric")];
    for r in &c.cohorts {
        columns.push(Column::pct("seed", &r.seed.to_string(), &format!("seed_{}", r.seed)));
    }
    for (l, k) in [("mean", "mean"), ("min", "min"), ("max", "max"), ("paper", "paper")] {
        columns.push(Column::pct("", l, k));
    }
    let mut rows = Vec::new();
    for m in [Method::Even, Method::Optimal] {
        for k in Metric::ALL {
            let v: Vec<f64> = c
                .cohorts
                .iter()
                .map(|r| {
                    if m == Method::Even {
                        r.avg_percent_change.even.get(k)
                    } else {
                        r.avg_percent_change.optimal.get(k)
                    }
                })
                .collect();
            let paper = if m == Method::Even { p.table2.avg.even.get(k) } else { p.table2.avg.optimal.get(k) };
            let mut row: Vec<Cell> = vec![m.label().into(), k.label().into()];
            row.extend(v.iter().map(|x| Cell::from(*x)));
            row.push((v.iter().sum::<f64>() / v.len().max(1) as f64).into());
            row.push(v.iter().copied().fold(f64::INFINITY, f64::min).into());
            row.push(v.iter().copied().fold(f64::NEG_INFINITY, f64::max).into());
            row.push(paper.into());
            rows.push(row);
        }
    }
    ReportTable {
        title: format!(
            "Table II Avg row (%) on {} twin cohorts (synthetic) differing only in the cohort seed; {} draws per subject and digit",
            c.cohorts.len(),
            c.samples
        ),
        columns,
        rows,
        footer: vec![],
    }
}

/// Cohort colours: greys from light to dark, so the paper's black bar stands apart.
fn seed_color(i: usize, n: usize) -> RGBColor {
    let v = (210.0 - 130.0 * i as f64 / n.max(2).saturating_sub(1) as f64) as u8;
    RGBColor(v, v, v)
}

/// `figures/cohorts_avg`: per method, each Avg cell across the cohorts beside the paper's.
pub fn cohorts_figure(c: &CohortsFile, p: &Published) -> ChartGrid {
    let charts = [Method::Even, Method::Optimal]
        .iter()
        .map(|&m| {
            let mut groups: Vec<BarGroup> = c
                .cohorts
                .iter()
                .enumerate()
                .map(|(i, r)| BarGroup {
                    label: format!("seed {}", r.seed),
                    values: Metric::ALL
                        .iter()
                        .map(|&k| {
                            if m == Method::Even {
                                r.avg_percent_change.even.get(k)
                            } else {
                                r.avg_percent_change.optimal.get(k)
                            }
                        })
                        .collect(),
                    errors: None,
                    color: seed_color(i, c.cohorts.len()),
                })
                .collect();
            groups.push(BarGroup {
                label: "paper".into(),
                values: Metric::ALL
                    .iter()
                    .map(|&k| if m == Method::Even { p.table2.avg.even.get(k) } else { p.table2.avg.optimal.get(k) })
                    .collect(),
                errors: None,
                color: palette(0),
            });
            let mut chart = BarChart::new(
                format!("Table II Avg, {} weights: {} twin cohorts vs paper", m.label(), c.cohorts.len()),
                "MAE change vs uncalibrated (%)",
                Metric::ALL.iter().map(|k| k.label()).collect(),
                groups,
            );
            chart.size = (1200, 600);
            chart.legend_at = Corner::LowerRight;
            chart
        })
        .collect();
    ChartGrid { name: "Avg row across cohorts".into(), charts, columns: 1 }
}

/// `error_budget.{md,csv}`: one row per variant and method, a column per metric.
pub fn budget_table(b: &ErrorBudgetFile) -> ReportTable {
    let mut columns = vec![
        Column::text("Variant", "variant"),
        Column::text("Sources on", "sources"),
        Column::text("Method", "method"),
    ];
    for k in Metric::ALL {
        columns.push(Column::num(&format!("{} ({})", k.label(), k.unit()), k.key(), 2));
    }
    let mut rows = Vec::new();
    for v in &b.variants {
        for m in Method::ALL {
            let Some(mae) = v.cohort_mean_mae.get(&m) else { continue };
            let mut row: Vec<Cell> = vec![v.name.as_str().into(), v.sources_enabled.join(" ").into(), m.label().into()];
            row.extend(Metric::ALL.iter().map(|&k| Cell::from(mae.get(k))));
            rows.push(row);
        }
    }
    ReportTable {
        title: format!(
            "Error budget: cohort-mean MAE with each unmodelled twin error source off, and each alone (twin cohort seed {}, synthetic; {} draws)",
            b.cohort_seed, b.samples
        ),
        columns,
        rows,
        footer: vec![],
    }
}

/// `figures/error_budget`: one chart per metric, variants as categories, methods as groups.
pub fn budget_figure(b: &ErrorBudgetFile) -> ChartGrid {
    let methods = [Method::Uncalibrated, Method::Even, Method::Optimal];
    let charts = Metric::ALL
        .iter()
        .map(|&k| {
            let mut c = BarChart::new(
                format!("{} MAE per error-budget variant", k.label()),
                format!("MAE ({})", k.unit()),
                b.variants.iter().map(|v| v.name.clone()).collect(),
                methods
                    .iter()
                    .map(|&m| BarGroup {
                        label: m.label().into(),
                        values: b
                            .variants
                            .iter()
                            .map(|v| v.cohort_mean_mae.get(&m).map_or(f64::NAN, |x| x.get(k)))
                            .collect(),
                        errors: None,
                        color: method_color(m),
                    })
                    .collect(),
            );
            c.size = (1900, 480);
            c.legend_at = Corner::UpperRight;
            c
        })
        .collect();
    ChartGrid { name: "error budget".into(), charts, columns: 1 }
}

/// Write the cohort and error-budget figures that have their input beside `summary`.
pub fn write_figures(summary: &Path, p: &Published, dir: &Path) -> Result<Vec<FigureEntry>> {
    let mut out = Vec::new();
    let cp = crate::study::variants::beside(summary, "cohorts.json");
    if cp.is_file() {
        let c = crate::study::variants::load_cohorts(&cp)?;
        let files = crate::plot::save(&cohorts_figure(&c, p), &dir.join(FigureKind::CohortsAvg.stem()))?;
        out.push(FigureEntry {
            kind: FigureKind::CohortsAvg,
            caption: format!("Beyond the paper: each Table II Avg cell (Even and Opt. weights) on {} twin cohorts (synthetic) that differ only in the cohort seed ({} draws each), beside the paper's value (blue). The spread between cohorts is the uncertainty of a one-cohort Table II.", c.cohorts.len(), c.samples),
            paper_figure: String::new(),
            files,
            reading: String::new(),
        });
    }
    let bp = crate::study::variants::beside(summary, "error_budget.json");
    if bp.is_file() {
        let b = crate::study::variants::load_error_budget(&bp)?;
        let files = crate::plot::save(&budget_figure(&b), &dir.join(FigureKind::ErrorBudget.stem()))?;
        out.push(FigureEntry {
            kind: FigureKind::ErrorBudget,
            caption: format!("Beyond the paper: cohort-mean MAE per joint and tip with every unmodelled twin error source on (all), off (none), each one off (no_*) and each alone (only_*); twin cohort seed {} (synthetic), {} draws.", b.cohort_seed, b.samples),
            paper_figure: String::new(),
            files,
            reading: String::new(),
        });
    }
    Ok(out)
}
