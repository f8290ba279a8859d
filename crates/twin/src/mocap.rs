//! The twin's motion capture (docs/twin.md §5 "Mocap markers", "Default placement",
//! "Streams"): marker trajectories in the lab frame and the analog `SYNC` channel, as a
//! [`C3d`] value.
//!
//! Geometry, hand frame H (origin index MCP, X distal, Y dorsal, Z = X × Y):
//! - index plane: digit point (x, y) → H (x, y, z_index);
//! - thumb plane: through the CMC `c`, the H XY plane turned by τ = 40° about H's X:
//!   (x, y) → `c + x·X_H + y·(cos τ·Y_H + sin τ·Z_H)`;
//! - each joint marker sits `skin_offset` along the dorsal normal `e(φ + π/2)` of the
//!   segment that starts at that joint (tip markers: the distal phalanx), joints from the
//!   TRUE segment lengths and the device's DIP coupling (`DigitModel::skeleton`);
//! - lab: `p_lab(t) = o + d(t) + R0·Rm(t)·p_H`, `R0 = Rz·Ry·Rx` of the cohort's rest
//!   orientation, `Rm(t)` the same Euler form of three slow angles and `d(t)` three slow
//!   translations, each `A·(0.6 sin(2πf₁t + p₁) + 0.4 sin(2πf₂t + p₂))` with f ~ U(band)
//!   and p ~ U(0, 2π) per trial, so every component stays within ±A (A = 5°, 10 mm);
//! - noise N(0, σ) per axis per marker per frame (drawn for every frame, gaps included,
//!   so the gap draws do not shift the noise);
//! - gaps: per marker a Poisson number of gaps (rate × recorded seconds; thumb markers
//!   their own, higher rate), each at a uniform start frame with a uniform length in
//!   \[min, max\] frames, clipped to the recording; a gap that would leave all three hand
//!   markers missing in some frame is not placed.
//!
//! Time: mocap frame f is at exo time `D + f/rate` (D = mocap start after exo start);
//! the hand motion and the joint angles are functions of exo (physical) time.
//! Analog sample j is at mocap time `j / analog_rate`; the TTL edge at exo time `t_ttl`
//! is at mocap time `t_ttl − D`, where the voltage ramps linearly from 0 to V over the
//! rise time CENTRED on the edge (so the V/2 crossing is the edge), stays at V for the
//! pulse length and falls the same way; plus N(0, σ_V) per sample.

use super::cohort::CohortSpec;
use super::errors::TrueDigit;
use super::trajectories::{normal, uniform, TrialPlan, INDEX, THUMB};
use crate::formats::c3d::{C3d, Processor};
use crate::geometry::{e, V2};
use crate::model::DigitModel;
use nalgebra::{Rotation3, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};
use std::f64::consts::{FRAC_PI_2, TAU};

/// Marker names in file order: hand cluster, index, thumb.
pub const MARKERS: [&str; 11] = [
    "HAND_O", "HAND_X", "HAND_Y", "IDX_MCP", "IDX_PIP", "IDX_DIP", "IDX_TIP", "THB_CMC", "THB_MCP", "THB_IP", "THB_TIP",
];

/// Label of the sync channel.
pub const SYNC_LABEL: &str = "SYNC";

/// The slow rigid motion of the hand in the lab during one trial.
#[derive(Clone, Debug)]
pub struct LabMotion {
    r0: Rotation3<f64>,
    o: Vector3<f64>,
    rot_amp: f64,
    trans_amp: f64,
    /// (f1, p1, f2, p2) for rotations x, y, z then translations x, y, z.
    terms: [[f64; 4]; 6],
}

impl LabMotion {
    /// Draw the motion of one trial.
    pub fn draw(spec: &CohortSpec, rng: &mut ChaCha8Rng) -> LabMotion {
        let l = &spec.lab;
        let r = l.rotation_deg.map(f64::to_radians);
        let mut terms = [[0.0; 4]; 6];
        for t in terms.iter_mut() {
            *t = [
                uniform(rng, l.motion_frequency_hz),
                rng.random_range(0.0..TAU),
                uniform(rng, l.motion_frequency_hz),
                rng.random_range(0.0..TAU),
            ];
        }
        LabMotion {
            r0: Rotation3::from_euler_angles(r[0], r[1], r[2]),
            o: Vector3::from(l.origin_mm),
            rot_amp: l.motion_rotation_deg.to_radians(),
            trans_amp: l.motion_translation_mm,
            terms,
        }
    }

    fn wave(&self, k: usize, t: f64) -> f64 {
        let [f1, p1, f2, p2] = self.terms[k];
        0.6 * (TAU * f1 * t + p1).sin() + 0.4 * (TAU * f2 * t + p2).sin()
    }

    /// H → lab at exo time `t`: (rotation, translation) with `p_lab = R·p_H + T`.
    pub fn at(&self, t: f64) -> (Rotation3<f64>, Vector3<f64>) {
        let a = |k: usize| self.rot_amp * self.wave(k, t);
        let d = |k: usize| self.trans_amp * self.wave(k, t);
        let rm = Rotation3::from_euler_angles(a(0), a(1), a(2));
        (self.r0 * rm, self.o + Vector3::new(d(3), d(4), d(5)))
    }
}

/// Where the digit planes sit in H.
#[derive(Clone, Debug)]
pub struct Placement {
    pub hand: [Vector3<f64>; 3],
    pub index_z: f64,
    pub thumb_cmc: Vector3<f64>,
    /// Thumb in-plane Y axis in H: (0, cos τ, sin τ).
    pub thumb_y: Vector3<f64>,
    pub skin: f64,
}

impl Placement {
    pub fn new(spec: &CohortSpec) -> Placement {
        let m = &spec.markers;
        let tau = m.thumb_plane_tilt_deg.to_radians();
        Placement {
            hand: [Vector3::from(m.hand_o_mm), Vector3::from(m.hand_x_mm), Vector3::from(m.hand_y_mm)],
            index_z: m.index_plane_z_mm,
            thumb_cmc: Vector3::from(m.thumb_cmc_mm),
            thumb_y: Vector3::new(0.0, tau.cos(), tau.sin()),
            skin: m.skin_offset_mm,
        }
    }

    /// A point of the index plane → H \[mm\].
    pub fn index_to_h(&self, p: V2<f64>) -> Vector3<f64> {
        Vector3::new(p.x, p.y, self.index_z)
    }

    /// A point of the thumb plane → H \[mm\].
    pub fn thumb_to_h(&self, p: V2<f64>) -> Vector3<f64> {
        self.thumb_cmc + Vector3::x() * p.x + self.thumb_y * p.y
    }
}

/// The four joint markers of a digit in its plane \[mm\]: base, J2, J3 and tip, each
/// `skin` along `e(φ + π/2)` of the segment starting there (tip: the distal phalanx).
pub fn digit_markers(model: &DigitModel, theta: &[f64; 3], segments: &[f64; 3], skin: f64) -> [V2<f64>; 4] {
    let [phi1, phi2, phi3] = model.segment_angles(theta);
    let sk = model.skeleton(theta, segments);
    let n = |phi: f64| e(phi + FRAC_PI_2).scale(skin);
    [sk[0] + n(phi1), sk[1] + n(phi2), sk[2] + n(phi3), sk[3] + n(phi3)]
}

/// The noise-free marker positions in H at one pose \[mm\], in [`MARKERS`] order.
pub fn markers_in_h(
    place: &Placement,
    index: &DigitModel,
    thumb: &DigitModel,
    pose: &[f64; 7],
    seg_index: &[f64; 3],
    seg_thumb: &[f64; 3],
) -> [Vector3<f64>; 11] {
    let ti = [pose[INDEX[0]], pose[INDEX[1]], 0.0];
    let tt = [pose[THUMB[0]], pose[THUMB[1]], pose[THUMB[2]]];
    let mi = digit_markers(index, &ti, seg_index, place.skin);
    let mt = digit_markers(thumb, &tt, seg_thumb, place.skin);
    [
        place.hand[0],
        place.hand[1],
        place.hand[2],
        place.index_to_h(mi[0]),
        place.index_to_h(mi[1]),
        place.index_to_h(mi[2]),
        place.index_to_h(mi[3]),
        place.thumb_to_h(mt[0]),
        place.thumb_to_h(mt[1]),
        place.thumb_to_h(mt[2]),
        place.thumb_to_h(mt[3]),
    ]
}

/// Inputs of one trial's mocap.
pub struct MocapInput<'a> {
    pub spec: &'a CohortSpec,
    pub plan: &'a TrialPlan,
    pub index: &'a DigitModel,
    pub thumb: &'a DigitModel,
    pub true_index: &'a TrueDigit,
    pub true_thumb: &'a TrueDigit,
    /// Mocap start after exo start \[s\].
    pub offset_s: f64,
    /// Last exo sample time \[s\]: the mocap records until then.
    pub exo_end_s: f64,
    /// Exo time of the TTL edge, when the subject has the sync line \[s\].
    pub ttl_exo_s: Option<f64>,
    /// Pulse length as the exo emits it \[s\].
    pub pulse_s: f64,
}

/// Number of mocap frames from the mocap start until the exo's last sample.
pub fn frame_count(offset_s: f64, exo_end_s: f64, rate_hz: f64) -> usize {
    if exo_end_s < offset_s {
        return 0;
    }
    ((exo_end_s - offset_s) * rate_hz + 1e-9).floor() as usize + 1
}

/// Simulate one trial's mocap. `rng_*`: lab motion, marker noise, gaps, analog noise.
pub fn simulate(
    inp: &MocapInput,
    rng_lab: &mut ChaCha8Rng,
    rng_noise: &mut ChaCha8Rng,
    rng_gaps: &mut ChaCha8Rng,
    rng_analog: &mut ChaCha8Rng,
) -> C3d {
    let spec = inp.spec;
    let st = &spec.streams;
    let mk = &spec.markers;
    let rate = st.mocap_hz;
    let frames = frame_count(inp.offset_s, inp.exo_end_s, rate);
    let place = Placement::new(spec);
    let lab = LabMotion::draw(spec, rng_lab);
    let nm = MARKERS.len();
    let mut points: Vec<Option<[f64; 3]>> = Vec::with_capacity(frames * nm);
    for f in 0..frames {
        let t = inp.offset_s + f as f64 / rate;
        let pose = inp.plan.pose(t);
        let h =
            markers_in_h(&place, inp.index, inp.thumb, &pose, &inp.true_index.segments_mm, &inp.true_thumb.segments_mm);
        let (r, tr) = lab.at(t);
        for p in h.iter() {
            let q = r * p + tr;
            let mut out = [q.x, q.y, q.z];
            for c in out.iter_mut() {
                *c += normal(rng_noise, 0.0, mk.noise_sd_mm);
            }
            points.push(Some(out));
        }
    }
    // Gaps.
    let seconds = frames as f64 / rate;
    let mut gap = vec![vec![false; frames]; nm];
    for (m, name) in MARKERS.iter().enumerate() {
        let r = if name.starts_with("THB_") { mk.gaps.thumb_rate_per_s } else { mk.gaps.rate_per_s };
        let lambda = r * seconds;
        let n = if lambda > 0.0 && frames > 0 {
            Poisson::new(lambda).map(|p| p.sample(rng_gaps) as usize).unwrap_or(0)
        } else {
            0
        };
        for _ in 0..n {
            let start = rng_gaps.random_range(0..frames);
            let len = rng_gaps.random_range(mk.gaps.min_frames..=mk.gaps.max_frames) as usize;
            let end = (start + len).min(frames);
            if m < 3 {
                let others: Vec<usize> = (0..3).filter(|&k| k != m).collect();
                if (start..end).any(|f| others.iter().all(|&k| gap[k][f])) {
                    continue;
                }
            }
            for g in &mut gap[m][start..end] {
                *g = true;
            }
        }
    }
    for (m, g) in gap.iter().enumerate() {
        for (f, &missing) in g.iter().enumerate() {
            if missing {
                points[f * nm + m] = None;
            }
        }
    }
    // Analog SYNC.
    let (analog_labels, analog_rate_hz, analog) = match inp.ttl_exo_s {
        Some(t_ttl) => {
            let per_frame = (st.analog_hz / rate).round() as usize;
            let n = frames * per_frame;
            let edge = t_ttl - inp.offset_s;
            let fall = edge + inp.pulse_s;
            let ramp = |x: f64| {
                if st.sync_rise_s > 0.0 {
                    (x / st.sync_rise_s + 0.5).clamp(0.0, 1.0)
                } else if x >= 0.0 {
                    1.0
                } else {
                    0.0
                }
            };
            let ch: Vec<f64> = (0..n)
                .map(|j| {
                    let tau = j as f64 / st.analog_hz;
                    st.sync_volts * (ramp(tau - edge) - ramp(tau - fall)) + normal(rng_analog, 0.0, st.sync_noise_v)
                })
                .collect();
            (vec![SYNC_LABEL.to_string()], st.analog_hz, vec![ch])
        }
        None => (vec![], 0.0, vec![]),
    };
    C3d {
        labels: MARKERS.iter().map(|m| format!("{}{m}", mk.label_prefix)).collect(),
        point_rate_hz: rate,
        first_frame: 1,
        frames,
        points,
        units: "mm".into(),
        units_assumed: false,
        analog_labels,
        analog_rate_hz,
        analog,
        processor: Processor::Intel,
        manufacturer: Some("exocal digital twin".into()),
    }
}
