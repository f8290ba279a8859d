//! Identifiability at the optimum (docs/protocol.md §3): singular values and condition number of
//! the weighted data Jacobian, standard errors from `s²(JᵀJ)⁻¹`, strongly correlated
//! parameter pairs and the near-null directions.
//!
//! - The singular values, the condition number and the near-null directions are those of
//!   the **data** Jacobian alone (no prior rows): they say what the protocol determines.
//! - The standard errors and correlations use the Jacobian **with** the prior rows (so
//!   that `JᵀJ` is invertible when the data leave a direction free) and
//!   `s² = ‖r_data‖² / (m − n)`, `m` the number of data rows with a non-zero weight.
//!   Where even that `JᵀJ` is singular (λ = 0 on a free direction) they are `None`.

use super::lm::LeastSquares;
use super::problem::CalibrationProblem;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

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
    pub standard_errors_mm: Option<Vec<f64>>,
    /// What the standard errors were computed from.
    pub standard_errors_basis: String,
    /// Pairs with |correlation| > 0.95 (from the same covariance).
    pub correlated_pairs: Vec<CorrelatedPair>,
    /// Right singular vectors with σ < 1e-6·σ_max.
    pub near_null: Vec<NullDirection>,
}

/// Format a direction with link names: `x2 − x3`, `x1 + x2`, `0.52·y1 + x3`.
pub fn describe(vector: &[f64], names: &[&str]) -> String {
    let mut out = String::new();
    for (v, name) in vector.iter().zip(names) {
        if v.abs() < 0.05 {
            continue;
        }
        let mag = v.abs();
        let term = if (mag - 1.0).abs() < 0.005 { name.to_string() } else { format!("{mag:.2}·{name}") };
        if out.is_empty() {
            if *v < 0.0 {
                out.push('−');
            }
        } else {
            out.push_str(if *v < 0.0 { " − " } else { " + " });
        }
        out.push_str(&term);
    }
    out
}

/// The identifiability summary at `x` (usually the optimum).
pub fn identifiability(problem: &CalibrationProblem<'_>, x: &[f64]) -> Identifiability {
    let names = problem.model().kind.link_names();
    let n = x.len();
    let jd = problem.data_jacobian(x);
    let svd = jd.clone().svd(false, true);
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv: Vec<f64> = order.iter().map(|&i| svd.singular_values[i]).collect();
    let smax = sv.first().copied().unwrap_or(0.0);
    let smin = sv.last().copied().unwrap_or(0.0);
    let condition_number = (smin > 0.0).then(|| smax / smin);
    let mut near_null = Vec::new();
    if let Some(vt) = &svd.v_t {
        for &i in &order {
            let s = svd.singular_values[i];
            if s < 1e-6 * smax || smax == 0.0 {
                let row: Vec<f64> = (0..n).map(|c| vt[(i, c)]).collect();
                // Largest component ±1, first significant component positive.
                let big = row.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                let first = row.iter().copied().find(|v| v.abs() >= 0.05 * big).unwrap_or(1.0);
                let scale = if big > 0.0 { first.signum() / big } else { 1.0 };
                let vector: Vec<f64> = row.iter().map(|v| v * scale).collect();
                let description = describe(&vector, names);
                near_null.push(NullDirection {
                    relative_singular_value: if smax > 0.0 { s / smax } else { 0.0 },
                    vector,
                    description,
                });
            }
        }
    }
    // Standard errors with the prior rows.
    let j = problem.jacobian(x);
    let mut r = vec![0.0; problem.n_residuals()];
    problem.residuals(x, &mut r);
    let m_data = problem.n_data_rows();
    let rows_used = (0..m_data).filter(|&i| jd.row(i).iter().any(|v| *v != 0.0)).count();
    let rss: f64 = r[..m_data].iter().map(|v| v * v).sum();
    let dof = rows_used.saturating_sub(n).max(1) as f64;
    let s2 = rss / dof;
    let jtj: DMatrix<f64> = j.transpose() * &j;
    let jsvd = j.svd(false, false);
    let jmax = jsvd.singular_values.max();
    let jmin = jsvd.singular_values.min();
    let mut standard_errors_mm = None;
    let mut correlated_pairs = Vec::new();
    if jmin > 1e-10 * jmax {
        if let Some(inv) = jtj.try_inverse() {
            let cov = inv * s2;
            let se: Vec<f64> = (0..n).map(|i| cov[(i, i)].max(0.0).sqrt()).collect();
            for a in 0..n {
                for b in a + 1..n {
                    let den = (cov[(a, a)] * cov[(b, b)]).sqrt();
                    if den > 0.0 {
                        let c = cov[(a, b)] / den;
                        if c.abs() > 0.95 {
                            correlated_pairs.push(CorrelatedPair {
                                a: names[a].into(),
                                b: names[b].into(),
                                correlation: c,
                            });
                        }
                    }
                }
            }
            standard_errors_mm = Some(se);
        }
    }
    Identifiability {
        links: names.iter().map(|s| s.to_string()).collect(),
        singular_values: sv,
        condition_number,
        standard_errors_mm,
        standard_errors_basis: "s²(JᵀJ)⁻¹ with J the weighted data Jacobian plus the prior rows, s² = ‖r_data‖²/(m − n) over the non-zero-weight data rows".into(),
        correlated_pairs,
        near_null,
    }
}
