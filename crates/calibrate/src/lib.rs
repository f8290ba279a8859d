//! # exocal-calibrate — the methods over one digit
//!
//! [`calibrate`]: the calibration problem, its solvers and identifiability
//! (docs/protocol.md §3); [`adapt`]: the online slippage filter on the redundant-sensor
//! residuals (beyond the paper, docs/model.md §8).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_core::calibration;
use exocal_core::device;
use exocal_core::error;
use exocal_core::files;
use exocal_core::geometry;
use exocal_core::model;
use exocal_core::protocol;
use exocal_core::settings;
use exocal_formats as formats;
#[cfg(test)]
use exocal_twin as twin;

pub mod adapt;
pub mod calibrate;
