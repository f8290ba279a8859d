//! Reading a 30-minute LabRecorder XDF session (exo 500 Hz × 13 channels, mocap 120 Hz ×
//! 11 markers, an event stream, ClockOffset chunks every 5 s): the XDF reader with clock
//! synchronisation ([`Xdf::read`]) and the session ingest's reading of it
//! ([`Session::open`] then every trial cut between its events). The file is written once
//! to `target/bench-xdf/session_30min.xdf`; `benches/pyxdf_peer.sh` times pyxdf's
//! `load_xdf` on the same file (`make bench-xdf` runs both and prints the ratio).

use criterion::{criterion_group, criterion_main, Criterion};
use exocal::formats::xdf::{Element, StreamSpec, Xdf, XdfWriter};
use exocal::stages::session::{Session, SessionEntry};
use std::hint::black_box;
use std::path::{Path, PathBuf};

const MINUTES: usize = 30;
const TRIAL_S: usize = 30;
const EXO_HZ: usize = 500;
const MOCAP_HZ: usize = 120;
const EXO_CHANNELS: usize = 13;
const MARKERS: usize = 11;

fn info(name: &str, kind: &str, labels: &[String], unit: &str, rate: usize, format: &str) -> Element {
    let channels = labels
        .iter()
        .map(|l| Element::node("channel", vec![Element::leaf("label", l.clone()), Element::leaf("unit", unit)]))
        .collect();
    Element::node(
        "info",
        vec![
            Element::leaf("name", name),
            Element::leaf("type", kind),
            Element::leaf("channel_count", labels.len().to_string()),
            Element::leaf("nominal_srate", rate.to_string()),
            Element::leaf("channel_format", format),
            Element::node("desc", vec![Element::node("channels", channels)]),
        ],
    )
}

/// The session, written as LabRecorder writes one: a chunk per stream per second,
/// ClockOffset chunks every 5 s, a Boundary chunk every 10 s.
fn write_session(path: &Path) {
    if path.exists() {
        return;
    }
    let exo: Vec<String> = (0..EXO_CHANNELS).map(|k| format!("index_s{k}")).collect();
    let mocap: Vec<String> = (0..MARKERS).flat_map(|m| ["X", "Y", "Z"].map(|a| format!("M{m}_{a}"))).collect();
    let mut w = XdfWriter::new("bench", &Element::node("info", vec![Element::leaf("version", "1.0")]));
    w.stream_header(&StreamSpec { id: 1, info: info("exo", "Exo", &exo, "deg", EXO_HZ, "float32") }).unwrap();
    w.stream_header(&StreamSpec { id: 2, info: info("mocap", "Mocap", &mocap, "m", MOCAP_HZ, "float32") }).unwrap();
    w.stream_header(&StreamSpec { id: 3, info: info("events", "Markers", &["event".into()], "", 0, "string") })
        .unwrap();
    // Each stream's machine clock: local = (recorder − a) / (1 + b), as ClockOffset says.
    let clocks = [(-250.5, 2e-5), (31.25, -1e-5), (0.0, 0.0)];
    let local = |id: usize, t: f64| (t - clocks[id - 1].0) / (1.0 + clocks[id - 1].1);
    for s in 0..MINUTES * 60 {
        let t0 = 7000.0 + s as f64;
        if s % TRIAL_S == 0 {
            w.text_samples(3, &[local(3, t0 - 0.01)], &[format!("trial{} start", s / TRIAL_S)]).unwrap();
        }
        let st: Vec<f64> = (0..EXO_HZ).map(|k| local(1, t0 + k as f64 / EXO_HZ as f64)).collect();
        let v: Vec<f64> =
            st.iter().flat_map(|t| (0..EXO_CHANNELS).map(move |c| 40.0 * (0.7 * t + c as f64).sin())).collect();
        w.numeric_samples(1, &st, &v).unwrap();
        let mt: Vec<f64> = (0..MOCAP_HZ).map(|k| local(2, t0 + 0.004 + k as f64 / MOCAP_HZ as f64)).collect();
        let mv: Vec<f64> =
            mt.iter().flat_map(|t| (0..3 * MARKERS).map(move |c| 0.1 * (0.3 * t + c as f64).cos())).collect();
        w.numeric_samples(2, &mt, &mv).unwrap();
        if s % TRIAL_S == TRIAL_S - 1 {
            w.text_samples(3, &[local(3, t0 + 1.0)], &[format!("trial{} end", s / TRIAL_S)]).unwrap();
        }
        if s % 5 == 0 {
            for id in 1..=3 {
                let (a, b) = clocks[id - 1];
                let tl = local(id, t0);
                w.clock_offset(id as u32, tl, a + b * tl).unwrap();
            }
        }
        if s % 10 == 0 {
            w.boundary();
        }
    }
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, w.finish()).unwrap();
}

fn bench(c: &mut Criterion) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/bench-xdf/session_30min.xdf");
    write_session(&path);
    let entry = SessionEntry {
        xdf: path.file_name().unwrap().into(),
        exo_stream: "exo".into(),
        mocap_stream: "mocap".into(),
        events_stream: "events".into(),
    };
    let dir = path.parent().unwrap().to_path_buf();
    let mut g = c.benchmark_group("xdf");
    g.sample_size(10);
    g.bench_function("read_30min", |b| b.iter(|| black_box(Xdf::read(&path).unwrap())));
    g.bench_function("session_30min", |b| {
        b.iter(|| {
            let s = Session::open(&dir, &entry).unwrap();
            for k in 0..MINUTES * 60 / TRIAL_S {
                let (name, start, end) = (format!("trial{k}"), format!("trial{k} start"), format!("trial{k} end"));
                black_box(s.trial(&name, &start, &end, "time_s").unwrap());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
