//! The quasi-static straight-running state (the initial state of every run).

use nalgebra::{SMatrix, SVector};

use super::super::params::RefParams;
use super::derived::Derived;
use super::rhs::{evaluate_once, Prepared};
use super::state::{idx, REF_NX};
use crate::lanes::{self, L4};

/// The quasi-static straight-running state at `vx0`: heave, roll, pitch, unsprung
/// displacements, wheel speeds and lagged slips such that their accelerations vanish (Newton
/// with a finite-difference Jacobian; 15 unknowns), velocities of the vertical motion zero.
pub fn equilibrium_straight(p: &RefParams, d: &Derived, vx0: f64) -> [f64; REF_NX] {
    use idx::*;
    let mut s = [0.0; REF_NX];
    s[VX] = vx0;
    let re0 = {
        let fz = d.fz_static;
        let rho = fz * (1.0 / p.tyre_fz0());
        L4::splat(p.tyre_r0())
            - (lanes::atan(rho * p.breff()) * p.dreff() + rho * p.freff()) * (p.tyre_fz0() / d.kt)
    };
    for i in 0..4 {
        s[OMEGA + i] = vx0 / re0.as_array()[i];
    }
    // unknowns: ZS, PHI, THETA, ZU x4, OMEGA x4, KAPPA x4; residuals: their accelerations
    let unknowns: [usize; 15] = [
        ZS,
        PHI,
        THETA,
        ZU,
        ZU + 1,
        ZU + 2,
        ZU + 3,
        OMEGA,
        OMEGA + 1,
        OMEGA + 2,
        OMEGA + 3,
        KAPPA,
        KAPPA + 1,
        KAPPA + 2,
        KAPPA + 3,
    ];
    let residual_of: [usize; 15] = [
        WS,
        P,
        Q,
        WU,
        WU + 1,
        WU + 2,
        WU + 3,
        OMEGA,
        OMEGA + 1,
        OMEGA + 2,
        OMEGA + 3,
        KAPPA,
        KAPPA + 1,
        KAPPA + 2,
        KAPPA + 3,
    ];
    let scale: [f64; 15] = [
        1e-3, 1e-3, 1e-3, 1e-4, 1e-4, 1e-4, 1e-4, 1.0, 1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3, 1e-3,
    ];
    let pre = Prepared {
        delta_kin: [0.0; 2],
        drive: L4::default(),
        pressure_delayed: L4::default(),
    };
    let res = |s: &[f64; REF_NX]| -> [f64; 15] {
        let dx = evaluate_once(p, d, &pre, s, None, None);
        std::array::from_fn(|k| dx[residual_of[k]])
    };
    for _ in 0..8 {
        let r0 = res(&s);
        if r0.iter().all(|v| v.abs() < 1e-12) {
            break;
        }
        let mut jac = SMatrix::<f64, 15, 15>::zeros();
        for (j, &u) in unknowns.iter().enumerate() {
            let hstep = 1e-6 * scale[j].max(s[u].abs() * 1e-3);
            let mut sp = s;
            sp[u] += hstep;
            let mut sm = s;
            sm[u] -= hstep;
            let (rp, rm) = (res(&sp), res(&sm));
            for i in 0..15 {
                jac[(i, j)] = (rp[i] - rm[i]) / (2.0 * hstep);
            }
        }
        // Newton step: LU with partial pivoting; a singular Jacobian (which the published
        // set never gives) ends the iteration where it is
        let Some(step) = jac.lu().solve(&-SVector::<f64, 15>::from(r0)) else {
            break;
        };
        for (j, &u) in unknowns.iter().enumerate() {
            s[u] += step[j];
        }
    }
    s
}
