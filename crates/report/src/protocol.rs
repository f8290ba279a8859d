//! `reports/protocol.{json,md}` and `reports/figures/protocol_design.{svg,png}`
//! (docs/protocol.md §3.3): the extended protocol's study ([`crate::study::protocol_design`])
//! written for a reader, every difference judged by the study's one rule (resolved only when
//! the 95 % CI excludes 0 and Wilcoxon p < 0.05; otherwise a tie). Synthetic twin subjects.

use crate::error::Result;
use crate::model::Digit;

use crate::plot::{palette, save_bars, BarChart, BarGroup, Corner};
use crate::study::metrics::Metric;
use crate::study::protocol_design::{run_extended, ExtendedArgs, ExtendedMethod, ExtendedStudy, DIGITS};
use crate::study::statistics::resolved;
use std::fmt::Write;
use std::path::Path;

fn f(v: Option<f64>, p: usize) -> String {
    v.filter(|v| v.is_finite()).map(|v| format!("{v:.p$}")).unwrap_or_else(|| "—".into())
}

/// What the extended protocol measures on the twin against the paper protocol, one line
/// each: the free directions' standard errors without a prior, the index PIP MAE and the
/// quantity that changes most for the worse.
pub fn measured(s: &ExtendedStudy) -> Vec<String> {
    let r = &s.results;
    let se = |d| r.free_direction_se_mm.extended_no_prior.get(d);
    let paper = |d| r.free_direction_se_mm.paper_no_prior.get(d);
    let c = &r.comparison;
    let pip = &c[&Metric::IndexPip];
    let pip_cut = 100.0 * (pip.paper_opt - pip.extended_opt) / pip.paper_opt;
    let mut out = vec![
        format!(
            "index free-direction SE without a prior: {} mm (paper protocol {} mm)",
            f(se(Digit::Index), 2),
            f(paper(Digit::Index), 2)
        ),
        format!(
            "thumb free-direction SE without a prior: {} mm (paper protocol {} mm)",
            f(se(Digit::Thumb), 2),
            f(paper(Digit::Thumb), 2)
        ),
        format!(
            "index PIP MAE against the paper protocol's Opt.: {:.2}° vs {:.2}° ({pip_cut:+.1} % lower)",
            pip.extended_opt, pip.paper_opt
        ),
    ];
    let worst = Metric::ALL
        .iter()
        .map(|m| (m.key(), c[m].extended_opt - c[m].paper_opt))
        .fold(("", f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    out.push(format!("the quantity that changes most for the worse: {} {:+.2}", worst.0, worst.1));
    out
}

/// `reports/protocol.md`: the candidates ranked by information, per subject, the extended
/// protocol on the twin and the targets, one section each.
pub fn markdown(s: &ExtendedStudy) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "# Beyond the paper: a calibration protocol that leaves no link free\n");
    let _ = writeln!(
        o,
        "All numbers are from the digital twin (docs/twin.md), a synthetic stand-in for human subjects: 7 simulated wearers. \
The new phases' twin model was pre-registered in docs/twin.md §5.8 before any of these results was computed. \
Method: docs/protocol.md §3.3; `make extended`.\n"
    );
    candidates_section(&mut o, s);
    per_subject_section(&mut o, s);
    extended_section(&mut o, s);
    targets_section(&mut o, s);
    o
}

/// The candidates ranked by information (exo data only), the choice and the design figure.
fn candidates_section(o: &mut String, s: &ExtendedStudy) {
    let r = &s.results;
    let _ = writeln!(o, "## Candidates, ranked by information (exo data only, no motion capture)\n");
    let _ = writeln!(
        o,
        "Cohort means over the subjects of: the standard error along the paper protocol's free direction without any prior \
(index {}, thumb {} on S1), and the smallest singular value of the stacked weighted data Jacobian, with each candidate's \
planned motion added to the recorded paper phases at the paper calibration (even weights). A digit a candidate does not move keeps the paper protocol's value. \
The pinch couples both digits' links through the device's base transform (`[base_frames]` of the device file) with the errors pre-registered in docs/twin.md §5.8.1; \
its SE is along each digit's free direction of the stacked 14-link problem and its σ_min that of the digit's Schur complement (the information the other digit's links cannot take up); \
`—`: not computed (the device file has no base transform).\n",
        s.subjects.first().and_then(|x| x.designs.first()).map(|d| d.free_direction.as_str()).unwrap_or("?"),
        s.subjects.first().and_then(|x| x.designs.get(1)).map(|d| d.free_direction.as_str()).unwrap_or("?"),
    );
    let _ = writeln!(
        o,
        "| candidate | digits | index SE (mm) | thumb SE (mm) | index σ_min (rad/mm) | thumb σ_min (rad/mm) |"
    );
    let _ = writeln!(o, "|---|---|---:|---:|---:|---:|");
    let paper = &r.free_direction_se_mm.paper_no_prior;
    let _ = writeln!(o, "| paper (φ1 + φ2 only) | — | {} | {} | | |", f(paper.index, 2), f(paper.thumb, 2));
    for c in &r.candidates {
        let _ = writeln!(
            o,
            "| {} | {} | {} | {} | {} | {} |",
            c.name,
            c.digits.iter().map(|d| d.as_str()).collect::<Vec<_>>().join(", "),
            f(c.free_direction_se_mm.index, 2),
            f(c.free_direction_se_mm.thumb, 2),
            c.min_singular_value.index.map(|v| format!("{v:.3e}")).unwrap_or_else(|| "—".into()),
            c.min_singular_value.thumb.map(|v| format!("{v:.3e}")).unwrap_or_else(|| "—".into()),
        );
    }
    let _ =
        writeln!(o, "\nChosen (per digit, the smallest cohort-mean free-direction SE): **{}**.\n", r.chosen.join(", "));
    let fallback: Vec<String> = s
        .calibrated_with
        .iter()
        .filter(|(_, c)| !r.chosen.contains(c))
        .map(|(d, c)| format!("the {d} with {c}"))
        .collect();
    if !fallback.is_empty() {
        let _ = writeln!(
            o,
            "The pinch has no calibration terms yet (its rows couple both digits' links, and the extended calibration solves each digit on its own), \
so the study below calibrates {}: the best single-digit candidate.\n",
            fallback.join(" and ")
        );
    }
    let _ = writeln!(o, "![Free-direction standard error per candidate](figures/protocol_design.svg)\n");
    let _ = writeln!(
        o,
        "*The figure shows, per candidate phase and digit, the cohort-mean standard error along the paper protocol's free direction without a prior (log scale, mm); lower is better-determined. Synthetic twin subjects.*\n"
    );
}

/// Per subject: the free-direction SE of the paper protocol and of each candidate.
fn per_subject_section(o: &mut String, s: &ExtendedStudy) {
    let _ = writeln!(
        o,
        "Per subject (free-direction SE without prior, mm; correlated pairs |r| > 0.95 with the candidate added):\n"
    );
    let _ = writeln!(o, "| subject | digit | paper | candidates | pairs |");
    let _ = writeln!(o, "|---|---|---:|---|---|");
    for x in &s.subjects {
        for d in &x.designs {
            let paper = d.designs.first().and_then(|p| p.free_direction_se_mm);
            let cands: Vec<String> =
                d.designs.iter().skip(1).map(|p| format!("{} {}", p.phases, f(p.free_direction_se_mm, 2))).collect();
            let pairs: Vec<String> = d
                .designs
                .iter()
                .skip(1)
                .flat_map(|p| {
                    p.correlated_pairs
                        .iter()
                        .map(move |c| format!("{}: {}–{} ({:.3})", p.phases, c.a, c.b, c.correlation))
                })
                .collect();
            let _ = writeln!(
                o,
                "| {} | {} | {} | {} | {} |",
                x.subject,
                d.digit,
                f(paper, 1),
                cands.join("; "),
                if pairs.is_empty() { "none".into() } else { pairs.join("; ") }
            );
        }
    }
}

/// The extended protocol on the twin: its SE, weights and MAEs against the paper's.
fn extended_section(o: &mut String, s: &ExtendedStudy) {
    let r = &s.results;
    let paper = &r.free_direction_se_mm.paper_no_prior;
    let _ = writeln!(o, "\n## The extended protocol on the twin\n");
    let ex = &r.free_direction_se_mm.extended_no_prior;
    let _ = writeln!(
        o,
        "Free-direction standard error without any prior, cohort mean, with the chosen phases as recorded by the twin: index {} mm (paper protocol {} mm), thumb {} mm (paper {} mm).\n",
        f(ex.index, 2),
        f(paper.index, 1),
        f(ex.thumb, 2),
        f(paper.thumb, 1)
    );
    let _ = writeln!(o, "Averaged optimal weights of the extended protocol (search with the prior):\n");
    for (d, (names, w)) in &s.weights {
        let items: Vec<String> = names.iter().zip(w).map(|(n, v)| format!("{n} {v:.2}")).collect();
        let _ = writeln!(o, "- {d}: {}", items.join(", "));
    }
    let _ = writeln!(
        o,
        "\nCohort-mean MAE (deg | mm); Δ = extended Opt. − paper Opt. per subject (negative: extended better), 95 % subject-bootstrap CI, Wilcoxon signed-rank p; **resolved** only if the CI excludes 0 and p < 0.05, otherwise a tie.\n"
    );
    let _ = writeln!(o, "| metric | paper Opt. | extended Opt. | extended Even | extended Opt., no prior | Δ | 95 % CI | Wilcoxon p | n | verdict |");
    let _ = writeln!(o, "|---|---:|---:|---:|---:|---:|---|---:|---:|---|");
    for m in Metric::ALL {
        let c = &r.comparison[&m];
        let np = s.subjects.iter().map(|x| x.mae[&ExtendedMethod::ExtendedOptNoPrior][&m]).sum::<f64>()
            / s.subjects.len().max(1) as f64;
        let verdict = if resolved(c.ci95, c.wilcoxon_p) {
            if c.mean_diff < 0.0 {
                "extended better"
            } else {
                "paper better"
            }
        } else {
            "tie"
        };
        let _ = writeln!(
            o,
            "| {m} | {:.2} | {:.2} | {:.2} | {np:.2} | {:+.2} | [{:+.2}, {:+.2}] | {:.3} | {} | {verdict} |",
            c.paper_opt, c.extended_opt, c.extended_even, c.mean_diff, c.ci95[0], c.ci95[1], c.wilcoxon_p, c.n
        );
    }
}

/// What the extended protocol changes on the twin, and what the study's rule makes of it.
fn targets_section(o: &mut String, s: &ExtendedStudy) {
    let _ = writeln!(o, "\n## What the extended protocol changes on the twin\n");
    for line in measured(s) {
        let _ = writeln!(o, "- {line}");
    }
    let _ = writeln!(
        o,
        "\nWith 7 subjects the smallest two-sided Wilcoxon p is 0.016, so a difference can be resolved only if every or nearly every subject agrees in sign. \
A change of the cohort mean that is a tie under the one rule is reported as a tie. These are twin results: they say the extended protocol determines \
the links in the twin's world with its stated errors, not how it performs on human hands."
    );
}

/// The design figure: per candidate and digit the cohort-mean free-direction SE (log10 mm).
fn figure(s: &ExtendedStudy, out: &Path) -> Result<()> {
    let r = &s.results;
    let mut cats = vec!["paper".to_string()];
    let mut rows = vec![r.free_direction_se_mm.paper_no_prior.clone()];
    for c in &r.candidates {
        cats.push(c.name.clone());
        rows.push(c.free_direction_se_mm.clone());
    }
    let groups = DIGITS
        .iter()
        .enumerate()
        .map(|(k, d)| BarGroup {
            label: (*d).to_string(),
            values: rows.iter().map(|p| p.get(*d).map(f64::log10).unwrap_or(f64::NAN)).collect(),
            errors: None,
            color: palette(k),
        })
        .collect();
    let mut chart = BarChart::new(
        "Free-direction standard error without a prior, per protocol (twin, synthetic subjects)",
        "log10 of SE (SE in mm)",
        cats,
        groups,
    );
    chart.legend_at = Corner::UpperRight;
    let fig = out.join("figures");
    std::fs::create_dir_all(&fig).map_err(|e| crate::error::Error::io(&fig, e))?;
    save_bars(&chart, &fig.join("protocol_design"))?;
    Ok(())
}

/// `exocal extended`: run the study and write `protocol.json`, `protocol.md` and the figure
/// into `out`; returns the measured lines for the terminal.
pub fn run(args: &ExtendedArgs<'_>, out: &Path) -> Result<Vec<String>> {
    let s = run_extended(args)?;
    std::fs::create_dir_all(out).map_err(|e| crate::error::Error::io(out, e))?;
    figure(&s, out)?;
    crate::files::write_json(&out.join("protocol.json"), &s.results)?;
    crate::files::write_atomic(&out.join("protocol.md"), markdown(&s).as_bytes())?;
    Ok(measured(&s))
}

/// The `index.html` section's table from `protocol.json` (cohort-mean MAE per metric, the
/// paired difference and the verdict under the one rule).
pub fn comparison_table(r: &crate::study::protocol_design::ProtocolResults) -> crate::tables::ReportTable {
    use crate::tables::{Cell, Column, ReportTable};
    let rows = Metric::ALL
        .iter()
        .filter_map(|m| r.comparison.get(m).map(|c| (m, c)))
        .map(|(m, c)| {
            let verdict = if !resolved(c.ci95, c.wilcoxon_p) {
                "tie"
            } else if c.mean_diff < 0.0 {
                "extended better"
            } else {
                "paper better"
            };
            vec![
                Cell::from(m.key()),
                Cell::from(c.paper_opt),
                Cell::from(c.extended_opt),
                Cell::from(c.extended_even),
                Cell::from(c.mean_diff),
                Cell::from(format!("[{:+.2}, {:+.2}]", c.ci95[0], c.ci95[1])),
                Cell::from(c.wilcoxon_p),
                Cell::from(verdict),
            ]
        })
        .collect();
    ReportTable {
        title: format!(
            "Extended protocol ({}) vs the paper protocol, Opt. weights (twin, synthetic subjects)",
            r.chosen.join(" + ")
        ),
        columns: vec![
            Column::text("metric", "metric"),
            Column::num("paper Opt.", "paper_opt", 2),
            Column::num("extended Opt.", "extended_opt", 2),
            Column::num("extended Even", "extended_even", 2),
            Column::num("Δ (ext − paper)", "mean_diff", 2),
            Column::text("95 % CI", "ci95"),
            Column::num("Wilcoxon p", "wilcoxon_p", 3),
            Column::text("verdict", "verdict"),
        ],
        rows,
        footer: vec![],
    }
}
