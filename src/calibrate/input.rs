//! Calibration recordings → [`CalibrationData`] (docs/protocol.md §3): the exo recordings of the
//! two phases, decimated to 100 Hz (configurable), and the checks that a calibration can
//! be trusted with them (long enough; the flat phase really static).

use crate::error::{Error, Result};
use crate::formats::recording::ExoRecording;
use crate::model::Digit;
use crate::protocol::{CalibrationData, PhaseData};
use crate::settings::InputChecks;

/// Keep every k-th sample, `k = max(1, round(rate / decimate_hz))`, the rate estimated
/// from the median sample interval.
pub fn decimate(rec: &ExoRecording, digit: Digit, decimate_hz: f64) -> Result<PhaseData> {
    let sensors = rec.digit(digit)?;
    let t = &rec.time_s;
    let mut dt: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let k = if dt.is_empty() {
        1
    } else {
        dt.sort_by(f64::total_cmp);
        let rate = 1.0 / dt[dt.len() / 2];
        ((rate / decimate_hz).round() as usize).max(1)
    };
    Ok(PhaseData {
        time_s: t.iter().step_by(k).copied().collect(),
        sensors: sensors.iter().step_by(k).copied().collect(),
    })
}

impl CalibrationData {
    /// One digit's calibration data from the flat-hand (φ1) and MCP-flexion (φ2)
    /// recordings, each decimated to `decimate_hz` (docs/protocol.md §3). Errors name the file
    /// when it has no columns for the digit.
    pub fn from_recordings(
        flat: &ExoRecording,
        mcp: &ExoRecording,
        digit: Digit,
        decimate_hz: f64,
    ) -> Result<CalibrationData> {
        Ok(CalibrationData { flat: decimate(flat, digit, decimate_hz)?, mcp: decimate(mcp, digit, decimate_hz)? })
    }
}

/// Check one phase: long enough, and (flat phase) static. `what` names the phase.
pub fn check_phase(p: &PhaseData, checks: &InputChecks, flat: bool) -> std::result::Result<(), String> {
    let n = p.time_s.len();
    let dur = if n > 1 { p.time_s[n - 1] - p.time_s[0] } else { 0.0 };
    if n < checks.min_samples || dur < checks.min_duration_s {
        return Err(format!(
            "too short for a calibration: {n} samples over {dur:.2} s after decimation, need at least {} samples and {} s",
            checks.min_samples, checks.min_duration_s
        ));
    }
    if flat {
        let (lo, hi) = p
            .sensors
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| (lo.min(s.alpha2), hi.max(s.alpha2)));
        let range = (hi - lo).to_degrees();
        if range > checks.flat_max_alpha2_range_deg {
            return Err(format!(
                "the flat-hand phase is not static: alpha2 spans {range:.2}° over the trial, at most {}° expected",
                checks.flat_max_alpha2_range_deg
            ));
        }
    }
    Ok(())
}

/// Check both phases of one digit; errors name the file and the digit.
pub fn check_data(
    data: &CalibrationData,
    digit: Digit,
    flat: &ExoRecording,
    mcp: &ExoRecording,
    checks: &InputChecks,
) -> Result<()> {
    check_phase(&data.flat, checks, true)
        .map_err(|m| Error::bad_input(&flat.path, format!("digit '{digit}', flat phase: {m}")))?;
    check_phase(&data.mcp, checks, false)
        .map_err(|m| Error::bad_input(&mcp.path, format!("digit '{digit}', MCP-flexion phase: {m}")))
}
