//! Exo ↔ mocap clock synchronisation (docs/twin.md §5 "Streams", §6 `sync`, §7 `sync.json`).
//!
//! The offset of a trial is `offset_s` = mocap start minus exo start: a mocap frame at
//! mocap time `t` was recorded at exo time `t + offset_s`.
//!
//! - The shared clock, when the trial came from an XDF session (docs/formats.md §6.2):
//!   ingest's `lsl_offset_s` (first mocap timestamp − first exo timestamp, both corrected
//!   to the recorder's clock), method `lsl`, quality 1. The estimate below is still made
//!   and kept beside it as `check` ([`SyncCheck`], with its difference from the clock's).
//! - TTL, when both streams recorded the sync line: the exo edge is the first row whose
//!   `sync` ≥ 0.5 after a row below it ([`exo_rising_edge`]); the mocap edge is the first
//!   upward crossing of half the pulse height (2.5 V of a 5 V TTL) of the analog `SYNC`
//!   channel, interpolated linearly between the two analog samples around it
//!   ([`analog_rising_edge`]); `offset = t_exo_edge − t_mocap_edge`, quality 1.
//! - Otherwise cross-correlation ([`xcorr_offset`]) of the uncalibrated exo MCP angle
//!   (nominal links, `DigitModel::forward`) with the mocap MCP angle: for each lag τ on a
//!   grid of the mocap frame period, the exo angle is interpolated linearly at
//!   `t_j + τ` for every valid mocap frame `t_j` inside the exo span, and the zero-mean
//!   normalised correlation (Pearson r) of the two is computed; lags where fewer than
//!   half the valid mocap frames overlap the exo span are skipped. The peak is refined
//!   by a parabola through it and its neighbours ([`parabolic_peak`]). The search window
//!   is `[lag_min, lag_max]` = [−3 s, +3 s] by default, which holds the twin's 0.2–2.0 s
//!   offsets with a margin; quality = the peak r.
//! - A static (flat) trial without TTL has nothing to correlate: offset 0, method
//!   `"none"`, quality 0 and a warning.

use crate::artifacts::{self, IngestSummary, Role, Table, TrialSummary};
use crate::device::Device;
use crate::error::{Error, Result};
use crate::model::{Digit, Sensors};
use crate::protocol::{SyncCheck, SyncMethod, SyncResult, Task};
use crate::series::interp;
use crate::settings::SyncSettings;
use crate::stats::pearson;
use rayon::prelude::*;
use std::path::Path;

/// Outcome of `exocal sync`.
#[derive(Debug, Default)]
pub struct SyncReport {
    /// Subjects and their results.
    pub subjects: Vec<(String, Vec<SyncResult>)>,
    /// Warnings, one line each.
    pub warnings: Vec<String>,
}

/// Run `exocal sync`: every subject of `build` → `BUILD/<subject>/sync.json`.
/// `device` overrides the device file recorded by ingest in `summary.json`.
pub fn run(build: &Path, device: Option<&Path>, settings: &SyncSettings) -> Result<SyncReport> {
    let subjects = artifacts::list_subjects(build);
    if subjects.is_empty() {
        return Err(Error::bad_input(
            build,
            "no ingested subjects (expected BUILD/<subject>/summary.json; run `exocal ingest` first)",
        ));
    }
    let cli_device = device.map(Device::load).transpose()?;
    let bar = crate::progress::bar(subjects.len() as u64, "sync", "subjects");
    // Per subject: its id, its trials' sync results and its warnings.
    type Synced = (String, Vec<SyncResult>, Vec<String>);
    let results: Vec<Result<Synced>> = subjects
        .par_iter()
        .inspect(|_| bar.inc(1))
        .map(|s| {
            let dir = artifacts::subject_dir(build, s);
            let summary = IngestSummary::load(build, s)?;
            let dev = match &cli_device {
                Some(d) => d.clone(),
                None => Device::load(&dir.join(&summary.device_file))?,
            };
            let (res, warn) = sync_subject(&dir, &summary, &dev, settings)?;
            crate::files::write_json(&artifacts::sync_path(&dir), &res)?;
            Ok((s.clone(), res, warn.into_iter().map(|w| format!("{s}: {w}")).collect()))
        })
        .collect();
    bar.finish_and_clear();
    let mut report = SyncReport::default();
    for r in results {
        let (s, res, w) = r?;
        report.subjects.push((s, res));
        report.warnings.extend(w);
    }
    Ok(report)
}

/// The trials whose cross-correlation peak is below `min_quality`, as `subject/trial (r = …)`.
pub fn low_quality(report: &SyncReport, min_quality: f64) -> Vec<String> {
    let mut out = Vec::new();
    for (s, res) in &report.subjects {
        for r in res.iter().filter(|r| r.method == SyncMethod::Xcorr && !(r.quality >= min_quality)) {
            out.push(format!("{s}/{} (r = {:.3})", r.trial, r.quality));
        }
    }
    out
}

impl SyncReport {
    /// The quality check of `exocal sync`: a cross-correlation whose peak r is below
    /// `min_quality` ([`SyncSettings::min_quality`]) fails ([`Error::CheckFailed`], exit
    /// status 1): the offsets of those trials are not to be trusted. The `sync.json` files
    /// are written before the check, so a lab can look at them.
    pub fn check(&self, min_quality: f64) -> Result<()> {
        let low = low_quality(self, min_quality);
        if low.is_empty() {
            return Ok(());
        }
        Err(Error::CheckFailed(format!(
            "sync: cross-correlation quality below {min_quality} in {} trial(s): {} (sync.json written; check those recordings or record the TTL line)",
            low.len(),
            low.join(", ")
        )))
    }
}

/// Sync every trial of one ingested subject. Returns the results and warnings.
pub fn sync_subject(
    dir: &Path,
    summary: &IngestSummary,
    device: &Device,
    st: &SyncSettings,
) -> Result<(Vec<SyncResult>, Vec<String>)> {
    let mut out = Vec::new();
    let mut warnings = Vec::new();
    for t in &summary.trials {
        let (r, w) = sync_trial(dir, t, device, st)?;
        out.push(r);
        warnings.extend(w);
    }
    Ok((out, warnings))
}

/// The digit and mocap column whose MCP angle drives the cross-correlation of a trial:
/// thumb tasks → thumb MCP (θ2); index tasks and the MCP-flexion trial → index MCP (θ1).
fn xcorr_signal(t: &TrialSummary) -> (Digit, usize, &'static str, &'static str) {
    match t.task {
        Some(Task::ThumbFlexion) => (Digit::Thumb, 1, "thumb_mcp", "thumb_ip"),
        _ => (Digit::Index, 0, "index_mcp", "index_pip"),
    }
}

/// Sync one trial (see the module docs).
pub fn sync_trial(
    dir: &Path,
    t: &TrialSummary,
    device: &Device,
    st: &SyncSettings,
) -> Result<(SyncResult, Vec<String>)> {
    let Some(offset_s) = t.lsl_offset_s else {
        return estimate(dir, t, device, st);
    };
    let (check, mut warnings) = match estimate(dir, t, device, st) {
        Ok((r, w)) if r.method != SyncMethod::None => {
            let difference_s = r.offset_s - offset_s;
            (Some(SyncCheck { method: r.method, offset_s: r.offset_s, quality: r.quality, difference_s }), w)
        }
        Ok((_, w)) => (None, w),
        Err(e) => {
            (None, vec![format!("trial '{}': no TTL or cross-correlation check of the clock's offset: {e}", t.name)])
        }
    };
    // A static trial has nothing to check against: that is no warning here.
    warnings.retain(|w| !w.contains("(method \"none\")"));
    Ok((SyncResult { trial: t.name.clone(), offset_s, method: SyncMethod::Lsl, quality: 1.0, check }, warnings))
}

/// The streams' own estimate: TTL, else cross-correlation, else none.
fn estimate(dir: &Path, t: &TrialSummary, device: &Device, st: &SyncSettings) -> Result<(SyncResult, Vec<String>)> {
    let exo_p = artifacts::exo_path(dir, &t.name);
    let exo = Table::read(&exo_p)?;
    let exo_time = exo.f64("time_s", &exo_p)?;
    let mut warnings = Vec::new();
    let recorded = exo.f64_opt("sync").filter(|s| s.iter().any(|v| !v.is_nan()));
    if let (Some(sync), true) = (recorded, t.mocap_has_sync) {
        let sp = artifacts::mocap_sync_path(dir, &t.name);
        let ms = Table::read(&sp)?;
        let mt = ms.f64("time_s", &sp)?;
        let mv = ms.f64("sync_v", &sp)?;
        let rate = if mt.len() >= 2 { (mt.len() - 1) as f64 / (mt[mt.len() - 1] - mt[0]) } else { 0.0 };
        match (
            exo_rising_edge(exo_time, sync),
            analog_rising_edge(mv, rate, st.ttl_level_v).map(|x| x + mt.first().copied().unwrap_or(0.0)),
        ) {
            (Some(te), Some(tm)) => {
                return Ok((
                    SyncResult {
                        trial: t.name.clone(),
                        offset_s: te - tm,
                        method: SyncMethod::Ttl,
                        quality: 1.0,
                        check: None,
                    },
                    warnings,
                ));
            }
            (e, m) => {
                warnings.push(format!(
                "trial '{}': sync line recorded but no rising edge found in the {} — falling back to cross-correlation",
                t.name,
                if e.is_none() { "exo 'sync' column" } else if m.is_none() { "mocap SYNC channel" } else { "streams" }
            ))
            }
        }
    }
    if t.role == Role::Flat {
        warnings.push(format!("trial '{}': static trial without TTL sync: offset 0 (method \"none\")", t.name));
        return Ok((
            SyncResult { trial: t.name.clone(), offset_s: 0.0, method: SyncMethod::None, quality: 0.0, check: None },
            warnings,
        ));
    }
    let (digit, joint, col, distal) = xcorr_signal(t);
    let model = device.digit(digit).map_err(|e| Error::invalid(&exo_p, e))?;
    let prefix = format!("{digit}_");
    let cols: Vec<Vec<f64>> =
        model.sensors.iter().map(|s| exo.radians(&format!("{prefix}{s}"), &exo_p)).collect::<Result<_>>()?;
    let l2 = model.nominal_segments[1];
    let exo_y: Vec<f64> = (0..exo_time.len())
        .map(|i| {
            let v: Vec<f64> = cols.iter().map(|c| c[i]).collect();
            let s = Sensors::from_slice(model.kind, &v);
            model.forward(&model.nominal_links, l2, &s).theta[joint]
        })
        .collect();
    let mp = artifacts::mocap_path(dir, &t.name);
    let mocap = Table::read(&mp)?;
    let mtime = mocap.f64("time_s", &mp)?;
    let valid = mocap.present(&format!("{digit}_tip_x_mm"), &mp)?;
    let mut names = vec![col.to_string()];
    if st.distal_regressor {
        names.push(distal.to_string());
    }
    let ys: Vec<Vec<f64>> = names.iter().map(|c| mocap.radians(c, &mp)).collect::<Result<_>>()?;
    let mut mt = Vec::new();
    let mut mv: Vec<Vec<f64>> = vec![Vec::new(); ys.len()];
    for i in 0..mtime.len() {
        if valid[i] {
            mt.push(mtime[i]);
            for (v, y) in mv.iter_mut().zip(&ys) {
                v.push(y[i]);
            }
        }
    }
    if mv.len() == 2 {
        // Second-order terms: the uncalibrated MCP is a smooth nonlinear function of the pose.
        let (m, d) = (mv[0].clone(), mv[1].clone());
        mv.push(m.iter().map(|x| x * x).collect());
        mv.push(d.iter().map(|x| x * x).collect());
        mv.push(m.iter().zip(&d).map(|(x, y)| x * y).collect());
    }
    let refs: Vec<&[f64]> = mv.iter().map(Vec::as_slice).collect();
    let step = 1.0 / t.mocap_rate_hz;
    match xcorr_offset_multi(exo_time, &exo_y, &mt, &refs, step, st.lag_min_s, st.lag_max_s) {
        Some(p) => Ok((SyncResult { trial: t.name.clone(), offset_s: p.offset_s, method: SyncMethod::Xcorr, quality: p.r, check: None }, warnings)),
        None if matches!(t.role, Role::Task | Role::Pinch) => Err(Error::bad_input(
            &mp,
            format!("trial '{}': no TTL sync and cross-correlation impossible ({} valid '{digit}' frames, or a constant signal)", t.name, mt.len()),
        )),
        None => {
            warnings.push(format!("trial '{}': no TTL and cross-correlation impossible: offset 0 (method \"none\")", t.name));
            Ok((SyncResult { trial: t.name.clone(), offset_s: 0.0, method: SyncMethod::None, quality: 0.0, check: None }, warnings))
        }
    }
}

/// The exo sync edge: time \[s\] of the first row with `sync ≥ 0.5` that follows a row
/// below 0.5. `None` without such a transition.
pub fn exo_rising_edge(time_s: &[f64], sync: &[f64]) -> Option<f64> {
    (1..sync.len().min(time_s.len())).find(|&i| sync[i - 1] < 0.5 && sync[i] >= 0.5).map(|i| time_s[i])
}

/// The first upward crossing of `level` by `samples` (sampled at `rate_hz`, sample 0 at
/// time 0), interpolated linearly between the samples around it \[s\]:
/// `t = (i − 1 + (level − x(i−1))/(x(i) − x(i−1)))/rate`. `None` without a crossing.
pub fn analog_rising_edge(samples: &[f64], rate_hz: f64, level: f64) -> Option<f64> {
    if !(rate_hz > 0.0) {
        return None;
    }
    (1..samples.len()).find(|&i| samples[i - 1] < level && samples[i] >= level).map(|i| {
        let (a, b) = (samples[i - 1], samples[i]);
        ((i - 1) as f64 + (level - a) / (b - a)) / rate_hz
    })
}

/// Vertex of the parabola through `(−1, y0)`, `(0, y1)`, `(1, y2)`: offset
/// `δ = (y0 − y2) / (2(y0 − 2y1 + y2))` in (−1, 1) (0 when the three are collinear or the
/// vertex would fall outside) and the value there `y1 − (y0 − y2)·δ/4`.
pub fn parabolic_peak(y0: f64, y1: f64, y2: f64) -> (f64, f64) {
    let den = y0 - 2.0 * y1 + y2;
    if !(den.abs() > 1e-300) {
        return (0.0, y1);
    }
    let d = 0.5 * (y0 - y2) / den;
    if !(d.abs() < 1.0) {
        return (0.0, y1);
    }
    (d, y1 - 0.25 * (y0 - y2) * d)
}

/// Result of a cross-correlation search.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XcorrPeak {
    /// Offset: exo time = mocap time + offset \[s\].
    pub offset_s: f64,
    /// Peak normalised correlation (parabola vertex value, ≤ 1 up to rounding).
    pub r: f64,
}

/// Cross-correlation offset search with one mocap signal (see the module docs).
///
/// * `exo_t`, `exo_y` — exo times \[s\] (strictly increasing) and the exo signal
/// * `mocap_t`, `mocap_y` — valid mocap frame times \[s\] (mocap clock) and the mocap signal
/// * `step_s` — lag grid step (the mocap frame period) \[s\]
/// * `lag_min_s`, `lag_max_s` — search window \[s\]
///
/// `None` when no lag has enough overlap or a signal is constant.
pub fn xcorr_offset(
    exo_t: &[f64],
    exo_y: &[f64],
    mocap_t: &[f64],
    mocap_y: &[f64],
    step_s: f64,
    lag_min_s: f64,
    lag_max_s: f64,
) -> Option<XcorrPeak> {
    xcorr_offset_multi(exo_t, exo_y, mocap_t, &[mocap_y], step_s, lag_min_s, lag_max_s)
}

/// Multiple correlation of `y` on the regressors `xs` (with intercept): `R = sqrt(R²)` of
/// the least-squares fit `y ≈ c0 + Σ ck·xk`. With one regressor it is |Pearson r|
/// (signed: r itself). `None` when `y` or the regressors are (nearly) constant.
pub fn multiple_correlation(y: &[f64], xs: &[Vec<f64>]) -> Option<f64> {
    if xs.len() == 1 {
        return pearson(y, &xs[0]);
    }
    let n = y.len();
    let k = xs.len();
    if n < k + 2 {
        return None;
    }
    let my = y.iter().sum::<f64>() / n as f64;
    let mx: Vec<f64> = xs.iter().map(|x| x.iter().sum::<f64>() / n as f64).collect();
    let mut a = nalgebra::DMatrix::<f64>::zeros(k, k);
    let mut b = nalgebra::DVector::<f64>::zeros(k);
    let mut syy = 0.0;
    for i in 0..n {
        let dy = y[i] - my;
        syy += dy * dy;
        for p in 0..k {
            let dp = xs[p][i] - mx[p];
            b[p] += dp * dy;
            for q in 0..k {
                a[(p, q)] += dp * (xs[q][i] - mx[q]);
            }
        }
    }
    if !(syy > 1e-300) {
        return None;
    }
    let c = a.clone().cholesky()?.solve(&b);
    let r2 = (c.dot(&b) / syy).clamp(0.0, 1.0);
    Some(r2.sqrt())
}

/// Cross-correlation offset search against several mocap signals. The lag is found on
/// the whole window with the first signal alone (Pearson r, robust); it is then refined
/// within ±`REFINE_LAGS` grid steps by the multiple correlation
/// ([`multiple_correlation`]) on all signals, and by a parabola through the refined peak.
/// The extra regressors absorb the uncalibrated model's mixing of the distal joint into
/// its MCP estimate, a pose-dependent distortion that otherwise shifts the peak by a few
/// ms; they are not used for the coarse search, where they could explain a wrong lag.
/// The refinement uses one fixed set of mocap frames (those inside the exo span at every
/// lag it tries), so the sample set does not change with the lag.
pub fn xcorr_offset_multi(
    exo_t: &[f64],
    exo_y: &[f64],
    mocap_t: &[f64],
    mocap_ys: &[&[f64]],
    step_s: f64,
    lag_min_s: f64,
    lag_max_s: f64,
) -> Option<XcorrPeak> {
    if !(step_s > 0.0) || !(lag_max_s >= lag_min_s) || mocap_t.len() < 3 || exo_t.len() < 2 || mocap_ys.is_empty() {
        return None;
    }
    let n_lags = ((lag_max_s - lag_min_s) / step_s).floor() as usize + 1;
    let min_overlap = mocap_t.len().div_ceil(2).max(3);
    let (e0, e1) = (exo_t[0], exo_t[exo_t.len() - 1]);
    // `keep`: frames usable at every lag of the range (a fixed sample set for the refinement).
    let corr_at = |k: usize, ys: &[&[f64]], keep: Option<(f64, f64)>| -> Option<f64> {
        let lag = lag_min_s + k as f64 * step_s;
        let mut a = Vec::with_capacity(mocap_t.len());
        let mut b: Vec<Vec<f64>> = vec![Vec::with_capacity(mocap_t.len()); ys.len()];
        for (j, &t) in mocap_t.iter().enumerate() {
            if let Some((lo, hi)) = keep {
                if !(t + lo >= e0 && t + hi <= e1) {
                    continue;
                }
            }
            if let Some(x) = interp(exo_t, exo_y, t + lag) {
                a.push(x);
                for (bb, y) in b.iter_mut().zip(ys) {
                    bb.push(y[j]);
                }
            }
        }
        (a.len() >= min_overlap).then(|| multiple_correlation(&a, &b)).flatten()
    };
    let r: Vec<f64> = (0..n_lags).map(|k| corr_at(k, &mocap_ys[..1], None).unwrap_or(f64::NAN)).collect();
    let (mut best, &rb) = r.iter().enumerate().filter(|(_, v)| v.is_finite()).max_by(|x, y| x.1.total_cmp(y.1))?;
    let mut rr: Vec<f64> = r.clone();
    if mocap_ys.len() > 1 {
        let lo = best.saturating_sub(REFINE_LAGS + 1);
        let hi = (best + REFINE_LAGS + 1).min(n_lags - 1);
        rr = vec![f64::NAN; n_lags];
        let keep = Some((lag_min_s + lo as f64 * step_s, lag_min_s + hi as f64 * step_s));
        for (k, slot) in rr.iter_mut().enumerate().take(hi + 1).skip(lo) {
            *slot = corr_at(k, mocap_ys, keep).unwrap_or(f64::NAN);
        }
        let inner = best.saturating_sub(REFINE_LAGS)..=(best + REFINE_LAGS).min(n_lags - 1);
        if let Some(k) = inner.filter(|&k| rr[k].is_finite()).max_by(|&x, &y| rr[x].total_cmp(&rr[y])) {
            best = k;
        } else {
            rr = r.clone();
        }
    }
    let rb = if rr[best].is_finite() { rr[best] } else { rb };
    let (d, peak) = if best > 0 && best + 1 < n_lags && rr[best - 1].is_finite() && rr[best + 1].is_finite() {
        parabolic_peak(rr[best - 1], rb, rr[best + 1])
    } else {
        (0.0, rb)
    };
    Some(XcorrPeak { offset_s: lag_min_s + (best as f64 + d) * step_s, r: peak })
}

/// Grid steps either side of the coarse peak searched by the multi-signal refinement.
pub const REFINE_LAGS: usize = 15;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exo_edge_is_the_first_high_row_after_a_low_one() {
        let t: Vec<f64> = (0..10).map(|i| i as f64 * 0.002).collect();
        let s = [1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0];
        assert_eq!(exo_rising_edge(&t, &s), Some(t[4]));
        assert_eq!(exo_rising_edge(&t, &[0.0; 10]), None);
    }

    #[test]
    fn analog_crossing_is_interpolated_between_samples() {
        // A ramp crossing 2.5 V exactly at t = 0.0123 s, sampled at 1200 Hz.
        let rate = 1200.0;
        let t_edge = 0.0123;
        let x: Vec<f64> = (0..100).map(|i| (((i as f64 / rate) - t_edge) * 1000.0 + 2.5).clamp(0.0, 5.0)).collect();
        let t = analog_rising_edge(&x, rate, 2.5).unwrap();
        assert!((t - t_edge).abs() < 1e-12, "{t}");
        // A step between samples 14 and 15 crosses at their midpoint.
        let mut step = vec![0.0; 30];
        for v in &mut step[15..] {
            *v = 5.0;
        }
        assert!((analog_rising_edge(&step, rate, 2.5).unwrap() - 14.5 / rate).abs() < 1e-15);
        assert_eq!(analog_rising_edge(&[0.0; 5], rate, 2.5), None);
    }

    #[test]
    fn parabolic_peak_recovers_a_parabola_vertex() {
        let f = |x: f64| 3.0 - 2.0 * (x - 0.3) * (x - 0.3);
        let (d, v) = parabolic_peak(f(-1.0), f(0.0), f(1.0));
        assert!((d - 0.3).abs() < 1e-12 && (v - 3.0).abs() < 1e-12);
        assert_eq!(parabolic_peak(1.0, 1.0, 1.0), (0.0, 1.0));
    }

    #[test]
    fn xcorr_recovers_a_known_shift_to_under_a_millisecond() {
        // Exo at 500 Hz over 8 s: two minimum-jerk flex-extend bumps of different height.
        let mj = |u: f64| {
            let u = u.clamp(0.0, 1.0);
            10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5)
        };
        let sig = |t: f64| {
            let bump = |t0: f64, amp: f64| {
                let u = (t - t0) / 1.5;
                if u < 1.0 {
                    amp * mj(u)
                } else {
                    amp * (1.0 - mj(u - 1.0))
                }
            };
            bump(1.0, 1.2) + bump(4.5, 0.8)
        };
        let exo_t: Vec<f64> = (0..4000).map(|i| i as f64 / 500.0).collect();
        let exo_y: Vec<f64> = exo_t.iter().map(|&t| 0.9 * sig(t) + 0.1).collect();
        for &offset in &[0.2, 0.7371, 1.2345, 2.0] {
            // Mocap at 120 Hz starting `offset` s after the exo, 5.5 s long, with a gap.
            let mut mt = Vec::new();
            let mut my = Vec::new();
            for j in 0..660 {
                if (300..320).contains(&j) {
                    continue;
                }
                let t = j as f64 / 120.0;
                mt.push(t);
                my.push(sig(t + offset));
            }
            let p = xcorr_offset(&exo_t, &exo_y, &mt, &my, 1.0 / 120.0, -3.0, 3.0).unwrap();
            assert!((p.offset_s - offset).abs() < 1e-3, "offset {offset}: found {}", p.offset_s);
            assert!(p.r > 0.999);
        }
    }
}
