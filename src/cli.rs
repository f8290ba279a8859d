//! Command-line definitions (docs/formats.md §7). One library call per subcommand; no science here.
//!
//! One convention for every command: `-o/--out` names the output (`--output` is an alias),
//! `-` is standard input or output wherever a single file is read or written, `-q/--quiet`,
//! `-v/--verbose` and `-j/--threads` are global, data go to stdout and messages to stderr.

use clap::{Args, CommandFactory, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

#[derive(Parser)]
#[command(name = "exocal", version, about = "Subject-specific kinematic calibration of hand exoskeletons")]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// No progress bars and no notices on stderr (warnings and errors still appear).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// More detail on stderr (e.g. every file written); repeat for more.
    #[arg(short, long, global = true, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Worker threads for parallel stages (default: RAYON_NUM_THREADS, else all cores).
    /// Results do not depend on it.
    #[arg(short = 'j', long, global = true, value_name = "N")]
    threads: Option<usize>,
}

/// A notice on stderr, unless `--quiet`.
macro_rules! info {
    ($($t:tt)*) => {
        if !exocal::progress::quiet() {
            eprintln!($($t)*);
        }
    };
}

#[derive(Subcommand)]
enum Command {
    #[command(flatten)]
    Device(DeviceCommand),
    #[command(flatten)]
    Stage(StageCommand),
    #[command(flatten)]
    Study(StudyCommand),
    #[command(flatten)]
    Report(ReportCommand),
    /// A lab's dataset folder: check it against what ingest needs, or draft its subject.json files.
    #[command(subcommand)]
    Dataset(DatasetCommand),
    /// Print a shell completion script to stdout (e.g. `exocal completions bash > ~/.local/share/bash-completion/completions/exocal`).
    Completions {
        /// The shell.
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff) to stdout, or write exocal.1 and one page per subcommand into a folder.
    Man {
        /// Output folder for exocal.1 and exocal-<command>.1 (default: exocal.1 on stdout).
        #[arg(short, long, visible_alias = "output")]
        out: Option<PathBuf>,
    },
}

/// `exocal dataset check | init` (docs/formats.md §6.2).
#[derive(Subcommand)]
enum DatasetCommand {
    /// Everything ingest needs, checked without writing anything: per subject its trials,
    /// roles, durations, rates, markers, gaps, exo channels and sync, then every problem
    /// with its file and field. Exit status 0 when ingest would accept the dataset, 2 otherwise.
    Check {
        /// Dataset folder (DIR/<subject>/subject.json, exo/, mocap/).
        dir: PathBuf,
        /// Device description (TOML); default: each subject.json's `device`.
        #[arg(long)]
        device: Option<PathBuf>,
        /// Pipeline file (TOML) whose `[mocap]` table ingest will use; default: the defaults.
        #[arg(long)]
        pipeline: Option<PathBuf>,
    },
    /// Write a subject.json draft into every subject folder that has none, from the
    /// recordings' file names and marker labels, and print every guess to confirm.
    Init {
        /// Dataset folder (DIR/<subject>/exo/*.csv and mocap/*.c3d).
        dir: PathBuf,
        /// Where the drafts go (OUT/<subject>/subject.json); default: DIR itself.
        #[arg(short, long, visible_alias = "output")]
        out: Option<PathBuf>,
    },
}

impl DatasetCommand {
    fn run(self) -> exocal::Result<()> {
        match self {
            Self::Check { dir, device, pipeline } => {
                let mocap = pipeline
                    .map(|p| exocal::settings::Pipeline::load(&p))
                    .transpose()?
                    .map(|p| p.mocap)
                    .unwrap_or_default();
                let c = exocal::stages::dataset::check(&dir, device.as_deref(), &mocap)?;
                let text = exocal::stages::dataset::render(&c);
                exocal::files::write_atomic(std::path::Path::new("-"), text.as_bytes())?;
                if c.problems.is_empty() {
                    Ok(())
                } else {
                    Err(exocal::Error::bad_input(
                        &dir,
                        format!("{} problem(s): ingest would refuse this dataset", c.problems.len()),
                    ))
                }
            }
            Self::Init { dir, out } => {
                let out = out.unwrap_or_else(|| dir.clone());
                let done = exocal::stages::dataset::init(&dir, &out)?;
                let text = exocal::stages::dataset::render_init(&done);
                exocal::files::write_atomic(std::path::Path::new("-"), text.as_bytes())?;
                Ok(())
            }
        }
    }
}

/// Commands on one device and one wearer's recordings: track, calibrate, design a protocol, draw, read C3D, sensitivity.
#[derive(Subcommand)]
enum DeviceCommand {
    /// Sensor angles → joint angles and fingertips, row by row (file or stdin stream).
    Track(TrackCommand),
    /// Calibrate the virtual links from the two protocol recordings of one donning (docs/protocol.md §3).
    Calibrate(CalibrateCommand),
    /// Beyond the paper (docs/protocol.md §3.3): rank the candidate extra calibration phases
    /// by the information they would add to these two recordings (no motion capture).
    DesignProtocol {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Phase φ1 recording: flat hand (exo CSV).
        #[arg(long)]
        flat: PathBuf,
        /// Phase φ2 recording: isolated MCP flexion (exo CSV).
        #[arg(long)]
        mcp: PathBuf,
        /// Hand length [cm] (default: the device's reference hand).
        #[arg(long)]
        hand_length_cm: Option<f64>,
        /// Pipeline file ([study.calibration], [extended]; default: built-in).
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Output design (JSON).
        #[arg(short, long, visible_alias = "output")]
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
        /// Output links file (JSON; `-`: stdout).
        #[arg(short, long, visible_alias = "output")]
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
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Replay a trial in 3-D in the browser: one self-contained HTML page (docs/formats.md §7).
    View {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// The calibration to replay (links JSON); the linkage is drawn with it.
        #[arg(long)]
        links: PathBuf,
        /// Exo recording (CSV).
        #[arg(long, required_unless_present = "build", conflicts_with = "build")]
        exo: Option<PathBuf>,
        /// With --exo: a mocap table of the BUILD form (BUILD/<subject>/mocap/<trial>.parquet).
        #[arg(long, requires = "exo")]
        mocap: Option<PathBuf>,
        /// With --mocap: exo time minus mocap time [s] (the trial's `offset_s` in sync.json).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, requires = "mocap")]
        mocap_offset_s: f64,
        /// BUILD folder (ingested and synced) holding the trial.
        #[arg(long, requires_all = ["subject", "trial"])]
        build: Option<PathBuf>,
        /// With --build: the subject.
        #[arg(long, requires = "build")]
        subject: Option<String>,
        /// With --build: the trial (e.g. pinch, index_mcp_pip_r1).
        #[arg(long, requires = "build")]
        trial: Option<String>,
        /// Methods to show beside the calibrated one (even, optimal: with --build).
        #[arg(long, value_enum, num_args = 1.., default_values_t = [CompareMethod::Nominal])]
        compare: Vec<CompareMethod>,
        /// The weights of `optimal` (the file `calibrate --weights` reads).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Pipeline file: `[report]` digit planes, `[study.adapt]`, `[study.calibration]`.
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Frames per second of the page (the exo rows are decimated to it).
        #[arg(long, default_value_t = exocal::view::DISPLAY_HZ)]
        display_hz: f64,
        /// Output page (HTML).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Describe a recording (C3D or CSV): markers, frames, rates, analog channels, units, gaps.
    Inspect {
        /// The recording (`-`: stdin).
        file: PathBuf,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Export a mocap recording's markers to CSV (millimetres, gaps as empty cells).
    Export {
        /// The mocap recording: .c3d, .tsv (QTM), .trc (OpenSim) or .csv (Nexus); `-`: a C3D on stdin.
        file: PathBuf,
        /// Output CSV (`-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Fingertip sensitivity to each virtual link (docs/model.md §2.6, paper Fig. 4).
    Sensitivity {
        /// Device description (TOML).
        #[arg(long)]
        device: PathBuf,
        /// Pipeline file whose [sensitivity] table holds the settings (defaults otherwise).
        #[arg(long)]
        pipeline: Option<PathBuf>,
        /// Output JSON (`-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
        /// Figure file stem (STEM.svg, STEM.png).
        #[arg(long)]
        figure: Option<PathBuf>,
    },
}

// `exocal calibrate`'s options (its help text is the variant's, above).
#[derive(Args)]
struct CalibrateCommand {
    /// Device description (TOML).
    #[arg(long)]
    device: PathBuf,
    /// Phase φ1 recording: flat hand, static (exo CSV; `-`: stdin).
    #[arg(long, required_unless_present = "build", conflicts_with = "build", requires = "mcp")]
    flat: Option<PathBuf>,
    /// Phase φ2 recording: isolated MCP flexion (exo CSV; `-`: stdin).
    #[arg(long, required_unless_present = "build", conflicts_with = "build", requires = "flat")]
    mcp: Option<PathBuf>,
    /// Instead of --flat and --mcp: a BUILD folder (`exocal ingest`) whose subject's
    /// flat-hand and MCP-flexion trials are the phases (e.g. an XDF session's, cut
    /// between their events); the hand length is the subject's unless given.
    #[arg(long, requires = "subject")]
    build: Option<PathBuf>,
    /// With --build: the subject.
    #[arg(long, requires = "build")]
    subject: Option<String>,
    /// Weights JSON {"index": [6], "middle": [6], "thumb": [8]}; missing digit: all 1.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Hand length [cm]: segment lengths and the x2 prior (default: the device's reference hand).
    #[arg(long)]
    hand_length_cm: Option<f64>,
    /// Pipeline file whose [study.calibration] settings to use (default: built-in = paper.toml).
    #[arg(long)]
    pipeline: Option<PathBuf>,
    /// Output links file (JSON) with diagnostics (`-`: stdout).
    #[arg(short, long, visible_alias = "output")]
    out: PathBuf,
}

// `exocal track`'s options (its help text is the variant's, above).
#[derive(Args)]
struct TrackCommand {
    /// Device description (TOML).
    #[arg(long)]
    device: PathBuf,
    /// Links file (JSON) from `calibrate` or `links --nominal`.
    #[arg(long)]
    links: PathBuf,
    /// Exo recording CSV, or `-` for stdin (streams: a row out per row in).
    #[arg(short, long, default_value = "-")]
    input: String,
    /// Output CSV, or `-` for stdout.
    #[arg(short, long, visible_alias = "output", default_value = "-")]
    out: String,
    /// Live input (`-`): stop at the first bad row instead of skipping it with a warning.
    #[arg(long)]
    strict: bool,
    /// Track only these digits (comma separated, e.g. `index,middle`); each must be in
    /// the links file and in the recording. Default: every digit of the links file, and
    /// a recorded digit the links file lacks is an error.
    #[arg(long, value_delimiter = ',', value_name = "DIGITS")]
    digits: Option<Vec<exocal::model::Digit>>,
    /// Track with links whose calibration checks failed (`checks_failed`), with a
    /// warning; without it such links are refused (exit 2).
    #[arg(long)]
    allow_failed_checks: bool,
    /// Follow strap slippage online: adapt v1 from the redundant sensors (needs a links
    /// file from `calibrate`); adds the adapted links and their sd per digit.
    #[arg(long)]
    adapt: bool,
    /// With --adapt: tracking trials recorded since the calibration (each adds one
    /// slippage step to the prior's variance).
    #[arg(long, default_value_t = 1.0, requires = "adapt")]
    adapt_trials: f64,
    /// With --adapt: pipeline file whose `[study.adapt]` settings the filter uses
    /// (default: the built-in defaults, those of `pipelines/paper.toml`).
    #[arg(long, requires = "adapt")]
    pipeline: Option<PathBuf>,
    /// Read the exo stream from the LSL stream of this name instead of --input (channel
    /// labels = the exo CSV's columns; time_s = the sample's LSL timestamp).
    #[arg(long, value_name = "NAME", conflicts_with = "input")]
    lsl_in: Option<String>,
    /// Publish joint angles and fingertips as an LSL outlet of this name instead of
    /// writing --out (the exo sample's timestamp carried over with --lsl-in).
    #[arg(long, value_name = "NAME", conflicts_with = "out")]
    lsl_out: Option<String>,
    /// With --lsl-in: seconds to wait for the stream and for each sample before
    /// stopping with an error.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    lsl_timeout: f64,
}

/// `simulate --format`: how the twin writes its mocap recordings
/// ([`exocal::twin::DatasetFormat`]; a new format is a variant here and there).
#[derive(Clone, Copy, Debug, ValueEnum)]
enum DatasetFormatArg {
    /// Exo CSV and C3D.
    Native,
    /// Qualisys Track Manager TSV export (`<trial>.tsv`, sync line in `<trial>_a.tsv`).
    QtmTsv,
    /// OpenSim TRC (no analog channel: sync by cross-correlation).
    Trc,
    /// Vicon Nexus CSV export (Devices and Trajectories sections).
    NexusCsv,
    /// One LabRecorder XDF session per subject: exo, mocap and trial-event streams.
    Xdf,
}

impl From<DatasetFormatArg> for exocal::twin::DatasetFormat {
    fn from(f: DatasetFormatArg) -> Self {
        match f {
            DatasetFormatArg::Native => Self::Native,
            DatasetFormatArg::QtmTsv => Self::QtmTsv,
            DatasetFormatArg::Trc => Self::Trc,
            DatasetFormatArg::NexusCsv => Self::NexusCsv,
            DatasetFormatArg::Xdf => Self::Xdf,
        }
    }
}

/// The study's stages as files in, files out (`make reproduce`): simulate → ingest → sync → search → merge → average → validate.
#[derive(Subcommand)]
enum StageCommand {
    /// Simulate the twin cohort: exo CSVs, mocap C3Ds, truth and manifest under DIR.
    Simulate {
        /// Cohort description (TOML).
        #[arg(long)]
        cohort: PathBuf,
        /// Output folder.
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
        /// Override the cohort file's `protocol` ("paper" or "extended"; docs/twin.md §5.8).
        #[arg(long, value_enum)]
        protocol: Option<ProtocolArg>,
        /// File format of the recordings: native (exo CSV and C3D), a lab system's mocap
        /// export beside the exo CSV, or one LabRecorder XDF session per subject
        /// (docs/formats.md §6.2).
        #[arg(long, value_enum, default_value_t = DatasetFormatArg::Native)]
        format: DatasetFormatArg,
    },
    /// Dataset (DIR/<subject>/subject.json, exo CSV, C3D) → checked per-trial artifacts in BUILD.
    Ingest {
        /// Dataset folder.
        #[arg(long)]
        dataset: PathBuf,
        /// Output BUILD folder (BUILD/<subject>/…).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
        /// Device description (TOML); default: subject.json's `device`.
        #[arg(long)]
        device: Option<PathBuf>,
        /// Ingest the good subjects even when some fail (the exit status is still 2).
        #[arg(long)]
        keep_going: bool,
        /// Pipeline file (TOML) whose `[mocap]` table sets the marker processing; default: the defaults.
        #[arg(long)]
        pipeline: Option<PathBuf>,
    },
    /// Exo ↔ mocap clock offsets (TTL, else cross-correlation) → BUILD/<subject>/sync.json.
    Sync {
        /// BUILD folder written by `ingest`.
        #[arg(long)]
        build: PathBuf,
        /// Device description (TOML); default: the one ingest used.
        #[arg(long)]
        device: Option<PathBuf>,
        /// Pipeline file (TOML) whose `[sync]` table sets the TTL level, lag window and quality bound; default: the defaults.
        #[arg(long)]
        pipeline: Option<PathBuf>,
    },
    /// Weight search (docs/protocol.md §4): per subject and digit, seeded weight draws scored against mocap.
    Search {
        /// BUILD folder written by `ingest` and `sync`.
        #[arg(long)]
        build: PathBuf,
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Output JSON (`-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
        /// Run only shard I of N (1-based) of the work units and write a partial result
        /// for `exocal merge` to --out.
        #[arg(long, value_name = "I/N", value_parser = exocal::study::shard::Shard::parse)]
        shard: Option<exocal::study::shard::Shard>,
    },
    /// Merge a complete set of `search --shard` files (any order) into the search results.
    Merge {
        /// The shard files, one per shard 1/N … N/N.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
        /// Output JSON (the search results; `-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Average the per-subject optimal weights (and leave-one-subject-out means).
    Average {
        /// Search results (JSON; `-`: stdin).
        #[arg(long)]
        search: PathBuf,
        /// Output JSON (`-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Validate uncalibrated, even, optimal and LOSO weights; writes the study summary.
    Validate {
        #[command(flatten)]
        inputs: StudyInputs,
        /// Output JSON (validation details; `-`: stdout).
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
        /// The study summary (JSON) the report reads.
        #[arg(long, default_value = "reports/summary.json")]
        summary: PathBuf,
    },
}

/// The studies beyond the paper's, each over the stages' files: the extended protocol, cohorts, the error budget, the adaptive filter without slippage, the solver sweep and gap, the twin self-check.
#[derive(Subcommand)]
enum StudyCommand {
    /// Beyond the paper: the extended protocol on the twin (design, search, average,
    /// validation against the paper protocol) → reports/protocol.{json,md} and its figure.
    Extended {
        /// BUILD of the extended twin dataset (ingested and synced).
        #[arg(long)]
        build: PathBuf,
        /// The extended twin dataset (`simulate --protocol extended`).
        #[arg(long)]
        dataset: PathBuf,
        /// Pipeline file (pipelines/extended.toml).
        #[arg(long)]
        pipeline: PathBuf,
        /// The paper study's averaged optimal weights (reports/optimal_weights.json).
        #[arg(long)]
        paper_weights: PathBuf,
        /// Reports folder.
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// The study on N twin cohorts differing only in the cohort seed (pipeline `[cohorts]`).
    Cohorts {
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Work folder (one sub-folder per cohort).
        #[arg(long, default_value = "build/cohorts")]
        work: PathBuf,
        /// Output JSON.
        #[arg(short, long, visible_alias = "output", default_value = "reports/cohorts.json")]
        out: PathBuf,
    },
    /// The error budget: the study with each twin error source off, and each alone.
    ErrorBudget {
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Work folder (one sub-folder per variant).
        #[arg(long, default_value = "build/error_budget")]
        work: PathBuf,
        /// Output JSON.
        #[arg(short, long, visible_alias = "output", default_value = "reports/error_budget.json")]
        out: PathBuf,
    },
    /// The adaptive method with the twin's slippage off: its change against Opt. per subject (bound 0.1).
    AdaptiveNoSlippage {
        /// Pipeline file (TOML).
        #[arg(long)]
        pipeline: PathBuf,
        /// Work folder.
        #[arg(long, default_value = "build/adaptive_no_slippage")]
        work: PathBuf,
        /// Output JSON.
        #[arg(short, long, visible_alias = "output", default_value = "reports/adaptive_no_slippage.json")]
        out: PathBuf,
    },
    /// The solver sweep: search → average → validate under each solver configuration of a sweep file.
    SolverSweep {
        /// BUILD folder written by `ingest` and `sync`.
        #[arg(long)]
        build: PathBuf,
        /// Sweep file (TOML): the configurations.
        #[arg(long, default_value = "pipelines/solver-sweep.toml")]
        sweep: PathBuf,
        /// Draws per subject and digit instead of the sweep file's (a quick look; the
        /// committed reports use the file's).
        #[arg(long)]
        draws: Option<usize>,
        /// Output JSON.
        #[arg(short, long, visible_alias = "output", default_value = "reports/solver_sweep.json")]
        out: PathBuf,
    },
    /// Where the configured solver stopped vs the minimum of the same cost (paper-exact analysis).
    SolverGap {
        // pipeline: e.g. pipelines/paper-exact.toml; search and average of that pipeline.
        #[command(flatten)]
        inputs: StudyInputs,
        /// Output JSON.
        #[arg(short, long, visible_alias = "output")]
        out: PathBuf,
    },
    /// Twin self-check: calibrated links within 2 SE of the twin's truth (reads truth/; not a pipeline stage).
    TwinCheck {
        /// BUILD folder written by `ingest` and `sync`.
        #[arg(long)]
        build: PathBuf,
        /// The twin dataset (with truth/), as written by `simulate`.
        #[arg(long)]
        dataset: PathBuf,
        /// Pipeline file (TOML) whose calibration settings to use.
        #[arg(long)]
        pipeline: PathBuf,
        /// Weights JSON (default: even weights).
        #[arg(long)]
        weights: Option<PathBuf>,
        /// Output JSON (a Markdown section is written beside it).
        #[arg(short, long, visible_alias = "output", default_value = "reports/twin_check.json")]
        out: PathBuf,
    },
}

/// The report pages and files drawn from the studies' results.
#[derive(Subcommand)]
enum ReportCommand {
    /// The solver sweep's Markdown table and figure from its JSON.
    SolverSweepReport {
        /// `exocal solver-sweep` output.
        #[arg(long, default_value = "reports/solver_sweep.json")]
        sweep: PathBuf,
        /// The paper's published numbers (TOML).
        #[arg(long, default_value = "pipelines/paper-published.toml")]
        published: PathBuf,
        /// Output folder (solver_sweep.md, figures/solver_sweep.{svg,png}).
        #[arg(short, long, visible_alias = "output", default_value = "reports")]
        out: PathBuf,
    },
    /// The paper-exact configuration beside ours: reports/paper_exact.md.
    PaperExactReport {
        /// Summary of our configuration.
        #[arg(long, default_value = "reports/summary.json")]
        summary: PathBuf,
        /// Summary of the paper-exact configuration.
        #[arg(long, default_value = "reports/paper-exact/summary.json")]
        paper_exact: PathBuf,
        /// `exocal solver-gap` output of the paper-exact configuration.
        #[arg(long, default_value = "reports/paper-exact/solver_gap.json")]
        gap: PathBuf,
        /// The paper's published numbers (TOML).
        #[arg(long, default_value = "pipelines/paper-published.toml")]
        published: PathBuf,
        /// The solver sweep's results (`exocal solver-sweep`), whose conclusion closes the
        /// report; without it the report draws no conclusion across solver configurations.
        #[arg(long)]
        sweep: Option<PathBuf>,
        /// Output Markdown file.
        #[arg(short, long, visible_alias = "output", default_value = "reports/paper_exact.md")]
        out: PathBuf,
    },
    /// Tables, figures and index.html from the study summary (docs/protocol.md §4, docs/formats.md §6, §7).
    Report {
        /// Study summary (JSON) written by the study stages.
        #[arg(long, default_value = "reports/summary.json")]
        summary: PathBuf,
        /// Sensitivity analysis (JSON) from `exocal sensitivity` [default: reports/sensitivity.json
        /// if it exists; else the Fig. 4 section is omitted].
        #[arg(long)]
        sensitivity: Option<PathBuf>,
        /// The paper's published numbers (TOML) [default: pipelines/paper-published.toml if it
        /// exists; else the comparisons with the paper are omitted].
        #[arg(long)]
        published: Option<PathBuf>,
        /// Output folder (tables, figures/, index.html).
        #[arg(short, long, visible_alias = "output", default_value = "reports")]
        out: PathBuf,
    },
}

/// What the study stages after the search read (`validate`, `solver-gap`).
#[derive(Args)]
struct StudyInputs {
    /// BUILD folder written by `ingest` and `sync`.
    #[arg(long)]
    build: PathBuf,
    /// Pipeline file (TOML).
    #[arg(long)]
    pipeline: PathBuf,
    /// Search results (JSON) of that pipeline.
    #[arg(long)]
    search: PathBuf,
    /// Average results (JSON) of that pipeline.
    #[arg(long)]
    average: PathBuf,
}

fn dispatch(cmd: Command) -> exocal::Result<()> {
    match cmd {
        Command::Device(c) => c.run(),
        Command::Stage(c) => c.run(),
        Command::Study(c) => c.run(),
        Command::Report(c) => c.run(),
        Command::Dataset(c) => c.run(),
        Command::Completions { shell } => {
            let mut cmd = Cli::command();
            let mut buf = Vec::new();
            clap_complete::generate(shell, &mut cmd, "exocal", &mut buf);
            exocal::files::write_atomic(std::path::Path::new("-"), &buf)
        }
        Command::Man { out } => man_pages(out.as_deref()),
    }
}

impl DeviceCommand {
    fn run(self) -> exocal::Result<()> {
        match self {
            Self::Track(t) => t.run(),
            Self::Calibrate(c) => c.run(),
            Self::DesignProtocol { device, flat, mcp, hand_length_cm, pipeline, out } => {
                let args = exocal::study::protocol_design::DesignArgs {
                    device: &device,
                    flat: &flat,
                    mcp: &mcp,
                    pipeline: pipeline.as_deref(),
                    hand_length_cm,
                    out: &out,
                };
                for line in exocal::study::protocol_design::design_protocol(&args)? {
                    info!("{line}");
                }
                Ok(())
            }
            Self::Links { device, nominal, hand_length_cm, out } => {
                if !nominal {
                    return Err(exocal::Error::Usage(
                        "links: only --nominal is supported; calibrated links come from `exocal calibrate`".into(),
                    ));
                }
                exocal::formats::links::run_nominal(&device, hand_length_cm, &out)
            }
            Self::Draw { device, links, digit, joints_deg, sensors_deg, out } => {
                let pose = draw_pose(joints_deg, sensors_deg)?;
                let files = exocal::stages::draw::run(&device, links.as_deref(), &digit, &pose, &out)?;
                let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
                info!("draw: wrote {}", names.join(", "));
                Ok(())
            }
            Self::View {
                device,
                links,
                exo,
                mocap,
                mocap_offset_s,
                build,
                subject,
                trial,
                compare,
                weights,
                pipeline,
                display_hz,
                out,
            } => {
                let source = match (&exo, &build, &subject, &trial) {
                    (Some(exo), _, _, _) => exocal::view::command::TrialSource::Files {
                        exo,
                        mocap: mocap.as_deref().map(|m| (m, mocap_offset_s)),
                    },
                    (None, Some(build), Some(subject), Some(trial)) => {
                        exocal::view::command::TrialSource::Build { build, subject, trial }
                    }
                    _ => {
                        return Err(exocal::Error::Usage(
                            "view: give --exo, or --build with --subject and --trial".into(),
                        ))
                    }
                };
                let compare: Vec<exocal::view::Method> = compare.iter().map(|c| c.method()).collect();
                let args = exocal::view::command::ViewArgs {
                    device: &device,
                    links: &links,
                    source,
                    compare: &compare,
                    weights: weights.as_deref(),
                    pipeline: pipeline.as_deref(),
                    display_hz,
                    out: &out,
                };
                let v = exocal::view::command::run(&args)?;
                info!(
                    "view: {} frames, methods {}, {} bytes → {}",
                    v.frames,
                    v.methods.join(", "),
                    v.bytes,
                    out.display()
                );
                Ok(())
            }
            Self::Inspect { file, json } => inspect(&file, json),
            Self::Export { file, out } => exocal::formats::mocap_recording::export_csv(&file, &out),
            Self::Sensitivity { device, pipeline, out, figure } => {
                let settings = match pipeline {
                    Some(p) => exocal::stages::sensitivity::settings_from_pipeline(&p)?,
                    None => Default::default(),
                };
                exocal::stages::sensitivity::run(&device, &settings, &out, figure.as_deref())?;
                Ok(())
            }
        }
    }
}

impl CalibrateCommand {
    fn run(self) -> exocal::Result<()> {
        use exocal::calibrate::run::{CalibrateArgs, Phases};
        let CalibrateCommand { device, flat, mcp, build, subject, weights, hand_length_cm, pipeline, out } = self;
        let ingested = match (&build, &subject) {
            (Some(b), Some(s)) => {
                Some(exocal::view::build::calibration(b, s, &exocal::device::Device::load(&device)?)?)
            }
            _ => None,
        };
        let (phases, hand_length_cm) = match (&ingested, &flat, &mcp) {
            (Some(c), _, _) => (Phases::Read { flat: &c.flat, mcp: &c.mcp }, hand_length_cm.or(Some(c.hand_length_cm))),
            (None, Some(flat), Some(mcp)) => (Phases::Files { flat, mcp }, hand_length_cm),
            _ => return Err(exocal::Error::Usage("calibrate: give --flat and --mcp, or --build and --subject".into())),
        };
        let args = CalibrateArgs {
            device: &device,
            phases,
            weights: weights.as_deref(),
            hand_length_cm,
            pipeline: pipeline.as_deref(),
            out: &out,
        };
        let run = exocal::calibrate::run::run(&args)?;
        if let Some(n) = &run.notice {
            info!("{n}");
        }
        for d in &run.summary {
            info!("{}", d.line());
        }
        run.failed_checks.map_or(Ok(()), Err)
    }
}

impl TrackCommand {
    fn run(self) -> exocal::Result<()> {
        let TrackCommand {
            device,
            links,
            input,
            out,
            strict,
            digits,
            allow_failed_checks,
            adapt,
            adapt_trials,
            pipeline,
            lsl_in,
            lsl_out,
            lsl_timeout,
        } = self;
        if !(adapt_trials.is_finite() && adapt_trials >= 0.0) {
            return Err(exocal::Error::Usage(format!("--adapt-trials must be >= 0, found {adapt_trials}")));
        }
        let settings = match &pipeline {
            Some(p) => exocal::settings::Pipeline::load(p)?.study.adapt,
            None => exocal::settings::AdaptSettings::default(),
        };
        let adapt = adapt.then_some((&settings, adapt_trials));
        use exocal::stages::track::{Input, Output, TrackArgs, WarningSink};
        // `-` is stdin or stdout; an LSL stream stands in for either.
        let input = match lsl_in {
            Some(name) => Input::Lsl(name),
            None if input == "-" => Input::Stdin,
            None => Input::File(input.into()),
        };
        let output = match lsl_out {
            Some(name) => Output::Lsl(name),
            None if out == "-" => Output::Stdout,
            None => Output::File(out.into()),
        };
        let warn = |w: &str| eprintln!("{w}");
        let args = TrackArgs {
            device: &device,
            links: &links,
            input: &input,
            output: &output,
            strict,
            adapt,
            lsl_timeout_s: lsl_timeout,
            digits: digits.as_deref(),
            allow_failed_checks,
            warnings: WarningSink::new(&warn),
        };
        let stats = exocal::stages::track::run(&args)?;
        if let Some(n) = &stats.notice {
            info!("{n}");
        }
        if stats.bad_rows > 0 {
            eprintln!("warning: {} bad input row(s) skipped (use --strict to stop at the first)", stats.bad_rows);
        }
        if stats.rows_not_closed > 0 {
            eprintln!(
                "warning: {} of {} rows had a linkage that did not close (see *_closed)",
                stats.rows_not_closed, stats.rows
            );
        }
        Ok(())
    }
}

/// `exocal draw`'s pose: exactly one of `--joints-deg` or `--sensors-deg`.
fn draw_pose(
    joints_deg: Option<Vec<f64>>,
    sensors_deg: Option<Vec<f64>>,
) -> exocal::Result<exocal::stages::draw::PoseInput> {
    match (joints_deg, sensors_deg) {
        (Some(j), None) => Ok(exocal::stages::draw::PoseInput::JointsDeg(j)),
        (None, Some(s)) => Ok(exocal::stages::draw::PoseInput::SensorsDeg(s)),
        _ => Err(exocal::Error::Usage("draw: give exactly one of --joints-deg or --sensors-deg".into())),
    }
}

/// `exocal inspect`: a C3D file's summary on stdout, as text or JSON.
fn inspect(file: &std::path::Path, json: bool) -> exocal::Result<()> {
    let summary = exocal::formats::c3d::inspect::summarize(file)?;
    if json {
        let text = serde_json::to_string_pretty(&summary).map_err(|e| exocal::Error::Usage(format!("inspect: {e}")))?;
        exocal::files::write_atomic(std::path::Path::new("-"), format!("{text}\n").as_bytes())?;
    } else {
        exocal::files::write_atomic(
            std::path::Path::new("-"),
            exocal::formats::c3d::inspect::render_text(&summary).as_bytes(),
        )?;
    }
    Ok(())
}

impl StageCommand {
    fn run(self) -> exocal::Result<()> {
        match self {
            Self::Simulate { cohort, out, protocol, format } => {
                let protocol = protocol.map(exocal::twin::cohort::Protocol::from);
                let options = exocal::twin::SimulateOptions { protocol, format: format.into() };
                let s = exocal::twin::run(&cohort, &out, &options)?;
                let redraws: u32 = s.redraws.iter().map(|(_, n)| n).sum();
                info!(
                    "simulate: {} subjects, {} files, {} bytes, {redraws} donning redraw(s) → {}",
                    s.subjects,
                    s.files,
                    s.bytes,
                    out.display()
                );
                Ok(())
            }
            Self::Ingest { dataset, out, device, keep_going, pipeline } => {
                let mocap = pipeline
                    .map(|p| exocal::settings::Pipeline::load(&p))
                    .transpose()?
                    .map(|p| p.mocap)
                    .unwrap_or_default();
                let r = exocal::stages::ingest::run(&dataset, &out, device.as_deref(), keep_going, &mocap)?;
                for w in &r.warnings {
                    eprintln!("warning: {w}");
                }
                info!("ingested {} subject(s) into {}", r.ingested.len(), out.display());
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
            Self::Sync { build, device, pipeline } => {
                let settings = pipeline
                    .map(|p| exocal::settings::Pipeline::load(&p))
                    .transpose()?
                    .map(|p| p.sync)
                    .unwrap_or_default();
                let r = exocal::stages::sync::run(&build, device.as_deref(), &settings)?;
                r.check(settings.min_quality)?;
                for w in &r.warnings {
                    eprintln!("warning: {w}");
                }
                for (s, res) in &r.subjects {
                    use exocal::protocol::SyncMethod;
                    let n = |m: SyncMethod| res.iter().filter(|x| x.method == m).count();
                    let lsl = n(SyncMethod::Lsl);
                    let lsl = if lsl > 0 { format!("lsl {lsl}, ") } else { String::new() };
                    info!(
                        "{s}: {} trial(s): {lsl}ttl {}, xcorr {}, none {}",
                        res.len(),
                        n(SyncMethod::Ttl),
                        n(SyncMethod::Xcorr),
                        n(SyncMethod::None)
                    );
                }
                Ok(())
            }
            Self::Search { build, pipeline, out, shard: Some(shard) } => {
                let r =
                    exocal::study::stages::search_shard(&build, &pipeline, shard, &out, !exocal::progress::quiet())?;
                let draws: usize = r.units.iter().map(|u| u.end - u.start).sum();
                info!(
                    "search: shard {shard}: {} unit(s), {draws} calibrations in {:.1} s → {}",
                    r.units.len(),
                    r.wall_time_s,
                    out.display()
                );
                Ok(())
            }
            Self::Search { build, pipeline, out, shard: None } => {
                let r = exocal::study::stages::search(&build, &pipeline, &out, !exocal::progress::quiet())?;
                info!(
                    "search: {} subject(s) × {} draws in {:.1} s → {}",
                    r.subjects.len(),
                    r.samples,
                    r.wall_time_s,
                    out.display()
                );
                Ok(())
            }
            Self::Merge { shards, out } => {
                let r = exocal::study::merge::merge_files(&shards, &out)?;
                info!(
                    "merge: {} shard(s), {} subject(s) × {} draws → {}",
                    shards.len(),
                    r.subjects.len(),
                    r.samples,
                    out.display()
                );
                Ok(())
            }
            Self::Average { search, out } => {
                exocal::study::stages::average(&search, &out)?;
                Ok(())
            }
            Self::Validate { inputs: StudyInputs { build, pipeline, search, average }, out, summary } => {
                let r = exocal::study::stages::validate(&build, &pipeline, &search, &average, &out, &summary)?;
                info!(
                    "validate: {} subject(s) in {:.1} s → {}, {}",
                    r.subjects.len(),
                    r.wall_time_s,
                    out.display(),
                    summary.display()
                );
                Ok(())
            }
        }
    }
}

impl StudyCommand {
    fn run(self) -> exocal::Result<()> {
        match self {
            Self::Extended { build, dataset, pipeline, paper_weights, out } => {
                let args = exocal::study::protocol_design::ExtendedArgs {
                    build: &build,
                    dataset: &dataset,
                    pipeline: &pipeline,
                    paper_weights: &paper_weights,
                };
                for line in exocal::report::protocol::run(&args, &out)? {
                    info!("{line}");
                }
                Ok(())
            }
            Self::Cohorts { pipeline, work, out } => {
                let r = exocal::study::variants::cohorts(&pipeline, &work, &out)?;
                info!("cohorts: {} cohort(s) × {} draws → {}", r.cohorts.len(), r.samples, out.display());
                Ok(())
            }
            Self::ErrorBudget { pipeline, work, out } => {
                let r = exocal::study::variants::error_budget(&pipeline, &work, &out)?;
                info!("error-budget: {} variant(s) × {} draws → {}", r.variants.len(), r.samples, out.display());
                Ok(())
            }
            Self::AdaptiveNoSlippage { pipeline, work, out } => {
                let r = exocal::study::variants::no_slippage(&pipeline, &work, &out)?;
                info!(
                    "adaptive-no-slippage: worst adaptive − Opt. {:+.3} (bound {}) over {} subject(s) → {}",
                    r.worst_change,
                    r.bound,
                    r.subjects.len(),
                    out.display()
                );
                Ok(())
            }
            Self::SolverSweep { build, sweep, draws, out } => {
                let r =
                    exocal::study::solver_sweep::solver_sweep(&build, &sweep, draws, &out, !exocal::progress::quiet())?;
                info!(
                    "solver-sweep: {} configuration(s) × {} draws → {}",
                    r.configurations.len(),
                    r.draws,
                    out.display()
                );
                Ok(())
            }
            Self::SolverGap { inputs: StudyInputs { build, pipeline, search, average }, out } => {
                let r = exocal::study::solver_gap::solver_gap(&build, &pipeline, &search, &average, &out)?;
                for (d, b) in &r.by_digit {
                    info!(
                        "{d}: {} of {} draws stopped more than 1 % above the minimum; {} minima not finite",
                        b.stopped_short, b.draws, b.min_not_finite
                    );
                }
                Ok(())
            }
            Self::TwinCheck { build, dataset, pipeline, weights, out } => {
                let r = exocal::selfcheck::run(&build, &dataset, &pipeline, weights.as_deref(), &out)?;
                info!(
                    "twin self-check: {} of {} links within 2 SE of the truth ({:.0} %)",
                    r.overall.covered,
                    r.overall.total,
                    100.0 * r.overall.fraction
                );
                Ok(())
            }
        }
    }
}

impl ReportCommand {
    fn run(self) -> exocal::Result<()> {
        match self {
            Self::SolverSweepReport { sweep, published, out } => {
                let files = exocal::report::solver_sweep::run(&sweep, &published, &out)?;
                info!("solver-sweep-report: {} file(s) → {}", files.len(), out.display());
                Ok(())
            }
            Self::PaperExactReport { summary, paper_exact, gap, published, sweep, out } => {
                exocal::report::paper_exact::run(&summary, &paper_exact, &gap, &published, sweep.as_deref(), &out)?;
                Ok(())
            }
            Self::Report { summary, sensitivity, published, out } => {
                let or_default = |given: Option<PathBuf>, default: &str| {
                    given.or_else(|| Some(PathBuf::from(default)).filter(|p| p.is_file()))
                };
                let sensitivity = or_default(sensitivity, "reports/sensitivity.json");
                let published = or_default(published, "pipelines/paper-published.toml");
                let files = exocal::report::run(&summary, sensitivity.as_deref(), &out, published.as_deref())?;
                if exocal::progress::verbose() > 0 {
                    for f in &files {
                        eprintln!("{}", f.display());
                    }
                }
                info!("report: {} file(s) → {}", files.len(), out.join("index.html").display());
                Ok(())
            }
        }
    }
}

/// The man page of `exocal` (stdout), or of it and every subcommand (into `dir`).
fn man_pages(dir: Option<&std::path::Path>) -> exocal::Result<()> {
    let cmd = Cli::command();
    let render = |c: clap::Command, title: &str| -> exocal::Result<Vec<u8>> {
        let mut buf = Vec::new();
        clap_mangen::Man::new(c)
            .title(title.to_string())
            .render(&mut buf)
            .map_err(|e| exocal::Error::Usage(format!("man: {e}")))?;
        Ok(buf)
    };
    let Some(dir) = dir.filter(|d| !exocal::files::is_stdio(d)) else {
        return exocal::files::write_atomic(std::path::Path::new("-"), &render(cmd, "exocal")?);
    };
    exocal::files::write_atomic(&dir.join("exocal.1"), &render(cmd.clone(), "exocal")?)?;
    for sub in cmd.get_subcommands() {
        let name = format!("exocal-{}", sub.get_name());
        let page = sub.clone().version(env!("CARGO_PKG_VERSION"));
        exocal::files::write_atomic(&dir.join(format!("{name}.1")), &render(page, &name)?)?;
    }
    info!("man: pages in {}", dir.display());
    Ok(())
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
    exocal::progress::set_level(cli.quiet, cli.verbose);
    if let Some(n) = cli.threads {
        if let Err(e) = rayon::ThreadPoolBuilder::new().num_threads(n).build_global() {
            eprintln!("error: --threads {n}: {e}");
            return 2;
        }
    }
    match dispatch(cli.command) {
        Ok(()) => 0,
        // A closed stdout (`exocal inspect --json | head`) ends the command quietly with
        // status 0, as ripgrep does: the reader has what it wanted.
        Err(e) if exocal::files::is_broken_pipe(&e) => 0,
        Err(e) => {
            // Library messages already carry their causes (file, place, what was expected).
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// `simulate --protocol`: the twin's [`exocal::twin::cohort::Protocol`] on the command line
/// (the twin's crate has no clap).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProtocolArg {
    /// φ1 flat hand and φ2 MCP flexion only.
    Paper,
    /// Also `pip_flexion`, `fist` and `opposition`.
    Extended,
}

impl From<ProtocolArg> for exocal::twin::cohort::Protocol {
    fn from(p: ProtocolArg) -> Self {
        match p {
            ProtocolArg::Paper => exocal::twin::cohort::Protocol::Paper,
            ProtocolArg::Extended => exocal::twin::cohort::Protocol::Extended,
        }
    }
}

/// A method `exocal view --compare` shows beside the calibrated one.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CompareMethod {
    /// The device's nominal links: the uncalibrated hand.
    Nominal,
    /// The subject's calibration trials calibrated with even weights (needs --build).
    Even,
    /// The subject's calibration trials calibrated with --weights (needs --build).
    Optimal,
    /// The calibrated links followed online (track --adapt).
    Adaptive,
}

impl CompareMethod {
    fn method(self) -> exocal::view::Method {
        match self {
            CompareMethod::Nominal => exocal::view::Method::Nominal,
            CompareMethod::Even => exocal::view::Method::Even,
            CompareMethod::Optimal => exocal::view::Method::Optimal,
            CompareMethod::Adaptive => exocal::view::Method::Adaptive,
        }
    }
}
