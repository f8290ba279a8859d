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
//! wrapping (§1); [`progress`]: the quiet/verbose level and terminal progress bars.
//!
//! Floor 1 — [`util`]: atomic file output, TOML/JSON loading that names the file;
//! [`model`]: the RRPR and RRRR loops and the digit model: forward, inverse, fingertip (§2).
//!
//! Floor 2 — shared nouns and formats: [`settings`]: the pipeline file's schema — study,
//! calibration, sensitivity, report (§6); [`device`]: the device description TOML (constants,
//! nominal links, ranges) (§2.6); [`protocol`]: tasks, calibration phases and data, tracking
//! trials, sync results, one subject's study data (§3–§5); [`c3d`]: the C3D motion-capture
//! format, reader and writer (§6); [`plot`]: figure primitives over plotters with an
//! embedded font; [`mocap`]: markers → hand frame, digit planes, joint angles, fingertips.
//!
//! Floor 3 — device files: [`links`]: the virtual-links JSON that `calibrate` writes and
//! `track` reads (§7); [`recording`]: the exoskeleton CSV recording (§7); [`adapt`]: the
//! online slippage filter on the redundant-sensor residuals (beyond the paper).
//!
//! Floor 4 — stages over one recording or digit: [`track`] (§7); [`draw`] (paper Fig. 2);
//! [`sensitivity`] (§6, paper Fig. 4); [`calibrate`]: the calibration problem, the LM solver
//! and identifiability (§3); [`artifacts`]: the per-trial BUILD artifacts; [`twin`]: the
//! digital twin, a deterministic simulator of the whole experiment (§5).
//!
//! Floor 5 — dataset stages: [`ingest`]: recordings → checked BUILD artifacts (§6);
//! [`sync`]: exo–mocap offsets by TTL or cross-correlation (§6).
//!
//! Floor 6 — [`study`]: weight search, averaging, validation and their output schema, the
//! summary (§4).
//!
//! Floor 7 — [`report`]: tables, figures and `index.html` drawn from the summary (§4, §6, §7);
//! [`selfcheck`]: the twin self-check against the twin's ground truth (`truth/`), the one
//! place outside the tests that reads it, never part of a pipeline stage's inputs.

pub mod adapt;
pub mod artifacts;
pub mod c3d;
pub mod calibrate;
pub mod device;
pub mod draw;
pub mod error;
pub mod geometry;
pub mod ingest;
pub mod links;
pub mod mocap;
pub mod model;
pub mod plot;
pub mod progress;
pub mod protocol;
pub mod recording;
pub mod report;
pub mod selfcheck;
pub mod sensitivity;
pub mod settings;
pub mod study;
pub mod sync;
pub mod track;
pub mod twin;
pub mod util;

pub use error::{Error, Result};
