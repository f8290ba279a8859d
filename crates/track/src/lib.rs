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
//! the row alone), within 1e-12 (degrees, mm) of [`DigitModel::forward`] and
//! [`DigitModel::fingertip`] but not always their last bits; `--adapt` tracks through
//! `forward`.
//!
//! File input is all or nothing: a bad row is an error (exit 2) and the output file
//! appears only when the whole input was good. Without `--adapt` a file is tracked in
//! parallel chunks of whole lines written in input order ([`track_chunked`]): the same
//! bytes and the same first bad row as row by row, whatever the thread count. Live input (`--input -`) serves a
//! teleoperation loop, which wants the stream to go on: every row is written and flushed
//! as soon as it is read, and a bad row (a NaN or empty cell, a wrong cell count, a time
//! that does not increase, bytes that are not UTF-8) is skipped with a warning on stderr
//! naming its line — no output row, so the consumer holds its last good estimate — and
//! the next good row goes on. `--strict` makes live input stop at the first bad row like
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

use crate::adapt::guard::Decision;
use crate::adapt::Adapter;
use crate::calibration::Baseline;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::{DigitLinks, LinksFile};
use crate::formats::lsl::{Lsl, LslSink, LslSource, OutletInfo, IRREGULAR_RATE};
use crate::formats::recording::{
    parse_row, push_f64, row_sensors, time_order_error, DigitColumns, ExoReader, ExoRecording, Schema,
};
use crate::geometry::{wrap, V2};
use crate::model::fast::{self, Block, BlockPose, Values, LANES};
use crate::model::{tip_from_directions, Digit, DigitKind, DigitModel, Forward, Sensors};
use crate::settings::AdaptSettings;
use std::io::{BufRead, Read, Write};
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

/// Most bad-row warnings printed one by one; later ones are only counted.
const MAX_ROW_WARNINGS: usize = 20;

struct Tracked<'a> {
    model: &'a DigitModel,
    links: &'a DigitLinks,
    cols: DigitColumns,
    adapter: Option<Adapter<'a>>,
    /// The links for the four-lane kernel ([`push_rows`]).
    values: Values,
}

/// One digit's output column names up to `<d>_closed` (module docs).
pub fn digit_columns(model: &DigitModel) -> Vec<String> {
    let d = &model.digit;
    let mut c: Vec<String> = model.joints.iter().map(|j| format!("{d}_{j}_deg")).collect();
    c.extend([format!("{d}_tip_x_mm"), format!("{d}_tip_y_mm")]);
    c.extend(model.sensors[model.sensors.len() - 2..].iter().map(|s| format!("{d}_{s}_res_deg")));
    c.push(format!("{d}_closed"));
    c
}

/// The output header for the tracked digits.
fn header(tracked: &[Tracked]) -> String {
    let mut h = String::from("time_s");
    for t in tracked {
        let d = &t.model.digit;
        for c in digit_columns(t.model) {
            h.push(',');
            h.push_str(&c);
        }
        if let Some(a) = &t.adapter {
            let names = t.model.kind.link_names();
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_mm", names[*i]));
            }
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_sd_mm", names[*i]));
            }
            h.push_str(&format!(",{d}_follow"));
        }
    }
    h.push('\n');
    h
}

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
}

impl<'a> TrackOptions<'a> {
    /// File-like tracking (every bad row an error, no flushing, no adaptation, the
    /// default [`DigitPolicy`]).
    pub fn file(input_name: &'a Path, output_name: &'a Path) -> Self {
        TrackOptions { input_name, output_name, live: false, strict: true, adapt: None, policy: DigitPolicy::default() }
    }
}

/// Which digits `track` tracks and whether it may use links whose calibration checks
/// failed (docs/formats.md §7.1; [`select_digits`]).
#[derive(Clone, Copy, Debug)]
pub struct DigitPolicy<'a> {
    /// The links file's name in messages.
    pub links_name: &'a Path,
    /// `--digits`: the digits to track (None: every digit of the links file, and every
    /// digit of the recording must be in it).
    pub digits: Option<&'a [Digit]>,
    /// `--allow-failed-checks`: track with links whose `checks_failed` is not empty (a
    /// warning instead of an error).
    pub allow_failed_checks: bool,
}

impl Default for DigitPolicy<'_> {
    fn default() -> Self {
        DigitPolicy { links_name: Path::new("<links>"), digits: None, allow_failed_checks: false }
    }
}

/// The failed calibration checks of a links file's digit (`checks_failed`), as
/// `digit: message`.
fn failed_checks(digit: Digit, dl: &DigitLinks) -> Vec<String> {
    dl.checks_failed().iter().map(|m| format!("{digit}: {m}")).collect()
}

/// The digits to track (links file order) and the warnings to give, under `policy`
/// (docs/formats.md §7.1): with `--digits`, the named digits, each of which must be in
/// the links file and in the recording (`recorded`); without it, every digit of the
/// links file, which the recording must have, and no digit of the recording may be
/// missing from the links file. Links whose calibration checks failed are an error
/// naming the links file and the checks, unless `policy.allow_failed_checks` (then a
/// warning). `input_name` and `place` (e.g. `line 1: `) name the recording's header in
/// messages.
pub fn select_digits(
    links: &LinksFile,
    recorded: &[Digit],
    input_name: &Path,
    place: &str,
    policy: &DigitPolicy<'_>,
) -> Result<(Vec<Digit>, Vec<String>)> {
    let links_name = policy.links_name;
    let list = |v: &mut dyn Iterator<Item = &Digit>| v.map(|d| d.as_str()).collect::<Vec<_>>().join(", ");
    let in_links = list(&mut links.digits.keys());
    let in_recording = list(&mut recorded.iter());
    let names: Vec<Digit> = match policy.digits {
        Some(named) => {
            if named.is_empty() {
                return Err(Error::Usage("--digits names no digit (e.g. --digits index,middle)".into()));
            }
            for d in named {
                if !links.digits.contains_key(d) {
                    return Err(Error::bad_input(
                        links_name,
                        format!("--digits {d}: the links file has no digit '{d}' (it has {in_links})"),
                    ));
                }
                if !recorded.contains(d) {
                    return Err(Error::bad_input(
                        input_name,
                        format!("{place}--digits {d}: the recording has no '{d}_*' columns (it has {in_recording})"),
                    ));
                }
            }
            links.digits.keys().copied().filter(|k| named.contains(k)).collect()
        }
        None => {
            for r in recorded {
                if !links.digits.contains_key(r) {
                    return Err(Error::bad_input(
                        links_name,
                        format!(
                            "the links file has no digit '{r}', which the recording {} has (links: {in_links}; recording: {in_recording}): calibrate it, or name the digits to track with --digits",
                            input_name.display()
                        ),
                    ));
                }
            }
            for name in links.digits.keys() {
                if !recorded.contains(name) {
                    return Err(Error::bad_input(
                        input_name,
                        format!(
                            "{place}the links file has digit '{name}' but the recording has no '{name}_*' columns (name the digits to track with --digits)"
                        ),
                    ));
                }
            }
            links.digits.keys().copied().collect()
        }
    };
    let failed: Vec<String> = names.iter().flat_map(|d| failed_checks(*d, &links.digits[d])).collect();
    let mut warnings = Vec::new();
    if !failed.is_empty() {
        if !policy.allow_failed_checks {
            return Err(Error::bad_input(
                links_name,
                format!(
                    "the calibration's checks failed ({}): these links are not determined by the recordings; recalibrate, or pass --allow-failed-checks to track with them anyway",
                    failed.join("; ")
                ),
            ));
        }
        warnings.push(format!(
            "warning: {}: tracking with links whose calibration checks failed (--allow-failed-checks): {}",
            links_name.display(),
            failed.join("; ")
        ));
    }
    Ok((names, warnings))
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

/// The adaptive filter of one digit from its links file entry: the residual baseline
/// (`adapt_baseline`, written by `calibrate`) and the calibration's standard errors of
/// the adapted links (`identifiability.standard_errors_mm`, else the settings' prior).
fn adapter_for<'a>(
    model: &'a DigitModel,
    dl: &'a DigitLinks,
    settings: &AdaptSettings,
    trials: f64,
    links_name: &Path,
) -> Result<Adapter<'a>> {
    let d = &model.digit;
    let record = dl.calibration.as_ref();
    let baseline: Baseline = record.and_then(|c| c.adapt_baseline).ok_or_else(|| {
        Error::bad_input(
            links_name,
            format!("digit '{d}': --adapt needs the key adapt_baseline, which `exocal calibrate` writes"),
        )
    })?;
    let idx = crate::adapt::adapted_indices(model, &settings.links).map_err(Error::inconsistent)?;
    let se = record.and_then(|c| c.identifiability.standard_errors_mm.as_ref());
    let prior: Vec<f64> = idx
        .iter()
        .map(|&i| se.and_then(|s| s.get(i).copied()).filter(|x| x.is_finite()).unwrap_or(settings.prior_sd_mm))
        .collect();
    Adapter::new(model, &dl.links_mm, dl.segments_mm[1], baseline, &prior, trials, settings)
        .map_err(Error::inconsistent)
}

/// The tracked digits of a recording (links file order, [`select_digits`]) and the
/// notice about ignored columns, if any; the policy's warnings are printed on stderr.
fn prepare<'a>(
    device: &'a Device,
    links: &'a LinksFile,
    schema: &Schema,
    input_name: &Path,
    adapt: Option<Adaptation<'a>>,
    policy: &DigitPolicy<'_>,
) -> Result<(Vec<Tracked<'a>>, Option<String>)> {
    let recorded: Vec<Digit> = schema.digits.iter().map(|d| d.digit).collect();
    let (names, warnings) = select_digits(links, &recorded, input_name, "line 1: ", policy)?;
    let mut tracked = Vec::new();
    for name in names {
        let dl = &links.digits[&name];
        let model = device.digit(name)?;
        let cols = schema.digit(model.digit).cloned().ok_or_else(|| {
            Error::bad_input(
                input_name,
                format!("line 1: the links file has digit '{name}' but the recording has no '{name}_*' columns"),
            )
        })?;
        let adapter = match adapt {
            Some(a) => Some(adapter_for(model, dl, a.settings, a.trials, a.links_name)?),
            None => None,
        };
        let values = Values::new(model, &dl.links_mm, dl.segments_mm[1]);
        tracked.push(Tracked { model, links: dl, cols, adapter, values });
    }
    for w in warnings {
        eprintln!("{w}");
    }
    let untracked: Vec<&str> =
        recorded.into_iter().filter(|d| !tracked.iter().any(|t| t.model.digit == *d)).map(Digit::as_str).collect();
    let untracked_notice = (!untracked.is_empty()).then(|| {
        format!(
            "notice: {}: digit(s) {} recorded but not named by --digits: not tracked",
            input_name.display(),
            untracked.join(", ")
        )
    });
    let notice = match (schema.ignored_notice(input_name), untracked_notice) {
        (Some(a), Some(b)) => Some(format!("{a}\n{b}")),
        (a, b) => a.or(b),
    };
    Ok((tracked, notice))
}

/// Append one digit's output columns (up to `<d>_closed`): the joint angles \[rad\] (the
/// digit's joints of `theta`), the fingertip, the predicted redundant sensors `delta_hat`
/// less the readings `s` (wrapped) and the closure flag.
#[inline]
fn push_columns(
    line: &mut Vec<u8>,
    t: &Tracked,
    s: &Sensors,
    theta: &[f64; 3],
    tip: V2<f64>,
    delta_hat: [f64; 2],
    closed: bool,
) {
    for th in &theta[..t.model.kind.n_joints()] {
        line.push(b',');
        push_f64(line, th.to_degrees());
    }
    line.push(b',');
    push_f64(line, tip.x);
    line.push(b',');
    push_f64(line, tip.y);
    line.push(b',');
    push_f64(line, wrap(delta_hat[0] - s.delta1).to_degrees());
    line.push(b',');
    push_f64(line, wrap(delta_hat[1] - s.delta2).to_degrees());
    line.extend_from_slice(if closed { b",1" } else { b",0" });
}

/// [`push_columns`] for the readings `s` and their forward solution `f`.
#[inline]
fn push_digit(line: &mut Vec<u8>, t: &Tracked, s: &Sensors, f: &Forward<f64>) {
    let tip = t.model.fingertip(&f.theta, &t.links.segments_mm);
    push_columns(line, t, s, &f.theta, tip, f.delta_hat, f.closed);
}

/// [`push_columns`] for lane `l` of its block's [`BlockPose`] and the lane's readings `s`. The
/// fingertip comes from the kernel's segment directions (a finger's distal one is `e(φ2)`
/// turned by `−k_dip·θ2`), the same point as [`DigitModel::fingertip`] of the joint angles
/// to rounding.
#[inline]
fn push_digit_lane(line: &mut Vec<u8>, t: &Tracked, s: &Sensors, p: &BlockPose, l: usize) {
    let (theta, tip, delta_hat) = lane_pose(t.model, &t.links.segments_mm, p, l);
    push_columns(line, t, s, &theta, tip, delta_hat, p.out.closed.lane(l));
}

/// Lane `l` of a block's [`BlockPose`]: the joint angles \[rad\], the fingertip \[mm\] from the
/// kernel's segment directions (a finger's distal one is `e(φ2)` turned by `−k_dip·θ2`)
/// and the predicted redundant sensors \[rad\].
#[inline]
fn lane_pose(model: &DigitModel, seg: &[f64; 3], p: &BlockPose, l: usize) -> ([f64; 3], V2<f64>, [f64; 2]) {
    let theta = [0, 1, 2].map(|j| p.out.theta[j].v.0[l]);
    let e = |k: usize| V2::new(p.e[k][0].0[l], p.e[k][1].0[l]);
    let (e1, e2) = (e(0), e(1));
    let e3 = match model.kind {
        DigitKind::Thumb => e(2),
        DigitKind::Finger => {
            let (sn, cs) = (model.k_dip * theta[1]).sin_cos();
            V2::new(e2.x * cs + e2.y * sn, e2.y * cs - e2.x * sn)
        }
    };
    let tip = tip_from_directions(&[e1, e2, e3], seg);
    (theta, tip, [p.out.delta[0].v.0[l], p.out.delta[1].v.0[l]])
}

/// Append the output rows of `n` (1 to [`LANES`]) parsed rows, `rows` holding each
/// row's values in column order one row after the other, tracked together by the
/// four-lane kernel ([`fast::pose`]; each lane is the value of its row alone, so the
/// bytes do not depend on how rows are grouped). `scratch` is reused between calls.
/// Returns the rows in which some digit did not close.
fn push_rows(
    tracked: &[Tracked],
    schema: &Schema,
    rows: &[f64],
    n: usize,
    scratch: &mut Vec<(BlockPose, [Sensors; LANES])>,
    out: &mut Vec<u8>,
) -> usize {
    let ncol = schema.columns.len();
    let n = n.clamp(1, LANES);
    scratch.clear();
    for t in tracked {
        let mut s = [Sensors::default(); LANES];
        for (l, sl) in s.iter_mut().enumerate().take(n) {
            *sl = row_sensors(&rows[l * ncol..(l + 1) * ncol], &t.cols);
        }
        let block = Block::from_sensors(t.model, &s[..n]);
        scratch.push((fast::pose(&t.values, &block), s));
    }
    let mut not_closed = 0;
    for l in 0..n {
        push_f64(out, rows[l * ncol + schema.time]);
        let mut all_closed = true;
        for (t, (p, s)) in tracked.iter().zip(scratch.iter()) {
            push_digit_lane(out, t, &s[l], p, l);
            all_closed &= p.out.closed.lane(l);
        }
        out.push(b'\n');
        not_closed += usize::from(!all_closed);
    }
    not_closed
}

/// Track a stream: read rows from `input`, write rows to `output`, one row at a time,
/// with the live-input policy and the online adaptation of `opts` (module docs).
pub fn track_stream<R: BufRead, W: Write>(
    device: &Device,
    links: &LinksFile,
    input: R,
    output: &mut W,
    opts: &TrackOptions<'_>,
) -> Result<TrackStats> {
    let TrackOptions { input_name, output_name, live: flush_each_row, strict, adapt, policy } = *opts;
    let tolerant = flush_each_row && !strict;
    let mut reader = ExoReader::new(input, device, input_name)?;
    // A live stream's rows end with their line: a last line without its end was cut.
    reader.set_stream(flush_each_row);
    let schema = reader.schema().clone();
    let (mut tracked, notice) = prepare(device, links, &schema, input_name, adapt, &policy)?;
    let io = |e| Error::io(output_name, e);
    output.write_all(header(&tracked).as_bytes()).map_err(io)?;
    if flush_each_row {
        output.flush().map_err(io)?;
    }
    let mut stats = TrackStats { notice, ..Default::default() };
    let mut line = Vec::with_capacity(512);
    let adapting = tracked.iter().any(|t| t.adapter.is_some());
    let mut scratch = Vec::with_capacity(tracked.len());
    // Without adaptation rows go through the kernel, row by row when each is flushed,
    // else in blocks of LANES (the same bytes: each lane is its row alone), `pending`
    // holding the block's rows so far.
    let ncol = schema.columns.len();
    let block_rows = if flush_each_row { 1 } else { LANES };
    let mut pending = vec![0.0; LANES * ncol];
    let mut n = 0;
    let write_pending = |tracked: &[Tracked],
                         n: usize,
                         pending: &[f64],
                         scratch: &mut Vec<(BlockPose, [Sensors; LANES])>,
                         line: &mut Vec<u8>,
                         stats: &mut TrackStats,
                         out: &mut W|
     -> Result<()> {
        if n > 0 {
            line.clear();
            stats.rows_not_closed += push_rows(tracked, &schema, pending, n, scratch, line);
            out.write_all(line).map_err(io)?;
            if flush_each_row {
                out.flush().map_err(io)?;
            }
            stats.rows += n;
        }
        Ok(())
    };
    while let Some(row) = reader.next_row() {
        let row = match row {
            Ok(r) => r,
            Err(e) if tolerant && !matches!(e, Error::Io { .. }) => {
                stats.bad_rows += 1;
                if stats.bad_rows <= MAX_ROW_WARNINGS {
                    eprintln!("warning: row skipped: {e}");
                }
                continue;
            }
            Err(e) => {
                // The rows before the bad one are written, as row by row.
                write_pending(&tracked, n, &pending, &mut scratch, &mut line, &mut stats, output)?;
                return Err(e);
            }
        };
        if !adapting {
            pending[n * ncol..(n + 1) * ncol].copy_from_slice(row);
            n += 1;
            if n == block_rows {
                write_pending(&tracked, n, &pending, &mut scratch, &mut line, &mut stats, output)?;
                n = 0;
            }
            continue;
        }
        line.clear();
        push_f64(&mut line, row[schema.time]);
        let mut all_closed = true;
        let time = row[schema.time];
        for t in tracked.iter_mut() {
            let s = row_sensors(row, &t.cols);
            let (f, follow) = match t.adapter.as_mut() {
                Some(a) => {
                    let r = a.step(time, &s);
                    (r.forward, r.decision == Decision::Follow)
                }
                None => (t.model.forward(&t.links.links_mm, t.links.segments_mm[1], &s), false),
            };
            push_digit(&mut line, t, &s, &f);
            all_closed &= f.closed;
            if let Some(a) = &t.adapter {
                let (_, sd) = a.offset_and_sd();
                for i in a.adapted() {
                    line.push(b',');
                    push_f64(&mut line, a.links()[*i]);
                }
                for k in 0..a.n_adapted() {
                    line.push(b',');
                    push_f64(&mut line, sd[k]);
                }
                line.extend_from_slice(if follow { b",1" } else { b",0" });
            }
        }
        line.push(b'\n');
        output.write_all(&line).map_err(io)?;
        if flush_each_row {
            output.flush().map_err(io)?;
        }
        stats.rows += 1;
        stats.rows_not_closed += usize::from(!all_closed);
    }
    write_pending(&tracked, n, &pending, &mut scratch, &mut line, &mut stats, output)?;
    output.flush().map_err(io)?;
    if let Some((line_no, cells)) = reader.cut_row() {
        return Err(Error::bad_input(
            input_name,
            format!(
                "line {line_no}: the stream ended in the middle of a row ({cells} of {} cells, no end of line): that row was not tracked; the {} row(s) before it were written",
                schema.columns.len(),
                stats.rows
            ),
        ));
    }
    Ok(stats)
}

/// Tracked columns in memory: the names of `exocal track`'s output columns (`time_s`,
/// then per digit [`digit_columns`]) and one vector of values per column, the numbers
/// `exocal track` prints (degrees, mm; `<d>_closed` as 1 or 0).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrackTable {
    pub columns: Vec<String>,
    pub values: Vec<Vec<f64>>,
    /// Rows in which some digit's linkage did not close.
    pub rows_not_closed: usize,
    /// A notice about ignored input columns or untracked digits, if any.
    pub notice: Option<String>,
    /// Warnings of the digit policy (links whose checks failed, `allow_failed_checks`).
    pub warnings: Vec<String>,
}

/// Rows per parallel task of [`track_table`].
const TABLE_CHUNK_ROWS: usize = 8192;

/// [`track_stream`] for a recording held in memory (the Python package's `track`): every
/// digit of the links file through the four-lane kernel, chunks of rows in parallel on
/// the rayon pool and gathered in row order, so the values are those of `exocal track`
/// without `--adapt`, bit for bit, whatever the thread count. The digits are chosen as
/// `exocal track` chooses them ([`select_digits`] under `policy`).
pub fn track_table(
    device: &Device,
    links: &LinksFile,
    rec: &ExoRecording,
    policy: &DigitPolicy<'_>,
) -> Result<TrackTable> {
    use rayon::prelude::*;
    let recorded: Vec<Digit> = rec.digits.keys().copied().collect();
    let (names, warnings) = select_digits(links, &recorded, &rec.path, "", policy)?;
    let mut table =
        TrackTable { columns: vec!["time_s".into()], values: vec![rec.time_s.clone()], warnings, ..Default::default() };
    let mut open = vec![false; rec.len()];
    for name in names {
        let dl = &links.digits[&name];
        let model = device.digit(name)?;
        let sensors = rec.digits.get(&model.digit).ok_or_else(|| {
            Error::bad_input(
                &rec.path,
                format!("the links file has digit '{name}' but the recording has no '{name}_*' columns"),
            )
        })?;
        let values = Values::new(model, &dl.links_mm, dl.segments_mm[1]);
        let names = digit_columns(model);
        let nj = model.kind.n_joints();
        let chunks: Vec<Vec<Vec<f64>>> = sensors
            .par_chunks(TABLE_CHUNK_ROWS)
            .map(|chunk| {
                let mut cols: Vec<Vec<f64>> = names.iter().map(|_| Vec::with_capacity(chunk.len())).collect();
                for block in chunk.chunks(LANES) {
                    let p = fast::pose(&values, &Block::from_sensors(model, block));
                    for (l, s) in block.iter().enumerate() {
                        let (theta, tip, delta_hat) = lane_pose(model, &dl.segments_mm, &p, l);
                        let row = theta[..nj].iter().map(|t| t.to_degrees()).chain([
                            tip.x,
                            tip.y,
                            wrap(delta_hat[0] - s.delta1).to_degrees(),
                            wrap(delta_hat[1] - s.delta2).to_degrees(),
                            f64::from(u8::from(p.out.closed.lane(l))),
                        ]);
                        for (c, v) in cols.iter_mut().zip(row) {
                            c.push(v);
                        }
                    }
                }
                cols
            })
            .collect();
        let mut cols: Vec<Vec<f64>> = names.iter().map(|_| Vec::with_capacity(rec.len())).collect();
        for chunk in chunks {
            for (c, part) in cols.iter_mut().zip(chunk) {
                c.extend_from_slice(&part);
            }
        }
        for (o, &closed) in open.iter_mut().zip(cols.last().expect("the closure column")) {
            *o |= closed == 0.0;
        }
        table.columns.extend(names);
        table.values.extend(cols);
    }
    table.rows_not_closed = open.iter().filter(|&&o| o).count();
    let untracked: Vec<&str> = recorded
        .into_iter()
        .filter(|d| !table.columns.iter().any(|c| c == &format!("{d}_closed")))
        .map(Digit::as_str)
        .collect();
    table.notice = (!untracked.is_empty()).then(|| {
        format!(
            "notice: {}: digit(s) {} recorded but not named by digits: not tracked",
            rec.path.display(),
            untracked.join(", ")
        )
    });
    Ok(table)
}

/// Bytes of input per chunk of [`track_chunked`] (whole lines; about 4,000 rows of three
/// digits).
pub const DEFAULT_CHUNK_BYTES: usize = 1 << 20;

/// What one chunk of whole input lines gave ([`track_chunk`]).
struct ChunkOut {
    /// The chunk's input bytes, handed back for reuse.
    input: Vec<u8>,
    /// The output rows up to the chunk's first bad row.
    out: Vec<u8>,
    /// Rows in `out`.
    rows: usize,
    /// Rows in `out` in which some digit did not close.
    not_closed: usize,
    /// The line and time of the chunk's first row, if it parsed: its time was not yet
    /// checked against the previous chunk's last.
    first: Option<(usize, f64)>,
    /// The time of the chunk's last good row (−∞ when none).
    last_time: f64,
    /// The chunk's first bad row.
    err: Option<Error>,
}

/// Track one chunk of whole lines, the first being line `first_line`, into `out`
/// (cleared): the rows up to the first bad one, as [`track_stream`] writes them, with
/// the time checked from the chunk's first row on.
fn track_chunk(
    tracked: &[Tracked],
    schema: &Schema,
    path: &Path,
    input: Vec<u8>,
    first_line: usize,
    mut out: Vec<u8>,
) -> ChunkOut {
    out.clear();
    let mut c = ChunkOut {
        input: Vec::new(),
        out: Vec::new(),
        rows: 0,
        not_closed: 0,
        first: None,
        last_time: f64::NEG_INFINITY,
        err: None,
    };
    // Rows are parsed into blocks of LANES and tracked a block at a time.
    let ncol = schema.columns.len();
    let mut block = vec![0.0; LANES * ncol];
    let mut n = 0;
    let mut scratch = Vec::with_capacity(tracked.len());
    let mut line_no = first_line - 1;
    // One line (with its '\n', if any) as text, or `None` when it is not UTF-8.
    let mut one = |text: Option<&str>| -> bool {
        line_no += 1;
        let Some(text) = text else {
            c.err = Some(Error::bad_input(path, format!("line {line_no}: not UTF-8 text")));
            return false;
        };
        // ExoReader skips a line that is blank once trimmed; a leading digit or sign is
        // never blank.
        if !text.as_bytes().first().is_some_and(u8::is_ascii_graphic) && text.trim().is_empty() {
            return true;
        }
        let text = text.trim_end_matches(['\r', '\n']);
        let t = match parse_row(text, schema, path, line_no, c.last_time, &mut block[n * ncol..(n + 1) * ncol]) {
            Ok(t) => t,
            Err(e) => {
                c.err = Some(e);
                return false;
            }
        };
        if c.first.is_none() {
            c.first = Some((line_no, t));
        }
        c.last_time = t;
        c.rows += 1;
        n += 1;
        if n == LANES {
            c.not_closed += push_rows(tracked, schema, &block, n, &mut scratch, &mut out);
            n = 0;
        }
        true
    };
    match std::str::from_utf8(&input) {
        Ok(text) => {
            for l in text.split_inclusive('\n') {
                if !one(Some(l)) {
                    break;
                }
            }
        }
        Err(_) => {
            for l in input.split_inclusive(|&b| b == b'\n') {
                if !one(std::str::from_utf8(l).ok()) {
                    break;
                }
            }
        }
    }
    // The rows of an unfinished block (also those before a bad row).
    if n > 0 {
        c.not_closed += push_rows(tracked, schema, &block, n, &mut scratch, &mut out);
    }
    c.out = out;
    c.input = input;
    c
}

/// Read the next chunk of whole lines into `buf` (cleared): `carry` (the unfinished line
/// of the previous read) and then at least `chunk_bytes` bytes, cut after the last '\n'
/// (the rest goes back into `carry`); at the end of input, everything left. Returns
/// false when there is nothing left.
fn read_chunk<R: Read>(
    input: &mut R,
    carry: &mut Vec<u8>,
    buf: &mut Vec<u8>,
    chunk_bytes: usize,
) -> std::io::Result<bool> {
    buf.clear();
    buf.append(carry);
    let mut scanned = 0;
    loop {
        // Up to the chunk size, then (a line longer than a chunk) on by at most 64 KiB.
        let want = if buf.len() < chunk_bytes { chunk_bytes - buf.len() } else { chunk_bytes.min(1 << 16) };
        let n = input.by_ref().take(want as u64).read_to_end(buf)?;
        if n == 0 {
            return Ok(!buf.is_empty());
        }
        if buf.len() >= chunk_bytes {
            if let Some(p) = buf[scanned..].iter().rposition(|&b| b == b'\n') {
                carry.extend_from_slice(&buf[scanned + p + 1..]);
                buf.truncate(scanned + p + 1);
                return Ok(true);
            }
            // One line longer than a chunk: read on to its end.
            scanned = buf.len();
        }
    }
}

/// The number of b'\n' in `b`: 64 bytes at a time into 64 byte counters (vector
/// registers), summed every 255 blocks before they can overflow. (A plain
/// `filter().count()` went a few bytes per step and took 5 % of a file's tracking, on
/// the thread that also reads and writes.)
fn count_newlines(b: &[u8]) -> usize {
    let mut blocks = b.chunks_exact(64);
    let mut n = 0;
    let mut acc = [0u8; 64];
    for (i, block) in blocks.by_ref().enumerate() {
        for (a, &x) in acc.iter_mut().zip(block) {
            *a += u8::from(x == b'\n');
        }
        if i % 255 == 254 {
            n += acc.iter().map(|&a| usize::from(a)).sum::<usize>();
            acc = [0; 64];
        }
    }
    n += acc.iter().map(|&a| usize::from(a)).sum::<usize>();
    n + blocks.remainder().iter().filter(|&&x| x == b'\n').count()
}

/// [`track_stream`] for file input, in parallel: the rows are read in chunks of whole
/// lines (`chunk_bytes` each, at least), tracked on the rayon pool and written strictly
/// in input order, so the output and the error (the first bad row in file order, with
/// its line) are those of [`track_stream`] whatever the thread count or chunk size.
/// Without flushing row by row and without adaptation (both are sequential).
pub fn track_chunked<R: BufRead, W: Write>(
    device: &Device,
    links: &LinksFile,
    input: R,
    output: &mut W,
    opts: &TrackOptions<'_>,
    chunk_bytes: usize,
) -> Result<TrackStats> {
    track_chunked_on(None, device, links, input, output, opts, chunk_bytes)
}

/// `rayon::in_place_scope` on `pool` (`None`: the current or global pool).
fn in_place_scope_on<'scope, OP, T>(pool: Option<&rayon::ThreadPool>, op: OP) -> T
where
    OP: FnOnce(&rayon::Scope<'scope>) -> T,
{
    match pool {
        Some(p) => p.in_place_scope(op),
        None => rayon::in_place_scope(op),
    }
}

/// [`track_chunked`] on `pool` (`None`: the current or global rayon pool).
fn track_chunked_on<R: BufRead, W: Write>(
    pool: Option<&rayon::ThreadPool>,
    device: &Device,
    links: &LinksFile,
    input: R,
    output: &mut W,
    opts: &TrackOptions<'_>,
    chunk_bytes: usize,
) -> Result<TrackStats> {
    let (input_name, output_name) = (opts.input_name, opts.output_name);
    let reader = ExoReader::new(input, device, input_name)?;
    let schema = reader.schema().clone();
    let first_line = reader.line() + 1;
    let mut input = reader.into_inner();
    let (tracked, notice) = prepare(device, links, &schema, input_name, None, &opts.policy)?;
    let io = |e| Error::io(output_name, e);
    output.write_all(header(&tracked).as_bytes()).map_err(io)?;
    let mut stats = TrackStats { notice, ..Default::default() };
    let chunk_bytes = chunk_bytes.max(1);
    // Chunks in flight: enough to keep every worker busy while this thread reads and
    // writes, few enough to bound the memory.
    let threads = pool.map_or_else(rayon::current_num_threads, rayon::ThreadPool::current_num_threads);
    let max_in_flight = 2 * threads + 2;
    // A pool thread must not block waiting for its own pool: there, chunks run inline.
    let inline = rayon::current_thread_index().is_some();
    let (tracked, schema) = (&tracked, &schema);
    let (tx, rx) = std::sync::mpsc::channel::<(usize, ChunkOut)>();
    let mut carry = Vec::new();
    let mut free_in: Vec<Vec<u8>> = Vec::new();
    let mut free_out: Vec<Vec<u8>> = Vec::new();
    let mut read_err: Option<Error> = None;
    let mut eof = false;
    let (mut sent, mut written) = (0usize, 0usize);
    let mut line = first_line;
    let mut last_time = f64::NEG_INFINITY;
    let mut pending = std::collections::BTreeMap::new();
    in_place_scope_on(pool, |scope| -> Result<()> {
        loop {
            while !eof && sent - written < max_in_flight {
                let mut buf = free_in.pop().unwrap_or_default();
                match read_chunk(&mut input, &mut carry, &mut buf, chunk_bytes) {
                    Ok(true) => {}
                    Ok(false) => {
                        eof = true;
                        break;
                    }
                    Err(e) => {
                        read_err = Some(Error::io(input_name, e));
                        eof = true;
                        break;
                    }
                }
                let start = line;
                line += count_newlines(&buf);
                let out = free_out.pop().unwrap_or_default();
                let i = sent;
                sent += 1;
                if inline {
                    pending.insert(i, track_chunk(tracked, schema, input_name, buf, start, out));
                } else {
                    let tx = tx.clone();
                    scope.spawn(move |_| {
                        // The receiver outlives the scope; a failed send cannot happen.
                        let _ = tx.send((i, track_chunk(tracked, schema, input_name, buf, start, out)));
                    });
                }
            }
            if written == sent {
                return Ok(());
            }
            if !pending.contains_key(&written) {
                match rx.recv() {
                    Ok((i, c)) => {
                        pending.insert(i, c);
                    }
                    Err(_) => return Err(Error::internal("track: a worker stopped without its result")),
                }
            }
            while let Some(c) = pending.remove(&written) {
                written += 1;
                if let Some((l, t)) = c.first {
                    if t <= last_time {
                        return Err(time_order_error(schema, input_name, l, t, last_time));
                    }
                }
                output.write_all(&c.out).map_err(io)?;
                stats.rows += c.rows;
                stats.rows_not_closed += c.not_closed;
                if let Some(e) = c.err {
                    return Err(e);
                }
                if c.first.is_some() {
                    last_time = c.last_time;
                }
                free_in.push(c.input);
                free_out.push(c.out);
            }
        }
    })?;
    if let Some(e) = read_err {
        return Err(e);
    }
    output.flush().map_err(io)?;
    Ok(stats)
}

/// `exocal track`'s arguments: the device and links files, the input and output
/// (`-` for stdin, stdout), `--strict`, `--adapt` (the filter's settings and the
/// tracking trials recorded since the calibration, `--adapt-trials`) and the LSL
/// streams in place of the input or the output ([`LslArgs`]).
#[derive(Clone, Copy, Debug)]
pub struct TrackArgs<'a> {
    pub device: &'a Path,
    pub links: &'a Path,
    pub input: &'a str,
    pub output: &'a str,
    pub strict: bool,
    pub adapt: Option<(&'a AdaptSettings, f64)>,
    pub lsl: LslArgs<'a>,
    /// `--digits`: the digits to track (docs/formats.md §7.1).
    pub digits: Option<&'a [Digit]>,
    /// `--allow-failed-checks`: track with links whose calibration checks failed.
    pub allow_failed_checks: bool,
}

/// `--lsl-in NAME` (read the exo stream from LSL instead of `input`), `--lsl-out NAME`
/// (publish the output as an LSL outlet instead of writing `output`) and
/// `--lsl-timeout S` (how long to wait for the stream and for each sample), see
/// [`crate::formats::lsl`].
#[derive(Clone, Copy, Debug, Default)]
pub struct LslArgs<'a> {
    pub input: Option<&'a str>,
    pub output: Option<&'a str>,
    pub timeout_s: f64,
}

/// What the outlet of `--lsl-out` says about the links it tracks with: the device, the
/// links file's name and SHA-256, its top-level provenance keys (JSON) and exocal's
/// version.
fn outlet_provenance(links_path: &Path, links: &LinksFile) -> Result<Vec<(String, String)>> {
    let bytes = std::fs::read(links_path).map_err(|e| Error::io(links_path, e))?;
    Ok(vec![
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ("device".into(), links.device.clone()),
        ("links_file".into(), links_path.display().to_string()),
        ("links_sha256".into(), crate::files::sha256_hex(&bytes)),
        ("links_digits".into(), links.digits.keys().map(|d| d.as_str()).collect::<Vec<_>>().join(",")),
        ("links_provenance".into(), serde_json::Value::Object(links.extra.clone()).to_string()),
    ])
}

/// `exocal track --device FILE --links FILE [--input FILE|-] [--output FILE|-] [--strict]
/// [--digits D,…] [--allow-failed-checks] [--adapt …] [--lsl-in NAME] [--lsl-out NAME]
/// [--lsl-timeout S]`.
pub fn run(args: &TrackArgs<'_>) -> Result<TrackStats> {
    let TrackArgs {
        device: device_path,
        links: links_path,
        input,
        output,
        strict,
        adapt,
        lsl,
        digits,
        allow_failed_checks,
    } = *args;
    let policy = DigitPolicy { links_name: links_path, digits, allow_failed_checks };
    let adapt = adapt.map(|(settings, trials)| Adaptation { settings, trials, links_name: links_path });
    if lsl.input.is_some() && !(lsl.timeout_s.is_finite() && lsl.timeout_s > 0.0) {
        return Err(Error::Usage(format!(
            "--lsl-timeout must be a positive number of seconds, found {}",
            lsl.timeout_s
        )));
    }
    let device = Device::load(device_path)?;
    let links = LinksFile::load(links_path, &device)?;
    let lsl_in_name = lsl.input.map(|n| format!("lsl:{n}"));
    let lsl_out_name = lsl.output.map(|n| format!("lsl:{n}"));
    let stream = input == "-" || lsl.input.is_some();
    let in_name = Path::new(lsl_in_name.as_deref().unwrap_or(input));
    let lib = match (lsl.input, lsl.output) {
        (None, None) => None,
        _ => Some(Lsl::load()?),
    };
    let run_with = |rd: &mut dyn BufRead, nominal_rate_hz: f64| -> Result<TrackStats> {
        let opts = |output_name| TrackOptions { input_name: in_name, output_name, live: stream, strict, adapt, policy };
        if let (Some(name), Some(lib)) = (lsl.output, &lib) {
            let info = OutletInfo {
                name: name.to_string(),
                nominal_rate_hz,
                provenance: outlet_provenance(links_path, &links)?,
                time_is_lsl_clock: lsl.input.is_some(),
            };
            let mut sink = LslSink::new(lib.clone(), info);
            let out_name = Path::new(lsl_out_name.as_deref().unwrap_or_default());
            track_stream(&device, &links, rd, &mut sink, &opts(out_name))
        } else if output == "-" {
            let stdout = std::io::stdout();
            let mut w = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
            let opts = opts(Path::new("<stdout>"));
            if stream || adapt.is_some() {
                track_stream(&device, &links, rd, &mut w, &opts)
            } else {
                track_chunked(&device, &links, rd, &mut w, &opts, DEFAULT_CHUNK_BYTES)
            }
        } else if stream {
            let out_path = Path::new(output);
            let mut w = crate::files::LiveFile::create(out_path)?;
            track_stream(&device, &links, rd, &mut w, &opts(out_path))
        } else {
            let out_path = Path::new(output);
            let mut f = crate::files::AtomicFile::create(out_path)?;
            let opts = opts(out_path);
            let stats = match adapt {
                None => track_chunked(&device, &links, rd, f.writer(), &opts, DEFAULT_CHUNK_BYTES)?,
                Some(_) => track_stream(&device, &links, rd, f.writer(), &opts)?,
            };
            f.commit()?;
            Ok(stats)
        }
    };
    if let (Some(name), Some(lib)) = (lsl.input, &lib) {
        let mut source = LslSource::open(lib.clone(), name, lsl.timeout_s, device.time_label())?;
        let rate = source.nominal_rate_hz;
        run_with(&mut source, rate)
    } else if stream {
        let stdin = std::io::stdin();
        let mut lock = stdin.lock();
        run_with(&mut lock, IRREGULAR_RATE)
    } else {
        let file = std::fs::File::open(in_name).map_err(|e| Error::io(in_name, e))?;
        // A file of known size gets a progress bar over its bytes (terminal only).
        let size = file.metadata().map(|m| m.len()).unwrap_or(0);
        let bar = crate::progress::bytes_bar(size, "track");
        let mut rd = std::io::BufReader::with_capacity(1 << 16, bar.wrap_read(file));
        let stats = run_with(&mut rd, IRREGULAR_RATE);
        bar.finish_and_clear();
        stats
    }
}

#[cfg(test)]
mod tests {
    //! The chunked, parallel file path against the sequential one: same bytes, same
    //! first error, whatever the chunk size and thread count.
    use super::{count_newlines, track_chunked_on, track_stream, TrackOptions, LANES};
    use crate::device::Device;
    use crate::formats::links::LinksFile;
    use crate::formats::recording::{push_f64, row_sensors, ExoReader};
    use crate::geometry::wrap;
    use crate::model::Digit;
    use std::path::Path;

    fn device() -> Device {
        Device::load(
            &Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join("pipelines/devices/maestro-twin.toml"),
        )
        .unwrap()
    }

    /// A recording of `rows` rows of index, middle and thumb readings (the inverse model
    /// over a smooth motion, some poses out of reach so that some rows do not close),
    /// one line per row, as `write_exo_csv` writes them.
    fn recording(dev: &Device, rows: usize) -> Vec<String> {
        let digits = [Digit::Index, Digit::Middle, Digit::Thumb];
        let mut header = String::from("time_s");
        for d in digits {
            for s in &dev.digit(d).unwrap().sensors {
                header.push_str(&format!(",{d}_{s}"));
            }
        }
        let mut lines = vec![header];
        for i in 0..rows {
            let t = i as f64 / 120.0;
            let mut line = Vec::new();
            push_f64(&mut line, t);
            for d in digits {
                let m = dev.digit(d).unwrap();
                let theta: Vec<f64> = m
                    .rom
                    .iter()
                    .enumerate()
                    .map(|(j, &(lo, hi))| lo + (hi - lo) * (0.5 + 0.45 * (t * (3.0 + j as f64)).sin()))
                    .collect();
                let s = m.inverse(&m.nominal_links, m.nominal_segments[1], &theta).unwrap();
                for (k, v) in s.to_vec(m.kind).into_iter().enumerate() {
                    line.push(b',');
                    // Every 7th row, one reading pushed off so that its loop may not close.
                    let off = if i % 7 == 0 && k == 0 { 40.0 } else { 0.0 };
                    push_f64(&mut line, v.to_degrees() + off);
                }
            }
            lines.push(String::from_utf8(line).unwrap());
        }
        lines
    }

    /// The sequential path's output (what it wrote, up to an error) and its result.
    fn sequential(dev: &Device, links: &LinksFile, input: &[u8]) -> (Vec<u8>, String) {
        let mut out = Vec::new();
        let r =
            track_stream(dev, links, input, &mut out, &TrackOptions::file(Path::new("in.csv"), Path::new("out.csv")));
        (out, r.map(|s| format!("{} rows, {} not closed", s.rows, s.rows_not_closed)).unwrap_or_else(|e| e.to_string()))
    }

    /// The chunked path's, on a pool of `threads` threads with chunks of `chunk` bytes.
    fn chunked(dev: &Device, links: &LinksFile, input: &[u8], threads: usize, chunk: usize) -> (Vec<u8>, String) {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        let mut out = Vec::new();
        let opts = TrackOptions::file(Path::new("in.csv"), Path::new("out.csv"));
        let r = track_chunked_on(Some(&pool), dev, links, input, &mut out, &opts, chunk);
        (out, r.map(|s| format!("{} rows, {} not closed", s.rows, s.rows_not_closed)).unwrap_or_else(|e| e.to_string()))
    }

    /// Chunk sizes from one byte (a chunk per line) to more than the input.
    const CHUNKS: [usize; 6] = [1, 97, 600, 4096, 20_000, 1 << 20];

    #[test]
    fn newlines_are_counted() {
        let mut b: Vec<u8> = (0..20_000u32).map(|i| if i % 7 == 0 || i % 61 == 3 { b'\n' } else { b'x' }).collect();
        // Runs of newlines longer than the counters' 255 blocks of 64.
        b.extend(std::iter::repeat_n(b'\n', 64 * 300 + 5));
        for start in [0, 1, 63, 64, 65, 1000] {
            for end in [start, start + 1, start + 64, start + 129, b.len() - 1, b.len()] {
                let s = &b[start..end.min(b.len())];
                assert_eq!(count_newlines(s), s.iter().filter(|&&x| x == b'\n').count(), "{start}..{end}");
            }
        }
    }

    /// The four-lane kernel's output (file and live paths) against the scalar model —
    /// `forward`, `fingertip` and the wrapped residuals — on every row of a recording in
    /// which some rows do not close, blocks of four mixing closed and open rows: the
    /// same closure flags, and every number within 1e-12 (degrees or mm).
    #[test]
    fn kernel_output_is_the_scalar_model_to_1e_12() {
        let dev = device();
        let mut links = LinksFile::nominal(&dev, None);
        // Not only the nominal links.
        links.digits.get_mut(&Digit::Index).unwrap().links_mm[0] += 1.5;
        links.digits.get_mut(&Digit::Thumb).unwrap().links_mm[4] -= 0.7;
        let lines = recording(&dev, 3000);
        let mut text = lines.join("\n");
        text.push('\n');
        let (out, r) = chunked(&dev, &links, text.as_bytes(), 2, 1 << 20);
        assert!(r.starts_with("3000 rows"), "{r}");
        assert!(sequential(&dev, &links, text.as_bytes()) == (out.clone(), r.clone()), "live path: same bytes");
        let out = String::from_utf8(out).unwrap();
        let mut reader = ExoReader::new(text.as_bytes(), &dev, Path::new("in.csv")).unwrap();
        let schema = reader.schema().clone();
        let (mut open, mut mixed_blocks, mut block_open) = (0, 0, [false; LANES]);
        let mut worst: f64 = 0.0;
        for (r, got) in out.lines().skip(1).enumerate() {
            let row = reader.next_row().unwrap().unwrap().to_vec();
            let cells: Vec<f64> = got.split(',').map(|c| c.parse().unwrap()).collect();
            assert_eq!(cells[0].to_bits(), row[schema.time].to_bits());
            let mut k = 1;
            let mut row_open = false;
            for (name, dl) in &links.digits {
                let m = dev.digit(*name).unwrap();
                let s = row_sensors(&row, schema.digit(m.digit).unwrap());
                let f = m.forward(&dl.links_mm, dl.segments_mm[1], &s);
                let tip = m.fingertip(&f.theta, &dl.segments_mm);
                let mut want: Vec<f64> = f.theta[..m.kind.n_joints()].iter().map(|t| t.to_degrees()).collect();
                want.extend([tip.x, tip.y]);
                want.extend([
                    wrap(f.delta_hat[0] - s.delta1).to_degrees(),
                    wrap(f.delta_hat[1] - s.delta2).to_degrees(),
                ]);
                for (j, w) in want.iter().enumerate() {
                    let d = (cells[k + j] - w).abs();
                    worst = worst.max(d);
                    assert!(d <= 1e-12, "row {r} {name} column {j}: {} vs {w}", cells[k + j]);
                }
                k += want.len();
                assert_eq!(cells[k], f64::from(u8::from(f.closed)), "row {r} {name}: closure");
                k += 1;
                row_open |= !f.closed;
            }
            assert_eq!(k, cells.len());
            open += usize::from(row_open);
            block_open[r % LANES] = row_open;
            if r % LANES == LANES - 1 && block_open.iter().any(|&o| o) && !block_open.iter().all(|&o| o) {
                mixed_blocks += 1;
            }
        }
        assert!(open >= 100 && mixed_blocks >= 100, "{open} open rows, {mixed_blocks} mixed blocks");
        eprintln!("kernel vs scalar: worst difference {worst:e} over 3000 rows ({open} open)");
    }

    #[test]
    fn chunked_output_is_the_sequential_output_for_any_chunk_and_thread_count() {
        let dev = device();
        let links = LinksFile::nominal(&dev, None);
        let lines = recording(&dev, 400);
        let mut text = lines.join("\n");
        text.push('\n');
        let want = sequential(&dev, &links, text.as_bytes());
        assert!(want.1.starts_with("400 rows"), "{}", want.1);
        assert!(!want.1.ends_with(" 0 not closed"), "some rows do not close: {}", want.1);
        assert!(text.len() > 20 * 4096, "several chunks of 4096 bytes");
        // Flushed row by row (the live path: blocks of one row), the same bytes as in
        // blocks of four.
        let mut live = Vec::new();
        let opts = TrackOptions { live: true, ..TrackOptions::file(Path::new("in.csv"), Path::new("out.csv")) };
        track_stream(&dev, &links, text.as_bytes(), &mut live, &opts).unwrap();
        assert!(live == want.0, "row by row");
        // Blank lines, CRLF endings and a last line without its newline are read alike.
        let mut odd = lines[..200].join("\r\n");
        odd.push_str("\n\n  \n\u{a0}\n");
        odd.push_str(&lines[200..].join("\n"));
        let want_odd = sequential(&dev, &links, odd.as_bytes());
        assert_eq!(want_odd.0, want.0, "same rows as the plain file");
        for threads in [1, 2] {
            for chunk in CHUNKS {
                assert!(
                    chunked(&dev, &links, text.as_bytes(), threads, chunk) == want,
                    "threads {threads}, chunk {chunk}"
                );
                assert!(
                    chunked(&dev, &links, odd.as_bytes(), threads, chunk) == want_odd,
                    "odd: threads {threads}, chunk {chunk}"
                );
            }
        }
    }

    #[test]
    fn chunked_reports_the_first_bad_row_in_file_order() {
        let dev = device();
        let links = LinksFile::nominal(&dev, None);
        let lines = recording(&dev, 300);
        // (data row, bad line): line numbers count the header as line 1.
        let bad: Vec<(usize, String)> = vec![
            (250, "0.5,1,2".into()),                  // too few cells
            (251, format!("{},NaN", lines[252])),     // too many cells
            (260, lines[260].replacen(",", ",x", 1)), // not a number
            (
                270,
                lines[270]
                    .split(',')
                    .enumerate()
                    .map(|(i, c)| if i == 3 { "1e999" } else { c })
                    .collect::<Vec<_>>()
                    .join(","),
            ), // not finite
            (280, lines[279].clone()),                // time repeats
            (290, lines[200].clone()),                // time goes back
        ];
        for (row, bad_line) in &bad {
            let mut l = lines.clone();
            l[*row] = bad_line.clone();
            let mut text = l.join("\n").into_bytes();
            text.push(b'\n');
            let want = sequential(&dev, &links, &text);
            assert!(want.1.contains(&format!("line {}", row + 1)), "{}", want.1);
            for threads in [1, 2] {
                for chunk in CHUNKS {
                    assert!(
                        chunked(&dev, &links, &text, threads, chunk) == want,
                        "row {row}, threads {threads}, chunk {chunk}"
                    );
                }
            }
        }
        // Two bad rows: the first is reported, whichever chunk finishes first.
        let mut l = lines.clone();
        l[150] = "1e999".into();
        l[20] = lines[20].clone() + ","; // an empty last cell
        let mut text = l.join("\n").into_bytes();
        text.extend_from_slice(b"\n\xff\xfe\n");
        let want = sequential(&dev, &links, &text);
        assert!(want.1.contains("line 21"), "{}", want.1);
        for chunk in CHUNKS {
            assert!(chunked(&dev, &links, &text, 2, chunk) == want, "chunk {chunk}");
        }
        // Bytes that are not UTF-8, in a later chunk.
        let mut text = lines.join("\n").into_bytes();
        text.extend_from_slice(b"\n1e9,\xff\n");
        let want = sequential(&dev, &links, &text);
        assert!(want.1.contains("line 302: not UTF-8"), "{}", want.1);
        for chunk in CHUNKS {
            assert!(chunked(&dev, &links, &text, 2, chunk) == want, "utf-8, chunk {chunk}");
        }
    }

    #[test]
    fn chunked_checks_the_time_across_chunk_boundaries() {
        let dev = device();
        let links = LinksFile::nominal(&dev, None);
        let lines = recording(&dev, 40);
        // Row 21 repeats row 20's time; chunks of exactly the first 20 rows' bytes end
        // right before it, so the repeat is the first row of the second chunk.
        let mut l = lines.clone();
        l[21] = lines[20].clone();
        let mut text = l.join("\n").into_bytes();
        text.push(b'\n');
        let boundary: usize = l[..21].iter().map(|s| s.len() + 1).sum::<usize>() - l[0].len() - 1;
        let want = sequential(&dev, &links, &text);
        assert!(want.1.contains("line 22") && want.1.contains("increase"), "{}", want.1);
        for threads in [1, 2] {
            for chunk in [1, boundary, boundary - 1, boundary + 1] {
                assert!(chunked(&dev, &links, &text, threads, chunk) == want, "threads {threads}, chunk {chunk}");
            }
        }
        // A blank line at the boundary: the check spans it.
        let mut l = lines.clone();
        l[21] = lines[20].clone();
        l.insert(21, String::new());
        let mut text = l.join("\n").into_bytes();
        text.push(b'\n');
        let want = sequential(&dev, &links, &text);
        assert!(want.1.contains("line 23") && want.1.contains("increase"), "{}", want.1);
        for chunk in [1, boundary, boundary + 1] {
            assert!(chunked(&dev, &links, &text, 2, chunk) == want, "blank, chunk {chunk}");
        }
    }
}
