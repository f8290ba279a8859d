//! The one command-line convention of every command: `-o/--out` (alias `--output`), `-`
//! for stdin/stdout where a single file is read or written, global `-q`, `-v`, `-j`,
//! data on stdout and messages on stderr, shell completions and man pages.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn device() -> String {
    root().join("pipelines/devices/maestro-twin.toml").display().to_string()
}

fn sample(name: &str) -> PathBuf {
    root().join("tests/data/c3d").join(name)
}

/// Run exocal in `dir` with `stdin` fed in; returns the output (status checked by callers).
fn run(dir: &Path, args: &[&str], stdin: &[u8]) -> std::process::Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_exocal"))
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run exocal");
    child.stdin.take().unwrap().write_all(stdin).unwrap();
    child.wait_with_output().unwrap()
}

fn ok(o: &std::process::Output) {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn dash_is_stdout_for_links_and_no_file_named_dash_appears() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(dir.path(), &["links", "--device", &device(), "--nominal", "-o", "-"], b"");
    ok(&o);
    assert!(!dir.path().join("-").exists(), "a file named '-' was created");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("links JSON on stdout");
    let x1 = v["digits"]["index"]["links_mm"][0].as_f64().unwrap();
    // The same links through a file (`--output` alias) are byte-identical.
    let o2 = run(dir.path(), &["links", "--device", &device(), "--nominal", "--output", "n.json"], b"");
    ok(&o2);
    assert_eq!(std::fs::read(dir.path().join("n.json")).unwrap(), o.stdout);
    let dev = exocal::device::Device::load(Path::new(&device())).unwrap();
    let nominal = exocal::formats::links::LinksFile::nominal(&dev, None);
    assert_eq!(x1, nominal.digits[&exocal::model::Digit::Index].links_mm[0], "index x1 on stdout");
}

#[test]
fn inspect_and_export_read_stdin_and_export_writes_stdout() {
    let dir = tempfile::tempdir().unwrap();
    let file = sample("vicon370_pc_real.c3d");
    let bytes = std::fs::read(&file).unwrap();
    let o = run(dir.path(), &["inspect", "-", "--json"], &bytes);
    ok(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["markers"].as_u64(), Some(36), "{v}");
    let piped = run(dir.path(), &["export", "-", "-o", "-"], &bytes);
    ok(&piped);
    let to_file = run(dir.path(), &["export", file.to_str().unwrap(), "--out", "m.csv"], b"");
    ok(&to_file);
    let csv = std::fs::read(dir.path().join("m.csv")).unwrap();
    assert_eq!(piped.stdout, csv, "export to stdout differs from export to a file");
    assert_eq!(csv.iter().filter(|&&b| b == b'\n').count(), 1 + 89, "header + 89 frames");
    assert!(!dir.path().join("-").exists());
}

#[test]
fn messages_go_to_stderr_and_quiet_silences_them() {
    let dir = tempfile::tempdir().unwrap();
    let args = ["draw", "--device", &device(), "--digit", "index", "--joints-deg", "30,40", "-o", "pose"];
    let o = run(dir.path(), &args, b"");
    ok(&o);
    assert!(o.stdout.is_empty(), "draw printed on stdout: {}", String::from_utf8_lossy(&o.stdout));
    assert!(String::from_utf8_lossy(&o.stderr).contains("pose.svg"));
    assert!(dir.path().join("pose.png").exists());
    let mut q = vec!["-q"];
    q.extend_from_slice(&args);
    let o = run(dir.path(), &q, b"");
    ok(&o);
    assert!(o.stderr.is_empty(), "-q still printed: {}", String::from_utf8_lossy(&o.stderr));
    // -q and -v together are a usage error.
    let o = run(dir.path(), &["-q", "-v", "links", "--device", &device(), "--nominal", "-o", "-"], b"");
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn threads_flag_is_global_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(dir.path(), &["links", "--device", &device(), "--nominal", "-o", "-", "-j", "1"], b"");
    ok(&o);
    let o = run(dir.path(), &["-j", "x", "links", "--device", &device(), "--nominal", "-o", "-"], b"");
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn completions_and_man_pages_name_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(dir.path(), &["completions", "bash"], b"");
    ok(&o);
    let text = String::from_utf8(o.stdout).unwrap();
    for cmd in ["track", "calibrate", "ingest", "search", "report", "completions"] {
        assert!(text.contains(cmd), "bash completion lacks {cmd}");
    }
    assert!(text.contains("--out") && text.contains("--threads"));
    let o = run(dir.path(), &["man"], b"");
    ok(&o);
    let page = String::from_utf8(o.stdout).unwrap();
    assert!(page.contains(".TH exocal 1"), "{}", &page[..200.min(page.len())]);
    let o = run(dir.path(), &["man", "-o", "man"], b"");
    ok(&o);
    let track = std::fs::read_to_string(dir.path().join("man/exocal-track.1")).unwrap();
    assert!(track.contains(".TH exocal-track 1") && track.contains("\\-\\-out"), "{track}");
}

/// The subcommands `exocal --help` lists (nested ones as "dataset check").
fn subcommands(dir: &Path, prefix: &[&str]) -> Vec<Vec<String>> {
    let mut args: Vec<&str> = prefix.to_vec();
    args.push("--help");
    let o = run(dir, &args, b"");
    ok(&o);
    let text = String::from_utf8(o.stdout).unwrap();
    let list = &text[text.find("Commands:").expect("help lists its commands")..];
    let mut out = Vec::new();
    for line in list.lines().skip(1).take_while(|l| l.starts_with("  ")) {
        let name = line.split_whitespace().next().unwrap();
        if name == "help" {
            continue;
        }
        let mut path: Vec<String> = prefix.iter().map(|s| s.to_string()).collect();
        path.push(name.to_string());
        let refs: Vec<&str> = path.iter().map(String::as_str).collect();
        let sub = run(dir, &[&refs[..], &["--help"]].concat(), b"");
        if String::from_utf8_lossy(&sub.stdout).contains("Commands:") {
            out.extend(subcommands(dir, &refs));
        } else {
            out.push(path);
        }
    }
    out
}

#[test]
fn every_command_that_writes_takes_dash_o_and_none_has_its_own_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let cmds = subcommands(dir.path(), &[]);
    assert!(cmds.len() > 20 && cmds.iter().any(|c| c == &["dataset", "check"]), "{cmds:?}");
    let mut problems = Vec::new();
    for c in &cmds {
        let refs: Vec<&str> = c.iter().map(String::as_str).collect();
        let o = run(dir.path(), &[&refs[..], &["--help"]].concat(), b"");
        ok(&o);
        let help = String::from_utf8(o.stdout).unwrap();
        let name = c.join(" ");
        // The option lines (the usage line names `--out <OUT>` too).
        let out_line = help.lines().find(|l| l.trim_start().starts_with('-') && l.contains("--out <"));
        if let Some(l) = out_line {
            if !l.trim_start().starts_with("-o, --out") {
                problems.push(format!("{name}: --out without -o: {}", l.trim()));
            }
            let alias = help.contains("[aliases: --output]") || help.contains("[alias: --output]");
            if !alias {
                problems.push(format!("{name}: --out without the --output alias"));
            }
        }
        for l in help.lines().filter(|l| l.contains("--quiet")) {
            if !l.trim_start().starts_with("-q, --quiet") {
                problems.push(format!("{name}: a --quiet of its own: {}", l.trim()));
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
