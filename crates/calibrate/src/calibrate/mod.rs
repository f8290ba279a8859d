//! Calibration of the virtual links from the two-phase protocol (docs/protocol.md §3).
//!
//! - [`input`]: calibration recordings → [`CalibrationData`]
//!   (decimation, length and stillness checks).
//! - [`problem`]: the weighted least-squares problem: residuals `sqrt(w_k/N_phase)·Δ`, the
//!   prior rows, and their exact Jacobian (dual numbers).
//! - [`lm`]: a Levenberg–Marquardt solver for any [`lm::LeastSquares`] problem, as an
//!   argmin `Solver` run by argmin's `Executor`.
//! - [`bfgs`]: argmin's BFGS with a Moré–Thuente or an interpolating line search
//!   ([`linesearch`]), stopped like MATLAB `fminunc` (the paper's solver), for the same problems.
//! - [`diagnostics`]: identifiability at the optimum (singular values, standard errors,
//!   correlated pairs, near-null directions).
//! - [`extended`]: beyond the paper (docs/protocol.md §3.3): candidate phases that leave no
//!   link free, the information each adds (the protocol design) and the calibration
//!   problem with their terms.
//! - [`synthetic`]: noise-free protocol and tracking data from the inverse model, for tests
//!   and benches.
//! - [`run`]: the `exocal calibrate` command; [`checks`]: its identifiability checks (exit 1).
//!
//! The problem is apart from the solver: [`problem_for`] builds the problem
//! from the settings of the pipeline file (normalisation, prior scaled to the weights) and
//! [`calibrate_digit`] solves it with the chosen solver.
//!
//! **Prior strength and the weights' scale.** The data part of the cost scales with the
//! weights (averaged weights have a mean of ≈ 5, even weights 1), the prior rows do not;
//! so that the prior means the same thing whatever the scale of `w`, its λ_j are
//! multiplied by the mean weight `w̄ = mean_k w_k` (1 if all weights are 0). That is the
//! same minimiser as normalising the weights to mean 1 before they meet the prior, but
//! keeps the data cost the paper's `f` with the weights as drawn; the weights are
//! written to every output as drawn, the effective λ into the links file's `prior`.

pub mod bfgs;
pub mod checks;
pub mod diagnostics;
pub mod extended;
pub mod input;
mod kernels;
pub mod linesearch;
pub mod lm;
pub mod pinch;
pub mod problem;
pub mod run;
pub mod solver;
pub mod synthetic;

use crate::calibration::Prior;
use crate::model::DigitModel;
use crate::protocol::CalibrationData;
use crate::settings::{CalibrationSettings, Normalisation, SolverMethod};
use problem::{CalibrationProblem, PreparedData};
use serde::{Deserialize, Serialize};
use solver::SolveResult;

/// One digit's calibration: the solver's result and the identifiability at the optimum.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Calibration {
    /// Calibrated virtual links \[mm\].
    pub links_mm: Vec<f64>,
    /// The solver's report (final cost includes the prior rows).
    pub solve: SolveResult,
    /// Data part of the final cost: `Σ_k w_k·mean_i Δ_k²` (the paper's f; with
    /// `single_mean` one 1/N over both phases) \[rad²\].
    pub data_cost: f64,
    /// Samples whose linkage did not close at the optimum.
    pub not_closed: usize,
}

/// The mean weight `w̄` the prior is scaled by (1 when every weight is 0).
pub fn mean_weight(weights: &[f64]) -> f64 {
    let m = weights.iter().sum::<f64>() / weights.len().max(1) as f64;
    if m > 0.0 && m.is_finite() {
        m
    } else {
        1.0
    }
}

/// The resolved prior of a calibration: [`Prior::new`] with every λ multiplied by the
/// mean weight (module documentation).
pub fn prior_for(model: &DigitModel, hand_length_cm: f64, weights: &[f64], settings: &CalibrationSettings) -> Prior {
    let mut prior = Prior::new(model, hand_length_cm, &settings.prior);
    let wbar = mean_weight(weights);
    for l in &mut prior.lambda {
        *l *= wbar;
    }
    prior
}

/// Apply the settings' cost normalisation to a problem built with per-phase means.
fn normalise<'a>(
    problem: CalibrationProblem<'a>,
    data: &CalibrationData,
    settings: &CalibrationSettings,
) -> CalibrationProblem<'a> {
    match settings.normalisation {
        Normalisation::PerPhaseMean => problem,
        Normalisation::SingleMean => {
            // Row scale sqrt(w/N_phase) → sqrt(w/N): multiply by sqrt(N_phase/N).
            let (nf, nm) = (data.flat.sensors.len() as f64, data.mcp.sensors.len() as f64);
            let n = (nf + nm).max(1.0);
            problem.rescale_phases((nf.max(1.0) / n).sqrt(), (nm.max(1.0) / n).sqrt())
        }
    }
}

/// Solve a calibration problem from `x0` with the settings' solver; `log` records the
/// cost after each iteration (argmin observer).
pub fn solve(problem: &CalibrationProblem<'_>, x0: &[f64], settings: &CalibrationSettings, log: bool) -> SolveResult {
    match settings.solver.method {
        SolverMethod::Lm => lm::solve(problem, x0, &settings.solver, log),
        SolverMethod::Bfgs => bfgs::solve(problem, x0, &settings.solver.bfgs, log),
    }
}

/// One digit's calibration inputs (docs/protocol.md §3): its model, the two phases'
/// recordings, the subject's hand length (anchors the x2 prior, Buchholz ratio × hand
/// length), the thumb segment-2 length `l2` that places J3 \[mm\] (ignored for a finger)
/// and the settings. The weights (one per cost term: 6 finger, 8 thumb, ≥ 0) are given
/// per call, so one input serves every draw of the weight search.
#[derive(Clone, Copy, Debug)]
pub struct DigitInput<'a> {
    pub model: &'a DigitModel,
    pub data: &'a CalibrationData,
    pub hand_length_cm: f64,
    pub l2: f64,
    pub settings: &'a CalibrationSettings,
}

impl<'a> DigitInput<'a> {
    /// The inputs of one digit's calibration.
    pub fn new(
        model: &'a DigitModel,
        data: &'a CalibrationData,
        hand_length_cm: f64,
        l2: f64,
        settings: &'a CalibrationSettings,
    ) -> Self {
        DigitInput { model, data, hand_length_cm, l2, settings }
    }

    /// The calibration problem of the settings: weights, prior scaled to the weights, and
    /// the normalisation (per-phase means, or one 1/N over both phases).
    pub fn problem(&self, weights: &[f64]) -> CalibrationProblem<'a> {
        let prior = prior_for(self.model, self.hand_length_cm, weights, self.settings);
        normalise(CalibrationProblem::new(self.model, self.data, weights, prior, self.l2), self.data, self.settings)
    }

    /// [`problem`](Self::problem) with the recordings' sensor-only terms computed once
    /// (`PreparedData::new(model, data)`), for many weight draws on the same recordings.
    pub fn problem_prepared(&self, pre: &'a PreparedData, weights: &[f64]) -> CalibrationProblem<'a> {
        let prior = prior_for(self.model, self.hand_length_cm, weights, self.settings);
        let problem = CalibrationProblem::with_prepared(self.model, self.data, pre, weights, prior, self.l2);
        normalise(problem, self.data, self.settings)
    }

    /// Calibrate the digit from the nominal links with these weights.
    pub fn calibrate(&self, weights: &[f64]) -> Calibration {
        solve_problem(self.model, &self.problem(weights), self.settings, false)
    }

    /// [`calibrate`](Self::calibrate) on prepared data: the same result, faster.
    pub fn calibrate_prepared(&self, pre: &'a PreparedData, weights: &[f64]) -> Calibration {
        solve_problem(self.model, &self.problem_prepared(pre, weights), self.settings, false)
    }
}

/// Solve `problem` (from [`DigitInput::problem`]) from the nominal links with the settings' solver,
/// with the cost trace of every iteration when `log`; the data cost is the final cost less
/// the prior's share (no extra pass over the samples).
pub fn solve_problem(
    model: &DigitModel,
    problem: &CalibrationProblem<'_>,
    settings: &CalibrationSettings,
    log: bool,
) -> Calibration {
    let solve = solve(problem, &model.nominal_links, settings, log);
    let data_cost = solve.cost - problem.prior_cost(&solve.x);
    let not_closed = solve.not_closed;
    Calibration { links_mm: solve.x.clone(), solve, data_cost, not_closed }
}

#[cfg(test)]
pub(crate) mod tests;
