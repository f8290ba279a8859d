//! # exocal-study — the study over a cohort
//!
//! [`study`]: weight search, averaging, validation and their output schema, the summary
//! (docs/protocol.md §4); [`selfcheck`]: the twin self-check against the twin's ground truth
//! (`truth/`), the one place outside the tests that reads it, never part of a pipeline
//! stage's inputs.
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_artifacts as artifacts;
use exocal_calibrate::adapt;
use exocal_calibrate::calibrate;
use exocal_core::calibration;
use exocal_core::device;
use exocal_core::error;
use exocal_core::files;
use exocal_core::model;
use exocal_core::progress;
use exocal_core::protocol;
use exocal_core::seeds;
use exocal_core::series;
use exocal_core::settings;
use exocal_core::stats;
use exocal_formats as formats;
use exocal_stages as stages;
use exocal_twin as twin;

pub mod selfcheck;
pub mod study;
