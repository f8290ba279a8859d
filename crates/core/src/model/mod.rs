//! The kinematic model of docs/model.md §2: the proximal RRPR loop ([`rrpr`]), the RRRR loops
//! ([`rrrr`]) and a digit built from them ([`digit`]) — forward, inverse, fingertip —
//! plus the derivatives of the forward model with respect to the virtual links
//! ([`jacobian`], forward-mode automatic differentiation through `num-dual`), and the
//! calibration's and search's hot path ([`fast`]: the same values and derivatives with the
//! sensor-only and link-only work hoisted out of the per-sample loop).

mod digit;
pub mod fast;
pub mod frames;
pub mod jacobian;
pub mod rrpr;
pub mod rrrr;

pub use digit::{
    tip_from_directions, Digit, DigitKind, DigitModel, Forward, InverseError, Points, Sensors, UnknownDigit,
};

#[cfg(test)]
pub(crate) mod tests;
