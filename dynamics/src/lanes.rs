//! Four f64 lanes, one per wheel (FL, FR, RL, RR), and branch-free polynomial kernels of the
//! functions the Magic Formula needs (atan, sin, cos, exp), so that the four tyres of a
//! vehicle are evaluated together in SIMD registers: Vehicle7's ([`crate::tyre::four`]) and
//! the reference vehicle's ([`crate::reference`]).
//!
//! The lane type [`L4`] is `wide::f64x4` (the `wide` crate: safe, maintained, one type for
//! every CPU). `wide` chooses its instructions when it is compiled, from the target features
//! of the build: on a plain x86-64 build (what our FMUs ship, to run on any x86-64 a user
//! has) an `f64x4` is two SSE2 registers and [`L4::mul_add`] a multiplication and an
//! addition; built with AVX2 and FMA enabled (`RUSTFLAGS="-C target-cpu=native"`) it is one
//! AVX register and `mul_add` one fused instruction; on aarch64, NEON pairs with fused
//! multiply-adds. There is no run-time dispatch.
//!
//! Why: the full combined-slip Magic Formula calls about two dozen transcendental functions
//! per tyre; libm's atan and sin cost about 15 ns each on this project's machine, which alone
//! would hold the reference plant to well under a hundred times real time. The kernels below
//! are multiply-add polynomials and bitwise selects on four lanes.
//!
//! # What may differ between builds and CPUs
//!
//! Every operation is IEEE double precision, the same operations in the same order on every
//! machine, with one exception: [`L4::mul_add`] (and `mul_neg_add`) is fused (one rounding)
//! where the build has FMA (x86-64 with `-C target-feature=+fma`, aarch64) and two roundings
//! otherwise. So results may differ in the last bits between a baseline x86-64 build and a
//! build for a newer CPU or another architecture; within one build they are reproducible, and
//! the kernels keep their accuracy either way (the argument reductions are exact without a
//! fused multiply-add, see [`PI_A`] and `exp`). `min_c` / `max_c` follow x86's `minpd` /
//! `maxpd` on x86-64 (a NaN argument is returned as it is); on other architectures a NaN may
//! come out as the constant instead (NaN states are refused at the FMU interfaces anyway).
//!
//! Accuracy (checked in the tests against std, in the test build's configuration): atan and
//! exp within 1e-15 relative, sin and cos within 1e-15 absolute. The polynomial coefficients
//! are least-squares fits on Chebyshev nodes made by `dynamics/tools/fit_fast_math.py`
//! (numpy).
//!
//! Domains: `sin` and `cos` reduce by multiples of pi with a two-part pi whose first part has
//! 26 significant bits (exact products for |x| < 2^26 pi; the model's arguments stay below
//! 10 rad); `atan` and `exp` take any finite argument (`exp` is 0 below -708 and
//! saturates above 709).

use std::f64::consts::FRAC_PI_2;

use bytemuck::cast;
use wide::{f64x4, u64x4};

use crate::tyre::MfNum;

/// Four f64 values, one per wheel in the order FL, FR, RL, RR (`wide::f64x4`). Build one with
/// `L4::new([..])` or `L4::splat(v)`, read it with `to_array()` or `as_array()[i]`;
/// comparisons (`simd_lt`, ...) give lane masks (all bits set where true) for `select`.
pub type L4 = f64x4;

/// The sign bit in every lane.
const SIGN: L4 = L4::splat(-0.0);

/// Lanes where `a < b` (false for NaN), as a mask.
#[inline(always)]
pub fn lt(a: L4, b: L4) -> L4 {
    a.simd_lt(b)
}

/// `a` where the mask `m` is set, else `b`.
#[inline(always)]
pub fn select(m: L4, a: L4, b: L4) -> L4 {
    m.select(a, b)
}

/// `v` where the mask `m` is set, +0.0 elsewhere (a bitwise and).
#[inline(always)]
pub fn masked(m: L4, v: L4) -> L4 {
    m & v
}

/// `v` where the mask `m` is clear, +0.0 elsewhere (one and-not).
#[inline(always)]
pub fn masked_not(m: L4, v: L4) -> L4 {
    !m & v
}

/// `x` with its sign flipped where `s` has its sign bit set.
#[inline(always)]
pub fn xor_sign(x: L4, s: L4) -> L4 {
    x ^ (s & SIGN)
}

/// For `kf = k + 1.5 * 2^52` (an integer k in the low mantissa bits): a value whose sign bit
/// is the parity of k (the sign of (-1)^k), for [`xor_sign`].
#[inline(always)]
fn parity_sign(kf: L4) -> L4 {
    let b: u64x4 = cast(kf);
    cast(b << 63)
}

/// For `kf = k + 1.5 * 2^52`, |k| <= 1022: 2^k.
#[inline(always)]
fn pow2_shifted(kf: L4) -> L4 {
    let b: u64x4 = cast(kf);
    cast((b + u64x4::splat(1023)) << 52)
}

/// Lanes (1, 0, 3, 2): the other wheel of the same axle.
#[inline(always)]
pub fn swap_pairs(v: L4) -> L4 {
    let a = v.to_array();
    L4::new([a[1], a[0], a[3], a[2]])
}

/// The lane sums (a0 + a1) + (a2 + a3) of four vectors, as the lanes of one.
#[inline(always)]
pub fn sum4(a: L4, b: L4, c: L4, d: L4) -> L4 {
    let [t0, t1, t2, t3] = L4::transpose([a, b, c, d]);
    (t0 + t1) + (t2 + t3)
}

// ---------------------------------------------------------------------------------------
// Kernels.

// ATAN_POLY: max relative error 2.86e-16
/// atan(t) = t + t s A(s), s = t^2, on |t| <= tan(pi/8) (1e-8 more in the middle range of
/// [`atan`]); see `dynamics/tools/fit_fast_math.py`.
const ATAN_POLY: [f64; 10] = [
    -0.3333333333333325,
    0.19999999999901527,
    -0.1428571426656215,
    0.11111109663899438,
    -0.09090853372632296,
    0.07691068881007292,
    -0.06649749643271889,
    0.05737117690886101,
    -0.04485782428957129,
    0.02278230214208576,
];

/// sin(x) = x + x s S(s), s = x^2, on |x| <= pi/2.
const SIN_POLY: [f64; 8] = [
    -0.16666666666666666,
    0.00833333333333314,
    -0.00019841269841177296,
    2.755731920265811e-06,
    -2.5052105775590634e-08,
    1.605886809179321e-10,
    -7.640726268774274e-13,
    2.693566813617596e-15,
];

/// exp(r) = 1 + r + r^2 E(r) on |r| <= ln(2)/2.
const EXP_POLY: [f64; 10] = [
    0.5000000000000002,
    0.1666666666666668,
    0.04166666666661977,
    0.008333333333316248,
    0.001388888891922682,
    0.00019841269904169714,
    2.4801518524379685e-05,
    2.755722510667422e-06,
    2.7621267229845403e-07,
    2.511537831412022e-08,
];

/// tan(pi/8) and tan(3 pi/8): the bounds of the three reduction ranges of [`atan`].
const TAN_PI_8: f64 = 0.414_213_562_373_095_03;
const TAN_3PI_8: f64 = 2.414_213_562_373_095;

/// The centre of the middle range of [`atan`]: 1 + 49845733 ulp, whose arctangent is a double
/// to within 1/2048 ulp (pi/4 misses its double by 0.28 ulp), so the range's base is exact
/// (`dynamics/tools/fit_fast_math.py` finds both).
const C_MID: f64 = 1.000_000_011_067_976;
/// atan([`C_MID`]).
const ATAN_C_MID: f64 = 0.785_398_168_931_436_3;

/// The low part of pi/2.
const FRAC_PI_2_LO: f64 = 6.123_233_995_736_766e-17;

/// 1.5 * 2^52: adding it rounds a double to an integer held in the low mantissa bits.
const SHIFT: f64 = 6_755_399_441_055_744.0;

/// pi = PI_A + PI_B (+ 1.3e-24): PI_A has 26 significant bits, so k PI_A is exact for
/// |k| < 2^27 with or without a fused multiply-add, and so is x - k PI_A for k the nearest
/// integer to x / pi (the two are close); PI_B is the double nearest to the rest, whose
/// product with k rounds by less than 1e-21 for the model's arguments (Cody and Waite's
/// reduction).
const PI_A: f64 = 3.141_592_681_407_928_5;
/// The rest of pi.
const PI_B: f64 = -2.781_813_522_833_423_3e-8;

/// The polynomial c\[0\] + c\[1\] s + ... + c\[N-1\] s^(N-1) by Horner's scheme with
/// multiply-adds: N - 1 dependent steps. For the sine Horner stays the fastest in
/// bench_reference (Estrin's scheme or even/odd halves in s^2 were 10-15 % slower); only
/// `atan`, at the head of the Magic Formula's longest chains, gains from the shorter chain of
/// [`estrin10`] (about 2 %).
#[inline(always)]
fn poly<const N: usize>(c: &[f64; N], s: L4) -> L4 {
    let mut r = L4::splat(c[N - 1]);
    for k in (0..N - 1).rev() {
        r = r.mul_add(s, L4::splat(c[k]));
    }
    r
}

/// The polynomial of [`poly`] for 10 coefficients by Estrin's scheme: the pairs c\[2i\] +
/// c\[2i+1\] s side by side, joined with s^2 and then s^4 (the last pair joins the upper
/// half at s^4, so no s^8 is needed): four dependent multiply-adds after s^2 and s^4 instead
/// of nine. (Written out: an array-and-loop version was not unrolled into registers.)
#[inline(always)]
fn estrin10(c: &[f64; 10], s: L4) -> L4 {
    let sp = L4::splat;
    let s2 = s * s;
    let s4 = s2 * s2;
    let p0 = s.mul_add(sp(c[1]), sp(c[0]));
    let p1 = s.mul_add(sp(c[3]), sp(c[2]));
    let p2 = s.mul_add(sp(c[5]), sp(c[4]));
    let p3 = s.mul_add(sp(c[7]), sp(c[6]));
    let p4 = s.mul_add(sp(c[9]), sp(c[8]));
    let q0 = s2.mul_add(p1, p0);
    let q1 = s2.mul_add(p3, p2);
    let r1 = s4.mul_add(p4, q1);
    s4.mul_add(r1, q0)
}

/// min(x, c) lane-wise (x where x <= c; on x86-64 also where x is NaN).
#[inline(always)]
pub fn min_c(x: L4, c: f64) -> L4 {
    // minpd(c, x) = c < x ? c : x
    L4::splat(c).fast_min(x)
}

/// max(x, c) lane-wise (x where x >= c; on x86-64 also where x is NaN).
#[inline(always)]
pub fn max_c(x: L4, c: f64) -> L4 {
    // maxpd(c, x) = c > x ? c : x
    L4::splat(c).fast_max(x)
}

/// +1 for x >= 0 (also -0.0), -1 otherwise, lane-wise.
#[inline(always)]
pub fn sign(x: L4) -> L4 {
    xor_sign(L4::ONE, masked(lt(x, L4::ZERO), SIGN))
}

/// sqrt(x^2 + eps^2), as [`crate::scalar::smooth_abs`].
#[inline(always)]
pub fn smooth_abs(x: L4, eps: f64) -> L4 {
    (x * x + eps * eps).sqrt()
}

/// Smooth maximum, the same operations as [`crate::scalar::smooth_max`].
#[inline(always)]
pub fn smooth_max(a: L4, b: L4, w: f64) -> L4 {
    let d = a - b;
    (a + b + (d * d + w * w).sqrt()) * 0.5
}

/// Smooth sign, the same values as [`crate::scalar::smooth_sign`]: x (15 - 10 x^2 + 3 x^4) / 8
/// on the argument clamped to [-1, 1] (which is exactly +-1 at the ends).
#[inline(always)]
pub fn smooth_sign(x: L4) -> L4 {
    let x = min_c(max_c(x, -1.0), 1.0);
    let x2 = x * x;
    x * ((x2 * 3.0 - 10.0) * x2 + 15.0) * 0.125
}

/// Arctangent of any finite argument: reduction to |t| <= tan(pi/8) (+1e-8) with one
/// division, atan(x) = b + atan(t), (b, t) = (0, |x|), (atan(c), (|x| - c)/(1 + c |x|)) with
/// c = [`C_MID`] (about 1) or (pi/2, -1/|x|) by the range of |x|; then the odd polynomial
/// ([`estrin10`]), and the sign of x. In the middle range |x| - c is exact (Sterbenz) and
/// b = [`ATAN_C_MID`] is atan(c) to 1/2048 ulp.
#[inline(always)]
pub fn atan(x: L4) -> L4 {
    atan_n([x])[0]
}

/// [`atan`] of `N` vectors, stage by stage across them (the same operations per value, so
/// the same bits): the independent chains interleave in the instruction stream, so the core
/// overlaps their latencies (division, polynomial) instead of waiting on one chain at a time.
#[inline(always)]
pub fn atan_n<const N: usize>(x: [L4; N]) -> [L4; N] {
    let sp = L4::splat;
    let (mut t, mut base) = (x, x);
    for i in 0..N {
        let ax = x[i].abs();
        let mid = lt(sp(TAN_PI_8), ax);
        let big = lt(sp(TAN_3PI_8), ax);
        // (num, den) = (|x|, 1), (|x| - c, 1 + c |x|) or (-1, |x|); an and-mask instead of a
        // select where the other value is 0 (NaN fails both comparisons: t = NaN)
        let c = masked(mid, sp(C_MID));
        let num = select(big, sp(-1.0), ax - c);
        let den = select(big, ax, ax.mul_add(c, L4::ONE));
        // b = atan(c) or atan(c) + (pi/2 - atan(c)): the difference is exact (Sterbenz), so
        // the sum is pi/2 as rounded, exactly (`big` implies `mid`)
        base[i] = masked(mid, sp(ATAN_C_MID)) + masked(big, sp(FRAC_PI_2 - ATAN_C_MID));
        t[i] = num / den;
    }
    let mut out = x;
    for i in 0..N {
        // the sum is >= 0 (or NaN), so giving it the sign of x is flipping it where x < 0
        out[i] = xor_sign(base[i] + atan_poly(t[i]), x[i]);
    }
    out
}

/// The odd polynomial of [`atan`] on its reduced argument `t`: t + t s A(s), s = t^2.
#[inline(always)]
fn atan_poly(t: L4) -> L4 {
    let s = t * t;
    (t * s).mul_add(estrin10(&ATAN_POLY, s), t)
}

/// Upper bound of |x| for [`atan_small`]: tan(pi/8), the end of [`atan`]'s first range.
pub const ATAN_SMALL: f64 = TAN_PI_8;

/// Arctangent for |x| <= [`ATAN_SMALL`]: the polynomial alone, no division. The same bits as
/// [`atan`] there, whose reduction is then the identity (base +0, t = |x| / 1).
#[inline(always)]
pub fn atan_small(x: L4) -> L4 {
    xor_sign(atan_poly(x.abs()), x)
}

/// x = k pi + y with k the nearest integer to x / pi (or next to it: |y| <= pi/2 + 1e-15);
/// returns y and a value carrying the sign of (-1)^k.
#[inline(always)]
fn reduce_pi(x: L4) -> (L4, L4) {
    let kf = x.mul_add(L4::splat(std::f64::consts::FRAC_1_PI), L4::splat(SHIFT));
    let k = kf - SHIFT;
    let y = k.mul_neg_add(L4::splat(PI_A), x);
    let y = k.mul_neg_add(L4::splat(PI_B), y);
    (y, parity_sign(kf))
}

/// sin on |y| <= pi/2.
#[inline(always)]
fn sin_kernel(y: L4) -> L4 {
    let s = y * y;
    (y * s).mul_add(poly(&SIN_POLY, s), y)
}

/// Sine of any finite argument.
#[inline(always)]
pub fn sin(x: L4) -> L4 {
    let (y, sign) = reduce_pi(x);
    xor_sign(sin_kernel(y), sign)
}

/// Cosine of any finite argument: cos(k pi + y) = (-1)^k sin(pi/2 - |y|).
#[inline(always)]
pub fn cos(x: L4) -> L4 {
    let (y, sign) = reduce_pi(x);
    xor_sign(sin_kernel(cos_arg(y)), sign)
}

/// Upper bound of |x| for [`cos_small`] (below pi/2, so [`cos`] reduces with k = 0).
pub const COS_SMALL: f64 = 1.5;

/// Cosine for |x| <= [`COS_SMALL`]: the kernel without the reduction by multiples of pi. The
/// same bits as [`cos`] there (the reduction with k = 0 is the identity, its sign +).
#[inline(always)]
pub fn cos_small(x: L4) -> L4 {
    sin_kernel(cos_arg(x))
}

/// The argument of [`sin_kernel`] that gives the cosine of the reduced `y`.
#[inline(always)]
fn cos_arg(y: L4) -> L4 {
    (L4::splat(FRAC_PI_2) - y.abs()) + FRAC_PI_2_LO
}

/// Sine and cosine of any finite argument with one range reduction (the same values as
/// [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_cos(x: L4) -> (L4, L4) {
    let (y, sign) = reduce_pi(x);
    (
        xor_sign(sin_kernel(y), sign),
        xor_sign(sin_kernel(cos_arg(y)), sign),
    )
}

/// Sines of `N` vectors, cosines where `cos` is set (a constant after inlining), stage by
/// stage across them as [`atan_n`] (the same values as [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_cos_n<const N: usize>(x: [L4; N], cos: [bool; N]) -> [L4; N] {
    let (mut y, mut sign) = (x, x);
    for i in 0..N {
        let (r, sg) = reduce_pi(x[i]);
        y[i] = if cos[i] { cos_arg(r) } else { r };
        sign[i] = sg;
    }
    let mut out = x;
    for i in 0..N {
        out[i] = xor_sign(sin_kernel(y[i]), sign[i]);
    }
    out
}

/// The cosine in the lanes of the mask `use_cos`, the sine in the others: one reduction and
/// one polynomial for four values (the same values as [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_or_cos(x: L4, use_cos: L4) -> L4 {
    let (y, sign) = reduce_pi(x);
    xor_sign(sin_kernel(select(use_cos, cos_arg(y), y)), sign)
}

/// Exponential: 2^k E(x - k ln 2), k the nearest integer to x / ln 2; 0 below -708,
/// saturating above 709, NaN for NaN. `LN2_HI` has 32 significant bits, so k `LN2_HI` is
/// exact and the reduction needs no fused multiply-add.
#[inline(always)]
pub fn exp(x: L4) -> L4 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let xc = min_c(max_c(x, -708.0), 709.0);
    let kf = xc.mul_add(L4::splat(LOG2E), L4::splat(SHIFT));
    let k = kf - SHIFT;
    let r = k.mul_neg_add(L4::splat(LN2_HI), xc);
    let r = k.mul_neg_add(L4::splat(LN2_LO), r);
    let v = ((r * r).mul_add(poly(&EXP_POLY, r), r) + 1.0) * pow2_shifted(kf);
    select(lt(x, L4::splat(-708.0)), L4::ZERO, v)
}

/// The Magic Formula on four tyres at once ([`crate::tyre::mf_full`]).
impl MfNum for L4 {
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
        self.sqrt()
    }
    #[inline(always)]
    fn mf_recip(self) -> Self {
        L4::ONE / self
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
        sign(self)
    }
    #[inline(always)]
    fn mf_abs(self) -> Self {
        self.abs()
    }
    const ATAN_SMALL: f64 = ATAN_SMALL;
    const COS_SMALL: f64 = COS_SMALL;
    #[inline(always)]
    fn mf_atan_small(self) -> Self {
        atan_small(self)
    }
    #[inline(always)]
    fn mf_cos_small(self) -> Self {
        cos_small(self)
    }
    #[inline(always)]
    fn mf_atan_n<const N: usize>(x: [Self; N]) -> [Self; N] {
        atan_n(x)
    }
    #[inline(always)]
    fn mf_sin_cos_n<const N: usize>(x: [Self; N], cos: [bool; N]) -> [Self; N] {
        sin_cos_n(x, cos)
    }
    #[inline(always)]
    fn mf_within(self, bound: f64) -> bool {
        // NaN compares false: it stays "within" (both paths give NaN)
        !lt(L4::splat(bound), self.abs()).any()
    }
}

/// The configuration the lanes were compiled for (`wide` picks its instructions from the
/// build's target features), for benchmark reports.
pub const fn backend_name() -> &'static str {
    if cfg!(all(target_feature = "avx", target_feature = "fma")) {
        "AVX + FMA (256-bit, fused multiply-add)"
    } else if cfg!(target_feature = "avx") {
        "AVX (256-bit, no FMA)"
    } else if cfg!(all(target_arch = "x86_64", target_feature = "fma")) {
        "SSE2 pairs with FMA"
    } else if cfg!(target_arch = "x86_64") {
        "SSE2 pairs (x86-64 baseline, no FMA)"
    } else if cfg!(target_arch = "aarch64") {
        "NEON pairs (fused multiply-add)"
    } else {
        "portable"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(f: fn(L4) -> L4, x: f64) -> f64 {
        f(L4::splat(x)).to_array()[0]
    }

    #[test]
    fn kernels_match_std() {
        let mut worst = [0.0f64; 4];
        let n = 200_000;
        for i in 0..=n {
            let u = i as f64 / n as f64;
            for x in [
                (u - 0.5) * 8.0,
                (u - 0.5) * 2000.0,
                (u - 0.5) * 1e-6,
                1.0 / (u - 0.5 + 1e-9),
            ] {
                let e = (one(atan, x) - x.atan()).abs() / x.atan().abs().max(1e-300);
                worst[0] = worst[0].max(e);
            }
            let x = (u - 0.5) * 40.0 * std::f64::consts::PI;
            worst[1] = worst[1].max((one(sin, x) - x.sin()).abs());
            worst[2] = worst[2].max((one(cos, x) - x.cos()).abs());
            let x = (u - 0.5) * 60.0;
            worst[3] = worst[3].max((one(exp, x) - x.exp()).abs() / x.exp());
        }
        println!("worst errors: atan, sin, cos, exp {worst:?}");
        assert!(worst[0] < 1e-15, "atan {}", worst[0]);
        assert!(worst[1] < 1e-15, "sin {}", worst[1]);
        assert!(worst[2] < 1e-15, "cos {}", worst[2]);
        assert!(worst[3] < 1e-15, "exp {}", worst[3]);
        assert_eq!(one(atan, 0.0), 0.0);
        assert_eq!(one(atan, f64::INFINITY), FRAC_PI_2);
        assert_eq!(one(atan, f64::NEG_INFINITY), -FRAC_PI_2);
        assert!(one(atan, f64::NAN).is_nan());
        assert_eq!(one(atan, 0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(one(atan, -0.0).to_bits(), (-0.0f64).to_bits());
        // atan at and within 400 ulp of the bounds of its reduction ranges and of the middle
        // range's centre, and at extreme arguments (subnormal to f64::MAX)
        let mut worst_edge = 0.0f64;
        for b in [
            TAN_PI_8,
            TAN_3PI_8,
            C_MID,
            1.0,
            1e8,
            1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            1e-300,
        ] {
            for d in -400i64..=400 {
                let x = f64::from_bits(b.to_bits().wrapping_add_signed(d));
                if !x.is_finite() {
                    continue;
                }
                for x in [x, -x] {
                    let e = (one(atan, x) - x.atan()).abs() / x.atan().abs();
                    worst_edge = worst_edge.max(e);
                }
            }
        }
        println!("atan near the range bounds: worst {worst_edge:e}");
        assert!(
            worst_edge < 6e-16,
            "atan near the range bounds {worst_edge}"
        );
        assert_eq!(one(exp, -1000.0), 0.0);
        assert!(one(exp, 800.0).is_finite());
        assert_eq!(one(exp, 0.0), 1.0);
        assert_eq!(one(sin, 0.0), 0.0);
        assert!((one(cos, 0.0) - 1.0).abs() <= f64::EPSILON);
        assert_eq!(one(smooth_sign, 3.0), 1.0);
        assert_eq!(one(smooth_sign, -0.3), crate::scalar::smooth_sign(-0.3));
        // the fused kernels give exactly what sin and cos give
        let v = L4::new([0.3, -2.0, 7.5, -40.0]);
        let (s, c) = sin_cos(v);
        assert_eq!(s.to_array(), sin(v).to_array());
        assert_eq!(c.to_array(), cos(v).to_array());
        let m = sin_or_cos(v, lt(L4::new([1.0, 0.0, 0.0, 1.0]), L4::splat(0.5)));
        let (s, c) = (s.to_array(), c.to_array());
        assert_eq!(m.to_array(), [s[0], c[1], c[2], s[3]]);
    }

    #[test]
    fn lanes_are_elementwise() {
        let a = L4::new([1.0, -2.0, 3.5, 0.25]);
        let b = L4::new([0.5, 4.0, -1.0, 2.0]);
        assert_eq!((a + b).to_array(), [1.5, 2.0, 2.5, 2.25]);
        assert_eq!((a * 2.0).to_array(), [2.0, -4.0, 7.0, 0.5]);
        assert_eq!(min_c(a, 1.0).to_array(), [1.0, -2.0, 1.0, 0.25]);
        assert_eq!(max_c(a, 1.0).to_array(), [1.0, 1.0, 3.5, 1.0]);
        assert_eq!(sign(a).to_array(), [1.0, -1.0, 1.0, 1.0]);
        assert_eq!(
            sign(L4::new([-0.0, 0.0, f64::NEG_INFINITY, 1e-300])).to_array(),
            [1.0, 1.0, -1.0, 1.0]
        );
        assert_eq!(atan(a).to_array()[1], one(atan, -2.0));
        assert_eq!(swap_pairs(a).to_array(), [-2.0, 1.0, 0.25, 3.5]);
        assert_eq!(
            sum4(a, b, a * 2.0, L4::ZERO).to_array(),
            [
                (1.0 - 2.0) + (3.5 + 0.25),
                (0.5 + 4.0) + (-1.0 + 2.0),
                5.5,
                0.0
            ]
        );
        assert_eq!(select(lt(a, b), a, b).to_array(), [0.5, -2.0, -1.0, 0.25]);
        assert_eq!(xor_sign(a, b).to_array(), [1.0, -2.0, -3.5, 0.25]);
        // NaN: min_c and max_c keep it on x86-64 (minpd / maxpd)
        #[cfg(target_arch = "x86_64")]
        {
            assert!(min_c(L4::splat(f64::NAN), 1.0).to_array()[0].is_nan());
            assert!(max_c(L4::splat(f64::NAN), 1.0).to_array()[0].is_nan());
        }
    }

    #[test]
    fn small_kernels_give_the_bits_of_the_full_ones() {
        let n = 100_000;
        let edges = [0.0, -0.0, 5e-324, -1e-300, 1e-8];
        for (bound, small, full) in [
            (ATAN_SMALL, atan_small as fn(L4) -> L4, atan as fn(L4) -> L4),
            (COS_SMALL, cos_small, cos),
        ] {
            let grid = (0..=n).map(|i| bound * (2.0 * i as f64 / n as f64 - 1.0));
            for x in grid.chain(edges).chain([bound, -bound]) {
                assert_eq!(one(small, x).to_bits(), one(full, x).to_bits(), "x = {x:e}");
            }
        }
        // beyond tan(pi/8) the polynomial alone is no longer the arctangent: the range matters
        let out = ATAN_SMALL * 3.0;
        assert!((one(atan_small, out) - one(atan, out)).abs() > 1e-6);
        // the range check: any lane out of range, or NaN counted as within
        assert!(L4::new([0.1, -0.2, 0.4, -ATAN_SMALL]).mf_within(ATAN_SMALL));
        assert!(!L4::new([0.1, -0.2, 0.4, -0.42]).mf_within(ATAN_SMALL));
        assert!(L4::new([f64::NAN, 0.0, 0.0, 0.0]).mf_within(ATAN_SMALL));
        assert!(!L4::new([f64::NAN, 0.0, f64::INFINITY, 0.0]).mf_within(ATAN_SMALL));
    }

    #[test]
    fn batched_kernels_give_the_bits_of_single_ones() {
        let bits = |v: L4| v.to_array().map(f64::to_bits);
        for k in 0..3000 {
            let u = (k as f64 - 1500.0) * 0.0031;
            let x = [
                L4::new([u, -u * 7.0, 1e-9 * u, u * u * u]),
                L4::new([u * 300.0, 0.4142 * u, -2.4142, f64::NAN]),
                L4::new([1.0 / (u + 1e-3), -0.0, 0.0, u * 40.0]),
            ];
            let a = atan_n(x);
            let sc = sin_cos_n(x, [false, true, false]);
            for i in 0..3 {
                assert_eq!(bits(a[i]), bits(atan(x[i])));
            }
            assert_eq!(bits(sc[0]), bits(sin(x[0])));
            assert_eq!(bits(sc[1]), bits(cos(x[1])));
            assert_eq!(bits(sc[2]), bits(sin(x[2])));
        }
    }
}
