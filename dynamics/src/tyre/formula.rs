//! The one Magic Formula of the crate ([`mf_core`]: Vehicle7's form; [`mf_full`]: the full
//! PAC2002 set), generic over [`MfNum`], the number trait it is written against: every
//! [`Scalar`] (`f64`, dual numbers) and the four-lane types of [`crate::lanes`] and
//! [`super::four`].

use std::ops::{Add, Mul, Neg, Sub};

use super::consts::{MfExtras, TyreConsts};
use crate::params::Params;
use crate::scalar::{atan, cos, exp, max_c, min_c, sin, sqrt, Scalar};

/// Forces and moment of one tyre in wheel axes (x along the wheel heading, y left, z up).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TyreForces<T> {
    /// Longitudinal force \[N\] (positive: driving).
    pub fx: T,
    /// Lateral force \[N\].
    pub fy: T,
    /// Aligning moment about the vertical axis [N.m].
    pub mz: T,
}

/// A small positive floor for the friction coefficients, so B = K / (C D) stays finite for any
/// parameter values within bounds and any load.
const MU_FLOOR: f64 = 0.02;

/// Magic Formula forces for load `fz` \[N\] (> 0), `tan_alpha` (tangent of the slip angle) and
/// slip ratio `kappa`, on a road whose friction scale is `p.mu()`.
pub fn magic_formula<T: Scalar>(p: &Params<T>, fz: T, tan_alpha: T, kappa: T) -> TyreForces<T> {
    mf_core(&TyreConsts::new(p), fz, tan_alpha, kappa)
}

/// The formula itself, for any scalar (see the module documentation for the equations used).
#[inline(always)]
pub fn mf_core<T: MfNum>(k: &TyreConsts<T>, fz: T, tan_alpha: T, kappa: T) -> TyreForces<T> {
    mf_eval::<T, false>(k, None, fz, tan_alpha, kappa)
}

/// The full PAC2002 formula for load `fz` \[N\], `tan_alpha`, slip ratio `kappa` and camber
/// `gamma` \[rad\] (ISO inclination, top of the wheel leaning right), with the extra
/// coefficients `x` (see [`TyreConsts::from_coefficients`]).
#[inline(always)]
pub fn mf_full<T: MfNum>(
    k: &TyreConsts<T>,
    x: &MfExtras<T>,
    fz: T,
    tan_alpha: T,
    kappa: T,
    gamma: T,
) -> TyreForces<T> {
    mf_eval::<T, true>(k, Some((x, gamma)), fz, tan_alpha, kappa)
}

/// `B x - E (B x - atan(B x))` from `bx` = B x and its arctangent: the curved argument of
/// every Magic Formula shape (the outer arctangent takes it).
#[inline(always)]
fn curved<T: MfNum>(bx: T, e: T, atan_bx: T) -> T {
    bx - e * (bx - atan_bx)
}

/// `cos(C atan(B x - E (B x - atan(B x))))`: the combined-slip weighting shape.
#[inline(always)]
fn weight<T: MfNum>(c: T, b: T, e: T, x: T) -> T {
    let bx = b * x;
    (c * curved(bx, e, bx.mf_atan()).mf_atan()).mf_cos()
}

/// [`weight`] at a small argument (the denominators, at the combined-slip shifts): by the
/// division-free small-range kernels where every lane is in their ranges (the same bits),
/// else by [`weight`].
#[inline(always)]
fn weight_small<T: MfNum>(c: T, b: T, e: T, x: T) -> T {
    let bx = b * x;
    let y = curved(bx, e, bx.mf_atan_small());
    let z = c * y.mf_atan_small();
    if bx.mf_within(T::ATAN_SMALL) && y.mf_within(T::ATAN_SMALL) && z.mf_within(T::COS_SMALL) {
        z.mf_cos_small()
    } else {
        weight(c, b, e, x)
    }
}

/// The one Magic Formula: Vehicle7's form, plus (`FULL`) the terms of the full PAC2002 set
/// given by `full` = (extra coefficients, camber). Every `if FULL` below changes nothing when
/// `FULL` is false, so [`mf_core`] performs exactly the operations it always did. The
/// coefficients come first, then the arctangents level by level (the independent ones of a
/// level in one [`MfNum::mf_atan_n`], so the lane types overlap their latencies), then the
/// sines and cosines in one [`MfNum::mf_sin_cos_n`]: the same operations per value as one
/// chain after another, so the same values.
#[inline(always)]
fn mf_eval<T: MfNum, const FULL: bool>(
    k: &TyreConsts<T>,
    full: Option<(&MfExtras<T>, T)>,
    fz: T,
    tan_alpha: T,
    kappa: T,
) -> TyreForces<T> {
    let one = k.one;
    let dfz = fz * k.inv_fz0 - one;
    let a = tan_alpha;
    // the extra coefficients and camber terms (FULL only)
    let xf = if FULL { full } else { None };

    // ---- pure longitudinal slip (Pacejka 2006, (4.E9)-(4.E18))
    let kappa_x = match xf {
        Some((x, _)) => kappa + (x.phx1 + x.phx2 * dfz),
        None => kappa,
    };
    let cx = k.cx;
    let mux = match xf {
        Some((x, g)) => (k.mux_a + k.mux_b * dfz) * (one - x.pdx3 * g * g),
        None => k.mux_a + k.mux_b * dfz,
    }
    .mf_max_c(MU_FLOOR);
    let dx = mux * fz;
    let ex = match xf {
        Some((x, _)) => (k.ex1 + (k.ex2 + k.ex3 * dfz) * dfz) * (one - x.pex4 * kappa_x.mf_sign()),
        None => k.ex1 + (k.ex2 + k.ex3 * dfz) * dfz,
    }
    .mf_min_c(1.0);
    // Kx / Fz; Bx = Kx / (Cx Dx), so the load cancels and Bx stays finite for a vanishing load.
    let kx_per_fz = (k.kx1 + k.kx2 * dfz) * (k.kx3 * dfz).mf_exp();
    let bx = kx_per_fz * (cx * mux).mf_recip();
    let bxk = bx * kappa_x;

    // ---- pure side slip ((4.E19)-(4.E30)); Ky = PKY1 Fz0 sin(2 atan(Fz / (PKY2 Fz0)))
    //      = 2 PKY1 Fz / (PKY2 (1 + x^2)), x = Fz / (PKY2 Fz0).
    let shy = match xf {
        Some((x, g)) => x.phy1 + x.phy2 * dfz + x.phy3 * g,
        None => one,
    };
    let alpha_y = match xf {
        Some(_) => a + shy,
        None => a,
    };
    let cy = k.cy;
    let muy = match xf {
        Some((x, g)) => (k.muy_a + k.muy_b * dfz) * (one - x.pdy3 * g * g),
        None => k.muy_a + k.muy_b * dfz,
    }
    .mf_min_c(-MU_FLOOR);
    let dy = muy * fz;
    let ey = match xf {
        Some((x, g)) => (k.ey1 + k.ey2 * dfz) * (one - (x.pey3 + x.pey4 * g) * alpha_y.mf_sign()),
        None => k.ey1 + k.ey2 * dfz,
    }
    .mf_min_c(1.0);
    let xk = fz * k.inv_ky_fz;
    let ky_per_fz = k.ky_a * (xk * xk + one).mf_recip();
    let ky_per_fz = match xf {
        Some((x, g)) => ky_per_fz * (one - x.pky3 * g.mf_abs()),
        None => ky_per_fz,
    };
    let by = ky_per_fz * (cy * muy).mf_recip();
    let bya = by * alpha_y;

    // ---- combined slip, cosine weighting ((4.E50)-(4.E67)); cos(atan(x)) = 1 / sqrt(1 + x^2)
    let rbk = k.rbx2 * kappa;
    let bxa = k.rbx1 * (rbk * rbk + one).mf_sqrt().mf_recip();
    let rba = match xf {
        Some((x, _)) => k.rby2 * (a - x.rby3),
        None => k.rby2 * a,
    };
    let byk = k.rby1 * (rba * rba + one).mf_sqrt().mf_recip();

    // ---- aligning moment: pneumatic trail of the combined-slip equivalent angle
    //      ((4.E31)-(4.E49), (4.E71)-(4.E78)): Mz = -t Fy' + Mzr + s Fx.
    let bt = k.bt1 + (k.bt2 + k.bt3 * dfz) * dfz;
    let dt = fz * (k.dt1 + k.dt2 * dfz);
    let (bt, dt) = match xf {
        Some((x, g)) => (
            bt * (one + x.qbz4 * g + x.qbz5 * g.mf_abs()),
            dt * (one + x.qdz3 * g + x.qdz4 * g * g),
        ),
        None => (bt, dt),
    };
    let alpha_t = match xf {
        Some((x, g)) => a + (x.qhz1 + x.qhz2 * dfz + (x.qhz3 + x.qhz4 * dfz) * g),
        None => a,
    };
    let kk = kx_per_fz * ky_per_fz.mf_recip() * kappa;
    let a2 = a * a;
    let cos_a = (a2 + one).mf_sqrt().mf_recip();

    match xf {
        Some((x, g)) => {
            // combined-slip curvatures and shifts; the weights are cos(C atan(B x - E (B x -
            // atan(B x)))) at the shifted slip over the same at the shift ([`weight`])
            let exa = (x.rex1 + x.rex2 * dfz).mf_min_c(1.0);
            let eyk = (x.rey1 + x.rey2 * dfz).mf_min_c(1.0);
            let shyk = x.rhy1 + x.rhy2 * dfz;
            let ux = bxa * (a + x.rhx1);
            let uy = byk * (kappa + shyk);
            let [at_x, at_y, at_gx, at_gy, at_vk, at_et] =
                T::mf_atan_n([bxk, bya, ux, uy, x.rvy6 * kappa, bt * k.ct * alpha_t]);
            let et = ((k.et1 + (k.et2 + x.et3 * dfz) * dfz)
                * (one + (x.qez4 + x.qez5 * g) * at_et * std::f64::consts::FRAC_2_PI))
                .mf_min_c(1.0);
            // the sign-dependent terms make t odd in its angle: alpha_t,eq carries its sign;
            // the tiny constant keeps the square root differentiable at zero slip
            let a_eq = (alpha_t * alpha_t + kk * kk + 1e-18).mf_sqrt() * alpha_t.mf_sign();
            let bta = bt * a_eq;
            let [an_x, an_y, an_gx, an_gy, at_t] = T::mf_atan_n([
                curved(bxk, ex, at_x),
                curved(bya, ey, at_y),
                curved(ux, exa, at_gx),
                curved(uy, eyk, at_gy),
                bta,
            ]);
            let an_t = curved(bta, et, at_t).mf_atan();
            let [sx, sy, wx, wy, sk, ct] = T::mf_sin_cos_n(
                [
                    cx * an_x,
                    cy * an_y,
                    k.rcx1 * an_gx,
                    k.rcy1 * an_gy,
                    x.rvy5 * at_vk,
                    k.ct * an_t,
                ],
                [false, false, true, true, false, true],
            );
            let fx0 = dx * sx + fz * (x.svx1 + x.svx2 * dfz);
            let svy_per_fz = (x.svy1 + x.svy2 * dfz) + (x.svy3 + x.svy4 * dfz) * g;
            let fy0 = dy * sy + fz * svy_per_fz;
            let gxa = wx * weight_small(k.rcx1, bxa, exa, x.rhx1).mf_recip();
            let gyk = wy * weight_small(k.rcy1, byk, eyk, shyk).mf_recip();
            // kappa-induced side force; DVyk uses the published (positive) mu_y, here -muy
            let r4a = x.rvy4 * a;
            let dvyk = -(muy * fz * (x.rvy1 + x.rvy2 * dfz + x.rvy3 * g))
                * (r4a * r4a + one).mf_sqrt().mf_recip();
            let svyk = dvyk * sk;
            let fx = fx0 * gxa;
            let fy = fy0 * gyk + svyk;
            let t = dt * ct * cos_a;
            // residual torque at alpha_r = alpha + SHy + SVy / Ky
            let ar = a + shy + svy_per_fz * ky_per_fz.mf_recip();
            let ar_eq = (ar * ar + kk * kk + 1e-18).mf_sqrt() * ar.mf_sign();
            let bra = (x.br9 + x.qbz10 * by * cy) * ar_eq;
            let dr = fz * ((x.dr6 + x.dr7 * dfz) + (x.dr8 + x.dr9 * dfz) * g);
            let mzr = dr * (bra * bra + one).mf_sqrt().mf_recip() * cos_a;
            let s = x.s1 + k.sz * fy + (x.s3 + x.s4 * dfz) * g;
            let mz = s * fx + mzr - t * (fy - svyk);
            TyreForces { fx, fy, mz }
        }
        None => {
            let et = (k.et1 + k.et2 * dfz).mf_min_c(1.0);
            // Without the sign-dependent terms t is even in its angle, so the sign of
            // alpha_t,eq is not needed; the tiny constant keeps the square root
            // differentiable at zero slip.
            let a_eq = (a2 + kk * kk + 1e-18).mf_sqrt();
            let bta = bt * a_eq;
            let [at_x, at_y, at_gx, at_gy, at_t] =
                T::mf_atan_n([bxk, bya, bxa * a, byk * kappa, bta]);
            let [an_x, an_y, an_t] = T::mf_atan_n([
                curved(bxk, ex, at_x),
                curved(bya, ey, at_y),
                curved(bta, et, at_t),
            ]);
            let [sx, sy, gxa, gyk, ct] = T::mf_sin_cos_n(
                [
                    cx * an_x,
                    cy * an_y,
                    k.rcx1 * at_gx,
                    k.rcy1 * at_gy,
                    k.ct * an_t,
                ],
                [false, false, true, true, true],
            );
            let fx = dx * sx * gxa;
            let fy = dy * sy * gyk;
            let t = dt * ct * cos_a;
            let s = k.sz * fy;
            TyreForces {
                fx,
                fy,
                mz: s * fx - t * fy,
            }
        }
    }
}

/// What the Magic Formula needs from a number type: arithmetic, the transcendental functions
/// it calls, and comparisons with constants. Every [`Scalar`] is one (through the functions
/// of [`crate::scalar`]); the reference vehicle adds four-lane SIMD types.
pub trait MfNum:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
{
    /// Arctangent.
    fn mf_atan(self) -> Self;
    /// Sine.
    fn mf_sin(self) -> Self;
    /// Cosine.
    fn mf_cos(self) -> Self;
    /// Exponential.
    fn mf_exp(self) -> Self;
    /// Square root.
    fn mf_sqrt(self) -> Self;
    /// 1 / x.
    fn mf_recip(self) -> Self;
    /// min(x, c) (by real part for dual numbers).
    fn mf_min_c(self, c: f64) -> Self;
    /// max(x, c).
    fn mf_max_c(self, c: f64) -> Self;
    /// +1 for x >= 0, -1 otherwise (a constant for dual numbers).
    fn mf_sign(self) -> Self;
    /// |x|.
    fn mf_abs(self) -> Self;
    /// The largest |x| that [`MfNum::mf_atan_small`] takes.
    const ATAN_SMALL: f64 = f64::INFINITY;
    /// The largest |x| that [`MfNum::mf_cos_small`] takes.
    const COS_SMALL: f64 = f64::INFINITY;
    /// Arctangent for |x| <= [`MfNum::ATAN_SMALL`], the same value as [`MfNum::mf_atan`]
    /// (the lane types skip the range reduction and its division).
    fn mf_atan_small(self) -> Self {
        self.mf_atan()
    }
    /// Cosine for |x| <= [`MfNum::COS_SMALL`], the same value as [`MfNum::mf_cos`].
    fn mf_cos_small(self) -> Self {
        self.mf_cos()
    }
    /// False when |x| > `bound` (in any lane; by the real part for dual numbers).
    fn mf_within(self, bound: f64) -> bool;
    /// Arctangents of `N` independent values, each the same as [`MfNum::mf_atan`] (the lane
    /// types compute them side by side, stage by stage). A loop, not `array::map`: a closure
    /// or std function might not be inlined into the lane code.
    #[inline(always)]
    fn mf_atan_n<const N: usize>(x: [Self; N]) -> [Self; N] {
        let mut out = x;
        for i in 0..N {
            out[i] = x[i].mf_atan();
        }
        out
    }
    /// Sines of `N` independent values, cosines where `cos` is set (as [`MfNum::mf_sin`] and
    /// [`MfNum::mf_cos`]).
    #[inline(always)]
    fn mf_sin_cos_n<const N: usize>(x: [Self; N], cos: [bool; N]) -> [Self; N] {
        let mut out = x;
        for i in 0..N {
            out[i] = if cos[i] { x[i].mf_cos() } else { x[i].mf_sin() };
        }
        out
    }
}

impl<T: Scalar> MfNum for T {
    #[inline(always)]
    fn mf_atan(self) -> Self {
        atan(self)
    }
    #[inline(always)]
    fn mf_sin(self) -> Self {
        sin(self)
    }
    #[inline(always)]
    fn mf_cos(self) -> Self {
        cos(self)
    }
    #[inline(always)]
    fn mf_exp(self) -> Self {
        exp(self)
    }
    #[inline(always)]
    fn mf_sqrt(self) -> Self {
        sqrt(self)
    }
    #[inline(always)]
    fn mf_recip(self) -> Self {
        self.recip()
    }
    #[inline(always)]
    fn mf_min_c(self, c: f64) -> Self {
        min_c(self, c)
    }
    #[inline(always)]
    fn mf_max_c(self, c: f64) -> Self {
        max_c(self, c)
    }
    #[inline(always)]
    fn mf_sign(self) -> Self {
        T::c(if self.re() < 0.0 { -1.0 } else { 1.0 })
    }
    #[inline(always)]
    fn mf_abs(self) -> Self {
        if self.re() < 0.0 {
            -self
        } else {
            self
        }
    }
    #[inline(always)]
    fn mf_within(self, bound: f64) -> bool {
        // NaN is "within", as for the lane types
        self.re().abs() <= bound || self.re().is_nan()
    }
}

/// Cornering stiffness magnitude |dFy/d alpha| at zero slip [N/rad] for load `fz`.
pub fn cornering_stiffness<T: Scalar>(p: &Params<T>, fz: T) -> T {
    let xk = fz / (p.pky2() * p.tyre_fz0());
    -(p.pky1() * 2.0 * p.lambda_ky() * fz / (p.pky2() * (xk * xk + 1.0)))
}

/// Pneumatic trail at zero slip \[m\] for load `fz` (the lever arm of Fy in Mz = -t Fy).
pub fn pneumatic_trail<T: Scalar>(p: &Params<T>, fz: T) -> T {
    let dfz = (fz - p.tyre_fz0()) / p.tyre_fz0();
    fz * (p.tyre_r0() / p.tyre_fz0()) * (p.qdz1() + p.qdz2() * dfz)
}

/// Longitudinal slip stiffness dFx/d kappa at zero slip [N per unit slip] for load `fz`.
pub fn slip_stiffness<T: Scalar>(p: &Params<T>, fz: T) -> T {
    let dfz = (fz - p.tyre_fz0()) / p.tyre_fz0();
    fz * (p.pkx1() + p.pkx2() * dfz) * (p.pkx3() * dfz).exp() * p.lambda_kx()
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    fn p() -> Params<f64> {
        Params::defaults()
    }

    #[test]
    fn small_weight_gives_the_bits_of_the_weight() {
        use crate::lanes::L4;
        let bits = |v: L4| v.to_array().map(f64::to_bits);
        let (c, e) = (
            L4::new([1.2568, 1.0719, 2.0, 0.5]),
            L4::new([0.65, -0.28, 1.0, -4.0]),
        );
        for k in 0..400 {
            let u = k as f64 / 400.0;
            // shifts of the published size, then up to the bounds of the parameters (the
            // small kernels' ranges left in some lanes: the full weight is used)
            for (b, x) in [
                (
                    L4::new([13.3, 7.1, 50.0 * u, 0.1]),
                    L4::new([0.005, 1e-5, -0.008 * u, 0.0]),
                ),
                (
                    L4::new([13.3 * u, 7.1, 50.0, 30.0]),
                    L4::new([0.1 * u, -0.1 * u, 0.1, -0.05]),
                ),
                (
                    L4::new([0.0, 50.0, 1.0, 13.3]),
                    L4::new([0.3 * u, -u, 0.0, f64::NAN]),
                ),
            ] {
                assert_eq!(bits(weight_small(c, b, e, x)), bits(weight(c, b, e, x)));
            }
        }
        // B x in range in every lane, but in lane 3 the inner argument (E = -4: y = 0.48) or
        // C times its arctangent (C = 6: 2.28, beyond pi/2) is not: each guard alone sends
        // these to the full weight (checked: without either guard this fails)
        let (b, x) = (L4::new([1.0; 4]), L4::new([0.01, -0.2, 0.3, 0.4]));
        let c6 = L4::new([1.2568, 1.0719, 2.0, 6.0]);
        let e0 = L4::new([0.65, -0.28, 1.0, 0.0]);
        for (c, e) in [(c, e), (c6, e0)] {
            assert_eq!(bits(weight_small(c, b, e, x)), bits(weight(c, b, e, x)));
        }
        // the published shifts are in the small ranges, so the fast path is the one taken
        let (b, x) = (L4::new([13.276; 4]), L4::new([0.0050722; 4]));
        let bx = b * x;
        let y = bx - e * (bx - bx.mf_atan_small());
        let z = c * y.mf_atan_small();
        assert!(bx.mf_within(L4::ATAN_SMALL) && y.mf_within(L4::ATAN_SMALL));
        assert!(z.mf_within(L4::COS_SMALL));
    }

    #[test]
    fn stiffnesses_match_the_reference_data() {
        let p = p();
        // REFERENCE-DATA.md: at Fz0, Kx about 86 kN per unit slip, Ky about 46 kN/rad.
        assert!((slip_stiffness(&p, 4000.0) - 86_040.0).abs() < 1.0);
        assert!((cornering_stiffness(&p, 4000.0) - 46_040.0).abs() < 50.0);
        // The MF curves have these slopes at the origin.
        let pd = p.cast::<Dual64>();
        let fz = Dual64::from_re(4000.0);
        let kx = magic_formula(&pd, fz, Dual64::from_re(0.0), Dual64::new(0.0, 1.0)).fx;
        assert!((kx.eps - slip_stiffness(&p, 4000.0)).abs() < 1e-6 * kx.eps.abs());
        let ky = magic_formula(&pd, fz, Dual64::new(0.0, 1.0), Dual64::from_re(0.0)).fy;
        assert!((ky.eps + cornering_stiffness(&p, 4000.0)).abs() < 1e-6 * ky.eps.abs());
    }

    #[test]
    fn peaks_follow_friction_and_road_mu() {
        let mut p = p();
        let fz = 4000.0;
        let peak = |p: &Params<f64>| {
            (0..400)
                .map(|i| magic_formula(p, fz, 0.0, -(i as f64) * 0.0025).fx.abs())
                .fold(0.0, f64::max)
        };
        let d = 1.210 * fz;
        assert!((peak(&p) - d).abs() < 1e-3 * d, "{} vs {d}", peak(&p));
        p[crate::params::P::mu] = 0.3;
        assert!((peak(&p) - 0.3 * d).abs() < 1e-3 * d);
    }

    #[test]
    fn signs_and_symmetry() {
        let p = p();
        for &(a, k) in &[(0.05, 0.0), (0.2, -0.1), (0.01, 0.3), (0.5, -1.0)] {
            let f = magic_formula(&p, 3500.0, a, k);
            let g = magic_formula(&p, 3500.0, -a, k);
            assert!(f.fy < 0.0, "positive alpha gives negative Fy (ISO)");
            if a < 0.1 && k == 0.0 {
                // (at large slip the pneumatic trail, and so Mz, changes sign, as measured)
                assert!(
                    f.mz > 0.0,
                    "aligning moment turns the wheel towards its velocity"
                );
            }
            assert_eq!(f.fy, -g.fy);
            assert_eq!(f.fx, g.fx);
            assert_eq!(f.mz, -g.mz);
        }
        assert!(magic_formula(&p, 3500.0, 0.0, -0.05).fx < 0.0);
        assert!(magic_formula(&p, 3500.0, 0.0, 0.05).fx > 0.0);
    }

    #[test]
    fn combined_slip_reduces_both_forces() {
        let p = p();
        let fz = 3000.0;
        let fy_pure = magic_formula(&p, fz, 0.08, 0.0).fy;
        let fx_pure = magic_formula(&p, fz, 0.0, -0.08).fx;
        let c = magic_formula(&p, fz, 0.08, -0.08);
        assert!(c.fy.abs() < fy_pure.abs() && c.fx.abs() < fx_pure.abs());
        // MF cosine weighting is not exactly a friction ellipse, but the resultant stays close
        // to the larger pure-slip peak (mu_x = 1.219, |mu_y| = 1.026 at 3 kN).
        for i in 0..30 {
            for j in 0..30 {
                let f = magic_formula(&p, fz, i as f64 * 0.03, -(j as f64) * 0.05);
                assert!(f.fx.hypot(f.fy) <= 1.05 * 1.219 * fz, "{i} {j}");
            }
        }
    }

    #[test]
    fn small_and_zero_load_stay_finite() {
        let p = p().cast::<Dual64>();
        for fz in [1e-9, 1e-3, 1.0] {
            let f = magic_formula(
                &p,
                Dual64::new(fz, 1.0),
                Dual64::from_re(0.3),
                Dual64::from_re(-0.5),
            );
            for v in [f.fx, f.fy, f.mz] {
                assert!(v.re.is_finite() && v.eps.is_finite());
                assert!(v.re.abs() < 10.0 * fz.max(1e-6));
            }
        }
        let f = magic_formula(
            &p,
            Dual64::from_re(3000.0),
            Dual64::new(0.0, 1.0),
            Dual64::new(0.0, 1.0),
        );
        assert!(f.mz.eps.is_finite() && f.mz.re.abs() < 1e-6);
    }
}
