//! Online adaptation of the links that strap slippage moves (beyond the paper): an
//! extended Kalman filter on the base attachment v1 = (x1, y1), fed one row at a time
//! with the redundant-sensor residuals (δ1, δ2 or δ2'); no mocap. It owns the filter
//! ([`Adapter`]) and the observability of the links from the residuals
//! ([`observability`]); the filter follows the change from the residual baseline learnt at
//! calibration ([`Baseline`], recorded in the links file).
//!
//! # The estimator (derivation)
//! State: the offset `a` of the adapted links from the calibrated ones, links = L̂ + U·a
//! (U picks `x1, y1`; [`AdaptSettings::links`]). The twin's slippage is a random walk of
//! v1 with one N(0, σ_s) step per axis per trial, so the filter's process noise is a
//! random walk whose variance grows by σ_s² per trial duration T: `Q = σ_s²·dt/T` per
//! row (dt from the time column, so the filter behaves the same at 120 Hz and 500 Hz).
//!
//! Measurement, per row: `z = wrap(δ̂(L̂ + U·a) − δ_meas) − b(θ̂)` \[rad\], where `b` is the
//! residual the calibrated links already leave on the calibration recordings (an affine
//! function of the MCP angle fitted there: interface tilt and tissue compression make
//! the residual pose dependent even without slippage, and the filter must follow only
//! the *change* since calibration; without `b` it drifts on a recording without slip).
//! `H = ∂δ̂/∂(U·a)` comes from a forward pass in dual numbers seeded on the adapted links.
//! The residuals are not white (unmodelled errors move with the pose), so the row noise
//! is `R = σ_r²·τ/dt`: a residual carries σ_r²-sized information once per correlation
//! time τ, whatever the sample rate. Rows whose linkage does not close, or whose
//! normalised innovation exceeds `gate_sigma`, do not update.
//!
//! Prior: a = 0 with covariance `P0 = diag(σ_cal²) + k·σ_s²`, σ_cal the calibration's
//! standard errors of the adapted links and k the trials since calibration. Work per row:
//! one dual forward (2 derivatives), one real forward, a 2×2 update: constant memory
//! (with the guard one more real forward at the static links).
//!
//! # The guard
//! A row's estimate uses the adapted links only while following v1 is both significant
//! and consistent with the residuals' noise over a window of evaluated rows, else the
//! static links ([`guard`], docs/model.md §8.1); the state keeps running meanwhile.

pub mod guard;

use guard::{Decision, Guard};

use crate::calibration::{mcp_slot, Baseline};
use crate::geometry::wrap;
use crate::model::{DigitKind, DigitModel, Forward, Sensors};
use crate::settings::AdaptSettings;
use nalgebra::{DMatrix, Matrix2, Vector2};
use num_dual::{Derivative, DualNum, DualSVec64};

/// Adaptation settings that do not fit the digit (`adapt.links`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum AdaptError {
    /// Not one or two links named.
    #[error("adapt.links must name one or two links, found {found}")]
    LinkCount { found: usize },
    /// A link name the digit's kind does not have.
    #[error("adapt.links: digit '{digit}' has no link '{link}' (links: {})", kind.link_names().join(", "))]
    UnknownLink { digit: String, link: String, kind: DigitKind },
}

/// Indices of the adapted links (names from [`AdaptSettings::links`]).
pub fn adapted_indices(model: &DigitModel, names: &[String]) -> Result<Vec<usize>, AdaptError> {
    if names.is_empty() || names.len() > 2 {
        return Err(AdaptError::LinkCount { found: names.len() });
    }
    let all = model.kind.link_names();
    names
        .iter()
        .map(|n| {
            all.iter().position(|a| a == n).ok_or_else(|| AdaptError::UnknownLink {
                digit: model.digit.to_string(),
                link: n.clone(),
                kind: model.kind,
            })
        })
        .collect()
}

/// One row's outcome.
#[derive(Clone, Copy, Debug)]
pub struct AdaptRow {
    /// The row's estimate: the forward solve at the updated links when the guard follows,
    /// at the static (calibrated) links when it holds.
    pub forward: Forward<f64>,
    /// Whether this row updated the state.
    pub updated: bool,
    /// What the guard decided for this row ([`Decision::Follow`] without a guard).
    pub decision: Decision,
}

/// Rows by the guard's decision: followed, held for no change, held as unexplained.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GuardCounts {
    pub followed: usize,
    pub no_change: usize,
    pub unexplained: usize,
}

/// The filter state of one digit (see the module documentation).
#[derive(Clone, Debug)]
pub struct Adapter<'a> {
    model: &'a DigitModel,
    l2: f64,
    calibrated: Vec<f64>,
    links: Vec<f64>,
    idx: [usize; 2],
    m: usize,
    a: Vector2<f64>,
    p: Matrix2<f64>,
    q_per_s: f64,
    r_var_s: [f64; 2],
    gate2: f64,
    margin: f64,
    baseline: Baseline,
    last_time: Option<f64>,
    rows: usize,
    updates: usize,
    /// Degrees of freedom per second of evaluated rows (2/τ, two redundant sensors).
    dof_per_s: f64,
    guard: Option<Guard>,
    guard_counts: GuardCounts,
}

impl<'a> Adapter<'a> {
    /// A filter at the calibrated links.
    ///
    /// * `calibrated` — the calibrated links \[mm\]; `l2` — the thumb's J3 placement \[mm\]
    /// * `prior_sd_mm` — the calibration's standard error of each adapted link \[mm\]
    /// * `trials_since_calibration` — slippage steps already possibly taken (k in P0)
    pub fn new(
        model: &'a DigitModel,
        calibrated: &[f64],
        l2: f64,
        baseline: Baseline,
        prior_sd_mm: &[f64],
        trials_since_calibration: f64,
        settings: &AdaptSettings,
    ) -> Result<Adapter<'a>, AdaptError> {
        let ix = adapted_indices(model, &settings.links)?;
        let m = ix.len();
        let idx = [ix[0], *ix.get(1).unwrap_or(&ix[0])];
        let step2 = settings.step_sd_mm * settings.step_sd_mm;
        let mut p = Matrix2::zeros();
        for k in 0..m {
            let sd = prior_sd_mm.get(k).copied().unwrap_or(settings.prior_sd_mm);
            p[(k, k)] = sd * sd + trials_since_calibration.max(0.0) * step2;
        }
        let tau = settings.residual_correlation_s;
        let r = settings.residual_sd_deg.map(|d| d.to_radians().powi(2) * tau);
        Ok(Adapter {
            model,
            l2,
            calibrated: calibrated.to_vec(),
            links: calibrated.to_vec(),
            idx,
            m,
            a: Vector2::zeros(),
            p,
            q_per_s: step2 / settings.step_interval_s,
            r_var_s: r,
            gate2: settings.gate_sigma * settings.gate_sigma,
            margin: settings.pose_margin_deg.to_radians(),
            baseline,
            last_time: None,
            rows: 0,
            updates: 0,
            dof_per_s: 2.0 / tau,
            guard: settings.guard.then(|| Guard::new(settings.guard_window_s, settings.guard_z, m)),
            guard_counts: GuardCounts::default(),
        })
    }

    /// Slippage steps between recordings (a new trial of the same donning): P += k·σ_s²
    /// on each adapted link, and the time origin restarts.
    pub fn new_recording(&mut self, steps: f64, settings: &AdaptSettings) {
        let step2 = settings.step_sd_mm * settings.step_sd_mm;
        for k in 0..self.m {
            self.p[(k, k)] += steps.max(0.0) * step2;
        }
        self.last_time = None;
    }

    /// The current links \[mm\].
    pub fn links(&self) -> &[f64] {
        &self.links
    }

    /// The adapted links' current offsets from calibration \[mm\] and their standard
    /// deviations \[mm\] (first `n_adapted` entries meaningful).
    pub fn offset_and_sd(&self) -> ([f64; 2], [f64; 2]) {
        ([self.a[0], self.a[1]], [self.p[(0, 0)].max(0.0).sqrt(), self.p[(1, 1)].max(0.0).sqrt()])
    }

    /// Number of adapted links (1 or 2).
    pub fn n_adapted(&self) -> usize {
        self.m
    }

    /// Indices of the adapted links.
    pub fn adapted(&self) -> &[usize] {
        &self.idx[..self.m]
    }

    /// Rows seen and rows that updated the state.
    pub fn counts(&self) -> (usize, usize) {
        (self.rows, self.updates)
    }

    /// Rows by the guard's decision (all followed without a guard).
    pub fn guard_counts(&self) -> GuardCounts {
        self.guard_counts
    }

    /// The guard's windowed sums (static, filter) and their degrees of freedom, if guarded.
    pub fn guard_sums(&self) -> Option<(f64, f64, f64)> {
        self.guard.as_ref().map(Guard::sums)
    }

    /// Feed one row at time `t` \[s\]; returns the row's estimate (at the updated links
    /// when the guard follows, else at the static links) and the guard's decision.
    pub fn step(&mut self, t: f64, s: &Sensors) -> AdaptRow {
        self.rows += 1;
        let dt = match self.last_time {
            Some(t0) if t > t0 => (t - t0).min(1.0),
            Some(_) => 0.0,
            None => 0.0,
        };
        self.last_time = Some(t);
        let mut updated = false;
        if dt > 0.0 {
            for k in 0..self.m {
                self.p[(k, k)] += self.q_per_s * dt;
            }
            updated = self.update(dt, s);
        }
        let decision = self.guard.as_ref().map_or(Decision::Follow, Guard::decision);
        let c = &mut self.guard_counts;
        let links = match decision {
            Decision::Follow => {
                c.followed += 1;
                &self.links
            }
            Decision::NoChange => {
                c.no_change += 1;
                &self.calibrated
            }
            Decision::Unexplained => {
                c.unexplained += 1;
                &self.calibrated
            }
        };
        let forward = self.model.forward(links, self.l2, s);
        AdaptRow { forward, updated, decision }
    }

    /// The guard's `q0` of a row: the residual change at the static links, normalised by
    /// the row noise (None where the static linkage does not close).
    fn static_nis(&self, s: &Sensors, r: &Matrix2<f64>) -> Option<f64> {
        let f = self.model.forward(&self.calibrated, self.l2, s);
        if !f.closed {
            return None;
        }
        let b = self.baseline.at(f.theta[mcp_slot(self.model.kind)]);
        let meas = [s.delta1, s.delta2];
        Some((0..2).map(|j| (wrap(f.delta_hat[j] - meas[j]) - b[j]).powi(2) / r[(j, j)]).sum())
    }

    fn update(&mut self, dt: f64, s: &Sensors) -> bool {
        type D = DualSVec64<2>;
        let mut x: [D; 8] = [D::from(0.0); 8];
        for (i, xi) in x.iter_mut().enumerate().take(self.links.len()) {
            *xi = D::from(self.links[i]);
        }
        for k in 0..self.m {
            let i = self.idx[k];
            x[i] = D::new(self.links[i], Derivative::derivative_generic(nalgebra::Const::<2>, nalgebra::U1, k));
        }
        let f = self.model.forward(&x[..self.links.len()], self.l2, s);
        if !f.closed {
            return false;
        }
        for j in 0..self.model.kind.n_joints() {
            let g = f.theta[j].eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
            let g = Vector2::new(g[0], g[1]);
            let sd = (g.transpose() * self.p * g)[0].max(0.0).sqrt();
            if !self.baseline.covers(j, f.theta[j].re(), self.margin + 2.0 * sd) {
                return false;
            }
        }
        let b = self.baseline.at(f.theta[mcp_slot(self.model.kind)].re());
        let meas = [s.delta1, s.delta2];
        let mut z = Vector2::zeros();
        let mut h = Matrix2::zeros();
        for j in 0..2 {
            z[j] = wrap(f.delta_hat[j].re() - meas[j]) - b[j];
            let g = f.delta_hat[j].eps.unwrap_generic(nalgebra::Const::<2>, nalgebra::U1);
            for k in 0..self.m {
                h[(j, k)] = g[k];
            }
        }
        let r = Matrix2::new(self.r_var_s[0] / dt, 0.0, 0.0, self.r_var_s[1] / dt);
        let sm = h * self.p * h.transpose() + r;
        let Some(si) = sm.try_inverse() else { return false };
        let nis = (z.transpose() * si * z)[0];
        if self.guard.is_some() {
            if let Some(q0) = self.static_nis(s, &r) {
                let dof = self.dof_per_s * dt;
                if let Some(g) = self.guard.as_mut() {
                    g.add(dt, dof, q0, nis);
                }
            }
        }
        // Gate on the innovation's Mahalanobis distance.
        if nis > self.gate2 {
            return false;
        }
        let k = self.p * h.transpose() * si;
        // z = h(a) − measurement: the correction is −K·z.
        self.a -= k * z;
        let ikh = Matrix2::identity() - k * h;
        self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        for k in 0..self.m {
            self.links[self.idx[k]] = self.calibrated[self.idx[k]] + self.a[k];
        }
        self.updates += 1;
        true
    }
}

/// Singular values of the residual Jacobian ∂(δ̂1, δ̂2)/∂links stacked over a window of
/// rows (each row weighted by `1/σ_r` per sensor), with the right singular vectors, in
/// descending order. Rows that do not close are skipped. Returns (σ, V columns).
pub fn observability(
    model: &DigitModel,
    links: &[f64],
    l2: f64,
    rows: &[Sensors],
    columns: &[usize],
    residual_sd_deg: [f64; 2],
) -> (Vec<f64>, Vec<Vec<f64>>) {
    let mut data = Vec::with_capacity(rows.len() * 2 * columns.len());
    let mut n = 0;
    for s in rows {
        let (closed, dd) = match model.kind {
            DigitKind::Finger => {
                let g = crate::model::jacobian::forward_grad::<6>(model, links, l2, s);
                (g.value.closed, g.d_delta.map(|r| r.to_vec()))
            }
            DigitKind::Thumb => {
                let g = crate::model::jacobian::forward_grad::<8>(model, links, l2, s);
                (g.value.closed, g.d_delta.map(|r| r.to_vec()))
            }
        };
        if !closed {
            continue;
        }
        for (j, row) in dd.iter().enumerate() {
            let w = 1.0 / residual_sd_deg[j].to_radians();
            data.extend(columns.iter().map(|&c| row[c] * w));
            n += 1;
        }
    }
    if n == 0 {
        return (vec![0.0; columns.len()], Vec::new());
    }
    let j = DMatrix::from_row_slice(n, columns.len(), &data);
    let svd = j.svd(false, true);
    let vt = svd.v_t.expect("v_t requested");
    let mut order: Vec<usize> = (0..svd.singular_values.len()).collect();
    order.sort_by(|&a, &b| svd.singular_values[b].total_cmp(&svd.singular_values[a]));
    let sv = order.iter().map(|&i| svd.singular_values[i]).collect();
    let vecs = order.iter().map(|&i| vt.row(i).iter().copied().collect()).collect();
    (sv, vecs)
}

#[cfg(test)]
mod tests;
