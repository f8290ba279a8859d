//! Vicon Nexus CSV exports (docs/formats.md §6 "Mocap recordings"): comma-separated
//! sections, each
//!
//! ```text
//! Trajectories                       section name
//! 100                                its rate [Hz]
//! ,,Subject:LASI,,,Subject:RASI,,,   one name per group of columns
//! Frame,Sub Frame,X,Y,Z,X,Y,Z        column names
//! ,,mm,mm,mm,mm,mm,mm                units
//! 1,0,…                              data rows, up to a blank line or the end
//! ```
//!
//! `Trajectories` gives the markers: a label (`Subject:Marker` as Nexus writes it; the
//! marker is also found by the part after `:`) over its `X`, `Y`, `Z` columns, each in
//! the unit of its units cell (mm, cm, m, …; converted to mm); an empty cell is a gap.
//! `Devices` gives the analog channels: one row per analog sample (`Sub Frame` counts
//! the samples within a frame), a channel labelled by its column name, its rate on the
//! section's rate line. Other sections (`Model Outputs`, `Joints`, `Segments`, …) are
//! read past. A file without a `Trajectories` section has no markers; its frame rate is
//! the Devices rate over the samples per frame. Frame `i` (0-based) is at `i / rate`.
//!
//! The writer writes a `Devices` section when there are analog channels (rate, the
//! channel names as the device name row and the column row, `V` as unit), a blank line
//! and the `Trajectories` section in millimetres, each number as the shortest decimal that
//! reads back to the same f64, a gap as three empty cells.

use super::text::{cell, lines, mm_per_unit, point, push_coord};
use super::{MocapError, MocapFormat, MocapRecording};
use crate::recording::push_f64;

/// One section: its name's line number, rate, group row, column row, unit row and data rows.
struct Section<'a> {
    line: usize,
    name: &'a str,
    rate: f64,
    groups: Vec<&'a str>,
    columns: Vec<&'a str>,
    units: Vec<&'a str>,
    rows: Vec<(usize, Vec<&'a str>)>,
}

fn cells(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

fn blank(line: &str) -> bool {
    line.split(',').all(|c| c.trim().is_empty())
}

/// Split the file into its sections.
fn sections<'a>(text: &'a str, name: &str) -> Result<Vec<Section<'a>>, MocapError> {
    let mut it = lines(text).peekable();
    let mut out = Vec::new();
    loop {
        while it.peek().is_some_and(|(_, l)| blank(l)) {
            it.next();
        }
        let Some((n, head)) = it.next() else { break };
        let title = cells(head)[0];
        if title.parse::<f64>().is_ok() || title.is_empty() {
            return Err(MocapError::line(
                name,
                n,
                format!("expected a section name (Devices, Trajectories, …), found '{}'", super::text::short(head)),
            ));
        }
        let mut next = |what: &str| {
            it.next().ok_or_else(|| MocapError::line(name, n, format!("section '{title}' ends before its {what}")))
        };
        let (rn, rate_line) = next("rate line")?;
        let rate_cell = cells(rate_line)[0];
        let rate = match rate_cell.parse::<f64>() {
            Ok(r) if r > 0.0 && r.is_finite() => r,
            _ => {
                return Err(MocapError::line(
                    name,
                    rn,
                    format!("section '{title}': rate '{rate_cell}', expected a positive number [Hz]"),
                ))
            }
        };
        let (_, groups) = next("name row")?;
        let (cn, columns) = next("column row (Frame, Sub Frame, …)")?;
        let (_, units) = next("units row")?;
        let columns = cells(columns);
        if columns.len() < 2 || !columns[0].eq_ignore_ascii_case("Frame") {
            return Err(MocapError::line(
                name,
                cn,
                format!("section '{title}': expected the columns 'Frame,Sub Frame,…'"),
            ));
        }
        let mut rows = Vec::new();
        while let Some((n, l)) = it.peek().copied() {
            if blank(l) {
                break;
            }
            it.next();
            rows.push((n, cells(l)));
        }
        out.push(Section { line: n, name: title, rate, groups: cells(groups), columns, units: cells(units), rows });
    }
    Ok(out)
}

/// The analog channels of the Devices section `d` into `r` (labels, rate, one value per
/// channel and row; every cell a number).
fn read_devices(d: &Section, name: &str, r: &mut MocapRecording) -> Result<(), MocapError> {
    let width = d.columns.len();
    r.analog_labels = d.columns[2..].iter().map(|s| s.to_string()).collect();
    r.analog_rate_hz = d.rate;
    r.analog = vec![Vec::with_capacity(d.rows.len()); width - 2];
    for (n, row) in &d.rows {
        if row.len() != width {
            return Err(MocapError::line(name, *n, format!("Devices: {} columns, expected {width}", row.len())));
        }
        for (k, ch) in r.analog.iter_mut().enumerate() {
            match cell(row[2 + k]) {
                Ok(Some(v)) => ch.push(v),
                Ok(None) => {
                    return Err(MocapError::line(
                        name,
                        *n,
                        format!("Devices: column {} ({}) is empty", k + 3, d.columns[2 + k]),
                    ))
                }
                Err(bad) => {
                    return Err(MocapError::line(
                        name,
                        *n,
                        format!("Devices: column {} ({}): '{bad}' is not a number", k + 3, d.columns[2 + k]),
                    ))
                }
            }
        }
    }
    Ok(())
}

/// Parse the text of a Nexus CSV export; `name` is the file name used in messages.
pub(crate) fn parse(text: &str, name: &str) -> Result<MocapRecording, MocapError> {
    let secs = sections(text, name)?;
    if secs.is_empty() {
        return Err(MocapError::header(name, "no section: expected a Vicon Nexus CSV export (Devices, Trajectories)"));
    }
    let find = |t: &str| secs.iter().find(|s| s.name.eq_ignore_ascii_case(t));
    let mut r = MocapRecording {
        format: MocapFormat::NexusCsv,
        labels: Vec::new(),
        rate_hz: 0.0,
        frames: 0,
        points: Vec::new(),
        units: "mm".into(),
        analog_labels: Vec::new(),
        analog_rate_hz: 0.0,
        analog: Vec::new(),
        sidecars: Vec::new(),
    };
    if let Some(d) = find("Devices") {
        read_devices(d, name, &mut r)?;
    }
    match find("Trajectories") {
        Some(t) => {
            r.rate_hz = t.rate;
            let width = t.columns.len();
            let mut starts = Vec::new();
            for (c, g) in t.groups.iter().enumerate().skip(2) {
                if g.is_empty() {
                    continue;
                }
                let axes: Vec<&str> = (0..3).map(|a| t.columns.get(c + a).copied().unwrap_or("")).collect();
                if !axes.iter().zip(["X", "Y", "Z"]).all(|(a, w)| a.eq_ignore_ascii_case(w)) {
                    return Err(MocapError::line(
                        name,
                        t.line + 3,
                        format!(
                            "Trajectories: marker '{g}' in column {}: expected the columns X, Y, Z, found {}",
                            c + 1,
                            axes.join(", ")
                        ),
                    ));
                }
                let unit = t.units.get(c).copied().unwrap_or("");
                let mm = mm_per_unit(unit).ok_or_else(|| {
                    MocapError::line(
                        name,
                        t.line + 4,
                        format!("Trajectories: column {} ({g} X): unit '{unit}', expected mm, cm or m", c + 1),
                    )
                })?;
                if r.labels.is_empty() {
                    r.units = unit.to_string();
                }
                r.labels.push(g.to_string());
                starts.push((c, mm));
            }
            r.points.reserve(t.rows.len() * starts.len());
            for (n, row) in &t.rows {
                if row.len() != width {
                    return Err(MocapError::line(
                        name,
                        *n,
                        format!("Trajectories: {} columns, expected {width}", row.len()),
                    ));
                }
                for (m, &(c, mm)) in starts.iter().enumerate() {
                    let mut xyz = [None; 3];
                    for (a, v) in xyz.iter_mut().enumerate() {
                        *v = cell(row[c + a]).map_err(|bad| {
                            MocapError::line(
                                name,
                                *n,
                                format!(
                                    "Trajectories: column {} ({} {}): '{bad}' is not a number",
                                    c + a + 1,
                                    r.labels[m],
                                    ["X", "Y", "Z"][a]
                                ),
                            )
                        })?;
                    }
                    r.points.push(point(xyz[0], xyz[1], xyz[2], mm));
                }
            }
            r.frames = t.rows.len();
        }
        None => {
            let d = find("Devices").expect("a section exists");
            let frame = |row: &Vec<&str>| row.first().and_then(|f| f.parse::<i64>().ok());
            let (first, last) = (d.rows.first().and_then(|(_, r)| frame(r)), d.rows.last().and_then(|(_, r)| frame(r)));
            if let (Some(a), Some(b)) = (first, last) {
                r.frames = (b - a + 1).max(0) as usize;
                if r.frames > 0 {
                    r.rate_hz = d.rate * r.frames as f64 / d.rows.len() as f64;
                }
            }
        }
    }
    Ok(r)
}

/// The Nexus CSV text of `r` (module docs).
pub(crate) fn to_string(r: &MocapRecording) -> String {
    let mut out = Vec::with_capacity(256 + r.frames * (8 + r.labels.len() * 36));
    let num = |v: f64| {
        let mut b = Vec::new();
        push_f64(&mut b, v);
        String::from_utf8(b).expect("ASCII")
    };
    if !r.analog.is_empty() {
        let c = r.analog.len();
        let k = r.analog[0].len();
        let spf = (r.analog_rate_hz / r.rate_hz).round().max(1.0) as usize;
        out.extend_from_slice(
            format!("Devices\n{}\n,,{}\n", num(r.analog_rate_hz), r.analog_labels.join(",")).as_bytes(),
        );
        out.extend_from_slice(
            format!("Frame,Sub Frame,{}\n,,{}\n", r.analog_labels.join(","), vec!["V"; c].join(",")).as_bytes(),
        );
        for s in 0..k {
            out.extend_from_slice(format!("{},{}", s / spf + 1, s % spf).as_bytes());
            for ch in &r.analog {
                out.push(b',');
                push_f64(&mut out, ch[s]);
            }
            out.push(b'\n');
        }
        out.push(b'\n');
    }
    out.extend_from_slice(format!("Trajectories\n{}\n,", num(r.rate_hz)).as_bytes());
    for l in &r.labels {
        out.extend_from_slice(format!(",{l},,").as_bytes());
    }
    out.extend_from_slice(b"\nFrame,Sub Frame");
    for _ in &r.labels {
        out.extend_from_slice(b",X,Y,Z");
    }
    out.extend_from_slice(b"\n,");
    for _ in &r.labels {
        out.extend_from_slice(b",mm,mm,mm");
    }
    out.push(b'\n');
    for f in 0..r.frames {
        out.extend_from_slice(format!("{},0", f + 1).as_bytes());
        for m in 0..r.labels.len() {
            match r.point(f, m) {
                Some(p) => {
                    for v in p {
                        out.push(b',');
                        push_coord(&mut out, v, 1.0);
                    }
                }
                None => out.extend_from_slice(b",,,"),
            }
        }
        out.push(b'\n');
    }
    String::from_utf8(out).expect("ASCII numbers and UTF-8 labels")
}
