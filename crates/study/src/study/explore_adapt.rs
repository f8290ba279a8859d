//! An exploration of the online filter on the generated twin (ignored: run `make
//! reproduce` first, then `cargo test -p exocal-study --release explore_twin -- --ignored
//! --nocapture`): static, oracle (the true slip added to v1) and adaptive MAE per subject,
//! and the windowed observability. It reads the twin's `truth/`, so it is a test, never a
//! stage.

use crate::adapt::{observability, Adapter};
use crate::calibrate::DigitInput;
use crate::calibration::Baseline;
use crate::device::Device;
use crate::model::{Digit, DigitModel, Forward};
use crate::protocol::SubjectData;
use crate::settings::AdaptSettings;
use crate::settings::CalibrationSettings;
use std::path::Path;

fn mae_trial(m: &DigitModel, seg: &[f64; 3], t: &crate::protocol::TrackingTrial, f: &[Forward<f64>]) -> [f64; 3] {
    let slots = crate::study::evaluate::evaluated_slots(m.kind);
    let mut acc = [0.0; 3];
    for ((fw, th), tip) in f.iter().zip(&t.mocap_theta).zip(&t.mocap_tip) {
        for k in 0..2 {
            acc[k] += (fw.theta[slots[k]] - th[slots[k]]).abs().to_degrees();
        }
        let p = m.fingertip(&fw.theta, seg);
        acc[2] += (p.x - tip[0]).hypot(p.y - tip[1]);
    }
    let n = f.len().max(1) as f64;
    acc.map(|a| a / n)
}

#[test]
#[ignore]
fn explore_twin() {
    let root = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."));
    let dev = Device::load(&root.join("pipelines/devices/maestro-twin.toml")).unwrap();
    let w: std::collections::BTreeMap<Digit, Vec<f64>> =
        crate::files::load_json(&root.join("reports/optimal_weights.json")).unwrap();
    let mut settings = AdaptSettings::default();
    if let Ok(v) = std::env::var("EXPLORE_MARGIN") {
        settings.pose_margin_deg = v.parse().unwrap();
    }
    if let Ok(v) = std::env::var("EXPLORE_TAU") {
        settings.residual_correlation_s = v.parse().unwrap();
    }
    let env = |k: &str, d: &str| {
        std::path::PathBuf::from(std::env::var(k).unwrap_or_else(|_| root.join(d).display().to_string()))
    };
    let build = env("EXPLORE_BUILD", "build/subjects");
    let rec = env("EXPLORE_REC", "datasets/maestro-twin/recordings");
    let mut tot = std::collections::BTreeMap::<String, [f64; 9]>::new();
    for sid in ["S1", "S2", "S3", "S4", "S5", "S6", "S7"] {
        let s: SubjectData = crate::study::load::load_subject(&build, sid, &dev, 100.0).unwrap();
        for d in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(d).unwrap();
            let l2 = crate::study::load::l2_for(&s, m);
            let seg = crate::study::evaluate::segments(&s, m);
            let cal = DigitInput::new(m, &s.calibration[&d], s.hand_length_cm, l2, &CalibrationSettings::default())
                .calibrate(&w[&d]);
            let base = Baseline::fit(m, &cal.links_mm, l2, &s.calibration[&d]);
            let mut ad = Adapter::new(m, &cal.links_mm, l2, base, &[0.5, 0.5], 0.0, &settings).unwrap();
            let mut last_k = 1usize;
            let mut sums = [0.0; 9];
            let mut n = 0.0;
            for (pos, t) in s.tracking.iter().enumerate() {
                if t.task.digit() != d {
                    continue;
                }
                let k = pos + 2;
                ad.new_recording((k - last_k) as f64, &settings);
                last_k = k;
                let truth = crate::twin::TrialTruth::load(&rec, sid, &t.name).unwrap();
                let (tl, dl) = (&truth.digits[&d].links_mm, &truth.digits[&d].donning_links_mm);
                let mut oracle = cal.links_mm.clone();
                oracle[0] += tl[0] - dl[0];
                oracle[1] += tl[1] - dl[1];
                let fs: Vec<_> = t.sensors.iter().map(|x| m.forward(&cal.links_mm, l2, x)).collect();
                let fo: Vec<_> = t.sensors.iter().map(|x| m.forward(&oracle, l2, x)).collect();
                let fa: Vec<_> = t.sensors.iter().zip(&t.time_s).map(|(x, &ti)| ad.step(ti, x).forward).collect();
                let (a, sd) = ad.offset_and_sd();
                let (ms, mo, ma) = (mae_trial(m, &seg, t, &fs), mae_trial(m, &seg, t, &fo), mae_trial(m, &seg, t, &fa));
                let (sv, _) = observability(m, &cal.links_mm, l2, &t.sensors, &[0, 1], settings.residual_sd_deg);
                println!(
                    "{sid} {d} {:18} true slip ({:+.2},{:+.2}) est ({:+.2},{:+.2}) sd ({:.2},{:.2}) | static {:.2} {:.2} {:.2} | oracle {:.2} {:.2} {:.2} | adapt {:.2} {:.2} {:.2} | sv {:.1} {:.1}",
                    t.name, tl[0] - dl[0], tl[1] - dl[1], a[0], a[1], sd[0], sd[1], ms[0], ms[1], ms[2], mo[0], mo[1], mo[2], ma[0], ma[1], ma[2], sv[0], sv[1]
                );
                for k in 0..3 {
                    sums[k] += ms[k];
                    sums[3 + k] += mo[k];
                    sums[6 + k] += ma[k];
                }
                n += 1.0;
            }
            let e = tot.entry(d.to_string()).or_default();
            for k in 0..9 {
                e[k] += sums[k] / n / 7.0;
            }
        }
    }
    for (d, e) in &tot {
        println!(
            "COHORT {d}: static {:.2} {:.2} {:.2} | oracle {:.2} {:.2} {:.2} | adapt {:.2} {:.2} {:.2}",
            e[0], e[1], e[2], e[3], e[4], e[5], e[6], e[7], e[8]
        );
    }
}
