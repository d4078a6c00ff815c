//! Four f64 lanes, one per tyre (FL, FR, RL, RR), and branch-free polynomial kernels of the
//! functions the Magic Formula needs (atan, sin, cos, exp), so the four tyres of the
//! reference vehicle are evaluated together in SIMD registers.
//!
//! Why: the full combined-slip Magic Formula calls about two dozen transcendental functions
//! per tyre; libm's atan and sin cost about 15 ns each on this project's machine, which alone
//! would hold the reference plant to well under a hundred times real time. The kernels are
//! multiply-add polynomials and bitwise selects written once, generic over [`Lanes4`], with
//! two backends: [`L4`] (plain `[f64; 4]`, any CPU) and, on x86_64, `Avx4` (one 256-bit AVX2
//! register, used with FMA), chosen at run time by [`super::model`]. Both perform the same
//! IEEE operations in the same order, fused multiply-adds included ([`Lanes4::mul_add`]:
//! `vfmadd` in `Avx4`, `f64::mul_add` in `L4`), so they give identical results. (`L4`
//! therefore calls libm's `fma` where the build target lacks FMA: correct, but slow; it is
//! the fallback and the tests' reference, not the fast path.)
//!
//! Accuracy (checked in the tests against std): atan and exp within 1e-15 relative, sin and
//! cos within 1e-15 absolute (the largest errors found against x87 long double, over about
//! 10^6 arguments each, range bounds included: atan 4.0e-16 and exp 1.8e-16 relative, sin
//! 2.1e-16 and cos 2.2e-16 absolute). The polynomial coefficients are least-squares fits on
//! Chebyshev nodes made by `dynamics/tools/fit_fast_math.py` (numpy).
//!
//! Domains: `sin` and `cos` reduce by multiples of pi with a two-part pi and fused
//! multiply-adds (the first step is exact; accurate for |x| up to about 1e6, the model's
//! arguments stay below 10 rad); `atan` and
//! `exp` take any finite argument (`exp` is 0 below -708 and saturates above 709).

use std::f64::consts::FRAC_PI_2;
use std::ops::{Add, Div, Mul, Neg, Sub};

/// Four f64 lanes with the operations the tyre and chassis code needs. Implemented by [`L4`]
/// (portable) and, on x86_64, by an AVX2 register type used only inside AVX2 code.
pub trait Lanes4:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
{
    /// A lane mask (all bits set where a comparison holds).
    type Mask: Copy;
    /// All lanes `v`.
    fn splat(v: f64) -> Self;
    /// From an array (lane i = a\[i\]).
    fn from_array(a: [f64; 4]) -> Self;
    /// To an array.
    fn to_array(self) -> [f64; 4];
    /// Lanes where self < o (false for NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `a` where `m` is set, else `b`.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Absolute value (clears the sign bit).
    fn abs(self) -> Self;
    /// Flip the sign where `s` has its sign bit set.
    fn xor_sign(self, s: Self) -> Self;
    /// |self| with the sign of `s`.
    fn copysign(self, s: Self) -> Self;
    /// For `kf = k + 1.5 * 2^52` (an integer k in the low mantissa bits): a value whose sign
    /// bit is the parity of k (the sign of (-1)^k), as used by [`Lanes4::xor_sign`].
    fn parity_sign(kf: Self) -> Self;
    /// For `kf = k + 1.5 * 2^52`, |k| <= 1022: 2^k.
    fn pow2_shifted(kf: Self) -> Self;
    /// self * a + b with one rounding (fused multiply-add; both backends give the same bits).
    fn mul_add(self, a: Self, b: Self) -> Self;
    /// `c` where self < c, else self (also for NaN): max(self, c).
    fn at_least(self, c: Self) -> Self;
    /// `c` where c < self, else self (also for NaN): min(self, c).
    fn at_most(self, c: Self) -> Self;
    /// `v` where `m` is set, +0.0 elsewhere (a bitwise and with the mask).
    fn masked(m: Self::Mask, v: Self) -> Self;
    /// b - self * a with one rounding.
    fn neg_mul_add(self, a: Self, b: Self) -> Self;
    /// Lanes (1, 0, 3, 2): the other wheel of the same axle.
    fn swap_pairs(self) -> Self;
    /// The lane sums (a0 + a1) + (a2 + a3) of four vectors, as the lanes of one.
    fn sum4(a: Self, b: Self, c: Self, d: Self) -> Self;
    /// True when `m` is set in any lane.
    fn any(m: Self::Mask) -> bool;
}

/// Four f64 values, one per wheel in the order FL, FR, RL, RR (portable backend).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
#[repr(C, align(32))]
pub struct L4(pub [f64; 4]);

macro_rules! lanes {
    (|$i:ident| $e:expr) => {{
        L4([
            {
                let $i = 0;
                $e
            },
            {
                let $i = 1;
                $e
            },
            {
                let $i = 2;
                $e
            },
            {
                let $i = 3;
                $e
            },
        ])
    }};
}

/// The sign bit of an f64.
const SIGN: u64 = 1 << 63;

impl Lanes4 for L4 {
    type Mask = [bool; 4];
    #[inline(always)]
    fn splat(v: f64) -> Self {
        L4([v; 4])
    }
    #[inline(always)]
    fn from_array(a: [f64; 4]) -> Self {
        L4(a)
    }
    #[inline(always)]
    fn to_array(self) -> [f64; 4] {
        self.0
    }
    #[inline(always)]
    fn lt(self, o: Self) -> [bool; 4] {
        let (a, b) = (self.0, o.0);
        [a[0] < b[0], a[1] < b[1], a[2] < b[2], a[3] < b[3]]
    }
    #[inline(always)]
    fn select(m: [bool; 4], a: Self, b: Self) -> Self {
        lanes!(|i| if m[i] { a.0[i] } else { b.0[i] })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        lanes!(|i| self.0[i].sqrt())
    }
    #[inline(always)]
    fn abs(self) -> Self {
        lanes!(|i| f64::from_bits(self.0[i].to_bits() & !SIGN))
    }
    #[inline(always)]
    fn xor_sign(self, s: Self) -> Self {
        lanes!(|i| f64::from_bits(self.0[i].to_bits() ^ (s.0[i].to_bits() & SIGN)))
    }
    #[inline(always)]
    fn copysign(self, s: Self) -> Self {
        lanes!(|i| f64::from_bits((self.0[i].to_bits() & !SIGN) | (s.0[i].to_bits() & SIGN)))
    }
    #[inline(always)]
    fn parity_sign(kf: Self) -> Self {
        lanes!(|i| f64::from_bits((kf.0[i].to_bits() & 1) << 63))
    }
    #[inline(always)]
    fn pow2_shifted(kf: Self) -> Self {
        lanes!(|i| f64::from_bits(kf.0[i].to_bits().wrapping_add(1023) << 52))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        lanes!(|i| self.0[i].mul_add(a.0[i], b.0[i]))
    }
    #[inline(always)]
    fn at_least(self, c: Self) -> Self {
        lanes!(|i| if self.0[i] < c.0[i] {
            c.0[i]
        } else {
            self.0[i]
        })
    }
    #[inline(always)]
    fn at_most(self, c: Self) -> Self {
        lanes!(|i| if c.0[i] < self.0[i] {
            c.0[i]
        } else {
            self.0[i]
        })
    }
    #[inline(always)]
    fn masked(m: [bool; 4], v: Self) -> Self {
        lanes!(|i| if m[i] { v.0[i] } else { 0.0 })
    }
    #[inline(always)]
    fn neg_mul_add(self, a: Self, b: Self) -> Self {
        lanes!(|i| (-self.0[i]).mul_add(a.0[i], b.0[i]))
    }
    #[inline(always)]
    fn swap_pairs(self) -> Self {
        let a = self.0;
        L4([a[1], a[0], a[3], a[2]])
    }
    #[inline(always)]
    fn sum4(a: Self, b: Self, c: Self, d: Self) -> Self {
        let s = |v: [f64; 4]| (v[0] + v[1]) + (v[2] + v[3]);
        L4([s(a.0), s(b.0), s(c.0), s(d.0)])
    }
    #[inline(always)]
    fn any(m: [bool; 4]) -> bool {
        m[0] | m[1] | m[2] | m[3]
    }
}

macro_rules! binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for L4 {
            type Output = L4;
            #[inline(always)]
            fn $f(self, o: L4) -> L4 {
                let (a, b) = (self.0, o.0);
                lanes!(|i| a[i] $op b[i])
            }
        }
        impl $tr<f64> for L4 {
            type Output = L4;
            #[inline(always)]
            fn $f(self, o: f64) -> L4 {
                let a = self.0;
                lanes!(|i| a[i] $op o)
            }
        }
    };
}

binop!(Add, add, +);
binop!(Sub, sub, -);
binop!(Mul, mul, *);
binop!(Div, div, /);

impl Neg for L4 {
    type Output = L4;
    #[inline(always)]
    fn neg(self) -> L4 {
        lanes!(|i| -self.0[i])
    }
}

impl L4 {
    /// All lanes equal to `v`.
    #[inline(always)]
    pub fn splat(v: f64) -> Self {
        L4([v; 4])
    }

    /// Lane-wise function of one argument (scalar code, for non-critical paths).
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let a = self.0;
        lanes!(|i| f(a[i]))
    }
}

/// AVX2 backend: one 256-bit register. Only ever created and used inside functions compiled
/// with `#[target_feature(enable = "avx2,fma")]` (or more) after a run-time check (see
/// [`super::model`]); its methods are `#[inline(always)]` so they compile into that code.
#[cfg(target_arch = "x86_64")]
pub mod avx {
    use super::Lanes4;
    use std::arch::x86_64::*;
    use std::ops::{Add, Div, Mul, Neg, Sub};

    /// Four f64 lanes in an AVX register (the layout of [`super::L4`]: 32 bytes, aligned to
    /// 32, every bit pattern valid).
    #[derive(Clone, Copy, Debug)]
    #[repr(transparent)]
    pub struct Avx4(pub __m256d);

    // SAFETY (for every `unsafe` block in this module): values of Avx4 exist only inside
    // code compiled with AVX2 and FMA enabled and entered after a run-time check of both,
    // so the AVX/AVX2/FMA instructions behind these intrinsics are available.

    macro_rules! binop {
        ($tr:ident, $f:ident, $intr:ident) => {
            impl $tr for Avx4 {
                type Output = Avx4;
                #[inline(always)]
                fn $f(self, o: Avx4) -> Avx4 {
                    unsafe { Avx4($intr(self.0, o.0)) }
                }
            }
            impl $tr<f64> for Avx4 {
                type Output = Avx4;
                #[inline(always)]
                fn $f(self, o: f64) -> Avx4 {
                    unsafe { Avx4($intr(self.0, _mm256_set1_pd(o))) }
                }
            }
        };
    }
    binop!(Add, add, _mm256_add_pd);
    binop!(Sub, sub, _mm256_sub_pd);
    binop!(Mul, mul, _mm256_mul_pd);
    binop!(Div, div, _mm256_div_pd);

    impl Neg for Avx4 {
        type Output = Avx4;
        #[inline(always)]
        fn neg(self) -> Avx4 {
            unsafe { Avx4(_mm256_xor_pd(self.0, _mm256_set1_pd(-0.0))) }
        }
    }

    impl Lanes4 for Avx4 {
        type Mask = __m256d;
        #[inline(always)]
        fn splat(v: f64) -> Self {
            unsafe { Avx4(_mm256_set1_pd(v)) }
        }
        #[inline(always)]
        fn from_array(a: [f64; 4]) -> Self {
            unsafe { Avx4(_mm256_loadu_pd(a.as_ptr())) }
        }
        #[inline(always)]
        fn to_array(self) -> [f64; 4] {
            let mut a = [0.0; 4];
            unsafe { _mm256_storeu_pd(a.as_mut_ptr(), self.0) };
            a
        }
        #[inline(always)]
        fn lt(self, o: Self) -> __m256d {
            unsafe { _mm256_cmp_pd::<_CMP_LT_OQ>(self.0, o.0) }
        }
        #[inline(always)]
        fn select(m: __m256d, a: Self, b: Self) -> Self {
            unsafe { Avx4(_mm256_blendv_pd(b.0, a.0, m)) }
        }
        #[inline(always)]
        fn sqrt(self) -> Self {
            unsafe { Avx4(_mm256_sqrt_pd(self.0)) }
        }
        #[inline(always)]
        fn abs(self) -> Self {
            unsafe { Avx4(_mm256_andnot_pd(_mm256_set1_pd(-0.0), self.0)) }
        }
        #[inline(always)]
        fn xor_sign(self, s: Self) -> Self {
            unsafe {
                let sign = _mm256_and_pd(s.0, _mm256_set1_pd(-0.0));
                Avx4(_mm256_xor_pd(self.0, sign))
            }
        }
        #[inline(always)]
        fn copysign(self, s: Self) -> Self {
            unsafe {
                let m = _mm256_set1_pd(-0.0);
                Avx4(_mm256_or_pd(
                    _mm256_andnot_pd(m, self.0),
                    _mm256_and_pd(m, s.0),
                ))
            }
        }
        #[inline(always)]
        fn parity_sign(kf: Self) -> Self {
            unsafe {
                let b = _mm256_castpd_si256(kf.0);
                let p = _mm256_slli_epi64::<63>(b);
                Avx4(_mm256_castsi256_pd(p))
            }
        }
        #[inline(always)]
        fn pow2_shifted(kf: Self) -> Self {
            unsafe {
                let b = _mm256_castpd_si256(kf.0);
                let e = _mm256_slli_epi64::<52>(_mm256_add_epi64(b, _mm256_set1_epi64x(1023)));
                Avx4(_mm256_castsi256_pd(e))
            }
        }
        #[inline(always)]
        fn mul_add(self, a: Self, b: Self) -> Self {
            unsafe { Avx4(_mm256_fmadd_pd(self.0, a.0, b.0)) }
        }
        // maxpd / minpd return their second operand when either is NaN, else the larger /
        // smaller one, the second when equal: exactly `at_least` / `at_most`.
        #[inline(always)]
        fn at_least(self, c: Self) -> Self {
            unsafe { Avx4(_mm256_max_pd(c.0, self.0)) }
        }
        #[inline(always)]
        fn at_most(self, c: Self) -> Self {
            unsafe { Avx4(_mm256_min_pd(c.0, self.0)) }
        }
        #[inline(always)]
        fn masked(m: __m256d, v: Self) -> Self {
            unsafe { Avx4(_mm256_and_pd(m, v.0)) }
        }
        #[inline(always)]
        fn neg_mul_add(self, a: Self, b: Self) -> Self {
            unsafe { Avx4(_mm256_fnmadd_pd(self.0, a.0, b.0)) }
        }
        #[inline(always)]
        fn swap_pairs(self) -> Self {
            unsafe { Avx4(_mm256_permute_pd::<0b0101>(self.0)) }
        }
        #[inline(always)]
        fn sum4(a: Self, b: Self, c: Self, d: Self) -> Self {
            unsafe {
                // [a0+a1, b0+b1, a2+a3, b2+b3] and [c0+c1, d0+d1, c2+c3, d2+d3]
                let ab = _mm256_hadd_pd(a.0, b.0);
                let cd = _mm256_hadd_pd(c.0, d.0);
                // [a0+a1, b0+b1, c0+c1, d0+d1] + [a2+a3, b2+b3, c2+c3, d2+d3]
                let lo = _mm256_permute2f128_pd::<0x20>(ab, cd);
                let hi = _mm256_permute2f128_pd::<0x31>(ab, cd);
                Avx4(_mm256_add_pd(lo, hi))
            }
        }
        #[inline(always)]
        fn any(m: __m256d) -> bool {
            unsafe { _mm256_movemask_pd(m) != 0 }
        }
    }
}

// ---------------------------------------------------------------------------------------
// Kernels, generic over the backend.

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

/// pi as a double and the double nearest to the rest. For |x| < 2^52 ulp(pi) and k the
/// nearest integer to x / pi, x - k PI_HI is a multiple of min(ulp(x), ulp(PI_HI)) below
/// pi/2 in magnitude, hence exact, so a fused multiply-add computes it without rounding.
const PI_HI: f64 = std::f64::consts::PI;
const PI_LO: f64 = 1.2246467991473532e-16;

/// The polynomial c\[0\] + c\[1\] s + ... + c\[N-1\] s^(N-1) by Horner's scheme with fused
/// multiply-adds: N - 1 instructions, each a 4-cycle step of one dependent chain. For the sine
/// Horner stays the fastest in bench_reference: Estrin's scheme or even/odd halves in s^2
/// made the whole benchmark 10-15 % slower (with about 1 % more instructions, for reasons
/// of code generation not understood); for the exponential Estrin's scheme changed nothing
/// measurable. Only `atan`, at the head of the Magic Formula's longest chains, gains from the
/// shorter chain of [`estrin10`] (about 2 %).
#[inline(always)]
fn poly<V: Lanes4, const N: usize>(c: &[f64; N], s: V) -> V {
    let mut r = V::splat(c[N - 1]);
    for k in (0..N - 1).rev() {
        r = r.mul_add(s, V::splat(c[k]));
    }
    r
}

/// The polynomial of [`poly`] for 10 coefficients by Estrin's scheme: the pairs c\[2i\] +
/// c\[2i+1\] s side by side, joined with s^2 and then s^4 (the last pair joins the upper
/// half at s^4, so no s^8 is needed). The chain is four fused multiply-adds after s^2 and s^4
/// (16 cycles instead of 36), for two extra multiplications. (Written out: an array-and-loop
/// version is not unrolled into registers and was three times slower.)
#[inline(always)]
fn estrin10<V: Lanes4>(c: &[f64; 10], s: V) -> V {
    let s2 = s * s;
    let s4 = s2 * s2;
    let p0 = s.mul_add(V::splat(c[1]), V::splat(c[0]));
    let p1 = s.mul_add(V::splat(c[3]), V::splat(c[2]));
    let p2 = s.mul_add(V::splat(c[5]), V::splat(c[4]));
    let p3 = s.mul_add(V::splat(c[7]), V::splat(c[6]));
    let p4 = s.mul_add(V::splat(c[9]), V::splat(c[8]));
    let q0 = s2.mul_add(p1, p0);
    let q1 = s2.mul_add(p3, p2);
    let r1 = s4.mul_add(p4, q1);
    s4.mul_add(r1, q0)
}

/// min(x, c) lane-wise (x where x <= c or x is NaN).
#[inline(always)]
pub fn min_c<V: Lanes4>(x: V, c: f64) -> V {
    x.at_most(V::splat(c))
}

/// max(x, c) lane-wise (x where x >= c or x is NaN).
#[inline(always)]
pub fn max_c<V: Lanes4>(x: V, c: f64) -> V {
    x.at_least(V::splat(c))
}

/// +1 for x >= 0, -1 otherwise, lane-wise.
#[inline(always)]
pub fn sign<V: Lanes4>(x: V) -> V {
    V::splat(1.0).xor_sign(V::masked(x.lt(V::splat(0.0)), V::splat(-0.0)))
}

/// sqrt(x^2 + eps^2), as [`crate::scalar::smooth_abs`].
#[inline(always)]
pub fn smooth_abs<V: Lanes4>(x: V, eps: f64) -> V {
    (x * x + eps * eps).sqrt()
}

/// Smooth maximum, the same operations as [`crate::scalar::smooth_max`].
#[inline(always)]
pub fn smooth_max<V: Lanes4>(a: V, b: V, w: f64) -> V {
    let d = a - b;
    (a + b + (d * d + w * w).sqrt()) * 0.5
}

/// Smooth sign, the same values as [`crate::scalar::smooth_sign`]: x (15 - 10 x^2 + 3 x^4) / 8
/// on the argument clamped to [-1, 1] (which is exactly +-1 at the ends).
#[inline(always)]
pub fn smooth_sign<V: Lanes4>(x: V) -> V {
    let x = min_c(max_c(x, -1.0), 1.0);
    let x2 = x * x;
    x * ((x2 * 3.0 - 10.0) * x2 + 15.0) * 0.125
}

/// Arctangent of any finite argument: reduction to |t| <= tan(pi/8) (+1e-8) with one
/// division, atan(x) = b + atan(t), (b, t) = (0, |x|), (atan(c), (|x| - c)/(1 + c |x|)) with
/// c = [`C_MID`] (about 1) or (pi/2, -1/|x|) by the range of |x|; then the odd polynomial
/// ([`estrin10`]), and the sign of x. In the middle range |x| - c is exact (Sterbenz) and
/// b = [`ATAN_C_MID`] is atan(c) to 1/2048 ulp, so t carries two roundings (1 + c |x|, the
/// division) and b none; with c = 1 and b = pi/4 rounded (0.28 ulp off) the error near the
/// range's ends was 4.8e-16, now 4.0e-16.
#[inline(always)]
pub fn atan<V: Lanes4>(x: V) -> V {
    atan_n([x])[0]
}

/// [`atan`] of `N` vectors, stage by stage across them (the same operations per value, so
/// the same bits): the independent chains interleave in the instruction stream, so the core
/// overlaps their latencies (division, polynomial) instead of waiting on one chain at a time.
#[inline(always)]
pub fn atan_n<V: Lanes4, const N: usize>(x: [V; N]) -> [V; N] {
    // plain loops over the arrays, no closures (a closure would not inherit the caller's
    // target features, and its calls would not be inlined)
    let (mut t, mut base) = (x, x);
    for i in 0..N {
        let ax = x[i].abs();
        let mid = V::splat(TAN_PI_8).lt(ax);
        let big = V::splat(TAN_3PI_8).lt(ax);
        // (num, den) = (|x|, 1), (|x| - c, 1 + c |x|) or (-1, |x|); an and-mask instead of a
        // select where the other value is 0 (NaN fails both comparisons: t = NaN)
        let c = V::masked(mid, V::splat(C_MID));
        let num = V::select(big, V::splat(-1.0), ax - c);
        let den = V::select(big, ax, ax.mul_add(c, V::splat(1.0)));
        // b = atan(c) or atan(c) + (pi/2 - atan(c)): the difference is exact (Sterbenz), so
        // the sum is pi/2 as rounded, exactly (`big` implies `mid`)
        base[i] =
            V::masked(mid, V::splat(ATAN_C_MID)) + V::masked(big, V::splat(FRAC_PI_2 - ATAN_C_MID));
        t[i] = num / den;
    }
    let mut out = x;
    for i in 0..N {
        // the sum is >= 0 (or NaN), so giving it the sign of x is flipping it where x < 0
        out[i] = (base[i] + atan_poly(t[i])).xor_sign(x[i]);
    }
    out
}

/// The odd polynomial of [`atan`] on its reduced argument `t`: t + t s A(s), s = t^2.
#[inline(always)]
fn atan_poly<V: Lanes4>(t: V) -> V {
    let s = t * t;
    (t * s).mul_add(estrin10(&ATAN_POLY, s), t)
}

/// Upper bound of |x| for [`atan_small`]: tan(pi/8), the end of [`atan`]'s first range.
pub const ATAN_SMALL: f64 = TAN_PI_8;

/// Arctangent for |x| <= [`ATAN_SMALL`]: the polynomial alone, no division. The same bits as
/// [`atan`] there, whose reduction is then the identity (base +0, t = |x| / 1).
#[inline(always)]
pub fn atan_small<V: Lanes4>(x: V) -> V {
    atan_poly(x.abs()).xor_sign(x)
}

/// x = k pi + y with k the nearest integer to x / pi and |y| <= pi/2; returns y and a value
/// carrying the sign of (-1)^k.
#[inline(always)]
fn reduce_pi<V: Lanes4>(x: V) -> (V, V) {
    let kf = x.mul_add(V::splat(std::f64::consts::FRAC_1_PI), V::splat(SHIFT));
    let k = kf - SHIFT;
    // x - k PI_HI is exact (see the constants), so two fused steps leave only k (pi - PI_HI
    // - PI_LO), below 1e-32 k.
    let y = (-k).mul_add(V::splat(PI_HI), x);
    let y = (-k).mul_add(V::splat(PI_LO), y);
    (y, V::parity_sign(kf))
}

/// sin on |y| <= pi/2.
#[inline(always)]
fn sin_kernel<V: Lanes4>(y: V) -> V {
    let s = y * y;
    (y * s).mul_add(poly(&SIN_POLY, s), y)
}

/// Sine of any finite argument.
#[inline(always)]
pub fn sin<V: Lanes4>(x: V) -> V {
    let (y, sign) = reduce_pi(x);
    sin_kernel(y).xor_sign(sign)
}

/// Cosine of any finite argument: cos(k pi + y) = (-1)^k sin(pi/2 - |y|).
#[inline(always)]
pub fn cos<V: Lanes4>(x: V) -> V {
    let (y, sign) = reduce_pi(x);
    sin_kernel(cos_arg(y)).xor_sign(sign)
}

/// Upper bound of |x| for [`cos_small`] (below pi/2, so [`cos`] reduces with k = 0).
pub const COS_SMALL: f64 = 1.5;

/// Cosine for |x| <= [`COS_SMALL`]: the kernel without the reduction by multiples of pi. The
/// same bits as [`cos`] there (the reduction with k = 0 is the identity, its sign +).
#[inline(always)]
pub fn cos_small<V: Lanes4>(x: V) -> V {
    sin_kernel(cos_arg(x))
}

/// The argument of [`sin_kernel`] that gives the cosine of the reduced `y`.
#[inline(always)]
fn cos_arg<V: Lanes4>(y: V) -> V {
    (V::splat(FRAC_PI_2) - y.abs()) + FRAC_PI_2_LO
}

/// Sine and cosine of any finite argument with one range reduction (the same values as
/// [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_cos<V: Lanes4>(x: V) -> (V, V) {
    let (y, sign) = reduce_pi(x);
    (
        sin_kernel(y).xor_sign(sign),
        sin_kernel(cos_arg(y)).xor_sign(sign),
    )
}

/// Sines of `N` vectors, cosines where `cos` is set (a constant after inlining), stage by
/// stage across them as [`atan_n`] (the same values as [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_cos_n<V: Lanes4, const N: usize>(x: [V; N], cos: [bool; N]) -> [V; N] {
    let (mut y, mut sign) = (x, x);
    for i in 0..N {
        let (r, sg) = reduce_pi(x[i]);
        y[i] = if cos[i] { cos_arg(r) } else { r };
        sign[i] = sg;
    }
    let mut out = x;
    for i in 0..N {
        out[i] = sin_kernel(y[i]).xor_sign(sign[i]);
    }
    out
}

/// The cosine in the lanes of `use_cos`, the sine in the others: one reduction and one
/// polynomial for four values (the same values as [`sin`] and [`cos`]).
#[inline(always)]
pub fn sin_or_cos<V: Lanes4>(x: V, use_cos: V::Mask) -> V {
    let (y, sign) = reduce_pi(x);
    sin_kernel(V::select(use_cos, cos_arg(y), y)).xor_sign(sign)
}

/// Exponential: 2^k E(x - k ln 2), k the nearest integer to x / ln 2; 0 below -708,
/// saturating above 709, NaN for NaN.
#[inline(always)]
pub fn exp<V: Lanes4>(x: V) -> V {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    const LN2_HI: f64 = 0.693_147_180_369_123_8;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    let xc = min_c(max_c(x, -708.0), 709.0);
    let kf = xc.mul_add(V::splat(LOG2E), V::splat(SHIFT));
    let k = kf - SHIFT;
    let r = (-k).mul_add(V::splat(LN2_HI), xc);
    let r = (-k).mul_add(V::splat(LN2_LO), r);
    let v = ((r * r).mul_add(poly(&EXP_POLY, r), r) + 1.0) * V::pow2_shifted(kf);
    V::select(x.lt(V::splat(-708.0)), V::splat(0.0), v)
}

/// The Magic Formula on four tyres at once ([`crate::tyre::mf_full`]).
macro_rules! mfnum_for_lanes {
    ($t:ty) => {
        impl crate::tyre::MfNum for $t {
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
                Lanes4::sqrt(self)
            }
            #[inline(always)]
            fn mf_recip(self) -> Self {
                <$t as Lanes4>::splat(1.0) / self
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
                Lanes4::abs(self)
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
                !<$t as Lanes4>::any(<$t as Lanes4>::splat(bound).lt(Lanes4::abs(self)))
            }
        }
    };
}

mfnum_for_lanes!(L4);
#[cfg(target_arch = "x86_64")]
mfnum_for_lanes!(avx::Avx4);

#[cfg(test)]
mod tests {
    use super::*;

    fn one(f: fn(L4) -> L4, x: f64) -> f64 {
        f(L4::splat(x)).0[0]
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
        assert_eq!(one(sin, 0.0), 0.0);
        assert!((one(cos, 0.0) - 1.0).abs() <= f64::EPSILON);
        assert_eq!(one(smooth_sign, 3.0), 1.0);
        assert_eq!(one(smooth_sign, -0.3), crate::scalar::smooth_sign(-0.3));
    }

    #[test]
    fn lanes_are_elementwise() {
        let a = L4([1.0, -2.0, 3.5, 0.25]);
        let b = L4([0.5, 4.0, -1.0, 2.0]);
        assert_eq!((a + b).0, [1.5, 2.0, 2.5, 2.25]);
        assert_eq!((a * 2.0).0, [2.0, -4.0, 7.0, 0.5]);
        assert_eq!(min_c(a, 1.0).0, [1.0, -2.0, 1.0, 0.25]);
        assert_eq!(sign(a).0, [1.0, -1.0, 1.0, 1.0]);
        assert_eq!(
            sign(L4([-0.0, 0.0, f64::NEG_INFINITY, 1e-300])).0,
            [1.0, 1.0, -1.0, 1.0]
        );
        assert_eq!(atan(a).0[1], one(atan, -2.0));
    }

    #[test]
    fn small_kernels_give_the_bits_of_the_full_ones() {
        let n = 100_000;
        let edges = [0.0, -0.0, 5e-324, -1e-300, 1e-8];
        for (bound, small, full) in [
            (
                ATAN_SMALL,
                atan_small::<L4> as fn(L4) -> L4,
                atan::<L4> as fn(L4) -> L4,
            ),
            (COS_SMALL, cos_small::<L4>, cos::<L4>),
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
        use crate::tyre::MfNum;
        assert!(L4([0.1, -0.2, 0.4, -ATAN_SMALL]).mf_within(ATAN_SMALL));
        assert!(!L4([0.1, -0.2, 0.4, -0.42]).mf_within(ATAN_SMALL));
        assert!(L4([f64::NAN, 0.0, 0.0, 0.0]).mf_within(ATAN_SMALL));
        assert!(!L4([f64::NAN, 0.0, f64::INFINITY, 0.0]).mf_within(ATAN_SMALL));
    }

    #[test]
    fn batched_kernels_give_the_bits_of_single_ones() {
        let bits = |v: L4| v.0.map(f64::to_bits);
        for k in 0..3000 {
            let u = (k as f64 - 1500.0) * 0.0031;
            let x = [
                L4([u, -u * 7.0, 1e-9 * u, u * u * u]),
                L4([u * 300.0, 0.4142 * u, -2.4142, f64::NAN]),
                L4([1.0 / (u + 1e-3), -0.0, 0.0, u * 40.0]),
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

    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx_backend_is_bit_identical() {
        if !(std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma"))
        {
            return;
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn all(x: [f64; 4]) -> [[f64; 4]; 15] {
            use avx::Avx4;
            let v = Avx4::from_array(x);
            let m = Avx4::from_array([0.0, 1.0, 1.0, 0.0]).lt(Avx4::splat(0.5));
            [
                atan(v).to_array(),
                sin(v).to_array(),
                cos(v).to_array(),
                exp(v).to_array(),
                smooth_sign(v).to_array(),
                min_c(max_c(v, -0.5), 2.0).to_array(),
                sin_cos(v).1.to_array(),
                sin_or_cos(v, m).to_array(),
                sign(v).to_array(),
                Lanes4::sum4(
                    v,
                    v * 0.3,
                    v.swap_pairs(),
                    v.neg_mul_add(v, Avx4::splat(0.7)),
                )
                .to_array(),
                atan_small(v).to_array(),
                cos_small(v).to_array(),
                [f64::from(u8::from(crate::tyre::MfNum::mf_within(v, 1.0))); 4],
                atan_n([v * 3.0, v])[1].to_array(),
                sin_cos_n([v, v * 0.5], [true, false])[0].to_array(),
            ]
        }
        for k in 0..2000 {
            let x = [
                if k == 0 {
                    -0.0
                } else {
                    (k as f64 - 1000.0) * 0.0137
                },
                (k as f64) * 1e-4,
                -(k as f64) * 0.37,
                (k as f64 - 7.0) * 3.1,
            ];
            let v = L4(x);
            let p = [
                atan(v).0,
                sin(v).0,
                cos(v).0,
                exp(v).0,
                smooth_sign(v).0,
                min_c(max_c(v, -0.5), 2.0).0,
                sin_cos(v).1 .0,
                sin_or_cos(v, L4([0.0, 1.0, 1.0, 0.0]).lt(L4::splat(0.5))).0,
                sign(v).0,
                Lanes4::sum4(v, v * 0.3, v.swap_pairs(), v.neg_mul_add(v, L4::splat(0.7))).0,
                atan_small(v).0,
                cos_small(v).0,
                [f64::from(u8::from(crate::tyre::MfNum::mf_within(v, 1.0))); 4],
                atan(v).0,
                cos(v).0,
            ];
            // the fused kernels give exactly what sin and cos give
            let (sc, cc) = sin_cos(v);
            let m = sin_or_cos(v, [false, true, true, false]);
            assert_eq!((sc.0, cc.0), (p[1], p[2]));
            assert_eq!(m.0, [p[1][0], p[2][1], p[2][2], p[1][3]]);
            // SAFETY: AVX2 and FMA are available (checked above).
            let q = unsafe { all(x) };
            for (a, b) in p.iter().zip(&q) {
                for (x, y) in a.iter().zip(b) {
                    assert_eq!(x.to_bits(), y.to_bits());
                }
            }
        }
    }
}
