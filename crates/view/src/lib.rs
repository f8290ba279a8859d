//! exocal-view: the interactive 3-D replay of a trial in the browser (docs/formats.md §7,
//! "exocal view"), the moving counterpart of the report's pinch figure.
//!
//! One self-contained HTML page: the vendored three.js bundle (`assets/three/`, see its
//! VENDOR.md) and the page's script inlined, and the trial's data embedded as JSON
//! ([`data::ViewData`]), so the page opens from a file with no network. Per digit it
//! shows the phalanges and the fingertip path of each method, the mocap skeleton, and
//! the exoskeleton's linkage (the loops of docs/model.md §2 at the first method's links),
//! in the hand frame H: each digit plane is placed in H as the report places it
//! ([`PinchPlane`], the pipeline's `[report]` planes).
//!
//! The numbers are exocal's, not the page's: each method's rows are `exocal track`'s
//! output for its links (the same code, [`exocal_track::track_stream`], on the same CSV
//! bytes), and the skeletons and the linkage come from [`DigitModel::skeleton`] and
//! [`DigitModel::forward`]. Frames are the exo recording's rows, decimated to the display
//! rate (every `round(rate / display_hz)`-th row); the mocap, given on the exo clock, is
//! interpolated linearly at each shown frame (a gap or a frame outside the capture is
//! null).
//!
//! [`replay`] assembles the data, [`page`] writes the HTML; [`build`] (feature `build`)
//! loads a trial of a BUILD folder (docs/formats.md §6.4).
// NaN-aware checks read `!(x > y)`, as in exocal-track.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(feature = "build")]
pub mod build;
#[cfg(feature = "build")]
pub mod command;
pub mod data;

use data::{DigitInfo, LinkageData, LinkageDigit, MethodData, MocapData, MocapDigitData, ViewData, FORMAT};
use exocal_core::device::Device;
use exocal_core::error::{Error, Result};
use exocal_core::geometry::V2;
use exocal_core::model::{Digit, DigitKind, DigitModel, Points, Sensors};
use exocal_core::series::interp;
use exocal_core::settings::{AdaptSettings, PinchPlane, ReportSettings};
use exocal_formats::links::LinksFile;
use exocal_formats::recording::{row_sensors, ExoReader};
use exocal_track::{track_stream, Adaptation, DigitPolicy, TrackOptions};
use std::collections::BTreeMap;
use std::path::Path;

/// The three.js bundle and the page's own script and template.
const THREE_JS: &str = include_str!("../assets/three/three.bundle.min.js");
const VIEW_JS: &str = include_str!("../assets/view.js");
const TEMPLATE: &str = include_str!("../assets/view.html");

/// Default display rate \[Hz\]: frames are the exo rows closest to it.
pub const DISPLAY_HZ: f64 = 60.0;

/// An estimate of the hand the page can show.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Method {
    /// The links given (`--links`): the calibration being checked.
    Calibrated,
    /// The device's nominal links: the uncalibrated hand.
    Nominal,
    /// A calibration of the same donning with even weights.
    Even,
    /// A calibration of the same donning with the optimal weights.
    Optimal,
    /// The calibrated links followed online by the adaptive filter (`track --adapt`).
    Adaptive,
}

impl Method {
    /// The key in the page's data (`calibrated`, `nominal`, …).
    pub fn key(self) -> &'static str {
        match self {
            Method::Calibrated => "calibrated",
            Method::Nominal => "nominal",
            Method::Even => "even",
            Method::Optimal => "optimal",
            Method::Adaptive => "adaptive",
        }
    }

    /// The label the page shows.
    pub fn label(self) -> &'static str {
        match self {
            Method::Calibrated => "calibrated",
            Method::Nominal => "uncalibrated (nominal links)",
            Method::Even => "even weights",
            Method::Optimal => "optimal weights",
            Method::Adaptive => "adaptive (v1 followed online)",
        }
    }

    /// Its colour: the report's pinch figure's green and red for calibrated and
    /// uncalibrated, the report palette's (docs/formats.md §6.5) for the others.
    pub fn color(self) -> &'static str {
        match self {
            Method::Calibrated => "#2ca02c",
            Method::Nominal => "#d62728",
            Method::Even => "#e69f00",
            Method::Optimal => "#009e73",
            Method::Adaptive => "#cc79a7",
        }
    }
}

/// One method to show: its links (and their name, for messages) and, for
/// [`Method::Adaptive`], the filter's settings and the trials since the calibration.
#[derive(Clone, Copy, Debug)]
pub struct MethodInput<'a> {
    pub method: Method,
    pub links: &'a LinksFile,
    pub links_name: &'a Path,
    pub adapt: Option<(&'a AdaptSettings, f64)>,
}

/// One digit's motion capture on the exo clock: joint angles \[rad\] in the device's
/// joint order (a finger's third slot unused) and fingertip in the digit plane \[mm\],
/// NaN in a gap, and the segment lengths that draw its skeleton \[mm\].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MocapDigit {
    pub joints_rad: Vec<[f64; 3]>,
    pub tip_mm: Vec<[f64; 2]>,
    pub segments_mm: [f64; 3],
}

/// A motion capture of the trial: its frame times on the exo recording's clock (mocap
/// time + the sync offset) \[s\] and its digits with markers.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MocapTrial {
    pub time_s: Vec<f64>,
    pub digits: BTreeMap<Digit, MocapDigit>,
}

/// What a replay shows (module docs). `methods[0]` draws the linkage.
#[derive(Clone, Debug)]
pub struct Replay<'a> {
    pub device: &'a Device,
    /// The exo recording as `exocal track` reads it (CSV bytes), and its name in messages.
    pub exo_csv: &'a [u8],
    pub exo_name: &'a Path,
    pub methods: Vec<MethodInput<'a>>,
    pub mocap: Option<&'a MocapTrial>,
    /// Where each digit plane sits in H.
    pub placement: &'a ReportSettings,
    /// Frames per second of the page (the exo rows are decimated to it).
    pub display_hz: f64,
}

/// The uncalibrated hand beside `calibrated`: the device's nominal links of each of its
/// digits, with its segment lengths (so that only the links differ).
pub fn nominal_links(device: &Device, calibrated: &LinksFile) -> LinksFile {
    let mut nominal = LinksFile::nominal(device, None);
    nominal.digits.retain(|name, _| calibrated.digits.contains_key(name));
    for (name, dl) in &mut nominal.digits {
        dl.segments_mm = calibrated.digits[name].segments_mm;
    }
    nominal
}

/// Round to `digits` decimals (the page's data keeps what it shows, and the method rows
/// keep `track`'s values to 1e-6).
fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

/// A digit-plane point in H, rounded to 0.01 mm.
fn to_h(plane: &PinchPlane, v: V2<f64>) -> [f64; 3] {
    plane.point_to_h(v).map(|c| round(c, 2))
}

/// The exo rows shown: every `round(rate / display_hz)`-th (at least every row).
fn shown_rows(time_s: &[f64], display_hz: f64) -> Vec<usize> {
    let n = time_s.len();
    let step = if n < 2 {
        1
    } else {
        let rate = (n - 1) as f64 / (time_s[n - 1] - time_s[0]);
        ((rate / display_hz).round() as usize).max(1)
    };
    (0..n).step_by(step).collect()
}

/// `exocal track`'s output for one method: header and rows.
fn track(r: &Replay<'_>, m: &MethodInput<'_>) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let policy = DigitPolicy { links_name: m.links_name, digits: None, allow_failed_checks: false };
    let adapt = m.adapt.map(|(settings, trials)| Adaptation { settings, trials, links_name: m.links_name });
    let opts = TrackOptions { adapt, policy, ..TrackOptions::file(r.exo_name, Path::new("<view>")) };
    let mut out = Vec::new();
    track_stream(r.device, m.links, r.exo_csv, &mut out, &opts)?;
    let text = String::from_utf8(out).map_err(|e| Error::internal(format!("track output is not UTF-8: {e}")))?;
    let mut lines = text.lines();
    let columns: Vec<String> = lines.next().unwrap_or_default().split(',').map(str::to_string).collect();
    let rows =
        lines.map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap_or(f64::NAN)).collect::<Vec<f64>>()).collect();
    Ok((columns, rows))
}

/// The exo recording's time and per-digit readings \[rad\], parsed as `track` parses it.
/// A recording's time and per-digit readings.
type Readings = (Vec<f64>, BTreeMap<Digit, Vec<Sensors>>);

fn readings(r: &Replay<'_>) -> Result<Readings> {
    let mut reader = ExoReader::new(r.exo_csv, r.device, r.exo_name)?;
    let schema = reader.schema().clone();
    let mut time = Vec::new();
    let mut digits: BTreeMap<Digit, Vec<Sensors>> = BTreeMap::new();
    while let Some(row) = reader.next_row() {
        let row = row?;
        time.push(row[schema.time]);
        for dc in &schema.digits {
            digits.entry(dc.digit).or_default().push(row_sensors(row, dc));
        }
    }
    Ok((time, digits))
}

/// Named points, exo links and virtual links of a digit's linkage.
type LinkagePoints = (Vec<(&'static str, V2<f64>)>, Vec<[usize; 2]>, Vec<[usize; 2]>);

/// A digit's linkage points (docs/model.md §2) in drawing order, and its exo and virtual
/// links as index pairs: B, O, P, J2, R2, A2 (+ J3, R3, A3 for the thumb).
fn linkage_points(kind: DigitKind, p: &Points<f64>) -> LinkagePoints {
    let mut pts = vec![("B", V2::new(0.0, 0.0)), ("O", p.o), ("P", p.p), ("J2", p.j2), ("R2", p.r2), ("A2", p.a2)];
    let mut exo = vec![[1, 2], [2, 4], [4, 5]];
    let mut virt = vec![[0, 1], [3, 5]];
    if kind == DigitKind::Thumb {
        pts.extend([("J3", p.j3), ("R3", p.r3), ("A3", p.a3)]);
        exo.extend([[5, 7], [7, 8]]);
        virt.push([6, 8]);
    }
    (pts, exo, virt)
}

/// The replay's data (module docs).
pub fn replay(r: &Replay<'_>) -> Result<ViewData> {
    if !(r.display_hz.is_finite() && r.display_hz > 0.0) {
        return Err(Error::Usage(format!("the display rate must be a positive number of Hz, found {}", r.display_hz)));
    }
    let Some(first) = r.methods.first() else {
        return Err(Error::Usage("a replay needs at least one method".into()));
    };
    let (time, sensors) = readings(r)?;
    let shown = shown_rows(&time, r.display_hz);
    let mut methods = Vec::new();
    let mut digits: Vec<DigitInfo> = Vec::new();
    for m in &r.methods {
        let (columns, rows) = track(r, m)?;
        let mut skeleton = BTreeMap::new();
        for (name, dl) in &m.links.digits {
            let model = r.device.digit(*name).map_err(Error::inconsistent)?;
            if methods.is_empty() {
                digits.push(DigitInfo { name: name.to_string(), joints: model.joints.clone() });
            }
            let at = |j: &str| columns.iter().position(|c| *c == format!("{name}_{j}_deg"));
            let cols: Vec<usize> = model.joints.iter().filter_map(|j| at(j)).collect();
            let plane = r.placement.digit_plane(model.digit);
            let frames = shown
                .iter()
                .map(|&i| {
                    let mut theta = [0.0; 3];
                    for (k, &c) in cols.iter().enumerate() {
                        theta[k] = rows[i][c].to_radians();
                    }
                    model.skeleton(&theta, &dl.segments_mm).iter().flat_map(|v| to_h(&plane, *v)).collect()
                })
                .collect();
            skeleton.insert(name.to_string(), frames);
        }
        methods.push(MethodData {
            key: m.method.key().into(),
            label: m.method.label().into(),
            color: m.method.color().into(),
            columns,
            rows: shown.iter().map(|&i| rows[i].iter().map(|v| round(*v, 6)).collect()).collect(),
            skeleton,
        });
    }
    let linkage = linkage(r, first, &sensors, &shown)?;
    let shown_time: Vec<f64> = shown.iter().map(|&i| time[i]).collect();
    let mocap = r.mocap.map(|m| mocap(r, m, &shown_time)).transpose()?;
    Ok(ViewData { format: FORMAT.into(), time_s: shown_time, rows: shown, digits, methods, linkage, mocap })
}

/// The linkage of every digit of `m`'s links at the shown rows.
fn linkage(
    r: &Replay<'_>,
    m: &MethodInput<'_>,
    sensors: &BTreeMap<Digit, Vec<Sensors>>,
    shown: &[usize],
) -> Result<Option<LinkageData>> {
    let mut digits = BTreeMap::new();
    for (name, dl) in &m.links.digits {
        let model: &DigitModel = r.device.digit(*name).map_err(Error::inconsistent)?;
        let Some(s) = sensors.get(&model.digit) else { continue };
        let plane = r.placement.digit_plane(model.digit);
        let mut names = Vec::new();
        let (mut exo, mut virtual_links) = (Vec::new(), Vec::new());
        let points = shown
            .iter()
            .map(|&i| {
                let f = model.forward(&dl.links_mm, dl.segments_mm[1], &s[i]);
                let (pts, e, v) = linkage_points(model.kind, &f.points);
                if names.is_empty() {
                    names = pts.iter().map(|(n, _)| n.to_string()).collect();
                    (exo, virtual_links) = (e, v);
                }
                pts.iter().flat_map(|(_, p)| to_h(&plane, *p)).map(|c| f.closed.then_some(c)).collect()
            })
            .collect();
        digits.insert(name.to_string(), LinkageDigit { names, exo, virtual_links, points });
    }
    Ok((!digits.is_empty()).then(|| LinkageData {
        label: format!("exoskeleton linkage ({})", m.method.label()),
        exo_color: "#0072b2".into(),
        virtual_color: "#d55e00".into(),
        digits,
    }))
}

/// The mocap on the shown frames (module docs).
fn mocap(r: &Replay<'_>, m: &MocapTrial, shown_time: &[f64]) -> Result<MocapData> {
    let mut digits = BTreeMap::new();
    let mut skeleton = BTreeMap::new();
    for (digit, md) in &m.digits {
        let model = r.device.digit(*digit).map_err(Error::inconsistent)?;
        let plane = r.placement.digit_plane(*digit);
        let nj = model.kind.n_joints();
        let col = |k: usize| md.joints_rad.iter().map(|t| t[k]).collect::<Vec<f64>>();
        let joints: Vec<Vec<f64>> = (0..nj).map(col).collect();
        let tips: [Vec<f64>; 2] = [0, 1].map(|k| md.tip_mm.iter().map(|t| t[k]).collect());
        let at = |c: &[f64], t: f64| interp(&m.time_s, c, t).filter(|v| v.is_finite());
        let mut jd = Vec::new();
        let mut td = Vec::new();
        let mut sk = Vec::new();
        for &t in shown_time {
            let theta: Option<Vec<f64>> = joints.iter().map(|c| at(c, t)).collect();
            let tip = at(&tips[0], t).zip(at(&tips[1], t)).map(|(x, y)| [round(x, 6), round(y, 6)]);
            jd.push(theta.as_ref().map(|th| th.iter().map(|v| round(v.to_degrees(), 6)).collect()));
            td.push(tip);
            sk.push(theta.map(|th| {
                let mut full = [0.0; 3];
                full[..nj].copy_from_slice(&th);
                model.skeleton(&full, &md.segments_mm).iter().flat_map(|v| to_h(&plane, *v)).collect()
            }));
        }
        digits.insert(digit.to_string(), MocapDigitData { joints_deg: jd, tip_mm: td });
        skeleton.insert(digit.to_string(), sk);
    }
    Ok(MocapData { label: "mocap".into(), color: "#000000".into(), digits, skeleton })
}

/// A mocap of the BUILD table form held as named columns (`time_s` [s], then per digit
/// with markers `<digit>_<joint>_deg` in the device's joint order and `<digit>_tip_x_mm`,
/// `<digit>_tip_y_mm`; NaN in a gap) put on the exo clock (`offset_s` added to its time),
/// each digit's skeleton drawn with `segments`. A digit whose tip columns hold no value is
/// left out. `name` stands for the table in messages.
pub fn mocap_from_columns(
    name: &Path,
    columns: &[(String, Vec<f64>)],
    offset_s: f64,
    device: &Device,
    segments: &dyn Fn(Digit, &DigitModel) -> [f64; 3],
) -> Result<MocapTrial> {
    let col = |c: &str| columns.iter().find(|(n, _)| n == c).map(|(_, v)| v.as_slice());
    let need = |c: &str| col(c).ok_or_else(|| Error::bad_input(name, format!("missing column '{c}'")));
    let time = need("time_s")?;
    for (i, w) in time.windows(2).enumerate() {
        if !(w[1] > w[0]) {
            return Err(Error::bad_input(
                name,
                format!("row {}, column 'time_s': {} does not follow {} (time must increase)", i + 2, w[1], w[0]),
            ));
        }
    }
    if let Some((c, v)) = columns.iter().find(|(_, v)| v.len() != time.len()) {
        return Err(Error::bad_input(
            name,
            format!("column '{c}': {} values, column 'time_s' has {}", v.len(), time.len()),
        ));
    }
    let mut digits = BTreeMap::new();
    for (digit, model) in &device.digits {
        let (Some(tx), Some(ty)) = (col(&format!("{digit}_tip_x_mm")), col(&format!("{digit}_tip_y_mm"))) else {
            continue;
        };
        if tx.iter().all(|v| v.is_nan()) {
            continue;
        }
        let joints: Vec<&[f64]> =
            model.joints.iter().map(|j| need(&format!("{digit}_{j}_deg"))).collect::<Result<_>>()?;
        let joints_rad = (0..time.len())
            .map(|f| std::array::from_fn(|k| joints.get(k).map_or(0.0, |c| c[f].to_radians())))
            .collect();
        let tip_mm = tx.iter().zip(ty).map(|(x, y)| [*x, *y]).collect();
        digits.insert(*digit, MocapDigit { joints_rad, tip_mm, segments_mm: segments(*digit, model) });
    }
    Ok(MocapTrial { time_s: time.iter().map(|t| t + offset_s).collect(), digits })
}

/// Escape `&`, `<`, `>` and `"` for HTML text.
fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The page's heading: a title, a line under it and notes beside the view (plain text).
#[derive(Clone, Debug, Default)]
pub struct PageText {
    pub title: String,
    pub subtitle: String,
    pub notes: Vec<String>,
}

/// The self-contained HTML page of `data` (module docs). The JSON is written with `<`
/// escaped (`\u003c`), so no string in it can end the script element that holds it.
pub fn page(data: &ViewData, text: &PageText) -> Result<String> {
    let json = serde_json::to_string(data).map_err(|e| Error::internal(format!("the replay's data: {e}")))?;
    let json = json.replace('<', "\\u003c");
    let notes: Vec<String> = text.notes.iter().map(|n| html_escape(n)).collect();
    let mut out = String::with_capacity(json.len() + THREE_JS.len() + VIEW_JS.len() + TEMPLATE.len());
    let mut rest = TEMPLATE;
    while let Some(at) = rest.find("{{") {
        out.push_str(&rest[..at]);
        let end = rest[at..].find("}}").map_or(rest.len(), |e| at + e + 2);
        match &rest[at..end] {
            "{{TITLE}}" => out.push_str(&html_escape(&text.title)),
            "{{SUBTITLE}}" => out.push_str(&html_escape(&text.subtitle)),
            "{{NOTES}}" => out.push_str(&notes.join("<br>")),
            "{{DATA}}" => out.push_str(&json),
            "{{THREE}}" => out.push_str(THREE_JS),
            "{{VIEW}}" => out.push_str(VIEW_JS),
            other => out.push_str(other),
        }
        rest = &rest[end..];
    }
    out.push_str(rest);
    Ok(out)
}

/// The data block of a page written by [`page`] (what a test reads back).
pub fn read_data(html: &str) -> Result<ViewData> {
    let start = html
        .find(r#"<script type="application/json" id="exocal-data">"#)
        .ok_or_else(|| Error::Usage("no exocal-data block in the page".into()))?;
    let body = &html[start..];
    let open = body.find('>').map_or(0, |i| i + 1);
    let close = body.find("</script>").ok_or_else(|| Error::Usage("the exocal-data block is not closed".into()))?;
    serde_json::from_str(&body[open..close]).map_err(|e| Error::Usage(format!("the exocal-data block: {e}")))
}

/// The CSV bytes `exocal track` reads for recording columns held in memory (the exo CSV's
/// header names, angles in degrees), numbers as shortest round-trip decimals.
pub fn csv_from_columns(columns: &[(String, Vec<f64>)]) -> Vec<u8> {
    let rows = columns.first().map_or(0, |(_, v)| v.len());
    let mut out = columns.iter().map(|(c, _)| c.as_str()).collect::<Vec<_>>().join(",").into_bytes();
    out.push(b'\n');
    for i in 0..rows {
        for (k, (_, v)) in columns.iter().enumerate() {
            if k > 0 {
                out.push(b',');
            }
            exocal_formats::recording::push_f64(&mut out, v.get(i).copied().unwrap_or(f64::NAN));
        }
        out.push(b'\n');
    }
    out
}

#[cfg(test)]
mod tests;
