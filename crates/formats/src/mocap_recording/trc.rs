//! OpenSim TRC marker files (docs/formats.md §6 "Mocap recordings"), tab-separated:
//!
//! ```text
//! PathFileType  4  (X/Y/Z)  walk.trc
//! DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
//! 100       100         5          3           mm     100           1                   5
//! Frame#  Time  LASI        RASI        ...
//!               X1  Y1  Z1  X2  Y2  Z2  ...
//! 1       0.00  ...
//! ```
//!
//! Line 3 gives the values of the keys on line 2 (matched by name, in any order):
//! `DataRate` is the frame rate, `NumMarkers` the marker count, `Units` the unit of the
//! coordinates (`mm`, `cm`, `m`, …; converted to mm), `NumFrames` the data rows that
//! follow. Line 4 holds `Frame#`, `Time` and one label per marker over three columns;
//! line 5 the axis names. Blank lines before the data are skipped. Each data row has
//! `Frame#`, `Time` and three cells per marker; an empty cell or `NaN` (any case) in a
//! marker's cells is a gap. Cells past the last marker must be blank (OpenSim writes a
//! trailing tab). Frame `i` (0-based) is at `i / DataRate`; the `Time` column is not
//! read. A TRC file has no analog channels.
//!
//! The writer writes this layout in the recording's unit when it is `mm` or `m` (else
//! mm), each coordinate as the shortest decimal that reads back to the same f64, a gap as
//! three empty cells.

use super::text::{cell, lines, mm_per_unit, point, push_coord, short};
use super::{MocapError, MocapFormat, MocapRecording};

/// Parse TRC text; `name` is the file name used in messages.
pub(crate) fn parse(text: &str, name: &str) -> Result<MocapRecording, MocapError> {
    let mut it = lines(text);
    let mut next = |what: &str| {
        it.next().ok_or_else(|| {
            MocapError::header(name, format!("the file ends before its {what} (a TRC header has five lines)"))
        })
    };
    let (n1, l1) = next("first line")?;
    if !l1.trim_start().starts_with("PathFileType") {
        return Err(MocapError::line(name, n1, format!("expected 'PathFileType' (a TRC file), found '{}'", short(l1))));
    }
    let (_, keys) = next("key line (DataRate, NumMarkers, Units, …)")?;
    let (n3, values) = next("line of header values")?;
    let keys: Vec<&str> = keys.split('\t').map(str::trim).collect();
    let values: Vec<&str> = values.split('\t').map(str::trim).collect();
    let value = |key: &str| -> Result<&str, MocapError> {
        let k = keys
            .iter()
            .position(|k| k.eq_ignore_ascii_case(key))
            .ok_or_else(|| MocapError::line(name, 2, format!("no key '{key}' (keys: {})", keys.join(", "))))?;
        match values.get(k) {
            Some(v) if !v.is_empty() => Ok(v),
            _ => Err(MocapError::line(name, n3, format!("no value for '{key}' (column {})", k + 1))),
        }
    };
    let number = |key: &str| -> Result<f64, MocapError> {
        let v = value(key)?;
        v.parse::<f64>().map_err(|_| MocapError::line(name, n3, format!("{key}: '{v}' is not a number")))
    };
    let rate_hz = number("DataRate")?;
    if !(rate_hz > 0.0 && rate_hz.is_finite()) {
        return Err(MocapError::line(name, n3, format!("DataRate: {rate_hz}, expected a positive frame rate")));
    }
    let whole = |key: &str| -> Result<usize, MocapError> {
        let v = number(key)?;
        if v >= 0.0 && v.fract() == 0.0 && v <= 1e9 {
            Ok(v as usize)
        } else {
            Err(MocapError::line(name, n3, format!("{key}: {v}, expected a whole number ≥ 0")))
        }
    };
    let n_markers = whole("NumMarkers")?;
    let declared_frames = whole("NumFrames")?;
    let units = value("Units")?.to_string();
    let mm = mm_per_unit(&units).ok_or_else(|| {
        MocapError::line(name, n3, format!("Units: '{units}', expected a length unit (mm, cm, m, in)"))
    })?;

    let (n4, label_line) = next("label line (Frame#, Time, marker names)")?;
    let labels = marker_labels(name, n4, label_line, n_markers)?;
    next("line of axis names (X1, Y1, Z1, …)")?;

    let width = 2 + 3 * n_markers;
    let mut points = Vec::with_capacity(declared_frames * n_markers);
    let mut frames = 0;
    for (n, line) in it {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split('\t').collect();
        let blank_tail = cells.iter().skip(width).all(|c| c.trim().is_empty());
        if cells.len() < width || !blank_tail {
            let used = cells.iter().rposition(|c| !c.trim().is_empty()).map_or(0, |p| p + 1);
            return Err(MocapError::line(
                name,
                n,
                format!(
                    "{} columns, expected {width} (Frame#, Time and 3 × {n_markers} markers)",
                    if cells.len() < width { cells.len() } else { used }
                ),
            ));
        }
        for m in 0..n_markers {
            let mut xyz = [None; 3];
            for (a, v) in xyz.iter_mut().enumerate() {
                let col = 2 + 3 * m + a;
                *v = cell(cells[col]).map_err(|bad| {
                    MocapError::line(
                        name,
                        n,
                        format!(
                            "column {} ({} of '{}'): '{bad}' is not a number",
                            col + 1,
                            ["X", "Y", "Z"][a],
                            labels[m]
                        ),
                    )
                })?;
            }
            points.push(point(xyz[0], xyz[1], xyz[2], mm));
        }
        frames += 1;
    }
    if frames != declared_frames {
        return Err(MocapError::line(
            name,
            n3,
            format!("NumFrames = {declared_frames}, but the file has {frames} data rows"),
        ));
    }
    Ok(MocapRecording {
        format: MocapFormat::Trc,
        labels,
        rate_hz,
        frames,
        points,
        units,
        analog_labels: Vec::new(),
        analog_rate_hz: 0.0,
        analog: Vec::new(),
        sidecars: Vec::new(),
    })
}

/// The marker names of the label line (`n4`, `Frame#`, `Time`, then each name above its
/// three columns): one for each of the `NumMarkers` markers, none beyond.
fn marker_labels(name: &str, n4: usize, label_line: &str, n_markers: usize) -> Result<Vec<String>, MocapError> {
    let cells: Vec<&str> = label_line.split('\t').collect();
    let labels: Vec<String> =
        (0..n_markers).map(|m| cells.get(2 + 3 * m).map(|s| s.trim().to_string()).unwrap_or_default()).collect();
    if let Some(m) = labels.iter().position(String::is_empty) {
        return Err(MocapError::line(
            name,
            n4,
            format!("marker {} of NumMarkers = {n_markers} has no label in column {}", m + 1, 3 + 3 * m),
        ));
    }
    if let Some((k, extra)) = cells.iter().enumerate().skip(2 + 3 * n_markers).find(|(_, c)| !c.trim().is_empty()) {
        return Err(MocapError::line(
            name,
            n4,
            format!("column {}: label '{}' beyond the NumMarkers = {n_markers} markers", k + 1, extra.trim()),
        ));
    }
    Ok(labels)
}

/// The TRC text of `r` (module docs); `name`'s file name goes on line 1.
pub(crate) fn to_string(r: &MocapRecording, name: &str) -> Result<String, MocapError> {
    r.check(name, MocapFormat::Trc)?;
    let units = if r.units.trim().eq_ignore_ascii_case("m") { "m" } else { "mm" };
    let mm = if units == "m" { 1000.0 } else { 1.0 };
    let file = std::path::Path::new(name).file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let n = r.labels.len();
    let mut out = Vec::with_capacity(64 + r.frames * (8 + n * 36));
    let rate = {
        let mut b = Vec::new();
        crate::recording::push_f64(&mut b, r.rate_hz);
        String::from_utf8(b).expect("ASCII")
    };
    out.extend_from_slice(format!("PathFileType\t4\t(X/Y/Z)\t{file}\n").as_bytes());
    out.extend_from_slice(
        b"DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames\n",
    );
    out.extend_from_slice(format!("{rate}\t{rate}\t{}\t{n}\t{units}\t{rate}\t1\t{}\n", r.frames, r.frames).as_bytes());
    out.extend_from_slice(b"Frame#\tTime");
    for l in &r.labels {
        out.extend_from_slice(format!("\t{l}\t\t").as_bytes());
    }
    out.extend_from_slice(b"\n\t");
    for k in 1..=n {
        out.extend_from_slice(format!("\tX{k}\tY{k}\tZ{k}").as_bytes());
    }
    out.extend_from_slice(b"\n\n");
    for f in 0..r.frames {
        out.extend_from_slice(format!("{}\t", f + 1).as_bytes());
        crate::recording::push_f64(&mut out, f as f64 / r.rate_hz);
        for m in 0..n {
            match r.point(f, m) {
                Some(p) => {
                    for v in p {
                        out.push(b'\t');
                        push_coord(&mut out, v, mm);
                    }
                }
                None => out.extend_from_slice(b"\t\t\t"),
            }
        }
        out.push(b'\n');
    }
    Ok(String::from_utf8(out).expect("ASCII numbers and UTF-8 labels"))
}
