//! exocal's integration tests, one module per subject, compiled into one test binary:
//! each module's own documentation says what it checks. Run one module with
//! `cargo test --release --test suite -- <module>::` (e.g. `-- pipeline::`).

mod common;

mod adaptive;
mod bad_input;
mod c3d_samples;
mod calibrate_cli;
mod cli;
mod cli_conventions;
mod committed_reports;
mod example_lab;
mod fuzz_parsers;
mod hand_geometry;
mod ingest_sync;
mod lab_exo_counts;
mod lab_mocap_exports;
mod lab_readme;
mod lab_xdf;
mod layering;
mod links_file;
mod mocap_exports;
mod pipeline;
mod product_text;
mod readme_claims;
mod se_coverage;
mod shard_merge;
mod twin_check;
mod view;
mod xdf_pyxdf;
