//! A digit built from its loops (docs/model.md §2): forward (sensor angles → joint angles,
//! predicted redundant sensors, closure), inverse (joint angles → sensor angles, for the
//! twin) and the fingertip (§2.5).
//!
//! Conventions (§1): digit frame at the base joint, X distal, Y dorsal; segment k has
//! absolute angle `φ1 = ψ0 − θ1`, `φk = φ(k−1) − θk`, so flexion is positive.

use super::{rrpr, rrrr};
use crate::geometry::{c, e, wrap, Real, V2};
use serde::{Deserialize, Serialize};
use std::f64::consts::FRAC_PI_2;

/// A digit the device carries (docs/formats.md §6): the names of the device file's
/// `[digits.<name>]` tables, parsed once when the file is loaded. The variants are in name
/// order, so a map keyed by `Digit` iterates as one keyed by the name did; serde writes and
/// reads the lowercase name (`"index"`, `"middle"`, `"thumb"`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Digit {
    /// Index finger.
    Index,
    /// Middle finger.
    Middle,
    /// Thumb.
    Thumb,
}

impl Digit {
    /// Every digit, in name order.
    pub const ALL: [Digit; 3] = [Digit::Index, Digit::Middle, Digit::Thumb];

    /// The name as written in files, columns and messages.
    pub fn as_str(self) -> &'static str {
        match self {
            Digit::Index => "index",
            Digit::Middle => "middle",
            Digit::Thumb => "thumb",
        }
    }

    /// The topology this digit has (docs/model.md §2): the thumb's, or a finger's.
    pub fn kind(self) -> DigitKind {
        match self {
            Digit::Thumb => DigitKind::Thumb,
            Digit::Index | Digit::Middle => DigitKind::Finger,
        }
    }
}

impl std::fmt::Display for Digit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A name that is not one of [`Digit::ALL`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown digit '{0}' (expected one of: index, middle, thumb)")]
pub struct UnknownDigit(pub String);

impl std::str::FromStr for Digit {
    type Err = UnknownDigit;
    fn from_str(s: &str) -> Result<Digit, UnknownDigit> {
        Digit::ALL.into_iter().find(|d| d.as_str() == s).ok_or_else(|| UnknownDigit(s.to_string()))
    }
}

/// The two digit topologies.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DigitKind {
    /// Index or middle finger: RRPR + one RRRR; joints MCP, PIP (DIP coupled).
    Finger,
    /// Thumb: RRPR + two RRRR; joints CMC, MCP, IP.
    Thumb,
}

impl DigitKind {
    /// Number of virtual links (6 for a finger, 8 for the thumb).
    pub fn n_links(self) -> usize {
        match self {
            DigitKind::Finger => 6,
            DigitKind::Thumb => 8,
        }
    }
    /// Number of modelled joints (2 for a finger, 3 for the thumb).
    pub fn n_joints(self) -> usize {
        match self {
            DigitKind::Finger => 2,
            DigitKind::Thumb => 3,
        }
    }
    /// Number of sensors (4 for a finger, 5 for the thumb).
    pub fn n_sensors(self) -> usize {
        match self {
            DigitKind::Finger => 4,
            DigitKind::Thumb => 5,
        }
    }
    /// Sensor channel names in recording order (finger: alpha2, beta2, delta1, delta2;
    /// thumb: alpha2, beta2, gamma2, delta1, delta2p).
    pub fn sensor_names(self) -> &'static [&'static str] {
        match self {
            DigitKind::Finger => &["alpha2", "beta2", "delta1", "delta2"],
            DigitKind::Thumb => &["alpha2", "beta2", "gamma2", "delta1", "delta2p"],
        }
    }
    /// Names of the virtual links, for messages and reports.
    pub fn link_names(self) -> &'static [&'static str] {
        match self {
            DigitKind::Finger => &["x1", "y1", "x2", "y2", "x3", "y3"],
            DigitKind::Thumb => &["x1", "y1", "x2", "y2", "x3", "y3", "x4", "y4"],
        }
    }
}

/// The sensor readings of one digit at one sample \[rad\]. For a finger `gamma2` is unused
/// and `delta2` is δ2; for the thumb `delta2` is δ2'.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sensors {
    pub alpha2: f64,
    pub beta2: f64,
    pub gamma2: f64,
    pub delta1: f64,
    pub delta2: f64,
}

impl Sensors {
    /// In the device's channel order (finger: α2 β2 δ1 δ2; thumb: α2 β2 γ2 δ1 δ2').
    pub fn to_vec(&self, kind: DigitKind) -> Vec<f64> {
        match kind {
            DigitKind::Finger => vec![self.alpha2, self.beta2, self.delta1, self.delta2],
            DigitKind::Thumb => vec![self.alpha2, self.beta2, self.gamma2, self.delta1, self.delta2],
        }
    }
    /// From values in the device's channel order.
    pub fn from_slice(kind: DigitKind, v: &[f64]) -> Sensors {
        match kind {
            DigitKind::Finger => Sensors { alpha2: v[0], beta2: v[1], gamma2: 0.0, delta1: v[2], delta2: v[3] },
            DigitKind::Thumb => Sensors { alpha2: v[0], beta2: v[1], gamma2: v[2], delta1: v[3], delta2: v[4] },
        }
    }
}

/// The joints, exo points and closure of one forward solve.
#[derive(Clone, Copy, Debug)]
pub struct Forward<T> {
    /// Joint angles \[rad\]: finger (MCP, PIP, unused), thumb (CMC, MCP, IP).
    pub theta: [T; 3],
    /// Absolute segment angles φ1, φ2, φ3 \[rad\] (finger φ3 unused here; see [`DigitModel::fingertip`]).
    pub phi: [T; 3],
    /// Predicted redundant sensors δ̂1 and δ̂2 (finger) or δ̂2' (thumb) \[rad\].
    pub delta_hat: [T; 2],
    /// True when every loop closed.
    pub closed: bool,
    /// Sum of the loops' closure gaps \[mm\] (0 when closed).
    pub gap_mm: f64,
    /// Linkage points, digit frame \[mm\].
    pub points: Points<T>,
}

/// Named points of the linkage (labels as in docs/model.md §2 and the drawing).
#[derive(Clone, Copy, Debug)]
pub struct Points<T> {
    /// O: exo base joint.
    pub o: V2<T>,
    /// P: slider joint, end of b1.
    pub p: V2<T>,
    /// J2: second joint (PIP; thumb MCP).
    pub j2: V2<T>,
    /// R2: middle joint of loop 2.
    pub r2: V2<T>,
    /// A2: attachment on segment 2.
    pub a2: V2<T>,
    /// J3, R3, A3 (thumb only; zero for a finger).
    pub j3: V2<T>,
    pub r3: V2<T>,
    pub a3: V2<T>,
}

/// Why the inverse model refuses a pose.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum InverseError {
    /// A loop cannot be assembled at this pose with these links.
    #[error("the linkage cannot close at this pose (loop {loop_index})")]
    NotClosed { loop_index: usize },
}

/// A checked digit model: device constants and defaults for one digit.
#[derive(Clone, Debug)]
pub struct DigitModel {
    /// Which digit (its name is `digit.as_str()`).
    pub digit: Digit,
    pub kind: DigitKind,
    /// ψ0 \[rad\].
    pub psi0: f64,
    /// Exo link b1 \[mm\].
    pub b1: f64,
    /// (d2, a2) \[mm\].
    pub loop2: (f64, f64),
    /// (d3, a3) \[mm\], thumb only.
    pub loop3: Option<(f64, f64)>,
    /// DIP/PIP coupling (fingers).
    pub k_dip: f64,
    /// Nominal virtual links \[mm\].
    pub nominal_links: Vec<f64>,
    /// Nominal segments (L1, L2, L3) for the reference hand \[mm\].
    pub nominal_segments: [f64; 3],
    /// Reference hand length \[cm\].
    pub reference_hand_length_cm: f64,
    /// Segment lengths as fractions of hand length.
    pub segment_ratios: [f64; 3],
    /// Joint names.
    pub joints: Vec<String>,
    /// Range of motion per joint \[rad\].
    pub rom: Vec<(f64, f64)>,
    /// Sensor channel names.
    pub sensors: Vec<String>,
    /// Mechanical sensor ranges \[rad\].
    pub sensor_range: Vec<(f64, f64)>,
}

impl DigitModel {
    /// Whether sensor `k`'s reading \[rad\] lies inside its mechanical range. The reading is
    /// first wrapped to within ±180° of the range's centre, so a range may cross ±180°
    /// (the thumb's δ2' does) and a wrapped reading of such a sensor is still accepted.
    pub fn sensor_in_range(&self, k: usize, value: f64) -> bool {
        let (lo, hi) = self.sensor_range[k];
        let centre = 0.5 * (lo + hi);
        let v = wrap(value - centre) + centre;
        (lo..=hi).contains(&v)
    }

    /// Anthropometric segment lengths for a hand length \[cm\] → \[mm\].
    pub fn segments_for_hand(&self, hand_length_cm: f64) -> [f64; 3] {
        let hl_mm = hand_length_cm * 10.0;
        [self.segment_ratios[0] * hl_mm, self.segment_ratios[1] * hl_mm, self.segment_ratios[2] * hl_mm]
    }

    /// Forward model (docs/model.md §2.1–2.3): sensor angles → joint angles.
    ///
    /// * `links` — virtual links (x1, y1, x2, y2, x3, y3[, x4, y4]) \[mm\], any [`Real`]
    ///   scalar (dual numbers give derivatives with respect to the links)
    /// * `l2` — segment-2 length that places J3 (thumb; ignored for a finger) \[mm\]
    /// * `s` — sensor readings \[rad\]; δ1, δ2 are not used (they are predicted)
    ///
    /// Never returns NaN for finite inputs: where a loop cannot close the nearest
    /// configuration is returned with `closed = false` and the gap in mm.
    #[inline]
    pub fn forward<T: Real>(&self, links: &[T], l2: f64, s: &Sensors) -> Forward<T> {
        debug_assert_eq!(links.len(), self.kind.n_links());
        let v1 = V2::new(links[0], links[1]);
        let l1 = links[2];
        let c1 = links[3];
        let v2 = V2::new(links[4], links[5]);
        let alpha2: T = c(s.alpha2);
        let lp1 = rrpr::forward(v1, self.b1, c1, alpha2);
        let phi1 = lp1.phi1;
        let theta1 = wrap(c::<T>(self.psi0) - phi1);
        let j2 = e(phi1).scale(l1);
        let (d2, a2) = self.loop2;
        let lp2 = rrrr::forward(lp1.p, d2, a2, c(s.beta2), j2, v2);
        let phi2 = lp2.phi;
        let theta2 = wrap(phi1 - phi2);
        let delta1 = wrap((lp2.r - lp1.p).angle() - alpha2);
        let zero = V2::new(c(0.0), c(0.0));
        let mut points = Points { o: v1, p: lp1.p, j2, r2: lp2.r, a2: lp2.a, j3: zero, r3: zero, a3: zero };
        let mut gap = lp1.gap_mm + lp2.gap_mm;
        let (theta3, phi3, delta2) = match (self.kind, self.loop3) {
            (DigitKind::Thumb, Some((d3, a3))) => {
                let v3 = V2::new(links[6], links[7]);
                let j3 = j2 + e(phi2).scale(c(l2));
                let lp3 = rrrr::forward(lp2.a, d3, a3, c(s.gamma2), j3, v3);
                gap += lp3.gap_mm;
                points.j3 = j3;
                points.r3 = lp3.r;
                points.a3 = lp3.a;
                let d2p = wrap((lp3.r - lp2.a).angle() - (lp2.r - lp2.a).angle());
                (wrap(phi2 - lp3.phi), lp3.phi, d2p)
            }
            _ => {
                let d2 = wrap((lp2.r - lp2.a).angle() - (phi2 + c::<T>(FRAC_PI_2)));
                (c(0.0), c(0.0), d2)
            }
        };
        Forward {
            theta: [theta1, theta2, theta3],
            phi: [phi1, phi2, phi3],
            delta_hat: [delta1, delta2],
            closed: gap == 0.0,
            gap_mm: gap,
            points,
        }
    }

    /// Joint angles only (θ1, θ2, θ3) \[rad\]: [`forward`](Self::forward) without the
    /// redundant-sensor predictions and the loops' middle joints, for scoring many
    /// candidates. Same values as `forward(..).theta`.
    #[inline]
    pub fn joint_angles(&self, links: &[f64], l2: f64, s: &Sensors) -> [f64; 3] {
        let v1 = V2::new(links[0], links[1]);
        let lp1 = rrpr::forward(v1, self.b1, links[3], s.alpha2);
        let phi1 = lp1.phi1;
        let j2 = e(phi1).scale(links[2]);
        let (d2, a2) = self.loop2;
        let (a2_pt, phi2, _) = rrrr::attachment(lp1.p, d2, a2, s.beta2, j2, V2::new(links[4], links[5]));
        let theta3 = match (self.kind, self.loop3) {
            (DigitKind::Thumb, Some((d3, a3))) => {
                let j3 = j2 + e(phi2).scale(l2);
                let (_, phi3, _) = rrrr::attachment(a2_pt, d3, a3, s.gamma2, j3, V2::new(links[6], links[7]));
                wrap(phi2 - phi3)
            }
            _ => 0.0,
        };
        [wrap(self.psi0 - phi1), wrap(phi1 - phi2), theta3]
    }

    /// Inverse model (docs/model.md §2.4): joint angles \[rad\] → sensor readings \[rad\], for the
    /// digital twin. `theta` holds (MCP, PIP) for a finger, (CMC, MCP, IP) for the thumb.
    /// Refuses a pose that does not close.
    pub fn inverse(&self, links: &[f64], l2: f64, theta: &[f64]) -> Result<Sensors, InverseError> {
        self.inverse_points(links, l2, theta).map(|(s, _)| s)
    }

    /// [`inverse`](Self::inverse), also returning the linkage points.
    pub fn inverse_points(
        &self,
        links: &[f64],
        l2: f64,
        theta: &[f64],
    ) -> Result<(Sensors, Points<f64>), InverseError> {
        let v1 = V2::new(links[0], links[1]);
        let (l1, c1) = (links[2], links[3]);
        let v2 = V2::new(links[4], links[5]);
        let phi1 = self.psi0 - theta[0];
        let alpha2 = rrpr::inverse(v1, self.b1, c1, phi1).ok_or(InverseError::NotClosed { loop_index: 1 })?;
        let p = v1 + e(alpha2).scale(self.b1);
        let j2 = e(phi1).scale(l1);
        let phi2 = phi1 - theta[1];
        let (d2, a2) = self.loop2;
        let (beta2, lp2) = rrrr::inverse(p, d2, a2, j2, v2, phi2).ok_or(InverseError::NotClosed { loop_index: 2 })?;
        let delta1 = wrap((lp2.r - p).angle() - alpha2);
        let zero = V2::new(0.0, 0.0);
        let mut points = Points { o: v1, p, j2, r2: lp2.r, a2: lp2.a, j3: zero, r3: zero, a3: zero };
        let sensors = match (self.kind, self.loop3) {
            (DigitKind::Thumb, Some((d3, a3))) => {
                let v3 = V2::new(links[6], links[7]);
                let j3 = j2 + e(phi2).scale(l2);
                let phi3 = phi2 - theta[2];
                let (gamma2, lp3) =
                    rrrr::inverse(lp2.a, d3, a3, j3, v3, phi3).ok_or(InverseError::NotClosed { loop_index: 3 })?;
                points.j3 = j3;
                points.r3 = lp3.r;
                points.a3 = lp3.a;
                let d2p = wrap((lp3.r - lp2.a).angle() - (lp2.r - lp2.a).angle());
                Sensors { alpha2, beta2, gamma2, delta1, delta2: d2p }
            }
            _ => {
                let d2 = wrap((lp2.r - lp2.a).angle() - (phi2 + FRAC_PI_2));
                Sensors { alpha2, beta2, gamma2: 0.0, delta1, delta2: d2 }
            }
        };
        Ok((sensors, points))
    }

    /// Full joint angles (θ1, θ2, θ3) \[rad\] from the modelled ones: a finger's DIP is
    /// `k_dip·θ2` (docs/model.md §2.5).
    #[inline]
    pub fn full_joints<T: Real>(&self, theta: &[T; 3]) -> [T; 3] {
        match self.kind {
            DigitKind::Finger => [theta[0], theta[1], theta[1] * self.k_dip],
            DigitKind::Thumb => *theta,
        }
    }

    /// Absolute angles of the three segments (docs/model.md §2.5) \[rad\]: `φ1 = ψ0 − θ1`,
    /// `φ2 = φ1 − θ2`, `φ3 = φ2 − θ3` (thumb) or `φ2 − k_dip·θ2` (finger), from the modelled
    /// joint angles `theta` \[rad\].
    #[inline]
    pub fn segment_angles<T: Real>(&self, theta: &[T; 3]) -> [T; 3] {
        let j = self.full_joints(theta);
        let phi1 = c::<T>(self.psi0) - j[0];
        let phi2 = phi1 - j[1];
        [phi1, phi2, phi2 - j[2]]
    }

    /// Fingertip in the digit plane relative to the base joint (docs/model.md §2.5) \[mm\]:
    /// `tip = L1·e(φ1) + L2·e(φ2) + L3·e(φ3)` with the angles of
    /// [`DigitModel::segment_angles`]. Generic in the scalar, so that dual numbers carry its
    /// derivative ([`super::jacobian::fingertip_grad`]).
    ///
    /// * `theta` — modelled joint angles \[rad\]; `segments` — (L1, L2, L3) \[mm\]
    #[inline]
    pub fn fingertip<T: Real>(&self, theta: &[T; 3], segments: &[T; 3]) -> V2<T> {
        let [phi1, phi2, phi3] = self.segment_angles(theta);
        tip_from_directions(&[e(phi1), e(phi2), e(phi3)], segments)
    }

    /// Positions of the digit's joints and tip (base, J2, J3, tip) for drawing \[mm\].
    /// The tip is [`DigitModel::fingertip`]'s, to the bit.
    pub fn skeleton(&self, theta: &[f64; 3], segments: &[f64; 3]) -> [V2<f64>; 4] {
        let [phi1, phi2, _] = self.segment_angles(theta);
        let base = V2::new(0.0, 0.0);
        let j2 = e(phi1).scale(segments[0]);
        let j3 = j2 + e(phi2).scale(segments[1]);
        [base, j2, j3, self.fingertip(theta, segments)]
    }
}

/// The fingertip from the unit directions of the three segments (docs/model.md §2.5)
/// \[mm\]: `tip = L1·u1 + L2·u2 + L3·u3`, `u_k = e(φ_k)`, `segments` = (L1, L2, L3) \[mm\]. For
/// callers that hold the directions already (the vectorised kernel's lanes);
/// [`DigitModel::fingertip`] computes them from the joint angles.
#[inline]
pub fn tip_from_directions<T: Real>(u: &[V2<T>; 3], segments: &[T; 3]) -> V2<T> {
    u[0].scale(segments[0]) + u[1].scale(segments[1]) + u[2].scale(segments[2])
}
