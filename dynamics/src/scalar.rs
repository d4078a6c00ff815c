//! The scalar abstraction: every model equation is written once, generic over [`Scalar`], and
//! runs with `f64` (simulation) and with num-dual dual numbers (exact derivatives).
//!
//! Branches in the model only ever look at the real part ([`num_dual::DualStruct::re`]); the smooth
//! helpers below replace `abs`, `max` and `sign` where a derivative is needed.

use num_dual::{Derivative, Dual64, DualNum, DualSVec64};

use crate::tyre::{mf_core, TyreForces, TyreModel};
use crate::tyre4::{chain4, forces4};

/// A real number type the model can run with: `f64`, [`Dual64`], or [`DualSVec64<N>`].
///
/// A thin layer over [`num_dual::DualNum`] (always `Copy`, primitive `f64`) plus what the model
/// needs for exact shortcuts: whether a value carries derivatives, and the tyre evaluation,
/// of all four tyres at once ([`Scalar::tyre_forces4`]: SIMD lanes, see [`crate::tyre4`]).
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {
    /// True for dual-number types (worth the tyre chain-rule shortcut).
    const IS_DUAL: bool;

    /// True when the value and all its derivative parts are exactly zero, so a term
    /// multiplied by it can be skipped without changing the value or any derivative.
    fn is_exact_zero(&self) -> bool;

    /// True when the value carries no (or only zero) derivative parts.
    fn is_constant(&self) -> bool;

    /// A constant (no derivative part) from an `f64`.
    #[inline(always)]
    fn c(v: f64) -> Self {
        Self::from(v)
    }

    /// Arctangent (model code calls the free function [`atan`]).
    #[inline(always)]
    fn s_atan(self) -> Self {
        DualNum::atan(&self)
    }
    /// Sine.
    #[inline(always)]
    fn s_sin(self) -> Self {
        DualNum::sin(&self)
    }
    /// Cosine.
    #[inline(always)]
    fn s_cos(self) -> Self {
        DualNum::cos(&self)
    }
    /// Sine and cosine.
    #[inline(always)]
    fn s_sin_cos(self) -> (Self, Self) {
        DualNum::sin_cos(&self)
    }
    /// Exponential.
    #[inline(always)]
    fn s_exp(self) -> Self {
        DualNum::exp(&self)
    }
    /// Square root.
    #[inline(always)]
    fn s_sqrt(self) -> Self {
        DualNum::sqrt(&self)
    }

    /// Magic Formula forces of one tyre (see [`crate::tyre`]).
    #[inline(always)]
    fn tyre_forces(
        m: &TyreModel<Self>,
        fz: Self,
        tan_alpha: Self,
        kappa: Self,
    ) -> TyreForces<Self> {
        mf_core(&m.consts, fz, tan_alpha, kappa)
    }

    /// Magic Formula forces of the four tyres (FL, FR, RL, RR) in one lane evaluation
    /// ([`crate::tyre4`]): dual types with constant tyre coefficients take the local
    /// derivatives from lanes and apply the chain rule; otherwise the formula runs per tyre.
    #[inline(always)]
    fn tyre_forces4(
        m: &TyreModel<Self>,
        fz: [Self; 4],
        tan_alpha: [Self; 4],
        kappa: [Self; 4],
    ) -> [TyreForces<Self>; 4] {
        match &m.const_re {
            Some(k) => chain4(k, fz, tan_alpha, kappa),
            None => std::array::from_fn(|i| mf_core(&m.consts, fz[i], tan_alpha[i], kappa[i])),
        }
    }
}

impl Scalar for f64 {
    const IS_DUAL: bool = false;
    // The f64 path calls std directly (inlined libm calls / sqrt instruction).
    #[inline(always)]
    fn s_atan(self) -> Self {
        f64::atan(self)
    }
    #[inline(always)]
    fn s_sin(self) -> Self {
        f64::sin(self)
    }
    #[inline(always)]
    fn s_cos(self) -> Self {
        f64::cos(self)
    }
    #[inline(always)]
    fn s_sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline(always)]
    fn s_exp(self) -> Self {
        f64::exp(self)
    }
    #[inline(always)]
    fn s_sqrt(self) -> Self {
        f64::sqrt(self)
    }
    #[inline(always)]
    fn is_exact_zero(&self) -> bool {
        *self == 0.0
    }
    #[inline(always)]
    fn is_constant(&self) -> bool {
        true
    }
    #[inline(always)]
    fn tyre_forces4(
        m: &TyreModel<Self>,
        fz: [Self; 4],
        tan_alpha: [Self; 4],
        kappa: [Self; 4],
    ) -> [TyreForces<Self>; 4] {
        forces4(&m.consts, fz, tan_alpha, kappa)
    }
}

impl Scalar for Dual64 {
    const IS_DUAL: bool = true;
    #[inline]
    fn is_exact_zero(&self) -> bool {
        self.re == 0.0 && self.eps == 0.0
    }
    #[inline]
    fn is_constant(&self) -> bool {
        self.eps == 0.0
    }
}

impl<const N: usize> Scalar for DualSVec64<N> {
    const IS_DUAL: bool = true;
    #[inline]
    fn is_exact_zero(&self) -> bool {
        self.re == 0.0 && self.is_constant()
    }
    #[inline]
    fn is_constant(&self) -> bool {
        match &self.eps {
            Derivative(None) => true,
            Derivative(Some(v)) => v.iter().all(|d| *d == 0.0),
        }
    }
}

/// Arctangent.
#[inline(always)]
pub fn atan<T: Scalar>(x: T) -> T {
    x.s_atan()
}

/// Sine.
#[inline(always)]
pub fn sin<T: Scalar>(x: T) -> T {
    x.s_sin()
}

/// Cosine.
#[inline(always)]
pub fn cos<T: Scalar>(x: T) -> T {
    x.s_cos()
}

/// Sine and cosine.
#[inline(always)]
pub fn sin_cos<T: Scalar>(x: T) -> (T, T) {
    x.s_sin_cos()
}

/// Exponential.
#[inline(always)]
pub fn exp<T: Scalar>(x: T) -> T {
    x.s_exp()
}

/// Square root.
#[inline(always)]
pub fn sqrt<T: Scalar>(x: T) -> T {
    x.s_sqrt()
}

/// Smooth sign with exact saturation: the odd quintic x (15 - 10 x^2 + 3 x^4) / 8 for
/// |x| < 1 (the integral of (1 - x^2)^2, so C2-continuous) and exactly +-1 beyond. Slope 15/8
/// at 0. Cheaper than tanh and exactly saturated, so friction-like torques reach their full
/// value at a finite speed.
#[inline(always)]
pub fn smooth_sign<T: Scalar>(x: T) -> T {
    let r = x.re();
    if r >= 1.0 {
        T::c(1.0)
    } else if r <= -1.0 {
        T::c(-1.0)
    } else {
        let x2 = x * x;
        x * ((x2 * 3.0 - 10.0) * x2 + 15.0) * 0.125
    }
}

/// Real part of any scalar (the `f64` value a dual number carries).
#[inline(always)]
pub fn re<T: Scalar>(x: T) -> f64 {
    x.re()
}

/// Smooth absolute value `sqrt(x^2 + eps^2)`: equals |x| far from 0, differentiable at 0.
#[inline(always)]
pub fn smooth_abs<T: Scalar>(x: T, eps: f64) -> T {
    sqrt(x * x + eps * eps)
}

/// Smooth maximum `(a + b + sqrt((a-b)^2 + w^2)) / 2`: never below `max(a, b)`, and within
/// `w^2 / (4 |a-b|)` of it away from the corner; `w` sets the width of the rounded corner.
#[inline(always)]
pub fn smooth_max<T: Scalar>(a: T, b: T, w: f64) -> T {
    let d = a - b;
    (a + b + sqrt(d * d + w * w)) * 0.5
}

/// Smooth positive part `(x + sqrt(x^2 + w^2)) / 2`: strictly positive, equals max(x, 0) far
/// from 0 (used for normal loads, so a lifted wheel carries a vanishing but positive load).
#[inline(always)]
pub fn smooth_pos<T: Scalar>(x: T, w: f64) -> T {
    (x + sqrt(x * x + w * w)) * 0.5
}

/// `min(x, c)` by real part (the derivative follows the active branch).
#[inline(always)]
pub fn min_c<T: Scalar>(x: T, c: f64) -> T {
    if x.re() > c {
        T::c(c)
    } else {
        x
    }
}

/// `max(x, c)` by real part (the derivative follows the active branch).
#[inline(always)]
pub fn max_c<T: Scalar>(x: T, c: f64) -> T {
    if x.re() < c {
        T::c(c)
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_zero_sees_derivatives() {
        assert!(0.0f64.is_exact_zero());
        assert!(!Dual64::new(0.0, 1.0).is_exact_zero());
        assert!(DualSVec64::<3>::from_re(0.0).is_exact_zero());
        assert!(!DualSVec64::<3>::from_re(0.0).derivative(1).is_exact_zero());
    }

    #[test]
    fn smooth_helpers_bound_the_sharp_ones() {
        for &(a, b) in &[(0.0, 3.0), (22.0, 3.0), (-5.0, 3.0), (3.0, 3.0)] {
            let m = smooth_max(a, b, 1.0);
            assert!(m >= f64::max(a, b));
            assert!(m - f64::max(a, b) <= 0.5 + 1e-12);
        }
        assert!(smooth_pos(-1000.0, 10.0) > 0.0);
        assert!((smooth_pos(1000.0, 10.0) - 1000.0).abs() < 0.03);
        assert!((smooth_abs(-2.0, 1e-3) - 2.0).abs() < 1e-6);
        assert_eq!(smooth_sign(1.0), 1.0);
        assert_eq!(smooth_sign(-3.0), -1.0);
        assert_eq!(smooth_sign(0.0), 0.0);
        let d = smooth_sign(Dual64::new(0.999_999, 1.0));
        assert!((d.re - 1.0).abs() < 1e-10 && d.eps.abs() < 1e-9);
        assert!((smooth_sign(Dual64::new(0.0, 1.0)).eps - 1.875).abs() < 1e-15);
        assert_eq!(smooth_sign(-0.3), -smooth_sign(0.3));
    }
}
