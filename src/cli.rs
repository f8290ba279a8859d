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
}

fn dispatch(cmd: Command) -> exocal::Result<()> {
    match cmd {
        Command::Track { device, links, input, output } => {
            let stats = exocal::track::run(&device, &links, &input, &output)?;
            if let Some(n) = &stats.notice {
                eprintln!("{n}");
            }
            if stats.rows_not_closed > 0 {
                eprintln!("warning: {} of {} rows had a linkage that did not close (see *_closed)", stats.rows_not_closed, stats.rows);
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
                return Err(exocal::Error::Usage("links: only --nominal is supported; calibrated links come from `exocal calibrate`".into()));
            }
            exocal::links::run_nominal(&device, hand_length_cm, &out)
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
