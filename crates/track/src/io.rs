//! `exocal track`'s input and output (docs/formats.md §7): a file, standard input or
//! output, or an LSL stream ([`Input`], [`Output`], chosen by the command line), and
//! which driver serves them: [`track_chunked`] for a file without `--adapt`, else
//! [`track_stream`].

use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::links::LinksFile;
use crate::formats::lsl::{Lsl, LslSink, LslSource, OutletInfo, IRREGULAR_RATE};
use crate::model::Digit;
use crate::settings::AdaptSettings;
use crate::DEFAULT_CHUNK_BYTES;
use crate::{track_chunked, track_stream, Adaptation, DigitPolicy, TrackOptions, TrackStats, WarningSink};
use std::io::BufRead;
use std::path::{Path, PathBuf};

/// Where `exocal track` reads the exo recording from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Input {
    /// Standard input, a live stream (`--input -`).
    Stdin,
    /// A recording file, tracked all or nothing.
    File(PathBuf),
    /// The LSL stream of this name, a live stream (`--lsl-in NAME`, [`crate::formats::lsl`]).
    Lsl(String),
}

impl Input {
    /// The input's name in messages: `-`, the file's path or `lsl:NAME`.
    pub fn name(&self) -> PathBuf {
        match self {
            Input::Stdin => PathBuf::from("-"),
            Input::File(p) => p.clone(),
            Input::Lsl(n) => PathBuf::from(format!("lsl:{n}")),
        }
    }

    /// A live stream (stdin or LSL): rows flushed as written, bad rows skipped unless strict.
    pub fn is_live(&self) -> bool {
        !matches!(self, Input::File(_))
    }
}

/// Where `exocal track` writes its rows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Output {
    /// Standard output (`--out -`).
    Stdout,
    /// A file: written atomically from file input, row by row from a live stream.
    File(PathBuf),
    /// An LSL outlet of this name (`--lsl-out NAME`).
    Lsl(String),
}

impl Output {
    /// The output's name in messages: `<stdout>`, the file's path or `lsl:NAME`.
    pub fn name(&self) -> PathBuf {
        match self {
            Output::Stdout => PathBuf::from("<stdout>"),
            Output::File(p) => p.clone(),
            Output::Lsl(n) => PathBuf::from(format!("lsl:{n}")),
        }
    }
}

/// `exocal track`'s arguments: the device and links files, the input and output,
/// `--strict`, `--adapt` (the filter's settings and the tracking trials recorded since the
/// calibration, `--adapt-trials`), `--lsl-timeout` and where the warnings go.
#[derive(Clone, Copy, Debug)]
pub struct TrackArgs<'a> {
    pub device: &'a Path,
    pub links: &'a Path,
    pub input: &'a Input,
    pub output: &'a Output,
    pub strict: bool,
    pub adapt: Option<(&'a AdaptSettings, f64)>,
    /// `--lsl-timeout S`: with [`Input::Lsl`], how long to wait for the stream and for each
    /// sample \[s\].
    pub lsl_timeout_s: f64,
    /// `--digits`: the digits to track (docs/formats.md §7.1).
    pub digits: Option<&'a [Digit]>,
    /// `--allow-failed-checks`: track with links whose calibration checks failed.
    pub allow_failed_checks: bool,
    /// Where the run's warnings go as they arise.
    pub warnings: WarningSink<'a>,
}

/// What the outlet of `--lsl-out` says about the links it tracks with: the device, the
/// links file's name and SHA-256, its top-level provenance keys (JSON) and exocal's
/// version.
fn outlet_provenance(links_path: &Path, links: &LinksFile) -> Result<Vec<(String, String)>> {
    let bytes = std::fs::read(links_path).map_err(|e| Error::io(links_path, e))?;
    Ok(vec![
        ("version".into(), env!("CARGO_PKG_VERSION").into()),
        ("device".into(), links.device.clone()),
        ("links_file".into(), links_path.display().to_string()),
        ("links_sha256".into(), crate::files::sha256_hex(&bytes)),
        ("links_digits".into(), links.digits.keys().map(|d| d.as_str()).collect::<Vec<_>>().join(",")),
        (
            "links_provenance".into(),
            serde_json::Value::Object(
                links.top_level_keys().map_err(|e| Error::internal(format!("links provenance as JSON: {e}")))?,
            )
            .to_string(),
        ),
    ])
}

/// `exocal track --device FILE --links FILE [--input FILE|-] [--output FILE|-] [--strict]
/// [--digits D,…] [--allow-failed-checks] [--adapt …] [--lsl-in NAME] [--lsl-out NAME]
/// [--lsl-timeout S]`.
pub fn run(args: &TrackArgs<'_>) -> Result<TrackStats> {
    let TrackArgs {
        device: device_path,
        links: links_path,
        input,
        output,
        strict,
        adapt,
        lsl_timeout_s,
        digits,
        allow_failed_checks,
        warnings,
    } = *args;
    let policy = DigitPolicy { links_name: links_path, digits, allow_failed_checks };
    let adapt = adapt.map(|(settings, trials)| Adaptation { settings, trials, links_name: links_path });
    if matches!(input, Input::Lsl(_)) && !(lsl_timeout_s.is_finite() && lsl_timeout_s > 0.0) {
        return Err(Error::Usage(format!("--lsl-timeout must be a positive number of seconds, found {lsl_timeout_s}")));
    }
    let device = Device::load(device_path)?;
    let links = LinksFile::load(links_path, &device)?;
    let lib = match (input, output) {
        (Input::Lsl(_), _) | (_, Output::Lsl(_)) => Some(Lsl::load()?),
        _ => None,
    };
    let in_name = input.name();
    let out_name = output.name();
    let opts = TrackOptions {
        input_name: &in_name,
        output_name: &out_name,
        live: input.is_live(),
        strict,
        adapt,
        policy,
        warnings,
    };
    let sink = Sink { device: &device, links: &links, links_path, output, lsl: lib.as_ref(), opts: &opts };
    match (input, &lib) {
        (Input::Lsl(name), Some(lib)) => {
            let mut source = LslSource::open(lib.clone(), name, lsl_timeout_s, device.time_label())?;
            let rate = source.nominal_rate_hz;
            sink.track(&mut source, rate, true)
        }
        (Input::File(path), _) => {
            let file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
            // A file of known size gets a progress bar over its bytes (terminal only).
            let size = file.metadata().map(|m| m.len()).unwrap_or(0);
            let bar = crate::progress::bytes_bar(size, "track");
            let mut rd = std::io::BufReader::with_capacity(1 << 16, bar.wrap_read(file));
            let stats = sink.track(&mut rd, IRREGULAR_RATE, false);
            bar.finish_and_clear();
            stats
        }
        (Input::Stdin, _) | (Input::Lsl(_), None) => {
            let stdin = std::io::stdin();
            let mut lock = stdin.lock();
            sink.track(&mut lock, IRREGULAR_RATE, false)
        }
    }
}

/// The output side of a run: where the rows go and which driver writes them.
struct Sink<'a> {
    device: &'a Device,
    links: &'a LinksFile,
    links_path: &'a Path,
    output: &'a Output,
    lsl: Option<&'a Lsl>,
    opts: &'a TrackOptions<'a>,
}

impl Sink<'_> {
    /// Track the rows of `rd` (`nominal_rate_hz` for an LSL outlet; `time_is_lsl_clock`
    /// when they come from LSL) into the output: [`track_chunked`] for file input without
    /// `--adapt` into a file or stdout, else [`track_stream`].
    fn track(&self, rd: &mut dyn BufRead, nominal_rate_hz: f64, time_is_lsl_clock: bool) -> Result<TrackStats> {
        let Sink { device, links, links_path, output, lsl, opts } = *self;
        let sequential = opts.live || opts.adapt.is_some();
        match (output, lsl) {
            (Output::Lsl(name), Some(lib)) => {
                let info = OutletInfo {
                    name: name.clone(),
                    nominal_rate_hz,
                    provenance: outlet_provenance(links_path, links)?,
                    time_is_lsl_clock,
                };
                let mut sink = LslSink::new(lib.clone(), info);
                track_stream(device, links, rd, &mut sink, opts)
            }
            (Output::File(path), _) if opts.live => {
                let mut w = crate::files::LiveFile::create(path)?;
                track_stream(device, links, rd, &mut w, opts)
            }
            (Output::File(path), _) => {
                let mut f = crate::files::AtomicFile::create(path)?;
                let stats = if sequential {
                    track_stream(device, links, rd, f.writer(), opts)?
                } else {
                    track_chunked(device, links, rd, f.writer(), opts, DEFAULT_CHUNK_BYTES)?
                };
                f.commit()?;
                Ok(stats)
            }
            _ => {
                let stdout = std::io::stdout();
                let mut w = std::io::BufWriter::with_capacity(1 << 16, stdout.lock());
                if sequential {
                    track_stream(device, links, rd, &mut w, opts)
                } else {
                    track_chunked(device, links, rd, &mut w, opts, DEFAULT_CHUNK_BYTES)
                }
            }
        }
    }
}
