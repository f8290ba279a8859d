//! The paper's solver family (docs/protocol.md §3: "the paper used MATLAB `fminunc`
//! (quasi-Newton)"): argmin's BFGS with a Moré–Thuente or an interpolating line search, run by argmin's
//! [`Executor`], minimising `F(x) = ‖r(x)‖²` of any [`LeastSquares`] problem, stopped by
//! the rules of `fminunc`'s quasi-Newton algorithm.
//!
//! Mapping of MATLAB `fminunc` options (R2016a+ names, quasi-Newton defaults) onto
//! [`BfgsSettings`] and how each is applied after every iteration (and the first one at
//! the start point):
//!
//! | fminunc option | default | here | test |
//! |---|---|---|---|
//! | `OptimalityTolerance` | 1e-6 | `optimality_tolerance` | `‖∇F(x_k)‖∞ ≤ tol·max(1, ‖∇F(x_0)‖∞)` (fminunc's *relative* first-order optimality) → `Converged{Gradient}` |
//! | `StepTolerance` | 1e-6 | `step_tolerance` | `‖x_k − x_{k−1}‖₂ < tol·(1 + ‖x_{k−1}‖₂)` → `Converged{Step}` |
//! | `FunctionTolerance` | 1e-6 | `function_tolerance` (default 0 = off) | `|F_k − F_{k−1}| < tol·max(1, |F_{k−1}|)` → `Converged{Cost}` |
//! | `MaxIterations` | 400 | `max_iterations` | argmin's `max_iters` → `MaxIterations` |
//! | `MaxFunctionEvaluations` | 100·n | `max_function_evaluations_per_param`·n | cost evaluations (+ n per forward-difference gradient) → `MaxEvaluations` |
//! | `SpecifyObjectiveGradient` | false (forward differences) | `gradient` | `exact` (dual numbers) or `forward_difference` (step `sqrt(eps)·max(|x_j|, 1)`) |
//!
//! | (line search) | quadratic/cubic interpolation | `line_search` | `more_thuente` (default) or `interpolating` (below) |
//!
//! **Two line searches, and why argmin's BFGS spends its budget fast**. With
//! `more_thuente`, argmin's Moré–Thuente (c1 = 1e-4, c2 = 0.9) evaluates cost *and*
//! gradient at every trial point, starts every search at α = 1 (argmin's BFGS clones the
//! line search each iteration, so nothing carries over), and argmin's BFGS then evaluates
//! the gradient *again* at the accepted point. Measured on the twin (`cargo bench --bench
//! bfgs`, 28 paper-exact problems): 1.00–1.07 trials per iteration, so the iteration
//! costs `(1 + n) + n` evaluations with forward differences — 13.2–13.6 for the index
//! (n = 6), 17.2–17.8 for the thumb (n = 8) — not two trials, and the 100·n budget ends
//! after ≈ 45 iterations. Test: `line_searches_spend_evaluations_as_documented`.
//!
//! `interpolating` ([`super::linesearch::Interpolating`]) is closer to `fminunc`'s
//! documented line search: the cost alone at each trial, quadratic then cubic
//! interpolation after a rejection, the first trial step from the previous iteration's
//! decrease (as SciPy's BFGS), and, since the Wolfe curvature condition is not enforced, a
//! curvature safeguard: the inverse-Hessian update is skipped when
//! `sᵀy ≤ sqrt(ε)·‖s‖‖y‖`. An iteration whose first trial is accepted costs `1 + n`
//! evaluations (7.1 per iteration on the index, 9.1 on the thumb), what `fminunc` spends
//! when its first trial is accepted (one cost and one forward-difference gradient at the
//! new point, which then serves the next iteration). Under the same budget it takes ≈ 85
//! iterations instead of ≈ 45, and on the index it reaches the minimum of the cost in most
//! problems (excess ≤ 0.05 % in 10 of 14) where Moré–Thuente stops 2–99 % above it. The
//! cross-check against SciPy's `minimize(method="BFGS")` under the same rules
//! (`benches/scipy_bfgs_peer.sh`) is in docs/protocol.md §3.
//!
//! Other differences from fminunc that remain: the initial inverse Hessian is the
//! identity. `FunctionTolerance` is kept but off by default: the
//! brief that introduced this solver maps only the four limits above. The units of the
//! cost matter for the absolute part of the optimality test: `F` is in rad² (docs/protocol.md §3),
//! so for every calibration of the study `max(1, ‖∇F(x_0)‖∞) = 1` and the optimality test
//! is `‖∇F‖∞ ≤ 1e-6` rad²/mm.
//!
//! The solver knows nothing about linkage closure (fminunc does not): a line-search
//! trial point where some samples do not close is scored with the clamped forward model
//! like any other. A line-search failure (e.g. a non-descent direction after a poor
//! BFGS update) ends the solve as `Stalled` at the last accepted point.

use super::linesearch::Interpolating;
use super::solver::{termination_from, CostLog, LeastSquares, SolveResult};
use crate::calibration::Termination;
use crate::settings::{BfgsSettings, GradientSource, LineSearchKind};
use argmin::core::observers::ObserverMode;
use argmin::core::{CostFunction, Executor, Gradient, IterState, Problem, Solver, State, TerminationStatus, KV};
use argmin::solver::linesearch::{LineSearch, MoreThuenteLineSearch};
use argmin::solver::quasinewton::BFGS;
use nalgebra::{DMatrix, DVector};

/// `F(x) = ‖r(x)‖²` and its gradient `2·Jᵀr` for argmin.
pub(super) struct Objective<'a, P: LeastSquares> {
    problem: &'a P,
    gradient: GradientSource,
}

impl<P: LeastSquares> CostFunction for Objective<'_, P> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.problem.cost(x).0)
    }
}

impl<P: LeastSquares> Gradient for Objective<'_, P> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, x: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        let n = x.len();
        match self.gradient {
            GradientSource::Exact => {
                let mut a = DMatrix::zeros(n, n);
                let mut g = DVector::zeros(n);
                self.problem.normal_equations(x, &mut a, &mut g);
                Ok(g.iter().map(|v| 2.0 * v).collect())
            }
            GradientSource::ForwardDifference => {
                // x and its n forward points in one pass over the data (bit for bit n + 1
                // separate cost passes); `x` itself is the iterate, whose cost fminunc
                // already has, so only the n forward points are counted.
                let h: Vec<f64> = x
                    .iter()
                    .map(|&v| f64::EPSILON.sqrt() * v.abs().max(1.0) * if v < 0.0 { -1.0 } else { 1.0 })
                    .collect();
                let mut points = Vec::with_capacity(n + 1);
                points.push(x.clone());
                for j in 0..n {
                    let mut xp = x.clone();
                    xp[j] = x[j] + h[j];
                    points.push(xp);
                }
                let mut f = vec![0.0; n + 1];
                self.problem.costs(&points, &mut f);
                Ok((0..n).map(|j| (f[j + 1] - f[0]) / (points[j + 1][j] - x[j])).collect())
            }
        }
    }
}

/// argmin state of the BFGS solve: parameters, gradient, inverse Hessian as `Vec`s.
type BfgsState = IterState<Vec<f64>, Vec<f64>, (), Vec<Vec<f64>>, (), f64>;
/// argmin state of a line search inside one BFGS iteration.
type LineState = IterState<Vec<f64>, Vec<f64>, (), (), (), f64>;

/// argmin's BFGS (line search `L`) with fminunc's stopping rules (module documentation).
struct FminuncBfgs<L> {
    bfgs: BFGS<L, f64>,
    settings: BfgsSettings,
    /// `max(1, ‖∇F(x_0)‖∞)`.
    gradient_scale: f64,
    /// Cost evaluations per gradient evaluation (0 exact, n forward differences).
    evals_per_gradient: u64,
    max_evaluations: u64,
    /// Keep the previous inverse Hessian when `sᵀy` is not safely positive (the
    /// interpolating line search does not enforce the Wolfe curvature condition).
    curvature_safeguard: bool,
    /// BFGS updates skipped by the safeguard.
    skipped_updates: u64,
    status: Option<Termination>,
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

fn l2(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// argmin's function counts of a solve: cost calls and gradient calls.
fn counts(state: &BfgsState) -> Counts {
    let c = state.get_func_counts();
    Counts {
        cost_calls: c.get("cost_count").copied().unwrap_or(0),
        gradient_calls: c.get("gradient_count").copied().unwrap_or(0),
        skipped_updates: 0,
    }
}

impl<L> FminuncBfgs<L> {
    fn evaluations(&self, state: &BfgsState) -> u64 {
        let c = counts(state);
        c.cost_calls + self.evals_per_gradient * c.gradient_calls
    }
}

/// `sᵀy > sqrt(ε)·‖s‖₂·‖y‖₂`: the pair may update the inverse Hessian and keep it positive
/// definite (Nocedal & Wright 2006, §6.1: skipping the update is the usual safeguard).
fn curvature_ok(s: &[f64], y: &[f64]) -> bool {
    let sy: f64 = s.iter().zip(y).map(|(a, b)| a * b).sum();
    sy > f64::EPSILON.sqrt() * l2(s) * l2(y)
}

impl<O, L> Solver<O, BfgsState> for FminuncBfgs<L>
where
    O: CostFunction<Param = Vec<f64>, Output = f64> + Gradient<Param = Vec<f64>, Gradient = Vec<f64>>,
    L: Clone + LineSearch<Vec<f64>, f64> + Solver<O, LineState>,
{
    const NAME: &'static str = "BFGS (argmin), fminunc stopping rules";

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        state: BfgsState,
    ) -> Result<(BfgsState, Option<KV>), argmin::core::Error> {
        let (state, kv) = self.bfgs.init(problem, state)?;
        self.gradient_scale = state.get_gradient().map(|g| inf_norm(g)).unwrap_or(0.0).max(1.0);
        if !state.get_cost().is_finite() {
            self.status = Some(Termination::Stalled);
        }
        Ok((state, kv))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: BfgsState,
    ) -> Result<(BfgsState, Option<KV>), argmin::core::Error> {
        let backup = state.clone();
        match self.bfgs.next_iter(problem, state) {
            Ok((mut st, kv))
                if st.get_cost().is_finite() && st.get_param().is_some_and(|p| p.iter().all(|v| v.is_finite())) =>
            {
                if self.curvature_safeguard {
                    let pairs = (backup.get_param(), st.get_param(), backup.get_gradient(), st.get_gradient());
                    if let (Some(x0), Some(x1), Some(g0), Some(g1)) = pairs {
                        let sk: Vec<f64> = x1.iter().zip(x0).map(|(a, b)| a - b).collect();
                        let yk: Vec<f64> = g1.iter().zip(g0).map(|(a, b)| a - b).collect();
                        if !curvature_ok(&sk, &yk) {
                            self.skipped_updates += 1;
                            st = st.inv_hessian(backup.get_inv_hessian().cloned().unwrap_or_default());
                        }
                    }
                }
                Ok((st, kv))
            }
            // A failed line search (or a non-finite point): stop at the last good point.
            _ => {
                self.status = Some(Termination::Stalled);
                Ok((backup, None))
            }
        }
    }

    fn terminate(&mut self, state: &BfgsState) -> TerminationStatus {
        use crate::calibration::Criterion;
        if self.status.is_none() {
            let s = &self.settings;
            if let Some(g) = state.get_gradient() {
                if inf_norm(g) <= s.optimality_tolerance * self.gradient_scale {
                    self.status = Some(Termination::Converged { criterion: Criterion::Gradient });
                }
            }
            if self.status.is_none() {
                if let (Some(x), Some(xp)) = (state.get_param(), state.get_prev_param()) {
                    let step: Vec<f64> = x.iter().zip(xp).map(|(a, b)| a - b).collect();
                    if l2(&step) < s.step_tolerance * (1.0 + l2(xp)) {
                        self.status = Some(Termination::Converged { criterion: Criterion::Step });
                    }
                }
            }
            if self.status.is_none() && s.function_tolerance > 0.0 {
                let (f, fp) = (state.get_cost(), state.get_prev_cost());
                if fp.is_finite() && (f - fp).abs() < s.function_tolerance * fp.abs().max(1.0) {
                    self.status = Some(Termination::Converged { criterion: Criterion::Cost });
                }
            }
            if self.status.is_none() && self.evaluations(state) >= self.max_evaluations {
                self.status = Some(Termination::MaxEvaluations);
            }
        }
        match self.status {
            Some(Termination::Converged { .. }) => {
                TerminationStatus::Terminated(argmin::core::TerminationReason::SolverConverged)
            }
            Some(t) => TerminationStatus::Terminated(argmin::core::TerminationReason::SolverExit(t.to_string())),
            None => TerminationStatus::NotTerminated,
        }
    }
}

/// How a BFGS solve spent its evaluations: argmin's cost and gradient calls (each
/// forward-difference gradient call costs n cost evaluations) and the BFGS updates the
/// curvature safeguard skipped (interpolating line search only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counts {
    pub cost_calls: u64,
    pub gradient_calls: u64,
    pub skipped_updates: u64,
}

/// Minimise `‖r(x)‖²` from `x0` with BFGS under fminunc's stopping rules (module
/// documentation); `log` attaches a [`CostLog`] observer. `iterations` counts BFGS
/// iterations (each an accepted line-search step), `evaluations` cost evaluations as
/// fminunc counts them.
pub fn solve<P: LeastSquares>(problem: &P, x0: &[f64], s: &BfgsSettings, log: bool) -> SolveResult {
    solve_counted(problem, x0, s, log).0
}

/// [`solve`] and how it spent its evaluations ([`Counts`]).
pub fn solve_counted<P: LeastSquares>(problem: &P, x0: &[f64], s: &BfgsSettings, log: bool) -> (SolveResult, Counts) {
    match s.line_search {
        LineSearchKind::MoreThuente => run(problem, x0, s, log, MoreThuenteLineSearch::new(), false),
        LineSearchKind::Interpolating => run(problem, x0, s, log, Interpolating::default(), true),
    }
}

fn run<P, L>(problem: &P, x0: &[f64], s: &BfgsSettings, log: bool, line: L, safeguard: bool) -> (SolveResult, Counts)
where
    P: LeastSquares,
    L: Clone + LineSearch<Vec<f64>, f64> + for<'a> Solver<Objective<'a, P>, LineState>,
{
    let n = x0.len();
    let (initial_cost, _) = problem.cost(x0);
    let solver = FminuncBfgs {
        bfgs: BFGS::new(line),
        settings: s.clone(),
        gradient_scale: 1.0,
        evals_per_gradient: match s.gradient {
            GradientSource::Exact => 0,
            GradientSource::ForwardDifference => n as u64,
        },
        max_evaluations: (s.max_function_evaluations_per_param * n) as u64,
        curvature_safeguard: safeguard,
        skipped_updates: 0,
        status: None,
    };
    let eye: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect()).collect();
    let cost_log = CostLog::default();
    let mut exec = Executor::new(Objective { problem, gradient: s.gradient }, solver)
        .configure(|st| st.param(x0.to_vec()).inv_hessian(eye).max_iters(s.max_iterations as u64))
        .timer(false);
    if log {
        exec = exec.add_observer(cost_log.clone(), ObserverMode::Always);
    }
    let (x, iterations, termination, evaluations, counts) = match exec.run() {
        Ok(mut res) => {
            let termination = termination_from(res.state.get_termination_reason(), res.solver.status);
            let evaluations = res.solver.evaluations(&res.state);
            let c = Counts { skipped_updates: res.solver.skipped_updates, ..counts(&res.state) };
            let iterations = res.state.get_iter() as usize;
            let x = res.state.take_param().unwrap_or_else(|| x0.to_vec());
            (x, iterations, termination, evaluations, c)
        }
        Err(_) => (x0.to_vec(), 0, Termination::Stalled, 1, Counts::default()),
    };
    let (cost, not_closed) = problem.cost(&x);
    let result = SolveResult {
        x,
        cost,
        initial_cost,
        iterations,
        accepted: iterations,
        termination,
        not_closed,
        evaluations,
        cost_trace: cost_log.take(),
    };
    (result, counts)
}
