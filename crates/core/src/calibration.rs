//! What a calibration found, as the links file records it per digit (docs/formats.md §7):
//! why the solver stopped ([`Termination`]), the resolved prior ([`Prior`], docs/model.md §4),
//! the identifiability summary ([`Identifiability`], docs/model.md §5) and the residual
//! baseline the online adaptation follows the change from ([`Baseline`], docs/model.md §8).
//! Plain data shared by the calibration that fills them, the links file that stores them
//! and the tracking that reads them back.

use crate::geometry::wrap;
use crate::model::{DigitKind, DigitModel};
use crate::protocol::CalibrationData;
use crate::settings::PriorSettings;
use serde::{Deserialize, Serialize};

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
    Converged {
        criterion: Criterion,
    },
    MaxIterations,
    /// The function-evaluation limit was reached (BFGS: fminunc's `MaxFunctionEvaluations`).
    MaxEvaluations,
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
            Termination::MaxEvaluations => write!(f, "maximum function evaluations reached"),
            Termination::Stalled => write!(f, "stalled (no acceptable step)"),
        }
    }
}

/// The resolved prior of one digit: per link mean p̄ \[mm\], σ \[mm\] and λ.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Prior {
    pub mean_mm: Vec<f64>,
    pub sigma_mm: Vec<f64>,
    pub lambda: Vec<f64>,
}

impl Prior {
    /// x2: p̄ = Buchholz ratio × hand length (`segments_for_hand(hl)[0]`), σ = fraction of
    /// it; every other link: p̄ = nominal, σ = `other_sigma_mm`.
    pub fn new(model: &DigitModel, hand_length_cm: f64, s: &PriorSettings) -> Prior {
        let n = model.kind.n_links();
        let mut mean_mm = model.nominal_links.clone();
        let mut sigma_mm = vec![s.other_sigma_mm; n];
        let mut lambda = vec![s.other_lambda; n];
        let l1 = model.segments_for_hand(hand_length_cm)[0];
        mean_mm[2] = l1;
        sigma_mm[2] = s.x2_sigma_fraction * l1;
        lambda[2] = s.x2_lambda;
        Prior { mean_mm, sigma_mm, lambda }
    }

    /// No prior rows at all (λ = 0): the paper's cost.
    pub fn none(model: &DigitModel) -> Prior {
        let n = model.kind.n_links();
        Prior { mean_mm: model.nominal_links.clone(), sigma_mm: vec![1.0; n], lambda: vec![0.0; n] }
    }

    /// Row scale `sqrt(λ_j)/σ_j` \[1/mm\].
    pub fn scale(&self, j: usize) -> f64 {
        self.lambda[j].sqrt() / self.sigma_mm[j]
    }
}

/// A near-null direction of the data Jacobian.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct NullDirection {
    /// Its singular value, relative to the largest.
    pub relative_singular_value: f64,
    /// The right singular vector per link, scaled so its largest |component| is 1 and its
    /// first significant component is positive.
    pub vector: Vec<f64>,
    /// Readable form with link names, e.g. `x2 − x3` (components below 0.05 omitted).
    pub description: String,
}

/// A pair of strongly correlated links.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CorrelatedPair {
    pub a: String,
    pub b: String,
    pub correlation: f64,
}

/// The identifiability summary of one calibration.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Identifiability {
    /// Link names in parameter order.
    pub links: Vec<String>,
    /// Singular values of the weighted data Jacobian, descending.
    pub singular_values: Vec<f64>,
    /// `σ_max/σ_min` of the data Jacobian (+∞ as `None` when σ_min = 0).
    pub condition_number: Option<f64>,
    /// Standard errors \[mm\] from `s²(JᵀJ)⁻¹` with the prior rows; `None` if singular.
    /// A link whose standard error is not a number is written `null` and read back as NaN.
    #[serde(default, deserialize_with = "null_as_nan::option_vec")]
    pub standard_errors_mm: Option<Vec<f64>>,
    /// What the standard errors were computed from.
    pub standard_errors_basis: String,
    /// Effective sample size `N_eff,k` per cost term (weight order; 0 for a zero weight).
    #[serde(default)]
    pub effective_samples: Vec<f64>,
    /// Pairs with |correlation| > 0.95 (from the same covariance).
    pub correlated_pairs: Vec<CorrelatedPair>,
    /// Right singular vectors with σ < 1e-6·σ_max.
    pub near_null: Vec<NullDirection>,
}

/// The residual the calibrated links leave at calibration, per redundant sensor:
/// `b_j(θ) = c0_j + c1_j·θ_MCP` \[rad, rad/rad\] (θ_MCP = θ1 finger, θ2 thumb).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Baseline {
    pub offset_rad: [f64; 2],
    pub slope: [f64; 2],
    /// Range of each modelled joint's estimate over the calibration recordings \[rad\]:
    /// the poses the baseline was learnt on. A row updates only where every joint
    /// estimate lies within its range widened by the margin and by two standard
    /// deviations of the estimate due to the adapted links' uncertainty (slippage shifts
    /// the estimates too).
    pub joint_range_rad: [[f64; 2]; 3],
}

/// The joint slot whose angle the baseline depends on (the MCP).
pub fn mcp_slot(kind: DigitKind) -> usize {
    match kind {
        DigitKind::Finger => 0,
        DigitKind::Thumb => 1,
    }
}

impl Baseline {
    /// Least-squares fit over both calibration phases at the calibrated links.
    pub fn fit(model: &DigitModel, links: &[f64], l2: f64, data: &CalibrationData) -> Baseline {
        let slot = mcp_slot(model.kind);
        // Normal equations of [1 θ] per sensor.
        let (mut n, mut st, mut stt) = (0.0, 0.0, 0.0);
        let mut sr = [0.0; 2];
        let mut str_ = [0.0; 2];
        let mut range = [[f64::INFINITY, f64::NEG_INFINITY]; 3];
        for s in data.flat.sensors.iter().chain(&data.mcp.sensors) {
            let f = model.forward(links, l2, s);
            if !f.closed {
                continue;
            }
            for (r, x) in range.iter_mut().zip(f.theta) {
                r[0] = r[0].min(x);
                r[1] = r[1].max(x);
            }
            let t = f.theta[slot];
            let r = [wrap(f.delta_hat[0] - s.delta1), wrap(f.delta_hat[1] - s.delta2)];
            n += 1.0;
            st += t;
            stt += t * t;
            for j in 0..2 {
                sr[j] += r[j];
                str_[j] += t * r[j];
            }
        }
        let det = n * stt - st * st;
        if n < 2.0 || det.abs() < 1e-12 * n * n {
            let mean = if n > 0.0 { [sr[0] / n, sr[1] / n] } else { [0.0; 2] };
            return Baseline { offset_rad: mean, slope: [0.0; 2], joint_range_rad: range };
        }
        let mut b = Baseline { joint_range_rad: range, ..Default::default() };
        for j in 0..2 {
            b.offset_rad[j] = (stt * sr[j] - st * str_[j]) / det;
            b.slope[j] = (n * str_[j] - st * sr[j]) / det;
        }
        b
    }

    /// Whether joint `j`'s estimate lies within its calibrated range widened by `margin` \[rad\].
    #[inline]
    pub fn covers(&self, j: usize, theta: f64, margin: f64) -> bool {
        let [lo, hi] = self.joint_range_rad[j];
        theta >= lo - margin && theta <= hi + margin
    }

    /// The baseline residual at a pose.
    #[inline]
    pub fn at(&self, theta_mcp: f64) -> [f64; 2] {
        [self.offset_rad[0] + self.slope[0] * theta_mcp, self.offset_rad[1] + self.slope[1] * theta_mcp]
    }
}

/// Reading numbers that JSON wrote as `null`: serde_json writes a NaN or an infinity as
/// `null`, so a value that may be one reads `null` back as NaN (the value is not a number
/// either way).
pub mod null_as_nan {
    use serde::{Deserialize, Deserializer};

    /// A number, `null` as NaN.
    pub fn f64<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }

    /// A list of numbers, each `null` as NaN.
    pub fn vec<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        Ok(Vec::<Option<f64>>::deserialize(d)?.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect())
    }

    /// No list (`null`), or a list of numbers, each `null` as NaN.
    pub fn option_vec<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Vec<f64>>, D::Error> {
        Ok(Option::<Vec<Option<f64>>>::deserialize(d)?.map(|v| v.into_iter().map(|x| x.unwrap_or(f64::NAN)).collect()))
    }
}
