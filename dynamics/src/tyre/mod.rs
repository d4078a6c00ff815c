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
//! - [`consts`]: the coefficient sets, published ([`MfCoefficients`]) and folded
//!   ([`TyreConsts`], [`MfExtras`]);
//! - [`formula`]: the formula ([`mf_core`], [`mf_full`]) and its number trait [`MfNum`];
//! - [`four`]: Vehicle7's four tyres in one lane evaluation ([`TyreModel::forces4`]).
//!
//! Sign convention (ISO 8855, as Table A3.1): slip angle alpha with tan(alpha) = v_y / |v_x|
//! of the contact point in wheel axes; a positive alpha gives a negative Fy (so PDY1, PKY1 are
//! negative). Slip ratio kappa = (omega R - v_x) / |v_x|, negative when braking. The MF 2006
//! form uses alpha* = tan(alpha) as its slip input, and so does this module.

pub mod consts;
pub mod formula;
pub mod four;

pub use consts::{MfCoefficients, MfExtras, TyreConsts};
pub use formula::{
    cornering_stiffness, magic_formula, mf_core, mf_full, pneumatic_trail, slip_stiffness, MfNum,
    TyreForces,
};
pub use four::TyreModel;
