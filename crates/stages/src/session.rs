//! LabRecorder XDF sessions as the recordings of a subject's trials (docs/formats.md
//! §6.2 "XDF sessions").
//!
//! `subject.json`'s `session` names one XDF file and three of its streams: the exo stream
//! (its channels labelled as the exo CSV's columns, the time column aside: with a device's
//! `[exo_channels]` the lab's labels, in counts or degrees), the mocap stream
//! (channels `<marker>_X`, `_Y`, `_Z`, each with its unit in `desc/channels/channel/unit`:
//! `m`/`meters`/`metres`, `cm`/`centimeters`, `mm`/`millimeters`; a missing coordinate,
//! NaN, is a gap) and the event stream (strings). A trial is the samples of each stream
//! whose timestamps lie between its `start_event` and `end_event` (inclusive; the first
//! occurrence of the start event, then the first occurrence of the end event after it).
//!
//! Timestamps are the recorder's, corrected per clock segment from the ClockOffset chunks
//! as pyxdf does ([`crate::formats::xdf`]), so exo and mocap share one clock: the trial's
//! exo times start at 0 at its first exo sample, its mocap times at 0 at its first mocap
//! sample, and `lsl_offset_s` = first mocap timestamp − first exo timestamp is the offset
//! `sync` takes as method `lsl` (docs/twin.md §6).

use crate::error::{Error, Result};
use crate::formats::c3d::{C3d, Processor};
pub use crate::formats::subject_file::SessionEntry;
use crate::formats::xdf::{Stream, Values, Xdf};
use std::path::{Path, PathBuf};

/// A session read: the file and its three streams (checked: numeric exo and mocap
/// streams, a string event stream, mocap channels in X/Y/Z triplets with known units).
pub struct Session {
    /// The file as `subject.json` names it, and its path.
    file: PathBuf,
    pub path: PathBuf,
    xdf: Xdf,
    exo: usize,
    mocap: usize,
    events: usize,
    /// Our column name per exo channel (the channel labels).
    exo_labels: Vec<String>,
    /// Marker labels and, per marker, its X, Y, Z channel and the factor to mm.
    markers: Vec<(String, [(usize, f64); 3])>,
}

/// One trial cut from a session.
pub struct SessionTrial {
    /// Exo columns: the time column (0 at the trial's first exo sample), then the channels.
    pub exo_columns: Vec<(String, Vec<f64>)>,
    /// The mocap samples as a motion-capture recording (markers in mm).
    pub mocap: C3d,
    /// Mocap sample times \[s\], 0 at the trial's first mocap sample.
    pub mocap_time_s: Vec<f64>,
    /// First mocap timestamp − first exo timestamp on the recorder's clock \[s\].
    pub lsl_offset_s: f64,
}

/// The factor from a channel's unit to millimetres.
fn unit_to_mm(unit: &str) -> Option<f64> {
    Some(match unit.trim().to_ascii_lowercase().as_str() {
        "m" | "meter" | "meters" | "metre" | "metres" => 1000.0,
        "cm" | "centimeter" | "centimeters" | "centimetre" | "centimetres" => 10.0,
        "mm" | "millimeter" | "millimeters" | "millimetre" | "millimetres" => 1.0,
        _ => return None,
    })
}

impl Session {
    /// Reads the session file and finds its streams.
    pub fn open(subject_dir: &Path, entry: &SessionEntry) -> Result<Session> {
        let path = subject_dir.join(&entry.xdf);
        if !path.is_file() {
            return Err(Error::bad_input(&path, "session.xdf: XDF session not found"));
        }
        let xdf = Xdf::read(&path)?;
        let find = |key: &str, name: &str| -> Result<usize> {
            xdf.streams.iter().position(|s| s.name == name).ok_or_else(|| {
                let present: Vec<String> = xdf.streams.iter().map(|s| format!("'{}' ({})", s.name, s.kind)).collect();
                Error::bad_input(
                    &path,
                    format!(
                        "session.{key}: no stream named '{name}'; the file's streams: {}",
                        if present.is_empty() { "none".to_string() } else { present.join(", ") }
                    ),
                )
            })
        };
        let exo = find("exo_stream", &entry.exo_stream)?;
        let mocap = find("mocap_stream", &entry.mocap_stream)?;
        let events = find("events_stream", &entry.events_stream)?;
        let bad = |s: &Stream, m: String| Error::bad_input(&path, format!("stream '{}' (id {}): {m}", s.name, s.id));
        for k in [exo, mocap] {
            let s = &xdf.streams[k];
            if !matches!(s.values, Values::Numeric(_)) {
                return Err(bad(s, format!("channel_format {}: expected numbers", s.format.name())));
            }
        }
        let ev = &xdf.streams[events];
        if !matches!(ev.values, Values::Text(_)) || ev.channel_count < 1 {
            return Err(bad(ev, format!("channel_format {}: expected strings (event names)", ev.format.name())));
        }
        let es = &xdf.streams[exo];
        let exo_labels = es.channel_labels();
        if exo_labels.len() != es.channel_count || exo_labels.iter().any(|l| l.trim().is_empty()) {
            return Err(bad(
                es,
                format!(
                    "expected a label per channel in desc/channels/channel/label ({} channels, {} labelled)",
                    es.channel_count,
                    exo_labels.iter().filter(|l| !l.trim().is_empty()).count()
                ),
            ));
        }
        let exo_labels = exo_labels.into_iter().map(|l| l.trim().to_string()).collect();
        let ms = &xdf.streams[mocap];
        let labels = ms.channel_labels();
        let units = ms.channel_field("unit");
        if labels.len() != ms.channel_count {
            return Err(bad(
                ms,
                format!(
                    "{} channels but {} in desc/channels (expected <marker>_X|Y|Z each)",
                    ms.channel_count,
                    labels.len()
                ),
            ));
        }
        let mut markers: Vec<(String, [(usize, f64); 3])> = Vec::new();
        for (c, label) in labels.iter().enumerate() {
            let label = label.trim();
            let axis = label.rsplit_once('_').and_then(|(m, a)| {
                let k = match a {
                    "X" | "x" => 0,
                    "Y" | "y" => 1,
                    "Z" | "z" => 2,
                    _ => return None,
                };
                Some((m, k))
            });
            let Some((marker, k)) = axis else {
                return Err(bad(ms, format!("channel {} '{label}': expected <marker>_X, _Y or _Z", c + 1)));
            };
            let unit = units[c].trim();
            let Some(factor) = unit_to_mm(unit) else {
                return Err(bad(
                    ms,
                    format!("channel {} '{label}': unit '{unit}', expected m, meters, cm, mm or millimeters", c + 1),
                ));
            };
            let slot = match markers.iter().position(|(m, _)| m == marker) {
                Some(i) => i,
                None => {
                    markers.push((marker.to_string(), [(usize::MAX, 0.0); 3]));
                    markers.len() - 1
                }
            };
            if markers[slot].1[k].0 != usize::MAX {
                return Err(bad(ms, format!("channel {} '{label}': a second channel for this coordinate", c + 1)));
            }
            markers[slot].1[k] = (c, factor);
        }
        if let Some((m, _)) = markers.iter().find(|(_, ch)| ch.iter().any(|(c, _)| *c == usize::MAX)) {
            return Err(bad(ms, format!("marker '{m}': expected channels {m}_X, {m}_Y and {m}_Z")));
        }
        Ok(Session { file: entry.xdf.clone(), path, xdf, exo, mocap, events, exo_labels, markers })
    }

    fn events(&self) -> (&[f64], &[String]) {
        let s = &self.xdf.streams[self.events];
        match &s.values {
            Values::Text(v) => (&s.time_stamps, v),
            Values::Numeric(_) => unreachable!("checked in open"),
        }
    }

    /// The event names of the session, in order, each once.
    pub fn event_names(&self) -> Vec<&str> {
        let (_, v) = self.events();
        let n = self.xdf.streams[self.events].channel_count;
        let mut out: Vec<&str> = Vec::new();
        for e in v.iter().step_by(n) {
            if !out.contains(&e.as_str()) {
                out.push(e);
            }
        }
        out
    }

    /// The time \[s, recorder clock\] of the first event `name` at or after `after`.
    fn event_time(&self, name: &str, after: f64, key: &str, trial: &str) -> Result<f64> {
        let (t, v) = self.events();
        let n = self.xdf.streams[self.events].channel_count;
        let found =
            t.iter().zip(v.iter().step_by(n)).find(|(t, e)| **t >= after && e.as_str() == name).map(|(t, _)| *t);
        found.ok_or_else(|| {
            let names = self.event_names();
            let shown: Vec<String> = names.iter().take(40).map(|e| format!("'{e}'")).collect();
            let more = if names.len() > 40 { format!(" (and {} more)", names.len() - 40) } else { String::new() };
            Error::bad_input(
                &self.path,
                format!(
                    "trial '{trial}': {key} '{name}' not found in stream '{}'{}; its events: {}{more}",
                    self.xdf.streams[self.events].name,
                    if after > f64::NEG_INFINITY { " after the start event" } else { "" },
                    if shown.is_empty() { "none".to_string() } else { shown.join(", ") }
                ),
            )
        })
    }

    /// The samples of `stream` with timestamps in [t0, t1]: their index range.
    fn window(&self, stream: usize, t0: f64, t1: f64) -> std::ops::Range<usize> {
        let t = &self.xdf.streams[stream].time_stamps;
        let a = t.partition_point(|x| *x < t0);
        let b = t.partition_point(|x| *x <= t1);
        a..b.max(a)
    }

    /// Cuts trial `name` between its events; the exo time column is labelled `time_label`
    /// (the device's, so the columns read as its exo CSV would).
    pub fn trial(&self, name: &str, start_event: &str, end_event: &str, time_label: &str) -> Result<SessionTrial> {
        let t0 = self.event_time(start_event, f64::NEG_INFINITY, "start_event", name)?;
        let t1 = self.event_time(end_event, t0, "end_event", name)?;
        let (es, ms) = (&self.xdf.streams[self.exo], &self.xdf.streams[self.mocap]);
        let (ew, mw) = (self.window(self.exo, t0, t1), self.window(self.mocap, t0, t1));
        let empty = |s: &Stream| {
            Error::bad_input(
                &self.path,
                format!(
                    "trial '{name}': stream '{}' has no sample between '{start_event}' ({t0} s) and '{end_event}' ({t1} s)",
                    s.name
                ),
            )
        };
        if ew.is_empty() {
            return Err(empty(es));
        }
        if mw.is_empty() {
            return Err(empty(ms));
        }
        let (Values::Numeric(ev), Values::Numeric(mv)) = (&es.values, &ms.values) else {
            unreachable!("checked in open")
        };
        let e0 = es.time_stamps[ew.start];
        let mut exo_columns = Vec::with_capacity(1 + es.channel_count);
        exo_columns.push((time_label.to_string(), es.time_stamps[ew.clone()].iter().map(|t| t - e0).collect()));
        for (c, label) in self.exo_labels.iter().enumerate() {
            exo_columns.push((label.clone(), ew.clone().map(|k| ev[k * es.channel_count + c]).collect()));
        }
        let m0 = ms.time_stamps[mw.start];
        let mocap_time_s: Vec<f64> = ms.time_stamps[mw.clone()].iter().map(|t| t - m0).collect();
        let frames = mocap_time_s.len();
        let mut points = Vec::with_capacity(frames * self.markers.len());
        for k in mw.clone() {
            let row = &mv[k * ms.channel_count..(k + 1) * ms.channel_count];
            for (_, ch) in &self.markers {
                let p = [row[ch[0].0] * ch[0].1, row[ch[1].0] * ch[1].1, row[ch[2].0] * ch[2].1];
                points.push(p.iter().all(|v| v.is_finite()).then_some(p));
            }
        }
        let rate = if ms.nominal_srate_hz > 0.0 {
            ms.nominal_srate_hz
        } else if frames > 1 {
            (frames - 1) as f64 / mocap_time_s[frames - 1]
        } else {
            0.0
        };
        let mocap = C3d {
            labels: self.markers.iter().map(|(m, _)| m.clone()).collect(),
            point_rate_hz: rate,
            first_frame: 1,
            frames,
            points,
            units: "mm".into(),
            units_assumed: false,
            analog_labels: vec![],
            analog_rate_hz: 0.0,
            analog: vec![],
            processor: Processor::Intel,
            manufacturer: None,
        };
        Ok(SessionTrial { exo_columns, mocap, mocap_time_s, lsl_offset_s: m0 - e0 })
    }

    /// One line on what the session holds, for `dataset check`: each stream's name, its
    /// channels or markers and rate, and the number of events.
    pub fn describe(&self) -> String {
        let (es, ms, ev) = (&self.xdf.streams[self.exo], &self.xdf.streams[self.mocap], &self.xdf.streams[self.events]);
        format!(
            "{}: exo stream '{}' ({} channels, {} Hz), mocap stream '{}' ({} markers, {} Hz), events stream '{}' ({} events)",
            self.file.display(),
            es.name,
            es.channel_count,
            es.nominal_srate_hz,
            ms.name,
            self.markers.len(),
            ms.nominal_srate_hz,
            ev.name,
            ev.time_stamps.len()
        )
    }

    /// The session file as `subject.json` names it (relative to the subject folder).
    pub fn file(&self) -> &Path {
        &self.file
    }

    /// A name for a trial's exo samples in messages: `<file>, stream '<exo>', trial '<trial>'`.
    pub fn exo_name(&self, trial: &str) -> PathBuf {
        self.stream_name(self.exo, trial)
    }

    /// A name for a trial's mocap samples in messages.
    pub fn mocap_name(&self, trial: &str) -> PathBuf {
        self.stream_name(self.mocap, trial)
    }

    fn stream_name(&self, stream: usize, trial: &str) -> PathBuf {
        PathBuf::from(format!("{}, stream '{}', trial '{trial}'", self.path.display(), self.xdf.streams[stream].name))
    }
}
