//! The workspace's crates are the floors of the house, and Cargo holds them: a crate can
//! use only the crates its `Cargo.toml` lists, and Cargo refuses a circle between crates.
//! What Cargo cannot see is a circle between the files of one crate; this test reads each
//! crate's sources and fails, naming the files, when two of them import each other
//! (directly or round a longer loop).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The code of a source file without comments and without its inline test module
/// (`#[cfg(test)] mod tests { … }`, by convention the last item of a file).
fn code_of(text: &str) -> String {
    let text = match text.find("#[cfg(test)]\nmod tests") {
        Some(k) => &text[..k],
        None => text,
    };
    text.lines().filter(|l| !l.trim_start().starts_with("//")).collect::<Vec<_>>().join("\n")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file: `crates/study/src/study/search.rs` → `study::search`,
/// `crates/calibrate/src/calibrate/mod.rs` → `calibrate`, `src/lib.rs` → `` (the crate root).
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().to_string()).collect();
    let last = parts.pop().unwrap();
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" {
        parts.push(stem.to_string());
    }
    parts
}

/// Every module path that `code` (of the module `own`, a `mod.rs` or `lib.rs` when
/// `is_dir_module`) names: `crate::a::b`, `super::x` (any depth), `self::x`, and in a
/// directory module its children by their bare name (`lm::solve`).
fn paths_named(code: &str, own: &[String], is_dir_module: bool, children: &[String]) -> Vec<Vec<String>> {
    let bytes = code.as_bytes();
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    let mut out = Vec::new();
    let mut k = 0;
    while k < bytes.len() {
        if !ident(bytes[k]) || (k > 0 && (ident(bytes[k - 1]) || bytes[k - 1] == b':')) {
            k += 1;
            continue;
        }
        // A path starting here: identifiers joined by `::`.
        let mut segs = Vec::new();
        let mut j = k;
        loop {
            let s = j;
            while j < bytes.len() && ident(bytes[j]) {
                j += 1;
            }
            segs.push(code[s..j].to_string());
            if code[j..].starts_with("::") && j + 2 < bytes.len() && ident(bytes[j + 2]) {
                j += 2;
            } else {
                break;
            }
        }
        k = j;
        if segs.len() < 2 {
            continue;
        }
        let mut base: Vec<String> = match segs[0].as_str() {
            "crate" => Vec::new(),
            "self" => own.to_vec(),
            "super" => {
                // In a file module, `super` is the parent; in a directory module too.
                let mut b = own.to_vec();
                b.pop();
                b
            }
            first if is_dir_module && children.iter().any(|c| c == first) => {
                let mut b = own.to_vec();
                b.push(first.to_string());
                segs.remove(0);
                b
            }
            _ => continue,
        };
        let mut rest = &segs[1..];
        if segs[0] != "crate" && segs[0] != "self" && segs[0] != "super" {
            rest = &segs[..];
        }
        // Further `super`s climb on.
        let mut rest_iter = rest.iter().peekable();
        while rest_iter.peek().is_some_and(|s| *s == "super") {
            base.pop();
            rest_iter.next();
        }
        for s in rest_iter {
            base.push(s.clone());
        }
        out.push(base);
    }
    out
}

/// Every crate's source folder: `src/` of the binary and `crates/*/src`.
fn crate_sources() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut out = vec![root.join("src")];
    let mut crates: Vec<PathBuf> =
        std::fs::read_dir(root.join("crates")).unwrap().map(|e| e.unwrap().path().join("src")).collect();
    crates.sort();
    out.extend(crates.into_iter().filter(|p| p.is_dir()));
    out
}

#[test]
fn no_circle_between_files_anywhere_in_a_crate() {
    let mut edge_count = 0;
    let mut found = Vec::new();
    for src in crate_sources() {
        let (edges, circles) = circles_in(&src);
        edge_count += edges;
        found.extend(circles);
    }
    assert!(edge_count > 50, "only {edge_count} files with imports: are the crates laid out as expected?");
    assert!(found.is_empty(), "import circles between files:\n{}", found.join("\n"));
}

/// The files of the crate at `src` with imports, and every import circle between them.
fn circles_in(src: &Path) -> (usize, Vec<String>) {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    // Module path → file, for every file that is not a test module.
    let mut modules: BTreeMap<Vec<String>, String> = BTreeMap::new();
    for f in &files {
        let rel = f.strip_prefix(src).unwrap();
        if rel.file_name().unwrap() == "tests.rs" || rel == Path::new("main.rs") {
            continue;
        }
        modules.insert(module_of(rel), rel.display().to_string());
    }
    // Edges: file → the file of the longest module prefix of each path it names.
    let mut edges: BTreeMap<String, std::collections::BTreeSet<String>> = BTreeMap::new();
    for (own, file) in &modules {
        let text = std::fs::read_to_string(src.join(file)).unwrap();
        let is_dir = file.ends_with("mod.rs") || file == "lib.rs";
        let children: Vec<String> = modules
            .keys()
            .filter(|m| m.len() == own.len() + 1 && m.starts_with(own))
            .map(|m| m.last().unwrap().clone())
            .collect();
        for path in paths_named(&code_of(&text), own, is_dir, &children) {
            let target = (0..=path.len()).rev().map(|n| &path[..n]).find(|p| modules.contains_key(*p));
            if let Some(t) = target {
                let tf = &modules[t];
                // A module naming its own ancestors' files (`crate::x` from `x::y`) names a
                // directory module: an edge only when it is a sibling's or another tree's.
                if tf != file && !(own.starts_with(t) && t.len() < own.len()) {
                    edges.entry(file.clone()).or_default().insert(tf.clone());
                }
            }
        }
    }
    // Depth-first search for a back edge.
    fn visit(
        n: &str,
        edges: &BTreeMap<String, std::collections::BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
        found: &mut Vec<String>,
    ) {
        state.insert(n.to_string(), 1);
        stack.push(n.to_string());
        for m in edges.get(n).into_iter().flatten() {
            match state.get(m.as_str()).copied().unwrap_or(0) {
                0 => visit(m, edges, state, stack, found),
                1 => {
                    let k = stack.iter().position(|s| s == m).unwrap();
                    found.push(format!("{} -> {m}", stack[k..].join(" -> ")));
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_string(), 2);
    }
    let mut state = BTreeMap::new();
    let mut found = Vec::new();
    for n in modules.values() {
        if !state.contains_key(n.as_str()) {
            visit(n, &edges, &mut state, &mut Vec::new(), &mut found);
        }
    }
    let circles = found.into_iter().map(|c| format!("{}: {c}", src.display())).collect();
    (edges.len(), circles)
}

#[test]
fn the_circle_checker_resolves_relative_paths() {
    let own = vec!["study".to_string(), "search".to_string()];
    let got = paths_named("use super::results::X; crate::model::fast::pose(); self::inner::f()", &own, false, &[]);
    assert_eq!(
        got,
        vec![
            vec!["study".to_string(), "results".to_string(), "X".to_string()],
            vec!["model".to_string(), "fast".to_string(), "pose".to_string()],
            vec!["study".to_string(), "search".to_string(), "inner".to_string(), "f".to_string()],
        ]
    );
    let kids = vec!["lm".to_string()];
    let got = paths_named("lm::solve(p)", &["calibrate".to_string()], true, &kids);
    assert_eq!(got, vec![vec!["calibrate".to_string(), "lm".to_string(), "solve".to_string()]]);
}
