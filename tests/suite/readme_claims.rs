//! The results that README.md and docs/results.md state, checked against the committed
//! report files they cite: every number of the README's results section and of
//! docs/results.md (up to its "Speed" section, whose numbers are bench measurements)
//! appears, as written, in a report file its paragraph cites; and the solver sweep's
//! conclusion in docs/results.md (between `<!-- solver-sweep-conclusion -->` and
//! `<!-- /solver-sweep-conclusion -->`) is exactly what
//! `exocal::report::solver_sweep::conclusion_text` draws from `reports/solver_sweep.json`.
//! After `make solver-sweep`, `EXOCAL_BLESS=1 cargo test --release --test suite -- readme_claims::`
//! writes the new conclusion into docs/results.md.

use exocal::report::published::Published;
use exocal::report::solver_sweep::conclusion_text;
use exocal::study::solver_sweep::SweepResults;
use std::path::PathBuf;

const BEGIN: &str = "<!-- solver-sweep-conclusion -->\n";
const END: &str = "<!-- /solver-sweep-conclusion -->";

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn results_sweep_conclusion_follows_from_solver_sweep_json() {
    let sweep = SweepResults::load(&root().join("reports/solver_sweep.json")).expect("reports/solver_sweep.json");
    let published = Published::load(&root().join("pipelines/paper-published.toml")).expect("paper-published.toml");
    let want = conclusion_text(&sweep, &published);
    assert!(want.contains("Opt − Even under the one rule"), "conclusion text lost its first claim:\n{want}");

    let path = root().join("docs/results.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let start = readme.find(BEGIN).expect("docs/results.md lacks <!-- solver-sweep-conclusion -->") + BEGIN.len();
    let end = start + readme[start..].find(END).expect("docs/results.md lacks <!-- /solver-sweep-conclusion -->");
    let have = &readme[start..end];
    if std::env::var_os("EXOCAL_BLESS").is_some() && have != want {
        let new = format!("{}{}{}", &readme[..start], want, &readme[end..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert_eq!(
        have, want,
        "docs/results.md's solver-sweep conclusion differs from reports/solver_sweep.json; \
         rerun `make solver-sweep` and bless (EXOCAL_BLESS=1 cargo test --release --test suite -- readme_claims::)"
    );
}

/// Phrases of the results section whose numbers are settings or properties of a test,
/// not results, so no report file shows them; each with where the number is defined.
const NOT_RESULTS: &[(&str, &str)] = &[
    ("(7 subjects, 500 draws per subject and digit)", "pipelines/paper.toml: the cohort and [study] draws"),
    ("p = 0.016", "2/2⁷, the smallest two-sided p of an exact test on 7 subjects"),
    ("0.196 × hand length", "the anthropometric thumb L2 ratio of the pipeline ([study.baseline])"),
    ("nominal 35 mm", "the device file's nominal thumb L2"),
    ("over a 6.5-s window", "the adaptive guard's window, pipeline [study.adaptive]"),
    ("bound 0.1", "the bound exocal adaptive-no-slippage checks (Makefile, docs/protocol.md)"),
    ("500 weight draws per subject and digit", "pipelines/paper.toml: [study] samples"),
    ("excludes 0", "the rule's zero: a difference of nothing"),
    ("subject 6", "an alt text: the subject the figure shows"),
    ("Fig. 10", "the paper's figure number"),
    ("(paper 10.0 mm)", "the paper's value, in reports/paper_claims.md"),
];

/// The numbers of `text`, as written (`−0.34`, `1,122`, `53.3`), with a typographic minus
/// made ASCII and thousands separators dropped. A number is a run of digits (with at most
/// one decimal point, and commas between groups of three) not joined to a letter, `_`,
/// `§` or `.` on either side, so `S7`, `x2`, `§3.1`, `w1…w8` and `v1` are not numbers.
fn numbers(text: &str) -> Vec<String> {
    let c: Vec<char> = text.chars().collect();
    let joined = |ch: char| ch.is_alphanumeric() || ch == '_' || ch == '§' || ch == '.' || ch == '/';
    let mut out = Vec::new();
    let mut i = 0;
    while i < c.len() {
        if !c[i].is_ascii_digit() || (i > 0 && joined(c[i - 1])) {
            i += 1;
            continue;
        }
        let start = i;
        while i < c.len()
            && (c[i].is_ascii_digit()
                || (c[i] == '.' && c.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
                || (c[i] == ','
                    && c.get(i + 1..i + 4).is_some_and(|d| d.len() == 3 && d.iter().all(|x| x.is_ascii_digit()))))
        {
            i += 1;
        }
        if i < c.len() && (c[i].is_alphanumeric() || c[i] == '_') {
            continue;
        }
        let minus =
            start > 0 && (c[start - 1] == '−' || c[start - 1] == '-') && !(start > 1 && c[start - 2].is_alphanumeric());
        let digits: String = c[start..i].iter().filter(|&&x| x != ',').collect();
        out.push(if minus { format!("-{digits}") } else { digits });
    }
    out
}

/// The part of a document whose numbers are results: the README's section from
/// `## Results on the twin cohort` to the next `## ` heading, docs/results.md from its
/// start to its `## Speed` section.
fn results_section<'a>(name: &str, text: &'a str) -> &'a str {
    if name == "README.md" {
        let start = text.find("## Results on the twin cohort").expect("README lacks its results section");
        let end = text[start + 3..].find("\n## ").map_or(text.len(), |e| start + 3 + e);
        &text[start..end]
    } else {
        &text[..text.find("\n## Speed").expect("docs/results.md lacks its Speed section")]
    }
}

/// Every number of a document's results section ([`results_section`]) must appear, as
/// written, in a report file its paragraph, bullet or table cites
/// (`reports/….md|json|html`; a table cites what the sentence before it cites).
/// Returns the problems, one a line: the number, the files, the paragraph's start.
fn results_drift(name: &str, readme: &str, read: &dyn Fn(&str) -> Option<String>) -> Vec<String> {
    let mut section = results_section(name, readme).to_string();
    for (phrase, _) in NOT_RESULTS {
        section = section.replace(phrase, "");
    }
    // The generated sweep conclusion has its own test.
    if let (Some(a), Some(b)) = (section.find(BEGIN), section.find(END)) {
        section.replace_range(a..b, "");
    }
    let mut blocks: Vec<String> = Vec::new();
    for para in section.split("\n\n") {
        let mut cur = String::new();
        for line in para.lines() {
            if line.starts_with("- ") && !cur.is_empty() {
                blocks.push(std::mem::take(&mut cur));
            }
            cur.push_str(line);
            cur.push('\n');
        }
        blocks.push(cur);
    }
    let mut problems = Vec::new();
    let mut before: Vec<String> = Vec::new();
    for block in
        blocks.iter().map(|b| b.trim()).filter(|b| !b.is_empty() && !b.starts_with('#') && !b.starts_with("!["))
    {
        // Code spans name commands and settings, not results; the files they cite count.
        let mut cites = Vec::new();
        let mut prose = String::new();
        for (i, part) in block.split('`').enumerate() {
            if i % 2 == 1 {
                let mut rest = part;
                while let Some(p) = rest.find("reports/") {
                    let name: String =
                        rest[p..].chars().take_while(|c| c.is_alphanumeric() || "/._-".contains(*c)).collect();
                    if name.ends_with(".md") || name.ends_with(".json") || name.ends_with(".html") {
                        cites.push(name.clone());
                    }
                    rest = &rest[p + name.len()..];
                }
            } else {
                prose.push_str(part);
            }
        }
        if cites.is_empty() && block.starts_with('|') {
            cites = before.clone();
        }
        before = cites.clone();
        let nums = numbers(&prose);
        if nums.is_empty() {
            continue;
        }
        let head: String = block.chars().take(60).collect();
        if cites.is_empty() {
            problems.push(format!("{} number(s) cite no report file: \"{head}…\"", nums.len()));
            continue;
        }
        let mut shown: Vec<String> = Vec::new();
        for f in &cites {
            match read(f) {
                Some(text) => shown.extend(numbers(&text)),
                None => problems.push(format!("{f} (cited by \"{head}…\") is not in the repository")),
            }
        }
        for n in nums {
            if !shown.contains(&n) {
                problems.push(format!("{n} is in none of {} (\"{head}…\")", cites.join(", ")));
            }
        }
    }
    problems
}

#[test]
fn results_numbers_appear_in_the_report_files_they_cite() {
    let read = |f: &str| std::fs::read_to_string(root().join(f)).ok();
    for name in ["README.md", "docs/results.md"] {
        let text = std::fs::read_to_string(root().join(name)).unwrap();
        let problems = results_drift(name, &text, &read);
        assert!(
            problems.is_empty(),
            "{name} has numbers its report files do not show (regenerate the reports or correct {name}):\n{}",
            problems.join("\n")
        );
    }
}

#[test]
fn a_results_number_that_drifts_from_its_report_is_caught() {
    let text = std::fs::read_to_string(root().join("docs/results.md")).unwrap();
    let read = |f: &str| std::fs::read_to_string(root().join(f)).ok();
    let drift = |t: &str| results_drift("docs/results.md", t, &read);
    // LOSO thumb S7's frames not closed: 321 in the report.
    assert!(text.contains("LOSO thumb S7 321"), "docs/results.md no longer states the frames-not-closed count");
    let drifted = text.replace("LOSO thumb S7 321", "LOSO thumb S7 333");
    assert!(drift(&drifted).iter().any(|p| p.starts_with("333 is in none of reports/frames_not_closed.md")));
    // A number rounded differently from its report is drift too.
    let rounded = text.replace("| 13.98 | 7.79 |", "| 13.98 | 7.8 |");
    assert_ne!(rounded, text);
    assert!(drift(&rounded).iter().any(|p| p.starts_with("7.8 is in none")));
    // A bullet that cites nothing is caught.
    let uncited = text.replace("(`reports/frames_not_closed.md`)", "");
    assert!(drift(&uncited).iter().any(|p| p.contains("cite no report file")));
    // The README's summary is checked the same way.
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(readme.contains("6.98 to 5.42 mm"), "the README no longer states the adaptive index tip");
    let drifted = readme.replace("6.98 to 5.42 mm", "6.98 to 5.24 mm");
    assert!(results_drift("README.md", &drifted, &read).iter().any(|p| p.starts_with("5.24 is in none")));
}

#[test]
fn numbers_are_told_from_names_and_keep_their_sign() {
    assert_eq!(
        numbers("S7 333, x2 − x3, §3.1, w1…w8, −0.34° (CI 41 to 64 %), 1,122 of 7035"),
        vec!["333", "-0.34", "41", "64", "1122", "7035"]
    );
    assert_eq!(numbers("0.6–1.8°, thumb-2"), vec!["0.6", "1.8", "2"]);
}
