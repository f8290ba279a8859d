//! # exocal — subject-specific kinematic calibration of hand exoskeletons
//!
//! The library owns the science; the `exocal` binary only parses the command line and
//! calls one function per subcommand. Section numbers (§) refer to the docs in `docs/`: §1–§2
//! `docs/model.md`, §3–§4 `docs/protocol.md`, §5 `docs/twin.md`, §6–§7 `docs/formats.md`.
//!
//! The modules are in floors, nouns low and verbs high: a module imports only from floors
//! below its own, so no two modules import each other and a value followed from the CLI
//! down only ever steps down (checked by `tests/layering.rs`, which holds the same table).
//!
//! Floor 0 — [`error`]: the crate error and its exit statuses (§7; each format converts its
//! own error into it); [`geometry`]: planar vectors, circle intersection `meet`, angle
//! wrapping (§1); [`progress`]: the quiet/verbose level and terminal progress bars;
//! [`seeds`]: named random streams (a seed from a name by SHA-256); [`series`]: linear
//! interpolation of sampled time series.
//!
//! Floor 1 — [`files`]: atomic file output, TOML/JSON loading that names the file;
//! [`model`]: the RRPR and RRRR loops and the digit model: forward, inverse, fingertip (§2).
//!
//! Floor 2 — shared nouns: [`settings`]: the pipeline file's schema — study, calibration,
//! sensitivity, report, sync, mocap, adaptive filter (§6); [`protocol`]: tasks, calibration
//! phases and data, tracking trials, sync results, one subject's study data (§3–§5);
//! [`plot`]: figure primitives over plotters with an embedded font.
//!
//! Floor 3 — [`mocap`]: markers → hand frame, digit planes, joint angles, fingertips.
//!
//! Floor 4 — [`formats`]: every file format exocal reads and writes (device TOML, links
//! JSON, exo CSV, C3D, BUILD artifacts; §6–§7); [`adapt`]: the online slippage filter on
//! the redundant-sensor residuals (beyond the paper).
//!
//! Floor 5 — the methods over one digit: [`calibrate`]: the calibration problem, its
//! solvers and identifiability (§3); [`twin`]: the digital twin, a deterministic simulator
//! of the whole experiment (§5).
//!
//! Floor 6 — [`stages`]: one subcommand each over a device, recording or dataset (ingest,
//! sync, track, draw, sensitivity; §6–§7).
//!
//! Floor 7 — [`study`]: weight search, averaging, validation and their output schema, the
//! summary (§4).
//!
//! Floor 8 — [`report`]: tables, figures and `index.html` drawn from the summary (§4, §6, §7);
//! [`selfcheck`]: the twin self-check against the twin's ground truth (`truth/`), the one
//! place outside the tests that reads it, never part of a pipeline stage's inputs.
//!
//! Inside a module, files import one another without circles too (also checked by
//! `tests/layering.rs`).
//!
//! `make lint` (`cargo clippy --release --locked --all-targets -- -D warnings`) is clean;
//! two lints are off on purpose: `!(x > 0.0)` is how it rejects NaN together with
//! an out-of-range value (clippy's `partial_cmp` rewrite hides that), and numerical loops
//! that index several arrays by one `k` read better than zipped iterators.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod adapt;
pub mod calibrate;
pub mod error;
pub mod files;
pub mod formats;
pub mod geometry;
pub mod mocap;
pub mod model;
pub mod plot;
pub mod progress;
pub mod protocol;
pub mod report;
pub mod seeds;
pub mod selfcheck;
pub mod series;
pub mod settings;
pub mod stages;
pub mod study;
pub mod twin;

pub use error::{Error, Result};
