//! Derivatives of the forward model with respect to the virtual links, by forward-mode
//! automatic differentiation (`num-dual`'s `DualSVec64<N>`): one forward pass carries
//! the value and the gradient with respect to all N links. Exact to rounding; checked
//! against central finite differences in the tests.

use super::{DigitModel, Forward, Sensors};
use nalgebra::{Const, U1};
use num_dual::{Derivative, DualNum, DualSVec64};

/// Lift links into dual numbers seeded with the unit directions.
#[inline]
pub fn seed<const N: usize>(links: &[f64]) -> [DualSVec64<N>; N] {
    std::array::from_fn(|i| DualSVec64::new(links[i], Derivative::derivative_generic(Const::<N>, U1, i)))
}

/// The gradient of a dual number as an array.
#[inline]
pub fn grad<const N: usize>(x: &DualSVec64<N>) -> [f64; N] {
    let m = x.eps.unwrap_generic(Const::<N>, U1);
    std::array::from_fn(|i| m[i])
}

/// Value and gradients with respect to the links of one forward solve.
#[derive(Clone, Debug)]
pub struct ForwardGrad<const N: usize> {
    /// The forward solve on real parts.
    pub value: Forward<f64>,
    /// ∂θ_j/∂links for the three joint slots \[rad/mm\].
    pub d_theta: [[f64; N]; 3],
    /// ∂δ̂_j/∂links \[rad/mm\].
    pub d_delta: [[f64; N]; 2],
}

/// Forward model with its exact Jacobian with respect to the N = 6 (finger) or 8
/// (thumb) virtual links. `N` must equal the digit's link count.
pub fn forward_grad<const N: usize>(model: &DigitModel, links: &[f64], l2: f64, s: &Sensors) -> ForwardGrad<N> {
    let x = seed::<N>(links);
    let f = model.forward(&x, l2, s);
    let re = |v: crate::geometry::V2<DualSVec64<N>>| v.re();
    let value = Forward {
        theta: [f.theta[0].re(), f.theta[1].re(), f.theta[2].re()],
        phi: [f.phi[0].re(), f.phi[1].re(), f.phi[2].re()],
        delta_hat: [f.delta_hat[0].re(), f.delta_hat[1].re()],
        closed: f.closed,
        gap_mm: f.gap_mm,
        points: super::Points {
            o: re(f.points.o),
            p: re(f.points.p),
            j2: re(f.points.j2),
            r2: re(f.points.r2),
            a2: re(f.points.a2),
            j3: re(f.points.j3),
            r3: re(f.points.r3),
            a3: re(f.points.a3),
        },
    };
    ForwardGrad {
        value,
        d_theta: [grad(&f.theta[0]), grad(&f.theta[1]), grad(&f.theta[2])],
        d_delta: [grad(&f.delta_hat[0]), grad(&f.delta_hat[1])],
    }
}

/// The fingertip of one forward solve and its derivative with respect to the links.
#[derive(Clone, Copy, Debug)]
pub struct FingertipGrad<const N: usize> {
    /// [`DigitModel::fingertip`] at the solved joints \[mm\].
    pub tip: crate::geometry::V2<f64>,
    /// ∂tip/∂links per axis (x, y) \[mm/mm\].
    pub d_tip: [[f64; N]; 2],
    /// Whether every loop closed.
    pub closed: bool,
}

/// The fingertip (docs/model.md §2.5) at links `links` from readings `s`, with segment 1 the
/// link x2 (the segment-1 length the calibration finds) and `l23` = (L2, L3) \[mm\] fixed, and
/// its exact derivative with respect to the N links: through the joint angles of the forward
/// model and through L1 = x2. The same [`DigitModel::fingertip`] evaluated in dual numbers.
pub fn fingertip_grad<const N: usize>(
    model: &DigitModel,
    links: &[f64],
    l2: f64,
    l23: [f64; 2],
    s: &Sensors,
) -> FingertipGrad<N> {
    let x = seed::<N>(links);
    let f = model.forward(&x, l2, s);
    let tip = model.fingertip(&f.theta, &[x[2], DualSVec64::from(l23[0]), DualSVec64::from(l23[1])]);
    FingertipGrad { tip: tip.re(), d_tip: [grad(&tip.x), grad(&tip.y)], closed: f.closed }
}
