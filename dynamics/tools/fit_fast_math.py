"""Coefficients of the polynomial kernels in dynamics/src/lanes.rs.

Each kernel is a least-squares fit on Chebyshev nodes (numpy), converted to the power basis:
- atan(t) = t + t s A(s), s = t^2, on |t| <= tan(pi/8) (after the argument reduction in
  lanes.rs; fitted 1e-6 beyond, as the middle range's centre C_MID is 1.1e-8 above 1, which
  moves its ends by 1.6e-8),
- sin(x)  = x + x s S(s), s = x^2, on |x| <= pi/2,
- exp(r)  = 1 + r + r^2 E(r) on |r| <= ln(2)/2.
A, S and E are fitted to their Taylor series (summed to convergence), so the leading 1 is exact
and the fit sees no cancellation. lanes.rs evaluates A by Estrin's scheme (`estrin10`), S and
E by Horner's; the errors printed here are of Horner's scheme in numpy without fused
multiply-adds. Run with numpy installed:
`python dynamics/tools/fit_fast_math.py`; it prints the coefficient arrays (lowest order
first) and the largest relative error of each kernel against numpy.

Degrees: exp 10 coefficients (2e-16; 9 would give 7e-14); atan keeps 10 (3e-16; 9 gives
4e-15) and sin 8 (2e-16; 7 gives 9e-16, cos(0) 4 ulp from 1): the kernels serve Vehicle7 too
(`crate::tyre::four`), whose documentation promises 1e-15.

atan's middle range is centred on C_MID, the double just above 1 whose arctangent
ATAN_C_MID is a double to within np.longdouble's precision (see atan_middle_base), so the
reduction atan(x) = ATAN_C_MID + atan((x - C_MID) / (1 + C_MID x)) adds no rounding of its
base (pi/4 misses its double by 0.28 ulp; that cost up to 8e-17 near tan(pi/8)).

Tried and not used (measured with bench_reference, see the commit messages): a narrower atan
reduction to |t| <= tan(pi/16) (five ranges, 7 coefficients, 2.8e-16) or tan(pi/12) (four
ranges, 8 coefficients, 3.4e-16): the extra compares and selects cost more than the saved
multiply-adds.
"""

import math

import numpy as np
from numpy.polynomial import chebyshev as C
from numpy.polynomial import polynomial as P


def fit(f, a, b, deg, n=6000):
    x = np.cos(np.pi * (np.arange(n) + 0.5) / n) * (b - a) / 2 + (a + b) / 2
    c = C.Chebyshev.fit(x, f(x), deg, domain=[a, b])
    return c.convert(kind=P.Polynomial, domain=[a, b], window=[a, b]).coef


def horner(coef, s):
    r = np.zeros_like(s) + coef[-1]
    for c in coef[-2::-1]:
        r = r * s + c
    return r


def series(term, s, n=40):
    """sum_{k>=1} term(k) s^(k-1), summed from the smallest term up."""
    out = np.zeros_like(s)
    for k in range(n, 0, -1):
        out = out * s + term(k)
    return out


def show(name, coef, err):
    print(f"// {name}: max relative error {err:.2e}")
    print(f"const {name}: [f64; {len(coef)}] = [")
    for c in coef:
        print(f"    {float(c)!r},")
    print("];")


def atan_middle_base():
    """The double c = 1 + k 2^-52 nearest above 1 whose arctangent is a double to within the
    precision of np.longdouble (x87: 1/2048 ulp): atan(c) = pi/4 + k 2^-53 - k^2 2^-106 + ...,
    so the distance to the nearest double drifts by k^2 2^-53 ulp; start where that drift
    cancels the 0.28 ulp by which pi/4 misses its double, and scan around it."""
    L = np.longdouble
    pi4 = np.arctan(L(1))
    f0 = float((pi4 - L(float(pi4))) / L(np.spacing(float(pi4))))
    k0 = int(math.sqrt(f0 * 2.0**53))
    ks = np.arange(k0 - 3000, k0 + 3000, dtype=np.int64)
    cs = (np.array([1.0]).view(np.int64)[0] + ks).view(np.float64)
    at = np.arctan(cs.astype(L))
    b = at.astype(np.float64)
    frac = np.abs((at - b.astype(L)) / np.spacing(b).astype(L))
    i = int(np.argmin(frac))
    return float(cs[i]), float(b[i]), float(frac[i])


T8 = math.tan(math.pi / 8)
C_MID, ATAN_C_MID, frac = atan_middle_base()
print(f"// ATAN_C_MID = atan(C_MID) to {frac:.1e} ulp (0: below np.longdouble's resolution)")
print(f"const ATAN_C_MID: f64 = {ATAN_C_MID!r};")
print(f"const C_MID: f64 = {C_MID!r};")
atan_q = lambda s: series(lambda k: (-1) ** k / (2 * k + 1), s)
# the middle range's |t| goes 1e-8 beyond tan(pi/8) (c is not 1): fit a little beyond it
a = fit(atan_q, 0.0, T8 * T8 * (1 + 1e-6), 9)
t = np.linspace(-T8, T8, 400001)
approx = t + t * (t * t) * horner(a, t * t)
show("ATAN_POLY", a, np.max(np.abs(approx - np.arctan(t)) / np.maximum(np.abs(np.arctan(t)), 1e-300)))

H = math.pi / 2
sin_q = lambda s: series(lambda k: (-1) ** k / math.factorial(2 * k + 1), s, 20)
sp = fit(sin_q, 0.0, H * H * 1.0001, 7)
x = np.linspace(-H, H, 400001)
approx = x + x * (x * x) * horner(sp, x * x)
show("SIN_POLY", sp, np.max(np.abs(approx - np.sin(x)) / np.maximum(np.abs(np.sin(x)), 1e-300)))

L = math.log(2) / 2
exp_q = lambda r: series(lambda k: 1.0 / math.factorial(k + 1), r, 25)
e = fit(exp_q, -L * 1.0001, L * 1.0001, 9)
r = np.linspace(-L, L, 400001)
approx = 1.0 + r + r * r * horner(e, r)
show("EXP_POLY", e, np.max(np.abs(approx - np.exp(r)) / np.exp(r)))
