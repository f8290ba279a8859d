//! The solvers' shared vocabulary (docs/protocol.md §3): the [`LeastSquares`] problem
//! they minimise, why they stopped ([`Termination`]), what they return ([`SolveResult`])
//! and the argmin observer that logs the cost ([`CostLog`]). Levenberg–Marquardt
//! ([`super::lm`]) and BFGS ([`super::bfgs`]) both speak it, so a caller can swap one for
//! the other without caring which ran.

use crate::calibration::{Criterion, Termination};
use argmin::core::observers::Observe;
use argmin::core::{State, TerminationReason, KV};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// A least-squares problem: residuals, cost and normal equations at a point.
pub trait LeastSquares {
    /// Number of parameters n.
    fn n_params(&self) -> usize;
    /// Number of residual rows m.
    fn n_residuals(&self) -> usize;
    /// Residuals into `r` (length m); returns the number of samples that did not close.
    fn residuals(&self, x: &[f64], r: &mut [f64]) -> usize;
    /// `(‖r‖², not-closed count)`.
    fn cost(&self, x: &[f64]) -> (f64, usize);
    /// `‖r‖²` at each of `xs` into `out` (same length), each bit for bit what [`cost`]
    /// gives: a forward-difference gradient's n + 1 points in one pass over the data
    /// where the problem can do that (the default calls [`cost`] per point).
    ///
    /// [`cost`]: LeastSquares::cost
    fn costs(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        for (x, o) in xs.iter().zip(out) {
            *o = self.cost(x).0;
        }
    }
    /// Fill `JᵀJ` (n×n) and `Jᵀr` (n); returns `(‖r‖², not-closed count)`.
    fn normal_equations(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize);
    /// The full Jacobian (m×n).
    fn jacobian(&self, x: &[f64]) -> DMatrix<f64>;
}

impl<T: LeastSquares + ?Sized> LeastSquares for &T {
    fn n_params(&self) -> usize {
        (**self).n_params()
    }
    fn n_residuals(&self) -> usize {
        (**self).n_residuals()
    }
    fn residuals(&self, x: &[f64], r: &mut [f64]) -> usize {
        (**self).residuals(x, r)
    }
    fn cost(&self, x: &[f64]) -> (f64, usize) {
        (**self).cost(x)
    }
    fn costs(&self, xs: &[Vec<f64>], out: &mut [f64]) {
        (**self).costs(xs, out)
    }
    fn normal_equations(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize) {
        (**self).normal_equations(x, jtj, jtr)
    }
    fn jacobian(&self, x: &[f64]) -> DMatrix<f64> {
        (**self).jacobian(x)
    }
}

/// The solver's report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SolveResult {
    /// Final parameters.
    pub x: Vec<f64>,
    /// Final cost `‖r‖²`.
    pub cost: f64,
    /// Initial cost.
    pub initial_cost: f64,
    /// Trial steps taken (accepted + rejected).
    pub iterations: usize,
    /// Accepted steps.
    pub accepted: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// Samples not closed at the final point.
    pub not_closed: usize,
    /// Cost evaluations (argmin's counters; for LM one per normal-equations pass).
    #[serde(default)]
    pub evaluations: u64,
    /// Cost after each iteration, from the [`CostLog`] observer (empty when not logged).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cost_trace: Vec<f64>,
}

/// argmin observer that records the cost after every iteration (the progress log that
/// `exocal calibrate` writes into the links file).
#[derive(Clone, Debug, Default)]
pub struct CostLog(pub Arc<Mutex<Vec<f64>>>);

impl<I: State<Float = f64>> Observe<I> for CostLog {
    fn observe_iter(&mut self, state: &I, _kv: &KV) -> Result<(), argmin::core::Error> {
        if let Ok(mut v) = self.0.lock() {
            v.push(state.get_cost());
        }
        Ok(())
    }
}

impl CostLog {
    /// The recorded costs.
    pub fn take(&self) -> Vec<f64> {
        self.0.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
    }
}

pub(crate) fn reason(t: Termination) -> TerminationReason {
    match t {
        Termination::Converged { .. } => TerminationReason::SolverConverged,
        Termination::MaxIterations => TerminationReason::MaxItersReached,
        Termination::MaxEvaluations => TerminationReason::SolverExit("maximum function evaluations".into()),
        Termination::Stalled => TerminationReason::SolverExit("stalled".into()),
    }
}

/// Map argmin's termination reason onto ours; `own` is what the solver itself decided.
pub(crate) fn termination_from(reason: Option<&TerminationReason>, own: Option<Termination>) -> Termination {
    match (reason, own) {
        (Some(TerminationReason::MaxItersReached), _) => Termination::MaxIterations,
        (Some(TerminationReason::SolverConverged), Some(t @ Termination::Converged { .. })) => t,
        (Some(TerminationReason::SolverConverged), _) => Termination::Converged { criterion: Criterion::Gradient },
        (Some(TerminationReason::SolverExit(_)), Some(t)) => t,
        _ => Termination::Stalled,
    }
}
