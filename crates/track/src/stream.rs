//! Row-by-row tracking ([`track_stream`]): a live stream (flushed row by row, bad rows
//! skipped unless strict), `--adapt`, and any reader (docs/formats.md §7).

use crate::adapt::guard::Decision;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::LinksFile;
use crate::formats::recording::{push_f64, row_sensors, ExoReader};
use crate::model::fast::{BlockPose, LANES};
use crate::model::Sensors;
use crate::row::{header, push_rows, write_adapted, DigitRow};
use crate::tracked::{prepare, Tracked};
use crate::{TrackOptions, TrackStats, MAX_ROW_WARNINGS};
use std::io::{BufRead, Write};

/// Track a stream: read rows from `input`, write rows to `output`, one row at a time,
/// with the live-input policy and the online adaptation of `opts` (module docs).
pub fn track_stream<R: BufRead, W: Write>(
    device: &Device,
    links: &LinksFile,
    input: R,
    output: &mut W,
    opts: &TrackOptions<'_>,
) -> Result<TrackStats> {
    let TrackOptions { input_name, output_name, live: flush_each_row, strict, adapt, policy, warnings } = *opts;
    let tolerant = flush_each_row && !strict;
    let mut reader = ExoReader::new(input, device, input_name)?;
    // A live stream's rows end with their line: a last line without its end was cut.
    reader.set_stream(flush_each_row);
    let schema = reader.schema().clone();
    let (mut tracked, notice) = prepare(device, links, &schema, input_name, adapt, &policy, warnings)?;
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
                    warnings.warn(&format!("warning: row skipped: {e}"));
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
        let all_closed = push_adaptive_row(&mut tracked, row, schema.time, &mut line);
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
        return Err(cut_row_error(input_name, line_no, cells, schema.columns.len(), stats.rows));
    }
    Ok(stats)
}

/// Append the output row of one input row (`row`, its time in column `time`) tracked through
/// each digit's adaptive filter (or, for a digit without one, the scalar model), the
/// `--adapt` columns after each adapted digit's `<d>_closed`. Returns whether every digit
/// closed.
fn push_adaptive_row(tracked: &mut [Tracked], row: &[f64], time: usize, line: &mut Vec<u8>) -> bool {
    let time_s = row[time];
    push_f64(line, time_s);
    let mut all_closed = true;
    for t in tracked.iter_mut() {
        let s = row_sensors(row, &t.cols);
        let (f, follow) = match t.adapter.as_mut() {
            Some(a) => {
                let r = a.step(time_s, &s);
                (r.forward, r.decision == Decision::Follow)
            }
            None => (t.model.forward(&t.links.links_mm, t.links.segments_mm[1], &s), false),
        };
        let digit = DigitRow::of_forward(t.model, &t.links.segments_mm, &s, &f);
        digit.write_csv(line);
        all_closed &= digit.closed();
        if let Some(a) = &t.adapter {
            write_adapted(line, a, follow);
        }
    }
    line.push(b'\n');
    all_closed
}

/// The error of a live stream that ended in the middle of a row: line `line_no` had `cells`
/// of `columns` cells and no end of line; `rows` rows were written before it.
fn cut_row_error(input_name: &std::path::Path, line_no: usize, cells: usize, columns: usize, rows: usize) -> Error {
    Error::bad_input(
        input_name,
        format!(
            "line {line_no}: the stream ended in the middle of a row ({cells} of {columns} cells, no end of line): that row was not tracked; the {rows} row(s) before it were written"
        ),
    )
}
