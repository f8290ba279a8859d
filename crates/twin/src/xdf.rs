//! The twin's trials as one LabRecorder XDF session per subject (`simulate --format xdf`;
//! docs/formats.md §6.2 "XDF sessions", docs/twin.md §5 "Streams").
//!
//! `DIR/<subject>/session.xdf` holds three streams recorded one after the other on a
//! session timeline, each on its own machine's clock with ClockOffset chunks every
//! [`CLOCK_OFFSET_PERIOD_S`] (so a reader has to correct the timestamps to line the
//! streams up):
//! - [`EXO_STREAM`] (type `Exo`, the exo rate, `double64`; `int16` or `int32` for raw
//!   counts): the exo CSV's columns after its time column, labelled as in the CSV, with
//!   their units (`deg`, or `counts` for a device whose `[exo_channels]` records raw
//!   counts; the sync line's `V`);
//! - [`MOCAP_STREAM`] (type `Mocap`, the mocap rate, `float32`): every marker of the C3D
//!   as `<label>_X`, `_Y`, `_Z` in metres (unit `m`, as LSL motion-capture apps write it),
//!   NaN in a gap;
//! - [`EVENTS_STREAM`] (type `Markers`, irregular, `string`): `<trial> start` before the
//!   trial's first sample and `<trial> end` after its last (by [`EVENT_MARGIN_S`]).
//!
//! Trial k's exo sample i is at session time `T_k + i / exo_hz`, its mocap frame f at
//! `T_k + offset_s + f / mocap_hz` (the trial's true offset), so the offset the shared
//! clock gives is the truth to rounding. A machine's clock reads `(t − a) / (1 + b)` at
//! recorder time t; its ClockOffset chunks carry `a + b · local time`, the drift `b` and
//! intercept `a` per stream being [`EXO_CLOCK`], [`MOCAP_CLOCK`] and [`EVENTS_CLOCK`].

use super::{SubjectOut, TrialOut, DIGITS};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::exo_channels::{counts_per_turn, ChannelUnit};
use crate::formats::xdf::{Element, StreamSpec, XdfError, XdfWriter};

/// The session file in a subject folder.
pub const SESSION_FILE: &str = "session.xdf";
/// Stream names.
pub const EXO_STREAM: &str = "ExoSensors";
pub const MOCAP_STREAM: &str = "MocapMarkers";
pub const EVENTS_STREAM: &str = "TrialEvents";
/// Recorder time of the session's first trial \[s\] (an LSL clock reads the machine's uptime).
pub const SESSION_START_S: f64 = 4817.25;
/// Pause between one trial's end event and the next trial's start event \[s\].
pub const TRIAL_GAP_S: f64 = 2.0;
/// Start event this long before a trial's first sample, end event after its last \[s\].
pub const EVENT_MARGIN_S: f64 = 0.05;
/// ClockOffset chunks this often \[s\], as LabRecorder measures them.
pub const CLOCK_OFFSET_PERIOD_S: f64 = 5.0;
/// Clocks (intercept a \[s\], drift b) of the exo, mocap and recorder machines.
pub const EXO_CLOCK: (f64, f64) = (-3127.5, 25e-6);
pub const MOCAP_CLOCK: (f64, f64) = (861.125, -15e-6);
pub const EVENTS_CLOCK: (f64, f64) = (0.0, 0.0);
/// Samples per Samples chunk (one second at the rates of the twin).
const CHUNK_S: f64 = 1.0;

const EXO_ID: u32 = 1;
const MOCAP_ID: u32 = 2;
const EVENTS_ID: u32 = 3;

/// The event names of a trial.
pub fn start_event(trial: &str) -> String {
    format!("{trial} start")
}

pub fn end_event(trial: &str) -> String {
    format!("{trial} end")
}

/// A machine's clock: local time at recorder time `t`, and the offset it reports.
fn local((a, b): (f64, f64), t: f64) -> f64 {
    (t - a) / (1.0 + b)
}

fn stream_info(name: &str, kind: &str, channels: &[(String, &str)], rate_hz: f64, format: &str) -> Element {
    let chans = channels
        .iter()
        .map(|(label, unit)| {
            Element::node("channel", vec![Element::leaf("label", label.clone()), Element::leaf("unit", *unit)])
        })
        .collect();
    Element::node(
        "info",
        vec![
            Element::leaf("name", name),
            Element::leaf("type", kind),
            Element::leaf("channel_count", channels.len().to_string()),
            Element::leaf("nominal_srate", if rate_hz > 0.0 { rate_hz.to_string() } else { "0".to_string() }),
            Element::leaf("channel_format", format),
            Element::leaf("source_id", format!("exocal-twin-{name}")),
            Element::node("desc", vec![Element::node("channels", chans)]),
        ],
    )
}

/// The exo columns of a trial as the exo CSV has them after its time column: the sync
/// line when recorded, then each digit's sensors under the device's labels, in degrees or,
/// for a device whose `[exo_channels]` records raw counts, in counts
/// ([`crate::exo_channels::SensorChannel::value_for`], as the CSV writer does).
fn exo_channels(t: &TrialOut, device: &Device) -> Result<Vec<(String, &'static str, Vec<f64>)>> {
    let mut out = Vec::new();
    if let Some(s) = &t.sync {
        out.push((device.sync_label().to_string(), "V", s.clone()));
    }
    let unit = match device.exo_channels.as_ref().map(|c| c.unit) {
        Some(ChannelUnit::Counts { .. }) => "counts",
        _ => "deg",
    };
    for (d, name) in DIGITS.iter().enumerate() {
        let model = device.digit(*name)?;
        let channels = device.sensor_channels(*name);
        for (k, label) in device.sensor_labels(*name)?.into_iter().enumerate() {
            let values = t.readings[d]
                .iter()
                .map(|s| {
                    let deg = s.to_vec(model.kind)[k].to_degrees();
                    channels.map_or(deg, |ch| ch[k].value_for(deg))
                })
                .collect();
            out.push((label, unit, values));
        }
    }
    Ok(out)
}

/// The exo stream's `channel_format`: `double64` for degrees; for raw counts the integer
/// an ADC stream carries, `int16` when a turn is at most 32768 counts (a 12-bit
/// potentiometer's 4096), else `int32`.
fn exo_format(device: &Device) -> &'static str {
    match device.exo_channels.as_ref().map(|c| c.unit) {
        Some(ChannelUnit::Counts { degrees_per_count }) => match counts_per_turn(degrees_per_count) {
            Some(n) if n <= 32768.0 => "int16",
            _ => "int32",
        },
        _ => "double64",
    }
}

/// Recorder-time windows per trial: (trial start T_k, start event, end event).
fn timeline(s: &SubjectOut, mocap_hz: impl Fn(&TrialOut) -> f64) -> Vec<(f64, f64, f64)> {
    let mut out = Vec::with_capacity(s.trials.len());
    let mut next = SESSION_START_S;
    for t in &s.trials {
        let exo_end = t.time_s.last().copied().unwrap_or(0.0);
        let frames = t.mocap.frames.max(1);
        let mocap_end = t.timing.offset_s + (frames - 1) as f64 / mocap_hz(t);
        let first = t.time_s.first().copied().unwrap_or(0.0).min(t.timing.offset_s);
        let start = next;
        let base = start + EVENT_MARGIN_S - first;
        let end = base + exo_end.max(mocap_end) + EVENT_MARGIN_S;
        out.push((base, start, end));
        next = end + TRIAL_GAP_S;
    }
    out
}

/// The session of one subject as XDF bytes; `file` names it in errors.
pub fn session_bytes(s: &SubjectOut, device: &Device, file: &str) -> Result<Vec<u8>> {
    let wr = |e: XdfError| -> Error { e.into() };
    let header = Element::node("info", vec![Element::leaf("version", "1.0")]);
    let mut w = XdfWriter::new(file, &header);
    let Some(first) = s.trials.first() else {
        return Err(Error::inconsistent(format!("{file}: a session needs at least one trial")));
    };
    let exo_rate = 1.0 / (first.time_s.get(1).copied().unwrap_or(1.0) - first.time_s[0]);
    let exo_cols = exo_channels(first, device)?;
    let exo_labels: Vec<(String, &str)> = exo_cols.iter().map(|(l, u, _)| (l.clone(), *u)).collect();
    let mocap_labels: Vec<(String, &str)> =
        first.mocap.labels.iter().flat_map(|l| ["X", "Y", "Z"].map(|a| (format!("{}_{a}", l.trim()), "m"))).collect();
    let mocap_rate = first.mocap.point_rate_hz;
    w.stream_header(&StreamSpec {
        id: EXO_ID,
        info: stream_info(EXO_STREAM, "Exo", &exo_labels, exo_rate, exo_format(device)),
    })
    .map_err(wr)?;
    w.stream_header(&StreamSpec {
        id: MOCAP_ID,
        info: stream_info(MOCAP_STREAM, "Mocap", &mocap_labels, mocap_rate, "float32"),
    })
    .map_err(wr)?;
    w.stream_header(&StreamSpec {
        id: EVENTS_ID,
        info: stream_info(EVENTS_STREAM, "Markers", &[("event".to_string(), "")], 0.0, "string"),
    })
    .map_err(wr)?;
    let windows = timeline(s, |t| t.mocap.point_rate_hz);
    let session_end = windows.last().map_or(SESSION_START_S, |w| w.2) + CLOCK_OFFSET_PERIOD_S;
    let clocks = [(EXO_ID, EXO_CLOCK), (MOCAP_ID, MOCAP_CLOCK), (EVENTS_ID, EVENTS_CLOCK)];
    let mut next_offset = SESSION_START_S - CLOCK_OFFSET_PERIOD_S;
    let mut offsets_until = |w: &mut XdfWriter, until: f64| -> Result<()> {
        while next_offset <= until {
            for (id, clock) in clocks {
                let tl = local(clock, next_offset);
                w.clock_offset(id, tl, clock.0 + clock.1 * tl).map_err(wr)?;
            }
            next_offset += CLOCK_OFFSET_PERIOD_S;
        }
        Ok(())
    };
    for (t, &(base, start, end)) in s.trials.iter().zip(&windows) {
        let name = &t.plan.name;
        let cols = exo_channels(t, device)?;
        if cols.len() != exo_labels.len() || cols.iter().zip(&exo_labels).any(|(c, l)| c.0 != l.0) {
            return Err(Error::inconsistent(format!(
                "{file}: trial '{name}' has other exo columns than the first trial"
            )));
        }
        if t.mocap.labels != first.mocap.labels {
            return Err(Error::inconsistent(format!("{file}: trial '{name}' has other markers than the first trial")));
        }
        offsets_until(&mut w, start)?;
        w.text_samples(EVENTS_ID, &[local(EVENTS_CLOCK, start)], &[start_event(name)]).map_err(wr)?;
        // exo and mocap in chunks of CHUNK_S, interleaved in time as a recorder writes them
        let n_exo = t.time_s.len();
        let n_mocap = t.mocap.frames;
        let nm = t.mocap.labels.len();
        let mocap_hz = t.mocap.point_rate_hz;
        let (mut i, mut f) = (0, 0);
        let mut chunk_end = base + CHUNK_S;
        while i < n_exo || f < n_mocap {
            let i1 = i + t.time_s[i..].iter().take_while(|x| base + **x < chunk_end).count();
            if i1 > i {
                let stamps: Vec<f64> = t.time_s[i..i1].iter().map(|x| local(EXO_CLOCK, base + x)).collect();
                let mut values = Vec::with_capacity((i1 - i) * cols.len());
                for k in i..i1 {
                    values.extend(cols.iter().map(|c| c.2[k]));
                }
                w.numeric_samples(EXO_ID, &stamps, &values).map_err(wr)?;
            }
            let mut f1 = f;
            while f1 < n_mocap && base + t.timing.offset_s + f1 as f64 / mocap_hz < chunk_end {
                f1 += 1;
            }
            if f1 > f {
                let stamps: Vec<f64> =
                    (f..f1).map(|k| local(MOCAP_CLOCK, base + t.timing.offset_s + k as f64 / mocap_hz)).collect();
                let mut values = Vec::with_capacity((f1 - f) * nm * 3);
                for k in f..f1 {
                    for m in 0..nm {
                        match t.mocap.point(k, m) {
                            Some(p) => values.extend(p.iter().map(|v| v / 1000.0)),
                            None => values.extend([f64::NAN; 3]),
                        }
                    }
                }
                w.numeric_samples(MOCAP_ID, &stamps, &values).map_err(wr)?;
            }
            (i, f) = (i1, f1);
            offsets_until(&mut w, chunk_end)?;
            chunk_end += CHUNK_S;
            w.boundary();
        }
        w.text_samples(EVENTS_ID, &[local(EVENTS_CLOCK, end)], &[end_event(name)]).map_err(wr)?;
    }
    offsets_until(&mut w, session_end)?;
    for id in [EXO_ID, MOCAP_ID, EVENTS_ID] {
        w.stream_footer(id, &Element::node("info", vec![Element::leaf("writer", "exocal twin")])).map_err(wr)?;
    }
    Ok(w.finish())
}
