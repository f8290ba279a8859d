//! # exocal-core — the lowest floor of exocal
//!
//! The nouns every other crate of the workspace shares, in floors of their own (a module
//! imports only from floors below it). Section numbers (§) refer to the docs in `docs/`:
//! §1–§2 `docs/model.md`, §3–§4 `docs/protocol.md`, §5 `docs/twin.md`, §6–§7
//! `docs/formats.md`.
//!
//! Floor 0 — [`error`]: the workspace's error and its exit statuses (§7; each area converts
//! its own error into it); [`geometry`]: planar vectors, circle intersection `meet`, angle
//! wrapping (§1); [`progress`]: the quiet/verbose level and terminal progress bars;
//! [`seeds`]: named random streams (a seed from a name by SHA-256); [`series`]: linear
//! interpolation of sampled time series.
//!
//! Floor 0 also holds [`stats`]: mean, median, sample SD and Pearson correlation, defined once.
//!
//! Floor 1 — [`files`]: atomic file output, TOML/JSON loading that names the file;
//! [`model`]: the RRPR and RRRR loops and the digit model: forward, inverse, fingertip (§2).
//!
//! Floor 2 — [`exo_channels`]: the exo recording's channels as acquired (labels, counts,
//! zeros, signs; §6.1) and the one conversion of a recorded value into a sensor angle;
//! [`device`]: the device description TOML (constants, nominal links, ranges,
//! §2.6); [`settings`]: the pipeline file's schema — study, calibration, sensitivity,
//! report, sync, mocap, adaptive filter (§6); [`protocol`]: tasks, calibration phases and
//! data, tracking trials, sync results, one subject's study data (§3–§5).
//!
//! Floor 3 — [`calibration`]: what a calibration found, as the links file records it per
//! digit (the solver's termination, the prior, the identifiability summary, the adaptive
//! residual baseline; §7).
//!
//! Floor 3 — [`mocap`]: markers → hand frame, digit planes, joint angles, fingertips.
//!
//! Floor 4 — [`hand_geometry`]: the hand geometry (cluster placement, digit planes, skin
//! offset) derived from the calibration trials' markers (`docs/hand_geometry.md`).
//!
//! Two lints are off on purpose, in every crate of the workspace: `!(x > 0.0)` is how it
//! rejects NaN together with an out-of-range value (clippy's `partial_cmp` rewrite hides
//! that), and numerical loops that index several arrays by one `k` read better than
//! zipped iterators.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

pub mod calibration;
pub mod device;
pub mod error;
pub mod exo_channels;
pub mod files;
pub mod geometry;
pub mod hand_geometry;
pub mod mocap;
pub mod model;
pub mod progress;
pub mod protocol;
pub mod seeds;
pub mod series;
pub mod settings;
pub mod stats;

pub use error::{Error, Result};
