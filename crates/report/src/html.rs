//! `reports/index.html`: one self-contained page (inline CSS, no network resources) with
//! every table rendered as HTML and every figure as `<img src="figures/STEM.svg">`,
//! relative to the page, with a caption each and the paper's numbers beside ours.

use super::figures::FigureEntry;
use super::tables::{html_escape, ReportTable};
use crate::study::summary::Summary;
use std::fmt::Write as _;

const CSS: &str = "body{font-family:'DejaVu Sans',Helvetica,Arial,sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}
table{border-collapse:collapse;margin:0.5em 0;font-size:0.85em}
th,td{border:1px solid #bbb;padding:2px 6px}th{background:#f0f0f0}
td.num{text-align:right;font-variant-numeric:tabular-nums}td.neg{color:#c00}
tfoot td{font-weight:bold;border-top:2px solid #444}
.wide{overflow-x:auto}figure{margin:1.5em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:0.9em;color:#444;max-width:1100px}p.reading{max-width:1100px}p.files{font-size:0.85em}
";

/// A table section: heading, a sentence, the table, its reading, links to its files.
pub struct TableSection {
    pub id: &'static str,
    pub heading: String,
    pub text: String,
    pub table: ReportTable,
    /// File names relative to the page.
    pub files: Vec<String>,
    /// What the table's numbers say ([`super::reading`]); empty: none under it.
    pub reading: String,
}

/// The page. `data` lists the summary and sensitivity files as (path shown, link): an
/// empty link shows the path as text only (the file is not beside the page); `further`
/// lists other files beside the page, written by other commands, as (name, what it is).
pub fn page(
    s: &Summary,
    tables: &[TableSection],
    figures: &[FigureEntry],
    data: &[(String, String)],
    notes: &[String],
    further: &[(String, String)],
) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>exocal report: {}</title>\n<style>\n{CSS}</style>\n</head>\n<body>\n",
        html_escape(&s.settings.pipeline)
    );
    let _ = writeln!(
        h,
        "<h1>exocal report: the study of pipeline file <code>{}</code></h1>",
        html_escape(&s.settings.pipeline)
    );
    let _ = writeln!(
        h,
        "<p>{} subjects; seed {}; {} weight draws per subject and digit; device <code>{}</code>. Every number on this page comes from {}; percent changes are <i>100·(MAE<sub>uncal</sub> − MAE<sub>method</sub>)/MAE<sub>uncal</sub></i>, positive = better, negatives in red as in the paper. The Avg rows are the percent change of the cohort-mean MAEs (docs/protocol.md §4), not the mean of the rows.</p>",
        s.subjects.len(),
        s.settings.seed,
        s.settings.draws,
        html_escape(&s.settings.device),
        data.iter()
            .map(|(shown, link)| if link.is_empty() {
                format!("<code>{}</code>", html_escape(shown))
            } else {
                format!("<a href=\"{0}\">{0}</a>", html_escape(link))
            })
            .collect::<Vec<_>>()
            .join(" and ")
    );
    let dataset = if s.provenance.dataset.is_empty() {
        "not stated in this summary (written before exocal recorded it)".to_string()
    } else {
        s.provenance.dataset.clone()
    };
    let _ = writeln!(h, "<p class=\"data\"><b>Data: {}.</b>", html_escape(&dataset));
    if s.provenance.dataset.contains("digital twin") {
        h.push_str(" The subjects are simulated (docs/twin.md): these numbers show that the method and the software behave as the paper describes, not how accurate the method is on human hands.");
    }
    h.push_str("</p>\n");
    for n in notes {
        let _ = writeln!(h, "<p class=\"note\">Note: {}</p>", html_escape(n));
    }
    h.push_str("<nav><p>");
    let links: Vec<String> = tables
        .iter()
        .map(|t| format!("<a href=\"#{}\">{}</a>", t.id, html_escape(&t.heading)))
        .chain(figures.iter().map(|f| format!("<a href=\"#{}\">{}</a>", figure_id(f), html_escape(&figure_heading(f)))))
        .collect();
    h.push_str(&links.join(" · "));
    h.push_str("</p></nav>\n");
    if !further.is_empty() {
        let items: Vec<String> = further
            .iter()
            .map(|(file, what)| format!("<a href=\"{0}\">{0}</a> ({1})", html_escape(file), html_escape(what)))
            .collect();
        let _ = writeln!(h, "<p class=\"files\">Further files: {}.</p>", items.join("; "));
    }

    for t in tables {
        let _ = writeln!(h, "<h2 id=\"{}\">{}</h2>", t.id, html_escape(&t.heading));
        if !t.text.is_empty() {
            let _ = writeln!(h, "<p>{}</p>", html_escape(&t.text));
        }
        // Long tables are folded: the page stays readable, the numbers stay one click away.
        if t.table.rows.len() > 20 {
            let _ = writeln!(
                h,
                "<details><summary>Show the {} rows</summary>\n<div class=\"wide\">\n{}</div>\n</details>",
                t.table.rows.len(),
                t.table.to_html()
            );
        } else {
            let _ = writeln!(h, "<div class=\"wide\">\n{}</div>", t.table.to_html());
        }
        reading(&mut h, &t.reading);
        if !t.files.is_empty() {
            let files: Vec<String> =
                t.files.iter().map(|f| format!("<a href=\"{0}\">{0}</a>", html_escape(f))).collect();
            let _ = writeln!(h, "<p class=\"files\">Files: {}</p>", files.join(", "));
        }
    }
    for f in figures {
        let stem = f.kind.stem();
        let svg = format!("figures/{stem}.svg");
        let png = format!("figures/{stem}.png");
        let _ = writeln!(
            h,
            "<h2 id=\"{}\">{}</h2>\n<figure>\n<img src=\"{svg}\" alt=\"{}\">\n<figcaption>{} <a href=\"{png}\">PNG</a></figcaption>\n</figure>",
            figure_id(f),
            html_escape(&figure_heading(f)),
            html_escape(&stem),
            html_escape(&f.caption)
        );
        reading(&mut h, &f.reading);
    }
    h.push_str(
        "<h2 id=\"timings\">Stage timings</h2>\n<p>The wall time of each study stage is in <code>timings.json</code>, written by <code>exocal validate</code> beside <code>summary.json</code>; it differs from run to run, so it is kept out of every other file of the report.</p>\n",
    );
    h.push_str("</body>\n</html>\n");
    h
}

/// The reading under a table or figure: what its numbers say, in a paragraph of its own.
fn reading(h: &mut String, text: &str) {
    if !text.is_empty() {
        let _ = writeln!(h, "<p class=\"reading\"><b>Reading.</b> {}</p>", html_escape(text));
    }
}

fn figure_heading(f: &FigureEntry) -> String {
    let name = f.kind.heading();
    if f.paper_figure.is_empty() {
        format!("{name} (beyond the paper)")
    } else {
        format!("{name} (paper {})", f.paper_figure)
    }
}

/// A figure's anchor on the page: `fig-STEM`, apart from the tables' ids (a table and a
/// figure may share a stem, as `error_budget` does).
fn figure_id(f: &FigureEntry) -> String {
    format!("fig-{}", f.kind.stem())
}
