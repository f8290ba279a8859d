//! The library's modules are in floors (the module map in `src/lib.rs`): a module may
//! import only from floors strictly below its own. This test reads the sources and checks
//! every `crate::<module>` path outside comments and test code against that table, so an
//! import that climbs (or a circle between two modules) fails here with the file named.

use std::collections::BTreeMap;
use std::path::Path;

/// The floors of `src/lib.rs`, bottom up. A new module must be placed here.
const FLOORS: &[&[&str]] = &[
    &["error", "geometry", "progress"],
    &["util", "model"],
    &["settings", "device", "protocol", "c3d", "plot", "mocap"],
    &["links", "recording", "adapt"],
    &["track", "draw", "sensitivity", "calibrate", "artifacts", "twin"],
    &["ingest", "sync"],
    &["study"],
    &["report", "selfcheck"],
];

fn floor_of() -> BTreeMap<&'static str, usize> {
    FLOORS.iter().enumerate().flat_map(|(k, mods)| mods.iter().map(move |m| (*m, k))).collect()
}

/// The code of a source file without comments and without its inline test module
/// (`#[cfg(test)] mod tests { … }`, by convention the last item of a file).
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(k) => &text[..k],
        None => text,
    };
    text.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

/// `crate::X` module names used in `code`.
fn imports(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(k) = rest.find("crate::") {
        rest = &rest[k + "crate::".len()..];
        let name: String =
            rest.chars().take_while(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || *c == '_').collect();
        if !name.is_empty() {
            out.push(name);
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn every_import_steps_down_a_floor() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let floors = floor_of();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut violations = Vec::new();
    let mut seen = 0;
    for f in &files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel.iter().next().unwrap().to_string_lossy().trim_end_matches(".rs").to_string();
        if ["main", "lib", "cli"].contains(&top.as_str()) || rel.file_name().unwrap() == "tests.rs" {
            continue;
        }
        let Some(&own) = floors.get(top.as_str()) else {
            violations.push(format!("{}: module '{top}' is not in the floor table", rel.display()));
            continue;
        };
        seen += 1;
        for m in imports(&code_of(&std::fs::read_to_string(f).unwrap())) {
            if m == top {
                continue;
            }
            match floors.get(m.as_str()) {
                Some(&k) if k < own => {}
                Some(&k) => violations.push(format!(
                    "{}: '{top}' (floor {own}) imports crate::{m} (floor {k}); imports must step down",
                    rel.display()
                )),
                None => {
                    violations.push(format!("{}: imports crate::{m}, which is not in the floor table", rel.display()))
                }
            }
        }
    }
    assert!(seen > 50, "only {seen} source files checked: is src/ laid out as expected?");
    assert!(violations.is_empty(), "layering violations:\n{}", violations.join("\n"));
}

#[test]
fn the_checker_sees_a_climbing_import() {
    // The parser must find imports in real code and ignore them in comments and tests.
    let code = code_of("use crate::study::summary::Summary;\n// crate::report::x\nfn f() { crate::util::g(); }\n#[cfg(test)]\nmod tests { use crate::report::y; }\n");
    assert_eq!(imports(&code), vec!["study".to_string(), "util".to_string()]);
}
