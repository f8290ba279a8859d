//! The README's claims that are generated from committed report files, checked against
//! those files: the solver sweep's conclusion (between `<!-- solver-sweep-conclusion -->`
//! and `<!-- /solver-sweep-conclusion -->`) is exactly what
//! `exocal::report::solver_sweep::conclusion_text` draws from `reports/solver_sweep.json`.
//! After `make solver-sweep`, `EXOCAL_BLESS=1 cargo test --release --test readme_claims`
//! writes the new conclusion into the README.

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
fn readme_sweep_conclusion_follows_from_solver_sweep_json() {
    let sweep = SweepResults::load(&root().join("reports/solver_sweep.json")).expect("reports/solver_sweep.json");
    let published = Published::load(&root().join("pipelines/paper-published.toml")).expect("paper-published.toml");
    let want = conclusion_text(&sweep, &published);
    assert!(want.contains("Opt − Even under the one rule"), "conclusion text lost its first claim:\n{want}");

    let path = root().join("README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let start = readme.find(BEGIN).expect("README lacks <!-- solver-sweep-conclusion -->") + BEGIN.len();
    let end = start + readme[start..].find(END).expect("README lacks <!-- /solver-sweep-conclusion -->");
    let have = &readme[start..end];
    if std::env::var_os("EXOCAL_BLESS").is_some() && have != want {
        let new = format!("{}{}{}", &readme[..start], want, &readme[end..]);
        std::fs::write(&path, new).unwrap();
        return;
    }
    assert_eq!(
        have, want,
        "the README's solver-sweep conclusion differs from reports/solver_sweep.json; \
         rerun `make solver-sweep` and bless (EXOCAL_BLESS=1 cargo test --release --test readme_claims)"
    );
}
