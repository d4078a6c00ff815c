//! Gradient mode (the paper's): J(P) and its exact gradient by the adjoint over the interval
//! Jacobians, then projected gradient descent with a fixed step size and iteration count.
//!
//! Adjoint: lambda_N = dJ/dx_N, lambda_k = dJ/dx_k + A_k^T lambda_{k+1}, and
//! dJ/dP_k = (dJ/dP_k)_direct + B_k^T lambda_{k+1}, with A_k, B_k the exact Jacobians of
//! interval k (`dynamics::step_jacobian` chained over the sub-steps). One roll-out with
//! Jacobians per iteration; the cost is that of N x substeps step Jacobians.

use dynamics::{State, NX};

use super::loss::{evaluate, Horizon, Value, Weights, P_REF};
use super::predict::{Model, Vx};
use super::Prepared;

/// J and dJ/dP at `p`.
pub fn value_and_gradient(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    x0: &State<f64>,
    p: &[[f64; 4]],
) -> (Value, Vec<[f64; 4]>) {
    let lin = m.linearise(x0, &h.swa, p);
    let v = evaluate(w, h, &m.layout, &prep.p4, &lin.x, p, true);
    let n = p.len();
    let mut g = v.dp.clone();
    let mut lambda = Vx::from_column_slice(&v.dx[n]);
    for k in (0..n).rev() {
        let gb = lin.b[k].transpose() * lambda;
        for (o, d) in g[k].iter_mut().zip(gb.iter()) {
            *o += d;
        }
        let dxk: &[f64; NX] = &v.dx[k];
        lambda = Vx::from_column_slice(dxk) + lin.a[k].transpose() * lambda;
    }
    (v, g)
}

/// `iterations` steps of projected gradient descent from `p` (in place): on the pressures
/// scaled by [`P_REF`], q <- q - alpha dJ/dq, then each pressure clipped into [0, p_max].
/// Returns false if a gradient was not finite (p is then left as it was before that step).
#[allow(clippy::too_many_arguments)]
pub fn descend(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    x0: &State<f64>,
    p: &mut [[f64; 4]],
    iterations: usize,
    alpha: f64,
    p_max: f64,
) -> bool {
    for _ in 0..iterations {
        let (_, g) = value_and_gradient(m, prep, w, h, x0, p);
        if g.iter().flatten().any(|v| !v.is_finite()) {
            return false;
        }
        let step = alpha * P_REF * P_REF;
        for (pk, gk) in p.iter_mut().zip(&g) {
            for (v, d) in pk.iter_mut().zip(gk) {
                *v = (*v - step * d).clamp(0.0, p_max);
            }
        }
    }
    true
}
