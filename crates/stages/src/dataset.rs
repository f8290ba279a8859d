//! `exocal dataset check` and `exocal dataset init` (docs/formats.md §6.2, §7): a lab's
//! dataset folder checked against everything ingest needs, without writing anything, and
//! a `subject.json` draft for the subject folders that have none.
//!
//! `check` reads every file through the loaders ingest itself uses
//! ([`ingest::read_exo`], [`ingest::read_mocap`], [`ingest::marker_series`],
//! [`ingest::subject_file_problems`], [`ingest::resolve_geometry`]), so a format ingest
//! learns is checked the same day, and a dataset that passes is one ingest accepts. Unlike
//! ingest it does not stop at the first problem: it lists per subject what it found and
//! then every problem, each naming its file and field.
//!
//! `check` shows a session subject (docs/formats.md §6.2 "XDF sessions") as ingest reads
//! it: a line on its session's streams, each trial cut between its events, `lsl` among
//! the synchronisations available.
//!
//! `init` guesses what a `subject.json` holds from what the folder has: the trials from
//! the recordings' file names (`exo/<trial>.csv` beside `mocap/<trial>.<ext>`, every
//! motion-capture format exocal reads) or from an XDF session's start and end events
//! (`guess_session`, its streams from their headers), each trial's role, task and
//! repetition from the words of its name ([`guess_trial`]), and `marker_map` from the
//! motion capture's labels ([`guess_marker_map`]). Every guess is returned, to be shown to
//! the user for confirmation; the hand's length and width cannot be guessed and are left
//! empty (`null`), which `check` reports until they are measured.

use crate::artifacts::Role;
use crate::device::Device;
use crate::error::{Error, Result};
use crate::formats::mocap_recording::{MocapFormat, MocapRecording};
use crate::formats::recording::ExoRecording;
use crate::ingest::{self, SessionEntry, SubjectFile, TrialEntry};
use crate::mocap::{DIGIT_MARKERS, HAND_MARKERS};
use crate::protocol::Task;
use crate::session::Session;
use crate::settings::MocapSettings;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Our marker names, in the order ingest reads them.
fn our_markers() -> Vec<&'static str> {
    let mut v: Vec<&str> = HAND_MARKERS.to_vec();
    for (_, names) in &DIGIT_MARKERS {
        v.extend_from_slice(names);
    }
    v
}

/// What `check` found for one trial.
#[derive(Clone, Debug, Default)]
pub struct TrialCheck {
    pub name: String,
    pub role: Option<Role>,
    pub task: Option<Task>,
    /// Exo recording: duration \[s\] and rate \[Hz\] (None when it could not be read).
    pub exo: Option<(f64, f64)>,
    /// Motion capture: duration \[s\] and frame rate \[Hz\].
    pub mocap: Option<(f64, f64)>,
    /// Our markers found in the motion capture, and those missing.
    pub markers_found: usize,
    pub markers_missing: Vec<String>,
    /// Share of marker samples missing before gap filling, over the markers found \[%\].
    pub gap_pct: Option<f64>,
    /// Exo channels mapped per digit (sensors of the device found in the recording).
    pub exo_channels: Vec<(String, usize)>,
    /// Where the trial's samples lie: its two files, or its session events.
    pub source: String,
    /// Synchronisation available: `lsl` (a session's shared clock), `ttl` (sync line in
    /// both streams), `xcorr` (always).
    pub sync: Vec<&'static str>,
}

/// What `check` found for one subject.
#[derive(Clone, Debug, Default)]
pub struct SubjectCheck {
    pub id: String,
    /// Hand length and width \[cm\], when `subject.json` loads.
    pub hand_cm: Option<(f64, f64)>,
    /// The device file used.
    pub device: Option<PathBuf>,
    /// How the hand geometry is obtained: "given", or "derived from …".
    pub geometry: String,
    /// The session, when the subject has one: what its streams hold ([`Session::describe`]).
    pub session: Option<String>,
    pub trials: Vec<TrialCheck>,
}

/// The whole check: per subject what was found, then every problem.
#[derive(Debug, Default)]
pub struct DatasetCheck {
    pub subjects: Vec<SubjectCheck>,
    /// One line each, naming the file and the field.
    pub problems: Vec<String>,
}

/// Check `dataset` as ingest would read it, with `device` (else each `subject.json`'s)
/// and the `[mocap]` settings; writes nothing. `Err` only when the folder itself cannot
/// be listed or holds no subject.
pub fn check(dataset: &Path, device: Option<&Path>, mocap: &MocapSettings) -> Result<DatasetCheck> {
    let subjects = ingest::dataset_subjects(dataset)?;
    let mut out = DatasetCheck::default();
    for s in &subjects {
        let (sc, problems) = check_subject(dataset, s, device, mocap);
        out.subjects.push(sc);
        out.problems.extend(problems.into_iter().map(|e| e.to_string()));
    }
    Ok(out)
}

fn check_subject(
    dataset: &Path,
    id: &str,
    device_cli: Option<&Path>,
    mocap: &MocapSettings,
) -> (SubjectCheck, Vec<Error>) {
    let mut sc = SubjectCheck { id: id.to_string(), ..Default::default() };
    let mut problems = Vec::new();
    let sdir = dataset.join(id);
    let sj = sdir.join("subject.json");
    let sf: SubjectFile = match crate::files::load_json(&sj) {
        Ok(sf) => sf,
        Err(e) => {
            problems.push(e);
            return (sc, problems);
        }
    };
    sc.hand_cm = Some((sf.hand_length_cm, sf.hand_width_cm));
    problems.extend(ingest::subject_file_problems(&sf, &sj, id));
    let device = match ingest::resolve_device(device_cli, &sf, &sdir, dataset, &sj) {
        Ok(p) => {
            sc.device = Some(p.clone());
            Device::load(&p).map_err(|e| problems.push(e)).ok()
        }
        Err(e) => {
            problems.push(e);
            None
        }
    };
    let session = match &sf.session {
        Some(e) => match Session::open(&sdir, e) {
            Ok(s) => {
                sc.session = Some(s.describe());
                Some(s)
            }
            Err(e) => {
                sc.session = Some(format!("{}: not readable", session_path(&sdir, &sf)));
                problems.push(e);
                None
            }
        },
        None => None,
    };
    for t in &sf.trials {
        sc.trials.push(check_trial(&sf, t, &sdir, device.as_ref(), session.as_ref(), &mut problems));
    }
    for (role, what) in [(Role::Flat, "flat"), (Role::Mcp, "mcp")] {
        if !sf.trials.iter().any(|t| t.role == role) {
            problems.push(Error::bad_input(
                &sj,
                format!(
                    "trials: no trial with role \"{what}\" (the calibration needs the flat hand and the MCP flexion)"
                ),
            ));
        }
    }
    // A session that cannot be read is reported already; its trials cannot be checked.
    if sf.session.is_some() && session.is_none() {
        sc.geometry = "not available".into();
        return (sc, problems);
    }
    sc.geometry = match ingest::resolve_geometry(&sf, &sdir, session.as_ref(), mocap) {
        Ok(g) => match g.derived {
            None => "given".into(),
            Some(d) => format!("{} derived from '{}' and '{}'", d.derived.join(", "), d.flat_trial, d.mcp_trial),
        },
        Err(e) => {
            // A trial that cannot be read is reported with its trial already.
            if !sc.trials.iter().any(|t| t.mocap.is_none() || !t.markers_missing.is_empty()) {
                problems.push(e);
            }
            "not available".into()
        }
    };
    (sc, problems)
}

/// The path of the session file `subject.json` names, for the line on a session that
/// cannot be read.
fn session_path(sdir: &Path, sf: &SubjectFile) -> String {
    sf.session.as_ref().map(|e| sdir.join(&e.xdf).display().to_string()).unwrap_or_default()
}

/// A trial's motion capture as ingest reads it, with the name its messages use and where
/// the recording keeps its labels.
type MocapRead = (MocapRecording, PathBuf, &'static str);

fn check_trial(
    sf: &SubjectFile,
    t: &TrialEntry,
    sdir: &Path,
    device: Option<&Device>,
    session: Option<&Session>,
    problems: &mut Vec<Error>,
) -> TrialCheck {
    let mut tc = TrialCheck { name: t.name.clone(), role: Some(t.role), task: t.task, ..Default::default() };
    // The trial's exo recording (None without a device) and mocap, as ingest reads them,
    // and the name and label place messages use for the mocap.
    let (exo, mocap): (Option<Result<ExoRecording>>, Result<MocapRead>) = match session {
        Some(s) => {
            tc.source = match (&t.start_event, &t.end_event) {
                (Some(a), Some(b)) => format!("events '{a}' … '{b}'"),
                _ => "events ?".into(),
            };
            let time_label = device.map_or("time_s", Device::time_label);
            match ingest::cut_trial(s, t, time_label) {
                Ok(cut) => {
                    tc.sync.push("lsl");
                    let exo = device.map(|d| ingest::session_exo(s, t, &cut.exo_columns, d));
                    let mocap = ingest::session_mocap(s, t, cut.mocap)
                        .map(|r| (r, s.mocap_name(&t.name), ingest::SESSION_LABELS));
                    (exo, mocap)
                }
                Err(e) => {
                    problems.push(e);
                    tc.sync.push("xcorr");
                    return tc;
                }
            }
        }
        None => {
            let file = |f: &Option<PathBuf>| f.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "?".into());
            tc.source = format!("{} + {}", file(&t.exo), file(&t.mocap));
            let exo = device.map(|d| ingest::read_exo(t, sdir, d));
            let path = sdir.join(t.mocap.as_deref().unwrap_or(Path::new("")));
            let mocap = ingest::read_mocap(t, sdir).map(|r| {
                let key = ingest::labels_place(r.format);
                (r, path, key)
            });
            (exo, mocap)
        }
    };
    let mut exo_sync = false;
    match exo {
        Some(Ok(rec)) => {
            let n = rec.time_s.len();
            let dur = if n > 1 { rec.time_s[n - 1] - rec.time_s[0] } else { 0.0 };
            tc.exo = Some((dur, if dur > 0.0 { (n - 1) as f64 / dur } else { 0.0 }));
            for d in rec.digits.keys() {
                let sensors = device.and_then(|dev| dev.digit(*d).ok()).map(|m| m.sensors.len()).unwrap_or(0);
                tc.exo_channels.push((d.to_string(), sensors));
            }
            exo_sync = rec.sync.is_some();
            if let Some(task) = t.task {
                if !rec.digits.contains_key(&task.digit()) {
                    problems.push(Error::bad_input(
                        &rec.path,
                        format!("trial '{}' ({task:?}): no {} channels", t.name, task.digit()),
                    ));
                }
            }
        }
        Some(Err(e)) => problems.push(e),
        None => {}
    }
    match mocap {
        Ok((rec, path, labels_key)) => {
            tc.mocap = Some((rec.frames as f64 / rec.rate_hz, rec.rate_hz));
            let (mut missing, mut samples) = (0usize, 0usize);
            for ours in our_markers() {
                match ingest::marker_series_in(&sf.marker_map, &rec, &path, labels_key, ours) {
                    Ok((_, st)) => {
                        tc.markers_found += 1;
                        missing += st.missing_frames;
                        samples += rec.frames;
                    }
                    Err(e) => {
                        tc.markers_missing.push(ours.to_string());
                        problems.push(e);
                    }
                }
            }
            tc.gap_pct = (samples > 0).then(|| 100.0 * missing as f64 / samples as f64);
            let label = sf.sync_channel.as_deref().unwrap_or(ingest::DEFAULT_SYNC_CHANNEL);
            let mocap_sync = rec.analog_labels.iter().any(|l| l.trim().eq_ignore_ascii_case(label));
            if exo_sync && mocap_sync {
                tc.sync.push("ttl");
            }
        }
        Err(e) => problems.push(e),
    }
    tc.sync.push("xcorr");
    tc
}

/// The check as text: a table per subject, then the problems (or that there are none).
pub fn render(c: &DatasetCheck) -> String {
    let mut o = String::new();
    let num = |v: Option<(f64, f64)>| match v {
        Some((d, r)) => (format!("{d:.1}"), format!("{r:.0}")),
        None => ("-".into(), "-".into()),
    };
    for s in &c.subjects {
        let cm = |v: f64| if v.is_nan() { "?".to_string() } else { format!("{v}") };
        let hand = s.hand_cm.map(|(l, w)| format!("hand {} × {} cm", cm(l), cm(w))).unwrap_or_else(|| "hand ?".into());
        let dev = s.device.as_ref().map(|d| d.display().to_string()).unwrap_or_else(|| "?".into());
        let _ = writeln!(o, "subject {}: {hand}, device {dev}, geometry {}", s.id, s.geometry);
        if let Some(session) = &s.session {
            let _ = writeln!(o, "  session {session}");
        }
        let _ = writeln!(
            o,
            "  {:<18} {:<6} {:<14} {:>6} {:>6} {:>8} {:>8} {:>8} {:>6}  {:<22} sync",
            "trial", "role", "task", "exo s", "exo Hz", "mocap s", "mocap Hz", "markers", "gap %", "exo channels"
        );
        for t in &s.trials {
            let (es, er) = num(t.exo);
            let (ms, mr) = num(t.mocap);
            let role = t.role.map(role_name).unwrap_or_default();
            let task = t.task.map(task_name).unwrap_or("-");
            let markers = format!("{}/{}", t.markers_found, t.markers_found + t.markers_missing.len());
            let gap = t.gap_pct.map(|g| format!("{g:.1}")).unwrap_or_else(|| "-".into());
            let ch: Vec<String> = t.exo_channels.iter().map(|(d, n)| format!("{d} {n}")).collect();
            let _ = writeln!(
                o,
                "  {:<18} {:<6} {:<14} {:>6} {:>6} {:>8} {:>8} {:>8} {:>6}  {:<22} {}",
                t.name,
                role,
                task,
                es,
                er,
                ms,
                mr,
                markers,
                gap,
                ch.join(", "),
                t.sync.join(", ")
            );
            let _ = writeln!(o, "    from {}", t.source);
            if !t.markers_missing.is_empty() {
                let _ = writeln!(o, "    missing markers: {}", t.markers_missing.join(", "));
            }
        }
    }
    if c.problems.is_empty() {
        let _ = writeln!(o, "no problems: ingest accepts this dataset");
    } else {
        let _ = writeln!(o, "{} problem(s):", c.problems.len());
        for p in &c.problems {
            let _ = writeln!(o, "  {p}");
        }
    }
    o
}

/// The role's name as `subject.json` writes it.
pub fn role_name(r: Role) -> &'static str {
    match r {
        Role::Flat => "flat",
        Role::Mcp => "mcp",
        Role::Task => "task",
        Role::Pinch => "pinch",
    }
}

/// The task's name as `subject.json` writes it.
pub fn task_name(t: Task) -> &'static str {
    match t {
        Task::ThumbFlexion => "thumb_flexion",
        Task::IndexMcp => "index_mcp",
        Task::IndexMcpPip => "index_mcp_pip",
    }
}

/// A trial's role and task guessed from its file name, with the words that decided it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialGuess {
    pub name: String,
    pub role: Role,
    pub task: Option<Task>,
    pub repetition: usize,
    /// Why: what in the name decided the role and task, or that nothing did.
    pub because: &'static str,
}

/// Split a file stem into lower-case words (at `_`, `-`, `.`, spaces and letter/digit
/// boundaries): `Index_MCP-PIP_r3` → `index mcp pip r 3`.
fn words(stem: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let mut cur = String::new();
    let mut prev_digit = None;
    for ch in stem.chars() {
        if !ch.is_alphanumeric() {
            if !cur.is_empty() {
                out.push(std::mem::take(&mut cur));
            }
            prev_digit = None;
            continue;
        }
        let d = ch.is_ascii_digit();
        if prev_digit.is_some_and(|p| p != d) && !cur.is_empty() {
            out.push(std::mem::take(&mut cur));
        }
        cur.extend(ch.to_lowercase());
        prev_digit = Some(d);
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}

/// Guess a trial from its file stem: the repetition from a trailing number (`_r3`, `-03`,
/// `3`); role `flat` from flat/static/rest, `pinch` from pinch, `mcp` from an MCP flexion
/// without a digit task (calib, calibration, mcp_flexion, mcp); the tasks from thumb
/// (thumb_flexion), pip with mcp or index (index_mcp_pip), index or mcp (index_mcp).
/// Anything else is a task of unknown kind, which the user must set.
pub fn guess_trial(stem: &str) -> TrialGuess {
    let mut w = words(stem);
    let mut repetition = 1;
    if let Some(n) = w.last().and_then(|l| l.parse::<usize>().ok()) {
        repetition = n.max(1);
        w.pop();
        if w.last().is_some_and(|s| s == "r" || s == "rep" || s == "trial") {
            w.pop();
        }
    }
    let has = |k: &str| w.iter().any(|x| x == k);
    let (role, task, because) = if has("flat") || has("static") || has("rest") {
        (Role::Flat, None, "flat/static/rest in the name")
    } else if has("pinch") {
        (Role::Pinch, None, "pinch in the name")
    } else if has("calib") || has("calibration") || (has("mcp") && has("flexion") && !has("index")) || w == ["mcp"] {
        (Role::Mcp, None, "an MCP flexion without a digit in the name")
    } else if has("thumb") || has("thb") {
        (Role::Task, Some(Task::ThumbFlexion), "thumb in the name")
    } else if has("pip") && (has("mcp") || has("index") || has("idx")) {
        (Role::Task, Some(Task::IndexMcpPip), "index/mcp and pip in the name")
    } else if has("index") || has("idx") || has("mcp") {
        (Role::Task, Some(Task::IndexMcp), "index/mcp in the name")
    } else {
        (Role::Task, None, "no known word in the name: set role and task")
    };
    TrialGuess { name: stem.to_string(), role, task, repetition, because }
}

/// A label reduced to what names a marker: the part after a `Subject:` prefix, lower
/// case, without separators, `index` → `idx`, `thumb` → `thb` (so `P01:Index_MCP`,
/// `idx-mcp` and `IDX_MCP` agree).
fn marker_key(label: &str) -> String {
    let tail = label.rsplit(':').next().unwrap_or(label);
    let k: String = tail.chars().filter(|c| c.is_alphanumeric()).flat_map(char::to_lowercase).collect();
    k.replace("index", "idx").replace("thumb", "thb")
}

/// Our marker names → the file's labels whose [`marker_key`] equals ours, and our names
/// with no such label or more than one (left out of the map).
pub fn guess_marker_map(labels: &[String]) -> (BTreeMap<String, String>, Vec<String>) {
    let mut map = BTreeMap::new();
    let mut missing = Vec::new();
    for o in our_markers() {
        let hits: Vec<&String> = labels.iter().filter(|l| marker_key(l) == marker_key(o)).collect();
        match hits.as_slice() {
            [one] => {
                map.insert(o.to_string(), one.to_string());
            }
            _ => missing.push(o.to_string()),
        }
    }
    (map, missing)
}

/// What `init` wrote, or would have, for one subject folder.
#[derive(Debug)]
pub struct InitSubject {
    pub id: String,
    /// The draft's path; `None` when the folder already has a `subject.json` (kept).
    pub written: Option<PathBuf>,
    /// The session guessed, when the folder holds an XDF file.
    pub session: Option<SessionGuess>,
    pub trials: Vec<TrialGuess>,
    /// Without a session, each trial's recordings paired by name: (trial, exo file, mocap
    /// file), relative to the subject folder.
    pub pairs: Vec<(String, String, String)>,
    pub marker_map: BTreeMap<String, String>,
    /// Our markers no label was found for.
    pub markers_not_found: Vec<String>,
    /// Recordings without a partner (an exo file with no mocap file or the reverse), or
    /// session events without their other half.
    pub unpaired: Vec<String>,
}

/// The streams of an XDF session as `init` guessed them, each with why.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionGuess {
    /// The file, relative to the subject folder.
    pub xdf: String,
    pub exo_stream: (String, String),
    pub mocap_stream: (String, String),
    pub events_stream: (String, String),
    /// The trials found: name, start event, end event, in the order recorded.
    pub trials: Vec<(String, String, String)>,
}

/// The `subject.json` draft `init` writes (`null` hand size: measure it).
#[derive(serde::Serialize)]
struct Draft<'a> {
    subject: &'a str,
    hand_length_cm: Option<f64>,
    hand_width_cm: Option<f64>,
    marker_map: &'a BTreeMap<String, String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    session: Option<SessionEntry>,
    trials: Vec<TrialEntry>,
}

/// File names under `dir` whose extension is one of `exts` (ASCII case ignored), sorted.
fn files_with(dir: &Path, exts: &[&str]) -> Vec<String> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<String> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter(|p| {
            p.extension().and_then(|e| e.to_str()).is_some_and(|e| exts.iter().any(|x| e.eq_ignore_ascii_case(x)))
        })
        .filter_map(|p| p.file_name().and_then(|s| s.to_str()).map(str::to_string))
        .collect();
    v.sort();
    v
}

fn stem(file: &str) -> &str {
    Path::new(file).file_stem().and_then(|s| s.to_str()).unwrap_or(file)
}

/// The mocap recordings under `mocap/`, by trial stem: every format exocal reads
/// (`.c3d`, `.tsv`, `.trc`, Nexus `.csv`), a QTM export's analog file (`<stem>_a.tsv`,
/// `<stem>_a_1.tsv` beside `<stem>.tsv`) left out. A stem with files in two formats
/// keeps the first in that order.
fn mocap_files(dir: &Path) -> BTreeMap<String, String> {
    let exts: Vec<&str> = MocapFormat::ALL.iter().map(|f| f.extension()).collect();
    let names = files_with(dir, &exts);
    let tsv: Vec<&str> = names
        .iter()
        .filter(|n| MocapFormat::from_path(Path::new(n)) == Some(MocapFormat::QtmTsv))
        .map(|n| stem(n))
        .collect();
    let is_analog = |n: &str| {
        let s = stem(n);
        MocapFormat::from_path(Path::new(n)) == Some(MocapFormat::QtmTsv)
            && [s.strip_suffix("_a"), s.strip_suffix("_a_1")].into_iter().flatten().any(|base| tsv.contains(&base))
    };
    let mut out: BTreeMap<String, String> = BTreeMap::new();
    for f in MocapFormat::ALL {
        for n in names.iter().filter(|n| MocapFormat::from_path(Path::new(n)) == Some(f) && !is_analog(n)) {
            out.entry(stem(n).to_string()).or_insert_with(|| n.clone());
        }
    }
    out
}

/// An event name split into a trial name and whether it starts (`true`) or ends it:
/// `<trial> start|begin|on` and `<trial> end|stop|off`, or those words first, separated
/// by a space, `_`, `-` or `:`, any case.
fn split_event(event: &str) -> Option<(String, bool)> {
    const START: [&str; 3] = ["start", "begin", "on"];
    const END: [&str; 3] = ["end", "stop", "off"];
    let e = event.trim();
    let sep = |c: char| c == ' ' || c == '_' || c == '-' || c == ':';
    let kind = |w: &str| {
        let w = w.to_ascii_lowercase();
        if START.contains(&w.as_str()) {
            Some(true)
        } else if END.contains(&w.as_str()) {
            Some(false)
        } else {
            None
        }
    };
    if let Some(i) = e.rfind(sep) {
        if let Some(k) = kind(&e[i + 1..]) {
            let name = e[..i].trim_end_matches(sep);
            return (!name.is_empty()).then(|| (name.to_string(), k));
        }
    }
    if let Some(i) = e.find(sep) {
        if let Some(k) = kind(&e[..i]) {
            let name = e[i + 1..].trim_start_matches(sep);
            return (!name.is_empty()).then(|| (name.to_string(), k));
        }
    }
    None
}

/// An XDF session's streams and trials guessed: the events stream is the string stream
/// (type `Markers` first); the mocap stream the numeric one whose channels are all
/// `<marker>_X|Y|Z` (type `Mocap` first); the exo stream another numeric one (type or
/// name with `exo` first). Trials are the start/end event pairs ([`split_event`]) in the
/// order they were recorded; returns the guess, the mocap marker labels and the events
/// left unpaired.
fn guess_session(sdir: &Path, file: &str) -> Result<(SessionGuess, Vec<String>, Vec<String>)> {
    use crate::formats::xdf::{Values, Xdf};
    let path = sdir.join(file);
    let x = Xdf::read(&path)?;
    let has = |s: &crate::formats::xdf::Stream, w: &str| {
        s.kind.to_ascii_lowercase().contains(w) || s.name.to_ascii_lowercase().contains(w)
    };
    let pick = |cands: Vec<usize>, word: &str, why_word: &str, why_any: &str| -> Option<(usize, String)> {
        cands
            .iter()
            .find(|&&k| has(&x.streams[k], word))
            .map(|&k| (k, why_word.to_string()))
            .or_else(|| cands.first().map(|&k| (k, why_any.to_string())))
    };
    let missing = |what: &str| {
        Error::bad_input(
            &path,
            format!("no {what} stream to guess; the file's streams: {}", x.stream_names().join(", ")),
        )
    };
    let text: Vec<usize> = (0..x.streams.len()).filter(|&k| matches!(x.streams[k].values, Values::Text(_))).collect();
    let (ev, ev_why) = pick(text, "marker", "string stream of type Markers", "the string stream")
        .ok_or_else(|| missing("events (string)"))?;
    let numeric: Vec<usize> =
        (0..x.streams.len()).filter(|&k| matches!(x.streams[k].values, Values::Numeric(_))).collect();
    let xyz = |k: usize| {
        let l = x.streams[k].channel_labels();
        !l.is_empty() && l.iter().all(|c| ["_X", "_Y", "_Z", "_x", "_y", "_z"].iter().any(|a| c.trim().ends_with(a)))
    };
    let (mo, mo_why) = pick(
        numeric.iter().copied().filter(|&k| xyz(k)).collect(),
        "mocap",
        "channels <marker>_X|Y|Z, type Mocap",
        "channels <marker>_X|Y|Z",
    )
    .ok_or_else(|| missing("mocap (channels <marker>_X|Y|Z)"))?;
    let (ex, ex_why) = pick(
        numeric.iter().copied().filter(|&k| k != mo).collect(),
        "exo",
        "numeric stream with exo in its type or name",
        "the other numeric stream",
    )
    .ok_or_else(|| missing("exo (numeric)"))?;
    let mut labels: Vec<String> = Vec::new();
    for c in x.streams[mo].channel_labels() {
        let m = c.trim().rsplit_once('_').map_or(c.trim(), |(m, _)| m).to_string();
        if !labels.contains(&m) {
            labels.push(m);
        }
    }
    let Values::Text(events) = &x.streams[ev].values else { unreachable!("a string stream") };
    let mut order: Vec<String> = Vec::new();
    let mut found: BTreeMap<String, (Option<String>, Option<String>)> = BTreeMap::new();
    let mut unpaired = Vec::new();
    for e in events.iter().step_by(x.streams[ev].channel_count.max(1)) {
        match split_event(e) {
            Some((name, start)) => {
                if !found.contains_key(&name) {
                    order.push(name.clone());
                }
                let slot = found.entry(name).or_default();
                let side = if start { &mut slot.0 } else { &mut slot.1 };
                side.get_or_insert_with(|| e.clone());
            }
            None => unpaired.push(format!("event '{e}': not a trial's start or end, not listed")),
        }
    }
    let mut trials = Vec::new();
    for name in order {
        match &found[&name] {
            (Some(a), Some(b)) => trials.push((name.clone(), a.clone(), b.clone())),
            (a, b) => unpaired.push(format!(
                "event '{}': no {} event, not listed",
                a.as_ref().or(b.as_ref()).cloned().unwrap_or_default(),
                if a.is_some() { "end" } else { "start" }
            )),
        }
    }
    let stream = |k: usize, why: String| (x.streams[k].name.clone(), why);
    let guess = SessionGuess {
        xdf: file.to_string(),
        exo_stream: stream(ex, ex_why),
        mocap_stream: stream(mo, mo_why),
        events_stream: stream(ev, ev_why),
        trials,
    };
    Ok((guess, labels, unpaired))
}
/// `exocal dataset init`: a `subject.json` draft in every subject folder of `dataset`
/// (a folder holding `exo/`, `mocap/` or an `.xdf` file) that has none, written under
/// `out` (the dataset itself by default) as `out/<subject>/subject.json`. A folder with
/// an XDF file is drafted as a session ([`guess_session`]), else from the file pairs
/// `exo/<trial>.csv` + `mocap/<trial>.<c3d|tsv|trc|csv>`. Returns every guess.
pub fn init(dataset: &Path, out: &Path) -> Result<Vec<InitSubject>> {
    let rd = std::fs::read_dir(dataset).map_err(|e| Error::io(dataset, e))?;
    let mut ids: Vec<String> = rd
        .flatten()
        .filter(|e| {
            let p = e.path();
            p.join("exo").is_dir() || p.join("mocap").is_dir() || !files_with(&p, &["xdf"]).is_empty()
        })
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect();
    ids.sort();
    if ids.is_empty() {
        return Err(Error::bad_input(
            dataset,
            "no subject folders: expected DIR/<subject>/exo/ and mocap/, or DIR/<subject>/<session>.xdf",
        ));
    }
    let mut result = Vec::new();
    for id in ids {
        let sdir = dataset.join(&id);
        let xdf = files_with(&sdir, &["xdf"]);
        let mut pairs = Vec::new();
        let (session, trials, draft_trials, labels, mut unpaired) = match xdf.first() {
            Some(file) => {
                let (g, labels, unpaired) = guess_session(&sdir, file)?;
                let guesses: Vec<TrialGuess> = g.trials.iter().map(|(n, _, _)| guess_trial(n)).collect();
                let drafts = guesses
                    .iter()
                    .zip(&g.trials)
                    .map(|(t, (_, a, b))| draft_trial(t, None, None, Some(a.clone()), Some(b.clone())))
                    .collect();
                (Some(g), guesses, drafts, labels, unpaired)
            }
            None => {
                let exo: Vec<String> = files_with(&sdir.join("exo"), &["csv"]);
                let mocap = mocap_files(&sdir.join("mocap"));
                let exo_stems: Vec<&str> = exo.iter().map(|f| stem(f)).collect();
                let mut unpaired: Vec<String> =
                    exo.iter().filter(|f| !mocap.contains_key(stem(f))).map(|f| format!("exo/{f}")).collect();
                unpaired.extend(
                    mocap.iter().filter(|(s, _)| !exo_stems.contains(&s.as_str())).map(|(_, f)| format!("mocap/{f}")),
                );
                let paired: Vec<(&String, &String)> =
                    exo.iter().filter_map(|f| mocap.get(stem(f)).map(|m| (f, m))).collect();
                let guesses: Vec<TrialGuess> = paired.iter().map(|(f, _)| guess_trial(stem(f))).collect();
                pairs = paired
                    .iter()
                    .map(|(e, m)| (stem(e).to_string(), format!("exo/{e}"), format!("mocap/{m}")))
                    .collect();
                let drafts = guesses
                    .iter()
                    .zip(&paired)
                    .map(|(t, (e, m))| draft_trial(t, Some(format!("exo/{e}")), Some(format!("mocap/{m}")), None, None))
                    .collect();
                let labels = match paired.first() {
                    Some((_, m)) => MocapRecording::read(&sdir.join("mocap").join(m))?.labels,
                    None => Vec::new(),
                };
                (None, guesses, drafts, labels, unpaired)
            }
        };
        if xdf.len() > 1 {
            unpaired.extend(xdf[1..].iter().map(|f| format!("{f}: a second XDF file, not used")));
        }
        let (marker_map, markers_not_found) = guess_marker_map(&labels);
        let target = out.join(&id).join("subject.json");
        let written = if sdir.join("subject.json").is_file() || target.is_file() {
            None
        } else {
            let draft = Draft {
                subject: &id,
                hand_length_cm: None,
                hand_width_cm: None,
                marker_map: &marker_map,
                session: session.as_ref().map(|g| SessionEntry {
                    xdf: g.xdf.clone().into(),
                    exo_stream: g.exo_stream.0.clone(),
                    mocap_stream: g.mocap_stream.0.clone(),
                    events_stream: g.events_stream.0.clone(),
                }),
                trials: draft_trials,
            };
            crate::files::write_json(&target, &draft)?;
            Some(target)
        };
        result.push(InitSubject { id, written, session, trials, pairs, marker_map, markers_not_found, unpaired });
    }
    Ok(result)
}

fn draft_trial(
    g: &TrialGuess,
    exo: Option<String>,
    mocap: Option<String>,
    start_event: Option<String>,
    end_event: Option<String>,
) -> TrialEntry {
    TrialEntry {
        name: g.name.clone(),
        role: g.role,
        task: g.task,
        repetition: g.repetition,
        exo: exo.map(PathBuf::from),
        mocap: mocap.map(PathBuf::from),
        start_event,
        end_event,
    }
}

/// What `init` did and guessed, as text for the user to confirm.
pub fn render_init(subjects: &[InitSubject]) -> String {
    let mut o = String::new();
    for s in subjects {
        match &s.written {
            Some(p) => writeln!(o, "{}: wrote {}; confirm every guess:", s.id, p.display()),
            None => writeln!(o, "{}: has a subject.json already (kept); the guesses, to compare:", s.id),
        }
        .ok();
        if let Some(g) = &s.session {
            let _ = writeln!(o, "  session {}", g.xdf);
            for (key, (name, why)) in
                [("exo_stream", &g.exo_stream), ("mocap_stream", &g.mocap_stream), ("events_stream", &g.events_stream)]
            {
                let _ = writeln!(o, "  {key} '{name}' ({why})");
            }
            for (name, a, b) in &g.trials {
                let _ = writeln!(o, "  trial {name}: between events '{a}' and '{b}'");
            }
        }
        for (name, exo, mocap) in &s.pairs {
            let _ = writeln!(o, "  trial {name}: {exo} with {mocap}");
        }
        for g in &s.trials {
            let task = g.task.map(|t| format!(", task {}", task_name(t))).unwrap_or_default();
            let _ = writeln!(
                o,
                "  trial {}: role {}{task}, repetition {} ({})",
                g.name,
                role_name(g.role),
                g.repetition,
                g.because
            );
        }
        for (ours, label) in &s.marker_map {
            let _ = writeln!(o, "  marker {ours} = '{label}'");
        }
        if !s.markers_not_found.is_empty() {
            let _ = writeln!(o, "  markers not found (set marker_map): {}", s.markers_not_found.join(", "));
        }
        for u in &s.unpaired {
            if u.contains(": ") {
                let _ = writeln!(o, "  {u}");
            } else {
                let _ = writeln!(o, "  {u}: no partner recording, not listed");
            }
        }
        let _ = writeln!(o, "  hand_length_cm, hand_width_cm: not in the recordings; measure the hand and set them");
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trial_names_give_roles_tasks_and_repetitions() {
        let g = |s: &str| {
            let t = guess_trial(s);
            (t.role, t.task, t.repetition)
        };
        assert_eq!(g("flat"), (Role::Flat, None, 1));
        assert_eq!(g("Static_Hand"), (Role::Flat, None, 1));
        assert_eq!(g("mcp_flexion"), (Role::Mcp, None, 1));
        assert_eq!(g("calib-MCP"), (Role::Mcp, None, 1));
        assert_eq!(g("thumb_flexion_r4"), (Role::Task, Some(Task::ThumbFlexion), 4));
        assert_eq!(g("index_mcp_r2"), (Role::Task, Some(Task::IndexMcp), 2));
        assert_eq!(g("Index_MCP-PIP_03"), (Role::Task, Some(Task::IndexMcpPip), 3));
        assert_eq!(g("pinch"), (Role::Pinch, None, 1));
        let unknown = guess_trial("session7");
        assert_eq!((unknown.role, unknown.task, unknown.repetition), (Role::Task, None, 7));
        assert!(unknown.because.contains("set role and task"));
    }

    #[test]
    fn session_events_split_into_trial_names() {
        let ev = |n: &str, start: bool| Some((n.to_string(), start));
        assert_eq!(split_event("flat start"), ev("flat", true));
        assert_eq!(split_event("index_mcp_r1 end"), ev("index_mcp_r1", false));
        assert_eq!(split_event("mcp_flexion_STOP"), ev("mcp_flexion", false));
        assert_eq!(split_event("Begin: thumb flex 2"), ev("thumb flex 2", true));
        assert_eq!(split_event("start"), None);
        assert_eq!(split_event("beep"), None);
    }

    #[test]
    fn mocap_files_of_every_format_pair_by_stem_without_qtm_analog_files() {
        let dir = tempfile::tempdir().unwrap();
        for f in ["flat.tsv", "flat_a.tsv", "mcp.C3D", "mcp.trc", "task_r1.csv", "task_r2.trc", "notes.txt"] {
            std::fs::write(dir.path().join(f), "").unwrap();
        }
        let got = mocap_files(dir.path());
        let want: BTreeMap<String, String> =
            [("flat", "flat.tsv"), ("mcp", "mcp.C3D"), ("task_r1", "task_r1.csv"), ("task_r2", "task_r2.trc")]
                .iter()
                .map(|(a, b)| (a.to_string(), b.to_string()))
                .collect();
        assert_eq!(got, want);
    }

    #[test]
    fn marker_labels_map_through_prefixes_case_and_separators() {
        let labels: Vec<String> =
            ["P01:Hand_O", "P01:hand-x", "HAND Y", "p01:index_mcp", "IDX.PIP", "idx_dip", "Thumb_TIP", "extra"]
                .iter()
                .map(|s| s.to_string())
                .collect();
        let (map, missing) = guess_marker_map(&labels);
        assert_eq!(map["HAND_O"], "P01:Hand_O");
        assert_eq!(map["HAND_Y"], "HAND Y");
        assert_eq!(map["IDX_MCP"], "p01:index_mcp");
        assert_eq!(map["IDX_PIP"], "IDX.PIP");
        assert_eq!(map["THB_TIP"], "Thumb_TIP");
        assert_eq!(missing, ["IDX_TIP", "THB_CMC", "THB_MCP", "THB_IP"]);
        // Two labels for one marker: not guessed.
        let twice: Vec<String> = ["IDX_MCP", "idx-mcp"].iter().map(|s| s.to_string()).collect();
        assert!(!guess_marker_map(&twice).0.contains_key("IDX_MCP"));
    }
}
