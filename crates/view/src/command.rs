//! `exocal view` (docs/formats.md §7): resolve the command's files into a [`Replay`] and
//! write its page atomically.
//!
//! The methods: `calibrated` (the `--links` file) always, first; `--compare nominal` (the
//! device's nominal links with the calibrated segment lengths), `adaptive` (`track
//! --adapt` from the calibrated links, the pipeline's `[study.adapt]` settings), `even`
//! and `optimal` (the subject's flat-hand and MCP-flexion trials of the BUILD folder
//! calibrated again with even weights, or with `--weights`, as `exocal calibrate` does).

use crate::build::{load_trial, mocap_table, BuildTrial};
use crate::{nominal_links, page, replay, Method, MethodInput, MocapTrial, PageText, Replay};
use exocal_artifacts::Table;
use exocal_calibrate::calibrate::run::{calibrate, load_weights, weights_file_source, CalibrateInputs};
use exocal_core::device::Device;
use exocal_core::error::{Error, Result};
use exocal_core::settings::{AdaptSettings, CalibrationSettings, Pipeline, ReportSettings};
use exocal_formats::links::LinksFile;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where the trial comes from.
#[derive(Clone, Copy, Debug)]
pub enum TrialSource<'a> {
    /// An exo recording CSV and, optionally, a mocap table of the BUILD form
    /// (`BUILD/<subject>/mocap/<trial>.parquet`) with the offset that puts it on the exo
    /// clock (exo time = mocap time + offset) \[s\].
    Files { exo: &'a Path, mocap: Option<(&'a Path, f64)> },
    /// A trial of a subject in a BUILD folder (exo, mocap and sync offset from there).
    Build { build: &'a Path, subject: &'a str, trial: &'a str },
}

/// The arguments of `exocal view`.
#[derive(Clone, Copy, Debug)]
pub struct ViewArgs<'a> {
    pub device: &'a Path,
    pub links: &'a Path,
    pub source: TrialSource<'a>,
    /// Methods besides `calibrated`, in the order given.
    pub compare: &'a [Method],
    /// The weights of `optimal` (the file `calibrate --weights` reads).
    pub weights: Option<&'a Path>,
    /// `[report]` (digit planes), `[study.adapt]` and `[study.calibration]` settings.
    pub pipeline: Option<&'a Path>,
    pub display_hz: f64,
    pub out: &'a Path,
}

/// What `exocal view` wrote.
#[derive(Clone, Debug)]
pub struct ViewOutcome {
    pub frames: usize,
    pub methods: Vec<String>,
    pub bytes: usize,
}

/// Run `exocal view` (module docs).
pub fn run(args: &ViewArgs<'_>) -> Result<ViewOutcome> {
    let device = Device::load(args.device)?;
    let links = LinksFile::load(args.links, &device)?;
    let (report, adapt, calibration): (ReportSettings, AdaptSettings, CalibrationSettings) = match args.pipeline {
        Some(p) => {
            let pl = Pipeline::load(p)?;
            (pl.report, pl.study.adapt, pl.study.calibration)
        }
        None => Default::default(),
    };
    let (exo_name, exo_csv, mocap, build, title) = match args.source {
        TrialSource::Files { exo, mocap } => {
            let bytes = exocal_core::files::read_bytes(exo)?;
            let mocap = mocap.map(|(p, offset)| mocap_file(p, offset, &device, &links)).transpose()?;
            let stem = exo.file_stem().map_or("trial".into(), |s| s.to_string_lossy().into_owned());
            (exo.to_path_buf(), bytes, mocap, None, stem)
        }
        TrialSource::Build { build, subject, trial } => {
            let t = load_trial(build, subject, trial, &device)?;
            let BuildTrial { exo_name, exo_csv, mocap, .. } = t.clone();
            (exo_name, exo_csv, mocap, Some(t), format!("{subject}, trial {trial}"))
        }
    };
    let mut derived: BTreeMap<Method, (LinksFile, PathBuf)> = BTreeMap::new();
    for &m in args.compare {
        let made = match m {
            Method::Calibrated | Method::Adaptive => continue,
            Method::Nominal => (nominal_links(&device, &links), PathBuf::from(format!("{} (nominal)", device.name))),
            Method::Even | Method::Optimal => {
                let Some((flat, mcp)) = build.as_ref().and_then(|b| b.calibration.as_ref()) else {
                    return Err(Error::Usage(format!(
                        "--compare {}: needs the subject's calibration trials (give --build, --subject and --trial)",
                        m.key()
                    )));
                };
                let (weights, source) = match (m, args.weights) {
                    (Method::Optimal, Some(w)) => (load_weights(w, &device)?, Some(weights_file_source(w)?)),
                    (Method::Optimal, None) => {
                        return Err(Error::Usage("--compare optimal needs --weights FILE (the optimal weights)".into()))
                    }
                    _ => (BTreeMap::new(), None),
                };
                let hand = build.as_ref().map(|b| b.hand_length_cm);
                let out = calibrate(&CalibrateInputs {
                    device: &device,
                    flat,
                    mcp,
                    weights: &weights,
                    weights_source: source,
                    hand_length_cm: hand,
                    settings: &calibration,
                    pipeline: args.pipeline,
                })?;
                let mut l = out.links;
                l.digits.retain(|name, _| links.digits.contains_key(name));
                (l, PathBuf::from(format!("{} ({} calibration)", flat.path.display(), m.key())))
            }
        };
        derived.insert(m, made);
    }
    let mut methods =
        vec![MethodInput { method: Method::Calibrated, links: &links, links_name: args.links, adapt: None }];
    for &m in args.compare {
        if methods.iter().any(|x| x.method == m) {
            continue;
        }
        methods.push(match m {
            Method::Adaptive => {
                MethodInput { method: m, links: &links, links_name: args.links, adapt: Some((&adapt, 1.0)) }
            }
            _ => {
                let (l, name) = &derived[&m];
                MethodInput { method: m, links: l, links_name: name, adapt: None }
            }
        });
    }
    let r = Replay {
        device: &device,
        exo_csv: &exo_csv,
        exo_name: &exo_name,
        methods,
        mocap: mocap.as_ref(),
        placement: &report,
        display_hz: args.display_hz,
    };
    let data = replay(&r)?;
    let text = PageText {
        title: format!("Replay: {title}"),
        subtitle: format!(
            "device {}, links {}, {} frames at {:.0} Hz; hand frame H: x distal, y dorsal, z radial (mm)",
            device.name,
            args.links.file_name().map_or_else(|| args.links.display().to_string(), |n| n.to_string_lossy().into()),
            data.time_s.len(),
            display_rate(&data.time_s)
        ),
        notes: vec![
            "Each method's angles and fingertips are exocal track's output for its links; the skeletons are drawn with each links file's segment lengths, the mocap's with the subject's.".into(),
            "Digit planes are placed in H as the report's pinch figure places them (the pipeline's [report] planes).".into(),
        ],
    };
    let html = page(&data, &text)?;
    exocal_core::files::write_atomic(args.out, html.as_bytes())?;
    Ok(ViewOutcome {
        frames: data.time_s.len(),
        methods: data.methods.iter().map(|m| m.key.clone()).collect(),
        bytes: html.len(),
    })
}

/// Frames per second of the shown frames.
fn display_rate(t: &[f64]) -> f64 {
    match t {
        [a, .., b] if b > a => (t.len() - 1) as f64 / (b - a),
        _ => 0.0,
    }
}

/// A mocap table file of the BUILD form on the exo clock, drawn with the links file's
/// segment lengths.
fn mocap_file(path: &Path, offset_s: f64, device: &Device, links: &LinksFile) -> Result<MocapTrial> {
    let segments = |d: exocal_core::model::Digit, m: &exocal_core::model::DigitModel| {
        links.digits.get(&d).map_or(m.nominal_segments, |l| l.segments_mm)
    };
    mocap_table(&Table::read(path)?, path, offset_s, device, &segments)
}
