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
//! The solver is an argmin [`Solver`] ([`LevenbergMarquardt`]), run by argmin's
//! [`Executor`] ([`solve`]): one argmin iteration is one trial step (accepted or
//! rejected); argmin counts the iterations, enforces `max_iter`, calls the observers
//! ([`CostLog`]) and returns the termination reason, which [`solve`] maps onto
//! [`Termination`] (`SolverConverged` → `Converged{criterion}`, `MaxItersReached` →
//! `MaxIterations`, `SolverExit` → `Stalled`).
//!
//! Termination (non-convergence is a result, not an error):
//! - `Converged{Gradient}`: `‖Jᵀr‖∞ ≤ gtol`;
//! - `Converged{Step}`: `‖h‖ ≤ xtol·(‖x‖ + xtol)`;
//! - `Converged{Cost}`: an accepted step lowered F by ≤ `ftol·F`;
//! - `MaxIterations`: `max_iter` accepted-or-rejected trial steps;
//! - `Stalled`: the damping blew up (μ > 1e30) without an acceptable step, or F is not finite.

use super::solver::{reason, termination_from, CostLog, LeastSquares, SolveResult};
use crate::calibration::{Criterion, Termination};
use crate::settings::SolverSettings;
use argmin::core::observers::ObserverMode;
use argmin::core::{Executor, IterState, Problem, Solver, State, TerminationStatus, KV};
use nalgebra::{DMatrix, DVector};

/// The argmin state the LM solver runs in: parameters `Vec<f64>`, cost `f64`.
pub type LmState = IterState<Vec<f64>, (), (), (), (), f64>;

/// The Levenberg–Marquardt solver as an argmin [`Solver`] (see the module documentation).
/// It keeps the normal equations, the Marquardt scaling and the damping between
/// iterations; `status` is set when one of its own tests fires.
#[derive(Clone, Debug)]
pub struct LevenbergMarquardt {
    settings: SolverSettings,
    x: DVector<f64>,
    a: DMatrix<f64>,
    g: DVector<f64>,
    a_trial: DMatrix<f64>,
    g_trial: DVector<f64>,
    d: DVector<f64>,
    f: f64,
    open: usize,
    mu: f64,
    nu: f64,
    initial_cost: f64,
    accepted: usize,
    status: Option<Termination>,
}

impl LevenbergMarquardt {
    /// A solver with these tolerances (its `max_iter` is given to argmin's state).
    pub fn new(settings: &SolverSettings) -> Self {
        LevenbergMarquardt {
            settings: settings.clone(),
            x: DVector::zeros(0),
            a: DMatrix::zeros(0, 0),
            g: DVector::zeros(0),
            a_trial: DMatrix::zeros(0, 0),
            g_trial: DVector::zeros(0),
            d: DVector::zeros(0),
            f: f64::INFINITY,
            open: 0,
            mu: settings.initial_damping,
            nu: 2.0,
            initial_cost: f64::INFINITY,
            accepted: 0,
            status: None,
        }
    }

    fn normal_equations<P: LeastSquares>(
        problem: &mut Problem<P>,
        x: &DVector<f64>,
        a: &mut DMatrix<f64>,
        g: &mut DVector<f64>,
    ) -> Result<(f64, usize), argmin::core::Error> {
        problem.problem("cost_count", |p| Ok(p.normal_equations(x.as_slice(), a, g)))
    }
}

impl<P: LeastSquares> Solver<P, LmState> for LevenbergMarquardt {
    const NAME: &'static str = "Levenberg-Marquardt (exocal)";

    fn init(&mut self, problem: &mut Problem<P>, state: LmState) -> Result<(LmState, Option<KV>), argmin::core::Error> {
        let mut state = state;
        let x0 = state
            .take_param()
            .ok_or_else(|| argmin::core::Error::msg("Levenberg-Marquardt needs an initial parameter vector"))?;
        let n = x0.len();
        self.x = DVector::from_vec(x0);
        self.a = DMatrix::zeros(n, n);
        self.g = DVector::zeros(n);
        self.a_trial = DMatrix::zeros(n, n);
        self.g_trial = DVector::zeros(n);
        let (f, open) = Self::normal_equations(problem, &self.x, &mut self.a, &mut self.g)?;
        self.f = f;
        self.open = open;
        self.initial_cost = f;
        self.d = self.a.diagonal();
        if !f.is_finite() {
            self.status = Some(Termination::Stalled);
        }
        Ok((state.param(self.x.as_slice().to_vec()).cost(f), None))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<P>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), argmin::core::Error> {
        let s = &self.settings;
        let n = self.x.len();
        for j in 0..n {
            self.d[j] = self.d[j].max(self.a[(j, j)]);
        }
        let floor = 1e-12 * self.d.max().max(f64::MIN_POSITIVE);
        let mut m = self.a.clone();
        for j in 0..n {
            m[(j, j)] += self.mu * self.d[j].max(floor);
        }
        let h = match m.cholesky() {
            Some(ch) => ch.solve(&(-&self.g)),
            None => {
                self.mu *= self.nu;
                self.nu *= 2.0;
                if self.mu > 1e30 {
                    self.status = Some(Termination::Stalled);
                }
                return Ok((state.cost(self.f), None));
            }
        };
        if h.norm() <= s.xtol * (self.x.norm() + s.xtol) {
            self.status = Some(Termination::Converged { criterion: Criterion::Step });
            return Ok((state.cost(self.f), None));
        }
        let xn = &self.x + &h;
        // One pass at the trial point gives its cost and, if accepted, its normal equations
        // (rejections are rare, so a separate cost-only pass would cost more than it saves).
        let (fn_, open_n) = Self::normal_equations(problem, &xn, &mut self.a_trial, &mut self.g_trial)?;
        let predicted = -(2.0 * h.dot(&self.g) + h.dot(&(&self.a * &h)));
        let rho =
            if fn_.is_finite() && open_n <= self.open && predicted > 0.0 { (self.f - fn_) / predicted } else { -1.0 };
        if rho > 0.0 {
            let decrease = self.f - fn_;
            let f_old = self.f;
            self.x = xn;
            std::mem::swap(&mut self.a, &mut self.a_trial);
            std::mem::swap(&mut self.g, &mut self.g_trial);
            self.f = fn_;
            self.open = open_n;
            self.accepted += 1;
            self.mu *= (1.0f64 / 3.0).max(1.0 - (2.0 * rho - 1.0).powi(3));
            self.nu = 2.0;
            if decrease <= s.ftol * f_old {
                self.status = Some(Termination::Converged { criterion: Criterion::Cost });
            }
            return Ok((state.param(self.x.as_slice().to_vec()).cost(self.f), None));
        }
        self.mu *= self.nu;
        self.nu *= 2.0;
        if self.mu > 1e30 || !self.mu.is_finite() {
            self.status = Some(Termination::Stalled);
        }
        Ok((state.cost(self.f), None))
    }

    fn terminate(&mut self, _state: &LmState) -> TerminationStatus {
        if self.status.is_none() && self.g.amax() <= self.settings.gtol {
            self.status = Some(Termination::Converged { criterion: Criterion::Gradient });
        }
        match self.status {
            Some(t) => TerminationStatus::Terminated(reason(t)),
            None => TerminationStatus::NotTerminated,
        }
    }
}

/// Minimise `‖r(x)‖²` from `x0` with [`LevenbergMarquardt`] through argmin's
/// [`Executor`] (see the module documentation); `log` attaches a [`CostLog`] observer
/// and returns its trace in [`SolveResult::cost_trace`].
pub fn solve<P: LeastSquares>(problem: &P, x0: &[f64], s: &SolverSettings, log: bool) -> SolveResult {
    let cost_log = CostLog::default();
    let mut exec = Executor::new(problem, LevenbergMarquardt::new(s))
        .configure(|st| st.param(x0.to_vec()).max_iters(s.max_iter as u64))
        .timer(false);
    if log {
        exec = exec.add_observer(cost_log.clone(), ObserverMode::Always);
    }
    match exec.run() {
        Ok(res) => {
            let lm = &res.solver;
            let termination = termination_from(res.state.get_termination_reason(), lm.status);
            SolveResult {
                x: lm.x.as_slice().to_vec(),
                cost: lm.f,
                initial_cost: lm.initial_cost,
                iterations: res.state.get_iter() as usize,
                accepted: lm.accepted,
                termination,
                not_closed: lm.open,
                evaluations: res.state.get_func_counts().get("cost_count").copied().unwrap_or(0),
                cost_trace: cost_log.take(),
            }
        }
        // The problem never returns an error; an argmin error (e.g. a missing start) is
        // reported as a stalled solve at the start.
        Err(_) => {
            let (cost, not_closed) = problem.cost(x0);
            SolveResult {
                x: x0.to_vec(),
                cost,
                initial_cost: cost,
                iterations: 0,
                accepted: 0,
                termination: Termination::Stalled,
                not_closed,
                evaluations: 1,
                cost_trace: Vec::new(),
            }
        }
    }
}
