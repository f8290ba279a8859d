//! `exocal track` (docs/formats.md §7): an exo recording (file or stdin stream) and a links file
//! → joint angles, fingertips, redundant-sensor residuals and closure, one output row per
//! input row. The input is read as the device file says (its `[exo_channels]`, raw counts
//! under the lab's labels, docs/formats.md §6.1, converted by the recording reader).
//!
//! Output columns, per digit in the links file (name order): index/middle
//! `<d>_mcp_deg, <d>_pip_deg, <d>_tip_x_mm, <d>_tip_y_mm, <d>_delta1_res_deg,
//! <d>_delta2_res_deg, <d>_closed`; thumb `thumb_cmc_deg, thumb_mcp_deg, thumb_ip_deg,
//! thumb_tip_x_mm, thumb_tip_y_mm, thumb_delta1_res_deg, thumb_delta2p_res_deg,
//! thumb_closed`. Joint and sensor names come from the device file. `*_res_deg` is the
//! predicted minus the measured redundant sensor, wrapped to (−180°, 180°]. Numbers are
//! shortest round-trip decimals. Without `--adapt` the numbers come from the four-lane
//! kernel ([`crate::model::fast`], rows four at a time; each row's values are those of
//! the row alone), within 1e-12 (degrees, mm) of [`crate::model::DigitModel::forward`]
//! and [`crate::model::DigitModel::fingertip`] but not always their last bits; `--adapt`
//! tracks through `forward`.
//!
//! File input is all or nothing: a bad row is an error (exit 2) and the output file
//! appears only when the whole input was good. Without `--adapt` a file is tracked in
//! parallel chunks of whole lines written in input order ([`track_chunked`]): the same
//! bytes and the same first bad row as row by row, whatever the thread count. Live input (`--input -`) serves a
//! teleoperation loop, which wants the stream to go on: every row is written and flushed
//! as soon as it is read, and a bad row (a NaN or empty cell, a wrong cell count, a time
//! that does not increase, bytes that are not UTF-8) is skipped with a warning naming its
//! line (handed to the caller's [`WarningSink`]; the binary prints it on stderr) — no
//! output row, so the consumer holds its last good estimate — and the next good row goes
//! on. `--strict` makes live input stop at the first bad row like
//! a file. With `--output FILE` a live stream is written straight into FILE (created
//! once the header is good) and flushed row by row; SIGINT or SIGTERM end the run after
//! the row being written, so FILE always ends with a complete row (exit status 128 + the
//! signal number, as a shell reports a signal).
//!
//! With `--adapt` (beyond the paper) each digit's rows go through a [`crate::adapt`]
//! filter that follows v1 from the redundant residuals: the joint angles, tips and
//! residuals are those of the links the filter's guard chose for the row, and per digit
//! five columns follow `<d>_closed`: `<d>_x1_mm, <d>_y1_mm` (the filter's adapted links),
//! `<d>_x1_sd_mm, <d>_y1_sd_mm` (their standard deviations) and `<d>_follow` (1 when the
//! row's estimate used the adapted links, 0 when the guard held the calibrated ones:
//! `crate::adapt::guard`). Constant memory, bounded work per row.
//!
//! Which digits are tracked (docs/formats.md §7.1, [`select_digits`]): every digit of the
//! links file, each of which the recording must have, and a digit of the recording that
//! the links file lacks is an error — unless `--digits` names the digits to track (then
//! only those, each in both files). Links whose calibration checks failed
//! (`checks_failed`, written by `calibrate`) are refused unless `--allow-failed-checks`
//! (then a warning). A live stream that ends in the middle of a row (its last line has
//! no end of line) keeps the rows before it and ends with an error naming the line. The
//! links file must be made for the `--device` (its `device` name).
//!
//! The parts: which digits ([`select_digits`]), the tracked digits and their filters
//! (`tracked`), one output row made once and written as CSV or values (`row`), the
//! row-by-row driver ([`track_stream`]), the parallel file driver ([`track_chunked`]), the
//! in-memory table ([`track_table`]) and the input and output of `exocal track` ([`Input`],
//! [`Output`], [`run`]).
#![allow(clippy::neg_cmp_op_on_partial_ord, clippy::needless_range_loop)]

// The lower floors, as paths inside this crate (`crate::model`, …).
use exocal_calibrate::adapt;
use exocal_core::calibration;
use exocal_core::device;
use exocal_core::error;
use exocal_core::files;
use exocal_core::geometry;
use exocal_core::model;
use exocal_core::progress;
use exocal_core::settings;
use exocal_formats as formats;

mod chunked;
mod io;
mod row;
mod select;
mod stream;
mod table;
#[cfg(test)]
mod tests;
mod tracked;

pub use crate::chunked::{track_chunked, DEFAULT_CHUNK_BYTES};
pub use crate::io::{run, Input, Output, TrackArgs};
pub use crate::row::digit_columns;
pub use crate::select::{select_digits, DigitPolicy};
pub use crate::stream::track_stream;
pub use crate::table::{track_table, TrackTable};

use crate::settings::AdaptSettings;
use std::path::Path;

/// What a tracking run did.
#[derive(Clone, Debug, Default)]
pub struct TrackStats {
    /// Rows tracked.
    pub rows: usize,
    /// Rows in which some digit's linkage did not close.
    pub rows_not_closed: usize,
    /// A notice about ignored input columns or untracked digits, if any.
    pub notice: Option<String>,
    /// Live input: bad rows skipped (see the module docs).
    pub bad_rows: usize,
}

/// Most bad-row warnings given one by one; later ones are only counted.
const MAX_ROW_WARNINGS: usize = 20;

/// How a tracking run treats its input and output (module docs).
#[derive(Clone, Copy, Debug)]
pub struct TrackOptions<'a> {
    /// The input's name in messages.
    pub input_name: &'a Path,
    /// The output's name in messages.
    pub output_name: &'a Path,
    /// Live input: every row is flushed as written, and a bad row is skipped with a
    /// warning unless `strict`.
    pub live: bool,
    /// Live input stops at the first bad row, like a file.
    pub strict: bool,
    /// `--adapt`: follow v1 online ([`crate::adapt`]).
    pub adapt: Option<Adaptation<'a>>,
    /// Which digits to track, and whether links whose checks failed may be used.
    pub policy: DigitPolicy<'a>,
    /// Where the run's warnings go as they arise.
    pub warnings: WarningSink<'a>,
}

impl<'a> TrackOptions<'a> {
    /// File-like tracking (every bad row an error, no flushing, no adaptation, the
    /// default [`DigitPolicy`], warnings dropped).
    pub fn file(input_name: &'a Path, output_name: &'a Path) -> Self {
        TrackOptions {
            input_name,
            output_name,
            live: false,
            strict: true,
            adapt: None,
            policy: DigitPolicy::default(),
            warnings: WarningSink::default(),
        }
    }
}

/// The online adaptation of `--adapt`: the filter's settings, the tracking trials
/// recorded since the calibration (`--adapt-trials`) and the links file's name (for
/// messages about its baseline).
#[derive(Clone, Copy, Debug)]
pub struct Adaptation<'a> {
    pub settings: &'a AdaptSettings,
    pub trials: f64,
    pub links_name: &'a Path,
}

/// Where a tracking run's warnings go, as they arise: the digit policy's before the first
/// row, a live stream's skipped rows as they are skipped (the first `MAX_ROW_WARNINGS`, 20).
/// The library prints nothing itself; the binary prints them on stderr. Each warning is
/// one line starting with `warning: `. The default drops them.
#[derive(Clone, Copy, Default)]
pub struct WarningSink<'a>(Option<&'a (dyn Fn(&str) + Sync)>);

impl<'a> WarningSink<'a> {
    /// Warnings handed to `f`.
    pub fn new(f: &'a (dyn Fn(&str) + Sync)) -> Self {
        WarningSink(Some(f))
    }

    pub(crate) fn warn(&self, warning: &str) {
        if let Some(f) = self.0 {
            f(warning);
        }
    }
}

impl std::fmt::Debug for WarningSink<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() { "WarningSink(..)" } else { "WarningSink(none)" })
    }
}
