//! Twin self-check (not a pipeline stage; reads the twin's `truth/`): over one donning's
//! recordings of one subject, the true v1 slip against the adaptive filter's estimate and
//! its ±2 sd band, per tracking trial in recording order → `reports/figures/adaptive_drift.{svg,png}`.
//! Needs the generated twin (`make reproduce`); run by `make twin-check`
//! (`cargo test --release --test suite -- twin_check:: --ignored`). Subject: `EXOCAL_TWIN_SUBJECT`
//! (default S6).

use exocal::calibrate::DigitInput;
use exocal::device::Device;
use exocal::model::Digit;
use exocal::plot::{save_figure, Figure, Panel, RGBColor, Series};
use exocal::settings::AdaptSettings;
use exocal::settings::CalibrationSettings;
use exocal::study::{adaptive, evaluate, load::load_subject};
use std::path::PathBuf;

#[test]
#[ignore]
fn adaptive_drift_figure_against_the_twin_truth() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let sid = std::env::var("EXOCAL_TWIN_SUBJECT").unwrap_or_else(|_| "S6".into());
    let dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let weights: std::collections::BTreeMap<String, Vec<f64>> =
        serde_json::from_str(&std::fs::read_to_string(root.join("reports/optimal_weights.json")).unwrap()).unwrap();
    let s = load_subject(&root.join("build/subjects"), &sid, &dev, 100.0).unwrap();
    let rec = root.join("datasets/maestro-twin/recordings").join(&sid).join("truth");
    let mut panels = Vec::new();
    let (mut inside, mut total) = (0usize, 0usize);
    for d in [Digit::Index, Digit::Thumb] {
        let m = dev.digit(d).unwrap();
        let seg = evaluate::segments(&s, m);
        let cal = DigitInput::new(m, &s.calibration[&d], s.hand_length_cm, seg[1], &CalibrationSettings::default())
            .calibrate(&weights[d.as_str()]);
        let run =
            adaptive::run(m, &s, &cal.links_mm, seg[1], &seg, &Default::default(), &AdaptSettings::default()).unwrap();
        for (axis, name) in [(0usize, "x1"), (1, "y1")] {
            let (mut truth, mut est, mut lo, mut hi) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for (k, (trial, frames)) in run.frames.iter().enumerate() {
                let t: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(rec.join(format!("{trial}.json"))).unwrap()).unwrap();
                let at = |key: &str| t["digits"][d.as_str()][key][axis].as_f64().unwrap();
                let slip = at("links_mm") - at("donning_links_mm");
                let n = frames.len().max(1) as f64;
                for (i, f) in frames.iter().enumerate() {
                    let x = k as f64 + i as f64 / n;
                    truth.push((x, slip));
                    est.push((x, f[axis]));
                    lo.push((x, f[axis] - 2.0 * f[2 + axis]));
                    hi.push((x, f[axis] + 2.0 * f[2 + axis]));
                }
                truth.push((f64::NAN, f64::NAN));
                est.push((f64::NAN, f64::NAN));
                lo.push((f64::NAN, f64::NAN));
                hi.push((f64::NAN, f64::NAN));
                let last = frames.last().unwrap();
                total += 1;
                inside += usize::from((last[axis] - slip).abs() <= 2.0 * last[2 + axis]);
            }
            let blue = RGBColor(31, 119, 180);
            panels.push(
                Panel::new(
                    format!("{sid} {d} {name}: slip since donning"),
                    "tracking trial of this digit (recording order)",
                    format!("{name} offset (mm)"),
                )
                .with(Series::line("twin truth", truth, RGBColor(0, 0, 0)).width(3))
                .with(Series::line("adaptive estimate", est, blue))
                .with(Series::line("±2 sd", lo, blue).dashed().width(1))
                .with(Series::line("", hi, blue).dashed().width(1)),
            );
        }
    }
    let fig = Figure::new(
        format!("Twin self-check, subject {sid}: true v1 slip vs the adaptive filter (synthetic twin data)"),
        panels,
        2,
    );
    let files = save_figure(&fig, &root.join("reports/figures/adaptive_drift")).unwrap();
    eprintln!("{inside} of {total} trial ends within ±2 sd of the truth; wrote {files:?}");
    assert!(inside * 2 >= total, "only {inside} of {total} trial ends within ±2 sd");
}
