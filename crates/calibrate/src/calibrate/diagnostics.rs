//! Identifiability at the optimum (docs/protocol.md §3): singular values and condition number of
//! the weighted data Jacobian, standard errors from `s²(JᵀJ)⁻¹`, strongly correlated
//! parameter pairs and the near-null directions.
//!
//! - The singular values, the condition number and the near-null directions are those of
//!   the **data** Jacobian alone (no prior rows): they say what the protocol determines.
//! - The standard errors and correlations are those of the *estimator* (the weighted
//!   least-squares solution with its prior), a sandwich covariance `A⁻¹·B·A⁻¹`, with data
//!   and prior rows on the one scale of the cost:
//!   - `A = Σ_rows J_rowᵀJ_row + diag(p_j)` — the Gauss–Newton Hessian of the cost (half),
//!     data rows `sqrt(c_k)·∂Δ/∂x` (`c_k = w_k/N_phase`, or `w_k/N`), prior rows
//!     `p_j = λ_j/σ_j²` (λ_j already scaled by the mean weight);
//!   - `B = Σ_k c_k·ŝ_k²·(N_k/N_eff,k)·Σ_{i} J_rowᵀJ_row + Σ_{k∈θ} σ_ref²·u_k·u_kᵀ +
//!     diag(p_j²·σ_j²)` — the variance of the cost's half-gradient when term k's residuals
//!     have variance `ŝ_k²` with `N_eff,k` effectively independent samples; when each joint
//!     reference of the protocol (flat hand 0°, thumb CMC ψ0, extended PIP/IP 0°) is itself
//!     off by an unknown constant of sd σ_ref (`reference_sd_deg`, pipeline file), with
//!     `u_k = sqrt(c_k)·Σ_i J_row` — an error the fit absorbs, so no residual shows it;
//!     `+ Σ_{k∈φ2} σ_g²·g_k·g_kᵀ` with `g_k = sqrt(c_k)·Σ_i J_row·q_i`, `q_i` the model's MCP
//!     angle at φ2 sample i: each φ2 term's residual may carry an unmodelled error
//!     proportional to the MCP angle, of unknown gain with sd σ_g (`mcp_gain_sd`, pipeline
//!     file) — what PIP/IP co-flexion, the interface tilting with flexion and soft-tissue
//!     compression do (docs/twin.md §5.3, errors 2–4); like the reference error it is
//!     systematic within the recording, so no residual autocorrelation reveals it;
//!     and when the prior mean p̄_j is off by σ_j (σ is the prior's stated uncertainty,
//!     λ only its strength);
//!   - `ŝ_k² = mean_i Δ_k,i² · M/(M − n)` from the **unscaled** residuals Δ \[rad\] of term k
//!     (M data rows with a non-zero weight, n links);
//!   - `N_eff,k = N_k / (1 + 2·Σ_{L≥1} ρ_L)`, ρ_L the (uncentred) autocorrelation of term
//!     k's residual series at lag L, summed while positive (Geyer's initial positive
//!     sequence), clamped to [1, N_k]. Uncentred, so a residual that is a constant bias over
//!     a static phase counts as about one observation, not N.
//!
//!   Why a sandwich, not `s²(JᵀJ)⁻¹`: the weights are not inverse noise variances, so the
//!   weighted solution is not the posterior mode of a model with those variances; the
//!   sandwich is the estimator's covariance whatever the weights. Where `A` is singular
//!   (λ = 0 on a free direction) the standard errors are `None`.

use super::problem::CalibrationProblem;
use super::solver::LeastSquares;
use crate::calibration::{CorrelatedPair, Identifiability, NullDirection};
use nalgebra::DMatrix;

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

/// The sizes of the errors the model does not know about, as the standard errors assume
/// them (a stated, "type B" uncertainty: no residual can show a constant or a
/// motion-proportional error, the fit absorbs it; module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unmodelled {
    /// σ_ref: sd of each protocol joint reference \[rad\].
    pub reference_sd_rad: f64,
    /// σ_g: sd of the gain of an error proportional to the MCP angle in each φ2 term \[rad/rad\].
    pub mcp_gain_sd: f64,
}

impl Unmodelled {
    /// No unmodelled error: the standard errors of the residual noise and the prior alone.
    pub const NONE: Unmodelled = Unmodelled { reference_sd_rad: 0.0, mcp_gain_sd: 0.0 };

    /// The pipeline's `reference_sd_deg` and `mcp_gain_sd`.
    pub fn from_settings(s: &crate::settings::CalibrationSettings) -> Unmodelled {
        Unmodelled { reference_sd_rad: s.reference_sd_deg.to_radians(), mcp_gain_sd: s.mcp_gain_sd }
    }
}

/// The identifiability summary at `x` (usually the optimum), with standard errors that
/// include the stated unmodelled errors `u` (module documentation).
pub fn identifiability(problem: &CalibrationProblem<'_>, x: &[f64], u: &Unmodelled) -> Identifiability {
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
    // Standard errors: the sandwich covariance of the estimator (module documentation).
    let (cov, effective_samples) = sandwich(problem, x, &jd, u);
    let mut standard_errors_mm = None;
    let mut correlated_pairs = Vec::new();
    if let Some(cov) = cov {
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
    Identifiability {
        links: names.iter().map(|s| s.to_string()).collect(),
        singular_values: sv,
        condition_number,
        standard_errors_mm,
        standard_errors_basis: format!("sandwich A⁻¹BA⁻¹ of the weighted estimator: A = JᵀJ + prior, B from unscaled per-term residual variances × N/N_eff (uncentred autocorrelation) + joint-reference uncertainty {:.2}° + MCP-proportional error of gain sd {} in the φ2 terms + prior-mean uncertainty σ", u.reference_sd_rad.to_degrees(), u.mcp_gain_sd),
        effective_samples,
        correlated_pairs,
        near_null,
    }
}

/// Effective sample size of a residual series: `N/(1 + 2·Σ ρ_L)` with the uncentred
/// autocorrelation ρ_L summed while positive, clamped to [1, N] (module documentation).
pub fn effective_sample_size(series: &[f64]) -> f64 {
    let n = series.len();
    if n == 0 {
        return 0.0;
    }
    let r0: f64 = series.iter().map(|v| v * v).sum();
    if r0 <= 0.0 {
        return n as f64;
    }
    let mut tau = 1.0;
    for lag in 1..n {
        let rho = series[..n - lag].iter().zip(&series[lag..]).map(|(a, b)| a * b).sum::<f64>() / r0;
        if rho <= 0.0 {
            break;
        }
        tau += 2.0 * rho;
    }
    (n as f64 / tau).clamp(1.0, n as f64)
}

/// The data rows' share of the sandwich: `A` (the Gauss–Newton Hessian of the data cost,
/// half) and `B` (the variance of its half-gradient) without the prior rows, and `N_eff` per
/// term (module documentation). For the protocol design, which stacks other phases' shares
/// on these (`super::extended`).
pub fn data_information(
    problem: &CalibrationProblem<'_>,
    x: &[f64],
    jd: &DMatrix<f64>,
    un: &Unmodelled,
) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>) {
    let reference_sd_rad = un.reference_sd_rad;
    let q = problem.mcp_phase_angles(x);
    let n = x.len();
    let mut r = vec![0.0; problem.n_residuals()];
    problem.residuals(x, &mut r);
    let layout = problem.row_layout();
    let rows_used: usize = layout.iter().map(|(ns, sc)| ns * sc.iter().filter(|s| s.0 > 0.0).count()).sum();
    let dof_factor = rows_used as f64 / rows_used.saturating_sub(n).max(1) as f64;
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, n);
    let mut effective = Vec::new();
    let mut base = 0;
    for (phase, (samples, scales)) in layout.iter().enumerate() {
        let k = scales.len();
        for (t, &(sc, is_reference)) in scales.iter().enumerate() {
            if sc <= 0.0 || *samples == 0 {
                effective.push(0.0);
                continue;
            }
            let rows: Vec<usize> = (0..*samples).map(|i| base + i * k + t).collect();
            let delta: Vec<f64> = rows.iter().map(|&row| r[row] / sc).collect();
            let neff = effective_sample_size(&delta);
            effective.push(neff);
            let s2 = delta.iter().map(|d| d * d).sum::<f64>() / *samples as f64 * dof_factor;
            let mut gtg = DMatrix::<f64>::zeros(n, n);
            let mut u = DMatrix::<f64>::zeros(1, n);
            let mut g = DMatrix::<f64>::zeros(1, n);
            for (i, &row) in rows.iter().enumerate() {
                let jr = jd.row(row);
                gtg += jr.transpose() * jr;
                u += jr;
                if phase == 1 {
                    g += jr * q[i];
                }
            }
            if phase == 1 && un.mcp_gain_sd > 0.0 {
                // sqrt(c)·Σ_i J_row·q_i: the half-gradient's response to an error g·q_i.
                let g = g * sc;
                b += g.transpose() * &g * (un.mcp_gain_sd * un.mcp_gain_sd);
            }
            if is_reference {
                // sqrt(c)·Σ_i J_row: the half-gradient's response to a constant reference error.
                let u = u * sc;
                b += u.transpose() * &u * (reference_sd_rad * reference_sd_rad);
            }
            a += &gtg;
            b += gtg * (s2 * sc * sc * (*samples as f64 / neff));
        }
        base += samples * k;
    }
    (a, b, effective)
}

/// The sandwich covariance `A⁻¹BA⁻¹` \[mm²\] (`None` where A is singular) and `N_eff` per term.
fn sandwich(
    problem: &CalibrationProblem<'_>,
    x: &[f64],
    jd: &DMatrix<f64>,
    un: &Unmodelled,
) -> (Option<DMatrix<f64>>, Vec<f64>) {
    let (mut a, mut b, effective) = data_information(problem, x, jd, un);
    let n = x.len();
    let prior = problem.prior();
    for j in 0..n {
        let p = prior.lambda[j] / (prior.sigma_mm[j] * prior.sigma_mm[j]);
        a[(j, j)] += p;
        b[(j, j)] += p * p * prior.sigma_mm[j] * prior.sigma_mm[j];
    }
    (covariance(a, &b), effective)
}

/// Iteration limit of every SVD here (nalgebra's default, 0, means none: a NaN then hangs).
const SVD_MAX_ITERATIONS: usize = 10_000;

/// `A⁻¹BA⁻¹` \[mm²\], or `None` where `A` is singular (σ_min ≤ 1e-12·σ_max) or not finite.
pub fn covariance(a: DMatrix<f64>, b: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    // nalgebra's `svd()` iterates without a limit and never returns on a NaN: refuse
    // non-finite input, and bound the iterations.
    if !a.iter().chain(b.iter()).all(|v| v.is_finite()) {
        return None;
    }
    let svd = nalgebra::SVD::try_new(a.clone(), false, false, f64::EPSILON, SVD_MAX_ITERATIONS)?;
    let (amax, amin) = (svd.singular_values.max(), svd.singular_values.min());
    if !(amin > 1e-12 * amax) {
        return None;
    }
    a.try_inverse().map(|ai| &ai * b * &ai)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-finite information matrix (a sample the linkage cannot close) gives no
    /// covariance; before, nalgebra's unbounded SVD never returned on it.
    #[test]
    fn covariance_refuses_non_finite_information() {
        let mut a = DMatrix::<f64>::identity(3, 3);
        let b = DMatrix::<f64>::identity(3, 3);
        assert_eq!(covariance(a.clone(), &b), Some(DMatrix::identity(3, 3)));
        a[(1, 2)] = f64::NAN;
        assert_eq!(covariance(a.clone(), &b), None);
        a[(1, 2)] = 0.0;
        let mut b2 = b.clone();
        b2[(0, 0)] = f64::INFINITY;
        assert_eq!(covariance(a, &b2), None);
    }
}
