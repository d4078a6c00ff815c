//! The brake hydraulics inside the prediction: the pressure at a wheel follows its command
//! after a dead time and through a first-order lag (REFERENCE-DATA.md, "Brakes": about 40 ms
//! dead time, then a lag of 13-50 ms; the reference plant has 40 ms and 30 ms). The model is
//! `dynamics::brake` (the one brake line of the project, also in plant7, the RL environment
//! and calibration) run on the filter's prediction grid: intervals of length T, commands held
//! over an interval. The decision variable P stays the *command*; Vehicle7 is driven by the
//! interval means of the wheel pressures, Q(P). Vehicle7's own step never applies a brake
//! line (it is an input pre-filter, `dynamics::brake`), so the hydraulics act exactly once.
//!
//! With the dead time a whole number d of intervals (f = 0) the line is, per wheel,
//!
//! ```text
//! c_k     = P_(k-d)                 k >= d
//!         = issued command          k <  d       (already sent, known to the filter)
//! p_(k+1) = a p_k + (1 - a) c_k                  a = exp(-T / tau)      (exact for held c)
//! Q_k     = beta p_k + (1 - beta) c_k            beta = tau (1 - a) / T (mean of p over k)
//! ```
//!
//! and a fractional dead time adds the exact two-part form of `dynamics::brake` (c_k mixes
//! P_(k-d) and P_(k-d-1)). p_0 is the filter's own estimate of the pressure at the wheels now
//! (the same line run on the commands it issued). The line is linear and time-invariant, so Q
//! is affine in P, Q_k = Q0_k + sum_j L_kj P_j with L_kj = g_(k-j) (g: the line's response to a
//! unit command), the same for every wheel; the gradient and the QP chain through L exactly.
//! With tau = 0 and no dead time, Q = P (the model without hydraulics).

use dynamics::{BrakeCoefficients, BrakeLine};
use serde::{Deserialize, Serialize};

/// The hydraulics of one invocation: the brake line on the prediction grid at the start of
/// the horizon (the pressure at the wheels now and the commands already on their way).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Actuator {
    /// The line at the start of the horizon, with the coefficients of one interval.
    pub line: BrakeLine<f64>,
}

impl Actuator {
    /// No hydraulics: the wheel pressure is the command.
    pub fn none() -> Self {
        Actuator::new(0.0, 0, 0.005, [0.0; 4], Vec::new())
    }

    /// Lag `tau` \[s\] (0: none), dead time `delay` whole intervals of `interval` \[s\],
    /// pressure at the wheels now, and the commands in force over the first `delay` intervals
    /// (missing ones: zero).
    pub fn new(
        tau: f64,
        delay: usize,
        interval: f64,
        pressure0: [f64; 4],
        mut pending: Vec<[f64; 4]>,
    ) -> Self {
        pending.resize(delay, [0.0; 4]);
        let coef = BrakeCoefficients::new(tau, delay as f64 * interval, interval);
        // the line keeps delay + 1 commands; the oldest only matters for fractional delays
        let mut history = vec![pending.first().copied().unwrap_or(pressure0)];
        history.extend(pending);
        Actuator::from_line(BrakeLine::with_history(coef, pressure0, &history))
    }

    /// The hydraulics of a brake line (its coefficients for one interval, its state now).
    pub fn from_line(line: BrakeLine<f64>) -> Self {
        Actuator { line }
    }

    /// Whether the wheel pressure is the command (no lag, no dead time).
    pub fn is_identity(&self) -> bool {
        self.line.is_off()
    }

    /// The wheel pressures Q_k (interval means), k = 0..N, for the commands `p` (N = p.len()).
    pub fn wheel_pressures(&self, p: &[[f64; 4]]) -> Vec<[f64; 4]> {
        if self.is_identity() {
            return p.to_vec();
        }
        let mut line = self.line.clone();
        p.iter().map(|c| line.step(*c)).collect()
    }

    /// L_kj = dQ_k / dP_j (the same for every wheel), an n x n lower-triangular Toeplitz
    /// matrix with its first d sub-diagonals zero; row k in `out[k]`.
    pub fn sensitivity(&self, n: usize) -> Vec<Vec<f64>> {
        let mut unit = BrakeLine::new(*self.line.coefficients());
        let g: Vec<f64> = (0..n)
            .map(|k| unit.step([if k == 0 { 1.0 } else { 0.0 }; 4])[0])
            .collect();
        (0..n)
            .map(|k| {
                (0..n)
                    .map(|j| if j <= k { g[k - j] } else { 0.0 })
                    .collect()
            })
            .collect()
    }
}

/// (a, beta) for lag `tau` over an interval `t`: a = exp(-t/tau), beta = tau (1 - a) / t;
/// (0, 0) for tau = 0 (`dynamics::brake` with a whole-interval dead time).
pub fn coefficients(tau: f64, t: f64) -> (f64, f64) {
    if tau > 0.0 && t > 0.0 {
        let c = BrakeCoefficients::new(tau, 0.0, t);
        (1.0 - c.rise_second, c.mean_second)
    } else {
        (0.0, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Without lag and dead time the wheel pressure is the command.
    #[test]
    fn identity_without_hydraulics() {
        let a = Actuator::none();
        let p = vec![[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]];
        assert_eq!(a.wheel_pressures(&p), p);
        let l = a.sensitivity(2);
        assert_eq!(l, vec![vec![1.0, 0.0], vec![0.0, 1.0]]);
    }

    /// The interval means equal a fine simulation of dp/dt = (c - p) / tau with the delayed
    /// commands (exact steps of 2.5 us, trapezoidal means), and the first d intervals only see the pending commands.
    #[test]
    fn lag_and_dead_time_match_a_fine_simulation() {
        let (tau, t, d) = (0.03, 0.005, 3);
        let pending = vec![[10.0, 0.0, 0.0, 0.0], [20.0, 0.0, 5.0, 0.0], [0.0; 4]];
        let act = Actuator::new(tau, d, t, [4.0, 0.0, 1.0, 2.0], pending.clone());
        let p: Vec<[f64; 4]> = (0..8).map(|k| [50.0 + k as f64, 80.0, 0.0, 30.0]).collect();
        let q = act.wheel_pressures(&p);
        let m = 2000;
        let h = t / m as f64;
        let mut s = act.line.pressure();
        for (k, qk) in q.iter().enumerate() {
            let c = if k < d { pending[k] } else { p[k - d] };
            let mut mean = [0.0; 4];
            for _ in 0..m {
                for w in 0..4 {
                    let s1 = c[w] + (s[w] - c[w]) * (-h / tau).exp();
                    mean[w] += 0.5 * (s[w] + s1) / m as f64;
                    s[w] = s1;
                }
            }
            for w in 0..4 {
                assert!(
                    (mean[w] - qk[w]).abs() < 1e-3,
                    "k {k} w {w}: {mean:?} vs {qk:?}"
                );
            }
        }
        // the first d intervals do not depend on P
        let l = act.sensitivity(8);
        for (k, row) in l.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if k < d || j + d > k {
                    assert_eq!(*v, 0.0, "L[{k}][{j}]");
                }
            }
        }
    }

    /// L is the exact derivative of Q (Q is affine in P: differences are exact to rounding).
    #[test]
    fn sensitivity_is_the_derivative() {
        let act = Actuator::new(0.02, 2, 0.005, [3.0; 4], vec![[7.0; 4]; 2]);
        let n = 7;
        let p: Vec<[f64; 4]> = (0..n).map(|k| [k as f64 * 9.0, 1.0, 2.0, 3.0]).collect();
        let l = act.sensitivity(n);
        let q0 = act.wheel_pressures(&p);
        for j in 0..n {
            let mut pp = p.clone();
            pp[j][0] += 1.0;
            let q1 = act.wheel_pressures(&pp);
            for k in 0..n {
                assert!((q1[k][0] - q0[k][0] - l[k][j]).abs() < 1e-12, "L[{k}][{j}]");
                assert_eq!(q1[k][1], q0[k][1]);
            }
        }
    }

    /// With a dead time of 2.74 intervals (fractional: `dynamics::brake`'s exact two-part
    /// step), L is still the exact derivative of Q, zero where a command cannot act yet.
    #[test]
    fn fractional_dead_time_sensitivity_is_the_derivative() {
        let coef = BrakeCoefficients::new(0.02, 0.0137, 0.005);
        let line = BrakeLine::with_history(coef, [3.0; 4], &[[7.0; 4], [9.0; 4], [2.0; 4]]);
        let act = Actuator::from_line(line);
        assert!(!act.is_identity());
        let n = 8;
        let p: Vec<[f64; 4]> = (0..n).map(|k| [k as f64 * 9.0, 1.0, 2.0, 3.0]).collect();
        let l = act.sensitivity(n);
        let q0 = act.wheel_pressures(&p);
        for j in 0..n {
            let mut pp = p.clone();
            pp[j][0] += 1.0;
            let q1 = act.wheel_pressures(&pp);
            for k in 0..n {
                assert!((q1[k][0] - q0[k][0] - l[k][j]).abs() < 1e-12, "L[{k}][{j}]");
                if k < j + 2 {
                    assert_eq!(l[k][j], 0.0, "L[{k}][{j}]: before the dead time");
                }
            }
        }
        assert!(l[2][0] > 0.0 && l[3][0] > l[2][0]);
    }
}
