//! `exocal track` (docs/formats.md §7): an exo recording (file or stdin stream) and a links file
//! → joint angles, fingertips, redundant-sensor residuals and closure, one output row per
//! input row.
//!
//! Output columns, per digit in the links file (name order): index/middle
//! `<d>_mcp_deg, <d>_pip_deg, <d>_tip_x_mm, <d>_tip_y_mm, <d>_delta1_res_deg,
//! <d>_delta2_res_deg, <d>_closed`; thumb `thumb_cmc_deg, thumb_mcp_deg, thumb_ip_deg,
//! thumb_tip_x_mm, thumb_tip_y_mm, thumb_delta1_res_deg, thumb_delta2p_res_deg,
//! thumb_closed`. Joint and sensor names come from the device file. `*_res_deg` is the
//! predicted minus the measured redundant sensor, wrapped to (−180°, 180°]. Numbers are
//! shortest round-trip decimals.
//!
//! File input is all or nothing: a bad row is an error (exit 2) and the output file
//! appears only when the whole input was good. Live input (`--input -`) serves a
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
//! residuals are those of the adapted links, and per digit four columns follow
//! `<d>_closed`: `<d>_x1_mm, <d>_y1_mm` (the adapted links) and `<d>_x1_sd_mm,
//! <d>_y1_sd_mm` (their standard deviations). Constant memory, bounded work per row.
//!
//! A digit of the recording that the links file lacks is not tracked; the notice says so.
//! The links file must be made for the `--device` (its `device` name).

use crate::adapt::{Adapter, Baseline};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::geometry::wrap;
use crate::links::{DigitLinks, LinksFile};
use crate::model::DigitModel;
use crate::recording::{push_f64, row_sensors, DigitColumns, ExoReader};
use crate::settings::AdaptSettings;
use std::io::{BufRead, Write};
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
}

/// The output header for the tracked digits.
fn header(tracked: &[Tracked]) -> String {
    let mut h = String::from("time_s");
    for t in tracked {
        let d = &t.model.name;
        for j in &t.model.joints {
            h.push_str(&format!(",{d}_{j}_deg"));
        }
        h.push_str(&format!(",{d}_tip_x_mm,{d}_tip_y_mm"));
        for s in &t.model.sensors[t.model.sensors.len() - 2..] {
            h.push_str(&format!(",{d}_{s}_res_deg"));
        }
        h.push_str(&format!(",{d}_closed"));
        if let Some(a) = &t.adapter {
            let names = t.model.kind.link_names();
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_mm", names[*i]));
            }
            for i in a.adapted() {
                h.push_str(&format!(",{d}_{}_sd_mm", names[*i]));
            }
        }
    }
    h.push('\n');
    h
}

/// Track a stream: read rows from `input`, write rows to `output`. `input_name` names
/// the input in messages. With `flush_each_row`, every row is flushed as written. Every
/// bad row is an error ([`track_stream_adapt`] has the tolerant live-input policy and the
/// online adaptation).
pub fn track_stream<R: BufRead, W: Write>(
    device: &Device,
    links: &LinksFile,
    input: R,
    input_name: &Path,
    output: &mut W,
    output_name: &Path,
    flush_each_row: bool,
) -> Result<TrackStats> {
    track_stream_adapt(device, links, input, input_name, output, output_name, flush_each_row, true, None)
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
    let d = &model.name;
    let baseline: Baseline = match dl.extra.get("adapt_baseline") {
        Some(v) => serde_json::from_value(v.clone())
            .map_err(|e| Error::bad_input(links_name, format!("digit '{d}': key adapt_baseline: {e}")))?,
        None => {
            return Err(Error::bad_input(
                links_name,
                format!("digit '{d}': --adapt needs the key adapt_baseline, which `exocal calibrate` writes"),
            ))
        }
    };
    let idx = crate::adapt::adapted_indices(model, &settings.links).map_err(Error::Usage)?;
    let se: Option<Vec<f64>> = dl
        .extra
        .get("identifiability")
        .and_then(|i| i.get("standard_errors_mm"))
        .and_then(|v| serde_json::from_value(v.clone()).ok());
    let prior: Vec<f64> = idx
        .iter()
        .map(|&i| se.as_ref().and_then(|s| s.get(i).copied()).filter(|x| x.is_finite()).unwrap_or(settings.prior_sd_mm))
        .collect();
    Adapter::new(model, &dl.links_mm, dl.segments_mm[1], baseline, &prior, trials, settings).map_err(Error::Usage)
}

/// [`track_stream`] with the live-input policy — with `flush_each_row` (live input) a bad
/// row is skipped with a warning unless `strict` (module docs) — and an optional online
/// adaptation of the links (`--adapt`): the filter's settings, the tracking trials since
/// calibration and the links file's name.
#[allow(clippy::too_many_arguments)]
pub fn track_stream_adapt<R: BufRead, W: Write>(
    device: &Device,
    links: &LinksFile,
    input: R,
    input_name: &Path,
    output: &mut W,
    output_name: &Path,
    flush_each_row: bool,
    strict: bool,
    adapt: Option<(&AdaptSettings, f64, &Path)>,
) -> Result<TrackStats> {
    let tolerant = flush_each_row && !strict;
    let mut reader = ExoReader::new(input, device, input_name)?;
    let schema = reader.schema().clone();
    let mut tracked = Vec::new();
    for (name, dl) in &links.digits {
        let model = device.digit(name).map_err(Error::Usage)?;
        let cols = schema.digit(name).cloned().ok_or_else(|| {
            Error::bad_input(
                input_name,
                format!("line 1: the links file has digit '{name}' but the recording has no '{name}_*' columns"),
            )
        })?;
        let adapter = match adapt {
            Some((settings, trials, links_name)) => Some(adapter_for(model, dl, settings, trials, links_name)?),
            None => None,
        };
        tracked.push(Tracked { model, links: dl, cols, adapter });
    }
    let untracked: Vec<&str> =
        schema.digits.iter().map(|d| d.name.as_str()).filter(|d| !links.digits.contains_key(*d)).collect();
    let untracked_notice = (!untracked.is_empty()).then(|| {
        format!(
            "notice: {}: digit(s) {} recorded but not in the links file: not tracked",
            input_name.display(),
            untracked.join(", ")
        )
    });
    let notice = match (schema.ignored_notice(input_name), untracked_notice) {
        (Some(a), Some(b)) => Some(format!("{a}\n{b}")),
        (a, b) => a.or(b),
    };
    let io = |e| Error::io(output_name, e);
    output.write_all(header(&tracked).as_bytes()).map_err(io)?;
    if flush_each_row {
        output.flush().map_err(io)?;
    }
    let mut stats = TrackStats { notice, ..Default::default() };
    let mut line = Vec::with_capacity(512);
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
            Err(e) => return Err(e),
        };
        line.clear();
        push_f64(&mut line, row[schema.time]);
        let mut all_closed = true;
        let time = row[schema.time];
        for t in tracked.iter_mut() {
            let s = row_sensors(row, &t.cols);
            let f = match t.adapter.as_mut() {
                Some(a) => a.step(time, &s).forward,
                None => t.model.forward(&t.links.links_mm, t.links.segments_mm[1], &s),
            };
            for j in 0..t.model.kind.n_joints() {
                line.push(b',');
                push_f64(&mut line, f.theta[j].to_degrees());
            }
            let tip = t.model.fingertip(&f.theta, &t.links.segments_mm);
            line.push(b',');
            push_f64(&mut line, tip.x);
            line.push(b',');
            push_f64(&mut line, tip.y);
            line.push(b',');
            push_f64(&mut line, wrap(f.delta_hat[0] - s.delta1).to_degrees());
            line.push(b',');
            push_f64(&mut line, wrap(f.delta_hat[1] - s.delta2).to_degrees());
            line.extend_from_slice(if f.closed { b",1" } else { b",0" });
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
    output.flush().map_err(io)?;
    Ok(stats)
}

/// `exocal track --device FILE --links FILE [--input FILE|-] [--output FILE|-] [--strict]`.
pub fn run(device_path: &Path, links_path: &Path, input: &str, output: &str, strict: bool) -> Result<TrackStats> {
    run_adapt(device_path, links_path, input, output, strict, None)
}

/// [`run`], with `--adapt` when `adapt` holds the filter's settings and the tracking
/// trials recorded since the calibration (`--adapt-trials`).
pub fn run_adapt(
    device_path: &Path,
    links_path: &Path,
    input: &str,
    output: &str,
    strict: bool,
    adapt: Option<(&AdaptSettings, f64)>,
) -> Result<TrackStats> {
    let adapt = adapt.map(|(a, k)| (a, k, links_path));
    let device = Device::load(device_path)?;
    let links = LinksFile::load(links_path, &device)?;
    let stream = input == "-";
    let in_name = Path::new(input);
    let run_with = |rd: &mut dyn BufRead| -> Result<TrackStats> {
        if output == "-" {
            let stdout = std::io::stdout();
            let mut w = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
            track_stream_adapt(&device, &links, rd, in_name, &mut w, Path::new("<stdout>"), stream, strict, adapt)
        } else if stream {
            let out_path = Path::new(output);
            let mut w = crate::util::LiveFile::create(out_path)?;
            track_stream_adapt(&device, &links, rd, in_name, &mut w, out_path, true, strict, adapt)
        } else {
            let out_path = Path::new(output);
            let mut f = crate::util::AtomicFile::create(out_path)?;
            let stats = track_stream_adapt(&device, &links, rd, in_name, f.writer(), out_path, false, strict, adapt)?;
            f.commit()?;
            Ok(stats)
        }
    };
    if stream {
        let stdin = std::io::stdin();
        let mut lock = stdin.lock();
        run_with(&mut lock)
    } else {
        let file = std::fs::File::open(in_name).map_err(|e| Error::io(in_name, e))?;
        // A file of known size gets a progress bar over its bytes (terminal only).
        let size = file.metadata().map(|m| m.len()).unwrap_or(0);
        let bar = crate::progress::bytes_bar(size, "track");
        let mut rd = std::io::BufReader::with_capacity(1 << 16, bar.wrap_read(file));
        let stats = run_with(&mut rd);
        bar.finish_and_clear();
        stats
    }
}
