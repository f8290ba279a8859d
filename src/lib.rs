//! # exocal — subject-specific kinematic calibration of hand exoskeletons
//!
//! The `exocal` binary only parses the command line and calls one library function per
//! subcommand; the science lives in the workspace's crates, which are the floors of the
//! house (each imports only crates below it, so Cargo holds the layering):
//!
//! | floor | crate | what it owns |
//! |---|---|---|
//! | 0 | `exocal-core` | errors, geometry, the digit model, the device file, settings, protocol nouns, mocap geometry |
//! | 1 | `exocal-plot`, `exocal-formats`, `exocal-artifacts` | figure primitives; links JSON, exo CSV, C3D, LSL; BUILD artifacts (Parquet) |
//! | 2 | `exocal-calibrate`, `exocal-twin` | the calibration and the online filter; the digital twin |
//! | 3 | `exocal-track`, `exocal-stages` | `track`; ingest (files or XDF sessions), sync, draw, sensitivity |
//! | 4 | `exocal-study`, `exocal-view` | weight search, averaging, validation, the summary, the twin self-check; the 3-D replay page |
//! | 5 | `exocal-report` | tables, figures, readings, `index.html` |
//!
//! This library names them under one roof, as the modules the CLI and the integration
//! tests use: [`formats`], [`calibrate`], [`stages`], [`study`], [`report`], ….
//! Section numbers (§) refer to the docs in `docs/`.

pub use exocal_artifacts as artifacts;
pub use exocal_calibrate::{adapt, calibrate};
pub use exocal_core::{
    calibration, device, error, exo_channels, files, geometry, hand_geometry, mocap, model, progress, protocol, seeds,
    series, settings,
};
pub use exocal_core::{Error, Result};
pub use exocal_formats as formats;
pub use exocal_plot as plot;
pub use exocal_report as report;
pub use exocal_study::{selfcheck, study};
pub use exocal_twin as twin;
pub use exocal_view as view;

/// The stages over one device, recording or dataset, and `track`.
pub mod stages {
    pub use exocal_stages::{dataset, draw, ingest, sensitivity, session, sync};
    pub use exocal_track as track;
}
