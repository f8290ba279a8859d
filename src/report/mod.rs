//! `exocal report` (SPEC.md §4, §6, §7): every table and figure of the study, drawn from
//! `reports/summary.json` ([`Summary`], whose schema the study owns in [`crate::study::summary`]; this module reads it and draws it) and
//! `reports/sensitivity.json`, with the paper's published numbers
//! (`pipelines/paper-published.toml`, [`published`]) beside ours, gathered in one
//! self-contained `reports/index.html`.
//!
//! Files written under the output folder (all atomically; same summary → byte-identical
//! tables and HTML):
//! - `table2.{md,csv,tex}`: Table II (Even, Opt.) with the Avg row of cohort means;
//! - `table2_vs_paper.{md,csv,tex}`: the same beside the paper's published entries;
//! - `table2_loso.{md,csv}`: in-sample Opt. beside leave-one-subject-out;
//! - `cohort_mae.{md,csv}`, `mae_subjects.csv`: absolute MAEs;
//! - `paper_claims.md`: numbers the paper's text states, beside ours;
//! - `identifiability.md`, `sync.{md,csv}`;
//! - (separately, `exocal paper-exact-report`, [`paper_exact`]) `paper_exact.md`: the
//!   paper's configuration beside ours;
//! - `figures/*.svg|png` ([`figures`]) and `index.html` ([`html`]).

pub mod figures;
pub mod html;
pub mod paper_exact;
pub mod published;
pub mod tables;

pub use crate::study::summary::Summary;
pub use published::Published;

use crate::error::Result;
use crate::sensitivity::Sensitivity;
use crate::util::write_atomic;
use std::path::{Path, PathBuf};
use tables::Table;

/// Which formats a table is written in.
#[derive(Clone, Copy)]
struct Formats {
    md: bool,
    csv: bool,
    tex: bool,
}

const ALL: Formats = Formats { md: true, csv: true, tex: true };
const MD_CSV: Formats = Formats { md: true, csv: true, tex: false };
const MD: Formats = Formats { md: true, csv: false, tex: false };
const CSV: Formats = Formats { md: false, csv: true, tex: false };

fn write_table(out_dir: &Path, stem: &str, t: &Table, f: Formats, written: &mut Vec<PathBuf>) -> Result<Vec<String>> {
    let mut names = Vec::new();
    let mut put = |ext: &str, text: String| -> Result<()> {
        let name = format!("{stem}.{ext}");
        let path = out_dir.join(&name);
        write_atomic(&path, text.as_bytes())?;
        written.push(path);
        names.push(name);
        Ok(())
    };
    if f.md {
        put("md", format!("# {}\n\n{}", t.title, t.to_markdown()))?;
    }
    if f.csv {
        put("csv", t.to_csv())?;
    }
    if f.tex {
        put("tex", t.to_latex())?;
    }
    Ok(names)
}

/// `exocal report --summary FILE --sensitivity FILE --published FILE --out DIR`: write
/// every table, figure and `index.html` under `out_dir`; returns the files written, in
/// writing order. Inputs are read and checked before anything is written.
pub fn run(summary: &Path, sensitivity: &Path, out_dir: &Path, published: &Path) -> Result<Vec<PathBuf>> {
    let s = Summary::load(summary)?;
    let sens: Sensitivity = crate::util::load_json(sensitivity)?;
    let paper = Published::load(published)?;
    let mut written = Vec::new();

    let t2 = tables::table2(&s);
    let t2p = tables::table2_vs_paper(&s, &paper);
    let claims = tables::claims(&s, &paper, published)?;
    let loso = tables::table2_loso(&s);
    let cohort = tables::cohort_mae(&s);
    let ident = tables::identifiability(&s);
    let sync = tables::sync(&s);
    let long = tables::mae_long(&s);

    let f_t2 = write_table(out_dir, "table2", &t2, ALL, &mut written)?;
    let f_t2p = write_table(out_dir, "table2_vs_paper", &t2p, ALL, &mut written)?;
    let f_claims = write_table(out_dir, "paper_claims", &claims, MD, &mut written)?;
    let f_loso = write_table(out_dir, "table2_loso", &loso, MD_CSV, &mut written)?;
    let mut f_cohort = write_table(out_dir, "cohort_mae", &cohort, MD_CSV, &mut written)?;
    f_cohort.extend(write_table(out_dir, "mae_subjects", &long, CSV, &mut written)?);
    let f_ident = write_table(out_dir, "identifiability", &ident, MD, &mut written)?;
    // The twin self-check (reports/twin_check.md from `exocal twin-check`), when present.
    let twin = summary.with_file_name("twin_check.md");
    if let Ok(section) = std::fs::read_to_string(&twin) {
        let path = out_dir.join("identifiability.md");
        let text = format!("# {}\n\n{}{}", ident.title, ident.to_markdown(), section);
        write_atomic(&path, text.as_bytes())?;
    }
    let f_sync = write_table(out_dir, "sync", &sync, MD_CSV, &mut written)?;

    let figs = figures::write_all(&s, summary, &sens, &out_dir.join("figures"))?;
    written.extend(figs.iter().flat_map(|f| f.files.iter().cloned()));

    let sections = vec![
        html::TableSection {
            id: "table2",
            heading: "Table II: MAE change relative to uncalibrated (%)".into(),
            text: "Per subject hand length and width and the percent change of MAE with even-weighted (Even) and optimal-weighted (Opt.) calibration; Avg = percent change of the cohort-mean MAEs with the cohort-mean hand size.".into(),
            table: &t2,
            files: f_t2,
        },
        html::TableSection {
            id: "table2_vs_paper",
            heading: "Table II beside the paper's published values".into(),
            text: format!("Ours and the paper's ({}) side by side. The paper's Avg hand length (17.6 cm) is not the mean of its rows (17.9 cm); ours is computed.", paper.source),
            table: &t2p,
            files: f_t2p,
        },
        html::TableSection {
            id: "paper_claims",
            heading: "Numbers in the paper's text".into(),
            text: "Averages the paper states in its text, beside ours.".into(),
            table: &claims,
            files: f_claims,
        },
        html::TableSection {
            id: "table2_loso",
            heading: "In-sample vs leave-one-subject-out weights (%)".into(),
            text: "Beyond the paper: the in-sample Opt. column uses the mean of all subjects' optimal weights, including the subject's own; LOSO uses the mean of the other subjects' optima.".into(),
            table: &loso,
            files: f_loso,
        },
        html::TableSection {
            id: "cohort_mae",
            heading: "Cohort-mean absolute MAE per method".into(),
            text: "Mean and standard deviation over subjects of the per-subject MAE (joints deg, tips mm).".into(),
            table: &cohort,
            files: f_cohort,
        },
        html::TableSection {
            id: "identifiability",
            heading: "Identifiability of the virtual links".into(),
            text: "At each subject's optimal-weight calibration: singular values and condition number of the weighted data Jacobian, near-null directions (what the protocol cannot determine), strongly correlated link pairs, standard errors (SPEC §3).".into(),
            table: &ident,
            files: f_ident,
        },
        html::TableSection {
            id: "sync",
            heading: "Synchronisation".into(),
            text: "Per trial: offset = mocap start minus exo start, method (ttl, xcorr or none) and its quality figure.".into(),
            table: &sync,
            files: f_sync,
        },
    ];
    let page = html::page(&s, &sections, &figs, &data_links(summary, sensitivity, out_dir));
    let index = out_dir.join("index.html");
    write_atomic(&index, page.as_bytes())?;
    written.push(index);
    Ok(written)
}

/// The data files the page can link to: a file is linked (by its name) only where it
/// sits in `out_dir`, so every link of the page resolves.
fn data_links(summary: &Path, sensitivity: &Path, out_dir: &Path) -> Vec<(String, String)> {
    [summary, sensitivity]
        .iter()
        .map(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let inside = match (p.canonicalize(), out_dir.join(&name).canonicalize()) {
                (Ok(a), Ok(b)) => a == b,
                _ => false,
            };
            (p.display().to_string(), if inside { name } else { String::new() })
        })
        .collect()
}

#[cfg(test)]
mod tests;
