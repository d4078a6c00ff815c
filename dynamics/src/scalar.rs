//! The scalar abstraction: every model equation is written once, generic over [`Scalar`], and
//! runs with `f64` (simulation) and with num-dual dual numbers (exact derivatives).
//!
//! Branches in the model only ever look at the real part ([`num_dual::DualStruct::re`]); the smooth
//! helpers below replace `abs`, `max` and `sign` where a derivative is needed.

use num_dual::{Derivative, Dual64, DualNum, DualSVec64};

/// A real number type the model can run with: `f64`, [`Dual64`], or [`DualSVec64<N>`].
///
/// A thin layer over [`num_dual::DualNum`] (always `Copy`, primitive `f64`) plus two
/// questions the model asks for exact shortcuts: whether a value and its derivative parts are
/// all zero, and whether it carries derivatives at all.
pub trait Scalar: DualNum<Primitive = f64> + Copy + Send + Sync {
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
}

impl Scalar for f64 {
    #[inline(always)]
    fn is_exact_zero(&self) -> bool {
        *self == 0.0
    }
    #[inline(always)]
    fn is_constant(&self) -> bool {
        true
    }
}

impl Scalar for Dual64 {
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
    DualNum::atan(&x)
}

/// Sine.
#[inline(always)]
pub fn sin<T: Scalar>(x: T) -> T {
    DualNum::sin(&x)
}

/// Cosine.
#[inline(always)]
pub fn cos<T: Scalar>(x: T) -> T {
    DualNum::cos(&x)
}

/// Sine and cosine.
#[inline(always)]
pub fn sin_cos<T: Scalar>(x: T) -> (T, T) {
    DualNum::sin_cos(&x)
}

/// Exponential.
#[inline(always)]
pub fn exp<T: Scalar>(x: T) -> T {
    DualNum::exp(&x)
}

/// Square root.
#[inline(always)]
pub fn sqrt<T: Scalar>(x: T) -> T {
    DualNum::sqrt(&x)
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
