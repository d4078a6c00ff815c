//! Vehicle7's four tyres in one evaluation of the Magic Formula on SIMD lanes.
//!
//! Why: with `f64` the formula calls about 14 transcendental functions per tyre, and libm's
//! cost ~15 ns each; that alone held a Vehicle7 step above 1 us. The formula
//! ([`crate::tyre::mf_core`], the one formula of the crate) runs here on the four lanes of
//! [`crate::lanes`] (polynomial kernels, within 1e-15 of libm), once for all four tyres.
//!
//! For dual numbers (Jacobians) the same lane evaluation runs on [`Jet4`], a value with its
//! derivatives along the tyre's three local inputs (load, tan alpha, kappa); the vehicle's
//! directions then follow by the chain rule ([`chain4`]). [`TyreModel::forces4`] chooses.

use std::ops::{Add, Mul, Neg, Sub};

use super::consts::TyreConsts;
use super::formula::{mf_core, MfNum, TyreForces};
use crate::lanes::{self, L4};
use crate::params::Params;
use crate::scalar::Scalar;

/// The tyre model of one step: the constants, and their real parts when they carry no
/// derivatives (then the four tyres run in lanes, see [`TyreModel::forces4`]).
#[derive(Clone, Copy, Debug)]
pub struct TyreModel<T> {
    /// Constants of the formula.
    pub consts: TyreConsts<T>,
    /// Real parts, present when `consts` has no derivative parts.
    pub const_re: Option<TyreConsts<f64>>,
}

impl<T: Scalar> TyreModel<T> {
    /// Prepare the tyre model for parameters `p`.
    pub fn new(p: &Params<T>) -> Self {
        let consts = TyreConsts::new(p);
        let const_re = consts.is_constant().then(|| consts.re());
        TyreModel { consts, const_re }
    }

    /// Magic Formula forces of the four tyres (FL, FR, RL, RR): with constant tyre
    /// coefficients one lane evaluation ([`forces4`]; for inputs with derivative parts on
    /// [`Jet4`], then the chain rule, [`chain4`]); the generic formula per tyre otherwise
    /// (parameter Jacobians).
    #[inline(always)]
    pub fn forces4(&self, fz: [T; 4], tan_alpha: [T; 4], kappa: [T; 4]) -> [TyreForces<T>; 4] {
        self.forces4_jets(fz, tan_alpha, kappa).0
    }

    /// [`TyreModel::forces4`], and the local jets ([`local_jets4`]) at the inputs' real parts
    /// when it evaluated them (the chain-rule path, [`chain4`]); `None` on the other paths.
    #[inline(always)]
    pub fn forces4_jets(
        &self,
        fz: [T; 4],
        tan_alpha: [T; 4],
        kappa: [T; 4],
    ) -> ([TyreForces<T>; 4], Option<[LocalJet; 4]>) {
        let constant = |a: &[T; 4]| a.iter().all(|v| v.is_constant());
        match &self.const_re {
            Some(k) if constant(&fz) && constant(&tan_alpha) && constant(&kappa) => {
                let re = |a: [T; 4]| a.map(|v| v.re());
                let f = forces4(k, re(fz), re(tan_alpha), re(kappa)).map(|f| TyreForces {
                    fx: T::c(f.fx),
                    fy: T::c(f.fy),
                    mz: T::c(f.mz),
                });
                (f, None)
            }
            Some(k) => {
                let (f, jets) = chain4_jets(k, fz, tan_alpha, kappa);
                (f, Some(jets))
            }
            None => (
                std::array::from_fn(|i| mf_core(&self.consts, fz[i], tan_alpha[i], kappa[i])),
                None,
            ),
        }
    }
}

/// Value and partial derivatives along (load, tan alpha, kappa) of (Fx, Fy, Mz), per tyre.
pub type LocalJet = [[f64; 4]; 3];

/// A first-order jet on four lanes: value `v` and derivatives `d` along three directions.
#[derive(Clone, Copy, Debug)]
pub struct Jet4 {
    /// Values.
    pub v: L4,
    /// Derivatives along the three local directions.
    pub d: [L4; 3],
}

impl Jet4 {
    #[inline(always)]
    fn constant(v: L4) -> Self {
        let z = L4::ZERO;
        Jet4 { v, d: [z; 3] }
    }
    /// The jet of `f(self)` given f(v) and f'(v).
    #[inline(always)]
    fn chain(self, f: L4, df: L4) -> Self {
        Jet4 {
            v: f,
            d: [self.d[0] * df, self.d[1] * df, self.d[2] * df],
        }
    }
}

impl Add for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Jet4 {
            v: self.v + o.v,
            d: [self.d[0] + o.d[0], self.d[1] + o.d[1], self.d[2] + o.d[2]],
        }
    }
}

impl Sub for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Jet4 {
            v: self.v - o.v,
            d: [self.d[0] - o.d[0], self.d[1] - o.d[1], self.d[2] - o.d[2]],
        }
    }
}

impl Mul for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let (a, b) = (self, o);
        Jet4 {
            v: a.v * b.v,
            d: [
                a.d[0] * b.v + a.v * b.d[0],
                a.d[1] * b.v + a.v * b.d[1],
                a.d[2] * b.v + a.v * b.d[2],
            ],
        }
    }
}

impl Neg for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Jet4 {
            v: -self.v,
            d: [-self.d[0], -self.d[1], -self.d[2]],
        }
    }
}

impl Add<f64> for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: f64) -> Self {
        Jet4 {
            v: self.v + o,
            d: self.d,
        }
    }
}

impl Sub<f64> for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: f64) -> Self {
        Jet4 {
            v: self.v - o,
            d: self.d,
        }
    }
}

impl Mul<f64> for Jet4 {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: f64) -> Self {
        Jet4 {
            v: self.v * o,
            d: [self.d[0] * o, self.d[1] * o, self.d[2] * o],
        }
    }
}

impl MfNum for Jet4 {
    #[inline(always)]
    fn mf_atan(self) -> Self {
        let x = self.v;
        self.chain(lanes::atan(x), L4::ONE / (x * x + 1.0))
    }
    #[inline(always)]
    fn mf_sin(self) -> Self {
        self.chain(lanes::sin(self.v), lanes::cos(self.v))
    }
    #[inline(always)]
    fn mf_cos(self) -> Self {
        self.chain(lanes::cos(self.v), -lanes::sin(self.v))
    }
    #[inline(always)]
    fn mf_exp(self) -> Self {
        let e = lanes::exp(self.v);
        self.chain(e, e)
    }
    #[inline(always)]
    fn mf_sqrt(self) -> Self {
        let r = self.v.sqrt();
        self.chain(r, L4::splat(0.5) / r)
    }
    #[inline(always)]
    fn mf_recip(self) -> Self {
        let r = L4::ONE / self.v;
        self.chain(r, -(r * r))
    }
    #[inline(always)]
    fn mf_min_c(self, c: f64) -> Self {
        // c where x > c (derivative 0), else x: the branch rule of `scalar::min_c`
        let m = lanes::lt(L4::splat(c), self.v);
        Jet4 {
            v: lanes::select(m, L4::splat(c), self.v),
            d: self.d.map(|d| lanes::masked_not(m, d)),
        }
    }
    #[inline(always)]
    fn mf_max_c(self, c: f64) -> Self {
        let m = lanes::lt(self.v, L4::splat(c));
        Jet4 {
            v: lanes::select(m, L4::splat(c), self.v),
            d: self.d.map(|d| lanes::masked_not(m, d)),
        }
    }
    #[inline(always)]
    fn mf_sign(self) -> Self {
        Jet4::constant(lanes::sign(self.v))
    }
    #[inline(always)]
    fn mf_abs(self) -> Self {
        // -x where x < 0, as `MfNum for Scalar`
        let s = lanes::sign(self.v);
        Jet4 {
            v: self.v * s,
            d: self.d.map(|d| d * s),
        }
    }
    #[inline(always)]
    fn mf_within(self, bound: f64) -> bool {
        self.v.mf_within(bound)
    }
}

/// Forces of four tyres (loads `fz` \[N\], `tan_alpha`, `kappa`, wheel order FL, FR, RL, RR)
/// by one lane evaluation of [`mf_core`].
pub fn forces4(
    k: &TyreConsts<f64>,
    fz: [f64; 4],
    tan_alpha: [f64; 4],
    kappa: [f64; 4],
) -> [TyreForces<f64>; 4] {
    let kv = k.map(L4::splat);
    let f = mf_core(&kv, L4::new(fz), L4::new(tan_alpha), L4::new(kappa));
    let (x, y, z) = (f.fx.to_array(), f.fy.to_array(), f.mz.to_array());
    std::array::from_fn(|i| TyreForces {
        fx: x[i],
        fy: y[i],
        mz: z[i],
    })
}

/// Values and local derivatives (along load, tan alpha, kappa) of four tyres' forces by one
/// lane evaluation of [`mf_core`] on [`Jet4`].
pub fn local_jets4(
    k: &TyreConsts<f64>,
    fz: [f64; 4],
    tan_alpha: [f64; 4],
    kappa: [f64; 4],
) -> [LocalJet; 4] {
    let seed = |v: [f64; 4], dir: usize| {
        let mut d = [L4::ZERO; 3];
        d[dir] = L4::ONE;
        Jet4 { v: L4::new(v), d }
    };
    let kv = k.map(|c| Jet4::constant(L4::splat(c)));
    let f = mf_core(&kv, seed(fz, 0), seed(tan_alpha, 1), seed(kappa, 2));
    let parts = |j: Jet4| {
        [
            j.v.to_array(),
            j.d[0].to_array(),
            j.d[1].to_array(),
            j.d[2].to_array(),
        ]
    };
    let (x, y, m) = (parts(f.fx), parts(f.fy), parts(f.mz));
    std::array::from_fn(|i| {
        [
            [x[0][i], x[1][i], x[2][i], x[3][i]],
            [y[0][i], y[1][i], y[2][i], y[3][i]],
            [m[0][i], m[1][i], m[2][i], m[3][i]],
        ]
    })
}

/// Four tyres' forces for dual numbers whose tyre constants carry no derivatives: values and
/// local derivatives from [`local_jets4`], the vehicle's directions by the chain rule.
#[inline(always)]
pub fn chain4<T: Scalar>(
    k: &TyreConsts<f64>,
    fz: [T; 4],
    tan_alpha: [T; 4],
    kappa: [T; 4],
) -> [TyreForces<T>; 4] {
    chain4_jets(k, fz, tan_alpha, kappa).0
}

/// [`chain4`] and the local jets it used.
#[inline(always)]
fn chain4_jets<T: Scalar>(
    k: &TyreConsts<f64>,
    fz: [T; 4],
    tan_alpha: [T; 4],
    kappa: [T; 4],
) -> ([TyreForces<T>; 4], [LocalJet; 4]) {
    let re = |a: [T; 4]| a.map(|v| v.re());
    let jets = local_jets4(k, re(fz), re(tan_alpha), re(kappa));
    let forces = std::array::from_fn(|i| {
        // the increments of the inputs (real part exactly 0) carry their derivatives
        let dfz = fz[i] - T::c(fz[i].re());
        let dta = tan_alpha[i] - T::c(tan_alpha[i].re());
        let dk = kappa[i] - T::c(kappa[i].re());
        let g = |j: [f64; 4]| T::c(j[0]) + ((dfz * j[1] + dta * j[2]) + dk * j[3]);
        TyreForces {
            fx: g(jets[i][0]),
            fy: g(jets[i][1]),
            mz: g(jets[i][2]),
        }
    });
    (forces, jets)
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::DualSVec64;

    /// Loads, tan(slip angle) and slip ratios over the range the model sees, high slip
    /// and near-zero load included.
    fn cases() -> Vec<([f64; 4], [f64; 4], [f64; 4])> {
        let mut v = Vec::new();
        for i in 0..200 {
            let t = i as f64 / 199.0;
            v.push((
                [4000.0, 200.0 + 9000.0 * t, 1.0, 6500.0 * (1.0 - t) + 10.0],
                [
                    (t - 0.5) * 0.6,
                    -(t - 0.5) * 2.0,
                    0.05,
                    (t * 7.0).sin() * 0.3,
                ],
                [-(t - 0.3) * 0.4, (t * 3.0).cos() * 0.2, -1.0 + t, 0.0],
            ));
        }
        v
    }

    #[test]
    fn lanes_match_the_scalar_formula() {
        let k = TyreConsts::new(&Params::defaults());
        let mut worst: f64 = 0.0;
        for (fz, ta, kap) in cases() {
            let lane = forces4(&k, fz, ta, kap);
            for i in 0..4 {
                let s = mf_core(&k, fz[i], ta[i], kap[i]);
                let scale = fz[i].max(100.0);
                for (a, b) in [(lane[i].fx, s.fx), (lane[i].fy, s.fy), (lane[i].mz, s.mz)] {
                    worst = worst.max((a - b).abs() / scale);
                }
            }
        }
        assert!(worst < 1e-13, "lanes vs libm: {worst:e} of the load");
    }

    #[test]
    fn jets_match_dual_numbers() {
        type D3 = DualSVec64<3>;
        let k = TyreConsts::new(&Params::defaults());
        let k3: TyreConsts<D3> = k.cast();
        let mut worst: f64 = 0.0;
        for (fz, ta, kap) in cases() {
            let jets = local_jets4(&k, fz, ta, kap);
            for i in 0..4 {
                let f = mf_core(
                    &k3,
                    D3::from_re(fz[i]).derivative(0),
                    D3::from_re(ta[i]).derivative(1),
                    D3::from_re(kap[i]).derivative(2),
                );
                for (o, d) in [f.fx, f.fy, f.mz].iter().enumerate() {
                    let e = match &d.eps.0 {
                        Some(v) => [d.re, v[0], v[1], v[2]],
                        None => [d.re, 0.0, 0.0, 0.0],
                    };
                    for c in 0..4 {
                        let scale = e[c].abs().max(if c == 1 { 1.0 } else { fz[i].max(100.0) });
                        worst = worst.max((jets[i][o][c] - e[c]).abs() / scale);
                    }
                }
            }
        }
        assert!(worst < 1e-12, "jets vs dual numbers: {worst:e}");
    }
}
