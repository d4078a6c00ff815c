//! Gradient mode (the paper's): J(P) and its exact gradient by the adjoint over the interval
//! Jacobians, then projected gradient descent with a fixed step size and iteration count.
//!
//! Adjoint: lambda_N = dJ/dx_N, lambda_k = dJ/dx_k + A_k^T lambda_{k+1}, and
//! dJ/dP_k = (dJ/dP_k)_direct + B_k^T lambda_{k+1}, with A_k, B_k the exact Jacobians of
//! interval k (`dynamics::step_jacobian` chained over the sub-steps). With brake hydraulics
//! in the prediction ([`super::actuator`]) the model is driven by the wheel pressures
//! Q(P) = Q0 + L P, so the dynamics' part becomes dJ/dP_j = sum_k L_kj B_k^T lambda_{k+1}.
//! One roll-out with Jacobians per iteration, from the end of the dead time on (the first d
//! intervals' wheel pressures are commands already issued: their states are the same for
//! every P and are rolled out once per invocation, [`fixed_prefix`]); the cost is that of
//! (N - d) x substeps step Jacobians.

use dynamics::{State, NX};

use super::loss::{evaluate, Horizon, Value, Weights, P_REF};
use super::predict::{Model, Vx};
use super::{Prepared, StepRule};

/// Pressures over the horizon \[bar\], one row per interval.
type Pressures = Vec<[f64; 4]>;

/// J and dJ/dP at `p`.
pub fn value_and_gradient(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    x0: &State<f64>,
    p: &[[f64; 4]],
) -> (Value, Vec<[f64; 4]>) {
    let prefix = fixed_prefix(m, h, x0, p);
    value_and_gradient_from(m, prep, w, h, &prefix, p)
}

/// The states x_0..x_s over the intervals the decision cannot change (s =
/// [`Horizon::fixed_intervals`]: the dead time), the same for every `p`.
pub fn fixed_prefix(m: &Model, h: &Horizon, x0: &State<f64>, p: &[[f64; 4]]) -> Vec<[f64; NX]> {
    let s = h.fixed_intervals();
    let q = h.actuator.wheel_pressures(p);
    m.rollout(x0, &h.swa[..s], &q[..s])
}

/// [`value_and_gradient`] from the states x_0..x_s of [`fixed_prefix`]: Jacobians and the
/// adjoint only over the intervals s..N (the earlier ones' wheel pressures do not depend on
/// P, L_kj = 0 for k < s, so their Jacobians do not enter dJ/dP).
pub fn value_and_gradient_from(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    prefix: &[[f64; NX]],
    p: &[[f64; 4]],
) -> (Value, Vec<[f64; 4]>) {
    let q = h.actuator.wheel_pressures(p);
    let lin = m.linearise_from(prefix, &h.swa, &q);
    let v = evaluate(w, h, &m.layout, &prep.p4, &lin.x, p, true);
    let n = p.len();
    // dJ/dQ_k through the dynamics
    let mut gq = vec![[0.0; 4]; n];
    let mut lambda = Vx::from_column_slice(&v.dx[n]);
    for k in (lin.start..n).rev() {
        let gb = lin.b(k).transpose() * lambda;
        for (o, d) in gq[k].iter_mut().zip(gb.iter()) {
            *o += d;
        }
        let dxk: &[f64; NX] = &v.dx[k];
        lambda = Vx::from_column_slice(dxk) + lin.a(k).transpose() * lambda;
    }
    let mut g = v.dp.clone();
    if h.actuator.is_identity() {
        for (o, d) in g.iter_mut().zip(&gq) {
            for w in 0..4 {
                o[w] += d[w];
            }
        }
    } else {
        let l = h.actuator.sensitivity(n);
        for (k, row) in l.iter().enumerate() {
            for (j, &c) in row.iter().enumerate() {
                if c != 0.0 {
                    for w in 0..4 {
                        g[j][w] += c * gq[k][w];
                    }
                }
            }
        }
    }
    (v, g)
}

/// `iterations` steps of projected gradient descent from `p` (in place), the states over the
/// dead time given (`prefix`, [`fixed_prefix`]): on the pressures q = P / [`P_REF`],
/// q <- q - a dJ/dq, then each pressure clipped into [0, upper_w] (per wheel); a = alpha, or with
/// [`StepRule::BarzilaiBorwein`] from the second iteration on a = s.s / s.y (s the last
/// projected step in q, y the change of dJ/dq over it) kept within [alpha, max(alpha, alpha_max)].
/// The gradients stay exact; only the step length adapts.
/// Returns false if a gradient was not finite (p is then left as it was before that step).
#[allow(clippy::too_many_arguments)]
pub fn descend(
    m: &Model,
    prep: &Prepared,
    w: &Weights,
    h: &Horizon,
    prefix: &[[f64; NX]],
    p: &mut [[f64; 4]],
    iterations: usize,
    alpha: f64,
    alpha_max: f64,
    rule: StepRule,
    upper: [f64; 4],
) -> bool {
    // the last iterate and its gradient (Barzilai-Borwein)
    let mut last: Option<(Pressures, Pressures)> = None;
    for _ in 0..iterations {
        let (_, g) = value_and_gradient_from(m, prep, w, h, prefix, p);
        if g.iter().flatten().any(|v| !v.is_finite()) {
            return false;
        }
        let mut a = alpha;
        if let (StepRule::BarzilaiBorwein, Some((p_last, g_last))) = (rule, &last) {
            // in q = P / P_REF: s = dP / P_REF, y = dg * P_REF
            let (mut ss, mut sy) = (0.0, 0.0);
            for ((pk, qk), (gk, hk)) in p.iter().zip(p_last).zip(g.iter().zip(g_last)) {
                for i in 0..4 {
                    let s = (pk[i] - qk[i]) / P_REF;
                    ss += s * s;
                    sy += s * (gk[i] - hk[i]) * P_REF;
                }
            }
            if sy > 0.0 && ss > 0.0 {
                a = (ss / sy).clamp(alpha, alpha_max.max(alpha));
            }
        }
        if rule == StepRule::BarzilaiBorwein {
            last = Some((p.to_vec(), g.clone()));
        }
        let step = a * P_REF * P_REF;
        for (pk, gk) in p.iter_mut().zip(&g) {
            for ((v, d), u) in pk.iter_mut().zip(gk).zip(upper) {
                *v = (*v - step * d).clamp(0.0, u.max(0.0));
            }
        }
    }
    true
}
