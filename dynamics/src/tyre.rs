//! Tyre: Pacejka Magic Formula (MF 2006 form, Pacejka, *Tire and Vehicle Dynamics*, 2nd ed.,
//! 2006, section 4.3.2) giving Fx, Fy and the aligning moment Mz from the normal load, the
//! slip angle and the slip ratio, with load dependence and combined slip.
//!
//! Default coefficients: the book's Table A3.1 (205/60R15, Fz0 = 4000 N, R0 = 0.313 m, ISO sign
//! convention). The pure-slip values PCX1, PDX1, PDX2, PEX1, PKX1, PCY1, PDY1, PDY2, PEY1, PKY1,
//! PKY2 are those of ../shared/REFERENCE-DATA.md (a third-party transcription); the others
//! (PEX2, PEX3, PKX2, PKX3, PEY2, RBX1, RBX2, RCX1, RBY1, RBY2, RCY1, QBZ1-3, QCZ1, QDZ1-2,
//! QEZ1-2, SSZ2) are from a second, independent transcription of the same table that agrees
//! with the first on every shared value; neither was checked against the book (unverified).
//! Check: at Fz0 the set gives Kx = 86.0 kN per unit slip and Ky = 46.0 kN/rad, as the
//! reference data says.
//!
//! What is left out, and why:
//! - camber (the 7-DOF model is planar), turn slip, speed dependence of friction;
//! - the horizontal/vertical shifts (PHX, PHY, PVY, RHX, RHY, RVY, QHZ), the sign-dependent
//!   curvature PEY3, QEZ4, the residual torque Mzr and SSZ1: they are conicity / ply-steer
//!   terms that are not mirror symmetric, and the mirrored-steering test requires a
//!   left/right symmetric vehicle (on a real car they nearly cancel between mirrored tyres);
//! - PKY4 is fixed at 2 (its Table A3.1 value), so Ky = PKY1 Fz0 sin(2 atan(Fz/(PKY2 Fz0)))
//!   is evaluated without trigonometry; the combined-slip curvatures REX1, REY1 are 0.
//!
//! The full PAC2002 form: [`mf_full`] evaluates the same formula with every term above that
//! Vehicle7 leaves out (shifts, sign-dependent curvatures, camber, combined-slip curvatures
//! and shifts, kappa-induced side force, residual torque; turn slip still left out) from a
//! published coefficient set ([`MfCoefficients`], used by the reference vehicle of
//! [`crate::reference`]). It is one function with [`mf_core`]: the extra terms are compiled in
//! by a const parameter, and without them the operations are exactly those of Vehicle7's
//! formula. Sources of the extra equations: MSC Adams/Tire PAC2002 (Adams 2011, as cited in
//! CommonRoad's vehicle-model documentation) = Pacejka (2006) (4.E9)-(4.E78) with camber.
//! The formula is generic over [`MfNum`], so it also runs on four tyres at once in SIMD lanes.
//!
//! Sign convention (ISO 8855, as Table A3.1): slip angle alpha with tan(alpha) = v_y / |v_x|
//! of the contact point in wheel axes; a positive alpha gives a negative Fy (so PDY1, PKY1 are
//! negative). Slip ratio kappa = (omega R - v_x) / |v_x|, negative when braking. The MF 2006
//! form uses alpha* = tan(alpha) as its slip input, and so does this module.

use crate::params::Params;
use crate::scalar::{atan, cos, exp, max_c, min_c, sin, sqrt, Scalar};
use std::ops::{Add, Mul, Neg, Sub};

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

/// Number of coefficients in [`TyreConsts`].
const NC: usize = 34;

/// The Magic Formula coefficients with the scaling factors and road friction folded in,
/// computed once per step from the parameters (see [`TyreConsts::new`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)] // lane types of the same size and alignment share one layout (reference::model)
pub struct TyreConsts<T> {
    c: [T; NC],
}

// indices into TyreConsts::c
const FZ0: usize = 0;
const INV_FZ0: usize = 1;
const CX: usize = 2;
const MUX_A: usize = 3;
const MUX_B: usize = 4;
const EX1: usize = 5;
const EX2: usize = 6;
const EX3: usize = 7;
const KX1: usize = 8;
const KX2: usize = 9;
const KX3: usize = 10;
const CY: usize = 11;
const MUY_A: usize = 12;
const MUY_B: usize = 13;
const EY1: usize = 14;
const EY2: usize = 15;
const KY_A: usize = 16;
const INV_KY_FZ: usize = 17;
const RBX1: usize = 18;
const RBX2: usize = 19;
const RCX1: usize = 20;
const RBY1: usize = 21;
const RBY2: usize = 22;
const RCY1: usize = 23;
const BT1: usize = 24;
const BT2: usize = 25;
const BT3: usize = 26;
const CT: usize = 27;
const DT1: usize = 28;
const DT2: usize = 29;
const ET1: usize = 30;
const ET2: usize = 31;
const SZ: usize = 32;
const ONE: usize = 33;

impl<T: Scalar> TyreConsts<T> {
    /// Fold the parameters (coefficients, scaling factors lambda, road friction `mu`) into the
    /// constants the formula uses.
    pub fn new(p: &Params<T>) -> Self {
        let zero = T::c(0.0);
        let mut c = [zero; NC];
        let fz0 = p.tyre_fz0();
        let mu_x = p.lambda_mux() * p.mu();
        let mu_y = p.lambda_muy() * p.mu();
        c[FZ0] = fz0;
        c[INV_FZ0] = fz0.recip();
        c[CX] = p.pcx1();
        c[MUX_A] = p.pdx1() * mu_x;
        c[MUX_B] = p.pdx2() * mu_x;
        c[EX1] = p.pex1();
        c[EX2] = p.pex2();
        c[EX3] = p.pex3();
        c[KX1] = p.pkx1() * p.lambda_kx();
        c[KX2] = p.pkx2() * p.lambda_kx();
        c[KX3] = p.pkx3();
        c[CY] = p.pcy1();
        c[MUY_A] = p.pdy1() * mu_y;
        c[MUY_B] = p.pdy2() * mu_y;
        c[EY1] = p.pey1();
        c[EY2] = p.pey2();
        c[KY_A] = p.pky1() * 2.0 * p.lambda_ky() * p.pky2().recip();
        c[INV_KY_FZ] = (p.pky2() * fz0).recip();
        c[RBX1] = p.rbx1();
        c[RBX2] = p.rbx2();
        c[RCX1] = p.rcx1();
        c[RBY1] = p.rby1();
        c[RBY2] = p.rby2();
        c[RCY1] = p.rcy1();
        let bt_scale = p.lambda_ky() * mu_y.recip();
        c[BT1] = p.qbz1() * bt_scale;
        c[BT2] = p.qbz2() * bt_scale;
        c[BT3] = p.qbz3() * bt_scale;
        c[CT] = p.qcz1();
        let r0_fz0 = p.tyre_r0() * c[INV_FZ0];
        c[DT1] = p.qdz1() * r0_fz0;
        c[DT2] = p.qdz2() * r0_fz0;
        c[ET1] = p.qez1();
        c[ET2] = p.qez2();
        c[SZ] = p.ssz2() * r0_fz0;
        c[ONE] = T::c(1.0);
        TyreConsts { c }
    }

    /// True when no constant carries a derivative part.
    pub fn is_constant(&self) -> bool {
        self.c.iter().all(|v| v.is_constant())
    }

    /// The real parts.
    pub fn re(&self) -> TyreConsts<f64> {
        TyreConsts {
            c: self.c.map(|v| v.re()),
        }
    }
}

impl TyreConsts<f64> {
    /// The same constants as another scalar type (no derivative parts).
    pub fn cast<U: Scalar>(&self) -> TyreConsts<U> {
        TyreConsts {
            c: self.c.map(U::c),
        }
    }
}

/// The tyre model of one step: the constants, and their real parts when they carry no
/// derivatives (then dual-number types take the tyre's local derivatives from one lane
/// evaluation of the four tyres and apply the chain rule, see [`Scalar::tyre_forces4`]).
#[derive(Clone, Copy, Debug)]
pub struct TyreModel<T> {
    /// Constants of the formula.
    pub consts: TyreConsts<T>,
    /// Real parts, present when `consts` has no derivative parts and `T` is a dual type.
    pub const_re: Option<TyreConsts<f64>>,
}

impl<T: Scalar> TyreModel<T> {
    /// Prepare the tyre model for parameters `p`.
    pub fn new(p: &Params<T>) -> Self {
        let consts = TyreConsts::new(p);
        let const_re = if T::IS_DUAL && consts.is_constant() {
            Some(consts.re())
        } else {
            None
        };
        TyreModel { consts, const_re }
    }
}

/// Magic Formula forces for load `fz` \[N\] (> 0), `tan_alpha` (tangent of the slip angle) and
/// slip ratio `kappa`, on a road whose friction scale is `p.mu()`.
pub fn magic_formula<T: Scalar>(p: &Params<T>, fz: T, tan_alpha: T, kappa: T) -> TyreForces<T> {
    T::tyre_forces(&TyreModel::new(p), fz, tan_alpha, kappa)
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
    let c = &k.c;
    let one = c[ONE];
    let dfz = fz * c[INV_FZ0] - one;
    let a = tan_alpha;
    // the extra coefficients and camber terms (FULL only)
    let xf = if FULL { full } else { None };

    // ---- pure longitudinal slip (Pacejka 2006, (4.E9)-(4.E18))
    let kappa_x = match xf {
        Some((x, _)) => kappa + (x.phx1 + x.phx2 * dfz),
        None => kappa,
    };
    let cx = c[CX];
    let mux = match xf {
        Some((x, g)) => (c[MUX_A] + c[MUX_B] * dfz) * (one - x.pdx3 * g * g),
        None => c[MUX_A] + c[MUX_B] * dfz,
    }
    .mf_max_c(MU_FLOOR);
    let dx = mux * fz;
    let ex = match xf {
        Some((x, _)) => {
            (c[EX1] + (c[EX2] + c[EX3] * dfz) * dfz) * (one - x.pex4 * kappa_x.mf_sign())
        }
        None => c[EX1] + (c[EX2] + c[EX3] * dfz) * dfz,
    }
    .mf_min_c(1.0);
    // Kx / Fz; Bx = Kx / (Cx Dx), so the load cancels and Bx stays finite for a vanishing load.
    let kx_per_fz = (c[KX1] + c[KX2] * dfz) * (c[KX3] * dfz).mf_exp();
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
    let cy = c[CY];
    let muy = match xf {
        Some((x, g)) => (c[MUY_A] + c[MUY_B] * dfz) * (one - x.pdy3 * g * g),
        None => c[MUY_A] + c[MUY_B] * dfz,
    }
    .mf_min_c(-MU_FLOOR);
    let dy = muy * fz;
    let ey = match xf {
        Some((x, g)) => (c[EY1] + c[EY2] * dfz) * (one - (x.pey3 + x.pey4 * g) * alpha_y.mf_sign()),
        None => c[EY1] + c[EY2] * dfz,
    }
    .mf_min_c(1.0);
    let xk = fz * c[INV_KY_FZ];
    let ky_per_fz = c[KY_A] * (xk * xk + one).mf_recip();
    let ky_per_fz = match xf {
        Some((x, g)) => ky_per_fz * (one - x.pky3 * g.mf_abs()),
        None => ky_per_fz,
    };
    let by = ky_per_fz * (cy * muy).mf_recip();
    let bya = by * alpha_y;

    // ---- combined slip, cosine weighting ((4.E50)-(4.E67)); cos(atan(x)) = 1 / sqrt(1 + x^2)
    let rbk = c[RBX2] * kappa;
    let bxa = c[RBX1] * (rbk * rbk + one).mf_sqrt().mf_recip();
    let rba = match xf {
        Some((x, _)) => c[RBY2] * (a - x.rby3),
        None => c[RBY2] * a,
    };
    let byk = c[RBY1] * (rba * rba + one).mf_sqrt().mf_recip();

    // ---- aligning moment: pneumatic trail of the combined-slip equivalent angle
    //      ((4.E31)-(4.E49), (4.E71)-(4.E78)): Mz = -t Fy' + Mzr + s Fx.
    let bt = c[BT1] + (c[BT2] + c[BT3] * dfz) * dfz;
    let dt = fz * (c[DT1] + c[DT2] * dfz);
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
                T::mf_atan_n([bxk, bya, ux, uy, x.rvy6 * kappa, bt * c[CT] * alpha_t]);
            let et = ((c[ET1] + (c[ET2] + x.et3 * dfz) * dfz)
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
                    c[RCX1] * an_gx,
                    c[RCY1] * an_gy,
                    x.rvy5 * at_vk,
                    c[CT] * an_t,
                ],
                [false, false, true, true, false, true],
            );
            let fx0 = dx * sx + fz * (x.svx1 + x.svx2 * dfz);
            let svy_per_fz = (x.svy1 + x.svy2 * dfz) + (x.svy3 + x.svy4 * dfz) * g;
            let fy0 = dy * sy + fz * svy_per_fz;
            let gxa = wx * weight_small(c[RCX1], bxa, exa, x.rhx1).mf_recip();
            let gyk = wy * weight_small(c[RCY1], byk, eyk, shyk).mf_recip();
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
            let s = x.s1 + c[SZ] * fy + (x.s3 + x.s4 * dfz) * g;
            let mz = s * fx + mzr - t * (fy - svyk);
            TyreForces { fx, fy, mz }
        }
        None => {
            let et = (c[ET1] + c[ET2] * dfz).mf_min_c(1.0);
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
                    c[RCX1] * at_gx,
                    c[RCY1] * at_gy,
                    c[CT] * an_t,
                ],
                [false, false, true, true, true],
            );
            let fx = dx * sx * gxa;
            let fy = dy * sy * gyk;
            let t = dt * ct * cos_a;
            let s = c[SZ] * fy;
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
    /// or std function would not inherit the caller's target features (AVX2 lanes of jets).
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

/// A full Magic Formula coefficient set with PAC2002 names and published signs (PDY1 > 0,
/// PKY1 < 0), scaling factors 1, plus the road friction scale. Camber coefficients multiply
/// gamma in rad.
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)] // the fields are the published coefficient names
pub struct MfCoefficients {
    /// Nominal load Fz0 \[N\] (FNOMIN).
    pub fz0: f64,
    /// Unloaded radius R0 \[m\].
    pub r0: f64,
    /// Road friction scale (multiplies both peak frictions).
    pub mu: f64,
    pub pcx1: f64,
    pub pdx1: f64,
    pub pdx2: f64,
    pub pdx3: f64,
    pub pex1: f64,
    pub pex2: f64,
    pub pex3: f64,
    pub pex4: f64,
    pub pkx1: f64,
    pub pkx2: f64,
    pub pkx3: f64,
    pub phx1: f64,
    pub phx2: f64,
    pub pvx1: f64,
    pub pvx2: f64,
    pub rbx1: f64,
    pub rbx2: f64,
    pub rcx1: f64,
    pub rex1: f64,
    pub rex2: f64,
    pub rhx1: f64,
    pub pcy1: f64,
    pub pdy1: f64,
    pub pdy2: f64,
    pub pdy3: f64,
    pub pey1: f64,
    pub pey2: f64,
    pub pey3: f64,
    pub pey4: f64,
    pub pky1: f64,
    pub pky2: f64,
    pub pky3: f64,
    pub phy1: f64,
    pub phy2: f64,
    pub phy3: f64,
    pub pvy1: f64,
    pub pvy2: f64,
    pub pvy3: f64,
    pub pvy4: f64,
    pub rby1: f64,
    pub rby2: f64,
    pub rby3: f64,
    pub rcy1: f64,
    pub rey1: f64,
    pub rey2: f64,
    pub rhy1: f64,
    pub rhy2: f64,
    pub rvy1: f64,
    pub rvy2: f64,
    pub rvy3: f64,
    pub rvy4: f64,
    pub rvy5: f64,
    pub rvy6: f64,
    pub qbz1: f64,
    pub qbz2: f64,
    pub qbz3: f64,
    pub qbz4: f64,
    pub qbz5: f64,
    pub qbz9: f64,
    pub qbz10: f64,
    pub qcz1: f64,
    pub qdz1: f64,
    pub qdz2: f64,
    pub qdz3: f64,
    pub qdz4: f64,
    pub qdz6: f64,
    pub qdz7: f64,
    pub qdz8: f64,
    pub qdz9: f64,
    pub qez1: f64,
    pub qez2: f64,
    pub qez3: f64,
    pub qez4: f64,
    pub qez5: f64,
    pub qhz1: f64,
    pub qhz2: f64,
    pub qhz3: f64,
    pub qhz4: f64,
    pub ssz1: f64,
    pub ssz2: f64,
    pub ssz3: f64,
    pub ssz4: f64,
}

/// The coefficients of the full set that Vehicle7's [`TyreConsts`] has no place for, with the
/// road friction and the R0 factors folded in (see [`TyreConsts::from_coefficients`]).
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(missing_docs)] // folded coefficients named after their source
#[repr(C)] // lane types of the same size and alignment share one layout (reference::model)
pub struct MfExtras<T> {
    pub pdx3: T,
    pub pex4: T,
    pub phx1: T,
    pub phx2: T,
    pub svx1: T,
    pub svx2: T,
    pub rex1: T,
    pub rex2: T,
    pub rhx1: T,
    pub pdy3: T,
    pub pey3: T,
    pub pey4: T,
    pub pky3: T,
    pub phy1: T,
    pub phy2: T,
    pub phy3: T,
    pub svy1: T,
    pub svy2: T,
    pub svy3: T,
    pub svy4: T,
    pub rby3: T,
    pub rey1: T,
    pub rey2: T,
    pub rhy1: T,
    pub rhy2: T,
    pub rvy1: T,
    pub rvy2: T,
    pub rvy3: T,
    pub rvy4: T,
    pub rvy5: T,
    pub rvy6: T,
    pub qbz4: T,
    pub qbz5: T,
    pub br9: T,
    pub qbz10: T,
    pub qdz3: T,
    pub qdz4: T,
    pub dr6: T,
    pub dr7: T,
    pub dr8: T,
    pub dr9: T,
    pub et3: T,
    pub qez4: T,
    pub qez5: T,
    pub qhz1: T,
    pub qhz2: T,
    pub qhz3: T,
    pub qhz4: T,
    pub s1: T,
    pub s3: T,
    pub s4: T,
}

impl MfExtras<f64> {
    /// The same values as another number type (e.g. every lane of a SIMD type).
    #[inline(always)]
    pub fn map<U>(&self, f: impl Fn(f64) -> U) -> MfExtras<U> {
        macro_rules! m {
            ($($f:ident),*) => { MfExtras { $($f: f(self.$f)),* } };
        }
        m!(
            pdx3, pex4, phx1, phx2, svx1, svx2, rex1, rex2, rhx1, pdy3, pey3, pey4, pky3, phy1,
            phy2, phy3, svy1, svy2, svy3, svy4, rby3, rey1, rey2, rhy1, rhy2, rvy1, rvy2, rvy3,
            rvy4, rvy5, rvy6, qbz4, qbz5, br9, qbz10, qdz3, qdz4, dr6, dr7, dr8, dr9, et3, qez4,
            qez5, qhz1, qhz2, qhz3, qhz4, s1, s3, s4
        )
    }
}

impl TyreConsts<f64> {
    /// Fold a full coefficient set: friction scaled by `mu` (peak frictions, vertical shifts,
    /// residual torque), trail slopes divided by it (as in [`TyreConsts::new`]), mu_y stored
    /// negative as this module carries it (the published PDY1, PDY2 negated: D and B of the
    /// lateral curve change sign together, so the curve is the same), R0 / Fz0 factors of the
    /// aligning moment multiplied in.
    pub fn from_coefficients(c: &MfCoefficients) -> (Self, MfExtras<f64>) {
        let mu = c.mu;
        let r0_fz0 = c.r0 / c.fz0;
        let mut k = [0.0; NC];
        k[FZ0] = c.fz0;
        k[INV_FZ0] = 1.0 / c.fz0;
        k[CX] = c.pcx1;
        k[MUX_A] = c.pdx1 * mu;
        k[MUX_B] = c.pdx2 * mu;
        k[EX1] = c.pex1;
        k[EX2] = c.pex2;
        k[EX3] = c.pex3;
        k[KX1] = c.pkx1;
        k[KX2] = c.pkx2;
        k[KX3] = c.pkx3;
        k[CY] = c.pcy1;
        k[MUY_A] = -c.pdy1 * mu;
        k[MUY_B] = -c.pdy2 * mu;
        k[EY1] = c.pey1;
        k[EY2] = c.pey2;
        k[KY_A] = c.pky1 * 2.0 / c.pky2;
        k[INV_KY_FZ] = 1.0 / (c.pky2 * c.fz0);
        k[RBX1] = c.rbx1;
        k[RBX2] = c.rbx2;
        k[RCX1] = c.rcx1;
        k[RBY1] = c.rby1;
        k[RBY2] = c.rby2;
        k[RCY1] = c.rcy1;
        k[BT1] = c.qbz1 / mu;
        k[BT2] = c.qbz2 / mu;
        k[BT3] = c.qbz3 / mu;
        k[CT] = c.qcz1;
        k[DT1] = c.qdz1 * r0_fz0;
        k[DT2] = c.qdz2 * r0_fz0;
        k[ET1] = c.qez1;
        k[ET2] = c.qez2;
        k[SZ] = c.ssz2 * r0_fz0;
        k[ONE] = 1.0;
        let x = MfExtras {
            pdx3: c.pdx3,
            pex4: c.pex4,
            phx1: c.phx1,
            phx2: c.phx2,
            svx1: c.pvx1 * mu,
            svx2: c.pvx2 * mu,
            rex1: c.rex1,
            rex2: c.rex2,
            rhx1: c.rhx1,
            pdy3: c.pdy3,
            pey3: c.pey3,
            pey4: c.pey4,
            pky3: c.pky3,
            phy1: c.phy1,
            phy2: c.phy2,
            phy3: c.phy3,
            svy1: c.pvy1 * mu,
            svy2: c.pvy2 * mu,
            svy3: c.pvy3 * mu,
            svy4: c.pvy4 * mu,
            rby3: c.rby3,
            rey1: c.rey1,
            rey2: c.rey2,
            rhy1: c.rhy1,
            rhy2: c.rhy2,
            rvy1: c.rvy1,
            rvy2: c.rvy2,
            rvy3: c.rvy3,
            rvy4: c.rvy4,
            rvy5: c.rvy5,
            rvy6: c.rvy6,
            qbz4: c.qbz4,
            qbz5: c.qbz5,
            br9: c.qbz9 / mu,
            qbz10: c.qbz10,
            qdz3: c.qdz3,
            qdz4: c.qdz4,
            dr6: c.qdz6 * c.r0 * mu,
            dr7: c.qdz7 * c.r0 * mu,
            dr8: c.qdz8 * c.r0 * mu,
            dr9: c.qdz9 * c.r0 * mu,
            et3: c.qez3,
            qez4: c.qez4,
            qez5: c.qez5,
            qhz1: c.qhz1,
            qhz2: c.qhz2,
            qhz3: c.qhz3,
            qhz4: c.qhz4,
            s1: c.ssz1 * c.r0,
            s3: c.ssz3 * c.r0,
            s4: c.ssz4 * c.r0,
        };
        (TyreConsts { c: k }, x)
    }

    /// The same constants as another number type (e.g. every lane of a SIMD type).
    #[inline(always)]
    pub fn map<U: Copy>(&self, f: impl Fn(f64) -> U) -> TyreConsts<U> {
        TyreConsts { c: self.c.map(f) }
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
