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
                eprintln!("warning: {} of {} rows had a linkage that did not close (see *_closed)", stats.rows_not_closed, stats.rows);
            }
            Ok(())
        }
        Command::Links { device, nominal, hand_length_cm, out } => {
            if !nominal {
                return Err(exocal::Error::Usage("links: only --nominal is supported; calibrated links come from `exocal calibrate`".into()));
            }
            exocal::links::run_nominal(&device, hand_length_cm, &out)
        }
        Command::Draw { device, links, digit, joints_deg, sensors_deg, out } => {
            let pose = match (joints_deg, sensors_deg) {
                (Some(j), None) => exocal::draw::PoseInput::JointsDeg(j),
                (None, Some(s)) => exocal::draw::PoseInput::SensorsDeg(s),
                _ => return Err(exocal::Error::Usage("draw: give exactly one of --joints-deg or --sensors-deg".into())),
            };
            for f in exocal::draw::run(&device, links.as_deref(), &digit, &pose, &out)? {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Sensitivity { device, pipeline, out, figure } => {
            let settings = match pipeline {
                Some(p) => exocal::sensitivity::settings_from_pipeline(&p)?,
                None => Default::default(),
            };
            exocal::sensitivity::run(&device, &settings, &out, figure.as_deref())?;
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
