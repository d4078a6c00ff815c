//! The loss J(P) over the predicted horizon, and its partial derivatives with respect to the
//! predicted states and the pressures (the adjoint of [`super::gradient`] chains them).
//!
//! With e_k the yaw-rate error at the end of interval k, kappa_kw the slip ratio of wheel w
//! there, a_k the mean longitudinal specific force over interval k and P_{-1} the pressures
//! applied last, J is the mean over the N intervals of
//!
//! ```text
//! w_yaw    (max(0, |e_k| - tol) / R)^2                        yaw-rate tracking (outside a tolerance)
//! w_ai     sum_w ((P_kw - P_ai,w) / P_REF)^2                   closeness to the AI proposal
//! w_smooth sum_w ((P_kw - P_(k-1)w) / P_REF)^2                 smoothness
//! w_slip   sum_w (max(0, |kappa_kw| - kappa_lim,axle) / K)^2   slip-ratio hinge, per-axle limits
//! w_ax     (max(0, |a_k| - ax_lim) / A)^2                      comfort hinge on |ax|
//! ```
//!
//! with the scales R = [`YAW_RATE_SCALE`], [`P_REF`], K = [`SLIP_SCALE`], A = [`AX_SCALE`],
//! so every weight is dimensionless. The hinges are squared (continuously differentiable).
//! a_k = (vx_{k+1} - vx_k) / T - (vy_k r_k + vy_{k+1} r_{k+1}) / 2: the specific force an
//! accelerometer reads, averaged over the interval (a function of the predicted states only).

use dynamics::{Params, NX};
use num_dual::DualSVec64;
use serde::{Deserialize, Serialize};

use super::actuator::Actuator;
use super::predict::{slip_ratios, Layout};

/// Yaw-rate error scale [rad/s] (about 0.57 deg/s).
pub const YAW_RATE_SCALE: f64 = 0.01;
/// Pressure scale \[bar\].
pub const P_REF: f64 = 100.0;
/// Slip-ratio scale \[1\].
pub const SLIP_SCALE: f64 = 0.01;
/// Longitudinal acceleration scale [m/s^2].
pub const AX_SCALE: f64 = 1.0;

/// The weights and limits of J (each an FMI parameter of the safety_filter FMU).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Weights {
    /// Weight of the yaw-rate tracking term.
    pub yaw: f64,
    /// Yaw-rate error left unpenalised [rad/s].
    pub yaw_tolerance: f64,
    /// Weight of closeness to the AI proposal.
    pub ai: f64,
    /// Weight of smoothness between intervals.
    pub smooth: f64,
    /// Weight of the slip-ratio hinge.
    pub slip: f64,
    /// Largest |slip ratio| of the front wheels before the hinge acts.
    pub slip_limit_front: f64,
    /// Largest |slip ratio| of the rear wheels before the hinge acts.
    pub slip_limit_rear: f64,
    /// Weight of the |ax| comfort hinge.
    pub ax: f64,
    /// Largest |ax| before the comfort hinge acts [m/s^2].
    pub ax_limit: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            yaw: 1.0,
            yaw_tolerance: 0.01,
            ai: 2.0,
            smooth: 0.2,
            slip: 1.0,
            slip_limit_front: 0.12,
            slip_limit_rear: 0.10,
            ax: 1.0,
            ax_limit: 6.0,
        }
    }
}

impl Weights {
    /// The slip limit of wheel `w` (FL, FR front; RL, RR rear).
    pub fn slip_limit(&self, w: usize) -> f64 {
        if w < 2 {
            self.slip_limit_front
        } else {
            self.slip_limit_rear
        }
    }
}

/// What one invocation's loss is about: the horizon's known signals.
#[derive(Clone, Debug)]
pub struct Horizon {
    /// Steering-wheel angle over interval k \[rad\].
    pub swa: Vec<f64>,
    /// Target yaw rate at the end of interval k [rad/s].
    pub target: Vec<f64>,
    /// The AI proposal (within the bounds) \[bar\].
    pub ai: [f64; 4],
    /// The pressures applied last \[bar\].
    pub previous: [f64; 4],
    /// Interval length \[s\].
    pub interval: f64,
    /// Brake hydraulics between the commands P and the model's wheel pressures.
    pub actuator: Actuator,
}

impl Horizon {
    /// The number of intervals at the start whose wheel pressures the decision cannot change
    /// (the dead time of the hydraulics, at most the horizon): their predicted states are the
    /// same for every P.
    pub fn fixed_intervals(&self) -> usize {
        self.actuator.line.coefficients().delay.min(self.swa.len())
    }
}

/// The loss at one roll-out, with its partial derivatives when asked for.
#[derive(Clone, Debug, Default)]
pub struct Value {
    /// J.
    pub cost: f64,
    /// dJ/dx_k, k = 0..N (empty without derivatives).
    pub dx: Vec<[f64; NX]>,
    /// dJ/dP_k through the terms in P (empty without derivatives).
    pub dp: Vec<[f64; 4]>,
    /// Largest predicted |slip ratio| over the horizon.
    pub max_slip: f64,
}

/// max(0, |v| - lim)^2 and its derivative in v.
pub fn hinge2(v: f64, lim: f64) -> (f64, f64) {
    let e = v.abs() - lim;
    if e > 0.0 {
        (e * e, 2.0 * e * v.signum())
    } else {
        (0.0, 0.0)
    }
}

/// The mean longitudinal specific force over an interval from its end states, and its
/// derivatives with respect to (vx, vy, r) of the first and the second state.
pub fn mean_ax(l: &Layout, x0: &[f64; NX], x1: &[f64; NX], t: f64) -> (f64, [f64; 3], [f64; 3]) {
    let a = (x1[l.vx] - x0[l.vx]) / t - 0.5 * (x0[l.vy] * x0[l.r] + x1[l.vy] * x1[l.r]);
    let d0 = [-1.0 / t, -0.5 * x0[l.r], -0.5 * x0[l.vy]];
    let d1 = [1.0 / t, -0.5 * x1[l.r], -0.5 * x1[l.vy]];
    (a, d0, d1)
}

/// J at the roll-out `x` (x_0..x_N) with pressures `p`; derivatives when `grad`.
pub fn evaluate(
    w: &Weights,
    h: &Horizon,
    l: &Layout,
    p4: &Params<DualSVec64<4>>,
    x: &[[f64; NX]],
    p: &[[f64; 4]],
    grad: bool,
) -> Value {
    let n = p.len();
    let inv_n = 1.0 / n as f64;
    let mut v = Value {
        dx: if grad { vec![[0.0; NX]; n + 1] } else { vec![] },
        dp: if grad { vec![[0.0; 4]; n] } else { vec![] },
        ..Default::default()
    };
    for k in 0..n {
        let xe = &x[k + 1];
        // yaw-rate tracking
        let (c, d) = hinge2(xe[l.r] - h.target[k], w.yaw_tolerance);
        let s = w.yaw * inv_n / (YAW_RATE_SCALE * YAW_RATE_SCALE);
        v.cost += s * c;
        if grad {
            v.dx[k + 1][l.r] += s * d;
        }
        // closeness and smoothness
        let prev = if k == 0 { h.previous } else { p[k - 1] };
        let sa = w.ai * inv_n / (P_REF * P_REF);
        let ss = w.smooth * inv_n / (P_REF * P_REF);
        for wh in 0..4 {
            let da = p[k][wh] - h.ai[wh];
            let ds = p[k][wh] - prev[wh];
            v.cost += sa * da * da + ss * ds * ds;
            if grad {
                v.dp[k][wh] += 2.0 * sa * da + 2.0 * ss * ds;
                if k > 0 {
                    v.dp[k - 1][wh] -= 2.0 * ss * ds;
                }
            }
        }
        // slip hinge
        let (kappa, dk) = slip_ratios(p4, l, xe, h.swa[k]);
        let sk = w.slip * inv_n / (SLIP_SCALE * SLIP_SCALE);
        for wh in 0..4 {
            v.max_slip = v.max_slip.max(kappa[wh].abs());
            let (c, d) = hinge2(kappa[wh], w.slip_limit(wh));
            v.cost += sk * c;
            if grad && d != 0.0 {
                for (o, g) in v.dx[k + 1].iter_mut().zip(&dk[wh]) {
                    *o += sk * d * g;
                }
            }
        }
        // comfort hinge on ax
        let (a, d0, d1) = mean_ax(l, &x[k], xe, h.interval);
        let (c, d) = hinge2(a, w.ax_limit);
        let sx = w.ax * inv_n / (AX_SCALE * AX_SCALE);
        v.cost += sx * c;
        if grad && d != 0.0 {
            for (i, idx) in [l.vx, l.vy, l.r].into_iter().enumerate() {
                v.dx[k][idx] += sx * d * d0[i];
                v.dx[k + 1][idx] += sx * d * d1[i];
            }
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hinge_and_its_derivative() {
        assert_eq!(hinge2(0.05, 0.1), (0.0, 0.0));
        assert_eq!(hinge2(-0.05, 0.1), (0.0, 0.0));
        let (c, d) = hinge2(-0.3, 0.1);
        assert!((c - 0.04).abs() < 1e-15 && (d + 0.4).abs() < 1e-15);
        let (c, d) = hinge2(0.3, 0.1);
        assert!((c - 0.04).abs() < 1e-15 && (d - 0.4).abs() < 1e-15);
    }

    #[test]
    fn mean_ax_of_a_straight_deceleration() {
        let l = Layout::new();
        let mut x0 = [0.0; NX];
        let mut x1 = [0.0; NX];
        x0[l.vx] = 20.0;
        x1[l.vx] = 19.95;
        let (a, _, _) = mean_ax(&l, &x0, &x1, 0.005);
        assert!((a + 10.0).abs() < 1e-9, "{a}");
        // steady cornering: dvx/dt = 0, the IMU reads -vy r
        x0[l.vx] = 20.0;
        x1[l.vx] = 20.0;
        for x in [&mut x0, &mut x1] {
            x[l.vy] = -0.5;
            x[l.r] = 0.4;
        }
        let (a, _, _) = mean_ax(&l, &x0, &x1, 0.005);
        assert!((a - 0.2).abs() < 1e-12, "{a}");
    }
}
