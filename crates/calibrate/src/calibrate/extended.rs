//! Beyond the paper (docs/protocol.md §3.3): calibration phases that leave no link
//! free. This file owns the candidate phases ([`Candidate`]) and their cost terms, the
//! information a phase adds to the paper's two ([`design_digit`]: planned from the model at
//! the paper calibration, so a lab can choose before recording anything), and the
//! calibration problem with the extra terms ([`ExtendedProblem`]).
//!
//! **Terms of a new phase**, one residual per sample \[rad\], as in §3: `Δθ = wrap(θ̂_j − θ_ref)`
//! for a joint the wearer holds at a known angle, `Δδ = wrap(δ̂_j − δ_meas)` for a redundant
//! sensor. Row scale `sqrt(w_k/N_phase)` (each phase a mean, as the paper's two).
//!
//! | candidate | digits | terms (weight order) | moving joint q |
//! |---|---|---|---|
//! | `pip_flexion` | index, middle | Δθ1 (MCP held at 0), Δδ1 | PIP θ2 |
//! | `fist` | index, middle | Δδ1 | MCP θ1 |
//! | `opposition` | thumb | Δθ3 (IP held at 0), Δδ1, Δδ2' | CMC θ1 − ψ0 |
//! | `pinch` | thumb + index | tip coincidence (3 rows, mm; [`super::pinch`]) | — (holds) |
//!
//! δ2 is left out of the finger phases for the reason the paper leaves it out of φ2: the
//! finger interface tilts when the digit flexes.
//!
//! **Information** ([`design_digit`]), with the data rows of §3 and the sandwich of
//! [`super::diagnostics`]: `A = A_paper + A_phase`, `B = B_paper + B_phase`, where the paper's
//! share comes from the recordings ([`diagnostics::data_information`], even weights, no
//! prior) and the phase's from its samples (planned: the inverse model at the paper
//! calibration x̂ along the planned motion; recorded: the readings). For each new term k
//! with gradient rows `g_i = ∂Δ_k/∂x` and `c_k = w_k/N`:
//! - `A_phase += c_k·Σ_i g_i g_iᵀ`;
//! - noise: `B += c_k²·ŝ_k²·(N/N_eff)·Σ_i g_i g_iᵀ`, `ŝ_k²` the mean squared residual (at
//!   least `sensor_sd_deg²`, then white: N_eff = N);
//! - a held-joint reference off by a constant of sd σ_ref (`reference_sd_deg`):
//!   `B += σ_ref²·u uᵀ`, `u = c_k·Σ_i g_i`;
//! - an error proportional to the moving joint's angle q_i, gain sd σ_g (`gain_sd`):
//!   `B += σ_g²·h hᵀ`, `h = c_k·Σ_i g_i q_i`.
//!
//! Reported per digit: `σ_min` of the stacked weighted data Jacobian (`sqrt(λ_min(A))`
//! \[rad/mm\]); the standard error `sqrt(vᵀ A⁻¹BA⁻¹ v)` \[mm\] along the paper's free direction
//! v (the unit eigenvector of `A_paper`'s smallest eigenvalue), **without any prior**; and the
//! link pairs whose correlation exceeds 0.95 in magnitude.
//!
//! The pinch ties the thumb's and the index's links together through the transform between
//! the two digits' exo base frames (the device file's `[base_frames]`), so its information is
//! that of the stacked 14-link problem: it lives in [`super::pinch`], which adds a design
//! named `pinch` to each of the two digits' [`DigitDesign`]s (the SE along the digit's free
//! direction, σ_min of the digit's Schur complement); [`design_digit`] covers the
//! single-digit candidates. The pinch has no terms in [`ExtendedProblem`] (one digit per
//! problem): where the pinch is chosen, the extended study calibrates with the best
//! single-digit candidate (`crate::study::protocol_design`).

use super::diagnostics::{self, Unmodelled};
use super::problem::{CalibrationProblem, PreparedData};
use super::solver::LeastSquares;
use crate::calibration::{CorrelatedPair, Prior};
use crate::geometry::wrap;
use crate::model::jacobian::forward_grad;
use crate::model::{Digit, DigitKind, DigitModel, Sensors};
use crate::protocol::{CalibrationData, PhaseData};
use crate::settings::ExtendedSettings;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// A candidate calibration phase (docs/protocol.md §3.3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Candidate {
    /// Isolated PIP flexion with the MCP held straight (index, middle).
    PipFlexion,
    /// A full fist: MCP and PIP flex together (index, middle).
    Fist,
    /// Thumb opposition: the CMC and MCP flex, the IP held straight.
    Opposition,
    /// Thumb–index tip-to-tip pinch: the fingertips coincide (cross-digit).
    Pinch,
}

/// What a new term compares.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExtraTerm {
    /// Joint slot j against a constant reference \[rad\].
    Theta(usize, f64),
    /// Redundant sensor j (0: δ1, 1: δ2 or δ2') against its measurement.
    Delta(usize),
}

impl Candidate {
    /// Every candidate, in the order of docs/protocol.md §3.3.
    pub const ALL: [Candidate; 4] = [Candidate::PipFlexion, Candidate::Fist, Candidate::Opposition, Candidate::Pinch];

    /// The name in files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Candidate::PipFlexion => "pip_flexion",
            Candidate::Fist => "fist",
            Candidate::Opposition => "opposition",
            Candidate::Pinch => "pinch",
        }
    }

    /// The candidate of a name.
    pub fn parse(name: &str) -> Option<Candidate> {
        Candidate::ALL.into_iter().find(|c| c.name() == name)
    }

    /// The digits the phase moves.
    pub fn digits(self) -> &'static [Digit] {
        match self {
            Candidate::PipFlexion | Candidate::Fist => &[Digit::Index, Digit::Middle],
            Candidate::Opposition => &[Digit::Thumb],
            Candidate::Pinch => &[Digit::Thumb, Digit::Index],
        }
    }

    /// The digit kind whose links the phase informs on its own (`None`: the cross-digit pinch).
    pub fn kind(self) -> Option<DigitKind> {
        match self {
            Candidate::PipFlexion | Candidate::Fist => Some(DigitKind::Finger),
            Candidate::Opposition => Some(DigitKind::Thumb),
            Candidate::Pinch => None,
        }
    }

    /// The phase's terms for a digit, in weight order (module documentation).
    pub fn terms(self, model: &DigitModel) -> Vec<ExtraTerm> {
        use ExtraTerm::*;
        match (self, model.kind) {
            (Candidate::PipFlexion, DigitKind::Finger) => vec![Theta(0, 0.0), Delta(0)],
            (Candidate::Fist, DigitKind::Finger) => vec![Delta(0)],
            (Candidate::Opposition, DigitKind::Thumb) => vec![Theta(2, 0.0), Delta(0), Delta(1)],
            _ => vec![],
        }
    }

    /// Names of the terms, for reports (`pip_flexion theta1`, …).
    pub fn term_names(self, model: &DigitModel) -> Vec<String> {
        let d2 = if model.kind == DigitKind::Thumb { "delta2p" } else { "delta2" };
        self.terms(model)
            .iter()
            .map(|t| match t {
                ExtraTerm::Theta(j, _) => format!("{} theta{}", self.name(), j + 1),
                ExtraTerm::Delta(0) => format!("{} delta1", self.name()),
                ExtraTerm::Delta(_) => format!("{} {d2}", self.name()),
            })
            .collect()
    }

    /// The moving joint's angle q above its flat reference \[rad\] at modelled joints θ.
    pub fn moving_angle(self, model: &DigitModel, theta: &[f64; 3]) -> f64 {
        match self {
            Candidate::PipFlexion => theta[1],
            Candidate::Fist => theta[0],
            Candidate::Opposition => theta[0] - model.psi0,
            Candidate::Pinch => 0.0,
        }
    }

    /// The planned joints at profile value `u` ∈ \[0, 1\] (0 flat, 1 peak) \[rad\].
    pub fn planned_theta(self, model: &DigitModel, s: &ExtendedSettings, u: f64) -> [f64; 3] {
        let r = f64::to_radians;
        match self {
            Candidate::PipFlexion => [0.0, r(s.pip_flexion_peak_deg) * u, 0.0],
            Candidate::Fist => [r(s.fist_peak_deg[0]) * u, r(s.fist_peak_deg[1]) * u, 0.0],
            Candidate::Opposition => {
                [model.psi0 + r(s.opposition_peak_deg[0]) * u, r(s.opposition_peak_deg[1]) * u, 0.0]
            }
            Candidate::Pinch => [0.0; 3],
        }
    }
}

/// Minimum-jerk flex–extend profile of a planned phase at `t` \[s\]: `cycles` equal cycles
/// over `duration_s`, each `m(1 − |2u − 1|)` with `m(τ) = 10τ³ − 15τ⁴ + 6τ⁵` (docs/twin.md §5.4).
pub fn planned_profile(s: &ExtendedSettings, t: f64) -> f64 {
    let n = s.cycles.max(1) as f64;
    let tc = s.duration_s / n;
    let u = ((t / tc) - (t / tc).floor()).clamp(0.0, 1.0);
    let tau = (1.0 - (2.0 * u - 1.0).abs()).clamp(0.0, 1.0);
    tau * tau * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
}

/// The readings the model predicts at links `x` along a candidate's planned motion
/// (noise-free); poses the linkage cannot close are left out, and counted.
pub fn planned_readings(
    c: Candidate,
    model: &DigitModel,
    x: &[f64],
    l2: f64,
    s: &ExtendedSettings,
) -> (Vec<Sensors>, usize) {
    let n = (s.duration_s * s.rate_hz).round() as usize;
    let mut out = Vec::with_capacity(n);
    let mut skipped = 0;
    for i in 0..n {
        let theta = c.planned_theta(model, s, planned_profile(s, i as f64 / s.rate_hz));
        let joints = &theta[..model.kind.n_joints()];
        match model.inverse(x, l2, joints) {
            Ok(r) => out.push(r),
            Err(_) => skipped += 1,
        }
    }
    (out, skipped)
}

/// One term's value Δ and gradient at a sample, and the modelled joints there.
fn term_rows<const N: usize>(
    model: &DigitModel,
    x: &[f64],
    l2: f64,
    s: &Sensors,
    terms: &[ExtraTerm],
    mut f: impl FnMut(usize, f64, &[f64; N], &[f64; 3], bool),
) {
    let fg = forward_grad::<N>(model, x, l2, s);
    for (k, t) in terms.iter().enumerate() {
        let (v, g) = match *t {
            ExtraTerm::Theta(j, r) => (wrap(fg.value.theta[j] - r), &fg.d_theta[j]),
            ExtraTerm::Delta(j) => {
                let meas = if j == 0 { s.delta1 } else { s.delta2 };
                (wrap(fg.value.delta_hat[j] - meas), &fg.d_delta[j])
            }
        };
        f(k, v, g, &fg.value.theta, fg.value.closed);
    }
}

/// Calls `f(term, Δ, ∂Δ/∂x, θ̂, closed)` for every sample and term of a phase, with the
/// digit's link count as the gradient length.
fn for_each_row(
    model: &DigitModel,
    x: &[f64],
    l2: f64,
    sensors: &[Sensors],
    terms: &[ExtraTerm],
    mut f: impl FnMut(usize, f64, &[f64], &[f64; 3], bool),
) {
    for s in sensors {
        match model.kind {
            DigitKind::Finger => term_rows::<6>(model, x, l2, s, terms, |k, v, g, th, c| f(k, v, g, th, c)),
            DigitKind::Thumb => term_rows::<8>(model, x, l2, s, terms, |k, v, g, th, c| f(k, v, g, th, c)),
        }
    }
}

/// The sizes of the errors the model does not know, as the design assumes them for a new
/// phase (module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PhaseErrors {
    pub reference_sd_rad: f64,
    pub gain_sd: f64,
    pub sensor_sd_rad: f64,
}

impl PhaseErrors {
    /// From the `[extended]` settings.
    pub fn from_settings(s: &ExtendedSettings) -> PhaseErrors {
        PhaseErrors {
            reference_sd_rad: s.reference_sd_deg.to_radians(),
            gain_sd: s.gain_sd,
            sensor_sd_rad: s.sensor_sd_deg.to_radians(),
        }
    }
}

/// A new phase's share `(A, B)` of the information at `x` with weights `w` (one per term),
/// from its samples (module documentation).
pub fn phase_information(
    c: Candidate,
    model: &DigitModel,
    x: &[f64],
    l2: f64,
    sensors: &[Sensors],
    weights: &[f64],
    e: &PhaseErrors,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = x.len();
    let terms = c.terms(model);
    let ns = sensors.len();
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, n);
    if ns == 0 {
        return (a, b);
    }
    let k = terms.len();
    let mut gtg = vec![DMatrix::<f64>::zeros(n, n); k];
    let mut sum_g = vec![DVector::<f64>::zeros(n); k];
    let mut sum_gq = vec![DVector::<f64>::zeros(n); k];
    let mut resid: Vec<Vec<f64>> = vec![Vec::with_capacity(ns); k];
    for_each_row(model, x, l2, sensors, &terms, |t, v, g, theta, closed| {
        // A recorded sample the linkage cannot close at `x` carries no information there
        // (its residual and gradient are not defined); planned samples all close.
        if !closed || !v.is_finite() || g.iter().any(|q| !q.is_finite()) {
            return;
        }
        let gv = DVector::from_column_slice(g);
        gtg[t] += &gv * gv.transpose();
        sum_g[t] += &gv;
        sum_gq[t] += &gv * c.moving_angle(model, theta);
        resid[t].push(v);
    });
    for t in 0..k {
        let ck = weights[t] / ns as f64;
        if ck <= 0.0 {
            continue;
        }
        a += &gtg[t] * ck;
        let used = resid[t].len();
        if used == 0 {
            continue;
        }
        let ms = resid[t].iter().map(|v| v * v).sum::<f64>() / used as f64;
        let floor = e.sensor_sd_rad * e.sensor_sd_rad;
        let (s2, neff) =
            if ms > floor { (ms, diagnostics::effective_sample_size(&resid[t])) } else { (floor, used as f64) };
        b += &gtg[t] * (ck * ck * s2 * used as f64 / neff);
        if let ExtraTerm::Theta(..) = terms[t] {
            let u = &sum_g[t] * ck;
            b += &u * u.transpose() * (e.reference_sd_rad * e.reference_sd_rad);
        }
        let h = &sum_gq[t] * ck;
        b += &h * h.transpose() * (e.gain_sd * e.gain_sd);
    }
    (a, b)
}

/// What one phase design gives a digit: σ_min of the stacked data Jacobian, the standard
/// error along the paper's free direction and every link's, without a prior, and the
/// strongly correlated pairs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct PhaseDesign {
    /// `paper` (the two phases alone) or a candidate's name.
    pub phases: String,
    /// σ_min of the stacked weighted data Jacobian \[rad/mm\] (`sqrt(λ_min(A))`).
    pub min_singular_value: f64,
    /// Standard error along the paper's free direction, no prior \[mm\] (`None`: singular).
    pub free_direction_se_mm: Option<f64>,
    /// Standard error of each link, no prior \[mm\].
    pub standard_errors_mm: Option<Vec<f64>>,
    /// Pairs with |correlation| > 0.95.
    pub correlated_pairs: Vec<CorrelatedPair>,
    /// Samples of the new phase used, and those left out because the linkage cannot close.
    pub samples: usize,
    pub not_closed: usize,
}

/// One digit's design: the paper's free direction and each phase set's information.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct DigitDesign {
    pub digit: Digit,
    /// The paper protocol's free direction (unit vector, readable form).
    pub free_direction: String,
    pub free_direction_vector: Vec<f64>,
    /// The paper's two phases alone first, then each applicable candidate.
    pub designs: Vec<PhaseDesign>,
}

/// σ_min, the free-direction and link standard errors and the correlated pairs of `(A, B)`.
fn summarise(phases: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, v: &DVector<f64>, names: &[&str]) -> PhaseDesign {
    let eig = a.clone().symmetric_eigen();
    let lmin = eig.eigenvalues.iter().copied().fold(f64::INFINITY, f64::min).max(0.0);
    let cov = diagnostics::covariance(a.clone(), b);
    let n = a.nrows();
    let mut correlated_pairs = Vec::new();
    if let Some(c) = &cov {
        for i in 0..n {
            for j in i + 1..n {
                let den = (c[(i, i)] * c[(j, j)]).sqrt();
                if den > 0.0 && (c[(i, j)] / den).abs() > 0.95 {
                    correlated_pairs.push(CorrelatedPair {
                        a: names[i].into(),
                        b: names[j].into(),
                        correlation: c[(i, j)] / den,
                    });
                }
            }
        }
    }
    PhaseDesign {
        phases: phases.into(),
        min_singular_value: lmin.sqrt(),
        free_direction_se_mm: cov.as_ref().map(|c| (v.transpose() * c * v)[(0, 0)].max(0.0).sqrt()),
        standard_errors_mm: cov.as_ref().map(|c| (0..n).map(|i| c[(i, i)].max(0.0).sqrt()).collect()),
        correlated_pairs,
        samples: 0,
        not_closed: 0,
    }
}

/// The paper phases' share `(A, B)` of the information at `x_hat`: the recordings `data`,
/// even weights, no prior, `u` the stated sizes of their unmodelled errors (§3).
pub fn paper_information(
    model: &DigitModel,
    data: &CalibrationData,
    x_hat: &[f64],
    l2: f64,
    u: &Unmodelled,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let even = vec![1.0; super::problem::n_terms(model.kind)];
    let paper = CalibrationProblem::new(model, data, &even, Prior::none(model), l2);
    let jd = paper.data_jacobian(x_hat);
    let (a, b, _) = diagnostics::data_information(&paper, x_hat, &jd, u);
    (a, b)
}

/// The design of one digit (module documentation): at `x_hat` (the paper calibration), the
/// paper's two phases from the recordings `data` with even weights and no prior, alone and
/// with each candidate that applies to the digit, planned from `s`; `u` the stated sizes of
/// the paper phases' unmodelled errors (§3).
pub fn design_digit(
    model: &DigitModel,
    data: &CalibrationData,
    x_hat: &[f64],
    l2: f64,
    u: &Unmodelled,
    s: &ExtendedSettings,
) -> DigitDesign {
    let names = model.kind.link_names();
    let (ap, bp) = paper_information(model, data, x_hat, l2, u);
    let eig = ap.clone().symmetric_eigen();
    let imin =
        (0..eig.eigenvalues.len()).min_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j])).unwrap_or(0);
    let mut v: DVector<f64> = eig.eigenvectors.column(imin).into_owned();
    let big = v.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    if let Some(first) = v.iter().copied().find(|c| c.abs() >= 0.05 * big) {
        if first < 0.0 {
            v = -v;
        }
    }
    let readable: Vec<f64> = v.iter().map(|c| c / big.max(f64::MIN_POSITIVE)).collect();
    let mut designs = vec![summarise("paper", &ap, &bp, &v, names)];
    let e = PhaseErrors::from_settings(s);
    for c in Candidate::ALL.into_iter().filter(|c| c.kind() == Some(model.kind)) {
        let (readings, skipped) = planned_readings(c, model, x_hat, l2, s);
        let w = vec![1.0; c.terms(model).len()];
        let (ac, bc) = phase_information(c, model, x_hat, l2, &readings, &w, &e);
        let mut d = summarise(c.name(), &(&ap + ac), &(&bp + bc), &v, names);
        d.samples = readings.len();
        d.not_closed = skipped;
        designs.push(d);
    }
    DigitDesign {
        digit: model.digit,
        free_direction: diagnostics::describe(&readable, names),
        free_direction_vector: v.iter().copied().collect(),
        designs,
    }
}

/// One recorded new phase of one digit: which candidate, and its decimated readings.
#[derive(Clone, Debug)]
pub struct ExtraPhase {
    pub candidate: Candidate,
    pub data: PhaseData,
}

/// Number of weights of the extended protocol for a digit: the paper's terms, then each
/// phase's in order.
pub fn n_weights(model: &DigitModel, phases: &[ExtraPhase]) -> usize {
    super::problem::n_terms(model.kind) + phases.iter().map(|p| p.candidate.terms(model).len()).sum::<usize>()
}

/// Names of the extended protocol's weights, in order.
pub fn weight_names(model: &DigitModel, phases: &[ExtraPhase]) -> Vec<String> {
    let mut v: Vec<String> = super::problem::term_names(model.kind).iter().map(|s| s.to_string()).collect();
    for p in phases {
        v.extend(p.candidate.term_names(model));
    }
    v
}

/// One new phase's rows in a problem: its readings and per term (what, row scale).
#[derive(Clone, Debug)]
struct ExtraRows<'a> {
    sensors: &'a [Sensors],
    terms: Vec<ExtraTerm>,
    scales: Vec<f64>,
}

/// The calibration problem of the extended protocol for one digit: the paper's problem (its
/// two phases and the prior rows, [`CalibrationProblem`]) plus the rows of each new phase,
/// `sqrt(w_k/N_phase)·Δ_k^(i)`, after them.
#[derive(Clone, Debug)]
pub struct ExtendedProblem<'a> {
    paper: CalibrationProblem<'a>,
    model: &'a DigitModel,
    l2: f64,
    extra: Vec<ExtraRows<'a>>,
}

impl<'a> ExtendedProblem<'a> {
    /// The problem with weights `w` ([`n_weights`] of them: the paper's first) and `prior`
    /// (the caller scales it, e.g. [`super::prior_for`] with every weight; or
    /// [`Prior::none`]). Per-phase means (§3), the default normalisation.
    pub fn new(
        model: &'a DigitModel,
        data: &'a CalibrationData,
        pre: &'a PreparedData,
        phases: &'a [ExtraPhase],
        w: &[f64],
        prior: Prior,
        l2: f64,
    ) -> Self {
        let k = super::problem::n_terms(model.kind);
        let paper = CalibrationProblem::with_prepared(model, data, pre, &w[..k], prior, l2);
        let mut at = k;
        let extra = phases
            .iter()
            .map(|p| {
                let terms = p.candidate.terms(model);
                let ns = p.data.sensors.len().max(1) as f64;
                let scales = terms.iter().enumerate().map(|(t, _)| (w[at + t] / ns).sqrt()).collect();
                at += terms.len();
                ExtraRows { sensors: &p.data.sensors, terms, scales }
            })
            .collect();
        ExtendedProblem { paper, model, l2, extra }
    }

    /// The paper's part (its prior included).
    pub fn paper(&self) -> &CalibrationProblem<'a> {
        &self.paper
    }

    fn n_extra_rows(&self) -> usize {
        self.extra.iter().map(|e| e.sensors.len() * e.terms.len()).sum()
    }

    /// Calls `f(scale·Δ, scale·∂Δ/∂x)` for every new row in order; returns the samples that did not close.
    fn for_each_extra(&self, x: &[f64], mut f: impl FnMut(f64, &[f64], f64)) -> usize {
        let mut open = 0;
        for e in &self.extra {
            for s in e.sensors {
                let mut first = true;
                let mut closed_all = true;
                for_each_row(self.model, x, self.l2, std::slice::from_ref(s), &e.terms, |t, v, g, _, closed| {
                    if first {
                        closed_all = closed;
                        first = false;
                    }
                    f(v, g, e.scales[t]);
                });
                open += usize::from(!closed_all);
            }
        }
        open
    }

    /// The new phases' share of the data cost \[rad²\] and their samples that did not close.
    pub fn extra_cost(&self, x: &[f64]) -> (f64, usize) {
        let mut c = 0.0;
        let open = self.for_each_extra(x, |v, _, s| c += (s * v) * (s * v));
        (c, open)
    }
}

impl LeastSquares for ExtendedProblem<'_> {
    fn n_params(&self) -> usize {
        self.paper.n_params()
    }

    fn n_residuals(&self) -> usize {
        self.paper.n_residuals() + self.n_extra_rows()
    }

    fn residuals(&self, x: &[f64], r: &mut [f64]) -> usize {
        let m = self.paper.n_residuals();
        let open = self.paper.residuals(x, &mut r[..m]);
        let mut row = m;
        open + self.for_each_extra(x, |v, _, s| {
            r[row] = s * v;
            row += 1;
        })
    }

    fn cost(&self, x: &[f64]) -> (f64, usize) {
        let (c, open) = self.paper.cost(x);
        let (ce, oe) = self.extra_cost(x);
        (c + ce, open + oe)
    }

    fn normal_equations(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize) {
        let (mut cost, open) = self.paper.normal_equations(x, jtj, jtr);
        let n = x.len();
        let oe = self.for_each_extra(x, |v, g, s| {
            let s2 = s * s;
            cost += s2 * v * v;
            for p in 0..n {
                jtr[p] += s2 * g[p] * v;
                for q in 0..n {
                    jtj[(p, q)] += s2 * g[p] * g[q];
                }
            }
        });
        (cost, open + oe)
    }

    fn jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        let jp = self.paper.jacobian(x);
        let n = x.len();
        let mut j = DMatrix::zeros(jp.nrows() + self.n_extra_rows(), n);
        j.rows_mut(0, jp.nrows()).copy_from(&jp);
        let mut row = jp.nrows();
        self.for_each_extra(x, |_, g, s| {
            for c in 0..n {
                j[(row, c)] = s * g[c];
            }
            row += 1;
        });
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::synthetic::{protocol, Perturbation, ProtocolShape};
    use exocal_testkit::twin_device;

    /// The phase names a pipeline's `[extended] phases` may hold are the candidates'.
    #[test]
    fn the_settings_know_every_candidate_by_its_name() {
        let names: Vec<&str> = Candidate::ALL.iter().map(|c| c.name()).collect();
        assert_eq!(names, crate::settings::EXTENDED_PHASES);
        let mut s = ExtendedSettings::default();
        assert_eq!(s.check(), Ok(()));
        s.phases = vec!["fist".into(), "pirouette".into()];
        let e = s.check().unwrap_err().to_string();
        assert!(e.contains("extended.phases") && e.contains("pirouette"), "{e}");
    }

    /// The paper's free directions are free on noise-free data (σ_min ≈ 0 relative to the
    /// largest), and each single-digit candidate closes its digit's: σ_min rises by orders
    /// of magnitude and the free direction gets a finite standard error without a prior.
    #[test]
    fn each_candidate_determines_its_digits_free_direction() {
        let dev = twin_device();
        let s = ExtendedSettings::default();
        for digit in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(digit).unwrap();
            let l2 = m.nominal_segments[1];
            let shape = ProtocolShape::for_kind(m.kind);
            let data = protocol(m, &m.nominal_links, l2, &shape, &Perturbation::default()).unwrap();
            let d = design_digit(m, &data, &m.nominal_links, l2, &Unmodelled::NONE, &s);
            let paper = &d.designs[0];
            assert_eq!(paper.phases, "paper");
            let expected = if digit == Digit::Index { "x2 − x3" } else { "x1 + x2" };
            assert!(
                d.free_direction.starts_with(expected) || d.free_direction.contains(expected),
                "{digit}: {}",
                d.free_direction
            );
            assert!(d.designs.len() >= 2, "{digit}: candidates apply");
            for c in &d.designs[1..] {
                assert!(
                    c.min_singular_value > 1e3 * paper.min_singular_value.max(1e-12),
                    "{digit} {}: {} vs {}",
                    c.phases,
                    c.min_singular_value,
                    paper.min_singular_value
                );
                assert!(c.free_direction_se_mm.is_some_and(|v| v.is_finite()), "{digit} {}", c.phases);
                assert_eq!(c.not_closed, 0, "{digit} {}: the planned motion closes with the nominal links", c.phases);
            }
        }
    }

    /// A recorded sample the linkage cannot close adds nothing to a phase's information
    /// (it only counts in the phase's 1/N), and never a NaN.
    #[test]
    fn phase_information_leaves_out_samples_that_do_not_close() {
        let dev = twin_device();
        let s = ExtendedSettings::default();
        let e = PhaseErrors::from_settings(&s);
        for digit in [Digit::Index, Digit::Thumb] {
            let m = dev.digit(digit).unwrap();
            let l2 = m.nominal_segments[1];
            let c = Candidate::ALL.into_iter().find(|c| c.kind() == Some(m.kind)).unwrap();
            let (readings, _) = planned_readings(c, m, &m.nominal_links, l2, &s);
            let w = vec![1.0; c.terms(m).len()];
            let (a0, _) = phase_information(c, m, &m.nominal_links, l2, &readings, &w, &e);
            let grid = (0..13).map(|i| -3.0 + 0.5 * i as f64);
            let open = grid
                .clone()
                .flat_map(|a| grid.clone().flat_map(move |b| (0..13).map(move |g| (a, b, -3.0 + 0.5 * g as f64))))
                .map(|(alpha2, beta2, gamma2)| Sensors { alpha2, beta2, gamma2, delta1: 0.0, delta2: 0.0 })
                .find(|q| {
                    let mut closed = true;
                    for_each_row(m, &m.nominal_links, l2, std::slice::from_ref(q), &c.terms(m), |_, _, _, _, k| {
                        closed &= k
                    });
                    !closed
                })
                .expect("a reading the linkage cannot close");
            let mut with = readings.clone();
            with.push(open);
            let (a1, b1) = phase_information(c, m, &m.nominal_links, l2, &with, &w, &e);
            assert!(a1.iter().chain(b1.iter()).all(|v| v.is_finite()), "{digit}: non-finite information");
            let scale = readings.len() as f64 / with.len() as f64;
            assert!((&a1 - &a0 * scale).abs().max() <= 1e-9 * a0.abs().max(), "{digit}: A changed beyond 1/N");
        }
    }

    /// The extended problem's normal equations are those of its Jacobian and residuals.
    #[test]
    fn extended_normal_equations_match_the_jacobian() {
        let dev = twin_device();
        let s = ExtendedSettings::default();
        for (digit, c) in [(Digit::Index, Candidate::PipFlexion), (Digit::Thumb, Candidate::Opposition)] {
            let m = dev.digit(digit).unwrap();
            let l2 = m.nominal_segments[1];
            let shape = ProtocolShape::for_kind(m.kind);
            let pert = Perturbation { noise_rad: 0.2f64.to_radians(), seed: 3, ..Perturbation::default() };
            let data = protocol(m, &m.nominal_links, l2, &shape, &pert).unwrap();
            let (readings, _) = planned_readings(c, m, &m.nominal_links, l2, &s);
            let phases = vec![ExtraPhase {
                candidate: c,
                data: PhaseData { time_s: vec![0.0; readings.len()], sensors: readings },
            }];
            let pre = PreparedData::new(m, &data);
            let w: Vec<f64> = (0..n_weights(m, &phases)).map(|k| 0.5 + k as f64).collect();
            let p = ExtendedProblem::new(m, &data, &pre, &phases, &w, Prior::new(m, 18.0, &Default::default()), l2);
            let mut x = m.nominal_links.clone();
            x[2] += 1.0;
            let n = x.len();
            let (mut a, mut g) = (DMatrix::zeros(n, n), DVector::zeros(n));
            let (cost, _) = p.normal_equations(&x, &mut a, &mut g);
            let j = p.jacobian(&x);
            let mut r = vec![0.0; p.n_residuals()];
            p.residuals(&x, &mut r);
            let r = DVector::from_vec(r);
            let (jtj, jtr) = (j.transpose() * &j, j.transpose() * &r);
            assert!((cost - r.norm_squared()).abs() <= 1e-9 * cost.max(1e-12), "{digit}: cost");
            assert!((a - jtj).abs().max() <= 1e-8 * (1.0 + p.paper().n_residuals() as f64) * 1e-3, "{digit}: JᵀJ");
            assert!((g - jtr).abs().max() <= 1e-9, "{digit}: Jᵀr");
            assert!((p.cost(&x).0 - cost).abs() <= 1e-9 * cost.max(1e-12), "{digit}: cost()");
        }
    }
}
