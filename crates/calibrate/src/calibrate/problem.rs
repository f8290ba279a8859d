//! The calibration problem of docs/protocol.md §3: weighted residuals of the two protocol phases
//! plus prior rows, with their exact Jacobian.
//!
//! Residual rows, in this order:
//! 1. phase φ1 (flat), for each sample i and each φ1 term k: `sqrt(w_k/N_φ1)·Δ_k^(i)`;
//! 2. phase φ2 (MCP flexion), likewise with `N_φ2`;
//! 3. one prior row per link j: `sqrt(λ_j)·(p_j − p̄_j)/σ_j`.
//!
//! `Δθ = wrap(θ̂ − θ_ref)`, `Δδ = wrap(δ̂ − δ_meas)` \[rad\]. So `‖r‖²` is
//! `Σ_k w_k·mean_i(Δ_k²)` (the paper's f, each phase a mean) plus the prior's share; with
//! λ = 0 everywhere it is the paper's cost exactly.
//!
//! Terms (weight index k = 1…K in this order):
//! - index/middle: φ1 Δθ1 (ref 0), φ1 Δθ2 (0), φ1 Δδ1, φ1 Δδ2, φ2 Δθ2 (0), φ2 Δδ1;
//! - thumb: φ1 Δθ1 (ref ψ0 = 70°), φ1 Δθ2 (0), φ1 Δθ3 (0), φ1 Δδ1, φ1 Δδ2',
//!   φ2 Δθ3 (0), φ2 Δδ1, φ2 Δδ2'.
//!
//! The solver's passes (cost and normal equations) run on [`fast::eval`]: sensor-only
//! terms are precomputed once per recording ([`PreparedData`], shared by every weight
//! draw through [`CalibrationProblem::with_prepared`]), link-only terms once per
//! evaluation. [`CalibrationProblem::data_jacobian`] (the diagnostics) comes from
//! [`forward_grad`] (forward-mode dual numbers), the oracle the fast path is tested against.

use super::kernels::add_row;
use super::solver::LeastSquares;
use crate::calibration::Prior;
use crate::geometry::wrap;
use crate::model::fast::{self, Block, FingerJets, Links, Need, ThumbJets, Values};
use crate::model::jacobian::forward_grad;
use crate::model::{DigitKind, DigitModel, Sensors};
use crate::protocol::CalibrationData;
use nalgebra::{DMatrix, DVector};
use std::borrow::Cow;

/// What a cost term compares.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Quantity {
    /// Joint angle slot j against a constant reference \[rad\].
    Theta(usize, f64),
    /// Redundant sensor j (0: δ1, 1: δ2 or δ2') against its measurement.
    Delta(usize),
}

/// Which phase a term belongs to.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Flat,
    Mcp,
}

/// The term table of docs/protocol.md §3 for a digit, in weight order.
fn terms(model: &DigitModel) -> Vec<(Phase, Quantity)> {
    use Phase::*;
    use Quantity::*;
    match model.kind {
        DigitKind::Finger => {
            vec![
                (Flat, Theta(0, 0.0)),
                (Flat, Theta(1, 0.0)),
                (Flat, Delta(0)),
                (Flat, Delta(1)),
                (Mcp, Theta(1, 0.0)),
                (Mcp, Delta(0)),
            ]
        }
        DigitKind::Thumb => vec![
            (Flat, Theta(0, model.psi0)),
            (Flat, Theta(1, 0.0)),
            (Flat, Theta(2, 0.0)),
            (Flat, Delta(0)),
            (Flat, Delta(1)),
            (Mcp, Theta(2, 0.0)),
            (Mcp, Delta(0)),
            (Mcp, Delta(1)),
        ],
    }
}

/// Number of cost terms (weights) of a digit kind: 6 finger, 8 thumb.
pub fn n_terms(kind: DigitKind) -> usize {
    match kind {
        DigitKind::Finger => 6,
        DigitKind::Thumb => 8,
    }
}

/// Human-readable names of the cost terms, in weight order (for reports).
pub fn term_names(kind: DigitKind) -> &'static [&'static str] {
    match kind {
        DigitKind::Finger => {
            &["phi1 theta1", "phi1 theta2", "phi1 delta1", "phi1 delta2", "phi2 theta2", "phi2 delta1"]
        }
        DigitKind::Thumb => &[
            "phi1 theta1",
            "phi1 theta2",
            "phi1 theta3",
            "phi1 delta1",
            "phi1 delta2p",
            "phi2 theta3",
            "phi2 delta1",
            "phi2 delta2p",
        ],
    }
}

/// One term ready to evaluate: what it compares and its row scale `sqrt(w_k/N_phase)`.
#[derive(Clone, Copy, Debug)]
struct Term {
    q: Quantity,
    scale: f64,
}

/// The sensor-only terms of one digit's two calibration phases ([`fast::Prepared`]):
/// compute once per recording, share across weight draws. Optionally also the unweighted
/// rows at a common start ([`PreparedData::with_start`]).
#[derive(Clone, Debug, PartialEq)]
pub struct PreparedData {
    flat: fast::Prepared,
    mcp: fast::Prepared,
    start: Option<StartRows>,
}

/// The unweighted data rows at one point of link space: per phase, for each sample and
/// each of the phase's terms (term order), the residual before its row scale and its
/// gradient (`[Δ, ∂Δ/∂x…]`, zero-padded to 8 links), and the samples that did not close.
/// Weights only scale rows, so every weight draw's first normal equations at this point
/// come from these rows with the same arithmetic as from the kernel.
#[derive(Clone, Debug, PartialEq)]
struct StartRows {
    x: Vec<f64>,
    l2: f64,
    rows: [Vec<[f64; 9]>; 2],
    open: [usize; 2],
}

impl PreparedData {
    /// Precompute the sensor-only terms of `data` for `model`.
    pub fn new(model: &DigitModel, data: &CalibrationData) -> PreparedData {
        PreparedData {
            flat: fast::prepare(model, &data.flat.sensors),
            mcp: fast::prepare(model, &data.mcp.sensors),
            start: None,
        }
    }

    /// Also keep the unweighted rows at `x0` (with `l2`): every problem on these data that
    /// starts there (the weight search: all draws start from the nominal links) then gets
    /// its first normal equations without a pass of the kernel, bit for bit the same.
    pub fn with_start(mut self, model: &DigitModel, x0: &[f64], l2: f64) -> PreparedData {
        let (rows, open) = match model.kind {
            DigitKind::Finger => self.rows_at(model, &FingerJets::new(model, x0, l2)),
            DigitKind::Thumb => self.rows_at(model, &ThumbJets::new(model, x0, l2)),
        };
        self.start = Some(StartRows { x: x0.to_vec(), l2, rows, open });
        self
    }

    /// True when the rows at `x` (with `l2`) are kept (bitwise equal point).
    pub fn has_start(&self, x: &[f64], l2: f64) -> bool {
        self.start_at(x, l2).is_some()
    }

    fn start_at(&self, x: &[f64], l2: f64) -> Option<&StartRows> {
        self.start.as_ref().filter(|st| {
            st.l2.to_bits() == l2.to_bits()
                && st.x.len() == x.len()
                && st.x.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits())
        })
    }

    fn rows_at<const N: usize, const L1: usize, const L2: usize>(
        &self,
        model: &DigitModel,
        lk: &Links<N, L1, L2>,
    ) -> ([Vec<[f64; 9]>; 2], [usize; 2]) {
        let all = terms(model);
        let mut rows = [Vec::new(), Vec::new()];
        let mut open = [0; 2];
        for (k, (phase, pre)) in [(Phase::Flat, &self.flat), (Phase::Mcp, &self.mcp)].into_iter().enumerate() {
            let qs: Vec<Quantity> = all.iter().filter(|(p, _)| *p == phase).map(|&(_, q)| q).collect();
            for (blk, lanes) in pre.blocks() {
                let o = fast::eval(lk, blk, Need([true; 5]));
                for l in 0..lanes {
                    open[k] += usize::from(!o.closed.lane(l));
                    for &q in &qs {
                        let (v, g) = fast_term(q, &o, blk, l);
                        let mut row = [0.0; 9];
                        row[0] = v;
                        row[1..=N].copy_from_slice(&g);
                        rows[k].push(row);
                    }
                }
            }
        }
        (rows, open)
    }
}

/// The calibration problem of one digit: borrows the model and the two phases' data.
#[derive(Clone, Debug)]
pub struct CalibrationProblem<'a> {
    model: &'a DigitModel,
    data: &'a CalibrationData,
    pre: Cow<'a, PreparedData>,
    flat_terms: Vec<Term>,
    mcp_terms: Vec<Term>,
    prior: Prior,
    l2: f64,
}

/// The outputs the nonzero terms of a phase need (θ1, θ2, θ3, δ̂1, δ̂2).
fn needs(terms: &[Term]) -> Need {
    let mut need = [false; 5];
    for t in terms.iter().filter(|t| t.scale != 0.0) {
        match t.q {
            Quantity::Theta(j, _) => need[j] = true,
            Quantity::Delta(j) => need[3 + j] = true,
        }
    }
    Need(need)
}

/// A term's value and gradient in lane `l` of a fast-kernel output for block `b`.
#[inline(always)]
fn fast_term<const N: usize>(q: Quantity, o: &fast::Out<N>, b: &Block, l: usize) -> (f64, [f64; N]) {
    let (jet, meas) = match q {
        Quantity::Theta(j, r) => (&o.theta[j], r),
        Quantity::Delta(j) => (&o.delta[j], b.delta_meas[j].0[l]),
    };
    let (v, g) = jet.lane(l);
    (wrap(v - meas), g)
}

#[inline(always)]
fn term_value(q: Quantity, theta: &[f64; 3], delta_hat: &[f64; 2], s: &Sensors) -> f64 {
    match q {
        Quantity::Theta(j, r) => wrap(theta[j] - r),
        Quantity::Delta(0) => wrap(delta_hat[0] - s.delta1),
        Quantity::Delta(_) => wrap(delta_hat[1] - s.delta2),
    }
}

impl<'a> CalibrationProblem<'a> {
    /// Build the problem. `weights` must have one non-negative entry per term (checked
    /// at the edge: [`check_weights`]); an empty phase contributes no rows.
    pub fn new(model: &'a DigitModel, data: &'a CalibrationData, weights: &[f64], prior: Prior, l2: f64) -> Self {
        Self::build(model, data, Cow::Owned(PreparedData::new(model, data)), weights, prior, l2)
    }

    /// [`new`](Self::new) with the sensor-only terms already computed
    /// (`PreparedData::new(model, data)`), for many problems on the same recordings.
    pub fn with_prepared(
        model: &'a DigitModel,
        data: &'a CalibrationData,
        pre: &'a PreparedData,
        weights: &[f64],
        prior: Prior,
        l2: f64,
    ) -> Self {
        debug_assert_eq!(pre.flat.len(), data.flat.sensors.len());
        debug_assert_eq!(pre.mcp.len(), data.mcp.sensors.len());
        Self::build(model, data, Cow::Borrowed(pre), weights, prior, l2)
    }

    fn build(
        model: &'a DigitModel,
        data: &'a CalibrationData,
        pre: Cow<'a, PreparedData>,
        weights: &[f64],
        prior: Prior,
        l2: f64,
    ) -> Self {
        debug_assert_eq!(weights.len(), n_terms(model.kind));
        let (nf, nm) = (data.flat.sensors.len().max(1) as f64, data.mcp.sensors.len().max(1) as f64);
        let mut flat_terms = Vec::new();
        let mut mcp_terms = Vec::new();
        for ((phase, q), w) in terms(model).into_iter().zip(weights) {
            match phase {
                Phase::Flat => flat_terms.push(Term { q, scale: (w / nf).sqrt() }),
                Phase::Mcp => mcp_terms.push(Term { q, scale: (w / nm).sqrt() }),
            }
        }
        CalibrationProblem { model, data, pre, flat_terms, mcp_terms, prior, l2 }
    }

    /// Multiply the row scales of the φ1 (flat) and φ2 (MCP) terms by `flat` and `mcp`
    /// (e.g. the paper's single 1/N over both phases, `calibrate::problem_for`).
    pub fn rescale_phases(mut self, flat: f64, mcp: f64) -> Self {
        for t in &mut self.flat_terms {
            t.scale *= flat;
        }
        for t in &mut self.mcp_terms {
            t.scale *= mcp;
        }
        self
    }

    /// Row layout of the data rows, per phase in residual order: (samples, per term in
    /// term order its row scale `sqrt(c_k)` and whether it compares a joint angle with a
    /// constant protocol reference). For the diagnostics.
    pub fn row_layout(&self) -> [(usize, Vec<(f64, bool)>); 2] {
        let terms = |ts: &[Term]| ts.iter().map(|t| (t.scale, matches!(t.q, Quantity::Theta(..)))).collect();
        [(self.data.flat.sensors.len(), terms(&self.flat_terms)), (self.data.mcp.sensors.len(), terms(&self.mcp_terms))]
    }

    /// The model's MCP angle \[rad\] at `x` for each φ2 (MCP flexion) sample, in sample
    /// order: θ1 for index and middle, θ2 for the thumb (whose CMC stays put). For the
    /// diagnostics' motion-proportional error (`diagnostics` module documentation).
    pub fn mcp_phase_angles(&self, x: &[f64]) -> Vec<f64> {
        let lk = Values::new(self.model, x, self.l2);
        let slot = match self.model.kind {
            DigitKind::Finger => 0,
            DigitKind::Thumb => 1,
        };
        let mut out = Vec::with_capacity(self.pre.mcp.len());
        for (b, lanes) in self.pre.mcp.blocks() {
            let o = fast::eval(&lk, b, Need([true; 5]));
            out.extend_from_slice(&o.theta[slot].v.0[..lanes]);
        }
        out
    }

    /// The resolved prior.
    pub fn prior(&self) -> &Prior {
        &self.prior
    }

    /// The digit model.
    pub fn model(&self) -> &DigitModel {
        self.model
    }

    /// Number of data rows (without the prior rows).
    pub fn n_data_rows(&self) -> usize {
        self.data.flat.sensors.len() * self.flat_terms.len() + self.data.mcp.sensors.len() * self.mcp_terms.len()
    }

    fn phases(&self) -> [(&[Sensors], &[Term]); 2] {
        [(&self.data.flat.sensors, &self.flat_terms), (&self.data.mcp.sensors, &self.mcp_terms)]
    }

    /// Data cost `Σ_k w_k·mean_i Δ_k²` \[rad²\] and the number of samples that did not close.
    pub fn data_cost(&self, x: &[f64]) -> (f64, usize) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.data_cost_avx2(x) };
        }
        self.data_cost_generic(x)
    }

    /// [`data_cost`](Self::data_cost) compiled for AVX2 (the kernel's 4-wide lanes in one
    /// register; no FMA contraction, so the result is bit-identical to the generic build).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn data_cost_avx2(&self, x: &[f64]) -> (f64, usize) {
        self.data_cost_generic(x)
    }

    #[inline(always)]
    fn data_cost_generic(&self, x: &[f64]) -> (f64, usize) {
        let mut cost = 0.0;
        let open = self.for_each_residual(x, |r| cost += r * r);
        (cost, open)
    }

    /// [`data_cost`](Self::data_cost) plus the prior's share at every point of `xs`, in one
    /// pass over the samples (each block's sensor terms loaded once for all points); each
    /// entry is accumulated in the order of [`LeastSquares::cost`], so bit for bit equal.
    pub fn costs_batched(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.costs_avx2(xs, out) };
        }
        self.costs_generic(xs, out)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn costs_avx2(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        self.costs_generic(xs, out)
    }

    #[inline(always)]
    fn costs_generic(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        let lks: Vec<Values> = xs.iter().map(|x| Values::new(self.model, x, self.l2)).collect();
        out.iter_mut().for_each(|o| *o = 0.0);
        for (samples, terms) in [(&self.pre.flat, &self.flat_terms), (&self.pre.mcp, &self.mcp_terms)] {
            let need = needs(terms);
            for (b, lanes) in samples.blocks() {
                for (lk, cost) in lks.iter().zip(out.iter_mut()) {
                    let o = fast::eval(lk, b, need);
                    for l in 0..lanes {
                        for t in terms {
                            let r = t.scale * fast_term(t.q, &o, b, l).0;
                            *cost += r * r;
                        }
                    }
                }
            }
        }
        for (x, cost) in xs.iter().zip(out.iter_mut()) {
            *cost += self.prior_cost(x);
        }
    }

    /// Calls `f(sqrt(w_k/N)·Δ)` for every data row, in residual order (the fast forward
    /// solve without derivatives); returns the number of samples that did not close.
    #[inline(always)]
    fn for_each_residual(&self, x: &[f64], mut f: impl FnMut(f64)) -> usize {
        let lk = Values::new(self.model, x, self.l2);
        let mut open = 0;
        for (samples, terms) in [(&self.pre.flat, &self.flat_terms), (&self.pre.mcp, &self.mcp_terms)] {
            // Only the outputs of nonzero terms: a zero-scale row is 0·Δ = ±0 whatever Δ.
            let need = needs(terms);
            for (b, lanes) in samples.blocks() {
                let o = fast::eval(&lk, b, need);
                for l in 0..lanes {
                    open += usize::from(!o.closed.lane(l));
                    for t in terms {
                        f(t.scale * fast_term(t.q, &o, b, l).0);
                    }
                }
            }
        }
        open
    }

    /// Prior residual of link `j`: `sqrt(λ_j)/σ_j · (x_j − p̄_j)`.
    fn prior_residual(&self, x: &[f64], j: usize) -> f64 {
        self.prior.scale(j) * (x[j] - self.prior.mean_mm[j])
    }

    /// The prior's share of the cost `Σ_j λ_j·((x_j − p̄_j)/σ_j)²`.
    pub fn prior_cost(&self, x: &[f64]) -> f64 {
        (0..x.len()).map(|j| self.prior_residual(x, j).powi(2)).sum()
    }

    /// Weighted data Jacobian (rows in residual order, without the prior rows) \[rad/mm\].
    pub fn data_jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let n = x.len();
        let mut j = DMatrix::zeros(self.n_data_rows(), n);
        let mut row = 0;
        let mut put = |g: &[f64], scale: f64| {
            for c in 0..n {
                j[(row, c)] = scale * g[c];
            }
            row += 1;
        };
        match self.model.kind {
            DigitKind::Finger => self.for_each_grad::<6>(x, |_, g, t| put(g, t.scale)),
            DigitKind::Thumb => self.for_each_grad::<8>(x, |_, g, t| put(g, t.scale)),
        }
        j
    }

    /// Prior rows of the Jacobian: diagonal `sqrt(λ_j)/σ_j` \[1/mm\].
    pub fn prior_jacobian(&self) -> DMatrix<f64> {
        let n = self.prior.lambda.len();
        DMatrix::from_fn(n, n, |r, c| if r == c { self.prior.scale(r) } else { 0.0 })
    }

    /// Calls `f(Δ, ∂Δ/∂links, term)` for every data row, in residual order.
    #[inline(always)]
    fn for_each_grad<const N: usize>(&self, x: &[f64], mut f: impl FnMut(f64, &[f64; N], &Term)) {
        for (samples, terms) in self.phases() {
            if terms.iter().all(|t| t.scale == 0.0) {
                continue_rows::<N>(samples.len(), terms, &mut f);
                continue;
            }
            for s in samples {
                let fg = forward_grad::<N>(self.model, x, self.l2, s);
                for t in terms {
                    let v = term_value(t.q, &fg.value.theta, &fg.value.delta_hat, s);
                    let g = match t.q {
                        Quantity::Theta(j, _) => &fg.d_theta[j],
                        Quantity::Delta(j) => &fg.d_delta[j],
                    };
                    f(v, g, t);
                }
            }
        }
    }

    /// [`normal_eq`](Self::normal_eq) compiled for AVX2 (wider vectors for the gradient
    /// arrays; no FMA contraction, so the result is bit-identical to the generic build).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn normal_equations_avx2(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize) {
        self.normal_equations_generic::<true>(x, jtj, jtr)
    }

    #[inline(always)]
    fn normal_equations_generic<const AVX: bool>(
        &self,
        x: &[f64],
        jtj: &mut DMatrix<f64>,
        jtr: &mut DVector<f64>,
    ) -> (f64, usize) {
        match self.model.kind {
            DigitKind::Finger => self.normal_eq::<6, 4, 6, AVX>(&FingerJets::new(self.model, x, self.l2), x, jtj, jtr),
            DigitKind::Thumb => self.normal_eq::<8, 4, 6, AVX>(&ThumbJets::new(self.model, x, self.l2), x, jtj, jtr),
        }
    }

    #[inline(always)]
    fn normal_eq<const N: usize, const L1: usize, const L2: usize, const AVX: bool>(
        &self,
        lk: &Links<N, L1, L2>,
        x: &[f64],
        jtj: &mut DMatrix<f64>,
        jtr: &mut DVector<f64>,
    ) -> (f64, usize) {
        let lk0 = Values::new(self.model, x, self.l2);
        let mut a = [[0.0; 8]; N];
        let mut b = [0.0; 8];
        let mut cost = 0.0;
        let mut open = 0;
        let start = self.pre.start_at(x, self.l2);
        for (k, (samples, terms)) in
            [(&self.pre.flat, &self.flat_terms), (&self.pre.mcp, &self.mcp_terms)].into_iter().enumerate()
        {
            if let Some(st) = start {
                // The kept rows at this point, weighted and accumulated in the same order.
                for sample in st.rows[k].chunks(terms.len().max(1)) {
                    for (t, row) in terms.iter().zip(sample) {
                        if t.scale != 0.0 {
                            let g: [f64; N] = std::array::from_fn(|p| row[1 + p]);
                            add_row::<N, AVX>(&mut a, &mut b, &mut cost, t.scale, row[0], &g);
                        }
                    }
                }
                open += st.open[k];
                continue;
            }
            let need = needs(terms);
            if need.0 == [false; 5] {
                // Zero rows: only closure matters.
                for (blk, lanes) in samples.blocks() {
                    let closed = fast::eval(&lk0, blk, need).closed;
                    open += closed.lanes()[..lanes].iter().filter(|&&c| !c).count();
                }
                continue;
            }
            // Lanes are accumulated in sample order: the sums are those of a per-sample loop.
            for (blk, lanes) in samples.blocks() {
                let o = fast::eval(lk, blk, need);
                for l in 0..lanes {
                    open += usize::from(!o.closed.lane(l));
                    for t in terms {
                        if t.scale == 0.0 {
                            continue;
                        }
                        let (v, g) = fast_term(t.q, &o, blk, l);
                        add_row::<N, AVX>(&mut a, &mut b, &mut cost, t.scale, v, &g);
                    }
                }
            }
        }
        let mut bb: [f64; N] = std::array::from_fn(|p| b[p]);
        let mut aa: [[f64; N]; N] = std::array::from_fn(|p| std::array::from_fn(|q| a[p][q]));
        for p in 0..N {
            let sp = self.prior.scale(p);
            let rp = self.prior_residual(x, p);
            cost += rp * rp;
            bb[p] += sp * rp;
            aa[p][p] += sp * sp;
        }
        for p in 0..N {
            jtr[p] = bb[p];
            for q in p..N {
                jtj[(p, q)] = aa[p][q];
                jtj[(q, p)] = aa[p][q];
            }
        }
        (cost, open)
    }
}

/// Emit zero-scale rows for a phase whose weights are all zero (keeps row order).
#[inline(always)]
fn continue_rows<const N: usize>(n: usize, terms: &[Term], f: &mut impl FnMut(f64, &[f64; N], &Term)) {
    let zero = [0.0; N];
    for _ in 0..n {
        for t in terms {
            f(0.0, &zero, t);
        }
    }
}

impl LeastSquares for CalibrationProblem<'_> {
    fn n_params(&self) -> usize {
        self.model.kind.n_links()
    }

    fn n_residuals(&self) -> usize {
        self.n_data_rows() + self.n_params()
    }

    fn residuals(&self, x: &[f64], r: &mut [f64]) -> usize {
        let mut row = 0;
        let open = self.for_each_residual(x, |v| {
            r[row] = v;
            row += 1;
        });
        for j in 0..x.len() {
            r[row + j] = self.prior_residual(x, j);
        }
        open
    }

    fn cost(&self, x: &[f64]) -> (f64, usize) {
        let (c, open) = self.data_cost(x);
        (c + self.prior_cost(x), open)
    }

    fn costs(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        self.costs_batched(xs, out)
    }

    fn normal_equations(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.normal_equations_avx2(x, jtj, jtr) };
        }
        self.normal_equations_generic::<false>(x, jtj, jtr)
    }

    fn jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let d = self.data_jacobian(x);
        let p = self.prior_jacobian();
        let mut j = DMatrix::zeros(d.nrows() + p.nrows(), x.len());
        j.rows_mut(0, d.nrows()).copy_from(&d);
        j.rows_mut(d.nrows(), p.nrows()).copy_from(&p);
        j
    }
}

/// A weight vector that does not fit its digit; the message names the digit.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum WeightsError {
    /// Not one weight per cost term of the digit's kind.
    #[error("digit '{digit}': expected {} weights ({}), found {found}", n_terms(*kind), term_names(*kind).join(", "))]
    Count { digit: String, kind: DigitKind, found: usize },
    /// A weight (`index` from 0, shown as `w1`, `w2`, …) that is negative or not finite.
    #[error("digit '{digit}': weight w{} must be a finite number >= 0, found {found}", index + 1)]
    Negative { digit: String, index: usize, found: f64 },
}

/// Check a weight vector for a digit: K entries, finite, ≥ 0. The message names the digit.
pub fn check_weights(model: &DigitModel, w: &[f64]) -> Result<(), WeightsError> {
    if w.len() != n_terms(model.kind) {
        return Err(WeightsError::Count { digit: model.digit.to_string(), kind: model.kind, found: w.len() });
    }
    if let Some((index, v)) = w.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v >= 0.0)) {
        return Err(WeightsError::Negative { digit: model.digit.to_string(), index, found: *v });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::synthetic::{protocol, Perturbation, ProtocolShape};
    use crate::model::Digit;
    use exocal_testkit::twin_device;

    /// The kept start rows are what the normal equations use there: with the kernel's
    /// blocks swapped for another recording's, the equations at the start are still those
    /// of the original data, and anywhere else those of the other recording.
    #[test]
    fn normal_equations_at_the_start_come_from_the_kept_rows() {
        let dev = twin_device();
        for digit in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(digit).unwrap();
            let l2 = m.nominal_segments[1];
            let pert = |seed| Perturbation { noise_rad: 0.2f64.to_radians(), seed, ..Perturbation::default() };
            let shape = ProtocolShape::for_kind(m.kind);
            let data = protocol(m, &m.nominal_links, l2, &shape, &pert(1)).unwrap();
            let other = protocol(m, &m.nominal_links, l2, &shape, &pert(2)).unwrap();
            let w: Vec<f64> = (0..n_terms(m.kind)).map(|k| 1.0 + k as f64).collect();
            let x0 = &m.nominal_links;
            let mut x1 = x0.clone();
            x1[1] += 0.5;
            let n = x0.len();
            let eq = |pre: &PreparedData, d: &CalibrationData, x: &[f64]| {
                let p = CalibrationProblem::with_prepared(m, d, pre, &w, Prior::none(m), l2);
                let (mut a, mut g) = (DMatrix::zeros(n, n), DVector::zeros(n));
                let (cost, open) = p.normal_equations(x, &mut a, &mut g);
                (a, g, cost.to_bits(), open)
            };
            let mut swapped = PreparedData::new(m, &data).with_start(m, x0, l2);
            let theirs = PreparedData::new(m, &other);
            (swapped.flat, swapped.mcp) = (theirs.flat.clone(), theirs.mcp.clone());
            let ours = PreparedData::new(m, &data);
            assert_eq!(eq(&swapped, &data, x0), eq(&ours, &data, x0), "{digit}: at the start");
            assert_ne!(eq(&ours, &data, x0), eq(&theirs, &other, x0), "{digit}: the recordings differ");
            assert_eq!(eq(&swapped, &other, &x1), eq(&theirs, &other, &x1), "{digit}: elsewhere");
        }
    }

    /// The batched pass of a forward-difference gradient gives each point's cost bit for
    /// bit as a cost pass of its own, with a prior and both phases' terms.
    #[test]
    fn batched_costs_equal_single_cost_passes_bit_for_bit() {
        let dev = twin_device();
        for digit in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(digit).unwrap();
            let l2 = m.nominal_segments[1];
            let pert = Perturbation { noise_rad: 0.2f64.to_radians(), seed: 5, ..Perturbation::default() };
            let data = protocol(m, &m.nominal_links, l2, &ProtocolShape::for_kind(m.kind), &pert).unwrap();
            let w: Vec<f64> = (0..n_terms(m.kind)).map(|k| 0.5 + k as f64).collect();
            let mut prior = Prior::none(m);
            prior.lambda = vec![0.3; m.nominal_links.len()];
            let p = CalibrationProblem::new(m, &data, &w, prior, l2);
            let xs: Vec<Vec<f64>> = (0..5)
                .map(|i| m.nominal_links.iter().enumerate().map(|(j, v)| v + 0.7 * ((i * 7 + j) % 5) as f64).collect())
                .collect();
            let mut got = vec![f64::NAN; xs.len()];
            p.costs(&xs, &mut got);
            for (x, g) in xs.iter().zip(&got) {
                assert_eq!(g.to_bits(), p.cost(x).0.to_bits(), "{digit}");
            }
            assert!(got.windows(2).any(|v| v[0] != v[1]), "{digit}: the points differ");
        }
    }
}
