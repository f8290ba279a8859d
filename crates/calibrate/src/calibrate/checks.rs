//! The checks that make `exocal calibrate` fail with exit status 1 ("a check failed",
//! [`crate::Error::CheckFailed`]) although the solver ran: the links it wrote are not
//! determined by the recordings.
//!
//! - **A phase without motion**: over the MCP-flexion phase (φ2) no sensor spans
//!   [`MIN_MCP_MOTION_DEG`] or more (sensor noise and interface tilt alone span up to about 4°; a real φ2 tens of degrees). Without flexion the φ2 terms compare one pose with
//!   itself; the solver still "converges", to links the data never saw move.
//! - **A near-null direction not pinned by the prior**: a right singular vector `v` of the
//!   weighted data Jacobian with σ < 1e-6·σ_max ([`super::diagnostics`]) along which the
//!   prior is weak too: `‖J_prior·v‖ < PIN_RATIO·σ_max` with `‖J_prior·v‖² = Σ_j λ_j·v_j²/σ_j²`
//!   (`v` of unit length). The anthropometric x2 prior (λ = 1, σ = 4 % of the segment)
//!   pins the protocol's free directions (index x2 − x3, thumb x1 + x2); the 1e-6
//!   regulariser on the other links is too weak to count, so with both λ at 0 (the
//!   paper's cost) or a direction the x2 prior does not touch, the check fails.

use crate::calibration::{Identifiability, Prior};
use crate::model::DigitModel;
use crate::protocol::CalibrationData;
use std::path::Path;

/// Least span of the widest sensor over the MCP-flexion phase \[deg\].
pub const MIN_MCP_MOTION_DEG: f64 = 10.0;
/// Least prior curvature along a near-null direction, relative to σ_max of the data.
pub const PIN_RATIO: f64 = 1e-2;

/// The failed checks of one digit's calibration, one line each (empty: all passed). Each
/// names the recording and the phase it concerns: `flat` and `mcp` are the names of the
/// flat-hand (φ1) and MCP-flexion (φ2) recordings.
pub fn failed_checks(
    model: &DigitModel,
    data: &CalibrationData,
    prior: &Prior,
    ident: &Identifiability,
    flat: &Path,
    mcp: &Path,
) -> Vec<String> {
    let mut out: Vec<String> =
        mcp_motion_check(model, data).map(|m| format!("{}: {m}", mcp.display())).into_iter().collect();
    let smax = ident.singular_values.first().copied().unwrap_or(0.0);
    for n in &ident.near_null {
        let norm2: f64 = n.vector.iter().map(|v| v * v).sum();
        if !(norm2 > 0.0) {
            continue;
        }
        let curv2: f64 = n
            .vector
            .iter()
            .zip(prior.lambda.iter().zip(&prior.sigma_mm))
            .map(|(v, (l, s))| l * v * v / (s * s))
            .sum::<f64>()
            / norm2;
        if !(curv2.sqrt() >= PIN_RATIO * smax) || smax == 0.0 {
            out.push(format!(
                "the direction {} is determined neither by the recordings ({}: flat phase, {}: MCP-flexion phase) nor by the prior",
                n.description,
                flat.display(),
                mcp.display()
            ));
        }
    }
    out
}

/// The check of a phase without motion alone (also refused by `design-protocol`): a
/// message (naming the phase, the caller names its file) when no sensor of the digit
/// spans [`MIN_MCP_MOTION_DEG`] over the MCP-flexion phase, else None.
pub fn mcp_motion_check(model: &DigitModel, data: &CalibrationData) -> Option<String> {
    let n = model.sensors.len();
    let mut span = vec![(f64::INFINITY, f64::NEG_INFINITY); n];
    for s in &data.mcp.sensors {
        for (k, v) in s.to_vec(model.kind).into_iter().enumerate().take(n) {
            span[k] = (span[k].0.min(v), span[k].1.max(v));
        }
    }
    let (best, widest) = span
        .iter()
        .enumerate()
        .map(|(k, (lo, hi))| (k, if hi >= lo { (hi - lo).to_degrees() } else { 0.0 }))
        .fold((0, 0.0f64), |a, b| if b.1 > a.1 { b } else { a });
    (!(widest >= MIN_MCP_MOTION_DEG)).then(|| {
        format!(
            "the MCP-flexion phase (--mcp) has no motion: its widest sensor ({}) spans {widest:.2}°, at least {MIN_MCP_MOTION_DEG}° expected",
            model.sensors.get(best).map(String::as_str).unwrap_or("?")
        )
    })
}
