//! File input tracked in parallel ([`track_chunked`]): chunks of whole lines read on this
//! thread, tracked on the rayon pool and written strictly in input order, so the bytes and
//! the first bad row are those of [`crate::track_stream`] whatever the thread count
//! (docs/formats.md §7).

use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::LinksFile;
use crate::formats::recording::{parse_row, time_order_error, ExoReader, Schema};
use crate::model::fast::LANES;
use crate::row::{header, push_rows};
use crate::tracked::{prepare, Tracked};
use crate::{TrackOptions, TrackStats};
use std::io::{BufRead, Read, Write};
use std::path::Path;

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
/// (cleared): the rows up to the first bad one, as [`crate::track_stream`] writes them, with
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
pub(crate) fn count_newlines(b: &[u8]) -> usize {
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

/// [`crate::track_stream`] for file input, in parallel: the rows are read in chunks of whole
/// lines (`chunk_bytes` each, at least), tracked on the rayon pool and written strictly
/// in input order, so the output and the error (the first bad row in file order, with
/// its line) are those of [`crate::track_stream`] whatever the thread count or chunk size.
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
pub(crate) fn track_chunked_on<R: BufRead, W: Write>(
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
    let (tracked, notice) = prepare(device, links, &schema, input_name, None, &opts.policy, opts.warnings)?;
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
