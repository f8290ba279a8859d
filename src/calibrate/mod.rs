//! Calibration of the virtual links from the two-phase protocol (docs/protocol.md §3).
//!
//! - [`input`]: calibration recordings → [`CalibrationData`]
//!   (decimation, length and stillness checks).
//! - [`problem`]: the weighted least-squares problem: residuals `sqrt(w_k/N_phase)·Δ`, the
//!   prior rows, and their exact Jacobian (dual numbers).
//! - [`lm`]: a Levenberg–Marquardt solver for any [`lm::LeastSquares`] problem.
//! - [`diagnostics`]: identifiability at the optimum (singular values, standard errors,
//!   correlated pairs, near-null directions).
//! - [`synthetic`]: noise-free protocol and tracking data from the inverse model, for tests
//!   and benches.
//! - [`run`]: the `exocal calibrate` command; [`checks`]: its identifiability checks (exit 1).
//!
//! The problem is apart from the solver (STYLE.md): [`calibrate_digit`] is the one place
//! that puts them together with the settings of the pipeline file.

pub mod checks;
pub mod diagnostics;
pub mod input;
pub mod lm;
pub mod problem;
pub mod run;
pub mod synthetic;

use crate::model::DigitModel;
use crate::protocol::CalibrationData;
use serde::{Deserialize, Serialize};

pub use crate::settings::CalibrationSettings;
pub use diagnostics::Identifiability;
pub use input::InputChecks;
pub use lm::{Criterion, LmResult, SolverSettings, Termination};
pub use problem::{CalibrationProblem, PreparedData, Prior, PriorSettings};

/// One digit's calibration: the solver's result and the identifiability at the optimum.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Calibration {
    /// Calibrated virtual links \[mm\].
    pub links_mm: Vec<f64>,
    /// The solver's report (final cost includes the prior rows).
    pub solve: LmResult,
    /// Data part of the final cost: `Σ_k w_k·mean_i Δ_k²` (the paper's f) \[rad²\].
    pub data_cost: f64,
    /// Samples whose linkage did not close at the optimum.
    pub not_closed: usize,
}

/// Calibrate one digit from the nominal links (docs/protocol.md §3).
///
/// * `weights` — one per cost term (6 finger, 8 thumb), ≥ 0
/// * `hand_length_cm` — anchors the x2 prior (Buchholz ratio × hand length)
/// * `l2` — thumb segment-2 length that places J3 \[mm\] (ignored for a finger)
pub fn calibrate_digit(
    model: &DigitModel,
    data: &CalibrationData,
    weights: &[f64],
    hand_length_cm: f64,
    l2: f64,
    settings: &CalibrationSettings,
) -> Calibration {
    let prior = Prior::new(model, hand_length_cm, &settings.prior);
    finish(model, CalibrationProblem::new(model, data, weights, prior, l2), settings)
}

/// [`calibrate_digit`] with the recordings' sensor-only terms computed once
/// (`PreparedData::new(model, data)`), for many weight draws on the same recordings.
/// Same result as [`calibrate_digit`].
pub fn calibrate_prepared(
    model: &DigitModel,
    data: &CalibrationData,
    pre: &PreparedData,
    weights: &[f64],
    hand_length_cm: f64,
    l2: f64,
    settings: &CalibrationSettings,
) -> Calibration {
    let prior = Prior::new(model, hand_length_cm, &settings.prior);
    finish(model, CalibrationProblem::with_prepared(model, data, pre, weights, prior, l2), settings)
}

/// Solve from the nominal links; the data cost is the final cost less the prior's share
/// (no extra pass over the samples).
fn finish(model: &DigitModel, problem: CalibrationProblem<'_>, settings: &CalibrationSettings) -> Calibration {
    let solve = lm::solve(&problem, &model.nominal_links, &settings.solver);
    let data_cost = solve.cost - problem.prior_cost(&solve.x);
    let not_closed = solve.not_closed;
    Calibration { links_mm: solve.x.clone(), solve, data_cost, not_closed }
}

#[cfg(test)]
pub(crate) mod tests;
