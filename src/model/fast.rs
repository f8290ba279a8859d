//! The forward model's hot path for the calibration and the weight search: the same
//! values as [`DigitModel::forward`](super::DigitModel::forward) and the same derivatives
//! as [`forward_grad`](super::jacobian::forward_grad) (the test oracle), with the chain
//! rule written out and the work split by what it depends on.
//!
//! - Sensor-only terms ([`SamplePre`], once per sample and subject): `b1·e(α2)`, each
//!   RRRR loop's S–A distance `e = sqrt(d² + a² − 2·d·a·cos(input))`, and the middle
//!   joint R as a fixed rotation-scale of `A − S` (`R − S = (A − S)·m`, `m = (s + i·h)/e`:
//!   since `|A − S| = e` always, the circle intersection `meet(S, d, A, a)` depends on the
//!   sensor only).
//! - Link-only terms ([`Links`], once per evaluation): `|v2|`, `1/|v2|²` (thumb: `v3`).
//! - Per sample: one `sqrt` for the slide, two for loop 2's `meet` (thumb: two more for
//!   loop 3), no `sin`/`cos`, and one `atan2` per requested output: angle differences are
//!   taken as the argument of a complex product, `wrap(arg a − arg b) = arg(a·b̄)`, and
//!   the unit vectors `e(φ)` are normalised complex products, not `sin/cos` of an angle.
//!
//! Every quantity is a [`Jet`]: a value and its gradient with respect to the N links
//! (N = 0 gives the plain values: the gradient arrays vanish at compile time).

use super::{DigitKind, DigitModel, Sensors};
use std::ops::{Add, Mul, Neg, Sub};

/// A value and its gradient with respect to the links.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Jet<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

impl<const N: usize> Jet<N> {
    /// A constant (zero gradient).
    #[inline(always)]
    pub fn cst(v: f64) -> Self {
        Jet { v, d: [0.0; N] }
    }
    /// Link `i` (unit gradient; no gradient when `i ≥ N`).
    #[inline(always)]
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        if i < N {
            d[i] = 1.0;
        }
        Jet { v, d }
    }
    #[inline(always)]
    fn scale(self, k: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= k;
        }
        Jet { v: self.v * k, d }
    }
    #[inline(always)]
    fn add_c(self, k: f64) -> Self {
        Jet { v: self.v + k, d: self.d }
    }
    /// Chain rule for a scalar function with value `v` and slope `slope`.
    #[inline(always)]
    fn chain(self, v: f64, slope: f64) -> Self {
        let mut d = self.d;
        for x in &mut d {
            *x *= slope;
        }
        Jet { v, d }
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let v = self.v.sqrt();
        self.chain(v, 0.5 / v)
    }
    #[inline(always)]
    fn recip(self) -> Self {
        let v = 1.0 / self.v;
        self.chain(v, -v * v)
    }
}

impl<const N: usize> Add for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(&o.d) {
            *x += y;
        }
        Jet { v: self.v + o.v, d }
    }
}

impl<const N: usize> Sub for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for (x, y) in d.iter_mut().zip(&o.d) {
            *x -= y;
        }
        Jet { v: self.v - o.v, d }
    }
}

impl<const N: usize> Neg for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.scale(-1.0)
    }
}

impl<const N: usize> Mul for Jet<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for k in 0..N {
            d[k] = self.d[k] * o.v + o.d[k] * self.v;
        }
        Jet { v: self.v * o.v, d }
    }
}

/// `atan(x)` for `x ≥ 0` (Cephes `atan`: range reduction at tan(3π/8) and 0.66, then a
/// 4/5 rational approximation; peak relative error ≈ 2e-16).
#[inline(always)]
fn atan_pos(x: f64) -> f64 {
    const T3P8: f64 = 2.414_213_562_373_095;
    const MOREBITS: f64 = 6.123_233_995_736_766e-17;
    const P: [f64; 5] = [
        -8.750_608_600_031_904e-1,
        -1.615_753_718_733_365e1,
        -7.500_855_792_314_705e1,
        -1.228_866_684_490_136_2e2,
        -6.485_021_904_942_025e1,
    ];
    const Q: [f64; 5] = [
        2.485_846_490_142_306_4e1,
        1.650_270_098_316_988_5e2,
        4.328_810_604_912_902_5e2,
        4.853_903_996_359_137e2,
        1.945_506_571_482_614e2,
    ];
    let (y0, x, more) = if x > T3P8 {
        (std::f64::consts::FRAC_PI_2, -1.0 / x, MOREBITS)
    } else if x <= 0.66 {
        (0.0, x, 0.0)
    } else {
        (std::f64::consts::FRAC_PI_4, (x - 1.0) / (x + 1.0), 0.5 * MOREBITS)
    };
    let z = x * x;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    y0 + (x * (z * p / q) + x + more)
}

/// `atan2(y, x)` in (−π, π] (the libm result to a few ulp); zero or non-finite
/// arguments go to `f64::atan2`, so signed zeros and infinities behave as there.
#[inline(always)]
pub fn fast_atan2(y: f64, x: f64) -> f64 {
    if x == 0.0 || y == 0.0 || !(x.is_finite() && y.is_finite()) {
        return y.atan2(x);
    }
    let a = atan_pos((y / x).abs());
    match (x < 0.0, y < 0.0) {
        (false, false) => a,
        (false, true) => -a,
        (true, false) => std::f64::consts::PI - a,
        (true, true) => a - std::f64::consts::PI,
    }
}

/// `atan2(y, x)` with gradient `(x·∇y − y·∇x)/(x² + y²)`.
#[inline(always)]
fn atan2<const N: usize>(y: Jet<N>, x: Jet<N>) -> Jet<N> {
    let v = fast_atan2(y.v, x.v);
    let r = 1.0 / (x.v * x.v + y.v * y.v);
    let (a, b) = (x.v * r, y.v * r);
    let mut d = [0.0; N];
    for k in 0..N {
        d[k] = a * y.d[k] - b * x.d[k];
    }
    Jet { v, d }
}

/// A point of the digit plane as a complex number `x + i·y` of jets.
#[derive(Clone, Copy, Debug)]
struct Cx<const N: usize> {
    re: Jet<N>,
    im: Jet<N>,
}

impl<const N: usize> Cx<N> {
    #[inline(always)]
    fn new(re: Jet<N>, im: Jet<N>) -> Self {
        Cx { re, im }
    }
    #[inline(always)]
    fn conj(self) -> Self {
        Cx { re: self.re, im: -self.im }
    }
    #[inline(always)]
    fn norm2(self) -> Jet<N> {
        self.re * self.re + self.im * self.im
    }
    /// Product with a constant complex number.
    #[inline(always)]
    fn mul_c(self, c: [f64; 2]) -> Self {
        Cx { re: self.re.scale(c[0]) - self.im.scale(c[1]), im: self.re.scale(c[1]) + self.im.scale(c[0]) }
    }
    #[inline(always)]
    fn scale(self, k: Jet<N>) -> Self {
        Cx { re: self.re * k, im: self.im * k }
    }
    #[inline(always)]
    fn scale_f(self, k: f64) -> Self {
        Cx { re: self.re.scale(k), im: self.im.scale(k) }
    }
    /// The argument `atan2(im, re)` \[rad\], in (−π, π].
    #[inline(always)]
    fn arg(self) -> Jet<N> {
        atan2(self.im, self.re)
    }
    /// `self / |self|`.
    #[inline(always)]
    fn unit(self) -> Self {
        self.scale(self.norm2().sqrt().recip())
    }
}

impl<const N: usize> Add for Cx<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Cx { re: self.re + o.re, im: self.im + o.im }
    }
}

impl<const N: usize> Sub for Cx<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Cx { re: self.re - o.re, im: self.im - o.im }
    }
}

impl<const N: usize> Mul for Cx<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        Cx { re: self.re * o.re - self.im * o.im, im: self.re * o.im + self.im * o.re }
    }
}

#[inline(always)]
fn cmul(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0]]
}

/// `meet(S, d, A, a)` with `|A − S| = dist` known: `(R − S)/(A − S) = m` and the gap \[mm\]
/// (the same clamps as [`crate::geometry::meet`]).
fn middle_joint(dist: f64, r0: f64, r1: f64) -> ([f64; 2], f64) {
    let gap = if dist > r0 + r1 {
        dist - r0 - r1
    } else if dist < (r0 - r1).abs() {
        (r0 - r1).abs() - dist
    } else {
        0.0
    };
    let s = ((r0 * r0 - r1 * r1 + dist * dist) / (dist * 2.0)).clamp(-r0, r0);
    let h2 = r0 * r0 - s * s;
    let h = if h2 > 0.0 { h2.sqrt() } else { 0.0 };
    ([s / dist, h / dist], gap)
}

/// Loop S–A distance `sqrt(d² + a² − 2·d·a·cos(input))` (as in `rrrr::attachment`).
fn loop_distance(d: f64, a: f64, input: f64) -> f64 {
    (d * d + a * a - input.cos() * (2.0 * d * a)).sqrt()
}

/// What depends only on one sample's sensor readings (and the device constants).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SamplePre {
    /// `b1·e(α2)` \[mm\].
    pb: [f64; 2],
    /// Loop 2's S–A distance \[mm\].
    esa2: f64,
    /// `(R2 − P)/(A2 − P)·e(−α2)`: `arg((A2 − P)·dl1) = δ̂1`.
    dl1: [f64; 2],
    /// Finger: `(m2 − 1)·(−i)`, so `arg((A2 − P)·k2·ē2) = δ̂2`; thumb: `m2 − 1`
    /// (`R2 − A2 = (A2 − P)·k2`).
    k2: [f64; 2],
    /// Loop 3's S–A distance \[mm\] (thumb).
    esa3: f64,
    /// `(R3 − A2)/(A3 − A2)` (thumb).
    m3: [f64; 2],
    /// Gaps of the middle-joint intersections (sensor-only) \[mm\].
    gap_r: f64,
    /// Measured δ1, δ2 (or δ2') \[rad\].
    pub delta_meas: [f64; 2],
}

impl SamplePre {
    /// The sensor-only terms of sample `s`.
    pub fn new(model: &DigitModel, s: &Sensors) -> SamplePre {
        let ea = [s.alpha2.cos(), s.alpha2.sin()];
        let (d2, a2) = model.loop2;
        // |A2 − P| = esa2 > 0 for a device with d2 ≠ a2 (esa ≥ |d − a|).
        let esa2 = loop_distance(d2, a2, s.beta2);
        let (m2, gap2) = middle_joint(esa2, d2, a2);
        let dl1 = cmul(m2, [ea[0], -ea[1]]);
        let thumb = model.kind == DigitKind::Thumb;
        let k2 = if thumb { [m2[0] - 1.0, m2[1]] } else { [m2[1], 1.0 - m2[0]] };
        let (esa3, m3, gap3) = match (model.kind, model.loop3) {
            (DigitKind::Thumb, Some((d3, a3))) => {
                let e3 = loop_distance(d3, a3, s.gamma2);
                let (m3, g) = middle_joint(e3, d3, a3);
                (e3, m3, g)
            }
            _ => (0.0, [0.0; 2], 0.0),
        };
        SamplePre {
            pb: [model.b1 * ea[0], model.b1 * ea[1]],
            esa2,
            dl1,
            k2,
            esa3,
            m3,
            gap_r: gap2 + gap3,
            delta_meas: [s.delta1, s.delta2],
        }
    }
}

/// Sensor-only terms of many samples.
pub fn prepare(model: &DigitModel, samples: &[Sensors]) -> Vec<SamplePre> {
    samples.iter().map(|s| SamplePre::new(model, s)).collect()
}

/// What depends only on the links (once per evaluation), as jets.
#[derive(Clone, Copy, Debug)]
pub struct Links<const N: usize> {
    x1: Jet<N>,
    y1: Jet<N>,
    l1: Jet<N>,
    c1: Jet<N>,
    /// v2 and v3 (thumb) with `|v|`, `|v|²` and `1/|v|²`.
    v: [LinkVec<N>; 2],
    thumb: bool,
    psi0: [f64; 2],
    l2: f64,
}

#[derive(Clone, Copy, Debug)]
struct LinkVec<const N: usize> {
    conj: Cx<N>,
    norm: Jet<N>,
    norm2: Jet<N>,
    inv_norm2: Jet<N>,
}

impl<const N: usize> LinkVec<N> {
    #[inline(always)]
    fn new(x: Jet<N>, y: Jet<N>) -> Self {
        let c = Cx::new(x, y);
        let norm2 = c.norm2();
        LinkVec { conj: c.conj(), norm: norm2.sqrt(), norm2, inv_norm2: norm2.recip() }
    }
}

impl<const N: usize> Links<N> {
    /// The links `x` (6 finger, 8 thumb) seeded for gradients (N = link count) or not
    /// (N = 0); `l2` places the thumb's J3 \[mm\].
    pub fn new(model: &DigitModel, x: &[f64], l2: f64) -> Self {
        debug_assert!(N == 0 || N == x.len());
        let j = |i: usize| Jet::var(x[i], i);
        let thumb = model.kind == DigitKind::Thumb;
        let v3 = if thumb { LinkVec::new(j(6), j(7)) } else { LinkVec::new(Jet::cst(1.0), Jet::cst(0.0)) };
        Links {
            x1: j(0),
            y1: j(1),
            l1: j(2),
            c1: j(3),
            v: [LinkVec::new(j(4), j(5)), v3],
            thumb,
            psi0: [model.psi0.cos(), model.psi0.sin()],
            l2,
        }
    }
}

/// Which outputs to compute (each costs one `atan2`): θ1, θ2, θ3, δ̂1, δ̂2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Need(pub [bool; 5]);

/// One sample's outputs; an output not asked for is zero.
#[derive(Clone, Copy, Debug)]
pub struct Out<const N: usize> {
    /// θ1, θ2, θ3 \[rad\] (finger θ3 = 0).
    pub theta: [Jet<N>; 3],
    /// δ̂1, δ̂2 (finger) or δ̂2' (thumb) \[rad\].
    pub delta: [Jet<N>; 2],
    /// True when every loop closed.
    pub closed: bool,
}

/// `meet(S, r0, J, |v|)` for the attachment: `A − S` and whether the circles meet.
#[inline(always)]
fn attach<const N: usize>(dv: Cx<N>, r0: f64, v: &LinkVec<N>) -> (Cx<N>, f64) {
    let dd2 = dv.norm2();
    if dd2.v <= 1e-300 {
        return (Cx::new(Jet::cst(r0), Jet::cst(0.0)), (r0 - v.norm.v).abs());
    }
    let d = dd2.sqrt();
    let (dr, r1r) = (d.v, v.norm.v);
    let gap = if dr > r0 + r1r {
        dr - r0 - r1r
    } else if dr < (r0 - r1r).abs() {
        (r0 - r1r).abs() - dr
    } else {
        0.0
    };
    let inv_d = d.recip();
    let mut s = (dd2 - v.norm2).add_c(r0 * r0) * inv_d.scale(0.5);
    if s.v > r0 {
        s = Jet::cst(r0);
    } else if s.v < -r0 {
        s = Jet::cst(-r0);
    }
    let h2 = (s * s).scale(-1.0).add_c(r0 * r0);
    let h = if h2.v > 0.0 { h2.sqrt() } else { Jet::cst(0.0) };
    (dv.scale(inv_d) * Cx::new(s, h), gap)
}

/// `e(φ)` of the segment carrying attachment A: `(A − J)·v̄ / |v|²` when the loop
/// closed (`|A − J| = |v|`), else normalised.
#[inline(always)]
fn segment_dir<const N: usize>(a_minus_j: Cx<N>, v: &LinkVec<N>, closed: bool) -> Cx<N> {
    let q = a_minus_j * v.conj;
    if closed {
        q.scale(v.inv_norm2)
    } else {
        q.unit()
    }
}

/// The forward solve of one sample (see the module documentation).
#[inline(always)]
pub fn eval<const N: usize>(lk: &Links<N>, s: &SamplePre, need: Need) -> Out<N> {
    let zero = Jet::cst(0.0);
    let mut out = Out { theta: [zero; 3], delta: [zero; 2], closed: true };
    // Loop 1 (RRPR): φ1 = arg(P) − atan2(c1, d1) = arg(P·(d1 − i·c1)).
    let p = Cx::new(lk.x1.add_c(s.pb[0]), lk.y1.add_c(s.pb[1]));
    let w2 = p.norm2();
    let d1sq = w2 - lk.c1 * lk.c1;
    let closed1 = d1sq.v > 0.0;
    let mut gap = if closed1 { 0.0 } else { lk.c1.v - w2.v.sqrt() };
    let d1 = if closed1 { d1sq.sqrt() } else { zero };
    let q = p * Cx::new(d1, -lk.c1);
    // |q| = |P|·sqrt(d1² + c1²) = |P|² when closed.
    let e1 = if closed1 { q.scale(w2.recip()) } else { q.unit() };
    if need.0[0] {
        out.theta[0] = q.conj().mul_c(lk.psi0).arg();
    }
    // Loop 2 (RRRR) from P to A2 on segment 2.
    let j2 = e1.scale(lk.l1);
    let (ap, gap_a) = attach(j2 - p, s.esa2, &lk.v[0]);
    gap += gap_a + s.gap_r;
    let e2 = segment_dir(p + ap - j2, &lk.v[0], gap_a == 0.0);
    if need.0[1] {
        out.theta[1] = (e1 * e2.conj()).arg();
    }
    if need.0[3] {
        out.delta[0] = ap.mul_c(s.dl1).arg();
    }
    if lk.thumb {
        // Loop 3 (RRRR) from A2 to A3 on segment 3.
        let a2 = p + ap;
        let j3 = j2 + e2.scale_f(lk.l2);
        let (a3a2, gap3) = attach(j3 - a2, s.esa3, &lk.v[1]);
        gap += gap3;
        if need.0[2] {
            let e3 = segment_dir(a2 + a3a2 - j3, &lk.v[1], gap3 == 0.0);
            out.theta[2] = (e2 * e3.conj()).arg();
        }
        if need.0[4] {
            // δ̂2' = arg(R3 − A2) − arg(R2 − A2).
            out.delta[1] = (a3a2.mul_c(s.m3) * ap.mul_c(s.k2).conj()).arg();
        }
    } else if need.0[4] {
        // δ̂2 = arg(R2 − A2) − φ2 − π/2.
        out.delta[1] = (ap.mul_c(s.k2) * e2.conj()).arg();
    }
    out.closed = gap == 0.0;
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::jacobian::forward_grad;
    use crate::model::tests::twin_device;
    use proptest::prelude::*;

    /// 1e-10 relative: the two paths round differently, and over random poses the worst
    /// disagreement seen was 1.8e-12 (two proptest runs failed a 1e-12 bound by that much).
    fn close(a: f64, b: f64, scale: f64) -> bool {
        (a - b).abs() <= 1e-10 * scale.max(1.0)
    }

    fn check<const N: usize>(m: &DigitModel, links: &[f64], l2: f64, s: &Sensors) -> Result<(), TestCaseError> {
        let want = forward_grad::<N>(m, links, l2, s);
        let lk = Links::<N>::new(m, links, l2);
        let got = eval(&lk, &SamplePre::new(m, s), Need([true; 5]));
        let val = eval(&Links::<0>::new(m, links, l2), &SamplePre::new(m, s), Need([true; 5]));
        prop_assert_eq!(got.closed, want.value.closed);
        let n_theta = m.kind.n_joints();
        let pairs = (0..n_theta)
            .map(|j| (got.theta[j], val.theta[j].v, want.value.theta[j], want.d_theta[j]))
            .chain((0..2).map(|j| (got.delta[j], val.delta[j].v, want.value.delta_hat[j], want.d_delta[j])));
        for (k, (g, v0, wv, wd)) in pairs.enumerate() {
            prop_assert!(close(g.v, wv, 1.0), "output {k}: value {} vs {wv}", g.v);
            prop_assert_eq!(v0, g.v);
            if wd.iter().any(|x| x.is_nan()) {
                // num-dual's atan2(c1, 0) divides by zero where loop 1 is open (d1 clamped
                // to 0); the fast kernel's gradient there is that of the clamped branch.
                prop_assert!(!got.closed && g.d.iter().all(|x| x.is_finite()));
                continue;
            }
            let scale = wd.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            for i in 0..N {
                prop_assert!(
                    close(g.d[i], wd[i], scale),
                    "output {k} d/dx{i}: {} vs {} (scale {scale})",
                    g.d[i],
                    wd[i]
                );
            }
        }
        Ok(())
    }

    #[test]
    fn fast_atan2_matches_libm() {
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            let t = i as f64 * 0.000_031_4159 - 3.2;
            for r in [1e-3, 0.7, 1.0, 13.0, 4.5e4] {
                let (y, x) = (r * t.sin(), r * t.cos());
                worst = worst.max((fast_atan2(y, x) - y.atan2(x)).abs());
                worst = worst.max((fast_atan2(y, 3.0 * x) - y.atan2(3.0 * x)).abs());
            }
        }
        assert!(worst < 1e-15, "worst {worst:e}");
        for (y, x) in [(0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 0.0), (-2.0, f64::INFINITY)] {
            assert_eq!(fast_atan2(y, x).to_bits(), f64::atan2(y, x).to_bits(), "({y}, {x})");
        }
        // (−π, π]: the negative real axis approached from above gives +π − tiny.
        assert!(fast_atan2(1e-300, -1.0) > 3.14159);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(400))]
        /// The fast kernel equals the dual-number forward model (value and gradient, 1e-10
        /// relative to the gradient's largest entry) on random poses and perturbed links,
        /// closed or not.
        #[test]
        fn fast_kernel_matches_dual_numbers(
            digit in 0usize..3,
            t in proptest::collection::vec(0.0f64..1.0, 3),
            dl in proptest::collection::vec(-3.0f64..3.0, 8),
            noise in proptest::collection::vec(-0.05f64..0.05, 5),
        ) {
            let dev = twin_device();
            let name = ["index", "middle", "thumb"][digit];
            let m = dev.digit(name).unwrap();
            let theta: Vec<f64> = m.rom.iter().zip(&t).map(|(&(lo, hi), u)| lo + (hi - lo) * u).collect();
            let l2 = m.nominal_segments[1];
            let Ok(mut s) = m.inverse(&m.nominal_links, l2, &theta) else { return Ok(()) };
            s.alpha2 += noise[0];
            s.beta2 += noise[1];
            s.gamma2 += noise[2];
            s.delta1 += noise[3];
            s.delta2 += noise[4];
            let links: Vec<f64> = m.nominal_links.iter().zip(&dl).map(|(x, d)| x + d).collect();
            match m.kind {
                DigitKind::Finger => check::<6>(m, &links, l2, &s)?,
                DigitKind::Thumb => check::<8>(m, &links, l2, &s)?,
            }
        }
    }

    #[test]
    fn fast_kernel_matches_dual_numbers_where_loops_do_not_close() {
        let dev = twin_device();
        let m = dev.digit("index").unwrap();
        let s = m.inverse(&m.nominal_links, 0.0, &[0.3, 0.5]).unwrap();
        // Sweep links until loops open (a track offset beyond |P| opens loop 1, short or
        // long attachments open loop 2); every case, closed or not, must match.
        let mut open = 0;
        for k in 0..6 {
            for step in -8..=8 {
                let mut links = m.nominal_links.clone();
                links[k] += 5.0 * step as f64;
                open += usize::from(!m.forward(&links, 0.0, &s).closed);
                check::<6>(m, &links, 0.0, &s).unwrap();
            }
        }
        assert!(open >= 5, "only {open} open cases");
    }
}
