//! A Levenberg–Marquardt solver for small nonlinear least-squares problems
//! (docs/protocol.md §3: "a Levenberg–Marquardt … solve on residuals `sqrt(w_k/N_phase)·Δ`").
//!
//! Minimises `F(x) = ‖r(x)‖²`. Each iteration solves the damped normal equations
//! `(JᵀJ + μ·D)·h = −Jᵀr` by Cholesky, with Marquardt scaling `D = diag(d_j)`,
//! `d_j = max over iterations of (JᵀJ)_jj` (Moré 1978: monotone, so the scaling does not
//! chase a vanishing column), floored at `1e-12·max_j d_j`. The gain ratio
//! `ρ = (F(x) − F(x+h)) / (F(x) − ‖r + J·h‖²)` decides: `ρ > 0` accepts and updates
//! `μ ← μ·max(1/3, 1 − (2ρ − 1)³)`, `ν ← 2` (Nielsen 1999); otherwise `μ ← μ·ν`,
//! `ν ← 2ν`. A trial step at which more samples fail to close than at the current point
//! is rejected as if its cost were +∞ (from a closed start: any step that does not close
//! everywhere), so the solver never walks through a linkage that cannot assemble.
//!
//! Termination (non-convergence is a result, not an error, STYLE.md):
//! - `Converged{Gradient}`: `‖Jᵀr‖∞ ≤ gtol`;
//! - `Converged{Step}`: `‖h‖ ≤ xtol·(‖x‖ + xtol)`;
//! - `Converged{Cost}`: an accepted step lowered F by ≤ `ftol·F`;
//! - `MaxIterations`: `max_iter` accepted-or-rejected trial steps;
//! - `Stalled`: the damping blew up (μ > 1e30) without an acceptable step, or F is not finite.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

pub use crate::settings::SolverSettings;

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
    /// Fill `JᵀJ` (n×n) and `Jᵀr` (n); returns `(‖r‖², not-closed count)`.
    fn normal_equations(&self, x: &[f64], jtj: &mut DMatrix<f64>, jtr: &mut DVector<f64>) -> (f64, usize);
    /// The full Jacobian (m×n).
    fn jacobian(&self, x: &[f64]) -> DMatrix<f64>;
}

/// Which convergence test fired.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    Gradient,
    Step,
    Cost,
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    Converged { criterion: Criterion },
    MaxIterations,
    Stalled,
}

impl Termination {
    /// True for `Converged{…}`.
    pub fn converged(&self) -> bool {
        matches!(self, Termination::Converged { .. })
    }
}

impl std::fmt::Display for Termination {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Termination::Converged { criterion } => write!(f, "converged ({criterion:?} tolerance)"),
            Termination::MaxIterations => write!(f, "maximum iterations reached"),
            Termination::Stalled => write!(f, "stalled (no acceptable step)"),
        }
    }
}

/// The solver's report.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct LmResult {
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
}

/// Minimise `‖r(x)‖²` from `x0` (see the module documentation).
pub fn solve<P: LeastSquares>(problem: &P, x0: &[f64], s: &SolverSettings) -> LmResult {
    let n = problem.n_params();
    let mut x = DVector::from_column_slice(x0);
    let mut a = DMatrix::zeros(n, n);
    let mut g = DVector::zeros(n);
    let (mut f, mut open) = problem.normal_equations(x.as_slice(), &mut a, &mut g);
    let initial_cost = f;
    let mut d: DVector<f64> = a.diagonal();
    let mut mu = s.initial_damping;
    let mut nu = 2.0;
    let (mut iterations, mut accepted) = (0, 0);
    let finish = |x: DVector<f64>, f, iterations, accepted, termination, open| LmResult {
        x: x.as_slice().to_vec(),
        cost: f,
        initial_cost,
        iterations,
        accepted,
        termination,
        not_closed: open,
    };
    if !f.is_finite() {
        return finish(x, f, 0, 0, Termination::Stalled, open);
    }
    let mut m = DMatrix::zeros(n, n);
    let (mut a_trial, mut g_trial) = (DMatrix::zeros(n, n), DVector::zeros(n));
    loop {
        if g.amax() <= s.gtol {
            return finish(x, f, iterations, accepted, Termination::Converged { criterion: Criterion::Gradient }, open);
        }
        if iterations >= s.max_iter {
            return finish(x, f, iterations, accepted, Termination::MaxIterations, open);
        }
        iterations += 1;
        for j in 0..n {
            d[j] = d[j].max(a[(j, j)]);
        }
        let floor = 1e-12 * d.max().max(f64::MIN_POSITIVE);
        m.copy_from(&a);
        for j in 0..n {
            m[(j, j)] += mu * d[j].max(floor);
        }
        let h = match m.clone().cholesky() {
            Some(ch) => ch.solve(&(-&g)),
            None => {
                mu *= nu;
                nu *= 2.0;
                if mu > 1e30 {
                    return finish(x, f, iterations, accepted, Termination::Stalled, open);
                }
                continue;
            }
        };
        if h.norm() <= s.xtol * (x.norm() + s.xtol) {
            return finish(x, f, iterations, accepted, Termination::Converged { criterion: Criterion::Step }, open);
        }
        let xn = &x + &h;
        // One pass at the trial point gives its cost and, if accepted, its normal equations
        // (rejections are rare, so a separate cost-only pass would cost more than it saves).
        let (fn_, open_n) = problem.normal_equations(xn.as_slice(), &mut a_trial, &mut g_trial);
        let predicted = -(2.0 * h.dot(&g) + h.dot(&(&a * &h)));
        let rho = if fn_.is_finite() && open_n <= open && predicted > 0.0 { (f - fn_) / predicted } else { -1.0 };
        if rho > 0.0 {
            let decrease = f - fn_;
            let f_old = f;
            x = xn;
            std::mem::swap(&mut a, &mut a_trial);
            std::mem::swap(&mut g, &mut g_trial);
            f = fn_;
            open = open_n;
            accepted += 1;
            mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            nu = 2.0;
            if decrease <= s.ftol * f_old {
                return finish(x, f, iterations, accepted, Termination::Converged { criterion: Criterion::Cost }, open);
            }
        } else {
            mu *= nu;
            nu *= 2.0;
            if mu > 1e30 || !mu.is_finite() {
                return finish(x, f, iterations, accepted, Termination::Stalled, open);
            }
        }
    }
}
