//! Command-line definitions (SPEC.md §7). One library call per subcommand; no science here.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "exocal", version, about = "Subject-specific kinematic calibration of hand exoskeletons")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Sensor angles → joint angles and fingertips, row by row (file or stdin stream).
    Track {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Links file (JSON) from `calibrate` or `links --nominal`.
        #[arg(long)]
        links: PathBuf,
        /// Exo recording CSV, or `-` for stdin (streams: a row out per row in).
        #[arg(long, default_value = "-")]
        input: String,
        /// Output CSV, or `-` for stdout.
        #[arg(long, default_value = "-")]
        output: String,
    },
    /// Calibrate the virtual links from the two protocol recordings of one donning (SPEC §3).
    Calibrate {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Phase φ1 recording: flat hand, static (exo CSV).
        #[arg(long)]
        flat: PathBuf,
        /// Phase φ2 recording: isolated MCP flexion (exo CSV).
        #[arg(long)]
        mcp: PathBuf,
        /// Weights JSON {"index": [6], "middle": [6], "thumb": [8]}; missing digit: all 1.
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Hand length [cm]: segment lengths and the x2 prior (default: the device's reference hand).
        #[arg(long)]
        hand_length_cm: Option<f64>,
        /// Pipeline file whose [study.calibration] settings to use (default: built-in = paper.toml).
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Output links file (JSON) with diagnostics.
        #[arg(long)]
        out: PathBuf,
    },
    /// Write a links file.
    Links {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// The nominal (uncalibrated) links of the device.
        #[arg(long)]
        nominal: bool,
        /// Hand length for the segment lengths (Buchholz ratios) [cm].
        #[arg(long)]
        hand_length_cm: Option<f64>,
        /// Output links file (JSON).
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw one digit's linkage and finger at a pose (SVG and PNG).
    Draw {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Links file (JSON); the device's nominal links when omitted.
        #[arg(long)]
        links: Option<PathBuf>,
        /// Digit to draw (index, middle, thumb).
        #[arg(long, default_value = "index")]
        digit: String,
        /// Joint angles in degrees, comma separated, in the device's joint order.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "sensors_deg")]
        joints_deg: Option<Vec<f64>>,
        /// Sensor readings in degrees, comma separated, in the device's sensor order.
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        sensors_deg: Option<Vec<f64>>,
        /// Output file stem: STEM.svg and STEM.png are written.
        #[arg(long)]
        out: PathBuf,
    },
    /// Describe a recording (C3D or CSV): markers, frames, rates, analog channels, units, gaps.
    Inspect {
        /// The recording.
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Export a C3D file's markers to CSV (millimetres, gaps as empty cells).
    Export {
        /// The C3D file.
        file: PathBuf,
        /// Output CSV.
        #[arg(long)]
        out: PathBuf,
    },
    /// Fingertip sensitivity to each virtual link (SPEC §6, paper Fig. 4).
    Sensitivity {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Pipeline file whose [sensitivity] table holds the settings (defaults otherwise).
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Output JSON.
        #[arg(long)]
        out: PathBuf,
        /// Figure file stem (STEM.svg, STEM.png).
        #[arg(long)]
        figure: Option<PathBuf>,
    },
    /// Simulate the twin cohort: exo CSVs, mocap C3Ds, truth and manifest under DIR.
    Simulate {
        /// Cohort description (TOML).
        #[arg(long)]
        cohort: PathBuf,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Dataset (DIR/<subject>/subject.json, exo CSV, C3D) → checked per-trial artifacts in BUILD.
    Ingest {
        /// Dataset folder.
        #[arg(long)]
        dataset: PathBuf,
        /// Output BUILD folder (BUILD/<subject>/…).
        #[arg(long)]
        out: PathBuf,
        /// Device description (TOML); default: subject.json's `device`.
        #[arg(long)]
        device: Option<PathBuf>,
        /// Ingest the good subjects even when some fail (the exit status is still 2).
        #[arg(long)]
        keep_going: bool,
    },
    /// Exo ↔ mocap clock offsets (TTL, else cross-correlation) → BUILD/<subject>/sync.json.
    Sync {
        /// BUILD folder written by `ingest`.
        #[arg(long)]
        build: PathBuf,
        /// Device description (TOML); default: the one ingest used.
        #[arg(long)]
        device: Option<PathBuf>,
    },
    /// Weight search (SPEC §4): per subject and digit, seeded weight draws scored against mocap.
    Search {
        /// BUILD folder written by `ingest` and `sync`.
        #[arg(long)]
        build: PathBuf,
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Output JSON.
        #[arg(long)]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
    },
    /// Average the per-subject optimal weights (and leave-one-subject-out means).
    Average {
        /// Search results (JSON).
        #[arg(long)]
        search: PathBuf,
        /// Output JSON.
        #[arg(long)]
        out: PathBuf,
    },
    /// Validate uncalibrated, even, optimal and LOSO weights; writes the study summary.
    Validate {
        /// BUILD folder written by `ingest` and `sync`.
        #[arg(long)]
        build: PathBuf,
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Search results (JSON).
        #[arg(long)]
        search: PathBuf,
        /// Average results (JSON).
        #[arg(long)]
        average: PathBuf,
        /// Output JSON (validation details).
        #[arg(long)]
        out: PathBuf,
        /// The study summary (JSON) the report reads.
        #[arg(long, default_value = "reports/summary.json")]
        summary: PathBuf,
    },
    /// Tables, figures and index.html from the study summary (SPEC §4, §6, §7).
    Report {
        /// Study summary (JSON) written by the study stages.
        #[arg(long, default_value = "reports/summary.json")]
        summary: PathBuf,
        /// Sensitivity analysis (JSON) from `exocal sensitivity`.
        #[arg(long, default_value = "reports/sensitivity.json")]
        sensitivity: PathBuf,
        /// The paper's published numbers (TOML).
        #[arg(long, default_value = "pipelines/paper-published.toml")]
        published: PathBuf,
        /// Output folder (tables, figures/, index.html).
        #[arg(long, default_value = "reports")]
        out: PathBuf,
    },
}

fn dispatch(cmd: Command) -> exocal::Result<()> {
    match cmd {
        Command::Track { device, links, input, output } => {
            let stats = exocal::track::run(&device, &links, &input, &output)?;
            if let Some(n) = &stats.notice {
                eprintln!("{n}");
            }
            if stats.rows_not_closed > 0 {
                eprintln!(
                    "warning: {} of {} rows had a linkage that did not close (see *_closed)",
                    stats.rows_not_closed, stats.rows
                );
            }
            Ok(())
        }
        Command::Calibrate { device, flat, mcp, weights, hand_length_cm, pipeline, out } => {
            let args = exocal::calibrate::run::CalibrateArgs {
                device: &device,
                flat: &flat,
                mcp: &mcp,
                weights: weights.as_deref(),
                hand_length_cm,
                pipeline: pipeline.as_deref(),
                out: &out,
            };
            for d in exocal::calibrate::run::run(&args)? {
                eprintln!("{}", d.line());
            }
            Ok(())
        }
        Command::Links { device, nominal, hand_length_cm, out } => {
            if !nominal {
                return Err(exocal::Error::Usage(
                    "links: only --nominal is supported; calibrated links come from `exocal calibrate`".into(),
                ));
            }
            exocal::links::run_nominal(&device, hand_length_cm, &out)
        }
        Command::Draw { device, links, digit, joints_deg, sensors_deg, out } => {
            let pose = match (joints_deg, sensors_deg) {
                (Some(j), None) => exocal::draw::PoseInput::JointsDeg(j),
                (None, Some(s)) => exocal::draw::PoseInput::SensorsDeg(s),
                _ => {
                    return Err(exocal::Error::Usage("draw: give exactly one of --joints-deg or --sensors-deg".into()))
                }
            };
            for f in exocal::draw::run(&device, links.as_deref(), &digit, &pose, &out)? {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Inspect { file, json } => {
            let summary = exocal::c3d::inspect::summarize(&file)?;
            if json {
                let text = serde_json::to_string_pretty(&summary)
                    .map_err(|e| exocal::Error::Usage(format!("inspect: {e}")))?;
                println!("{text}");
            } else {
                print!("{}", exocal::c3d::inspect::render_text(&summary));
            }
            Ok(())
        }
        Command::Export { file, out } => exocal::c3d::export_csv(&file, &out),
        Command::Sensitivity { device, pipeline, out, figure } => {
            let settings = match pipeline {
                Some(p) => exocal::sensitivity::settings_from_pipeline(&p)?,
                None => Default::default(),
            };
            exocal::sensitivity::run(&device, &settings, &out, figure.as_deref())?;
            Ok(())
        }
        Command::Ingest { dataset, out, device, keep_going } => {
            let r = exocal::ingest::run(&dataset, &out, device.as_deref(), keep_going)?;
            for w in &r.warnings {
                eprintln!("warning: {w}");
            }
            eprintln!("ingested {} subject(s) into {}", r.ingested.len(), out.display());
            if r.failed.is_empty() {
                return Ok(());
            }
            for (s, e) in &r.failed {
                eprintln!("error: subject {s}: {e}");
            }
            let names: Vec<&str> = r.failed.iter().map(|(s, _)| s.as_str()).collect();
            Err(exocal::Error::Usage(format!(
                "{} subject(s) failed and were not ingested: {}",
                names.len(),
                names.join(", ")
            )))
        }
        Command::Sync { build, device } => {
            let r = exocal::sync::run(&build, device.as_deref())?;
            for w in &r.warnings {
                eprintln!("warning: {w}");
            }
            for (s, res) in &r.subjects {
                let n = |m: &str| res.iter().filter(|x| x.method == m).count();
                eprintln!("{s}: {} trial(s): ttl {}, xcorr {}, none {}", res.len(), n("ttl"), n("xcorr"), n("none"));
            }
            Ok(())
        }
        Command::Simulate { cohort, out } => {
            let s = exocal::twin::run(&cohort, &out)?;
            let redraws: u32 = s.redraws.iter().map(|(_, n)| n).sum();
            eprintln!(
                "simulate: {} subjects, {} files, {} bytes, {redraws} donning redraw(s) → {}",
                s.subjects,
                s.files,
                s.bytes,
                out.display()
            );
            Ok(())
        }
        Command::Search { build, pipeline, out, quiet } => {
            let r = exocal::study::stages::search(&build, &pipeline, &out, !quiet)?;
            eprintln!(
                "search: {} subject(s) × {} draws in {:.1} s → {}",
                r.subjects.len(),
                r.samples,
                r.wall_time_s,
                out.display()
            );
            Ok(())
        }
        Command::Average { search, out } => {
            exocal::study::stages::average(&search, &out)?;
            Ok(())
        }
        Command::Validate { build, pipeline, search, average, out, summary } => {
            let r = exocal::study::stages::validate(&build, &pipeline, &search, &average, &out, &summary)?;
            eprintln!(
                "validate: {} subject(s) in {:.1} s → {}, {}",
                r.subjects.len(),
                r.wall_time_s,
                out.display(),
                summary.display()
            );
            Ok(())
        }
        Command::Report { summary, sensitivity, published, out } => {
            for f in exocal::report::run(&summary, &sensitivity, &out, &published)? {
                println!("{}", f.display());
            }
            Ok(())
        }
    }
}

/// Parse, run, report; returns the exit status.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    match dispatch(cli.command) {
        Ok(()) => 0,
        Err(e) => {
            // Library messages already carry their causes (file, place, what was expected).
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}
