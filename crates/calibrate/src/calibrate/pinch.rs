//! Beyond the paper (docs/protocol.md §3.3): the thumb–index pinch as a candidate
//! calibration phase, the one that ties two digits together. This file owns the pinch's rows,
//! its planned holds and its information; the single-digit candidates are in
//! [`super::extended`].
//!
//! **Rows.** With each digit's exo base frame from the device file (`O`, `R`,
//! [`BaseFrame`]), the fingertip of a digit in the device frame is `P(x) = O + R·(tip(x) − v1, 0)`,
//! `tip = x2·e(φ1) + L2·e(φ2) + L3·e(φ3)` from the forward model's joints (docs/model.md §2.5;
//! the calibrated x2 is L1, L2 and L3 are not calibrated). A pinch sample gives three rows
//! \[mm\], `r = P_index(p) − P_thumb(q)`, zero when the tips coincide, so the rows depend on
//! both digits' links z = (p, q) (6 + 8). They enter the stacked problem in radian
//! equivalents, `κ·sqrt(w/N)·r`, κ = `reference_sd_deg` / `contact_sd_mm` (docs/twin.md
//! §5.8.1: a row at its contact error weighs as a paper reference term at its reference error).
//!
//! **Planned holds** ([`planned_holds`]): at the paper calibration, for each index MCP of
//! `[extended.pinch] index_mcp_deg` (thumb CMC at ψ0), the index PIP and the thumb MCP and IP
//! where the model's tips coincide (Newton), then the readings by the inverse model; each
//! hold `hold_s·rate_hz` samples.
//!
//! **Information** ([`design_pinch`]), with `c = w·κ²/N` and `G_s = ∂r_s/∂z` (3 × 14):
//! `A = blockdiag(A_index, A_thumb) + c·Σ G_sᵀG_s` (the paper phases' shares from the
//! recordings, [`super::extended::paper_information`]), and `B` likewise plus, with
//! `U(b) = c·Σ_s G_sᵀ b_s` the gradient a constant bias `b` of the rows moves:
//! - noise, white: `c²·σ_n²·Σ G_sᵀG_s` (`noise_sd_mm`, or the rows' mean square if larger);
//! - contact offset, one per hold h: `σ_c²·Σ_axes U_h(e_a)U_h(e_a)ᵀ` (`contact_sd_mm`);
//! - the measured thumb base origin: `σ_O²·Σ_a U(e_a)U(e_a)ᵀ` (`base_origin_sd_mm`);
//! - the measured thumb plane orientation, a small turn ω about O_t, which moves `r` by
//!   `−ω × (P_t − O_t)`: `σ_R²·Σ_a U(e_a × m)U(e_a × m)ᵀ` (`base_rotation_sd_deg`);
//! - each digit's exo base off in its plane (bases not rigid, slippage): `σ_d²·U(R_d e_k)U(R_d e_k)ᵀ`,
//!   k = 1, 2, each digit (`digit_base_sd_mm`);
//! - each uncalibrated segment length L (index L2, L3; thumb L2, L3) off by `f·L`:
//!   `(f·L)²·U(∂r/∂L)U(∂r/∂L)ᵀ` (`segment_sd_fraction`; ∂r/∂L by central differences, the
//!   thumb's L2 through its loop too).
//!
//! Reported per digit, as for the other candidates (a [`PhaseDesign`] named `pinch`): the
//! standard error `sqrt(vᵀ A⁻¹BA⁻¹ v)` along the digit's paper free direction v (zero in the
//! other digit's links), **without any prior**, and σ_min = `sqrt(λ_min(S))`, S the Schur
//! complement of the other digit's block in A: the information on the digit's links that
//! the other digit's links cannot take up. Without a pinch S is the digit's paper A, so the
//! numbers compare with the single-digit candidates'.

use super::diagnostics::{self, Unmodelled};
use super::extended::{paper_information, DigitDesign, PhaseDesign};
use crate::calibration::CorrelatedPair;
use crate::model::frames::BaseFrame;
use crate::model::jacobian::fingertip_grad;
use crate::model::{Digit, DigitModel, Sensors};
use crate::protocol::CalibrationData;
use crate::settings::ExtendedSettings;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// One digit's side of the pinch: its model and paper recordings, its paper calibration, the
/// segment lengths its tip needs beyond the calibrated x2, and its exo base frame.
#[derive(Clone, Copy, Debug)]
pub struct PinchSide<'a> {
    pub model: &'a DigitModel,
    /// The paper's two phases (the information they give, §3).
    pub data: &'a CalibrationData,
    /// The paper calibration the design is planned at \[mm\].
    pub x_hat: &'a [f64],
    /// The thumb's segment-2 length that places J3 (ignored for a finger) \[mm\].
    pub l2: f64,
    /// (L2, L3) of the tip \[mm\] (the thumb's L2 is `l2`).
    pub tip_segments: [f64; 2],
    pub frame: BaseFrame,
}

impl PinchSide<'_> {
    fn segments(&self, x: &[f64]) -> [f64; 3] {
        [x[2], self.tip_segments[0], self.tip_segments[1]]
    }

    /// The tip in the device frame at modelled joints θ \[mm\] (no sensors: for planning).
    fn tip_at_joints(&self, theta: &[f64; 3]) -> Vector3<f64> {
        let t = self.model.fingertip(theta, &self.segments(self.x_hat));
        self.frame.point([t.x, t.y], [self.x_hat[0], self.x_hat[1]])
    }
}

/// The tip of a digit in the device frame at links `x` from readings `s`, its gradient
/// with respect to the links (3 × n, row-major per axis) and whether the linkage closed:
/// the model's fingertip and its derivative ([`fingertip_grad`], L1 = x2) placed by the
/// base frame, `P = O + R·(tip − v1, 0)` with v1 = (x1, y1).
fn tip<const N: usize>(
    model: &DigitModel,
    x: &[f64],
    l2: f64,
    seg23: [f64; 2],
    frame: &BaseFrame,
    s: &Sensors,
) -> (Vector3<f64>, [[f64; N]; 3], bool) {
    let tg = fingertip_grad::<N>(model, x, l2, seg23, s);
    let mut dplane = tg.d_tip;
    // − v1: x1, y1 are links 0 and 1.
    dplane[0][0] -= 1.0;
    dplane[1][1] -= 1.0;
    let p = frame.point([tg.tip.x, tg.tip.y], [x[0], x[1]]);
    let (cx, cy) = (frame.rotation.column(0), frame.rotation.column(1));
    let mut g = [[0.0; N]; 3];
    for r in 0..3 {
        for c in 0..N {
            g[r][c] = cx[r] * dplane[0][c] + cy[r] * dplane[1][c];
        }
    }
    (p, g, tg.closed)
}

/// One pinch sample: the index's and the thumb's readings at the same instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinchSample {
    pub index: Sensors,
    pub thumb: Sensors,
}

/// The pinch rows of a sample at links (p, q): `r = P_index − P_thumb` \[mm\], `∂r/∂(p, q)`
/// (3 × 14) and whether both linkages closed.
pub fn pinch_rows(
    index: &PinchSide<'_>,
    thumb: &PinchSide<'_>,
    p: &[f64],
    q: &[f64],
    s: &PinchSample,
) -> (Vector3<f64>, DMatrix<f64>, bool) {
    let (pi, gi, ci) = tip::<6>(index.model, p, index.l2, index.tip_segments, &index.frame, &s.index);
    let (pt, gt, ct) = tip::<8>(thumb.model, q, thumb.l2, thumb.tip_segments, &thumb.frame, &s.thumb);
    let mut g = DMatrix::zeros(3, 14);
    for r in 0..3 {
        for c in 0..6 {
            g[(r, c)] = gi[r][c];
        }
        for c in 0..8 {
            g[(r, 6 + c)] = -gt[r][c];
        }
    }
    (pi - pt, g, ci && ct)
}

/// The planned holds (module documentation): per index MCP of the settings, the samples of
/// the hold, or `None` where the model's tips cannot meet or the linkage cannot close there.
pub fn planned_holds(
    index: &PinchSide<'_>,
    thumb: &PinchSide<'_>,
    s: &ExtendedSettings,
) -> Vec<Option<Vec<PinchSample>>> {
    let n = (s.pinch.hold_s * s.rate_hz).round().max(1.0) as usize;
    s.pinch
        .index_mcp_deg
        .iter()
        .map(|mcp| {
            let (ti, tt) = meeting_pose(index, thumb, mcp.to_radians())?;
            let si = index.model.inverse(index.x_hat, index.l2, &ti[..2]).ok()?;
            let st = thumb.model.inverse(thumb.x_hat, thumb.l2, &tt).ok()?;
            Some(vec![PinchSample { index: si, thumb: st }; n])
        })
        .collect()
}

/// The joints (index, thumb) where the model's tips at the paper calibration coincide with
/// the index MCP at `mcp` and the thumb CMC at ψ0: Newton's method on (index PIP, thumb MCP,
/// thumb IP) from a few flexed starts; `None` unless it converges (|r| < 1e-9 mm) inside
/// \[−10°, 130°\].
fn meeting_pose(index: &PinchSide<'_>, thumb: &PinchSide<'_>, mcp: f64) -> Option<([f64; 3], [f64; 3])> {
    let rad = f64::to_radians;
    let joints = |u: &Vector3<f64>| ([mcp, u[0], 0.0], [thumb.model.psi0, u[1], u[2]]);
    let residual = |u: &Vector3<f64>| {
        let (ti, tt) = joints(u);
        index.tip_at_joints(&ti) - thumb.tip_at_joints(&tt)
    };
    for start in [[60.0, 20.0, 20.0], [90.0, 30.0, 50.0], [100.0, 10.0, 80.0]] {
        let mut u = Vector3::new(rad(start[0]), rad(start[1]), rad(start[2]));
        for _ in 0..100 {
            let r = residual(&u);
            if !r.iter().all(|v| v.is_finite()) {
                break;
            }
            if r.norm() < 1e-9 {
                if u.iter().all(|v| *v >= rad(-10.0) && *v <= rad(130.0)) {
                    return Some(joints(&u));
                }
                break;
            }
            let h = 1e-6;
            let mut j = Matrix3::zeros();
            for c in 0..3 {
                let (mut up, mut dn) = (u, u);
                up[c] += h;
                dn[c] -= h;
                j.set_column(c, &((residual(&up) - residual(&dn)) / (2.0 * h)));
            }
            let Some(mut step) = j.lu().solve(&(-r)) else { break };
            let n = step.norm();
            if !n.is_finite() {
                break;
            }
            if n > 0.2 {
                step *= 0.2 / n;
            }
            u += step;
        }
    }
    None
}

/// The pinch's share `(A, B)` of the stacked information at (p, q) (14 × 14, module
/// documentation) from its holds, weight `w`.
pub fn pinch_information(
    index: &PinchSide<'_>,
    thumb: &PinchSide<'_>,
    holds: &[Vec<PinchSample>],
    w: f64,
    s: &ExtendedSettings,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let ps = &s.pinch;
    let (p, q) = (index.x_hat, thumb.x_hat);
    let mut a = DMatrix::<f64>::zeros(14, 14);
    let mut b = DMatrix::<f64>::zeros(14, 14);
    let ns: usize = holds.iter().map(Vec::len).sum();
    if ns == 0 {
        return (a, b);
    }
    let kappa = s.reference_sd_deg.to_radians() / ps.contact_sd_mm;
    let c = w * kappa * kappa / ns as f64;
    // Row biases whose effect is common to all holds: origin (3), rotation (3), digit bases
    // (2 + 2), segment lengths (4), each with its sd; their U accumulate over every sample.
    let axes = [Vector3::x(), Vector3::y(), Vector3::z()];
    let rot_sd = ps.base_rotation_sd_deg.to_radians();
    let seg = [
        (0, 0, ps.segment_sd_fraction * index.tip_segments[0]),
        (0, 1, ps.segment_sd_fraction * index.tip_segments[1]),
        (1, 0, ps.segment_sd_fraction * thumb.tip_segments[0]),
        (1, 1, ps.segment_sd_fraction * thumb.tip_segments[1]),
    ];
    let repeat = |sd: f64, k: usize| std::iter::repeat_n(sd, k);
    let mut common: Vec<(f64, DVector<f64>)> = repeat(ps.base_origin_sd_mm, 3)
        .chain(repeat(rot_sd, 3))
        .chain(repeat(ps.digit_base_sd_mm, 4))
        .chain(seg.iter().map(|s| s.2))
        .map(|sd| (sd, DVector::zeros(14)))
        .collect();
    let mut gtg = DMatrix::<f64>::zeros(14, 14);
    let mut sq = 0.0;
    let mut used = 0usize;
    for hold in holds {
        let mut uh: Vec<DVector<f64>> = vec![DVector::zeros(14); 3];
        for smp in hold {
            let (r, g, closed) = pinch_rows(index, thumb, p, q, smp);
            if !closed || !r.iter().all(|v| v.is_finite()) || !g.iter().all(|v| v.is_finite()) {
                continue;
            }
            used += 1;
            sq += r.norm_squared();
            gtg += g.transpose() * &g;
            let gt = g.transpose();
            for (k, ax) in axes.iter().enumerate() {
                uh[k] += &gt * DVector::from_column_slice(ax.as_slice());
            }
            let (pt, _, _) = tip::<8>(thumb.model, q, thumb.l2, thumb.tip_segments, &thumb.frame, &smp.thumb);
            let m = pt - thumb.frame.origin_mm;
            let mut biases: Vec<Vector3<f64>> = axes.to_vec();
            biases.extend(axes.iter().map(|e| -e.cross(&m)));
            for (side, sign) in [(index, 1.0), (thumb, -1.0)] {
                for k in 0..2 {
                    biases.push(side.frame.rotation.column(k).into_owned() * sign);
                }
            }
            for (d, k, _) in &seg {
                biases.push(segment_derivative(index, thumb, *d, *k, smp));
            }
            for ((_, u), bias) in common.iter_mut().zip(&biases) {
                *u += &gt * DVector::from_column_slice(bias.as_slice());
            }
        }
        for u in &uh {
            let u = u * c;
            b += &u * u.transpose() * (ps.contact_sd_mm * ps.contact_sd_mm);
        }
    }
    a += &gtg * c;
    let ms = if used > 0 { sq / (3 * used) as f64 } else { 0.0 };
    let s2 = ms.max(ps.noise_sd_mm * ps.noise_sd_mm);
    b += &gtg * (c * c * s2);
    for (sd, u) in &common {
        let u = u * c;
        b += &u * u.transpose() * (sd * sd);
    }
    (a, b)
}

/// `∂r/∂L` of one uncalibrated segment length (digit 0 index, 1 thumb; k 0 = L2, 1 = L3) at
/// the paper calibration, by central differences (h = 1e-4 mm); the thumb's L2 moves its
/// loop's J3 too.
fn segment_derivative(
    index: &PinchSide<'_>,
    thumb: &PinchSide<'_>,
    digit: usize,
    k: usize,
    s: &PinchSample,
) -> Vector3<f64> {
    let h = 1e-4;
    let at = |d: f64| {
        let (mut i, mut t) = (*index, *thumb);
        let side = if digit == 0 { &mut i } else { &mut t };
        side.tip_segments[k] += d;
        if digit == 1 && k == 0 {
            side.l2 += d;
        }
        pinch_rows(&i, &t, index.x_hat, thumb.x_hat, s).0
    };
    (at(h) - at(-h)) / (2.0 * h)
}

/// The pinch's design (module documentation): adds a [`PhaseDesign`] named `pinch` to the
/// index's and the thumb's designs, whose free directions it reads.
pub fn design_pinch(
    designs: (&mut DigitDesign, &mut DigitDesign),
    index: &PinchSide<'_>,
    thumb: &PinchSide<'_>,
    u: &Unmodelled,
    s: &ExtendedSettings,
) {
    let (ai, bi) = paper_information(index.model, index.data, index.x_hat, index.l2, u);
    let (at, bt) = paper_information(thumb.model, thumb.data, thumb.x_hat, thumb.l2, u);
    let planned = planned_holds(index, thumb, s);
    let not_closed: usize =
        planned.iter().filter(|h| h.is_none()).map(|_| (s.pinch.hold_s * s.rate_hz).round() as usize).sum();
    let holds: Vec<Vec<PinchSample>> = planned.into_iter().flatten().collect();
    let (ap, bp) = pinch_information(index, thumb, &holds, 1.0, s);
    let a = block_diagonal(&ai, &at) + ap;
    let b = block_diagonal(&bi, &bt) + bp;
    let samples = holds.iter().map(Vec::len).sum();
    let cov = diagnostics::covariance(a.clone(), &b);
    let names: Vec<String> = [(Digit::Index, index.model), (Digit::Thumb, thumb.model)]
        .iter()
        .flat_map(|(d, m)| m.kind.link_names().iter().map(move |n| format!("{d} {n}")))
        .collect();
    for (k, d) in [designs.0, designs.1].into_iter().enumerate() {
        let (off, n) = if k == 0 { (0, 6) } else { (6, 8) };
        let mut v = DVector::<f64>::zeros(14);
        v.rows_mut(off, n).copy_from(&DVector::from_vec(d.free_direction_vector.clone()));
        let own = if k == 0 { "index " } else { "thumb " };
        let mut pairs = Vec::new();
        if let Some(c) = &cov {
            for i in off..off + n {
                for j in 0..14 {
                    if (off..off + n).contains(&j) && j <= i {
                        continue;
                    }
                    let den = (c[(i, i)] * c[(j, j)]).sqrt();
                    if den > 0.0 && (c[(i, j)] / den).abs() > 0.95 {
                        let name =
                            |x: usize| names[x].strip_prefix(own).map(str::to_string).unwrap_or(names[x].clone());
                        pairs.push(CorrelatedPair { a: name(i), b: name(j), correlation: c[(i, j)] / den });
                    }
                }
            }
        }
        d.designs.push(PhaseDesign {
            phases: "pinch".into(),
            min_singular_value: schur_min_singular_value(&a, off, n),
            free_direction_se_mm: cov.as_ref().map(|c| (v.transpose() * c * &v)[(0, 0)].max(0.0).sqrt()),
            standard_errors_mm: cov.as_ref().map(|c| (off..off + n).map(|i| c[(i, i)].max(0.0).sqrt()).collect()),
            correlated_pairs: pairs,
            samples,
            not_closed,
        });
    }
}

fn block_diagonal(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let (n, m) = (a.nrows(), b.nrows());
    let mut out = DMatrix::zeros(n + m, n + m);
    out.view_mut((0, 0), (n, n)).copy_from(a);
    out.view_mut((n, n), (m, m)).copy_from(b);
    out
}

/// `sqrt(λ_min)` of the Schur complement of the other block in `a` for the block at
/// `off..off + n` (the other block pseudo-inverted: a direction it lacks takes nothing up).
pub fn schur_min_singular_value(a: &DMatrix<f64>, off: usize, n: usize) -> f64 {
    let all = a.nrows();
    let other: Vec<usize> = (0..all).filter(|i| !(off..off + n).contains(i)).collect();
    let own: Vec<usize> = (off..off + n).collect();
    let pick = |rows: &[usize], cols: &[usize]| DMatrix::from_fn(rows.len(), cols.len(), |i, j| a[(rows[i], cols[j])]);
    let (aoo, aox, axx) = (pick(&own, &own), pick(&own, &other), pick(&other, &other));
    let s = if other.is_empty() {
        aoo
    } else {
        let tol = 1e-12 * axx.abs().max();
        match axx.clone().pseudo_inverse(tol) {
            Ok(pinv) => &aoo - &aox * pinv * aox.transpose(),
            Err(_) => return f64::NAN,
        }
    };
    let s = (&s + s.transpose()) * 0.5;
    s.symmetric_eigen().eigenvalues.iter().copied().fold(f64::INFINITY, f64::min).max(0.0).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::extended::design_digit;
    use crate::calibrate::synthetic::{protocol, Perturbation, ProtocolShape};
    use crate::device::Device;
    use exocal_testkit::twin_device;

    /// The twin device's two sides at the nominal links, with noise-free paper phases.
    fn sides(dev: &Device) -> Vec<(CalibrationData, f64, [f64; 2])> {
        [Digit::Index, Digit::Thumb]
            .iter()
            .map(|d| {
                let m = dev.digit(*d).unwrap();
                let l2 = m.nominal_segments[1];
                let shape = ProtocolShape::for_kind(m.kind);
                let pert = Perturbation { noise_rad: 0.15f64.to_radians(), seed: 5, ..Perturbation::default() };
                let data = protocol(m, &m.nominal_links, l2, &shape, &pert).unwrap();
                (data, l2, [m.nominal_segments[1], m.nominal_segments[2]])
            })
            .collect()
    }

    fn side<'a>(dev: &'a Device, d: Digit, inp: &'a (CalibrationData, f64, [f64; 2])) -> PinchSide<'a> {
        let m = dev.digit(d).unwrap();
        PinchSide {
            model: m,
            data: &inp.0,
            x_hat: &m.nominal_links,
            l2: inp.1,
            tip_segments: inp.2,
            frame: dev.base_frames[&d],
        }
    }

    /// Every planned hold of the twin device closes, and its tips coincide at the plan.
    #[test]
    fn the_planned_holds_meet_and_close() {
        let dev = twin_device();
        let inp = sides(&dev);
        let (i, t) = (side(&dev, Digit::Index, &inp[0]), side(&dev, Digit::Thumb, &inp[1]));
        let s = ExtendedSettings::default();
        let holds = planned_holds(&i, &t, &s);
        assert_eq!(holds.len(), s.pinch.index_mcp_deg.len());
        for h in &holds {
            let h = h.as_ref().expect("the planned hold meets and closes with the nominal links");
            let (r, _, closed) = pinch_rows(&i, &t, i.x_hat, t.x_hat, &h[0]);
            assert!(closed && r.norm() < 1e-6, "tips {} mm apart", r.norm());
        }
    }

    /// The pinch rows' Jacobian (forward-mode through both digits' loops and tips) matches
    /// central finite differences in each of the 14 links.
    #[test]
    fn the_pinch_rows_jacobian_matches_finite_differences() {
        let dev = twin_device();
        let inp = sides(&dev);
        let (i, t) = (side(&dev, Digit::Index, &inp[0]), side(&dev, Digit::Thumb, &inp[1]));
        let holds = planned_holds(&i, &t, &ExtendedSettings::default());
        let smp = holds[1].as_ref().unwrap()[0];
        let mut z: Vec<f64> = i.x_hat.iter().chain(t.x_hat).copied().collect();
        z[2] += 0.7;
        z[9] -= 0.4;
        let rows = |z: &[f64]| pinch_rows(&i, &t, &z[..6], &z[6..], &smp);
        let (_, g, closed) = rows(&z);
        assert!(closed);
        let h = 1e-5;
        for c in 0..14 {
            let (mut up, mut dn) = (z.clone(), z.clone());
            up[c] += h;
            dn[c] -= h;
            let fd = (rows(&up).0 - rows(&dn).0) / (2.0 * h);
            for r in 0..3 {
                let err = (fd[r] - g[(r, c)]).abs();
                assert!(err <= 1e-6 * (1.0 + g[(r, c)].abs()), "row {r} link {c}: AD {} vs FD {}", g[(r, c)], fd[r]);
            }
        }
    }

    /// Adding the pinch's rows cannot lose information: the stacked A minus the paper's block
    /// diagonal is positive semidefinite, and each digit's σ_min (Schur complement) is at
    /// least its paper σ_min; on the twin device it closes both free directions.
    #[test]
    fn the_pinch_adds_information_to_the_block_diagonal() {
        let dev = twin_device();
        let inp = sides(&dev);
        let (i, t) = (side(&dev, Digit::Index, &inp[0]), side(&dev, Digit::Thumb, &inp[1]));
        let s = ExtendedSettings::default();
        let holds: Vec<_> = planned_holds(&i, &t, &s).into_iter().flatten().collect();
        let (ap, _) = pinch_information(&i, &t, &holds, 1.0, &s);
        let lmin = ap.clone().symmetric_eigen().eigenvalues.min();
        assert!(lmin >= -1e-12 * ap.abs().max(), "pinch information not PSD: λ_min {lmin}");
        let un = Unmodelled::NONE;
        let (ai, _) = paper_information(i.model, i.data, i.x_hat, i.l2, &un);
        let (at, _) = paper_information(t.model, t.data, t.x_hat, t.l2, &un);
        let bd = block_diagonal(&ai, &at);
        let stacked = &bd + &ap;
        for (off, n, paper) in [(0, 6, &ai), (6, 8, &at)] {
            let without = schur_min_singular_value(&bd, off, n);
            let own = paper.clone().symmetric_eigen().eigenvalues.min().max(0.0).sqrt();
            assert!((without - own).abs() <= 1e-9 * own.max(1e-300) + 1e-15, "block diagonal: Schur = own block");
            let with = schur_min_singular_value(&stacked, off, n);
            assert!(with >= without * (1.0 - 1e-9), "digit at {off}: σ_min {with} < {without}");
        }
        let mut di = design_digit(i.model, i.data, i.x_hat, i.l2, &un, &s);
        let mut dt = design_digit(t.model, t.data, t.x_hat, t.l2, &un, &s);
        design_pinch((&mut di, &mut dt), &i, &t, &un, &s);
        for d in [&di, &dt] {
            let paper = &d.designs[0];
            let pinch = d.designs.iter().find(|p| p.phases == "pinch").expect("pinch design");
            assert_eq!((pinch.samples, pinch.not_closed), (600, 0), "{}", d.digit);
            assert!(pinch.min_singular_value > paper.min_singular_value, "{}", d.digit);
            assert!(pinch.free_direction_se_mm.is_some_and(f64::is_finite), "{}", d.digit);
        }
    }

    /// Why the planned pinch cannot close the thumb's free direction: with the CMC at its flat
    /// angle the metacarpal lies along the thumb plane's X (φ1 = ψ0 − θ1 = 0), so moving v1 and
    /// lengthening the metacarpal together (x1 + x2, the paper's free direction) leaves the
    /// tip where it is relative to the exo base, and the rows do not change; the index's free
    /// direction (x2 − x3, the PIP flexed) they do see.
    #[test]
    fn the_planned_pinch_does_not_see_the_thumbs_free_direction() {
        let dev = twin_device();
        let inp = sides(&dev);
        let (i, t) = (side(&dev, Digit::Index, &inp[0]), side(&dev, Digit::Thumb, &inp[1]));
        let holds = planned_holds(&i, &t, &ExtendedSettings::default());
        let smp = holds[0].as_ref().unwrap()[0];
        let (_, g, _) = pinch_rows(&i, &t, i.x_hat, t.x_hat, &smp);
        let along = |v: &[(usize, f64)]| {
            let mut d = DVector::<f64>::zeros(14);
            for (k, c) in v {
                d[*k] = *c;
            }
            (&g * d).norm()
        };
        let thumb_free = along(&[(6, 1.0), (8, 1.0)]);
        let index_free = along(&[(2, 1.0), (4, -1.0)]);
        assert!(thumb_free < 1e-6, "thumb x1 + x2 moves the rows by {thumb_free} mm/mm");
        assert!(index_free > 0.1, "index x2 − x3 moves the rows by {index_free} mm/mm");
    }
}
