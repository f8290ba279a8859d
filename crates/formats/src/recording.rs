//! The exoskeleton recording (docs/formats.md §7): CSV with a header row, `time_s` (seconds,
//! strictly increasing), optional `sync` (0/1), then `<digit>_<sensor>` in degrees — or,
//! when the device file has `[exo_channels]` (docs/formats.md §6.1), the columns as the
//! lab's acquisition labels them, raw counts or degrees, converted into the model's sensor
//! angles by [`decode_sensors`] (through [`SensorChannel::angle_deg`]) in every reader:
//! [`parse_row`] (files, stdin, LSL) and [`ExoRecording::from_columns`] (columns in memory).
//!
//! A recording may hold only some digits; a digit one of whose sensor columns appears must
//! have all of them. Columns that are not part of the contract (an abduction sensor, motor
//! currents, …) are ignored and listed in [`Schema::ignored`] so the caller can print one
//! notice. The reader streams ([`ExoReader`], one row at a time, for `track -`) or loads
//! a whole file ([`ExoRecording::read`]). Errors name the file, the line and the column.
//! Inside the library angles are radians: the reader converts.

use crate::device::Device;
use crate::error::{Error, Result};
use crate::exo_channels::SensorChannel;
use crate::model::{Digit, DigitKind, Sensors};
use std::collections::{BTreeMap, HashSet};
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// Where a digit's sensors sit in the row.
#[derive(Clone, Debug)]
pub struct DigitColumns {
    /// The digit.
    pub digit: Digit,
    /// Digit kind.
    pub kind: DigitKind,
    /// Column index of each sensor, in the device's sensor order.
    pub columns: Vec<usize>,
}

/// The checked header of a recording.
#[derive(Clone, Debug)]
pub struct Schema {
    /// All header names, in file order.
    pub columns: Vec<String>,
    /// Column of `time_s`.
    pub time: usize,
    /// Column of `sync`, if present.
    pub sync: Option<usize>,
    /// Digits present, in device (name) order.
    pub digits: Vec<DigitColumns>,
    /// Columns outside the contract, ignored.
    pub ignored: Vec<String>,
    /// Whether each column is parsed (time, sync, digit sensors).
    parsed: Vec<bool>,
    /// The sensor columns converted by the device's `[exo_channels]` (column, channel);
    /// empty without the table.
    channels: Vec<(usize, SensorChannel)>,
}

impl Schema {
    /// Check a header line against the device.
    pub fn from_header(header: &str, device: &Device, path: &Path) -> Result<Schema> {
        let columns: Vec<String> =
            header.trim_end_matches(['\r', '\n']).split(',').map(|c| c.trim().to_string()).collect();
        let mut seen = HashSet::new();
        for (i, c) in columns.iter().enumerate() {
            if c.is_empty() {
                return Err(Error::bad_input(
                    path,
                    format!("line 1, column {}: empty column name in the header", i + 1),
                ));
            }
            if !seen.insert(c.as_str()) {
                return Err(Error::bad_input(path, format!("line 1, column {} '{c}': duplicated column", i + 1)));
            }
        }
        let find = |name: &str| columns.iter().position(|c| c == name);
        let time_label = device.time_label();
        let time =
            find(time_label).ok_or_else(|| Error::bad_input(path, format!("line 1: missing column '{time_label}'")))?;
        let sync = find(device.sync_label());
        let mut parsed = vec![false; columns.len()];
        parsed[time] = true;
        if let Some(s) = sync {
            parsed[s] = true;
        }
        let mut digits = Vec::new();
        let mut channels = Vec::new();
        for (name, model) in &device.digits {
            let labels = device.sensor_labels(*name).map_err(|e| Error::invalid(path, e))?;
            let mapped = device.sensor_channels(*name);
            if !labels.iter().any(|l| find(l).is_some()) {
                continue;
            }
            let mut cols = Vec::new();
            for (k, label) in labels.iter().enumerate() {
                let i = find(label).ok_or_else(|| {
                    let maps =
                        mapped.map_or(String::new(), |ch| format!("{}: the {name} {}; ", ch[k].key, model.sensors[k]));
                    Error::bad_input(
                        path,
                        format!("line 1: missing column '{label}' ({maps}digit '{name}' needs {})", labels.join(", ")),
                    )
                })?;
                parsed[i] = true;
                cols.push(i);
                if let Some(ch) = mapped {
                    channels.push((i, ch[k].clone()));
                }
            }
            digits.push(DigitColumns { digit: *name, kind: model.kind, columns: cols });
        }
        let ignored = columns.iter().zip(&parsed).filter(|(_, p)| !**p).map(|(c, _)| c.clone()).collect();
        Ok(Schema { columns, time, sync, digits, ignored, parsed, channels })
    }

    /// The digit's columns, if the recording has it.
    pub fn digit(&self, digit: Digit) -> Option<&DigitColumns> {
        self.digits.iter().find(|d| d.digit == digit)
    }

    /// One notice line about ignored columns, if any.
    pub fn ignored_notice(&self, path: &Path) -> Option<String> {
        (!self.ignored.is_empty()).then(|| {
            format!(
                "notice: {}: ignoring {} column(s) outside the recording contract: {}",
                path.display(),
                self.ignored.len(),
                self.ignored.join(", ")
            )
        })
    }
}

/// A streaming reader of an exo recording: checks each row as it is read.
pub struct ExoReader<R> {
    reader: R,
    schema: Schema,
    path: PathBuf,
    line: usize,
    last_time: f64,
    buf: Vec<u8>,
    values: Vec<f64>,
    /// A stream: a last line without its end of line is a cut row ([`ExoReader::set_stream`]).
    stream: bool,
    /// The cut row of a stream: its line number and its cells.
    cut: Option<(usize, usize)>,
    /// The cells' number parser ([`parse_row_with`]).
    number: NumberPrefix,
}

impl<R: BufRead> ExoReader<R> {
    /// Read and check the header. `path` is used in messages (`-` for stdin).
    pub fn new(mut reader: R, device: &Device, path: &Path) -> Result<Self> {
        let mut header = String::new();
        let n = reader.read_line(&mut header).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            return Err(Error::bad_input(path, "empty file: expected a header row starting with time_s"));
        }
        let header = header.trim_start_matches('\u{feff}');
        let schema = Schema::from_header(header, device, path)?;
        let ncol = schema.columns.len();
        Ok(ExoReader {
            reader,
            schema,
            path: path.to_path_buf(),
            line: 1,
            last_time: f64::NEG_INFINITY,
            buf: Vec::new(),
            values: vec![0.0; ncol],
            stream: false,
            cut: None,
            number: parse_plain_prefix,
        })
    }

    /// Read a stream (live input): a row ends with its end of line, so a last line
    /// without one (the stream ended in the middle of a row) is not parsed: the input
    /// ends before it and [`ExoReader::cut_row`] names it. (A file's last line may lack
    /// its end of line.)
    pub fn set_stream(&mut self, stream: bool) {
        self.stream = stream;
    }

    /// Read the cells' numbers with `number` instead of [`parse_plain_prefix`] (benches
    /// compare cell parsers end to end with it; [`parse_row_with`]).
    pub fn set_number_parser(&mut self, number: NumberPrefix) {
        self.number = number;
    }

    /// The line number and cell count of the row a stream ended in the middle of, once
    /// [`ExoReader::next_row`] has returned `None`.
    pub fn cut_row(&self) -> Option<(usize, usize)> {
        self.cut
    }

    /// The header.
    pub fn schema(&self) -> &Schema {
        &self.schema
    }

    /// The current line number (1 = header).
    pub fn line(&self) -> usize {
        self.line
    }

    /// Next data row as values in column order (time and sync as in the file, sensor
    /// angles in degrees: [`decode_sensors`] applied; ignored columns are 0). `None` at
    /// the end of input. Blank lines are skipped.
    pub fn next_row(&mut self) -> Option<Result<&[f64]>> {
        let text = loop {
            self.buf.clear();
            match self.reader.read_until(b'\n', &mut self.buf) {
                Ok(0) => return None,
                Ok(_) => {}
                Err(e) => return Some(Err(Error::io(&self.path, e))),
            }
            self.line += 1;
            let Ok(text) = std::str::from_utf8(&self.buf) else {
                if self.stream && self.buf.last() != Some(&b'\n') {
                    self.cut = Some((self.line, self.buf.split(|&b| b == b',').count()));
                    return None;
                }
                // The line was consumed; it is a bad row, not a broken input.
                return Some(Err(Error::bad_input(&self.path, format!("line {}: not UTF-8 text", self.line))));
            };
            if !text.trim().is_empty() {
                break text;
            }
        };
        if self.stream && !text.ends_with('\n') {
            self.cut = Some((self.line, text.split(',').count()));
            return None;
        }
        let text = text.trim_end_matches(['\r', '\n']);
        let number = self.number;
        Some(parse_row_with(text, &self.schema, &self.path, self.line, self.last_time, &mut self.values, number).map(
            |t| {
                self.last_time = t;
                &self.values[..]
            },
        ))
    }

    /// The reader past the header and the rows read so far (for a caller that reads
    /// the rest itself, as `track` does for a file).
    pub fn into_inner(self) -> R {
        self.reader
    }
}

/// Parse and check one data row (its text without the line ending) of line number
/// `line` into `values` (column order, sensor angles in degrees by [`decode_sensors`];
/// ignored columns are left as they are), requiring its time to be after `last_time`.
/// Returns the row's time.
/// [`ExoReader`] reads every row through this; errors name the file, line and column.
pub fn parse_row(
    text: &str,
    schema: &Schema,
    path: &Path,
    line: usize,
    last_time: f64,
    values: &mut [f64],
) -> Result<f64> {
    parse_row_with(text, schema, path, line, last_time, values, parse_plain_prefix)
}

/// [`parse_row`] with the cells' numbers read by `number` (what the error messages say
/// and which cells are accepted stay those of the general path wherever `number` gives
/// up): benches compare cell parsers through it.
#[inline]
pub fn parse_row_with(
    text: &str,
    schema: &Schema,
    path: &Path,
    line: usize,
    last_time: f64,
    values: &mut [f64],
    number: NumberPrefix,
) -> Result<f64> {
    let ncol = schema.columns.len();
    let b = text.as_bytes();
    // The cells are those of `text.split(',')`, found in the same pass as their numbers.
    let comma = |from: usize| b[from..].iter().position(|&c| c == b',').map_or(b.len(), |p| from + p);
    let mut n = 0;
    let mut pos = 0;
    loop {
        let i = n;
        if i >= ncol {
            return Err(Error::bad_input(
                path,
                format!("line {line}: {} cells, the header has {ncol} columns", text.split(',').count()),
            ));
        }
        n = i + 1;
        let end = if !schema.parsed[i] {
            comma(pos)
        } else {
            match number(&b[pos..]) {
                Some((v, len)) if b.get(pos + len).is_none_or(|&c| c == b',') => {
                    values[i] = v;
                    pos + len
                }
                _ => {
                    let end = comma(pos);
                    let cell = &b[pos..end];
                    values[i] = match number(cell) {
                        Some((v, k)) if k == cell.len() => v,
                        // Anything else (spaces, `inf`, `1e999`, text) takes the general path
                        // and its messages; `number` accepts only what it would accept alike.
                        _ => parse_cell_general(cell, path, line, i, &schema.columns[i])?,
                    };
                    end
                }
            }
        };
        if end == b.len() {
            break;
        }
        pos = end + 1;
    }
    if n != ncol {
        return Err(Error::bad_input(path, format!("line {line}: {n} cells, the header has {ncol} columns")));
    }
    decode_sensors(schema, values).map_err(|i| not_a_count(schema, path, &format!("line {line}"), i, values[i]))?;
    let t = values[schema.time];
    if t <= last_time {
        return Err(time_order_error(schema, path, line, t, last_time));
    }
    Ok(t)
}

/// The sensor cells of a parsed row (`values` in column order), in place: each recorded
/// value becomes its sensor's angle \[deg\] by the device's `[exo_channels]`
/// ([`SensorChannel::angle_deg`]: sign, zero, degrees per count, wrapped into the sensor's
/// range). Without the table there is nothing to convert: the file's degrees stay as they
/// are. `Err(column)`: that column's value is not a whole number of counts.
#[inline]
pub fn decode_sensors(schema: &Schema, values: &mut [f64]) -> std::result::Result<(), usize> {
    for (i, ch) in &schema.channels {
        values[*i] = ch.angle_deg(values[*i]).ok_or(*i)?;
    }
    Ok(())
}

/// The error of a count that is not a whole number, in column `i` at `place` (`line 7`,
/// `row 6`).
fn not_a_count(schema: &Schema, path: &Path, place: &str, i: usize, found: f64) -> Error {
    let key = schema.channels.iter().find(|(c, _)| *c == i).map_or("", |(_, ch)| ch.key.as_str());
    Error::bad_input(
        path,
        format!(
            "{place}, column {} '{}' ({key}): expected a whole number of counts, found {found}",
            i + 1,
            schema.columns[i]
        ),
    )
}

/// The error of a row at `line` whose time `t` does not come after `last_time`.
pub fn time_order_error(schema: &Schema, path: &Path, line: usize, t: f64, last_time: f64) -> Error {
    Error::bad_input(
        path,
        format!(
            "line {line}, column {} 'time_s': time must increase strictly, found {t} after {last_time}",
            schema.time + 1
        ),
    )
}

/// The general cell parser: trims, parses as `f64::from_str` does and requires a finite
/// value; errors name the line and the column.
fn parse_cell_general(cell: &[u8], path: &Path, line: usize, i: usize, column: &str) -> Result<f64> {
    // The line was checked to be UTF-8 and ',' is ASCII, so the cell is UTF-8 too.
    let cell = std::str::from_utf8(cell).unwrap_or_default().trim();
    let v: f64 = cell.parse().map_err(|_| {
        Error::bad_input(path, format!("line {line}, column {} '{column}': expected a number, found '{cell}'", i + 1))
    })?;
    if !v.is_finite() {
        return Err(Error::bad_input(
            path,
            format!("line {line}, column {} '{column}': expected a finite number, found {cell}", i + 1),
        ));
    }
    Ok(v)
}

/// A cell parser of the reader ([`parse_row_with`]): the value and the length of the
/// longest number prefix of a cell's bytes, or `None` where the general path must answer
/// (its messages name the problem). [`parse_plain_prefix`] is the reader's.
pub type NumberPrefix = fn(&[u8]) -> Option<(f64, usize)>;

/// The fast path of the recording's number parser: a decimal
/// `[+-]?digits[.digits][(e|E)[+-]?digits]`, as the recorders and [`push_f64`] write them,
/// to the correctly rounded `f64` that `f64::from_str` gives (`fast_float2`: Eisel–Lemire
/// with a correct fallback). `None` for anything else (spaces, an empty cell, text) and for
/// a non-finite value (`inf`, `nan`, `1e999`): the caller then takes the general path, so
/// the accepted inputs and the error messages are those of `f64::from_str`.
#[inline]
pub fn parse_plain_f64(cell: &[u8]) -> Option<f64> {
    fast_float2::parse::<f64, _>(cell).ok().filter(|v| v.is_finite())
}

/// [`parse_plain_f64`] of the longest number prefix of `s`: the value and the prefix's
/// length, or `None` (no number at the start, a non-finite value). For a cell that ends
/// where the prefix does, this is [`parse_plain_f64`] of the cell.
#[inline]
pub fn parse_plain_prefix(s: &[u8]) -> Option<(f64, usize)> {
    let (v, k) = fast_float2::parse_partial::<f64, _>(s).ok()?;
    v.is_finite().then_some((v, k))
}

/// Sensor readings of one digit from a row, degrees → radians.
#[inline]
pub fn row_sensors(row: &[f64], d: &DigitColumns) -> Sensors {
    let r = |k: usize| row[d.columns[k]].to_radians();
    match d.kind {
        DigitKind::Finger => Sensors { alpha2: r(0), beta2: r(1), gamma2: 0.0, delta1: r(2), delta2: r(3) },
        DigitKind::Thumb => Sensors { alpha2: r(0), beta2: r(1), gamma2: r(2), delta1: r(3), delta2: r(4) },
    }
}

/// A whole exo recording in memory (radians).
#[derive(Clone, Debug)]
pub struct ExoRecording {
    /// The file it came from.
    pub path: PathBuf,
    /// Sample times \[s\], strictly increasing.
    pub time_s: Vec<f64>,
    /// The sync line (0/1), if recorded.
    pub sync: Option<Vec<f64>>,
    /// Sensor readings per digit present \[rad\].
    pub digits: BTreeMap<Digit, Vec<Sensors>>,
    /// Columns that were ignored.
    pub ignored: Vec<String>,
}

impl ExoRecording {
    /// Read and check a whole recording.
    pub fn read(path: &Path, device: &Device) -> Result<ExoRecording> {
        ExoRecording::read_from(crate::files::open_read(path)?, device, path)
    }

    /// [`ExoRecording::read`] from a reader; `path` names it in messages.
    pub fn read_from<R: BufRead>(reader: R, device: &Device, path: &Path) -> Result<ExoRecording> {
        let mut rd = ExoReader::new(reader, device, path)?;
        let schema = rd.schema().clone();
        let mut time_s = Vec::new();
        let mut sync = schema.sync.map(|_| Vec::new());
        let mut digits: BTreeMap<Digit, Vec<Sensors>> = schema.digits.iter().map(|d| (d.digit, Vec::new())).collect();
        while let Some(row) = rd.next_row() {
            let row = row?;
            time_s.push(row[schema.time]);
            if let (Some(s), Some(col)) = (sync.as_mut(), schema.sync) {
                s.push(row[col]);
            }
            for d in &schema.digits {
                digits.get_mut(&d.digit).expect("digit listed in schema").push(row_sensors(row, d));
            }
        }
        if time_s.is_empty() {
            return Err(Error::bad_input(path, "no data rows after the header"));
        }
        Ok(ExoRecording { path: path.to_path_buf(), time_s, sync, digits, ignored: schema.ignored })
    }

    /// A recording held in memory as named columns (the exo CSV's header names, each
    /// column one number per sample, as in the file: degrees, or the device's
    /// `[exo_channels]` labels and units, converted as the file's are), checked as
    /// [`ExoRecording::read`] checks a file: the same header rules, finite numbers, a time
    /// that increases strictly. `name` stands for the file in messages, which name the
    /// row (1 = the first sample) and the column. For callers that hold the samples
    /// already (the Python package's DataFrames and arrays).
    pub fn from_columns(name: &Path, columns: &[(String, Vec<f64>)], device: &Device) -> Result<ExoRecording> {
        if let Some((c, _)) = columns.iter().find(|(c, _)| c.contains([',', '\n', '\r'])) {
            return Err(Error::bad_input(
                name,
                format!("column '{c}': a column name cannot hold a comma or line break"),
            ));
        }
        let header: Vec<&str> = columns.iter().map(|(c, _)| c.as_str()).collect();
        let schema = Schema::from_header(&header.join(","), device, name)?;
        let rows = columns.first().map_or(0, |(_, v)| v.len());
        if let Some((c, v)) = columns.iter().find(|(_, v)| v.len() != rows) {
            return Err(Error::bad_input(
                name,
                format!("column '{c}': {} values, column '{}' has {rows}", v.len(), columns[0].0),
            ));
        }
        if rows == 0 {
            return Err(Error::bad_input(name, "no data rows"));
        }
        let mut row = vec![0.0; columns.len()];
        let mut time_s = Vec::with_capacity(rows);
        let mut sync = schema.sync.map(|_| Vec::with_capacity(rows));
        let mut digits: BTreeMap<Digit, Vec<Sensors>> =
            schema.digits.iter().map(|d| (d.digit, Vec::with_capacity(rows))).collect();
        let mut last_time = f64::NEG_INFINITY;
        for r in 0..rows {
            for (i, (c, v)) in columns.iter().enumerate() {
                if schema.parsed[i] && !v[r].is_finite() {
                    return Err(Error::bad_input(
                        name,
                        format!("row {}, column {} '{c}': expected a finite number, found {}", r + 1, i + 1, v[r]),
                    ));
                }
                row[i] = v[r];
            }
            decode_sensors(&schema, &mut row)
                .map_err(|i| not_a_count(&schema, name, &format!("row {}", r + 1), i, row[i]))?;
            let t = row[schema.time];
            if t <= last_time {
                return Err(Error::bad_input(
                    name,
                    format!(
                        "row {}, column {} 'time_s': time must increase strictly, found {t} after {last_time}",
                        r + 1,
                        schema.time + 1
                    ),
                ));
            }
            last_time = t;
            time_s.push(t);
            if let (Some(s), Some(col)) = (sync.as_mut(), schema.sync) {
                s.push(row[col]);
            }
            for d in &schema.digits {
                digits.get_mut(&d.digit).expect("digit listed in schema").push(row_sensors(&row, d));
            }
        }
        Ok(ExoRecording { path: name.to_path_buf(), time_s, sync, digits, ignored: schema.ignored })
    }

    /// The digit's readings, or an error naming the file.
    pub fn digit(&self, digit: Digit) -> Result<&[Sensors]> {
        self.digits
            .get(&digit)
            .map(Vec::as_slice)
            .ok_or_else(|| Error::bad_input(&self.path, format!("the recording has no columns for digit '{digit}'")))
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.time_s.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.time_s.is_empty()
    }
}

/// Append a float as its shortest round-trip decimal.
#[inline]
pub fn push_f64(out: &mut Vec<u8>, v: f64) {
    if !v.is_finite() {
        out.extend_from_slice(b"NaN");
        return;
    }
    let mut b = zmij::Buffer::new();
    let s = b.format_finite(v);
    let s = s.strip_suffix(".0").unwrap_or(s);
    // zmij writes ryu's digits and layout except a positive exponent's sign (`1e+16`
    // where ryu, and so our files, have `1e16`).
    // (A byte scan: `split_once("e+")` builds a substring searcher per call; below 1e15
    // no exponent is positive, so there is nothing to scan for.)
    let s = s.as_bytes();
    if v.abs() < 1e15 {
        push_short(out, s);
        return;
    }
    match s.iter().position(|&b| b == b'+') {
        Some(p) => {
            out.extend_from_slice(&s[..p]);
            out.extend_from_slice(&s[p + 1..]);
        }
        None => out.extend_from_slice(s),
    }
}

/// `out.extend_from_slice(s)` for a number's text (at most 24 bytes here) by copies of
/// fixed sizes, with no call to `memcpy` (which was 5 % of `track`): 32 zero bytes are
/// appended, `s` is copied over them as two overlapping pieces of the largest power of
/// two not above its length, and the rest is cut off. (Through a buffer on the stack
/// instead, the overlapping stores stalled the load that read them back.)
#[inline(always)]
fn push_short(out: &mut Vec<u8>, s: &[u8]) {
    let n = s.len();
    if n > 32 {
        out.extend_from_slice(s);
        return;
    }
    let start = out.len();
    out.extend_from_slice(&[0u8; 32]);
    let t = &mut out[start..start + 32];
    if n >= 16 {
        t[..16].copy_from_slice(&s[..16]);
        t[n - 16..n].copy_from_slice(&s[n - 16..]);
    } else if n >= 8 {
        t[..8].copy_from_slice(&s[..8]);
        t[n - 8..n].copy_from_slice(&s[n - 8..]);
    } else if n >= 4 {
        t[..4].copy_from_slice(&s[..4]);
        t[n - 4..n].copy_from_slice(&s[n - 4..]);
    } else if n > 0 {
        t[0] = s[0];
        t[n - 1] = s[n - 1];
        t[n / 2] = s[n / 2];
    }
    out.truncate(start + n);
}

/// Write an exo recording atomically (`digits` holds radians): in degrees under
/// `<digit>_<sensor>`, or with the device's `[exo_channels]` under its labels and in its
/// unit ([`SensorChannel::value_for`]: counts are the nearest whole count).
/// `digits`: (name, kind, readings) in the order the columns should appear.
pub fn write_exo_csv(
    path: &Path,
    time_s: &[f64],
    sync: Option<&[f64]>,
    digits: &[(Digit, DigitKind, &[Sensors])],
    device: &Device,
) -> Result<()> {
    let mut out = crate::files::AtomicFile::create(path)?;
    let mut line: Vec<u8> = Vec::with_capacity(256);
    line.extend_from_slice(device.time_label().as_bytes());
    if sync.is_some() {
        line.push(b',');
        line.extend_from_slice(device.sync_label().as_bytes());
    }
    for (name, _, _) in digits {
        for label in device.sensor_labels(*name)? {
            line.push(b',');
            line.extend_from_slice(label.as_bytes());
        }
    }
    line.push(b'\n');
    let channels: Vec<Option<&[SensorChannel]>> = digits.iter().map(|(d, _, _)| device.sensor_channels(*d)).collect();
    for i in 0..time_s.len() {
        push_f64(&mut line, time_s[i]);
        if let Some(s) = sync {
            line.push(b',');
            push_f64(&mut line, s[i]);
        }
        for ((_, kind, readings), channels) in digits.iter().zip(&channels) {
            for (k, v) in readings[i].to_vec(*kind).into_iter().enumerate() {
                line.push(b',');
                let deg = v.to_degrees();
                push_f64(&mut line, channels.map_or(deg, |ch| ch[k].value_for(deg)));
            }
        }
        line.push(b'\n');
        if line.len() > 1 << 16 {
            out.writer().write_all(&line).map_err(|e| Error::io(path, e))?;
            line.clear();
        }
    }
    out.writer().write_all(&line).map_err(|e| Error::io(path, e))?;
    out.commit()
}

#[cfg(test)]
mod tests {
    use super::{parse_plain_f64, push_f64};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The reference printer: ryu, as `push_f64` was written before zmij.
    fn ryu_text(v: f64) -> String {
        let mut b = ryu::Buffer::new();
        let s = if v.is_finite() { b.format_finite(v) } else { "NaN" };
        s.strip_suffix(".0").unwrap_or(s).to_string()
    }

    fn zmij_text(v: f64) -> String {
        let mut out = Vec::new();
        push_f64(&mut out, v);
        String::from_utf8(out).unwrap()
    }

    /// `parse_plain_f64` is `str::parse` where it answers, bit for bit.
    fn check_parse(s: &str) {
        if let Some(v) = parse_plain_f64(s.as_bytes()) {
            let r: f64 = s.parse().unwrap_or_else(|_| panic!("fast path accepted '{s}', from_str rejects it"));
            assert_eq!(v.to_bits(), r.to_bits(), "'{s}'");
        }
    }

    #[test]
    fn printing_is_ryus() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let special = [
            0.0,
            -0.0,
            1.0,
            -1.0,
            1e15,
            9.999999999999999e14,
            -1e15,
            5e15,
            9.999999999999998e15,
            1e16,
            -1e16,
            1e17,
            1.5e300,
            1e-7,
            5e-324,
            f64::MAX,
            f64::MIN_POSITIVE,
            123456.0,
            0.1,
            f64::NAN,
            f64::INFINITY,
        ];
        for v in special {
            assert_eq!(zmij_text(v), ryu_text(v), "{v:e}");
        }
        for _ in 0..200_000 {
            let bits = f64::from_bits(rng.random::<u64>());
            let angle = rng.random_range(-360.0..360.0f64);
            let small = angle * 10f64.powi(rng.random_range(-20..20));
            for v in [bits, angle, small, angle.round()] {
                assert_eq!(zmij_text(v), ryu_text(v), "{v:e}");
            }
        }
    }

    /// Long mantissas (2^53 … 2^64, the 17-digit shortest decimals of most angles) with
    /// up to 22 fraction digits: every one is from_str's, ties (odd integers above 2^53)
    /// included; and a prefix ends where the cell does.
    #[test]
    fn long_mantissas_are_from_str() {
        use super::parse_plain_prefix;
        let mut rng = ChaCha8Rng::seed_from_u64(13);
        for _ in 0..300_000 {
            let m: u64 = rng.random_range((1u64 << 53)..u64::MAX);
            let m = m / 10u64.pow(rng.random_range(0..3));
            let s = m.to_string();
            let cut = rng.random_range(0..=s.len());
            let k = s.len() - cut;
            for t in [format!("{}.{}", &s[..cut], &s[cut..]), format!("{m}e-{}", rng.random_range(0..=22)), s.clone()] {
                check_parse(&t);
                let r: f64 = t.parse().unwrap();
                assert_eq!(
                    parse_plain_f64(t.as_bytes()).map(f64::to_bits),
                    Some(r.to_bits()),
                    "{t} ({k} fraction digits)"
                );
                let row = format!("{t},1.5");
                assert_eq!(
                    parse_plain_prefix(row.as_bytes()).map(|(v, n)| (v.to_bits(), n)),
                    Some((r.to_bits(), t.len())),
                    "{row}"
                );
            }
        }
        // Exact halves between doubles: odd multiples of 2^(e-1) written as integers.
        for _ in 0..100_000 {
            let e = rng.random_range(1..11u32);
            let m: u64 = rng.random_range((1u64 << 52)..(1u64 << 53));
            let Some(half) = (2 * m + 1).checked_mul(1 << (e - 1)) else { continue };
            check_parse(&half.to_string());
            check_parse(&format!("{half}.000"));
        }
    }

    /// Every cell of the committed exo recordings (datasets/example-lab) reads to the bits
    /// `f64::from_str` gives.
    #[test]
    fn committed_recordings_parse_as_from_str() {
        let lab = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../datasets/example-lab");
        let mut cells = 0;
        for subject in std::fs::read_dir(&lab).unwrap() {
            let exo = subject.unwrap().path().join("exo");
            let Ok(files) = std::fs::read_dir(&exo) else { continue };
            for f in files {
                let text = std::fs::read_to_string(f.unwrap().path()).unwrap();
                for c in text.lines().skip(1).flat_map(|l| l.split(',')) {
                    let want: f64 = c.parse().unwrap();
                    assert_eq!(parse_plain_f64(c.as_bytes()).map(f64::to_bits), Some(want.to_bits()), "'{c}'");
                    cells += 1;
                }
            }
        }
        assert!(cells > 100_000, "{cells} cells");
    }

    #[test]
    fn parsing_is_from_str() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for s in [
            "0",
            "-0",
            "+0",
            "1",
            "-1.5",
            "0.0",
            "00012.5000",
            "1e5",
            "1E-5",
            "1e",
            "e5",
            ".",
            "-",
            "+",
            ".5",
            "5.",
            "-.5",
            "1.e3",
            "1e+3",
            "1e-400",
            "1e400",
            "-1e400",
            "inf",
            "NaN",
            "",
            " 1",
            "1 ",
            "1,0",
            "1..2",
            "1e5.5",
            "9007199254740992",
            "9007199254740993",
            "123456789012345678901234567890",
            "0.000000000000000000000000001",
            "1e-22",
            "1e22",
            "1e23",
            "4.9e-324",
            "2.2250738585072014e-308",
            "1.7976931348623157e308",
            "1.7976931348623159e308",
            "0x10",
            "1_0",
            "١",
        ] {
            check_parse(s);
        }
        assert_eq!(parse_plain_f64(b"45.720890625351466"), Some(45.720890625351466));
        assert_eq!(parse_plain_f64(b"1e400"), None, "non-finite goes to the general path");
        assert_eq!(parse_plain_f64(b" 1"), None, "spaces go to the general path");
        for _ in 0..200_000 {
            // What the recorders write: shortest round-trip decimals …
            let v = f64::from_bits(rng.random::<u64>());
            let a = rng.random_range(-360.0..360.0f64) * 10f64.powi(rng.random_range(-12..12));
            for v in [v, a] {
                let s = ryu_text(v);
                check_parse(&s);
                if v.is_finite() {
                    assert_eq!(parse_plain_f64(s.as_bytes()).map(f64::to_bits), Some(v.to_bits()), "{s}");
                }
            }
            // … and other decimals: fixed precision, long mantissas, odd exponents.
            check_parse(&format!("{:.*}", rng.random_range(0..25), a));
            let digits: String =
                (0..rng.random_range(1..40)).map(|_| char::from(b'0' + rng.random_range(0..10u8))).collect();
            let cut = rng.random_range(0..=digits.len());
            check_parse(&format!("{}.{}e{}", &digits[..cut], &digits[cut..], rng.random_range(-340..340)));
            check_parse(&format!("-{}{}", &digits[..cut], &digits[cut..]));
            // Plain decimals of up to 25 digits (the short form's 19 and beyond), alone
            // and as the prefix of a row.
            let d = &digits[..digits.len().min(rng.random_range(1..26))];
            let cut = rng.random_range(0..=d.len());
            for t in [format!("{}.{}", &d[..cut], &d[cut..]), format!("-{}.{}", &d[..cut], &d[cut..]), d.to_string()] {
                check_parse(&t);
                if let Ok(r) = t.parse::<f64>() {
                    let row = format!("{t},2");
                    let got = super::parse_plain_prefix(row.as_bytes()).map(|(v, n)| (v.to_bits(), n));
                    assert_eq!(got, Some((r.to_bits(), t.len())), "{row}");
                }
            }
        }
    }
}

#[cfg(test)]
mod channel_tests {
    //! The exo recording through a device's `[exo_channels]` (docs/formats.md §6.1).
    use super::*;

    fn device(name: &str) -> Device {
        Device::load(&Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../pipelines/devices")).join(name)).unwrap()
    }

    /// Readings over each sensor's whole mechanical range, on the 360/4096 grid.
    fn readings(model: &crate::model::DigitModel, n: usize) -> Vec<Sensors> {
        let q = 360.0f64 / 4096.0;
        (0..n)
            .map(|i| {
                let v: Vec<f64> = model
                    .sensor_range
                    .iter()
                    .map(|(lo, hi)| {
                        let deg = lo.to_degrees() + (hi - lo).to_degrees() * (i as f64 / (n - 1) as f64);
                        ((deg / q).round() * q).to_radians()
                    })
                    .collect();
                Sensors::from_slice(model.kind, &v)
            })
            .collect()
    }

    /// Written in counts and read back, in a file and as columns in memory: every angle is
    /// the reading (to the last bit of its degrees), the labels are the device's, and every
    /// count a whole number in [0, 4096) — wrapped where the range crosses a turn.
    #[test]
    fn counts_round_trip_through_a_file_and_columns() {
        let lab = device("maestro-lab.toml");
        let n = 401;
        let time: Vec<f64> = (0..n).map(|i| i as f64 / 100.0).collect();
        let sync: Vec<f64> = (0..n).map(|i| f64::from(u8::from(i > 200))).collect();
        let data: Vec<(Digit, DigitKind, Vec<Sensors>)> =
            lab.digits.iter().map(|(d, m)| (*d, m.kind, readings(m, n))).collect();
        let refs: Vec<(Digit, DigitKind, &[Sensors])> = data.iter().map(|(d, k, r)| (*d, *k, r.as_slice())).collect();
        let dir = std::env::temp_dir().join(format!("exocal-formats-counts-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("lab.csv");
        write_exo_csv(&path, &time, Some(&sync), &refs, &lab).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let from_file = ExoRecording::read(&path, &lab).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        assert_eq!(&header[..4], ["TIME", "TTL", "POT_01", "POT_02"]);
        let mut columns: Vec<(String, Vec<f64>)> = header.iter().map(|h| (h.to_string(), Vec::new())).collect();
        let mut near_the_wrap = [false; 2];
        for line in text.lines().skip(1) {
            for (k, cell) in line.split(',').enumerate() {
                columns[k].1.push(cell.parse().unwrap());
                if k >= 2 {
                    let c: i64 = cell.parse().unwrap_or_else(|_| panic!("'{cell}' is not a whole count"));
                    assert!((0..4096).contains(&c));
                    near_the_wrap[0] |= c < 50;
                    near_the_wrap[1] |= c > 4045;
                }
            }
        }
        assert_eq!(near_the_wrap, [true, true], "some sensor's counts wrap at 4096");
        let from_columns = ExoRecording::from_columns(Path::new("<columns>"), &columns, &lab).unwrap();
        assert_eq!(from_file.time_s, time);
        assert_eq!(from_file.sync.as_deref(), Some(sync.as_slice()));
        for rec in [&from_file, &from_columns] {
            for (d, kind, want) in &data {
                for (got, want) in rec.digits[d].iter().zip(want) {
                    let deg = |s: &Sensors| s.to_vec(*kind).iter().map(|v| v.to_degrees()).collect::<Vec<_>>();
                    for (g, w) in deg(got).iter().zip(deg(want)) {
                        assert!((g - w).abs() <= 1e-12, "{d}: {g} vs {w}");
                    }
                }
            }
        }
        assert_eq!(from_file.digits, from_columns.digits);
        // Streamed (track's path): the same angles, in degrees in the row.
        let mut rd = ExoReader::new(text.as_bytes(), &lab, &path).unwrap();
        let schema = rd.schema().clone();
        let first = row_sensors(rd.next_row().unwrap().unwrap(), schema.digit(Digit::Thumb).unwrap());
        assert_eq!(first, from_file.digits[&Digit::Thumb][0]);
    }

    /// A count that is not a whole number names the file, the line or row, the column and
    /// the key; a label the recording lacks names the label and the sensor it maps.
    #[test]
    fn bad_counts_and_missing_labels_name_the_place() {
        let lab = device("maestro-lab.toml");
        let p = Path::new("lab.csv");
        let header = "TIME,TTL,POT_01,POT_02,POT_03,POT_04";
        let ok = format!("{header}\n0,0,205,1871,2480,3902\n");
        let rec = ExoRecording::read_from(ok.as_bytes(), &lab, p);
        assert!(rec.is_ok(), "{rec:?}");
        let bad = format!("{header}\n0,0,205,1871,2480,3902\n0.01,0,205,1871.5,2480,3902\n");
        let e = ExoRecording::read_from(bad.as_bytes(), &lab, p).unwrap_err().to_string();
        assert_eq!(
            e,
            "lab.csv: line 3, column 4 'POT_02' (exo_channels.index_beta2): expected a whole number of counts, found 1871.5"
        );
        let cols: Vec<(String, Vec<f64>)> = header
            .split(',')
            .zip([[0.0, 0.1], [0.0, 0.0], [205.0, 205.0], [1871.0, 1871.0], [2480.0, 2480.25], [3902.0, 3902.0]])
            .map(|(h, v)| (h.to_string(), v.to_vec()))
            .collect();
        let e = ExoRecording::from_columns(Path::new("<flat>"), &cols, &lab).unwrap_err().to_string();
        assert_eq!(
            e,
            "<flat>: row 2, column 5 'POT_03' (exo_channels.index_delta1): expected a whole number of counts, found 2480.25"
        );
        let missing = "TIME,TTL,POT_01,POT_02,POT_03\n0,0,205,1871,2480\n";
        let e = ExoRecording::read_from(missing.as_bytes(), &lab, p).unwrap_err().to_string();
        assert_eq!(
            e,
            "lab.csv: line 1: missing column 'POT_04' (exo_channels.index_delta2: the index delta2; digit 'index' needs POT_01, POT_02, POT_03, POT_04)"
        );
        // The twin's own names mean nothing to the lab device: its time column is TIME.
        let twin = "time_s,index_alpha2,index_beta2,index_delta1,index_delta2\n0,1,2,3,4\n";
        let e = ExoRecording::read_from(twin.as_bytes(), &lab, p).unwrap_err().to_string();
        assert_eq!(e, "lab.csv: line 1: missing column 'TIME'");
        // Without the table nothing changes: degrees, any decimal.
        let plain = device("maestro-twin.toml");
        let rec = ExoRecording::read_from(twin.replace("0,1,2", "0,1.5,2").as_bytes(), &plain, p).unwrap();
        assert_eq!(rec.digits[&Digit::Index][0].alpha2, 1.5f64.to_radians());
    }
}
