//! `exocal report` (docs/protocol.md §4, docs/formats.md §6, §7): every table and figure of the study, drawn from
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
//! - beyond the paper, [`adaptive`]: `adaptive_mae.{md,csv}` (Adaptive vs Opt. per subject),
//!   `adaptive_guard.{md,csv}` (per trial, when the filter followed and why it held) and
//!   `adaptive_observability.{md,csv}` (which links the redundant residuals determine);
//! - `statistics`, `table2_avg_ci`, `baselines`, `mae_motion`, `frames_not_closed`
//!   (`.md`, `.csv`; [`uncertainty`]): what the study can claim;
//! - (separately, `exocal paper-exact-report`, [`paper_exact`]) `paper_exact.md`: the
//!   paper's configuration beside ours;
//! - `figures/*.svg|png` ([`figures`]) and `index.html` ([`html`]).

pub mod adaptive;
pub mod figures;
pub mod html;
pub mod paper_exact;
pub mod protocol;
pub mod published;
pub mod solver_sweep;
pub mod tables;
pub mod uncertainty;
pub mod variants;

use crate::error::Result;
use crate::files::write_atomic;
use crate::stages::sensitivity::Sensitivity;
use crate::study::summary::Summary;
use published::Published;
use std::path::{Path, PathBuf};
use tables::ReportTable;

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

fn write_table(
    out_dir: &Path,
    stem: &str,
    t: &ReportTable,
    f: Formats,
    written: &mut Vec<PathBuf>,
) -> Result<Vec<String>> {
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

/// `exocal report --summary FILE [--sensitivity FILE] [--published FILE] --out DIR`:
/// write every table, figure and `index.html` under `out_dir`; returns the files
/// written, in writing order. Inputs are read and checked before anything is written.
/// Without a sensitivity analysis the Fig. 4 section is omitted, without the paper's
/// published numbers the comparison tables are; the page says so.
pub fn run(
    summary: &Path,
    sensitivity: Option<&Path>,
    out_dir: &Path,
    published: Option<&Path>,
) -> Result<Vec<PathBuf>> {
    let s = Summary::load(summary)?;
    let sens: Option<Sensitivity> = sensitivity.map(crate::files::load_json).transpose()?;
    let paper = published.map(Published::load).transpose()?;
    let mut notes = Vec::new();
    if sens.is_none() {
        notes.push("No sensitivity analysis was given (exocal sensitivity → --sensitivity FILE): the Fig. 4 section is omitted.".to_string());
    }
    if paper.is_none() {
        notes.push("No published numbers were given (--published FILE, e.g. pipelines/paper-published.toml): the comparisons with the paper are omitted.".to_string());
    }
    let mut written = Vec::new();

    let t2 = tables::table2(&s);
    let t2p = paper.as_ref().map(|paper| tables::table2_vs_paper(&s, paper));
    let claims = match (&paper, published) {
        (Some(paper), Some(path)) => Some(tables::claims(&s, paper, path)?),
        _ => None,
    };
    let loso = tables::table2_loso(&s);
    let cohort = tables::cohort_mae(&s);
    let ident = tables::identifiability(&s);
    let sync = tables::sync(&s);
    let long = tables::mae_long(&s);
    let adapt_obs = adaptive::observability(&s);
    let adapt_mae = adaptive::mae(&s);
    let adapt_guard = adaptive::guard(&s);

    let f_t2 = write_table(out_dir, "table2", &t2, ALL, &mut written)?;
    let f_t2p = match &t2p {
        Some(t) => write_table(out_dir, "table2_vs_paper", t, ALL, &mut written)?,
        None => Vec::new(),
    };
    let f_claims = match &claims {
        Some(t) => write_table(out_dir, "paper_claims", t, MD, &mut written)?,
        None => Vec::new(),
    };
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
    let f_adapt_obs = write_table(out_dir, "adaptive_observability", &adapt_obs, MD_CSV, &mut written)?;
    let f_adapt_mae = write_table(out_dir, "adaptive_mae", &adapt_mae, MD_CSV, &mut written)?;
    let f_adapt_guard = write_table(out_dir, "adaptive_guard", &adapt_guard, MD_CSV, &mut written)?;
    let no_slip_path = crate::study::variants::beside(summary, "adaptive_no_slippage.json");
    let no_slip = if no_slip_path.is_file() {
        Some(adaptive::no_slippage(&crate::study::variants::load_no_slippage(&no_slip_path)?))
    } else {
        None
    };
    let f_no_slip = match &no_slip {
        Some(t) => write_table(out_dir, "adaptive_no_slippage", t, MD_CSV, &mut written)?,
        None => Vec::new(),
    };
    let stats = uncertainty::statistics(&s);
    let avg_ci = paper.as_ref().map(|p| uncertainty::avg_ci(&s, p));
    let baselines = uncertainty::baselines(&s);
    let motion = uncertainty::mae_motion(&s);
    let not_closed = uncertainty::frames_not_closed(&s);
    let f_stats = write_table(out_dir, "statistics", &stats, MD_CSV, &mut written)?;
    let f_avg_ci = match &avg_ci {
        Some(t) => write_table(out_dir, "table2_avg_ci", t, MD_CSV, &mut written)?,
        None => Vec::new(),
    };
    let f_baselines = write_table(out_dir, "baselines", &baselines, MD_CSV, &mut written)?;
    let f_motion = write_table(out_dir, "mae_motion", &motion, MD_CSV, &mut written)?;
    let f_not_closed = write_table(out_dir, "frames_not_closed", &not_closed, MD_CSV, &mut written)?;

    let mut figs = figures::write_all(&s, summary, sens.as_ref(), &out_dir.join("figures"), &mut notes)?;
    if let Some(p) = &paper {
        figs.extend(variants::write_figures(summary, p, &out_dir.join("figures"))?);
    }
    let cohorts_path = crate::study::variants::beside(summary, "cohorts.json");
    let cohorts = match &paper {
        Some(p) if cohorts_path.is_file() => {
            Some(variants::cohorts_table(&crate::study::variants::load_cohorts(&cohorts_path)?, p))
        }
        _ => None,
    };
    let budget_path = crate::study::variants::beside(summary, "error_budget.json");
    let budget = if budget_path.is_file() {
        Some(variants::budget_table(&crate::study::variants::load_error_budget(&budget_path)?))
    } else {
        None
    };
    let f_cohorts = match &cohorts {
        Some(t) => write_table(out_dir, "cohorts", t, MD_CSV, &mut written)?,
        None => Vec::new(),
    };
    let f_budget = match &budget {
        Some(t) => write_table(out_dir, "error_budget", t, MD_CSV, &mut written)?,
        None => Vec::new(),
    };
    written.extend(figs.iter().flat_map(|f| f.files.iter().cloned()));

    let mut sections = vec![
        html::TableSection {
            id: "table2",
            heading: "Table II: MAE change relative to uncalibrated (%)".into(),
            text: "Per subject hand length and width and the percent change of MAE with even-weighted (Even) and optimal-weighted (Opt.) calibration; Avg = percent change of the cohort-mean MAEs with the cohort-mean hand size.".into(),
            table: &t2,
            files: f_t2,
        },
        html::TableSection {
            id: "frames_not_closed",
            heading: "Frames that do not close".into(),
            text: "Beside Table II: per subject and method, the scored frames whose linkage does not close; the model clamps them and they are scored as they are, which inflates mostly the uncalibrated baseline.".into(),
            table: &not_closed,
            files: f_not_closed,
        },
        html::TableSection {
            id: "statistics",
            heading: "Does weight optimisation matter? Paired comparisons".into(),
            text: "Per subject and quantity, the MAE difference of two methods (a − b; negative = a better), the mean over subjects with a subject-bootstrap 95 % interval, the exact sign test and the Wilcoxon signed-rank test (exact for small n). A difference is resolved only when its interval excludes 0 and the Wilcoxon p is below 0.05 (with 7 subjects the percentile bootstrap is narrow); otherwise it is a tie. Twin cohort (synthetic).".into(),
            table: &stats,
            files: f_stats,
        },
        html::TableSection {
            id: "baselines",
            heading: "The uncalibrated baseline's thumb L2".into(),
            text: format!("The paper does not say which thumb L2 its uncalibrated model used; the choice alone moves the thumb reductions. This study uses \"{}\" (pipeline [study.baseline] thumb_l2); the calibrated methods always use the measured L2.", s.settings.baseline_thumb_l2),
            table: &baselines,
            files: f_baselines,
        },
        html::TableSection {
            id: "mae_motion",
            heading: "MAE during motion only".into(),
            text: format!("Each task trial starts with a rest; all-frames MAE mixes it in. Motion = {}.", s.settings.motion_rule),
            table: &motion,
            files: f_motion,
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
            text: "At each subject's optimal-weight calibration: singular values and condition number of the weighted data Jacobian, near-null directions (what the protocol cannot determine), strongly correlated link pairs, standard errors (docs/protocol.md §3).".into(),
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
        html::TableSection {
            id: "adaptive_mae",
            heading: "Beyond the paper: following strap slippage online (Adaptive vs Opt.)".into(),
            text: "The optimal-weight calibration with v1 = (x1, y1) re-estimated online from the redundant sensors by an extended Kalman filter (no mocap), guarded: a frame uses the adapted v1 only while following it explains the redundant residuals significantly better than the static links and consistently with their noise, else the static Opt. links; Δ % = 100·(Opt − Adaptive)/Opt, positive = Adaptive better; worst change = the subject's largest Adaptive − Opt. over the six quantities. Synthetic twin subjects, a stand-in for human ones.".into(),
            table: &adapt_mae,
            files: f_adapt_mae,
        },
        html::TableSection {
            id: "adaptive_guard",
            heading: "Beyond the paper: when the adaptive filter followed v1, and why it held".into(),
            text: "Per tracking trial: the frames that updated the filter (the others lie outside the calibrated poses), the frames whose estimate used the adapted v1, and those held at the static links because following v1 explained no significantly more (no change) or because the residuals' change was not explained by v1 (unexplained); the filter's v1 offset at the trial's end. Synthetic twin subjects.".into(),
            table: &adapt_guard,
            files: f_adapt_guard,
        },
        html::TableSection {
            id: "adaptive_observability",
            heading: "Beyond the paper: which links the redundant residuals determine".into(),
            text: "Standard deviation (mm) to which one 1-s window of redundant residuals determines each direction (singular values of the windowed residual Jacobian with the filter's weighting), median over subjects; rest = every driving sensor moves < 1° in the window. ∞: not determined.".into(),
            table: &adapt_obs,
            files: f_adapt_obs,
        },
    ];
    // The paper comparisons follow Table II when the published numbers were given.
    if let (Some(t2p), Some(claims), Some(paper_source)) = (&t2p, &claims, paper.as_ref().map(|p| &p.source)) {
        let extra = vec![
        html::TableSection {
            id: "table2_vs_paper",
            heading: "Table II beside the paper's published values".into(),
            text: format!("Ours and the paper's ({}) side by side. The paper's Avg hand length (17.6 cm) is not the mean of its rows (17.9 cm); ours is computed.", paper_source),
            table: t2p,
            files: f_t2p,
        },
        html::TableSection {
            id: "paper_claims",
            heading: "Numbers in the paper's text".into(),
            text: "Averages the paper states in its text, beside ours.".into(),
            table: claims,
            files: f_claims,
        },
        ];
        let mut extra = extra;
        if let Some(t) = &avg_ci {
            extra.insert(1, html::TableSection {
                id: "table2_avg_ci",
                heading: "Table II Avg row with 95 % intervals".into(),
                text: format!("The twin is a synthetic stand-in for human subjects. Each Avg cell with a subject-bootstrap 95 % interval ({} resamples of the {} subjects; seed {}): a cell whose interval is wide says one cohort of this size does not pin it down; the paper's value inside the interval means the twin does not contradict it.", s.settings.bootstrap_resamples, s.subjects.len(), s.settings.seed),
                table: t,
                files: f_avg_ci,
            });
        }
        sections.splice(1..1, extra);
    }
    if let Some(t) = &cohorts {
        sections.push(html::TableSection {
            id: "cohorts",
            heading: "Table II Avg row on several twin cohorts".into(),
            text: "Beyond the paper: the study re-run on twin cohorts (synthetic) that differ only in the cohort seed (make cohorts; fewer draws than the main study, pipeline [cohorts]).".into(),
            table: t,
            files: f_cohorts,
        });
    }
    if let Some(t) = &no_slip {
        sections.push(html::TableSection {
            id: "adaptive_no_slippage",
            heading: "Beyond the paper: the adaptive method with slippage off".into(),
            text: "The study re-run on the twin with its slippage source off (make adaptive-no-slippage): what the guarded filter does when there is nothing to follow. Every subject and quantity must stay within 0.1° / 0.1 mm of the static Opt. calibration. Synthetic twin subjects, a stand-in for human ones.".into(),
            table: t,
            files: f_no_slip,
        });
    }
    if let Some(t) = &budget {
        sections.push(html::TableSection {
            id: "error_budget",
            heading: "Error budget".into(),
            text: "Beyond the paper: which unmodelled twin error source limits the calibration (make error-budget; pipeline [error_budget]). Synthetic twin.".into(),
            table: t,
            files: f_budget,
        });
    }
    // Beyond the paper (issue 23): the extended protocol, when `make extended` wrote protocol.json.
    let protocol_path = crate::study::variants::beside(summary, "protocol.json");
    let protocol = if protocol_path.is_file() {
        let r: crate::study::protocol_design::ProtocolResults = crate::files::load_json(&protocol_path)?;
        Some(protocol::comparison_table(&r))
    } else {
        None
    };
    if let Some(t) = &protocol {
        sections.push(html::TableSection {
            id: "protocol",
            heading: "Beyond the paper: a calibration protocol that leaves no link free".into(),
            text: "The paper's two phases plus the extra phase chosen per digit by information from the exo data alone (docs/protocol.md §3.3), on the twin with the new phases' pre-registered error model (docs/twin.md §5.8); a difference is resolved only if its 95 % CI excludes 0 and Wilcoxon p < 0.05, otherwise a tie. Synthetic twin subjects, a stand-in for human hands (make extended).".into(),
            table: t,
            files: vec!["protocol.md".into(), "protocol.json".into()],
        });
    }
    let page =
        html::page(&s, &sections, &figs, &data_links(summary, sensitivity, out_dir), &notes, &further_files(out_dir));
    let index = out_dir.join("index.html");
    write_atomic(&index, page.as_bytes())?;
    written.push(index);
    Ok(written)
}

/// Files other commands write beside the page, linked when present so that every
/// generated file is reachable from `index.html`: the twin self-check, the paper-exact
/// comparison, the solver sweep, the extended protocol, the adaptive filter's drift figure
/// (`make twin-check`).
fn further_files(out_dir: &Path) -> Vec<(String, String)> {
    [
        ("twin_check.md", "the twin self-check of the standard errors against the twin's truth, exocal twin-check"),
        ("paper_exact.md", "the paper's own configuration beside ours, exocal paper-exact-report"),
        (
            "solver_sweep.md",
            "does the answer hang on the solver's stopping point? ten solver configurations, make solver-sweep",
        ),
        ("figures/solver_sweep.svg", "the solver sweep's figure: Opt − Even against the fraction to the minimum"),
        ("protocol.md", "beyond the paper: a calibration protocol that leaves no link free, make extended"),
        ("figures/protocol_design.svg", "the candidate phases' free-direction standard errors, make extended"),
        (
            "figures/adaptive_drift.svg",
            "the adaptive filter's v1 estimate against the twin's true slip, make twin-check",
        ),
        ("figures/adaptive_drift.png", "the same as PNG"),
    ]
    .into_iter()
    .filter(|(f, _)| out_dir.join(f).is_file())
    .map(|(f, w)| (f.to_string(), w.to_string()))
    .collect()
}

/// The data files the page can link to: a file is linked (by its name) only where it
/// sits in `out_dir`, so every link of the page resolves.
fn data_links(summary: &Path, sensitivity: Option<&Path>, out_dir: &Path) -> Vec<(String, String)> {
    std::iter::once(summary)
        .chain(sensitivity)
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
