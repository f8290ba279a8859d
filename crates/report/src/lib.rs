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
//! - `figures/*.svg|png` ([`figures`]) and `index.html` ([`html`]);
//! - under every table and figure its reading ([`reading::Reading`]), rendered from the
//!   numbers its [`finding`] computes.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_calibrate::calibrate;
use exocal_core::device;
use exocal_core::error;
use exocal_core::files;
#[cfg(test)]
use exocal_core::geometry;
use exocal_core::model;
use exocal_core::progress;
use exocal_core::settings;
use exocal_core::stats;
use exocal_plot as plot;
use exocal_stages as stages;
use exocal_study::study;

pub mod adaptive;
pub mod figures;
pub mod finding;
pub mod html;
pub mod paper_exact;
pub mod protocol;
pub mod published;
pub mod reading;
pub mod solver_sweep;
pub mod tables;
pub mod uncertainty;
pub mod variants;

use crate::error::Result;
use crate::files::write_atomic;
use crate::stages::sensitivity::Sensitivity;
use crate::study::statistics::ComparisonKind;
use crate::study::summary::Summary;
use finding::*;
use published::Published;
use reading::Reading;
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
const TEX: Formats = Formats { md: false, csv: false, tex: true };

/// The output folder and the files written into it, in writing order.
struct Out<'a> {
    dir: &'a Path,
    written: Vec<PathBuf>,
}

impl Out<'_> {
    /// Write `t` as `STEM.{md,csv,tex}` (the formats `f` asks for; the `.md` with the
    /// reading under the table when there is one); returns the names written.
    fn table(&mut self, stem: &str, t: &ReportTable, f: Formats, reading: &str) -> Result<Vec<String>> {
        let mut names = Vec::new();
        let mut texts = Vec::new();
        if f.md {
            let under = if reading.is_empty() { String::new() } else { format!("\n{reading}\n") };
            texts.push(("md", format!("# {}\n\n{}{under}", t.title, t.to_markdown())));
        }
        if f.csv {
            texts.push(("csv", t.to_csv()));
        }
        if f.tex {
            texts.push(("tex", t.to_latex()));
        }
        for (ext, text) in texts {
            let name = format!("{stem}.{ext}");
            let path = self.dir.join(&name);
            write_atomic(&path, text.as_bytes())?;
            self.written.push(path);
            names.push(name);
        }
        Ok(names)
    }

    /// A page section for `t`, written in the formats `f`, with its reading under it.
    fn section(
        &mut self,
        id: &'static str,
        heading: impl Into<String>,
        text: impl Into<String>,
        t: ReportTable,
        f: Formats,
        reading: String,
    ) -> Result<html::TableSection> {
        let files = self.table(id, &t, f, &reading)?;
        Ok(html::TableSection { id, heading: heading.into(), text: text.into(), table: t, files, reading })
    }
}

/// What the report reads: the summary, and the optional inputs beside it.
struct Inputs {
    summary_path: PathBuf,
    s: Summary,
    sens: Option<Sensitivity>,
    paper: Option<Published>,
    published_path: Option<PathBuf>,
    protocol: Option<crate::study::protocol_design::ProtocolResults>,
    cohorts: Option<crate::study::variants::CohortsFile>,
    budget: Option<crate::study::variants::ErrorBudgetFile>,
    no_slippage: Option<crate::study::variants::NoSlippageFile>,
    /// What the page says about missing inputs.
    notes: Vec<String>,
}

impl Inputs {
    /// Read and check every input before anything is written.
    fn load(summary: &Path, sensitivity: Option<&Path>, published: Option<&Path>) -> Result<Inputs> {
        let s = Summary::load(summary)?;
        let sens: Option<Sensitivity> = sensitivity.map(crate::files::load_json).transpose()?;
        let paper = published.map(Published::load).transpose()?;
        let protocol_path = crate::study::variants::beside(summary, "protocol.json");
        let protocol = if protocol_path.is_file() { Some(crate::files::load_json(&protocol_path)?) } else { None };
        let beside = |name: &str| Some(crate::study::variants::beside(summary, name)).filter(|p| p.is_file());
        let cohorts = beside("cohorts.json").map(|p| crate::study::variants::load_cohorts(&p)).transpose()?;
        let budget = beside("error_budget.json").map(|p| crate::study::variants::load_error_budget(&p)).transpose()?;
        let no_slippage =
            beside("adaptive_no_slippage.json").map(|p| crate::study::variants::load_no_slippage(&p)).transpose()?;
        let mut notes = Vec::new();
        if sens.is_none() {
            notes.push("No sensitivity analysis was given (exocal sensitivity → --sensitivity FILE): the Fig. 4 section is omitted.".to_string());
        }
        if paper.is_none() {
            notes.push("No published numbers were given (--published FILE, e.g. pipelines/paper-published.toml): the comparisons with the paper are omitted.".to_string());
        }
        Ok(Inputs {
            summary_path: summary.to_path_buf(),
            s,
            sens,
            paper,
            published_path: published.map(Path::to_path_buf),
            protocol,
            cohorts,
            budget,
            no_slippage,
            notes,
        })
    }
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
    let mut inputs = Inputs::load(summary, sensitivity, published)?;
    let mut out = Out { dir: out_dir, written: Vec::new() };
    let mut sections = study_sections(&inputs, &mut out)?;
    // The paper comparisons follow Table II when the published numbers were given.
    sections.splice(1..1, paper_sections(&inputs, &mut out)?);
    sections.extend(beyond_sections(&inputs, &mut out)?);

    let s = &inputs.s;
    let mut figs = figures::write_all(s, summary, inputs.sens.as_ref(), &out_dir.join("figures"), &mut inputs.notes)?;
    if let Some(p) = &inputs.paper {
        figs.extend(variants::write_figures(summary, p, &out_dir.join("figures"))?);
    }
    let sources = reading::Sources {
        summary: s,
        sensitivity: inputs.sens.as_ref(),
        paper: inputs.paper.as_ref(),
        protocol: inputs.protocol.as_ref(),
        cohorts: inputs.cohorts.as_ref(),
        budget: inputs.budget.as_ref(),
    };
    for f in &mut figs {
        f.reading = reading::text(reading::figure(f.kind, &f.paper_figure, &sources));
    }
    let mut written = out.written;
    written.extend(figs.iter().flat_map(|f| f.files.iter().cloned()));
    let page = html::page(
        s,
        &sections,
        &figs,
        &data_links(summary, sensitivity, out_dir),
        &inputs.notes,
        &[further_files(out_dir), replays(s, out_dir)].concat(),
    );
    let index = out_dir.join("index.html");
    write_atomic(&index, page.as_bytes())?;
    written.push(index);
    Ok(written)
}

/// The study's own tables, Table II first: frames not closed, the statistics, the
/// baseline, motion only, LOSO, absolute MAEs, identifiability, sync, the adaptive method.
fn study_sections(inputs: &Inputs, out: &mut Out<'_>) -> Result<Vec<html::TableSection>> {
    let s = &inputs.s;
    let mut table2 = out.section(
        "table2",
        "Table II: MAE change relative to uncalibrated (%)",
        "Per subject hand length and width and the percent change of MAE with even-weighted (Even) and optimal-weighted (Opt.) calibration; Avg = percent change of the cohort-mean MAEs with the cohort-mean hand size.",
        tables::table2(s),
        MD_CSV,
        Reading::Table2(Table2::of(s)).render(),
    )?;
    // In LaTeX a row per subject and method: the wide layout is twice an article's text width.
    table2.files.extend(out.table("table2", &tables::table2_long(s), TEX, "")?);
    let mut v = vec![
        table2,
        out.section(
            "frames_not_closed",
            "Frames that do not close",
            "Beside Table II: per subject and method, the scored frames whose linkage does not close; the model clamps them and they are scored as they are, which inflates mostly the uncalibrated baseline.",
            uncertainty::frames_not_closed(s),
            MD_CSV,
            Reading::FramesNotClosed(FramesNotClosed::of(s)).render(),
        )?,
        out.section(
            "statistics",
            "Does weight optimisation matter? Paired comparisons",
            format!("Per subject and quantity, the MAE difference of two methods (a − b; negative = a better), the mean over subjects with a subject-bootstrap 95 % interval, the exact sign test and the Wilcoxon signed-rank test (exact for small n). A difference is resolved only when its interval excludes 0 and the Wilcoxon p is below 0.05 (with {} subjects the percentile bootstrap is narrow); otherwise it is a tie. Twin cohort (synthetic).", s.subjects.len()),
            uncertainty::statistics(s),
            MD_CSV,
            Reading::Statistics(Statistics::of(s)).render(),
        )?,
        out.section(
            "baselines",
            "The uncalibrated baseline's thumb L2",
            format!("The paper does not say which thumb L2 its uncalibrated model used; the choice alone moves the thumb reductions. This study uses \"{}\" (pipeline [study.baseline] thumb_l2); the calibrated methods always use the measured L2.", s.settings.baseline_thumb_l2),
            uncertainty::baselines(s),
            MD_CSV,
            Reading::Baselines(Baselines::of(s)).render(),
        )?,
        out.section(
            "mae_motion",
            "MAE during motion only",
            format!("Each task trial starts with a rest; all-frames MAE mixes it in. Motion = {}.", s.settings.motion_rule),
            uncertainty::mae_motion(s),
            MD_CSV,
            Reading::MaeMotion(MaeMotion::of(s)).render(),
        )?,
        out.section(
            "table2_loso",
            "In-sample vs leave-one-subject-out weights (%)",
            "Beyond the paper: the in-sample Opt. column uses the mean of all subjects' optimal weights, including the subject's own; LOSO uses the mean of the other subjects' optima.",
            tables::table2_loso(s),
            MD_CSV,
            Reading::Loso(Loso::of(s)).render(),
        )?,
    ];
    let mut cohort = out.section(
        "cohort_mae",
        "Cohort-mean absolute MAE per method",
        "Mean and standard deviation over subjects of the per-subject MAE (joints deg, tips mm).",
        tables::cohort_mae(s),
        MD_CSV,
        Reading::CohortMae(CohortMae::of(s)).render(),
    )?;
    cohort.files.extend(out.table("mae_subjects", &tables::mae_long(s), CSV, "")?);
    v.push(cohort);
    let ident = tables::identifiability(s);
    let ident_reading = Reading::Identifiability(Identifiability::of(s)).render();
    // The twin self-check (reports/twin_check.md from `exocal twin-check`), when present,
    // follows the table in identifiability.md.
    let twin = inputs.summary_path.with_file_name("twin_check.md");
    let ident_section = out.section(
        "identifiability",
        "Identifiability of the virtual links",
        "At each subject's optimal-weight calibration: singular values and condition number of the weighted data Jacobian, near-null directions (what the protocol cannot determine), strongly correlated link pairs, standard errors (docs/protocol.md §3).",
        ident.clone(),
        MD,
        ident_reading.clone(),
    )?;
    if let Ok(check) = std::fs::read_to_string(&twin) {
        let text = format!("# {}\n\n{}\n{ident_reading}\n{check}", ident.title, ident.to_markdown());
        write_atomic(&out.dir.join("identifiability.md"), text.as_bytes())?;
    }
    v.push(ident_section);
    v.extend([
        out.section(
            "sync",
            "Synchronisation",
            "Per trial: offset = mocap start minus exo start, method (ttl, xcorr or none) and its quality figure.",
            tables::sync(s),
            MD_CSV,
            Reading::Sync(Sync::of(s)).render(),
        )?,
        out.section(
            "adaptive_mae",
            "Beyond the paper: following strap slippage online (Adaptive vs Opt.)",
            format!("The optimal-weight calibration with v1 = (x1, y1) re-estimated online from the redundant sensors by an extended Kalman filter (no mocap), guarded: a frame uses the adapted v1 only while following it explains the redundant residuals significantly better than the static links and consistently with their noise, else the static Opt. links; Δ % = 100·(Opt − Adaptive)/Opt, positive = Adaptive better; worst change = the subject's largest Adaptive − Opt. over the {} quantities. Synthetic twin subjects, a stand-in for human ones.", reading::count_word(crate::study::metrics::Metric::ALL.len())),
            adaptive::mae(s),
            MD_CSV,
            reading::text(KindFinding::of(&s.statistics, ComparisonKind::AdaptiveOpt).map(Reading::AdaptiveMae)),
        )?,
        out.section(
            "adaptive_guard",
            "Beyond the paper: when the adaptive filter followed v1, and why it held",
            "Per tracking trial: the frames that updated the filter (the others lie outside the calibrated poses), the frames whose estimate used the adapted v1, and those held at the static links because following v1 explained no significantly more (no change) or because the residuals' change was not explained by v1 (unexplained); the filter's v1 offset at the trial's end. Synthetic twin subjects.",
            adaptive::guard(s),
            MD_CSV,
            reading::text(AdaptiveGuard::of(s).map(Reading::AdaptiveGuard)),
        )?,
        out.section(
            "adaptive_observability",
            "Beyond the paper: which links the redundant residuals determine",
            "Standard deviation (mm) to which one 1-s window of redundant residuals determines each direction (singular values of the windowed residual Jacobian with the filter's weighting), median over subjects; rest = every driving sensor moves < 1° in the window. ∞: not determined.",
            adaptive::observability(s),
            MD_CSV,
            reading::text(AdaptiveObservability::of(s).map(Reading::AdaptiveObservability)),
        )?,
    ]);
    Ok(v)
}

/// The tables beside the paper's published numbers (none without them): Table II beside
/// the paper's, its Avg row with intervals, the numbers of the paper's text.
fn paper_sections(inputs: &Inputs, out: &mut Out<'_>) -> Result<Vec<html::TableSection>> {
    let (Some(paper), Some(path)) = (&inputs.paper, &inputs.published_path) else { return Ok(Vec::new()) };
    let s = &inputs.s;
    Ok(vec![
        out.section(
            "table2_vs_paper",
            "Table II beside the paper's published values",
            format!("Ours and the paper's ({}) side by side. The paper's Avg hand length ({} cm) is not the mean of its rows ({} cm); ours is computed.", paper.source, tables::fmt_num(paper.table2.avg.hand_length_cm, 1), tables::fmt_num(paper.mean_row_hand_length_cm(), 1)),
            tables::table2_vs_paper(s, paper),
            ALL,
            Reading::Table2VsPaper(Table2VsPaper::of(s, paper)).render(),
        )?,
        out.section(
            "table2_avg_ci",
            "Table II Avg row with 95 % intervals",
            format!("The twin is a synthetic stand-in for human subjects. Each Avg cell with a subject-bootstrap 95 % interval ({} resamples of the {} subjects; seed {}): a cell whose interval is wide says one cohort of this size does not pin it down; the paper's value inside the interval means the twin does not contradict it.", s.settings.bootstrap_resamples, s.subjects.len(), s.settings.seed),
            uncertainty::avg_ci(s, paper),
            MD_CSV,
            Reading::AvgCi(AvgCi::of(s, paper)).render(),
        )?,
        out.section(
            "paper_claims",
            "Numbers in the paper's text",
            "Averages the paper states in its text, beside ours.",
            tables::claims(s, paper, path)?,
            MD,
            Reading::PaperClaims(PaperClaims::of(s, paper, path)?).render(),
        )?,
    ])
}

/// Beyond the paper, from files other commands wrote beside the summary: several twin
/// cohorts, the error budget, the extended protocol.
fn beyond_sections(inputs: &Inputs, out: &mut Out<'_>) -> Result<Vec<html::TableSection>> {
    let mut v = Vec::new();
    if let (Some(p), Some(c)) = (&inputs.paper, &inputs.cohorts) {
        v.push(out.section(
            "cohorts",
            "Table II Avg row on several twin cohorts",
            "Beyond the paper: the study re-run on twin cohorts (synthetic) that differ only in the cohort seed (make cohorts; fewer draws than the main study, pipeline [cohorts]).",
            variants::cohorts_table(c, p),
            MD_CSV,
            Reading::Cohorts(Cohorts::of(c, p, &inputs.s)).render(),
        )?);
    }
    if let Some(f) = &inputs.no_slippage {
        let t = adaptive::no_slippage(f);
        v.push(out.section(
            "adaptive_no_slippage",
            "Beyond the paper: the adaptive method with slippage off",
            format!("The study re-run on the twin with its slippage source off (make adaptive-no-slippage): what the guarded filter does when there is nothing to follow. Every subject and quantity must stay within {b}° / {b} mm of the static Opt. calibration. Synthetic twin subjects, a stand-in for human ones.", b = tables::fmt_num(f.bound, 1)),
            t,
            MD_CSV,
            Reading::NoSlippage(NoSlippage::of(f)).render(),
        )?);
    }
    if let Some(b) = &inputs.budget {
        v.push(out.section(
            "error_budget",
            "Error budget",
            "Beyond the paper: which unmodelled twin error source limits the calibration (make error-budget; pipeline [error_budget]). Synthetic twin.",
            variants::budget_table(b),
            MD_CSV,
            reading::text(ErrorBudget::of(b).map(Reading::ErrorBudget)),
        )?);
    }
    if let Some(r) = &inputs.protocol {
        v.push(html::TableSection {
            id: "protocol",
            heading: "Beyond the paper: a calibration protocol that leaves no link free".into(),
            text: "The paper's two phases plus the extra phase chosen per digit by information from the exo data alone (docs/protocol.md §3.3), on the twin with the new phases' pre-registered error model (docs/twin.md §5.8); a difference is resolved only if its 95 % CI excludes 0 and Wilcoxon p < 0.05, otherwise a tie. Synthetic twin subjects, a stand-in for human hands (make extended).".into(),
            table: protocol::comparison_table(r),
            files: vec!["protocol.md".into(), "protocol.json".into()],
            reading: Reading::Protocol(Protocol::of(r)).render(),
        });
    }
    Ok(v)
}

/// Files other commands write beside the page, linked when present so that every
/// generated file is reachable from `index.html`: the twin self-check, the paper-exact
/// comparison, the solver sweep, the extended protocol, the adaptive filter's drift figure
/// (`make twin-check`).
fn further_files(out_dir: &Path) -> Vec<(String, String)> {
    // How many configurations the sweep beside the page ran.
    let configurations =
        crate::files::load_json::<crate::study::solver_sweep::SweepResults>(&out_dir.join("solver_sweep.json"))
            .map_or_else(|_| "its".to_string(), |r| reading::count_word(r.configurations.len()));
    let sweep = format!("does the answer hang on the solver's stopping point? {configurations} solver configurations, make solver-sweep");
    [
        ("twin_check.md", "the twin self-check of the standard errors against the twin's truth, exocal twin-check"),
        ("paper_exact.md", "the paper's own configuration beside ours, exocal paper-exact-report"),
        ("solver_sweep.md", sweep.as_str()),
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

/// The trial replays `make reproduce` writes with `exocal view` (`replay/<subject>-<trial>.html`),
/// linked when present; the pinch's opens at the instant of Fig. 10 (`#t=`, the exo clock:
/// the figure's mocap time plus the trial's sync offset).
fn replays(s: &Summary, out_dir: &Path) -> Vec<(String, String)> {
    let Ok(dir) = std::fs::read_dir(out_dir.join("replay")) else { return Vec::new() };
    let mut names: Vec<String> = dir
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| n.ends_with(".html"))
        .collect();
    names.sort();
    names
        .into_iter()
        .map(|n| {
            let stem = n.trim_end_matches(".html");
            let pinch = s.pinch_gesture.as_ref().filter(|g| stem == format!("{}-{}", g.subject, g.trial));
            let at = pinch.and_then(|g| {
                let subject = s.subjects.iter().find(|x| x.id == g.subject)?;
                let offset = subject.sync.iter().find(|x| x.trial == g.trial)?.offset_s;
                Some(g.time_s + offset)
            });
            match at {
                Some(t) => (
                    format!("replay/{n}#t={t:.2}"),
                    "the pinch trial in 3-D, opened at the instant of Fig. 10 (exocal view; drag to orbit, play to watch)".into(),
                ),
                None => (format!("replay/{n}"), format!("trial {stem} in 3-D (exocal view)")),
            }
        })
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
