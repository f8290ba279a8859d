//! The solver sweep's report: `exocal solver-sweep-report` reads
//! `reports/solver_sweep.json` (module [`crate::study::solver_sweep`]) and the paper's
//! published Table II, and writes `solver_sweep.md` (the configurations, Opt − Even at the
//! stops and at the minimum under the study's one rule, the prior against every weighting,
//! and the conclusion drawn from those numbers) and `figures/solver_sweep.{svg,png}`
//! (Opt − Even of the Avg row against how far each configuration's solver went towards
//! its minimum, one panel per quantity, the paper's gap as a reference line).
//!
//! Every sentence of the conclusion is computed from the file: rerun the sweep and the
//! text follows the numbers, whatever they are.

use super::published::Published;
use super::tables::fmt_num;
use crate::error::{Error, Result};
use crate::model::Digit;
use crate::plot::{palette, Figure, LegendEntry, LineStyle, Panel, Series};
use crate::settings::{GradientSource, LineSearchKind, SolverMethod};
use crate::study::metrics::{Metric, Metrics};
use crate::study::solver_sweep::{OptMinusEven, SweepConfiguration, SweepResults};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// A gap of the Avg row is "of the paper's size" from the paper's smallest Opt − Even Avg
/// gap in whole percentage points (rounded down) \[pp\].
pub fn paper_size_pp(paper: &Metrics) -> f64 {
    paper_gap_range(paper)[0].floor()
}

/// The smallest and the largest of the paper's Opt − Even Avg gaps \[pp\].
pub fn paper_gap_range(paper: &Metrics) -> [f64; 2] {
    let (lo, hi) = Metric::ALL
        .iter()
        .map(|&m| paper.get(m))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(v), b.max(v)));
    [lo, hi]
}

/// Opt − Even of the Avg row of `c` for `m` \[percentage points\] (positive = optimal better).
pub fn avg_gap_pp(c: &SweepConfiguration, m: Metric) -> f64 {
    c.avg_row_pct.optimal.get(m) - c.avg_row_pct.even.get(m)
}

/// The paper's Opt − Even Avg gaps \[pp\].
pub fn paper_gap(p: &Published) -> Metrics {
    Metrics::from_fn(|m| p.table2.avg.optimal.get(m) - p.table2.avg.even.get(m))
}

fn cell(d: &OptMinusEven, dec: usize) -> String {
    format!(
        "{} [{}, {}] p {} ({}/{}){}",
        fmt_num(d.mean_diff, dec),
        fmt_num(d.ci95[0], dec),
        fmt_num(d.ci95[1], dec),
        fmt_num(d.wilcoxon_p, 3),
        d.n_optimal_better,
        d.n,
        if d.resolved { " **resolved**" } else { "" }
    )
}

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map(f).unwrap_or_else(|| "—".into())
}

fn budget(c: &SweepConfiguration) -> String {
    match (c.solver, c.max_evaluations_per_param) {
        (SolverMethod::Bfgs, Some(k)) => format!("{k}·n"),
        (SolverMethod::Bfgs, None) => "unlimited".into(),
        (SolverMethod::Lm, _) => "—".into(),
    }
}

/// Resolved differences of one configuration as words (`"index PIP: optimal better"`).
fn resolved_list(by: &std::collections::BTreeMap<Metric, OptMinusEven>) -> Vec<String> {
    Metric::ALL
        .iter()
        .filter_map(|m| {
            let d = by.get(m)?;
            d.resolved.then(|| {
                format!("{} ({})", m.label(), if d.mean_diff < 0.0 { "optimal better" } else { "even better" })
            })
        })
        .collect()
}

/// The conclusion as Markdown bullets, every sentence computed from the sweep's numbers;
/// `solver_sweep.md`, `paper_exact.md` and the README (tests/suite/readme_claims.rs) show it.
pub fn conclusion_text(r: &SweepResults, p: &Published) -> String {
    conclusion(r, &paper_gap(p))
}

/// The conclusion, from the numbers (module documentation): one bullet per question.
fn conclusion(r: &SweepResults, paper: &Metrics) -> String {
    let mut o = String::new();
    resolving(&mut o, r);
    paper_gaps(&mut o, r, paper);
    at_the_minimum(&mut o, r);
    weights_and_prior(&mut o, r);
    prior_against_weightings(&mut o, r);
    o
}

/// The configurations' names as Markdown code, comma-separated.
fn names(v: &[&SweepConfiguration]) -> String {
    v.iter().map(|c| format!("`{}`", c.name)).collect::<Vec<_>>().join(", ")
}

/// Which configurations resolve an Opt − Even difference at all.
fn resolving(o: &mut String, r: &SweepResults) {
    let with: Vec<&SweepConfiguration> =
        r.configurations.iter().filter(|c| !resolved_list(&c.opt_minus_even).is_empty()).collect();
    let ties: Vec<&SweepConfiguration> =
        r.configurations.iter().filter(|c| resolved_list(&c.opt_minus_even).is_empty()).collect();
    let _ = writeln!(
        o,
        "- **Opt − Even under the one rule** (95 % interval excludes 0 and Wilcoxon p < 0.05, per subject, {} subjects): ",
        r.subjects.len()
    );
    if with.is_empty() {
        let _ = writeln!(o, "  no configuration resolves a difference on any quantity: all {} tie.", ties.len());
    } else {
        for c in &with {
            let _ = writeln!(o, "  `{}` resolves {};", c.name, resolved_list(&c.opt_minus_even).join(", "));
        }
        let _ = writeln!(
            o,
            "  every other configuration ({}) ties on all {} quantities.",
            names(&ties),
            super::reading::count_word(Metric::ALL.len())
        );
    }
}

/// Which configurations reach the paper's gaps, and the largest gap of the sweep.
fn paper_gaps(o: &mut String, r: &SweepResults, paper: &Metrics) {
    let size = paper_size_pp(paper);
    let reach: Vec<(&SweepConfiguration, Vec<String>)> = r
        .configurations
        .iter()
        .map(|c| {
            let ms: Vec<String> = Metric::ALL
                .iter()
                .filter(|&&m| avg_gap_pp(c, m) >= size)
                .map(|&m| format!("{} {} points", m.label(), fmt_num(avg_gap_pp(c, m), 1)))
                .collect();
            (c, ms)
        })
        .filter(|(_, ms)| !ms.is_empty())
        .collect();
    let largest = r
        .configurations
        .iter()
        .flat_map(|c| Metric::ALL.iter().map(move |&m| (c, m, avg_gap_pp(c, m))))
        .filter(|x| x.2.is_finite())
        .max_by(|a, b| a.2.total_cmp(&b.2));
    let [plo, phi] = paper_gap_range(paper);
    let _ = write!(o, "- **The paper's gaps** (Avg row Opt − Even {}–{} points): ", fmt_num(plo, 0), fmt_num(phi, 0));
    if reach.is_empty() {
        let _ = write!(o, "no configuration reaches {size} points on any quantity");
    } else {
        let list: Vec<String> = reach.iter().map(|(c, ms)| format!("`{}` ({})", c.name, ms.join(", "))).collect();
        let _ = write!(o, "reached by {}", list.join("; "));
    }
    if let Some((c, m, v)) = largest {
        let _ = write!(
            o,
            "; the largest Avg-row gap of the sweep is {} points (`{}`, {})",
            fmt_num(v, 1),
            c.name,
            m.label()
        );
    }
    let _ = writeln!(o, ".");
}

/// At the minimum of the paper's cost.
fn at_the_minimum(o: &mut String, r: &SweepResults) {
    if let Some(c) = r.get("paper-cost-minimum") {
        let gaps: Vec<String> =
            Metric::ALL.iter().map(|&m| format!("{} {}", m.label(), fmt_num(avg_gap_pp(c, m), 1))).collect();
        let res = resolved_list(&c.opt_minus_even);
        let _ = writeln!(
            o,
            "- **At the minimum of the paper's cost** (`paper-cost-minimum`): Avg-row Opt − Even {} points; {}. \
             Its thumb solves reach links up to {} mm (the cost has no finite minimum there; stops: {}).",
            gaps.join(", "),
            if res.is_empty() {
                "a tie on every quantity".to_string()
            } else {
                format!("resolved: {}", res.join(", "))
            },
            fmt_num(c.stops.get(&Digit::Thumb).map_or(f64::NAN, |s| s.max_abs_link_mm), 0),
            c.stops
                .get(&Digit::Thumb)
                .map(|s| s.terminations.iter().map(|(k, v)| format!("{v}× {k}")).collect::<Vec<_>>().join(", "))
                .unwrap_or_default()
        );
    }
}

/// Whether weights matter only when the cost leaves a direction free (with and without the prior).
fn weights_and_prior(o: &mut String, r: &SweepResults) {
    let (with_prior, without): (Vec<&SweepConfiguration>, Vec<&SweepConfiguration>) =
        r.configurations.iter().partition(|c| c.prior);
    let resolved_in = |v: &[&SweepConfiguration]| -> Vec<String> {
        v.iter()
            .filter(|c| !resolved_list(&c.opt_minus_even).is_empty())
            .map(|c| format!("`{}` ({})", c.name, resolved_list(&c.opt_minus_even).join(", ")))
            .collect()
    };
    let (rw, ro) = (resolved_in(&with_prior), resolved_in(&without));
    let answer = match (rw.is_empty(), ro.is_empty()) {
        (true, false) => {
            "Yes on the twin: with the prior every quantity ties, without it some configuration resolves one"
        }
        (false, _) => "No: with the prior, where no direction is left free, a difference is resolved too",
        (true, true) => "The sweep cannot tell: Opt − Even ties everywhere, with the prior and without it",
    };
    let _ = writeln!(
        o,
        "- **Do weights matter only when the cost leaves a direction free?** {answer}. With the prior (no free \
         direction: {}) resolved: {}; without it (the free valley left to the solver: {}) resolved: {}.",
        names(&with_prior),
        if rw.is_empty() { "none".to_string() } else { rw.join("; ") },
        names(&without),
        if ro.is_empty() { "none".to_string() } else { ro.join("; ") },
    );
}

/// The prior against every weighting.
fn prior_against_weightings(o: &mut String, r: &SweepResults) {
    let mut beats = Vec::new();
    let mut loses = Vec::new();
    let mut tie = 0usize;
    for v in &r.prior_versus_weightings {
        for m in Metric::ALL {
            if let Some(d) = v.by_metric.get(&m) {
                if d.resolved && d.mean_diff < 0.0 {
                    beats.push(format!("{} vs `{}` {}", v.prior, v.against, m.label()));
                } else if d.resolved {
                    loses.push(format!("{} vs `{}` {}", v.prior, v.against, m.label()));
                } else {
                    tie += 1;
                }
            }
        }
    }
    let total = beats.len() + loses.len() + tie;
    let _ = writeln!(
        o,
        "- **Does the prior beat every weighting?** Even weights with the prior against the optimal weights of every \
         configuration without it, {total} paired comparisons (configuration × quantity): the prior is better in {} \
         (resolved), worse in {} (resolved), and ties in {tie}.{}{}",
        beats.len(),
        loses.len(),
        if loses.is_empty() { String::new() } else { format!(" Worse: {}.", loses.join("; ")) },
        if beats.len() == total && total > 0 { " So yes: it beats every weighting on every quantity." } else { "" }
    );
}

/// The Markdown text (deterministic for the same inputs).
pub fn markdown(r: &SweepResults, p: &Published) -> String {
    let paper = paper_gap(p);
    let mut o = String::new();
    let _ = writeln!(o, "# The solver sweep: does the study's answer hang on one solver's stopping point?\n");
    let _ = writeln!(
        o,
        "All numbers are on the digital twin, a synthetic stand-in for the paper's human subjects ({} subjects, \
         {} weight draws per subject and digit, the same draws in every configuration). Generated by \
         `exocal solver-sweep-report` from `reports/solver_sweep.json` (`make solver-sweep`, sweep file \
         `pipelines/{}.toml`). \"Minimum\" is the reference solve: {}.\n",
        r.subjects.len(),
        r.draws,
        r.sweep,
        r.reference
    );
    let _ = writeln!(o, "## Conclusion\n");
    let _ = writeln!(o, "{}", conclusion(r, &paper));
    let _ = writeln!(o, "## Configurations and where their solvers stopped\n");
    let _ = writeln!(
        o,
        "Stopped short: the stop's cost more than 1 % above the minimum's. Fraction to the minimum: the median over \
         draws of how far along the free direction (index x2 − x3, thumb x1 + x2) the stop lies, from the nominal links \
         (0) to the minimum (1); where the minimum is not finite, to where the reference solve ended (the finite-minimum \
         median in brackets, — when no minimum is finite).\n"
    );
    let _ = writeln!(
        o,
        "| configuration | solver | line search | optimality tol. | evaluations | gradient | prior | normalisation | \
         stopped short index / thumb | fraction to minimum index / thumb | thumb minima not finite |"
    );
    let _ = writeln!(o, "|---|---|---|---|---|---|---|---|---|---|---|");
    for c in &r.configurations {
        let g = |m: &std::collections::BTreeMap<Digit, f64>, d: Digit| m.get(&d).copied().unwrap_or(f64::NAN);
        let ff = |d: Digit| opt(c.median_fraction_to_finite_minimum.get(&d).copied().flatten(), |v| fmt_num(v, 2));
        let _ = writeln!(
            o,
            "| `{}` | {} | {} | {} | {} | {} | {} | {} | {} % / {} % | {} ({}) / {} ({}) | {} % |",
            c.name,
            c.solver,
            c.line_search.map_or("—", LineSearchKind::as_str),
            opt(c.optimality_tolerance, |v| format!("{v:e}")),
            budget(c),
            c.gradient.map_or("—", GradientSource::as_str),
            if c.prior { "yes" } else { "no" },
            c.normalisation,
            fmt_num(100.0 * g(&c.stopped_short_fraction, Digit::Index), 0),
            fmt_num(100.0 * g(&c.stopped_short_fraction, Digit::Thumb), 0),
            fmt_num(g(&c.median_fraction_to_minimum, Digit::Index), 2),
            ff(Digit::Index),
            fmt_num(g(&c.median_fraction_to_minimum, Digit::Thumb), 2),
            ff(Digit::Thumb),
            fmt_num(100.0 * g(&c.min_not_finite_fraction, Digit::Thumb), 0),
        );
    }
    let _ = writeln!(o);
    for c in &r.configurations {
        let _ = writeln!(o, "- `{}`: {}.", c.name, c.description);
    }
    let _ = writeln!(o, "\n## Table II Avg row: Opt − Even (percentage points; positive = optimal weights better)\n");
    let _ = writeln!(o, "| configuration | {} |", Metric::ALL.map(|m| m.label()).join(" | "));
    let _ = writeln!(o, "|---{}|", "|---".repeat(6));
    for c in &r.configurations {
        let v: Vec<String> = Metric::ALL.iter().map(|&m| fmt_num(avg_gap_pp(c, m), 1)).collect();
        let _ = writeln!(o, "| `{}` | {} |", c.name, v.join(" | "));
    }
    let v: Vec<String> = Metric::ALL.iter().map(|&m| fmt_num(paper.get(m), 1)).collect();
    let _ = writeln!(o, "| paper (published Table II) | {} |", v.join(" | "));
    for (title, at_min) in
        [("where each solver stopped", false), ("both weightings solved to the minimum of the same cost", true)]
    {
        let _ = writeln!(
            o,
            "\n## Opt − Even per subject, {title} (deg or mm; mean [95 % interval] Wilcoxon p (subjects optimal better/n))\n"
        );
        let _ = writeln!(o, "| configuration | {} |", Metric::ALL.map(|m| m.label()).join(" | "));
        let _ = writeln!(o, "|---{}|", "|---".repeat(6));
        for c in &r.configurations {
            let by = if at_min { &c.opt_minus_even_at_minimum } else { &c.opt_minus_even };
            let v: Vec<String> = Metric::ALL.iter().map(|m| by.get(m).map_or("—".into(), |d| cell(d, 2))).collect();
            let _ = writeln!(o, "| `{}` | {} |", c.name, v.join(" | "));
        }
    }
    let _ = writeln!(
        o,
        "\n## The prior's even weights against every weighting without it (deg or mm; prior − other, negative = prior better)\n"
    );
    let _ = writeln!(o, "| prior (even) vs optimal of | {} |", Metric::ALL.map(|m| m.label()).join(" | "));
    let _ = writeln!(o, "|---{}|", "|---".repeat(6));
    for v in &r.prior_versus_weightings {
        let cells: Vec<String> = Metric::ALL
            .iter()
            .map(|m| {
                v.by_metric.get(m).map_or("—".into(), |d| {
                    format!(
                        "{} [{}, {}] p {}{}",
                        fmt_num(d.mean_diff, 2),
                        fmt_num(d.ci95[0], 2),
                        fmt_num(d.ci95[1], 2),
                        fmt_num(d.wilcoxon_p, 3),
                        if d.resolved { " **resolved**" } else { "" }
                    )
                })
            })
            .collect();
        let _ = writeln!(o, "| `{}` vs `{}` | {} |", v.prior, v.against, cells.join(" | "));
    }
    let _ = writeln!(
        o,
        "\n![Opt − Even against the fraction to the minimum](figures/solver_sweep.svg)\n\n\
         *Figure: Opt − Even of the Avg row (percentage points, positive = optimal weights better) against the median \
         fraction of the way from the nominal links to the minimum each configuration's solver went (0 = stopped at \
         the nominal links, 1 = at the minimum), one marker per configuration, one panel per quantity; the dashed \
         black line is the paper's gap, the dotted grey line zero. Configurations whose solves end at the same links \
         draw one marker over another (the tables above list each). Where the thumb's minimum is not finite the \
         fraction is measured to where the reference solve ended, far out along x1 + x2, so any finite stop sits \
         near 0. Twin cohort (synthetic subjects).*"
    );
    o
}

/// The figure (module documentation).
pub fn figure(r: &SweepResults, p: &Published) -> Figure {
    let paper = paper_gap(p);
    let style = |i: usize| if i < 8 { LineStyle::MarkersOnly } else { LineStyle::RingsOnly };
    let xs: Vec<f64> = r
        .configurations
        .iter()
        .flat_map(|c| c.median_fraction_to_minimum.values().copied())
        .filter(|v| v.is_finite())
        .collect();
    let (lo, hi) = xs.iter().fold((0.0f64, 1.0f64), |(a, b), v| (a.min(*v), b.max(*v)));
    let x_range = (lo - 0.05 * (hi - lo), hi + 0.05 * (hi - lo));
    let panels = Metric::ALL
        .iter()
        .map(|&m| {
            let mut panel = Panel::new(
                m.label(),
                format!("Median fraction to the minimum, {} (0 nominal, 1 minimum)", m.digit()),
                "Opt − Even, Avg row (points)",
            );
            panel.legend = false;
            panel.x_range = Some(x_range);
            for (i, c) in r.configurations.iter().enumerate() {
                let x = c.median_fraction_to_minimum.get(&m.digit()).copied().unwrap_or(f64::NAN);
                panel =
                    panel.with(Series::line(&c.name, vec![(x, avg_gap_pp(c, m))], palette(i)).style(style(i)).width(3));
            }
            panel = panel.with(
                Series::line("paper's gap", vec![(x_range.0, paper.get(m)), (x_range.1, paper.get(m))], palette(7))
                    .dashed(),
            );
            panel.with(
                Series::line("zero", vec![(x_range.0, 0.0), (x_range.1, 0.0)], crate::plot::RGBColor(150, 150, 150))
                    .dotted()
                    .width(1),
            )
        })
        .collect();
    let mut fig = Figure::new(
        "Opt − Even against how far each solver went towards its minimum (twin, synthetic subjects)",
        panels,
        3,
    );
    fig.panel_size = (620, 460);
    fig.legend = r
        .configurations
        .iter()
        .enumerate()
        .map(|(i, c)| LegendEntry { label: c.name.clone(), color: palette(i), style: style(i), width: 3 })
        .chain([
            LegendEntry { label: "paper's gap".into(), color: palette(7), style: LineStyle::Dashed, width: 2 },
            LegendEntry {
                label: "zero".into(),
                color: crate::plot::RGBColor(150, 150, 150),
                style: LineStyle::Dotted,
                width: 1,
            },
        ])
        .collect();
    fig
}

/// `exocal solver-sweep-report`: `solver_sweep.md` and `figures/solver_sweep.{svg,png}` in `out`.
pub fn run(sweep: &Path, published: &Path, out: &Path) -> Result<Vec<PathBuf>> {
    let r = SweepResults::load(sweep)?;
    if r.configurations.is_empty() {
        return Err(Error::bad_input(sweep, "configurations is empty"));
    }
    let p = Published::load(published)?;
    let fig_dir = out.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| Error::io(&fig_dir, e))?;
    let mut files = crate::plot::save_figure(&figure(&r, &p), &fig_dir.join("solver_sweep"))?;
    let md = out.join("solver_sweep.md");
    crate::files::write_atomic(&md, markdown(&r, &p).as_bytes())?;
    files.push(md);
    Ok(files)
}
