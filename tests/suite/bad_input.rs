//! The bad-input suite: one table of cases over every subcommand — usage, every
//! file type (device and cohort and pipeline TOML, links/weights/subject/BUILD/search/
//! average JSON, exo CSV, C3D, the mocap text exports, Parquet), truncations, live streams, closed pipes, kills,
//! stale temporaries and a full disk (a 2 MB tmpfs when the test can mount one as root,
//! else those cases are skipped with a message).
//!
//! Each case runs the binary and asserts its exit status, words its stderr must hold
//! (file, key, line), paths that must not exist afterwards, and that no temporary
//! (`.NAME.tmp<pid>…`) is left in its folder. All cases run; the failures are listed
//! together.

// Clippy: the case tables are tuples of a name, a mutation and the expected messages.
#![allow(clippy::type_complexity)]

use exocal::artifacts::{self, Table};
use exocal::formats::c3d::C3d;
use exocal::formats::mocap_recording::{MocapFormat, MocapRecording};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn device() -> PathBuf {
    Path::new(ROOT).join("pipelines/devices/maestro-twin.toml")
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// The shared fixture: a two-subject twin (S1 with a TTL line, S4 without), ingested,
/// synced, searched with 2 draws, averaged; a nominal links file; a pipeline.
struct Fx {
    dir: PathBuf,
    cohort: PathBuf,
    data: PathBuf,
    build: PathBuf,
    pipeline: PathBuf,
    search: PathBuf,
    average: PathBuf,
    links: PathBuf,
    flat: PathBuf,
    mcp: PathBuf,
    c3d: PathBuf,
    /// `calibrate` on S1's two phases: links with `adapt_baseline` and no failed check.
    calibrated: PathBuf,
    /// `calibrate` with the flat recording as the MCP phase: links with `checks_failed`.
    failed_links: PathBuf,
    /// The two shards 1/2 and 2/2 of the search.
    shards: [PathBuf; 2],
    /// `solver-gap` of the search and average.
    gap: PathBuf,
    tmpfs: Option<PathBuf>,
}

fn cohort_text(subjects: &[&str], edit: impl FnOnce(&mut toml::Table)) -> String {
    let mut v = crate::common::cohort_subset(&device(), subjects);
    edit(&mut v);
    toml::to_string(&v).unwrap()
}

fn set(v: &mut toml::Table, path: &str, val: toml::Value) {
    let mut t = v;
    let parts: Vec<&str> = path.split('.').collect();
    for p in &parts[..parts.len() - 1] {
        t = t.get_mut(*p).unwrap().as_table_mut().unwrap();
    }
    t.insert(parts[parts.len() - 1].to_string(), val);
}

/// Mount a 2 MB tmpfs (root only); None when that is not possible.
fn mount_tmpfs(dir: &Path) -> Option<PathBuf> {
    let m = dir.join("tmpfs");
    std::fs::create_dir_all(&m).ok()?;
    let ok = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=2m", "tmpfs", &s(&m)])
        .stderr(Stdio::null())
        .status()
        .map(|st| st.success())
        .unwrap_or(false);
    ok.then_some(m)
}

impl Fx {
    fn new() -> Fx {
        let dir = std::env::temp_dir().join(format!("exocal-bad-input-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let cohort = dir.join("cohort.toml");
        std::fs::write(&cohort, cohort_text(&["S1", "S4"], |_| {})).unwrap();
        let data = dir.join("data");
        exocal::twin::run(&cohort, &data, &Default::default()).unwrap();
        let build = dir.join("build");
        exocal::stages::ingest::run(&data, &build, Some(&device()), false, &Default::default()).unwrap();
        exocal::stages::sync::run(&build, None, &Default::default()).unwrap();
        let ptext = std::fs::read_to_string(Path::new(ROOT).join("pipelines/ci.toml")).unwrap();
        let ptext = ptext
            .replace("\nsamples = 50\n", "\nsamples = 2\n")
            .replace("subjects = [\"S1\", \"S4\", \"S6\"]", "subjects = [\"S1\", \"S4\"]")
            .replace("device = \"devices/maestro-twin.toml\"", &format!("device = {:?}", s(&device())));
        let pipeline = dir.join("pipeline.toml");
        std::fs::write(&pipeline, ptext).unwrap();
        let search = dir.join("search.json");
        exocal::study::stages::search(&build, &pipeline, &search, false).unwrap();
        let average = dir.join("average.json");
        exocal::study::stages::average(&search, &average).unwrap();
        let links = dir.join("links.json");
        let dev = exocal::device::Device::load(&device()).unwrap();
        exocal::formats::links::LinksFile::nominal(&dev, None).save(&links).unwrap();
        let (flat, mcp) = (data.join("S1/exo/flat.csv"), data.join("S1/exo/mcp_flexion.csv"));
        let calibrate = |m: &Path, out: &Path| {
            let args = exocal::calibrate::run::CalibrateArgs {
                device: &device(),
                phases: exocal::calibrate::run::Phases::Files { flat: &flat, mcp: m },
                weights: None,
                hand_length_cm: None,
                pipeline: None,
                out,
            };
            exocal::calibrate::run::run(&args).and_then(|r| r.failed_checks.map_or(Ok(()), Err))
        };
        let calibrated = dir.join("calibrated.json");
        calibrate(&mcp, &calibrated).unwrap();
        let failed_links = dir.join("failed-checks.json");
        // The flat hand as the MCP phase: no motion, a failed check (exit 1), links written.
        let e = calibrate(&flat, &failed_links).unwrap_err();
        assert_eq!(e.exit_code(), 1, "{e}");
        let shards = [dir.join("shard-1.json"), dir.join("shard-2.json")];
        for (k, sh) in shards.iter().enumerate() {
            let shard = exocal::study::shard::Shard { index: k + 1, count: 2 };
            exocal::study::stages::search_shard(&build, &pipeline, shard, sh, false).unwrap();
        }
        let gap = dir.join("gap.json");
        exocal::study::solver_gap::solver_gap(&build, &pipeline, &search, &average, &gap).unwrap();
        let tmpfs = mount_tmpfs(&dir);
        if let Some(m) = &tmpfs {
            // Leave about 100 kB free: every stage's output is larger.
            let _ = std::fs::write(m.join("filler"), vec![0u8; 2 * 1024 * 1024 - 100 * 1024]);
        }
        Fx {
            flat,
            mcp,
            c3d: data.join("S1/mocap/flat.c3d"),
            calibrated,
            failed_links,
            shards,
            gap,
            dir,
            cohort,
            data,
            build,
            pipeline,
            search,
            average,
            links,
            tmpfs,
        }
    }
}

impl Drop for Fx {
    fn drop(&mut self) {
        if let Some(m) = &self.tmpfs {
            let _ = Command::new("umount").arg(m).status();
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// What happens to stdout.
#[derive(Clone, Copy, PartialEq)]
enum Stdout {
    Capture,
    /// The reader goes away at once (`| head -0`).
    Closed,
}

/// One row of the table.
struct Case {
    stage: &'static str,
    name: String,
    args: Vec<String>,
    stdin: Option<Vec<u8>>,
    stdout: Stdout,
    /// Kill the process (SIGKILL): once it has used this much CPU time, or (`Kill::MidRun`)
    /// as soon as one of its temporaries exists in the case folder, so the kill lands
    /// mid-run however fast or loaded the machine.
    kill_after: Option<Kill>,
    /// Send SIGINT once this holds, stdin still open (a live stream stopped by Ctrl-C after
    /// it has written what the case checks).
    interrupt_when: Option<Box<dyn Fn() -> bool + Send + Sync>>,
    code: i32,
    stderr_has: Vec<String>,
    absent: Vec<PathBuf>,
    /// The folder that must hold no temporary afterwards.
    dir: PathBuf,
    /// Extra check on (stdout, stderr).
    check: Option<Box<dyn Fn(&str, &str) -> Result<(), String> + Send + Sync>>,
    skip: Option<String>,
}

/// When a killed case is killed.
#[derive(Clone, Copy)]
enum Kill {
    /// Once the process has used this much CPU time (user + system): a point inside its
    /// work that does not move with the machine's load, unlike a wall-clock delay.
    AfterCpu(Duration),
    MidRun,
}

/// CPU time (user + system) a running process has used, from `/proc/<pid>/stat` (fields 14
/// and 15, in the fixed 100 Hz ticks of the proc interface); `None` once it is gone.
fn cpu_time(pid: u32) -> Option<Duration> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may hold spaces; the fields after it are plain.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split(' ').collect();
    let ticks: u64 = fields.get(11)?.parse::<u64>().ok()? + fields.get(12)?.parse::<u64>().ok()?;
    Some(Duration::from_millis(ticks * 10))
}

/// The table under construction: each case gets its own folder.
struct Table_ {
    fx: Fx,
    cases: Vec<Case>,
}

impl Table_ {
    /// A fresh folder for the next case.
    fn dir(&self) -> PathBuf {
        let d = self.fx.dir.join("cases").join(self.cases.len().to_string());
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn add(&mut self, stage: &'static str, name: &str, args: Vec<String>, code: i32, stderr_has: &[&str]) -> &mut Case {
        let dir = self.fx.dir.join("cases").join(self.cases.len().to_string());
        std::fs::create_dir_all(&dir).unwrap();
        self.cases.push(Case {
            stage,
            name: name.to_string(),
            args,
            stdin: None,
            stdout: Stdout::Capture,
            kill_after: None,
            interrupt_when: None,
            code,
            stderr_has: stderr_has.iter().map(|x| x.to_string()).collect(),
            absent: vec![],
            dir,
            check: None,
            skip: None,
        });
        self.cases.last_mut().unwrap()
    }
}

impl Case {
    fn absent(&mut self, p: &Path) -> &mut Self {
        self.absent.push(p.to_path_buf());
        self
    }
    fn stdin(&mut self, b: Vec<u8>) -> &mut Self {
        self.stdin = Some(b);
        self
    }
    fn closed_stdout(&mut self) -> &mut Self {
        self.stdout = Stdout::Closed;
        self
    }
    fn check(&mut self, f: impl Fn(&str, &str) -> Result<(), String> + Send + Sync + 'static) -> &mut Self {
        self.check = Some(Box::new(f));
        self
    }
    fn in_dir(&mut self, d: &Path) -> &mut Self {
        self.dir = d.to_path_buf();
        self
    }
}

fn args(a: &[&str]) -> Vec<String> {
    a.iter().map(|x| x.to_string()).collect()
}

/// Write `text` to `dir/name` and return the path.
fn put(dir: &Path, name: &str, bytes: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).unwrap();
    }
    std::fs::write(&p, bytes).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap()
}

/// A pid that is not running (a child that has exited).
fn dead_pid() -> u32 {
    let mut c = Command::new("true").spawn().unwrap();
    let pid = c.id();
    c.wait().unwrap();
    pid
}

/// Temporaries left anywhere under `dir`.
fn leftovers(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else { return out };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let p = e.path();
        if name.starts_with('.') && (name.contains(".tmp") || name.contains(".bak") || name.contains(".old")) {
            out.push(p.clone());
        }
        if p.is_dir() && !name.starts_with('.') {
            out.extend(leftovers(&p));
        }
    }
    out
}

/// Poll every `poll` until `ready()` holds while the child runs. The child ending first
/// is the error `ended`; not ready within 60 s kills it and is the error "`hang` within
/// 60 s (hang)".
fn wait_until(
    child: &mut std::process::Child,
    poll: Duration,
    ready: impl Fn() -> bool,
    ended: &str,
    hang: &str,
) -> Result<(), String> {
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    while !ready() {
        if child.try_wait().map_err(|e| e.to_string())?.is_some() {
            return Err(ended.to_string());
        }
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            return Err(format!("{hang} within 60 s (hang)"));
        }
        std::thread::sleep(poll);
    }
    Ok(())
}

fn run_case(c: &Case) -> Result<(), String> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_exocal"));
    cmd.args(&c.args).current_dir(ROOT).stdin(if c.stdin.is_some() { Stdio::piped() } else { Stdio::null() });
    cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
    let mut child = cmd.spawn().map_err(|e| format!("spawn: {e}"))?;
    let mut out_pipe = child.stdout.take();
    if c.stdout == Stdout::Closed {
        drop(out_pipe.take());
    }
    let (hold_tx, hold_rx) = std::sync::mpsc::channel::<()>();
    let hold = c.interrupt_when.is_some();
    let feeder = c.stdin.clone().map(|bytes| {
        let mut w = child.stdin.take().unwrap();
        std::thread::spawn(move || {
            let _ = w.write_all(&bytes);
            let _ = w.flush();
            if hold {
                // Keep the stream open until the process has been interrupted.
                let _ = hold_rx.recv();
            }
        })
    });
    if let Some(ready) = &c.interrupt_when {
        wait_until(
            &mut child,
            Duration::from_millis(5),
            ready,
            "ended before it could be interrupted",
            "not ready to interrupt",
        )?;
        let _ = Command::new("kill").args(["-INT", &child.id().to_string()]).status();
    }
    let mut err_pipe = child.stderr.take().unwrap();
    let err_reader = std::thread::spawn(move || {
        let mut e = String::new();
        let _ = err_pipe.read_to_string(&mut e);
        e
    });
    let out_reader = out_pipe.map(|mut p| {
        std::thread::spawn(move || {
            let mut o = Vec::new();
            let _ = p.read_to_end(&mut o);
            o
        })
    });
    let code = match c.kill_after {
        Some(Kill::AfterCpu(d)) => {
            let pid = child.id();
            let ended = format!("ended within {d:?} of CPU time: the case cannot kill it mid-run");
            let ready = || cpu_time(pid).is_none_or(|t| t >= d);
            wait_until(&mut child, Duration::from_millis(5), ready, &ended, &format!("not {d:?} of CPU time"))?;
            if child.try_wait().map_err(|e| e.to_string())?.is_some() {
                return Err(format!("ended within {d:?} of CPU time: the case cannot kill it mid-run"));
            }
            let _ = child.kill();
            child.wait().map_err(|e| e.to_string())?;
            -9
        }
        Some(Kill::MidRun) => {
            let ready = || !leftovers(&c.dir).is_empty();
            let ended = "ended before any temporary appeared: the case cannot kill it mid-run";
            wait_until(&mut child, Duration::from_millis(1), ready, ended, "no temporary")?;
            let _ = child.kill();
            child.wait().map_err(|e| e.to_string())?;
            -9
        }
        None => {
            let deadline = std::time::Instant::now() + Duration::from_secs(60);
            loop {
                if let Some(st) = child.try_wait().map_err(|e| e.to_string())? {
                    break st.code().unwrap_or(-1);
                }
                if std::time::Instant::now() > deadline {
                    let _ = child.kill();
                    return Err("did not end within 60 s (hang)".into());
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    };
    drop(hold_tx);
    if let Some(f) = feeder {
        let _ = f.join();
    }
    let stderr = err_reader.join().unwrap_or_default();
    let stdout =
        out_reader.map(|r| String::from_utf8_lossy(&r.join().unwrap_or_default()).into_owned()).unwrap_or_default();
    if c.kill_after.is_none() && code != c.code {
        return Err(format!("exit status {code}, expected {}; stderr: {}", c.code, stderr.trim()));
    }
    if stderr.contains("panicked") {
        return Err(format!("panic: {stderr}"));
    }
    for w in &c.stderr_has {
        if !stderr.contains(w.as_str()) {
            return Err(format!("stderr lacks {w:?}: {}", stderr.trim()));
        }
    }
    for p in &c.absent {
        if p.exists() {
            return Err(format!("{} exists (half-written or not rolled back)", p.display()));
        }
    }
    let left = leftovers(&c.dir);
    if c.kill_after.is_none() && !left.is_empty() {
        return Err(format!("temporaries left behind: {left:?}"));
    }
    if let Some(f) = &c.check {
        f(&stdout, &stderr)?;
    }
    Ok(())
}

/// Every case, built over the fixture.
fn table() -> Table_ {
    let fx = Fx::new();
    let mut t = Table_ { fx, cases: vec![] };
    let dev = s(&device());
    let links = s(&t.fx.links);
    let flat = t.fx.flat.clone();
    let mcp = t.fx.mcp.clone();

    // ---- usage -------------------------------------------------------------------------
    t.add("usage", "no subcommand", args(&[]), 2, &["Usage"]);
    t.add(
        "usage",
        "--out a device is refused, not replaced by a file",
        args(&["links", "--device", &dev, "--nominal", "--out", "/dev/null"]),
        2,
        &["/dev/null", "not a regular file"],
    )
    .check(|_, _| {
        use std::os::unix::fs::FileTypeExt;
        match std::fs::metadata("/dev/null") {
            Ok(m) if m.file_type().is_char_device() => Ok(()),
            _ => Err("/dev/null is no longer a character device".into()),
        }
    });
    t.add("usage", "unknown subcommand", args(&["frobnicate"]), 2, &["frobnicate"]);
    t.add("usage", "track without --device", args(&["track", "--links", &links]), 2, &["--device"]);
    t.add("usage", "calibrate unknown flag", args(&["calibrate", "--bogus"]), 2, &["--bogus"]);
    let d = t.dir();
    t.add(
        "usage",
        "draw with joints and sensors",
        args(&["draw", "--device", &dev, "--joints-deg", "1,2", "--sensors-deg", "1,2,3,4", "--out", &s(&d.join("x"))]),
        2,
        &["cannot be used with"],
    );
    t.add(
        "usage",
        "links without --nominal",
        args(&["links", "--device", &dev, "--out", "/nonexistent/x.json"]),
        2,
        &["--nominal"],
    );
    let d = t.dir();
    t.add(
        "usage",
        "draw unknown digit",
        args(&["draw", "--device", &dev, "--digit", "pinky", "--joints-deg", "1,2", "--out", &s(&d.join("x"))]),
        2,
        &["pinky"],
    )
    .absent(&d.join("x.svg"));
    let d = t.dir();
    t.add(
        "usage",
        "draw wrong joint count",
        args(&["draw", "--device", &dev, "--joints-deg", "1,2,3,4,5", "--out", &s(&d.join("x"))]),
        2,
        &[],
    )
    .absent(&d.join("x.svg"));
    t.add(
        "usage",
        "track missing input file",
        args(&["track", "--device", &dev, "--links", &links, "--input", "/nonexistent/in.csv"]),
        2,
        &["/nonexistent/in.csv"],
    );
    t.add("usage", "inspect missing file", args(&["inspect", "/nonexistent/a.c3d"]), 2, &["/nonexistent/a.c3d"]);
    // view: what the page cannot show is refused before anything is written.
    let (cal, build) = (s(&t.fx.calibrated), s(&t.fx.build));
    let d = t.dir();
    let page = s(&d.join("v.html"));
    let view = |extra: &[&str]| {
        let mut a = args(&["view", "--device", &dev, "--links", &cal, "-o", &page]);
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    t.add("view", "view missing exo file", view(&["--exo", "/nonexistent/in.csv"]), 2, &["/nonexistent/in.csv"])
        .absent(&d.join("v.html"));
    t.add(
        "view",
        "view --compare even without the calibration trials",
        view(&["--exo", &s(&flat), "--compare", "even"]),
        2,
        &["--compare even: needs the subject's calibration trials"],
    )
    .absent(&d.join("v.html"));
    t.add(
        "view",
        "view --compare optimal without --weights",
        view(&["--build", &build, "--subject", "S1", "--trial", "index_mcp_r1", "--compare", "optimal"]),
        2,
        &["--compare optimal needs --weights"],
    )
    .absent(&d.join("v.html"));
    t.add(
        "view",
        "view of a trial the subject lacks",
        view(&["--build", &build, "--subject", "S1", "--trial", "nope"]),
        2,
        &["S1", "summary.json", "no trial 'nope'", "index_mcp_r1"],
    )
    .absent(&d.join("v.html"));
    t.add(
        "view",
        "view --display-hz 0",
        view(&["--exo", &s(&flat), "--display-hz", "0"]),
        2,
        &["display rate", "found 0"],
    )
    .absent(&d.join("v.html"));
    let d = t.dir();
    std::fs::create_dir_all(d.join("isdir.json")).unwrap();
    t.add(
        "usage",
        "links --out is a folder",
        args(&["links", "--device", &dev, "--nominal", "--out", &s(&d.join("isdir.json"))]),
        2,
        &["isdir.json", "is a folder"],
    );
    let d = t.dir();
    std::fs::create_dir_all(d.join("m.csv")).unwrap();
    t.add(
        "usage",
        "export --out is a folder",
        args(&["export", &s(&t.fx.c3d), "--out", &s(&d.join("m.csv"))]),
        2,
        &["is a folder"],
    );
    let d = t.dir();
    t.add(
        "usage",
        "links negative hand length",
        args(&["links", "--device", &dev, "--nominal", "--hand-length-cm=-5", "--out", &s(&d.join("l.json"))]),
        2,
        &["hand-length"],
    )
    .absent(&d.join("l.json"));
    let d = t.dir();
    t.add(
        "usage",
        "calibrate NaN hand length",
        args(&[
            "calibrate",
            "--device",
            &dev,
            "--flat",
            &s(&flat),
            "--mcp",
            &s(&mcp),
            "--hand-length-cm",
            "NaN",
            "--out",
            &s(&d.join("c.json")),
        ]),
        2,
        &["hand-length"],
    )
    .absent(&d.join("c.json"));

    // ---- device TOML (via links --nominal) -------------------------------------------
    let dtext = read(&device());
    // The lab device's [exo_channels] (docs/formats.md §6.1): each broken key named.
    let lab = Path::new(ROOT).join("pipelines/devices/maestro-lab.toml");
    let ltext = read(&lab);
    let device_cases: Vec<(&str, String, &[&str])> = vec![
        ("empty file", String::new(), &["invalid TOML"]),
        ("truncated", dtext[..dtext.len() / 2].to_string(), &["dev.toml"]),
        ("unknown key", dtext.replacen("b1_mm", "b1_typo_mm = 1.0\nb1_mm", 1), &["b1_typo_mm"]),
        ("negative b1", dtext.replacen("b1_mm = ", "b1_mm = -", 1), &["b1_mm"]),
        ("absurd b1", regex_replace_first(&dtext, "b1_mm = ", "b1_mm = 1e300 #"), &["b1_mm", "below"]),
        (
            "absurd reference hand",
            regex_replace_first(&dtext, "reference_hand_length_cm = ", "reference_hand_length_cm = 1e9 #"),
            &["reference_hand_length_cm"],
        ),
        ("binary garbage", "\u{0}\u{1}\u{2}garbage\u{ff}".to_string(), &["dev.toml"]),
        (
            "range reversed",
            regex_replace_first(&dtext, "rom_deg = [[", "rom_deg = [[500, 0], [0, 1], ["),
            &["dev.toml"],
        ),
        (
            "absurd base origin",
            dtext.replacen("origin_mm = [-93.0", "origin_mm = [1e9", 1),
            &["dev.toml", "base_frames.thumb.origin_mm[0]", "below"],
        ),
        (
            "non-finite base rotation",
            dtext.replacen("rotation_deg = [40.0", "rotation_deg = [nan", 1),
            &["dev.toml", "base_frames.thumb.rotation_deg[0]"],
        ),
        (
            "base origin of two values",
            dtext.replacen("origin_mm = [-38.0, 15.0, 0.0]", "origin_mm = [-38.0, 15.0]", 1),
            &["dev.toml", "origin_mm"],
        ),
        (
            "base frame of a digit the device lacks",
            dtext.replacen("[base_frames.thumb]", "[base_frames.pinky]", 1),
            &["dev.toml", "base_frames.pinky", "no digit"],
        ),
        (
            "unknown digit name",
            dtext.replacen("[digits.thumb]", "[digits.pinky]", 1),
            &["dev.toml", "digits.pinky", "unknown digit 'pinky'", "index, middle, thumb"],
        ),
        (
            "digit kind not its own",
            dtext.replacen("kind = \"thumb\"", "kind = \"finger\"", 1),
            &["dev.toml", "digits.thumb.kind", "\"thumb\""],
        ),
        (
            "unknown base frame key",
            dtext.replacen("rotation_deg = [40.0", "tilt_deg = 1.0\nrotation_deg = [40.0", 1),
            &["dev.toml", "tilt_deg"],
        ),
        (
            "channel of a sensor the device lacks",
            ltext.replacen("[exo_channels.index_beta2]", "[exo_channels.index_gamma2]", 1),
            &["dev.toml", "exo_channels.index_gamma2", "not a sensor of the device"],
        ),
        (
            "sign not ±1",
            ltext.replacen("sign = -1", "sign = 0", 1),
            &["dev.toml", "exo_channels.index_beta2.sign", "found 0"],
        ),
        (
            "degrees per count not positive",
            ltext.replacen("degrees_per_count = 0.087890625", "degrees_per_count = 0.0", 1),
            &["dev.toml", "exo_channels.degrees_per_count", "positive"],
        ),
        (
            "degrees per count not finite",
            ltext.replacen("degrees_per_count = 0.087890625", "degrees_per_count = inf", 1),
            &["dev.toml", "exo_channels.degrees_per_count", "inf"],
        ),
        (
            "duplicate label",
            ltext.replacen("label = \"POT_07\"", "label = \"POT_03\"", 1),
            &["dev.toml", "exo_channels.middle_delta1", "\"POT_03\"", "exo_channels.index_delta1"],
        ),
        (
            "unknown unit",
            ltext.replacen("unit = \"counts\"", "unit = \"volt\"", 1),
            &["dev.toml", "exo_channels.unit", "\"volt\""],
        ),
        (
            "sensor without its channel",
            ltext.replacen("[exo_channels.thumb_gamma2]\nlabel = \"POT_11\"\nzero_counts = 2950\nsign = -1\n", "", 1),
            &["dev.toml", "exo_channels.thumb_gamma2", "missing"],
        ),
        (
            "zero of the other unit",
            ltext.replacen("zero_counts = 5\n", "zero_deg = 18.0\n", 1),
            &["dev.toml", "exo_channels.index_alpha2", "zero_counts"],
        ),
    ];
    for (name, text, want) in device_cases {
        let d = t.dir();
        let p = put(&d, "dev.toml", text);
        t.add(
            "device",
            name,
            args(&["links", "--device", &s(&p), "--nominal", "--out", &s(&d.join("l.json"))]),
            2,
            want,
        )
        .absent(&d.join("l.json"));
    }
    t.add(
        "device",
        "missing file",
        args(&["links", "--device", "/nonexistent/dev.toml", "--nominal", "--out", "/nonexistent/l.json"]),
        2,
        &["/nonexistent/dev.toml"],
    );

    // ---- links JSON (via track) ------------------------------------------------------
    let ltext = read(&t.fx.links);
    let lv: serde_json::Value = serde_json::from_str(&ltext).unwrap();
    let mut other = lv.clone();
    other["device"] = "another-exo".into();
    let mut short = lv.clone();
    short["digits"]["index"]["links_mm"] = serde_json::json!([1.0, 2.0]);
    let mut negx2 = lv.clone();
    negx2["digits"]["index"]["links_mm"][2] = serde_json::json!(-40.0);
    let mut unknown = lv.clone();
    unknown["digits"]["pinky"] = lv["digits"]["index"].clone();
    let mut none = lv.clone();
    none["digits"] = serde_json::json!({});
    let links_cases: Vec<(&str, String, &[&str])> = vec![
        ("empty file", String::new(), &["invalid JSON"]),
        ("truncated", ltext[..ltext.len() / 2].to_string(), &["invalid JSON"]),
        ("made for another device", other.to_string(), &["another-exo", "device"]),
        ("wrong link count", short.to_string(), &["l.json"]),
        ("negative x2", negx2.to_string(), &["x2"]),
        ("digit the device lacks", unknown.to_string(), &["pinky"]),
        ("no digits", none.to_string(), &["no digits"]),
        ("NaN literal", ltext.replacen("[", "[NaN, ", 1), &["invalid JSON"]),
    ];
    // The calibration record of a digit, read once by the links file's reader: a bad
    // entry names the digit and the key.
    let cv: serde_json::Value = serde_json::from_str(&read(&t.fx.calibrated)).unwrap();
    let record = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = cv.clone();
        edit(&mut v["digits"]["index"]);
        v.to_string()
    };
    let record_cases: Vec<(&str, String, &[&str])> = vec![
        (
            "standard errors not numbers",
            record(&|d| d["identifiability"]["standard_errors_mm"] = "small".into()),
            &["l.json", "digit 'index'", "key identifiability", "invalid type"],
        ),
        (
            "checks_failed not a list",
            record(&|d| d["checks_failed"] = 3.into()),
            &["l.json", "digit 'index'", "key checks_failed"],
        ),
        (
            "record without its cost",
            record(&|d| {
                d.as_object_mut().unwrap().remove("cost");
            }),
            &["l.json", "digit 'index'", "key cost: missing"],
        ),
        (
            "adapt_baseline not a baseline",
            record(&|d| d["adapt_baseline"]["slope"] = serde_json::json!([1.0])),
            &["l.json", "digit 'index'", "key adapt_baseline"],
        ),
        ("source unknown", record(&|d| d["source"] = "guess".into()), &["l.json", "digit 'index'", "key source"]),
    ];
    // What calibrate recorded at the top of the file, read the same way.
    let top = |edit: &dyn Fn(&mut serde_json::Map<String, serde_json::Value>)| {
        let mut v = cv.clone();
        edit(v.as_object_mut().unwrap());
        v.to_string()
    };
    let provenance_cases: Vec<(&str, String, &[&str])> = vec![
        (
            "provenance without its weights file",
            top(&|m| {
                m.remove("weights_file");
            }),
            &["l.json", "key weights_file: missing"],
        ),
        (
            "hand length not a number",
            top(&|m| {
                m.insert("hand_length_cm".into(), "tall".into());
            }),
            &["l.json", "key hand_length_cm"],
        ),
        (
            "unknown normalisation",
            top(&|m| {
                m["calibration_settings"]["normalisation"] = "median".into();
            }),
            &["l.json", "key calibration_settings", "median"],
        ),
    ];
    for (name, text, want) in links_cases.into_iter().chain(record_cases).chain(provenance_cases) {
        let d = t.dir();
        let p = put(&d, "l.json", text);
        let out = d.join("out.csv");
        t.add(
            "track",
            &format!("links: {name}"),
            args(&["track", "--device", &dev, "--links", &s(&p), "--input", &s(&flat), "--output", &s(&out)]),
            2,
            want,
        )
        .absent(&out);
    }

    // ---- exo CSV in raw counts (the lab device's [exo_channels], via track) ------------
    let lab_dev = exocal::device::Device::load(&lab).unwrap();
    let lab_dir = t.fx.dir.join("lab");
    std::fs::create_dir_all(&lab_dir).unwrap();
    let lab_links = lab_dir.join("lab-links.json");
    exocal::formats::links::LinksFile::nominal(&lab_dev, None).save(&lab_links).unwrap();
    let lab_csv = {
        let twin = exocal::device::Device::load(&device()).unwrap();
        let rec = exocal::formats::recording::ExoRecording::read(&flat, &twin).unwrap();
        let digits: Vec<_> = rec.digits.iter().map(|(d, r)| (*d, d.kind(), r.as_slice())).collect();
        let p = lab_dir.join("flat-counts.csv");
        exocal::formats::recording::write_exo_csv(&p, &rec.time_s, rec.sync.as_deref(), &digits, &lab_dev).unwrap();
        read(&p).lines().take(40).map(|l| format!("{l}\n")).collect::<String>()
    };
    let lab_row = |i: usize, col: usize, v: &str| -> String {
        let mut l: Vec<String> = lab_csv.lines().map(str::to_string).collect();
        let mut cells: Vec<String> = l[i].split(',').map(str::to_string).collect();
        cells[col] = v.to_string();
        l[i] = cells.join(",");
        l.join("\n") + "\n"
    };
    let counts_cases: Vec<(&str, String, &[&str])> = vec![
        (
            "a channel label missing",
            lab_csv.replacen(",POT_04,", ",POT_4,", 1),
            &["lab.csv", "line 1", "'POT_04'", "exo_channels.index_delta2", "index delta2"],
        ),
        (
            "a count that is not a whole number",
            lab_row(5, 3, "1871.5"),
            &["lab.csv", "line 6", "column 4 'POT_02'", "exo_channels.index_beta2", "whole number of counts", "1871.5"],
        ),
        ("a count that is not a number", lab_row(7, 4, "12a"), &["lab.csv", "line 8", "column 5 'POT_03'", "12a"]),
    ];
    for (name, text, want) in counts_cases {
        let d = t.dir();
        let p = put(&d, "lab.csv", text);
        let out = d.join("out.csv");
        t.add(
            "exo csv",
            name,
            args(&["track", "--device", &s(&lab), "--links", &s(&lab_links), "--input", &s(&p), "--output", &s(&out)]),
            2,
            want,
        )
        .absent(&out);
    }
    let d = t.dir();
    let p = put(&d, "lab.csv", lab_csv.clone());
    t.add(
        "exo csv",
        "raw counts through the device's channels are tracked",
        args(&[
            "track",
            "--device",
            &s(&lab),
            "--links",
            &s(&lab_links),
            "--input",
            &s(&p),
            "--output",
            &s(&d.join("o.csv")),
        ]),
        0,
        &[],
    );

    // ---- exo CSV (file input to track: all or nothing) ---------------------------------
    let ftext = read(&flat);
    let lines: Vec<&str> = ftext.lines().collect();
    let header = lines[0];
    let ncol = header.split(',').count();
    let row = |i: usize, col: usize, v: &str| -> String {
        let mut l: Vec<String> = lines.iter().take(40).map(|x| x.to_string()).collect();
        let mut cells: Vec<String> = l[i].split(',').map(str::to_string).collect();
        cells[col] = v.to_string();
        l[i] = cells.join(",");
        l.join("\n") + "\n"
    };
    let first40 = lines.iter().take(40).cloned().collect::<Vec<_>>().join("\n") + "\n";
    let csv_cases: Vec<(&str, Vec<u8>, Vec<String>)> = vec![
        ("empty file", vec![], vec!["empty file".into()]),
        ("no time_s column", first40.replacen("time_s", "t", 1).into_bytes(), vec!["time_s".into()]),
        ("duplicated column", first40.replacen("sync", "time_s", 1).into_bytes(), vec!["duplicated".into()]),
        ("NaN cell", row(5, 2, "NaN").into_bytes(), vec!["line 6".into(), "column 3".into()]),
        ("empty cell", row(7, 3, "").into_bytes(), vec!["line 8".into()]),
        ("text cell", row(9, 4, "abc").into_bytes(), vec!["line 10".into(), "abc".into()]),
        ("time going back", row(10, 0, "0").into_bytes(), vec!["line 11".into(), "increase".into()]),
        (
            "extra cell",
            first40.replacen(&format!("{}\n", lines[3]), &format!("{},1\n", lines[3]), 1).into_bytes(),
            vec!["line 4".into(), format!("{ncol} columns")],
        ),
        (
            "missing cells",
            first40.replacen(&format!("{}\n", lines[3]), "0.1,0,1\n", 1).into_bytes(),
            vec!["line 4".into()],
        ),
        ("truncated mid-row", first40.as_bytes()[..first40.len() - 30].to_vec(), vec!["line 40".into()]),
        (
            "not UTF-8",
            {
                let mut b = first40.clone().into_bytes();
                let at = b.iter().position(|&c| c == b'\n').unwrap() + 3;
                b[at] = 0xff;
                b
            },
            vec!["line 2".into(), "UTF-8".into()],
        ),
        (
            "digit missing a sensor",
            first40.replacen("index_delta2", "index_other", 1).into_bytes(),
            vec!["index_delta2".into()],
        ),
        ("infinite value", row(12, 5, "inf").into_bytes(), vec!["finite".into()]),
    ];
    for (name, bytes, want) in csv_cases {
        let d = t.dir();
        let p = put(&d, "in.csv", bytes);
        let out = d.join("out.csv");
        let w: Vec<&str> = want.iter().map(String::as_str).collect();
        t.add(
            "exo csv",
            name,
            args(&["track", "--device", &dev, "--links", &links, "--input", &s(&p), "--output", &s(&out)]),
            2,
            &w,
        )
        .absent(&out);
    }
    let d = t.dir();
    let p = put(&d, "in.csv", format!("\u{feff}{}", first40.replace('\n', "\r\n")));
    t.add(
        "exo csv",
        "BOM and CRLF are accepted",
        args(&["track", "--device", &dev, "--links", &links, "--input", &s(&p), "--output", &s(&d.join("o.csv"))]),
        0,
        &[],
    );

    // ---- track: live input, device/links mismatch, closed stdout ----------------------
    let live = |bad: &str| -> Vec<u8> {
        let mut l: Vec<String> = lines.iter().take(12).map(|x| x.to_string()).collect();
        l.insert(6, bad.to_string());
        (l.join("\n") + "\n").into_bytes()
    };
    let nan_row = {
        let mut c: Vec<String> = lines[5].split(',').map(str::to_string).collect();
        c[0] = "0.0101".into();
        c[2] = "NaN".into();
        c.join(",")
    };
    let count_rows = |want: usize| {
        move |out: &str, _: &str| {
            let n = out.lines().count();
            if n == want {
                Ok(())
            } else {
                Err(format!("{n} output lines, expected {want}"))
            }
        }
    };
    for (name, bad) in [
        ("NaN cell", nan_row.clone()),
        ("empty cells", ",".repeat(ncol - 1)),
        ("wrong cell count", "0.5,1,2".to_string()),
        ("time going back", lines[2].to_string()),
        ("text", "hello".to_string()),
    ] {
        t.add(
            "track live",
            &format!("bad row skipped: {name}"),
            args(&["track", "--device", &dev, "--links", &links, "--input", "-"]),
            0,
            &["row skipped", "line 7", "1 bad input row"],
        )
        .stdin(live(&bad))
        .check(count_rows(12));
    }
    t.add(
        "track live",
        "--strict stops at a bad row",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-", "--strict"]),
        2,
        &["line 7"],
    )
    .stdin(live(&nan_row));
    // The stream ends in the middle of line 13 (its last 20 bytes and the end of line lost).
    let cut = {
        let mut b = lines.iter().take(13).cloned().collect::<Vec<_>>().join("\n").into_bytes();
        b.truncate(b.len() - 20);
        b
    };
    t.add(
        "track live",
        "stream cut mid-row: rows before it written, exit 2 naming the line",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-"]),
        2,
        &["-: line 13", "middle of a row", "11 row(s) before it were written"],
    )
    .stdin(cut.clone())
    .check(count_rows(12));
    let d = t.dir();
    let out = d.join("live.csv");
    let out2 = out.clone();
    t.add(
        "track live",
        "stream cut mid-row into --output FILE: FILE complete up to the cut",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-", "--output", &s(&out), "--strict"]),
        2,
        &["line 13", "middle of a row"],
    )
    .stdin(cut)
    .check(move |_, _| {
        let text = std::fs::read_to_string(&out2).map_err(|e| e.to_string())?;
        let cells: Vec<usize> = text.lines().map(|l| l.split(',').count()).collect();
        if cells.len() == 12 && text.ends_with('\n') && cells.iter().all(|&k| k == cells[0]) {
            Ok(())
        } else {
            Err(format!("{} lines (expected 12), cells per line {cells:?}", cells.len()))
        }
    });
    let last_unended = (lines.iter().take(12).cloned().collect::<Vec<_>>().join("\n")).into_bytes();
    t.add(
        "track live",
        "stream whose last row lacks its end of line: that row is cut",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-"]),
        2,
        &["line 12", "no end of line"],
    )
    .stdin(last_unended)
    .check(count_rows(11));
    let d = t.dir();
    let out = d.join("live.csv");
    t.add(
        "track live",
        "bad header: no output file",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-", "--output", &s(&out)]),
        2,
        &["time_s"],
    )
    .stdin(b"a,b,c\n1,2,3\n".to_vec())
    .absent(&out);
    let d = t.dir();
    let out = d.join("live.csv");
    let out2 = out.clone();
    t.add(
        "track live",
        "--output FILE gets every good row",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-", "--output", &s(&out)]),
        0,
        &["1 bad input row"],
    )
    .stdin(live(&nan_row))
    .check(move |_, _| {
        let n = std::fs::read_to_string(&out2).map_err(|e| e.to_string())?.lines().count();
        if n == 12 {
            Ok(())
        } else {
            Err(format!("{n} lines in the live output file, expected 12"))
        }
    });
    let d = t.dir();
    let out = d.join("live.csv");
    let out2 = out.clone();
    let c = t.add(
        "track live",
        "SIGINT leaves a complete, readable --output FILE",
        args(&["track", "--device", &dev, "--links", &links, "--input", "-", "--output", &s(&out)]),
        130,
        &[],
    );
    let out3 = out.clone();
    c.interrupt_when = Some(Box::new(move || std::fs::read_to_string(&out3).is_ok_and(|t| t.lines().count() >= 12)));
    c.stdin(live(&nan_row)).check(move |_, _| {
        let text = std::fs::read_to_string(&out2).map_err(|e| e.to_string())?;
        let n = text.lines().count();
        let cells: Vec<usize> = text.lines().map(|l| l.split(',').count()).collect();
        if n == 12 && text.ends_with('\n') && cells.iter().all(|&k| k == cells[0]) {
            Ok(())
        } else {
            Err(format!("{n} lines (expected 12), cells per line {cells:?}"))
        }
    });
    let d = t.dir();
    let mut lv2 = lv.clone();
    lv2["digits"].as_object_mut().unwrap().remove("middle");
    let p = put(&d, "l.json", lv2.to_string());
    t.add(
        "track",
        "recorded digit not in links: refused",
        args(&["track", "--device", &dev, "--links", &s(&p), "--input", &s(&flat), "--output", &s(&d.join("o.csv"))]),
        2,
        &[&format!("{}: the links file has no digit 'middle'", s(&p)), "--digits"],
    )
    .absent(&d.join("o.csv"));
    let no_middle = p.clone();
    let d = t.dir();
    let out = d.join("o.csv");
    let out2 = out.clone();
    t.add(
        "track",
        "recorded digit not in links, --digits leaves it out",
        args(&[
            "track",
            "--device",
            &dev,
            "--links",
            &s(&no_middle),
            "--input",
            &s(&flat),
            "--output",
            &s(&out),
            "--digits",
            "thumb,index",
        ]),
        0,
        &["middle", "not tracked"],
    )
    .check(move |_, _| {
        let text = std::fs::read_to_string(&out2).map_err(|e| e.to_string())?;
        let head = text.lines().next().unwrap_or_default();
        if head.contains("index_mcp_deg") && head.contains("thumb_ip_deg") && !head.contains("middle_") {
            Ok(())
        } else {
            Err(format!("output header {head:?}"))
        }
    });
    for (name, links_file, digits, want) in [
        ("--digits names a digit the links file lacks", s(&no_middle), "index,middle", s(&no_middle)),
        ("--digits names an unknown digit", links.clone(), "index,pinky", "pinky".to_string()),
    ] {
        let d = t.dir();
        t.add(
            "track",
            name,
            args(&[
                "track",
                "--device",
                &dev,
                "--links",
                &links_file,
                "--input",
                &s(&flat),
                "--output",
                &s(&d.join("o.csv")),
                "--digits",
                digits,
            ]),
            2,
            &[&want, "--digits"],
        )
        .absent(&d.join("o.csv"));
    }
    let d = t.dir();
    let p = put(
        &d,
        "in.csv",
        first40.lines().map(|l| l.split(',').take(6).collect::<Vec<_>>().join(",")).collect::<Vec<_>>().join("\n")
            + "\n",
    );
    t.add(
        "track",
        "links digit not recorded",
        args(&["track", "--device", &dev, "--links", &links, "--input", &s(&p), "--output", &s(&d.join("o.csv"))]),
        2,
        &["middle"],
    )
    .absent(&d.join("o.csv"));
    let d2 = t.dir();
    t.add(
        "track",
        "--digits names a digit the recording lacks",
        args(&[
            "track",
            "--device",
            &dev,
            "--links",
            &links,
            "--input",
            &s(&p),
            "--output",
            &s(&d2.join("o.csv")),
            "--digits",
            "middle",
        ]),
        2,
        &[&s(&p), "--digits middle", "no 'middle_*' columns"],
    )
    .absent(&d2.join("o.csv"));
    let d = t.dir();
    std::fs::create_dir_all(d.join("o.csv")).unwrap();
    t.add(
        "track",
        "--output is a folder",
        args(&["track", "--device", &dev, "--links", &links, "--input", &s(&flat), "--output", &s(&d.join("o.csv"))]),
        2,
        &["is a folder"],
    );
    t.add(
        "track",
        "stdout closed (| head)",
        args(&["track", "--device", &dev, "--links", &links, "--input", &s(&flat)]),
        0,
        &[],
    )
    .closed_stdout()
    .check(|_, e| if e.trim().is_empty() { Ok(()) } else { Err(format!("stderr not quiet: {e}")) });
    t.add("track live", "stdout closed", args(&["track", "--device", &dev, "--links", &links, "--input", "-"]), 0, &[])
        .stdin(ftext.clone().into_bytes())
        .closed_stdout()
        .check(|_, e| if e.trim().is_empty() { Ok(()) } else { Err(format!("stderr not quiet: {e}")) });
    t.add("inspect", "--json into a closed pipe", args(&["inspect", &s(&t.fx.c3d), "--json"]), 0, &[])
        .closed_stdout()
        .check(|_, e| if e.trim().is_empty() { Ok(()) } else { Err(format!("stderr not quiet: {e}")) });
    t.add("inspect", "text into a closed pipe", args(&["inspect", &s(&flat)]), 0, &[]).closed_stdout();

    // ---- calibrate ------------------------------------------------------------------
    let cal = |out: &Path, f: &Path, m: &Path, extra: &[&str]| -> Vec<String> {
        let mut a = args(&["calibrate", "--device", &dev, "--flat", &s(f), "--mcp", &s(m), "--out", &s(out)]);
        a.extend(extra.iter().map(|x| x.to_string()));
        a
    };
    let d = t.dir();
    let written = d.join("c.json");
    t.add(
        "calibrate",
        "MCP phase without motion: check fails naming the file and the phase, links written",
        cal(&written, &flat, &flat, &[]),
        1,
        &[&format!("{}: the MCP-flexion phase (--mcp) has no motion", s(&flat)), "check failed", &s(&written)],
    )
    .check(move |_, _| {
        let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&written).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
        match v["digits"]["index"]["checks_failed"].as_array() {
            Some(a) if !a.is_empty() => Ok(()),
            other => Err(format!("the links file's index.checks_failed is {other:?}")),
        }
    });
    let failed = s(&t.fx.failed_links);
    let d = t.dir();
    t.add(
        "track",
        "links whose checks failed are refused",
        args(&["track", "--device", &dev, "--links", &failed, "--input", &s(&mcp), "--output", &s(&d.join("o.csv"))]),
        2,
        &[&failed, "checks failed", "MCP-flexion phase", "--allow-failed-checks"],
    )
    .absent(&d.join("o.csv"));
    let d = t.dir();
    let out = d.join("o.csv");
    let out2 = out.clone();
    t.add(
        "track",
        "links whose checks failed, --allow-failed-checks: tracked with a warning",
        args(&[
            "track",
            "--device",
            &dev,
            "--links",
            &failed,
            "--input",
            &s(&mcp),
            "--output",
            &s(&out),
            "--allow-failed-checks",
        ]),
        0,
        &["warning", &failed, "checks failed"],
    )
    .check(move |_, _| {
        let n = std::fs::read_to_string(&out2).map_err(|e| e.to_string())?.lines().count();
        if n > 100 {
            Ok(())
        } else {
            Err(format!("{n} lines tracked"))
        }
    });
    let d = t.dir();
    let p0 = put(
        &d,
        "p0.toml",
        read(&t.fx.pipeline)
            .replace("x2_lambda = 1.0", "x2_lambda = 0.0")
            .replace("other_lambda = 1e-6", "other_lambda = 0.0"),
    );
    t.add(
        "calibrate",
        "free direction not pinned by the prior",
        cal(&d.join("c.json"), &flat, &mcp, &["--pipeline", &s(&p0)]),
        1,
        &["determined neither", "x1 + x2"],
    );
    let d = t.dir();
    t.add("calibrate", "flat phase that moves", cal(&d.join("c.json"), &mcp, &mcp, &[]), 2, &["not static"])
        .absent(&d.join("c.json"));
    let d = t.dir();
    let short = put(&d, "short.csv", lines.iter().take(10).cloned().collect::<Vec<_>>().join("\n") + "\n");
    t.add("calibrate", "phase too short", cal(&d.join("c.json"), &short, &mcp, &[]), 2, &["too short"])
        .absent(&d.join("c.json"));
    let d = t.dir();
    let ho = put(&d, "h.csv", format!("{header}\n"));
    t.add("calibrate", "header only", cal(&d.join("c.json"), &ho, &mcp, &[]), 2, &["no data rows"])
        .absent(&d.join("c.json"));
    // --build: a subject the BUILD folder does not have; a subject without the two phases
    // is the same message's other branch (summary.json names its trials).
    let d = t.dir();
    t.add(
        "calibrate",
        "--build subject not ingested",
        args(&[
            "calibrate",
            "--device",
            &s(&device()),
            "--build",
            &s(&t.fx.build),
            "--subject",
            "S99",
            "-o",
            &s(&d.join("c.json")),
        ]),
        2,
        &["S99"],
    )
    .absent(&d.join("c.json"));
    let d = t.dir();
    t.add(
        "calibrate",
        "--build with --flat",
        args(&[
            "calibrate",
            "--device",
            &s(&device()),
            "--build",
            &s(&t.fx.build),
            "--subject",
            "S1",
            "--flat",
            &s(&flat),
            "--mcp",
            &s(&mcp),
            "-o",
            &s(&d.join("c.json")),
        ]),
        2,
        &["cannot be used with"],
    )
    .absent(&d.join("c.json"));
    for (name, text, want) in [
        ("weights wrong length", r#"{"index": [1, 2]}"#, "expected 6 weights"),
        ("weights negative", r#"{"index": [1, 1, 1, -1, 1, 1]}"#, "w4"),
        ("weights not JSON", "{index: 1", "invalid JSON"),
        ("weights unknown digit", r#"{"pinky": [1, 1, 1, 1, 1, 1]}"#, "pinky"),
        ("weights not numbers", r#"{"index": ["a", 1, 1, 1, 1, 1]}"#, "must be a number"),
    ] {
        let d = t.dir();
        let w = put(&d, "w.json", text);
        t.add("calibrate", name, cal(&d.join("c.json"), &flat, &mcp, &["--weights", &s(&w)]), 2, &[want])
            .absent(&d.join("c.json"));
    }

    // ---- pipeline TOML (via sensitivity --pipeline and search) -------------------------
    let ptext = read(&t.fx.pipeline);
    let pipeline_cases: Vec<(&str, String, &str)> = vec![
        ("samples in the billions", ptext.replace("\nsamples = 2\n", "\nsamples = 4000000000\n"), "study.samples must be in 1..=100000"),
        ("samples zero", ptext.replace("\nsamples = 2\n", "\nsamples = 0\n"), "study.samples"),
        ("max_iter absurd", ptext.replace("max_iter = 200", "max_iter = 9000000000"), "solver.max_iter"),
        ("decimate_hz absurd", ptext.replace("decimate_hz = 100.0", "decimate_hz = 1e12"), "decimate_hz"),
        ("weight_range reversed", ptext.replace("weight_range = [0.0, 10.0]", "weight_range = [10.0, 0.0]"), "weight_range"),
        ("unknown key", ptext.replace("\nsamples = 2\n", "\nsamples = 2\nsampels = 3\n"), "sampels"),
        ("truncated", ptext[..ptext.len() / 3].to_string(), "pipeline.toml"),
        ("min_samples absurd", ptext.replace("min_samples = 50", "min_samples = 9000000000"), "checks.min_samples"),
        ("sensitivity samples absurd", format!("{ptext}\n[sensitivity]\ndigit = \"index\"\nperturbations_pct = [1.0]\nmcp_end_deg = 70.0\npip_end_deg = 80.0\nsamples = 1000000000000\n"), "sensitivity.samples"),
        ("sensitivity no perturbations", format!("{ptext}\n[sensitivity]\ndigit = \"index\"\nperturbations_pct = []\nmcp_end_deg = 70.0\npip_end_deg = 80.0\nsamples = 20\n"), "perturbations_pct"),
    ];
    for (name, text, want) in pipeline_cases {
        let d = t.dir();
        let p = put(&d, "pipeline.toml", text);
        let out = d.join("sens.json");
        t.add(
            "pipeline",
            name,
            args(&["sensitivity", "--device", &dev, "--pipeline", &s(&p), "--out", &s(&out)]),
            2,
            &[want, "pipeline.toml"],
        )
        .absent(&out);
    }
    let d = t.dir();
    let p = put(&d, "pipeline.toml", ptext.replace("subjects = [\"S1\", \"S4\"]", "subjects = [\"S1\", \"S9\"]"));
    t.add(
        "search",
        "pipeline selects an unknown subject",
        args(&["search", "--build", &s(&t.fx.build), "--pipeline", &s(&p), "--out", &s(&d.join("s.json"))]),
        2,
        &["S9"],
    )
    .absent(&d.join("s.json"));
    let d = t.dir();
    let p = put(&d, "pipeline.toml", ptext.replace("[study]", "[report]\ntrajectory_subject = \"S1\"\ntrajectory_repetition = 0\nlinkage_pose_deg = { index = [1.0, 2.0], thumb = [1.0, 2.0, 3.0] }\nthumb_plane_origin_mm = [0.0, 0.0, 0.0]\nthumb_plane_tilt_deg = 0.0\n\n[study]"));
    t.add(
        "pipeline",
        "report repetition 0",
        args(&["search", "--build", &s(&t.fx.build), "--pipeline", &s(&p), "--out", &s(&d.join("s.json"))]),
        2,
        &["trajectory_repetition"],
    )
    .absent(&d.join("s.json"));

    // ---- cohort TOML (simulate) ------------------------------------------------------
    let cohort_cases: Vec<(&str, &str, toml::Value, &str)> = vec![
        (
            "repetitions in the billions",
            "trajectories.repetitions",
            toml::Value::Integer(4_000_000_000),
            "trajectories.repetitions",
        ),
        (
            "mcp_cycles in the billions",
            "trajectories.mcp_cycles",
            toml::Value::Integer(4_000_000_000),
            "trajectories.mcp_cycles",
        ),
        ("exo rate absurd", "streams.exo_hz", toml::Value::Float(1e9), "streams.exo_hz"),
        ("analog rate absurd", "streams.analog_hz", toml::Value::Float(1.2e12), "streams.analog_hz"),
        ("flat trial a year long", "trajectories.flat_s", toml::Value::Float(3.2e7), "trajectories.flat_s"),
        (
            "max_redraws in the billions",
            "donning.max_redraws",
            toml::Value::Integer(4_000_000_000),
            "donning.max_redraws",
        ),
        ("gap rate absurd", "markers.gaps.rate_per_s", toml::Value::Float(1e9), "markers.gaps.rate_per_s"),
        ("gap length absurd", "markers.gaps.max_frames", toml::Value::Integer(4_000_000_000), "markers.gaps"),
        ("whole cohort too large", "trajectories.task_s", toml::Value::Float(590.0), "samples"),
        ("negative rate", "streams.mocap_hz", toml::Value::Float(-120.0), "streams.mocap_hz"),
        ("unknown key", "streams.exo_rate", toml::Value::Float(1.0), "exo_rate"),
        ("missing device", "device", toml::Value::String("/nonexistent/dev.toml".into()), "/nonexistent/dev.toml"),
        ("no subjects", "subjects", toml::Value::Array(vec![]), "subjects"),
    ];
    for (name, key, val, want) in cohort_cases {
        let d = t.dir();
        let p = put(&d, "cohort.toml", cohort_text(&["S1", "S2", "S3"], |v| set(v, key, val)));
        let out = d.join("data");
        t.add("cohort", name, args(&["simulate", "--cohort", &s(&p), "--out", &s(&out)]), 2, &[want]).absent(&out);
    }
    let d = t.dir();
    let ctext = read(&t.fx.cohort);
    let p = put(&d, "cohort.toml", &ctext[..ctext.len() / 2]);
    t.add(
        "cohort",
        "truncated",
        args(&["simulate", "--cohort", &s(&p), "--out", &s(&d.join("data"))]),
        2,
        &["cohort.toml"],
    )
    .absent(&d.join("data"));
    let d = t.dir();
    put(&d, "mine/notes.txt", "keep me");
    t.add(
        "simulate",
        "--out is a folder of other files",
        args(&["simulate", "--cohort", &s(&t.fx.cohort), "--out", &s(&d.join("mine"))]),
        2,
        &["not an earlier simulation"],
    )
    .check({
        let keep = d.join("mine/notes.txt");
        move |_, _| if keep.exists() { Ok(()) } else { Err("the user's file was removed".into()) }
    });
    let d = t.dir();
    let f = put(&d, "afile", "x");
    t.add(
        "simulate",
        "--out is a file",
        args(&["simulate", "--cohort", &s(&t.fx.cohort), "--out", &s(&f)]),
        2,
        &["is a file"],
    );

    // ---- subject.json (ingest) -------------------------------------------------------
    let sj_path = t.fx.data.join("S1/subject.json");
    let sj: serde_json::Value = serde_json::from_str(&read(&sj_path)).unwrap();
    let subject_cases: Vec<(&str, Box<dyn Fn(&mut serde_json::Value)>, &[&str])> = vec![
        (
            "negative hand length",
            Box::new(|v| v["hand_length_cm"] = (-18.0).into()),
            &["hand_length_cm", "subject.json"],
        ),
        (
            "hand length of a giant",
            Box::new(|v| v["hand_length_cm"] = 1000.0.into()),
            &["hand_length_cm", "subject.json"],
        ),
        ("hand width zero", Box::new(|v| v["hand_width_cm"] = 0.0.into()), &["hand_width_cm", "subject.json"]),
        // Omitted geometry is derived from the MCP-flexion trial; one that does not move
        // (here the flat trial's recording) cannot give it.
        (
            "no digit_planes, and an MCP-flexion trial that does not move",
            Box::new(|v| {
                v.as_object_mut().unwrap().remove("digit_planes");
                v["trials"][1]["mocap"] = v["trials"][0]["mocap"].clone();
            }),
            &["digit_planes omitted and not derivable", "second principal spread", "subject.json"],
        ),
        (
            "no skin_offset_mm, and an MCP-flexion trial that does not move",
            Box::new(|v| {
                v.as_object_mut().unwrap().remove("skin_offset_mm");
                v["trials"][1]["mocap"] = v["trials"][0]["mocap"].clone();
            }),
            &["skin_offset_mm omitted", "mcp_flexion", "subject.json"],
        ),
        (
            "hand length not set",
            Box::new(|v| v["hand_length_cm"] = serde_json::Value::Null),
            &["hand_length_cm: not set"],
        ),
        ("skin offset absurd", Box::new(|v| v["skin_offset_mm"] = 500.0.into()), &["skin_offset_mm", "subject.json"]),
        ("subject id differs from folder", Box::new(|v| v["subject"] = "S9".into()), &["folder", "subject.json"]),
        ("repetition zero", Box::new(|v| v["trials"][2]["repetition"] = 0.into()), &["repetition", "subject.json"]),
        (
            "trial name escapes the folder",
            Box::new(|v| v["trials"][0]["name"] = "../../escape".into()),
            &["file name", "subject.json"],
        ),
        ("no trials", Box::new(|v| v["trials"] = serde_json::json!([])), &["trials", "subject.json"]),
        (
            "hand marker missing",
            Box::new(|v| {
                v["hand_markers_mm"].as_object_mut().unwrap().remove("HAND_X");
            }),
            &["HAND_X", "subject.json"],
        ),
        ("exo file missing", Box::new(|v| v["trials"][0]["exo"] = "exo/none.csv".into()), &["not found"]),
    ];
    for (name, edit, want) in subject_cases {
        let d = t.dir();
        let ds = d.join("data");
        crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
        let mut v = sj.clone();
        edit(&mut v);
        put(&ds, "S1/subject.json", v.to_string());
        let out = d.join("build");
        t.add(
            "subject.json",
            name,
            args(&["ingest", "--dataset", &s(&ds), "--out", &s(&out), "--device", &dev]),
            2,
            want,
        )
        .absent(&out.join("S1"));
    }
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
    let st = read(&sj_path);
    put(&ds, "S1/subject.json", &st[..st.len() / 2]);
    t.add(
        "subject.json",
        "truncated",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        2,
        &["subject.json", "invalid JSON"],
    )
    .absent(&d.join("build/S1"));

    // ---- C3D and exo files inside a dataset (ingest) ---------------------------------
    let c3d_bytes = std::fs::read(&t.fx.c3d).unwrap();
    let c3d_cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("C3D truncated to half", c3d_bytes[..c3d_bytes.len() / 2].to_vec(), "flat.c3d"),
        ("C3D empty", vec![], "flat.c3d"),
        ("C3D header only", c3d_bytes[..512].to_vec(), "flat.c3d"),
        ("C3D garbage", (0..4096u32).map(|i| ((i * 2654435761u32) >> 24) as u8).collect(), "flat.c3d"),
    ];
    for (name, bytes, want) in c3d_cases {
        let d = t.dir();
        let ds = d.join("data");
        crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
        put(&ds, "S1/mocap/flat.c3d", bytes);
        t.add(
            "c3d",
            name,
            args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
            2,
            &[want],
        )
        .absent(&d.join("build/S1"));
    }
    // ---- XDF sessions (ingest) ---------------------------------------------------------
    let xdf_cohort = t.fx.dir.join("cohort-xdf.toml");
    std::fs::write(&xdf_cohort, cohort_text(&["S1"], |_| {})).unwrap();
    let xdf_data = t.fx.dir.join("data-xdf");
    exocal::twin::run(
        &xdf_cohort,
        &xdf_data,
        &exocal::twin::SimulateOptions { format: exocal::twin::DatasetFormat::Xdf, ..Default::default() },
    )
    .unwrap();
    let subject_json = read(&xdf_data.join("S1/subject.json"));
    let xdf_edits: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "stream name not in the XDF (lists the streams)",
            subject_json.replacen("\"exo_stream\": \"ExoSensors\"", "\"exo_stream\": \"EEG\"", 1),
            vec!["session.xdf", "session.exo_stream", "'EEG'", "'ExoSensors'", "'MocapMarkers'", "'TrialEvents'"],
        ),
        (
            "event not in the event stream (lists the events)",
            subject_json.replacen("\"start_event\": \"flat start\"", "\"start_event\": \"flat begins\"", 1),
            vec!["session.xdf", "trial 'flat'", "start_event 'flat begins'", "'flat start'", "'mcp_flexion end'"],
        ),
    ];
    for (name, text, want) in xdf_edits {
        assert_ne!(text, subject_json, "{name}: the edit applies");
        let d = t.dir();
        let ds = d.join("data");
        crate::common::copy_dir(&xdf_data.join("S1"), &ds.join("S1"));
        put(&ds, "S1/subject.json", text);
        t.add(
            "xdf",
            name,
            args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
            2,
            &want,
        )
        .absent(&d.join("build/S1"));
    }
    // Cut inside a chunk two thirds into the file: the message names that chunk's offset.
    let xdf_bytes = std::fs::read(xdf_data.join("S1/session.xdf")).unwrap();
    let cut = xdf_bytes.len() * 2 / 3;
    let mut chunk = 4;
    loop {
        let nb = xdf_bytes[chunk] as usize;
        let mut len = [0u8; 8];
        len[..nb].copy_from_slice(&xdf_bytes[chunk + 1..chunk + 1 + nb]);
        let next = chunk + 1 + nb + u64::from_le_bytes(len) as usize;
        if next > cut {
            break;
        }
        chunk = next;
    }
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&xdf_data.join("S1"), &ds.join("S1"));
    put(&ds, "S1/session.xdf", &xdf_bytes[..cut]);
    let at = format!("XDF chunk at byte {chunk} is truncated");
    t.add(
        "xdf",
        "truncated XDF chunk (its byte offset)",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        2,
        &["session.xdf", &at],
    )
    .absent(&d.join("build/S1"));
    // `dataset check` on a session subject lists every problem at once, each with its
    // file and field: an event the stream lacks, a marker label the stream lacks (in
    // every trial it can cut), an unmeasured hand.
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&xdf_data.join("S1"), &ds.join("S1"));
    let three: String = {
        let mut v: serde_json::Value = serde_json::from_str(&subject_json).unwrap();
        v["hand_width_cm"] = serde_json::Value::Null;
        v["marker_map"]["IDX_TIP"] = "INDEX_TIP".into();
        let trials = v["trials"].as_array_mut().unwrap();
        let t = trials.iter_mut().find(|t| t["name"] == "index_mcp_r1").unwrap();
        t["end_event"] = "index_mcp_r1 stop".into();
        serde_json::to_string_pretty(&v).unwrap()
    };
    assert_ne!(three, subject_json);
    put(&ds, "S1/subject.json", three);
    t.add("xdf", "dataset check of a session: every problem at once", args(&["dataset", "check", &s(&ds), "--device", &dev]), 2, &["problem(s): ingest would refuse this dataset"])
        .check(|stdout, _| {
            let want = [
                "session.xdf: trial 'index_mcp_r1': end_event 'index_mcp_r1 stop' not found in stream 'TrialEvents' after the start event",
                "stream 'MocapMarkers', trial 'flat': desc/channels (<marker>_X|Y|Z): required marker 'IDX_TIP' (label 'INDEX_TIP' via marker_map) not found",
                "subject.json: hand_width_cm: not set",
                "session session.xdf: exo stream 'ExoSensors'",
            ];
            match want.iter().find(|w| !stdout.contains(*w)) {
                Some(w) => Err(format!("stdout lacks {w:?}:\n{stdout}")),
                None => Ok(()),
            }
        });
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
    let mut c = C3d::read(&ds.join("S1/mocap/flat.c3d")).unwrap();
    c.labels =
        c.labels.iter().map(|l| if l.contains("IDX_TIP") { "SOMETHING".to_string() } else { l.clone() }).collect();
    c.write(&ds.join("S1/mocap/flat.c3d")).unwrap();
    t.add(
        "c3d",
        "required marker missing",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        2,
        &["IDX_TIP", "POINT:LABELS"],
    )
    .absent(&d.join("build/S1"));
    // ---- mocap text exports (ingest) ---------------------------------------------------
    // S1's flat trial as a QTM TSV and as a TRC file (written from its C3D), one line
    // broken; `subject.json` points the trial at it.
    let exports: [(&str, MocapFormat, Box<dyn Fn(&str) -> String>, &[&str]); 2] = [
        (
            "QTM TSV without MARKER_NAMES",
            MocapFormat::QtmTsv,
            Box::new(|text| {
                text.lines().filter(|l| !l.starts_with("MARKER_NAMES")).map(|l| format!("{l}\n")).collect()
            }),
            &["flat.tsv", "MARKER_NAMES"],
        ),
        (
            "TRC row with a missing column",
            MocapFormat::Trc,
            Box::new(|text| {
                // Line 10 is the fourth data row (five header lines, a blank line): drop its last cell.
                text.lines()
                    .enumerate()
                    .map(|(i, l)| if i == 9 { format!("{}\n", &l[..l.rfind('\t').unwrap()]) } else { format!("{l}\n") })
                    .collect()
            }),
            &["flat.trc", "line 10", "columns, expected"],
        ),
    ];
    for (name, format, edit, want) in exports {
        let d = t.dir();
        let ds = d.join("data");
        crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
        let c = C3d::read(&ds.join("S1/mocap/flat.c3d")).unwrap();
        let file = ds.join(format!("S1/mocap/flat.{}", format.extension()));
        MocapRecording::from_c3d(c).write(&file, format).unwrap();
        std::fs::write(&file, edit(&std::fs::read_to_string(&file).unwrap())).unwrap();
        let sj = ds.join("S1/subject.json");
        let text = std::fs::read_to_string(&sj).unwrap();
        std::fs::write(&sj, text.replace("\"mocap/flat.c3d\"", &format!("\"mocap/flat.{}\"", format.extension())))
            .unwrap();
        t.add(
            "mocap export",
            name,
            args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
            2,
            want,
        )
        .absent(&d.join("build/S1"));
    }
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
    put(&ds, "S1/exo/flat.csv", row(5, 2, "-150"));
    t.add(
        "exo csv",
        "sensor outside its mechanical range (ingest)",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        2,
        &["mechanical range", "line 6"],
    )
    .absent(&d.join("build/S1"));
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
    put(&ds, "S1/exo/mcp_flexion.csv", row(5, 2, "NaN"));
    t.add(
        "exo csv",
        "NaN in a dataset recording (ingest)",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        2,
        &["mcp_flexion.csv", "line 6"],
    )
    .absent(&d.join("build/S1"));

    // ---- BUILD artifacts (sync, search) ---------------------------------------------
    let build_case = |t: &mut Table_,
                      name: &str,
                      stage: &'static str,
                      edit: &dyn Fn(&Path),
                      cmd: &str,
                      want: &[&str]| {
        let d = t.dir();
        let b = d.join("build");
        crate::common::copy_dir(&t.fx.build, &b);
        edit(&b);
        let a = match cmd {
            "sync" => args(&["sync", "--build", &s(&b)]),
            _ => args(&["search", "--build", &s(&b), "--pipeline", &s(&t.fx.pipeline), "--out", &s(&d.join("s.json"))]),
        };
        t.add(stage, name, a, 2, want).absent(&d.join("s.json"));
    };
    type Edit = Box<dyn Fn(&Path)>;
    let json_edit = |rel: &'static str, f: fn(&mut serde_json::Value)| -> Edit {
        Box::new(move |b: &Path| {
            let p = b.join(rel);
            let mut v: serde_json::Value = serde_json::from_str(&read(&p)).unwrap();
            f(&mut v);
            std::fs::write(&p, v.to_string()).unwrap();
        })
    };
    let build_cases: Vec<(&str, &'static str, Edit, &str, Vec<&str>)> = vec![
        (
            "summary.json truncated",
            "build",
            Box::new(|b: &Path| {
                let p = b.join("S1/summary.json");
                let x = read(&p);
                std::fs::write(&p, &x[..x.len() / 2]).unwrap();
            }),
            "sync",
            vec!["summary.json", "invalid JSON"],
        ),
        (
            "summary.json hand length zero",
            "build",
            json_edit("S1/summary.json", |v| v["hand_length_cm"] = 0.0.into()),
            "search",
            vec!["summary.json", "hand_length_cm"],
        ),
        (
            "summary.json trial name escapes",
            "build",
            json_edit("S1/summary.json", |v| v["trials"][0]["name"] = "../../x".into()),
            "sync",
            vec!["summary.json", "file name"],
        ),
        (
            "summary.json another device",
            "build",
            json_edit("S1/summary.json", |v| v["device"] = "other".into()),
            "search",
            vec!["summary.json", "device"],
        ),
        (
            "summary.json negative segment",
            "build",
            json_edit("S1/summary.json", |v| v["segments_mm"]["index"][0] = (-3.0).into()),
            "search",
            vec!["segments_mm.index"],
        ),
        (
            "sync.json offset absurd",
            "build",
            json_edit("S1/sync.json", |v| v[3]["offset_s"] = 1e9.into()),
            "search",
            vec!["sync.json", "offset_s"],
        ),
        (
            "sync.json unknown trial",
            "build",
            json_edit("S1/sync.json", |v| v[3]["trial"] = "nope".into()),
            "search",
            vec!["sync.json", "nope"],
        ),
        (
            "sync.json unknown method",
            "build",
            json_edit("S1/sync.json", |v| v[3]["method"] = "gps".into()),
            "search",
            vec!["sync.json", "unknown variant `gps`", "lsl", "xcorr"],
        ),
        (
            "sync.json missing",
            "build",
            Box::new(|b: &Path| std::fs::remove_file(b.join("S1/sync.json")).unwrap()),
            "search",
            vec!["sync.json"],
        ),
        (
            "exo parquet truncated",
            "parquet",
            Box::new(|b: &Path| {
                let p = artifacts::exo_path(&b.join("S1"), "flat");
                let x = std::fs::read(&p).unwrap();
                std::fs::write(&p, &x[..x.len() / 2]).unwrap();
            }),
            "search",
            vec!["flat.parquet"],
        ),
        (
            "mocap parquet garbage",
            "parquet",
            Box::new(|b: &Path| {
                std::fs::write(artifacts::mocap_path(&b.join("S1"), "thumb_flex_r1"), b"PAR1 not really").unwrap()
            }),
            "search",
            vec!["thumb_flex_r1.parquet"],
        ),
        (
            "exo parquet missing a column",
            "parquet",
            Box::new(|b: &Path| {
                let p = artifacts::exo_path(&b.join("S1"), "mcp_flexion");
                let mut t = Table::read(&p).unwrap();
                t.columns.retain(|(n, _)| n != "time_s");
                t.write(&p, &[]).unwrap();
            }),
            "search",
            vec!["time_s"],
        ),
        (
            "exo parquet time not increasing",
            "parquet",
            Box::new(|b: &Path| {
                let p = artifacts::exo_path(&b.join("S1"), "mcp_flexion");
                let mut t = Table::read(&p).unwrap();
                if let exocal::artifacts::Col::F64(v) = &mut t.columns[0].1 {
                    v[10] = v[3];
                }
                t.write(&p, &[]).unwrap();
            }),
            "search",
            vec!["time_s", "increasing"],
        ),
    ];
    for (name, stage, edit, cmd, want) in build_cases {
        build_case(&mut t, name, stage, &*edit, cmd, &want);
    }
    let d = t.dir();
    let b = d.join("build");
    crate::common::copy_dir(&t.fx.build, &b);
    for trial in ["index_mcp_r1", "index_mcp_r2"] {
        let p = artifacts::mocap_path(&b.join("S4"), trial);
        let mut tb = Table::read(&p).unwrap();
        for (n, c) in tb.columns.iter_mut() {
            if let (true, exocal::artifacts::Col::F64(v)) = (n.starts_with("index_") && n.ends_with("_deg"), c) {
                for (k, x) in v.iter_mut().enumerate() {
                    *x = ((k * 7919) % 97) as f64 / 97.0;
                }
            }
        }
        tb.write(&p, &[]).unwrap();
    }
    t.add(
        "sync",
        "cross-correlation below the quality threshold: check fails",
        args(&["sync", "--build", &s(&b)]),
        1,
        &["quality below 0.9", "S4/index_mcp_r1"],
    );

    // ---- search.json (average) -------------------------------------------------------
    let sv: serde_json::Value = serde_json::from_str(&read(&t.fx.search)).unwrap();
    let search_cases: Vec<(&str, Box<dyn Fn(&mut serde_json::Value)>, &str)> = vec![
        (
            "weights negative",
            Box::new(|v| v["subjects"][0]["digits"]["index"]["best_weights"][0] = (-1.0).into()),
            "outside the weight range",
        ),
        (
            "weights of the wrong length",
            Box::new(|v| {
                v["subjects"][1]["digits"]["index"]["best_weights"].as_array_mut().unwrap().pop();
            }),
            "expected 6 weights",
        ),
        ("samples zero", Box::new(|v| v["samples"] = 0.into()), "samples"),
        (
            "scores per draw missing",
            Box::new(|v| {
                v["subjects"][0]["digits"]["thumb"]["scores_deg"].as_array_mut().unwrap().pop();
            }),
            "scores",
        ),
        (
            "subjects with different digits",
            Box::new(|v| {
                v["subjects"][1]["digits"].as_object_mut().unwrap().remove("thumb");
            }),
            "same digits",
        ),
        (
            "duplicated subject",
            Box::new(|v| v["subjects"][1]["subject"] = v["subjects"][0]["subject"].clone()),
            "duplicated",
        ),
        (
            "best draw out of range",
            Box::new(|v| v["subjects"][0]["digits"]["index"]["best_draw"] = 99.into()),
            "best_draw",
        ),
        (
            "one subject only",
            Box::new(|v| {
                v["subjects"].as_array_mut().unwrap().pop();
            }),
            "at least 2 subjects",
        ),
    ];
    for (name, edit, want) in search_cases {
        let d = t.dir();
        let mut v = sv.clone();
        edit(&mut v);
        let p = put(&d, "search.json", v.to_string());
        let out = d.join("average.json");
        t.add(
            "search.json",
            name,
            args(&["average", "--search", &s(&p), "--out", &s(&out)]),
            2,
            &[want, "search.json"],
        )
        .absent(&out);
    }
    let d = t.dir();
    let st = read(&t.fx.search);
    let p = put(&d, "search.json", &st[..st.len() / 2]);
    t.add(
        "search.json",
        "truncated",
        args(&["average", "--search", &s(&p), "--out", &s(&d.join("a.json"))]),
        2,
        &["search.json", "invalid JSON"],
    )
    .absent(&d.join("a.json"));

    // ---- average.json and validate's outputs ----------------------------------------
    let av: serde_json::Value = serde_json::from_str(&read(&t.fx.average)).unwrap();
    let build_dir = t.fx.build.clone();
    let (fsearch, faverage, fpipeline) = (t.fx.search.clone(), t.fx.average.clone(), t.fx.pipeline.clone());
    let validate = |d: &Path, search: &Path, average: &Path, pipeline: &Path| -> Vec<String> {
        args(&[
            "validate",
            "--build",
            &s(&build_dir),
            "--pipeline",
            &s(pipeline),
            "--search",
            &s(search),
            "--average",
            &s(average),
            "--out",
            &s(&d.join("v.json")),
            "--summary",
            &s(&d.join("rep/summary.json")),
        ])
    };
    let average_cases: Vec<(&str, Box<dyn Fn(&mut serde_json::Value)>, &str)> = vec![
        (
            "negative weights fail fast",
            Box::new(|v| v["weights"]["index"]["mean"][0] = (-3.0).into()),
            "outside the weight range",
        ),
        (
            "weights above the range",
            Box::new(|v| v["weights"]["thumb"]["mean"][1] = 11.0.into()),
            "outside the weight range",
        ),
        (
            "mean of the wrong length",
            Box::new(|v| {
                v["weights"]["thumb"]["mean"].as_array_mut().unwrap().push(1.0.into());
            }),
            "expected 8 weights",
        ),
        (
            "leave-one-out entry missing",
            Box::new(|v| {
                v["weights"]["index"]["loso"].as_object_mut().unwrap().remove("S4");
            }),
            "S4",
        ),
        (
            "loso for a stranger",
            Box::new(|v| {
                let x = v["weights"]["index"]["loso"]["S1"].clone();
                v["weights"]["index"]["loso"]["S9"] = x;
            }),
            "S9",
        ),
        (
            "digit missing",
            Box::new(|v| {
                v["weights"].as_object_mut().unwrap().remove("thumb");
            }),
            "digits",
        ),
        (
            "per-subject weights NaN-like",
            Box::new(|v| v["weights"]["index"]["per_subject"][0]["weights"][0] = 1e308.into()),
            "outside the weight range",
        ),
    ];
    for (name, edit, want) in average_cases {
        let d = t.dir();
        let mut v = av.clone();
        edit(&mut v);
        let p = put(&d, "average.json", v.to_string());
        let a = validate(&d, &fsearch, &p, &fpipeline);
        t.add("average.json", name, a, 2, &[want, "average.json"])
            .absent(&d.join("v.json"))
            .absent(&d.join("rep/summary.json"));
    }
    let d = t.dir();
    let p = put(&d, "pipeline.toml", ptext.replace("weight_range = [0.0, 10.0]", "weight_range = [0.0, 20.0]"));
    let a = validate(&d, &fsearch, &faverage, &p);
    t.add("validate", "pipeline weight range differs from the search's", a, 2, &["weight_range", "search.json"])
        .absent(&d.join("v.json"));
    let d = t.dir();
    std::fs::create_dir_all(d.join("rep/summary.json")).unwrap();
    let a = validate(&d, &fsearch, &faverage, &fpipeline);
    t.add("validate", "--summary is a folder: --out not written", a, 2, &["is a folder"]).absent(&d.join("v.json"));
    let d = t.dir();
    put(&d, "rep", "a file where the summary's folder should be");
    let a = validate(&d, &fsearch, &faverage, &fpipeline);
    t.add("validate", "--summary under a file: --out not written", a, 2, &["rep"]).absent(&d.join("v.json"));
    let d = t.dir();
    let mut a = validate(&d, &fsearch, &faverage, &fpipeline);
    let n = a.len();
    a[n - 1] = s(&d.join("v.json"));
    t.add("validate", "--summary equals --out", a, 2, &["overwrite"]).absent(&d.join("v.json"));

    // ---- the later stages ----
    // merge: shard files.
    let [sh1, sh2] = t.fx.shards.clone();
    let sh1_text = read(&sh1);
    let mut other_run: serde_json::Value = serde_json::from_str(&read(&sh2)).unwrap();
    other_run["seed"] = 7.into();
    let mut moved_units: serde_json::Value = serde_json::from_str(&read(&sh2)).unwrap();
    moved_units["units"].as_array_mut().unwrap().pop();
    let merge_cases: Vec<(&str, Vec<(&str, String)>, Vec<String>)> = vec![
        (
            "truncated shard",
            vec![("a.json", sh1_text[..sh1_text.len() / 2].to_string()), ("b.json", read(&sh2))],
            vec!["a.json".into(), "invalid JSON".into()],
        ),
        ("incomplete set", vec![("a.json", sh1_text.clone())], vec!["a.json".into(), "missing shard(s) 2/2".into()]),
        (
            "a shard given twice",
            vec![("a.json", sh1_text.clone()), ("b.json", sh1_text.clone())],
            vec!["b.json".into(), "given twice".into()],
        ),
        (
            "shards of different runs",
            vec![("a.json", sh1_text.clone()), ("b.json", other_run.to_string())],
            vec!["b.json".into(), "seed".into(), "cannot be merged".into()],
        ),
        (
            "a shard missing a unit of its plan",
            vec![("a.json", sh1_text.clone()), ("b.json", moved_units.to_string())],
            vec!["b.json".into(), "its plan".into()],
        ),
    ];
    for (name, files, want) in merge_cases {
        let d = t.dir();
        let mut a = vec!["merge".to_string()];
        for (f, text) in &files {
            a.push(s(&put(&d, f, text)));
        }
        a.extend(args(&["--out", &s(&d.join("search.json"))]));
        let w: Vec<&str> = want.iter().map(String::as_str).collect();
        t.add("merge", name, a, 2, &w).absent(&d.join("search.json"));
    }

    // cohorts, error-budget, adaptive-no-slippage: the pipeline and its cohort.
    let cohort_abs = format!("cohort = {:?}", s(&t.fx.cohort));
    let with_cohort = |text: &str| text.replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", &cohort_abs);
    assert!(with_cohort(&ptext).contains(&cohort_abs), "the fixture pipeline names its cohort");
    let ctext = read(&t.fx.cohort);
    let variant_cases: Vec<(&'static str, &str, String, Option<String>, Vec<&str>)> = vec![
        ("cohorts", "cohort file missing", ptext.clone(), None, vec!["pipeline.toml", "key 'cohort'", "not a file"]),
        (
            "cohorts",
            "cohorts.count zero",
            with_cohort(&ptext) + "\n[cohorts]\ncount = 0\n",
            None,
            vec!["cohorts.count"],
        ),
        (
            "cohorts",
            "cohorts.seeds of another length",
            with_cohort(&ptext) + "\n[cohorts]\ncount = 3\nseeds = [1, 2]\n",
            None,
            vec!["cohorts.seeds", "pipeline.toml"],
        ),
        (
            "cohorts",
            "cohort file truncated",
            ptext.replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", "cohort = \"cohort.toml\""),
            Some(ctext[..ctext.len() / 2].to_string()),
            vec!["cohort.toml"],
        ),
        ("cohorts", "pipeline truncated", ptext[..ptext.len() / 3].to_string(), None, vec!["pipeline.toml", "TOML"]),
        (
            "error-budget",
            "error_budget.samples zero",
            with_cohort(&ptext) + "\n[error_budget]\nsamples = 0\n",
            None,
            vec!["error_budget.samples", "pipeline.toml"],
        ),
        (
            "error-budget",
            "unknown key in [error_budget]",
            with_cohort(&ptext) + "\n[error_budget]\nsamples = 2\nsampels = 3\n",
            None,
            vec!["sampels", "pipeline.toml"],
        ),
        (
            "error-budget",
            "no cohort key",
            ptext.replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", ""),
            None,
            vec!["pipeline.toml", "key 'cohort'"],
        ),
        ("adaptive-no-slippage", "cohort file missing", ptext.clone(), None, vec!["pipeline.toml", "key 'cohort'"]),
        (
            "adaptive-no-slippage",
            "cohort with an unknown error source key",
            ptext.replace("cohort = \"../datasets/maestro-twin/cohort.toml\"", "cohort = \"cohort.toml\""),
            Some(ctext.replacen("[errors.slippage]", "[errors.slippage]\ngravity = 1.0", 1)),
            vec!["cohort.toml", "gravity"],
        ),
    ];
    for (stage, name, pipeline_text, cohort_text, want) in variant_cases {
        let d = t.dir();
        let p = put(&d, "pipeline.toml", pipeline_text);
        if let Some(c) = cohort_text {
            put(&d, "cohort.toml", c);
        }
        let (work, out) = (d.join("work"), d.join("out.json"));
        t.add(stage, name, args(&[stage, "--pipeline", &s(&p), "--work", &s(&work), "--out", &s(&out)]), 2, &want)
            .absent(&out)
            .absent(&work);
    }

    // solver-gap: the search and average of another run, truncated files.
    let (fbuild, fsearch2, faverage2) = (s(&t.fx.build), s(&t.fx.search), s(&t.fx.average));
    let mut other_seed = sv.clone();
    other_seed["seed"] = 7.into();
    let stext = read(&t.fx.search);
    let atext = read(&t.fx.average);
    let gap_cases: Vec<(&str, Option<String>, Option<String>, Option<String>, Vec<&str>)> = vec![
        ("search truncated", Some(stext[..stext.len() / 2].to_string()), None, None, vec!["s.json", "invalid JSON"]),
        ("average truncated", None, Some(atext[..atext.len() / 2].to_string()), None, vec!["a.json", "invalid JSON"]),
        ("search drawn with another seed", Some(other_seed.to_string()), None, None, vec!["s.json", "seed"]),
        (
            "pipeline weight range differs from the search's",
            None,
            None,
            Some(ptext.replace("weight_range = [0.0, 10.0]", "weight_range = [0.0, 20.0]")),
            vec!["search.json", "weight_range"],
        ),
    ];
    for (name, search_text, average_text, pipeline_text, want) in gap_cases {
        let d = t.dir();
        let sp = search_text.map(|x| s(&put(&d, "s.json", x))).unwrap_or_else(|| fsearch2.clone());
        let ap = average_text.map(|x| s(&put(&d, "a.json", x))).unwrap_or_else(|| faverage2.clone());
        let pp = pipeline_text.map(|x| s(&put(&d, "pipeline.toml", x))).unwrap_or_else(|| s(&t.fx.pipeline));
        let out = d.join("gap.json");
        t.add(
            "solver-gap",
            name,
            args(&[
                "solver-gap",
                "--build",
                &fbuild,
                "--pipeline",
                &pp,
                "--search",
                &sp,
                "--average",
                &ap,
                "--out",
                &s(&out),
            ]),
            2,
            &want,
        )
        .absent(&out);
    }

    // paper-exact-report: each input truncated in turn (the others good).
    let summary = Path::new(ROOT).join("reports/summary.json");
    let published = Path::new(ROOT).join("pipelines/paper-published.toml");
    let good = [summary.clone(), summary.clone(), t.fx.gap.clone(), published.clone()];
    for (k, (flag, name)) in [
        ("--summary", "summary.json"),
        ("--paper-exact", "summary.json"),
        ("--gap", "gap.json"),
        ("--published", "published.toml"),
    ]
    .into_iter()
    .enumerate()
    {
        let d = t.dir();
        let text = read(&good[k]);
        let bad = put(&d, name, &text[..text.len() / 3]);
        let mut files: Vec<String> = good.iter().map(|p| s(p)).collect();
        files[k] = s(&bad);
        let out = d.join("rep/paper_exact.md");
        t.add(
            "paper-exact-report",
            &format!("{flag} truncated"),
            args(&[
                "paper-exact-report",
                "--summary",
                &files[0],
                "--paper-exact",
                &files[1],
                "--gap",
                &files[2],
                "--published",
                &files[3],
                "--out",
                &s(&out),
            ]),
            2,
            &[&s(&bad)],
        )
        .absent(&out);
    }

    // twin-check: weights, the twin's truth.
    let d = t.dir();
    let w = put(&d, "w.json", "{\"index\": [1, 2");
    let out = d.join("tc.json");
    t.add(
        "twin-check",
        "weights not JSON",
        args(&[
            "twin-check",
            "--build",
            &fbuild,
            "--dataset",
            &s(&t.fx.data),
            "--pipeline",
            &s(&t.fx.pipeline),
            "--weights",
            &s(&w),
            "--out",
            &s(&out),
        ]),
        2,
        &["w.json", "invalid JSON"],
    )
    .absent(&out)
    .absent(&d.join("tc.md"));
    for (name, edit, want) in [
        ("truth missing", None, "truth/flat.json"),
        ("truth truncated", Some("{\"links_mm\": [1.0,"), "truth/flat.json"),
    ] {
        let d = t.dir();
        let ds = d.join("data");
        crate::common::copy_dir(&t.fx.data, &ds);
        let truth = ds.join("S1/truth/flat.json");
        match edit {
            None => std::fs::remove_file(&truth).unwrap(),
            Some(text) => std::fs::write(&truth, text).unwrap(),
        }
        let out = d.join("tc.json");
        t.add(
            "twin-check",
            name,
            args(&[
                "twin-check",
                "--build",
                &fbuild,
                "--dataset",
                &s(&ds),
                "--pipeline",
                &s(&t.fx.pipeline),
                "--out",
                &s(&out),
            ]),
            2,
            &[want],
        )
        .absent(&out)
        .absent(&d.join("tc.md"));
    }

    // track --adapt: links without or with a bad baseline, settings.
    let calibrated = s(&t.fx.calibrated);
    let cv: serde_json::Value = serde_json::from_str(&read(&t.fx.calibrated)).unwrap();
    let mut bad_baseline = cv.clone();
    bad_baseline["digits"]["index"]["adapt_baseline"] = "garbage".into();
    let trial = s(&t.fx.data.join("S1/exo/index_mcp_r1.csv"));
    let adapt_cases: Vec<(&str, Option<String>, Vec<&str>, Vec<&str>)> = vec![
        ("nominal links (no baseline)", None, vec!["--adapt"], vec!["adapt_baseline", "calibrate"]),
        ("baseline not a baseline", Some(bad_baseline.to_string()), vec!["--adapt"], vec!["l.json", "adapt_baseline"]),
        ("--adapt-trials NaN", Some(cv.to_string()), vec!["--adapt", "--adapt-trials", "NaN"], vec!["--adapt-trials"]),
        ("--adapt-trials without --adapt", Some(cv.to_string()), vec!["--adapt-trials", "2"], vec!["--adapt"]),
    ];
    for (name, links_text, extra, want) in adapt_cases {
        let d = t.dir();
        let l = links_text.map(|x| s(&put(&d, "l.json", x))).unwrap_or_else(|| links.clone());
        let out = d.join("o.csv");
        let mut a = args(&["track", "--device", &dev, "--links", &l, "--input", &trial, "--output", &s(&out)]);
        a.extend(extra.iter().map(|x| x.to_string()));
        t.add("track --adapt", name, a, 2, &want).absent(&out);
    }
    let d = t.dir();
    let p = put(
        &d,
        "pipeline.toml",
        ptext.replace("[study.calibration]", "[study.adapt]\nstep_sd_mm = -1.0\n\n[study.calibration]"),
    );
    let out = d.join("o.csv");
    t.add(
        "track --adapt",
        "--pipeline with a negative slippage step",
        args(&[
            "track",
            "--device",
            &dev,
            "--links",
            &calibrated,
            "--input",
            &trial,
            "--output",
            &s(&out),
            "--adapt",
            "--pipeline",
            &s(&p),
        ]),
        2,
        &["pipeline.toml", "step_sd_mm"],
    )
    .absent(&out);

    // extended and design-protocol: the [extended] table, the recordings, the weights.
    let ext_table = "\n[extended]\nphases = [\"chosen\"]\nsamples = 2\n";
    let pext = ptext.clone() + ext_table;
    let weights = Path::new(ROOT).join("reports/optimal_weights.json");
    let wtext = read(&weights);
    let extended_cases: Vec<(&str, String, Option<String>, Vec<&str>)> = vec![
        (
            "a paper-protocol dataset (no extended phases)",
            pext.clone(),
            None,
            vec!["pip_flexion.csv", "--protocol extended"],
        ),
        (
            "paper weights truncated",
            pext.clone(),
            Some(wtext[..wtext.len() / 2].to_string()),
            vec!["w.json", "invalid JSON"],
        ),
        (
            "unknown phase",
            pext.replace("phases = [\"chosen\"]", "phases = [\"pirouette\"]"),
            None,
            vec!["pipeline.toml", "extended.phases", "pirouette"],
        ),
        (
            "samples zero",
            ptext.clone() + &ext_table.replace("samples = 2", "samples = 0"),
            None,
            vec!["pipeline.toml", "extended.samples"],
        ),
        ("negative duration", pext.clone() + "duration_s = -8.0\n", None, vec!["pipeline.toml", "extended.duration_s"]),
    ];
    for (name, pipeline_text, weights_text, want) in extended_cases {
        let d = t.dir();
        let p = put(&d, "pipeline.toml", pipeline_text);
        let w = weights_text.map(|x| s(&put(&d, "w.json", x))).unwrap_or_else(|| s(&weights));
        let out = d.join("rep");
        t.add(
            "extended",
            name,
            args(&[
                "extended",
                "--build",
                &fbuild,
                "--dataset",
                &s(&t.fx.data),
                "--pipeline",
                &s(&p),
                "--paper-weights",
                &w,
                "--out",
                &s(&out),
            ]),
            2,
            &want,
        )
        .absent(&out);
    }
    let mcp_cut = {
        let m = read(&mcp);
        m[..m.len() / 2].to_string()
    };
    let design_cases: Vec<(&str, Option<&Path>, Option<String>, Option<String>, Vec<String>)> = vec![
        (
            "MCP phase without motion",
            Some(&flat),
            None,
            None,
            vec![s(&flat), "MCP-flexion phase (--mcp) has no motion".into(), "not determined".into()],
        ),
        ("flat phase that moves", None, None, None, vec![s(&mcp), "not static".into()]),
        ("MCP recording cut mid-row", None, Some(mcp_cut), None, vec!["m.csv".into(), "line".into()]),
        (
            "pipeline with an unknown phase",
            Some(&mcp),
            None,
            Some(pext.replace("phases = [\"chosen\"]", "phases = [\"pirouette\"]")),
            vec!["pipeline.toml".into(), "pirouette".into()],
        ),
    ];
    for (name, mcp_file, mcp_text, pipeline_text, want) in design_cases {
        let d = t.dir();
        // "flat phase that moves": the MCP recording as both phases.
        let f = if mcp_file.is_none() && mcp_text.is_none() { s(&mcp) } else { s(&flat) };
        let m = match (mcp_file, mcp_text) {
            (Some(p), _) => s(p),
            (None, Some(text)) => s(&put(&d, "m.csv", text)),
            (None, None) => s(&mcp),
        };
        let out = d.join("design.json");
        let mut a = args(&["design-protocol", "--device", &dev, "--flat", &f, "--mcp", &m, "--out", &s(&out)]);
        if let Some(text) = pipeline_text {
            a.extend(args(&["--pipeline", &s(&put(&d, "pipeline.toml", text))]));
        }
        let w: Vec<&str> = want.iter().map(String::as_str).collect();
        t.add("design-protocol", name, a, 2, &w).absent(&out);
    }

    // solver-sweep: the sweep file and its configurations' pipelines.
    let fpipe = s(&t.fx.pipeline);
    let conf = |name: &str, pipeline: &str| {
        format!("[[configuration]]\nname = {name:?}\ndescription = \"a case\"\npipeline = {pipeline:?}\n")
    };
    let head = "draws = 2\n\n[reference]\ngtol = 1e-12\nxtol = 1e-10\nftol = 1e-11\nmax_iter = 400\n\n";
    let sweep_cases: Vec<(&str, String, Option<String>, Vec<&str>)> = vec![
        ("bad TOML line", format!("{head}{}method = lm\n", conf("a", &fpipe)), None, vec!["sweep.toml", "line 13"]),
        (
            "configuration naming a pipeline that does not exist",
            format!("{head}{}", conf("a", "no-such-pipeline.toml")),
            None,
            vec!["sweep.toml", "configuration[0] (\"a\")", "no-such-pipeline.toml"],
        ),
        (
            "configuration with another seed",
            format!("{head}{}\n{}", conf("a", &fpipe), conf("b", "other.toml")),
            Some(ptext.replace("seed = 20260201", "seed = 7")),
            vec!["sweep.toml", "configuration[1] (\"b\")", "seed"],
        ),
        (
            "draws zero",
            format!("{}{}", head.replace("draws = 2", "draws = 0"), conf("a", &fpipe)),
            None,
            vec!["sweep.toml", "draws"],
        ),
        ("no configuration", head.to_string(), None, vec!["sweep.toml", "configuration"]),
    ];
    for (name, sweep_text, other, want) in sweep_cases {
        let d = t.dir();
        let sw = put(&d, "sweep.toml", sweep_text);
        if let Some(o) = other {
            put(&d, "other.toml", o);
        }
        let out = d.join("sweep.json");
        t.add(
            "solver-sweep",
            name,
            args(&["solver-sweep", "--build", &fbuild, "--sweep", &s(&sw), "--out", &s(&out)]),
            2,
            &want,
        )
        .absent(&out);
    }
    assert!(ptext.contains("seed = 20260201"), "the fixture pipeline's seed");

    // solver-sweep-report: its JSON.
    let report_cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "truncated JSON",
            "{\"sweep\": \"solver-sweep\", \"draws\": 500, \"configurations\": [{\"name\": \"ours\",".to_string(),
            vec!["sweep.json", "invalid JSON", "line 1"],
        ),
        ("not JSON", "draws = 500\n".to_string(), vec!["sweep.json", "invalid JSON"]),
    ];
    for (name, text, want) in report_cases {
        let d = t.dir();
        let sw = put(&d, "sweep.json", text);
        let out = d.join("rep");
        t.add(
            "solver-sweep-report",
            name,
            args(&["solver-sweep-report", "--sweep", &s(&sw), "--published", &s(&published), "--out", &s(&out)]),
            2,
            &want,
        )
        .absent(&out);
    }

    // ---- kills and stale temporaries -------------------------------------------------
    let pid = dead_pid();
    let d = t.dir();
    let stale = put(&d, &format!(".l.json.tmp{pid}-0"), "half");
    let live_tmp = put(&d, &format!(".other.json.tmp{}-0", std::process::id()), "in use");
    t.add(
        "kills",
        "stale temp file of a killed run is removed",
        args(&["links", "--device", &dev, "--nominal", "--out", &s(&d.join("l.json"))]),
        0,
        &[],
    )
    .absent(&stale)
    .in_dir(&d.join("none"))
    .check(move |_, _| if live_tmp.exists() { Ok(()) } else { Err("a live process's temporary was removed".into()) });
    let d = t.dir();
    let ds = d.join("data");
    crate::common::copy_dir(&t.fx.data.join("S1"), &ds.join("S1"));
    let stale_dir = d.join(format!("build/.S1.tmp{pid}-3"));
    put(&stale_dir, "exo/flat.parquet", "half");
    t.add(
        "kills",
        "stale subject folder of a killed ingest is removed",
        args(&["ingest", "--dataset", &s(&ds), "--out", &s(&d.join("build")), "--device", &dev]),
        0,
        &[],
    )
    .absent(&stale_dir);
    let d = t.dir();
    let stale_sim = d.join(format!(".data.tmp{pid}-0"));
    put(&stale_sim, "S1/subject.json", "{");
    let small =
        put(&d, "cohort.toml", cohort_text(&["S1"], |v| set(v, "trajectories.repetitions", toml::Value::Integer(1))));
    t.add(
        "kills",
        "stale dataset folder of a killed simulate is removed",
        args(&["simulate", "--cohort", &s(&small), "--out", &s(&d.join("data"))]),
        0,
        &[],
    )
    .absent(&stale_sim);
    let d = t.dir();
    let c = t.add(
        "kills",
        "simulate killed mid-run leaves no partial dataset",
        args(&["simulate", "--cohort", &s(&t.fx.cohort), "--out", &s(&d.join("data"))]),
        0,
        &[],
    );
    c.kill_after = Some(Kill::MidRun);
    c.absent(&d.join("data"));
    let d = t.dir();
    let b = d.join("build");
    crate::common::copy_dir(&t.fx.build, &b);
    let p = put(&d, "pipeline.toml", ptext.replace("\nsamples = 2\n", "\nsamples = 200\n"));
    let c = t.add(
        "kills",
        "search killed mid-run leaves no output",
        args(&["search", "--build", &s(&b), "--pipeline", &s(&p), "--out", &s(&d.join("s.json"))]),
        0,
        &[],
    );
    c.kill_after = Some(Kill::AfterCpu(Duration::from_millis(200)));
    c.absent(&d.join("s.json"));

    // ---- full disk (a 2 MB tmpfs) ----------------------------------------------------
    let tmpfs = t.fx.tmpfs.clone();
    let full = |name: &str| {
        tmpfs.as_ref().map(|m| m.join(name)).unwrap_or_else(|| PathBuf::from("/nonexistent-tmpfs").join(name))
    };
    let skip = tmpfs.is_none().then(|| "cannot mount a tmpfs (not root?): full-disk case skipped".to_string());
    let out = full("data");
    t.add(
        "full disk",
        "simulate on a full disk leaves nothing",
        args(&["simulate", "--cohort", &s(&t.fx.cohort), "--out", &s(&out)]),
        2,
        &["No space left"],
    )
    .absent(&out)
    .in_dir(&full(""))
    .skip = skip.clone();
    let out = full("build");
    t.add(
        "full disk",
        "ingest on a full disk leaves nothing",
        args(&["ingest", "--dataset", &s(&t.fx.data), "--out", &s(&out), "--device", &dev]),
        2,
        &["No space left"],
    )
    .absent(&out.join("S1"))
    .absent(&out.join("S4"))
    .in_dir(&full(""))
    .skip = skip.clone();
    let out = full("angles.csv");
    t.add(
        "full disk",
        "track on a full disk leaves nothing",
        args(&[
            "track",
            "--device",
            &dev,
            "--links",
            &links,
            "--input",
            &s(&t.fx.data.join("S1/exo/thumb_flex_r1.csv")),
            "--output",
            &s(&out),
        ]),
        2,
        &["No space left"],
    )
    .absent(&out)
    .in_dir(&full(""))
    .skip = skip;
    t
}

/// Poor man's regex: replace the first occurrence of `from` and the rest of its line.
fn regex_replace_first(text: &str, from: &str, to: &str) -> String {
    text.replacen(from, to, 1)
}

#[test]
fn every_stage_survives_bad_input() {
    let t = table();
    // The full-disk cases fill the tmpfs: run them one at a time, after the others.
    let (disk, rest): (Vec<&Case>, Vec<&Case>) = t.cases.iter().partition(|c| c.stage == "full disk");
    let results: std::sync::Mutex<Vec<(usize, String)>> = std::sync::Mutex::new(vec![]);
    let next = std::sync::atomic::AtomicUsize::new(0);
    std::thread::scope(|sc| {
        for _ in 0..3 {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(c) = rest.get(i) else { break };
                if let Err(e) = run_case(c) {
                    results.lock().unwrap().push((i, format!("[{}] {}: {e}", c.stage, c.name)));
                }
            });
        }
    });
    let mut failures: Vec<String> = results.into_inner().unwrap().into_iter().map(|x| x.1).collect();
    let mut skipped = 0;
    for c in disk {
        if let Some(why) = &c.skip {
            eprintln!("skipped [{}] {}: {why}", c.stage, c.name);
            skipped += 1;
            continue;
        }
        if let Err(e) = run_case(c) {
            failures.push(format!("[{}] {}: {e}", c.stage, c.name));
        }
    }
    let mut by_stage: std::collections::BTreeMap<&str, usize> = Default::default();
    for c in &t.cases {
        *by_stage.entry(c.stage).or_default() += 1;
    }
    eprintln!("bad-input cases by stage ({} in all, {skipped} skipped): {by_stage:?}", t.cases.len());
    assert!(t.cases.len() >= 100, "the table has {} cases", t.cases.len());
    assert!(failures.is_empty(), "{} of {} cases failed:\n{}", failures.len(), t.cases.len(), failures.join("\n"));
}
