//! # exocal — subject-specific kinematic calibration of hand exoskeletons
//!
//! The library owns the science; the `exocal` binary only parses the command line and
//! calls one function per subcommand. Module map (section numbers refer to `SPEC.md`):
//!
//! - [`geometry`]: planar vectors, circle intersection `meet`, angle wrapping (§1).
//! - [`device`]: the device description TOML (constants, nominal links, range of motion) (§2.6).
//! - [`model`]: the RRPR and RRRR loops and the digit model: forward, inverse, fingertip (§2).
//! - [`links`]: the virtual-links JSON file that `calibrate` writes and `track` reads (§7).
//! - [`recording`]: the exoskeleton CSV recording: checked reader (file or stream) and writer (§7).
//! - [`track`]: sensor angles → joint angles and fingertips, row by row (§7).
//! - [`c3d`]: the C3D motion-capture format, reader and writer (§6).
//! - [`plot`]: figure primitives over plotters with an embedded font.
//! - [`draw`]: the linkage drawing (paper Fig. 2).
//! - [`calibrate`]: the calibration problem, the LM solver and identifiability (§3).
//! - [`study`]: weight search, averaging and validation (§4).
//! - [`sensitivity`]: the fingertip sensitivity to each virtual link (§6, paper Fig. 4).
//! - [`twin`]: the digital twin, a deterministic simulator of the whole experiment (§5).
//! - [`report`]: the summary schema, tables, figures and `index.html` of `exocal report` (§4, §6, §7).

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
pub mod recording;
pub mod report;
pub mod sensitivity;
pub mod study;
pub mod sync;
pub mod track;
pub mod twin;
pub mod util;

pub use error::{Error, Result};
