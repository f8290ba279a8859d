//! Tier-1 identities and tier-2 derivative checks of the model.

use super::jacobian::forward_grad;
use super::*;
use crate::device::Device;
use crate::geometry::V2;
use proptest::prelude::*;
use std::path::Path;

pub(crate) fn twin_device() -> Device {
    Device::load(&Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../..")).join("pipelines/devices/maestro-twin.toml"))
        .unwrap()
}

fn nominal_l2(m: &DigitModel) -> f64 {
    m.nominal_segments[1]
}

fn deg(x: f64) -> f64 {
    x.to_degrees()
}

#[test]
fn nominal_flat_hand_readings_match_spec() {
    let dev = twin_device();
    let index = dev.digit(Digit::Index).unwrap();
    let s = index.inverse(&index.nominal_links, 0.0, &[0.0, 0.0]).unwrap();
    let got = [deg(s.alpha2), deg(s.beta2), deg(s.delta1), deg(s.delta2)];
    // docs/model.md §2.6 (values printed to 0.01°).
    let want = [-0.87, 34.37, 117.70, 61.20];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 0.006, "index flat: got {got:?}, want {want:?}");
    }
    let thumb = dev.digit(Digit::Thumb).unwrap();
    let s = thumb.inverse(&thumb.nominal_links, nominal_l2(thumb), &[70f64.to_radians(), 0.0, 0.0]).unwrap();
    let got = [deg(s.alpha2), deg(s.beta2), deg(s.gamma2), deg(s.delta1), deg(s.delta2)];
    let want = [-6.26, 55.81, 65.87, 92.18, -111.97];
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() < 0.006, "thumb flat: got {got:?}, want {want:?}");
    }
}

/// A dense grid over the digit's range of motion (every joint, `n` steps each).
fn rom_grid(m: &DigitModel, n: usize) -> Vec<Vec<f64>> {
    let axes: Vec<Vec<f64>> =
        m.rom.iter().map(|&(lo, hi)| (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect()).collect();
    let mut out = vec![vec![]];
    for axis in axes {
        out = out.into_iter().flat_map(|p| axis.iter().map(move |&a| [p.clone(), vec![a]].concat())).collect();
    }
    out
}

#[test]
fn forward_inverts_inverse_over_the_range_of_motion() {
    let dev = twin_device();
    for m in dev.digits.values() {
        let n = if m.kind == DigitKind::Thumb { 25 } else { 60 };
        let l2 = nominal_l2(m);
        for theta in rom_grid(m, n) {
            let s = m.inverse(&m.nominal_links, l2, &theta).unwrap_or_else(|e| panic!("{} {theta:?}: {e}", m.digit));
            let f = m.forward(&m.nominal_links, l2, &s);
            assert!(f.closed, "{} {theta:?} not closed (gap {})", m.digit, f.gap_mm);
            assert_eq!(m.joint_angles(&m.nominal_links, l2, &s), f.theta, "joint_angles is forward's theta");
            for (j, &t) in theta.iter().enumerate() {
                assert!((f.theta[j] - t).abs() < 1e-9, "{} joint {j} at {theta:?}: {}", m.digit, f.theta[j]);
            }
            assert!((f.delta_hat[0] - s.delta1).abs() < 1e-9, "{} δ1 at {theta:?}", m.digit);
            assert!((f.delta_hat[1] - s.delta2).abs() < 1e-9, "{} δ2 at {theta:?}", m.digit);
        }
    }
}

#[test]
fn clamped_samples_stay_finite_and_are_flagged() {
    let dev = twin_device();
    for m in dev.digits.values() {
        // Sweep sensor angles far outside anything the linkage can assemble.
        let mut not_closed = 0;
        for i in 0..200 {
            let a = -3.0 + 6.0 * i as f64 / 199.0;
            let s = Sensors { alpha2: a, beta2: -a * 2.0, gamma2: a * 3.0, delta1: 0.0, delta2: 0.0 };
            // A short track offset circle: c1 bigger than any |P| closes nothing.
            let mut links = m.nominal_links.clone();
            links[3] = 200.0;
            let f = m.forward(&links, 35.0, &s);
            assert!(f.theta.iter().chain(f.delta_hat.iter()).all(|v| v.is_finite()), "{} {a}", m.digit);
            assert!(!f.closed && f.gap_mm > 0.0);
            not_closed += 1;
            // A finite but unreachable loop-2 input.
            let g = m.forward(&m.nominal_links, 35.0, &Sensors { beta2: std::f64::consts::PI, ..s });
            assert!(g.theta.iter().all(|v| v.is_finite()));
        }
        assert_eq!(not_closed, 200);
    }
}

#[test]
fn inverse_refuses_a_pose_that_cannot_close() {
    let dev = twin_device();
    let m = dev.digit(Digit::Index).unwrap();
    let mut links = m.nominal_links.clone();
    links[0] = -400.0; // exo base joint far behind the hand: b1 cannot reach the track
    assert!(m.inverse(&links, 0.0, &[0.0, 0.0]).is_err());
}

fn fd_check(m: &DigitModel, links: &[f64], l2: f64, theta: &[f64]) {
    let Ok(s) = m.inverse(links, l2, theta) else { return };
    let h = 1e-6;
    let (d_theta, d_delta): (Vec<Vec<f64>>, Vec<Vec<f64>>) = match m.kind {
        DigitKind::Finger => {
            let g = forward_grad::<6>(m, links, l2, &s);
            (g.d_theta.iter().map(|r| r.to_vec()).collect(), g.d_delta.iter().map(|r| r.to_vec()).collect())
        }
        DigitKind::Thumb => {
            let g = forward_grad::<8>(m, links, l2, &s);
            (g.d_theta.iter().map(|r| r.to_vec()).collect(), g.d_delta.iter().map(|r| r.to_vec()).collect())
        }
    };
    for i in 0..links.len() {
        let mut lp = links.to_vec();
        let mut lm = links.to_vec();
        lp[i] += h;
        lm[i] -= h;
        let fp = m.forward(&lp, l2, &s);
        let fm = m.forward(&lm, l2, &s);
        if !(fp.closed && fm.closed) {
            continue;
        }
        for j in 0..m.kind.n_joints() {
            let fd = (fp.theta[j] - fm.theta[j]) / (2.0 * h);
            assert!(
                (fd - d_theta[j][i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "{} dθ{j}/dlink{i}: ad {} fd {fd}",
                m.digit,
                d_theta[j][i]
            );
        }
        for j in 0..2 {
            let fd = (fp.delta_hat[j] - fm.delta_hat[j]) / (2.0 * h);
            assert!(
                (fd - d_delta[j][i]).abs() < 1e-6 * (1.0 + fd.abs()),
                "{} dδ{j}/dlink{i}: ad {} fd {fd}",
                m.digit,
                d_delta[j][i]
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn derivatives_match_central_differences(
        u in proptest::collection::vec(0.0f64..1.0, 3),
        dl in proptest::collection::vec(-2.0f64..2.0, 8),
        which in 0usize..2,
    ) {
        let dev = twin_device();
        let m = dev.digit([Digit::Index, Digit::Thumb][which]).unwrap();
        let theta: Vec<f64> = m.rom.iter().zip(&u).map(|(&(lo, hi), t)| lo + (hi - lo) * t).collect();
        let links: Vec<f64> = m.nominal_links.iter().zip(&dl).map(|(l, d)| l + d).collect();
        fd_check(m, &links, 35.0, &theta);
    }
}

#[test]
fn every_pose_in_range_reads_inside_the_mechanical_range() {
    let dev = twin_device();
    for m in dev.digits.values() {
        for theta in rom_grid(m, 15) {
            let s = m.inverse(&m.nominal_links, nominal_l2(m), &theta).unwrap().to_vec(m.kind);
            for (k, v) in s.iter().enumerate() {
                assert!(m.sensor_in_range(k, *v), "{} {} = {:.1}° at {theta:?}", m.digit, m.sensors[k], v.to_degrees());
            }
        }
        // A reading 90° past the upper end stop is outside.
        let (_, hi) = m.sensor_range[0];
        assert!(!m.sensor_in_range(0, hi + 1.5));
    }
    // The thumb's δ2' range crosses ±180°: −170° and +170° (= −190°) are both inside.
    let t = dev.digit(Digit::Thumb).unwrap();
    assert!(t.sensor_in_range(4, (-170f64).to_radians()) && t.sensor_in_range(4, 170f64.to_radians()));
    assert!(!t.sensor_in_range(4, 0.0));
}

/// The digits sort by name, so maps keyed by `Digit` keep the order (and the output bytes)
/// the name-keyed maps had; the names round-trip through text and serde unchanged.
#[test]
fn digit_names_order_and_serde_match_the_strings() {
    let names: Vec<&str> = Digit::ALL.iter().map(|d| d.as_str()).collect();
    assert_eq!(names, ["index", "middle", "thumb"]);
    let mut sorted = names.clone();
    sorted.sort();
    assert_eq!(names, sorted);
    for d in Digit::ALL {
        assert_eq!(d.to_string(), d.as_str());
        assert_eq!(d.as_str().parse::<Digit>(), Ok(d));
        assert_eq!(serde_json::to_string(&d).unwrap(), format!("\"{d}\""));
    }
    assert_eq!(Digit::Thumb.kind(), DigitKind::Thumb);
    assert_eq!((Digit::Index.kind(), Digit::Middle.kind()), (DigitKind::Finger, DigitKind::Finger));
    let e = "pinky".parse::<Digit>().unwrap_err().to_string();
    assert!(e.contains("'pinky'") && e.contains("index, middle, thumb"), "{e}");
    assert!("Index".parse::<Digit>().is_err(), "names are lowercase, as in the files");
    // As map keys: the same JSON as a map keyed by the names, and back.
    let typed: std::collections::BTreeMap<Digit, u32> =
        Digit::ALL.iter().zip([3, 1, 2]).map(|(d, v)| (*d, v)).collect();
    let named: std::collections::BTreeMap<String, u32> = typed.iter().map(|(d, v)| (d.to_string(), *v)).collect();
    let text = serde_json::to_string_pretty(&typed).unwrap();
    assert_eq!(text, serde_json::to_string_pretty(&named).unwrap());
    assert_eq!(serde_json::from_str::<std::collections::BTreeMap<Digit, u32>>(&text).unwrap(), typed);
}

/// The fingertip is the end of the joint chain: segment k starts where segment k − 1 ends,
/// is L_k long and points along φ_k = φ(k−1) − θk (φ0 = ψ0, a finger's DIP k_dip·θ2); the
/// skeleton ends on it to the bit.
#[test]
fn the_fingertip_ends_the_joint_chain() {
    let dev = twin_device();
    let segments = [41.0, 24.0, 17.5];
    for m in dev.digits.values() {
        for theta in rom_grid(m, 7) {
            let theta = [theta[0], theta[1], theta.get(2).copied().unwrap_or(0.0)];
            let dip = match m.kind {
                DigitKind::Finger => m.k_dip * theta[1],
                DigitKind::Thumb => theta[2],
            };
            let (mut phi, mut p) = (m.psi0, V2::new(0.0, 0.0));
            let mut joints = vec![p];
            for (l, t) in segments.iter().zip([theta[0], theta[1], dip]) {
                phi -= t;
                p = V2::new(p.x + l * phi.cos(), p.y + l * phi.sin());
                joints.push(p);
            }
            let tip = m.fingertip(&theta, &segments);
            assert!(
                (tip.x - p.x).abs() < 1e-12 && (tip.y - p.y).abs() < 1e-12,
                "{} {theta:?}: {tip:?} vs {p:?}",
                m.digit
            );
            let sk = m.skeleton(&theta, &segments);
            assert_eq!((sk[3].x.to_bits(), sk[3].y.to_bits()), (tip.x.to_bits(), tip.y.to_bits()));
            for (a, b) in sk.iter().zip(&joints) {
                assert!((a.x - b.x).abs() < 1e-12 && (a.y - b.y).abs() < 1e-12, "{} {theta:?}", m.digit);
            }
            let from_u = tip_from_directions(&m.segment_angles(&theta).map(crate::geometry::e), &segments);
            assert_eq!((from_u.x.to_bits(), from_u.y.to_bits()), (tip.x.to_bits(), tip.y.to_bits()));
        }
    }
}

/// ∂tip/∂links of [`jacobian::fingertip_grad`] (through the joints and L1 = x2) against
/// central differences of the forward model and the fingertip, to 1e-6 relative.
fn tip_fd_check<const N: usize>(m: &DigitModel, links: &[f64], l2: f64, theta: &[f64]) {
    let Ok(s) = m.inverse(links, l2, theta) else { return };
    let l23 = [24.0, 17.5];
    let g = jacobian::fingertip_grad::<N>(m, links, l2, l23, &s);
    let tip_at = |x: &[f64]| {
        let f = m.forward(x, l2, &s);
        (m.fingertip(&f.theta, &[x[2], l23[0], l23[1]]), f.closed)
    };
    let (t0, closed) = tip_at(links);
    assert_eq!(closed, g.closed);
    // The dual solve's real part is the real solve to rounding.
    assert!((t0.x - g.tip.x).abs() < 1e-12 && (t0.y - g.tip.y).abs() < 1e-12, "value: {t0:?} vs {:?}", g.tip);
    let h = 1e-6;
    for i in 0..N {
        let (mut lp, mut lm) = (links.to_vec(), links.to_vec());
        lp[i] += h;
        lm[i] -= h;
        let ((tp, cp), (tm, cm)) = (tip_at(&lp), tip_at(&lm));
        if !(cp && cm) {
            continue;
        }
        for (a, fd) in [(tp.x - tm.x) / (2.0 * h), (tp.y - tm.y) / (2.0 * h)].into_iter().enumerate() {
            let ad = g.d_tip[a][i];
            assert!((fd - ad).abs() < 1e-6 * (1.0 + fd.abs()), "{} dtip{a}/dlink{i}: ad {ad} fd {fd}", m.digit);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(100))]
    #[test]
    fn fingertip_derivatives_match_central_differences(
        u in proptest::collection::vec(0.0f64..1.0, 3),
        dl in proptest::collection::vec(-2.0f64..2.0, 8),
        which in 0usize..2,
    ) {
        let dev = twin_device();
        let m = dev.digit([Digit::Index, Digit::Thumb][which]).unwrap();
        let theta: Vec<f64> = m.rom.iter().zip(&u).map(|(&(lo, hi), t)| lo + (hi - lo) * t).collect();
        let links: Vec<f64> = m.nominal_links.iter().zip(&dl).map(|(l, d)| l + d).collect();
        match m.kind {
            DigitKind::Finger => tip_fd_check::<6>(m, &links, 35.0, &theta),
            DigitKind::Thumb => tip_fd_check::<8>(m, &links, 35.0, &theta),
        }
    }
}
