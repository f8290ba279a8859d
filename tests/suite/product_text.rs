//! The product speaks to its user: README, docs/, pipelines/, the Makefile and reports/
//! say what exocal does and what it measured, never how it was developed (no issue
//! numbers, no "the targets", no earlier builds, no "this machine"). Every text
//! file under those paths is read; a phrase found is reported with its file and line.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Phrases of development history, matched case-insensitively, each with why it is one.
const HISTORY: &[(&str, &str)] = &[
    ("issue ", "an issue reference"),
    ("issue-", "an issue reference"),
    ("issue's", "the issue's targets or schema"),
    ("issues ", "issue references"),
    ("previous build", "an earlier build"),
    ("build of the morning", "an earlier build"),
    ("this machine", "the developer's machine"),
    ("measured and rejected", "a development decision"),
    ("target ≥", "a target the reader never saw"),
    ("target ≤", "a target the reader never saw"),
    ("target of", "a target the reader never saw"),
    ("targets are met", "a target the reader never saw"),
    (": met", "a target the reader never saw"),
    ("**met**", "a target the reader never saw"),
    ("**not met**", "a target the reader never saw"),
];

/// Files of a text kind under `dir` (recursively), sorted.
fn text_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = rd.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            text_files(&p, out);
        } else if matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("md" | "toml" | "json" | "csv" | "html" | "tex" | "sh" | "conf" | "svg")
        ) {
            out.push(p);
        }
    }
}

/// Every history phrase of `text`, as "file:line: phrase (why)".
fn history_in(name: &str, text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let lower = line.to_lowercase();
        for (phrase, why) in HISTORY {
            // A phrase starts a word ("soft tissue" is no issue).
            let word = phrase.starts_with(char::is_alphanumeric);
            let starts_word = lower
                .match_indices(phrase)
                .any(|(at, _)| !word || !lower[..at].chars().next_back().is_some_and(char::is_alphanumeric));
            if starts_word {
                found.push(format!("{name}:{}: \"{phrase}\" ({why}): {}", i + 1, line.trim()));
            }
        }
    }
    found
}

#[test]
fn product_text_speaks_of_the_product_not_its_development() {
    let mut files = vec![root().join("README.md"), root().join("Makefile")];
    for dir in ["docs", "pipelines", "reports"] {
        text_files(&root().join(dir), &mut files);
    }
    assert!(files.len() > 40, "only {} files found under README, docs, pipelines, reports", files.len());
    let mut found = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let name = f.strip_prefix(root()).unwrap_or(f).display().to_string();
        found.extend(history_in(&name, &text));
    }
    assert!(found.is_empty(), "development history in product text:\n{}", found.join("\n"));
}

#[test]
fn a_history_phrase_is_found_with_its_file_and_line() {
    let text = "Results\nThe search took 4 s (issue 22 asked for 60 s).\nTargets: met";
    let found = history_in("README.md", text);
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(found[0].starts_with("README.md:2: \"issue \""), "{found:?}");
    assert!(found[1].starts_with("README.md:3: \": met\""), "{found:?}");
    assert_eq!(history_in("x.md", "index tip: met the paper's bound\nok").len(), 1);
    assert!(history_in("x.md", "every tissue compresses; the tests are met by nobody").is_empty());
}
