//! The brake hydraulics inside the prediction: the pressure at a wheel follows its command
//! after a dead time and through a first-order lag (REFERENCE-DATA.md, "Brakes": about 40 ms
//! dead time, then a lag of 13-50 ms; the reference plant has 40 ms and 30 ms). Vehicle7 has
//! no such states, so the filter models them on its side of the interface: the decision
//! variable P stays the *command*, and the model is driven by the wheel pressures Q(P).
//!
//! On the prediction grid (intervals of length T, commands held over an interval):
//!
//! ```text
//! c_k     = P_(k-d)                 k >= d       (d = dead time / T, rounded)
//!         = issued command          k <  d       (already sent, known to the filter)
//! p_(k+1) = a p_k + (1 - a) c_k                  a = exp(-T / tau)      (exact for held c)
//! Q_k     = beta p_k + (1 - beta) c_k            beta = tau (1 - a) / T (mean of p over k)
//! ```
//!
//! p_0 is the filter's own estimate of the pressure at the wheel now (the same recursion run
//! on the commands it issued). Q is affine in P, Q_k = Q0_k + sum_j L_kj P_j, with the same
//! scalar L for every wheel; the gradient and the QP chain through L exactly. With tau = 0
//! and d = 0, Q = P (the model without hydraulics).

use serde::{Deserialize, Serialize};

/// The hydraulics of one invocation: coefficients, the pressure at the wheels now and the
/// commands already on their way.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Actuator {
    /// a = exp(-T / tau) (0 without a lag).
    pub decay: f64,
    /// beta = tau (1 - a) / T: the weight of p_k in the interval's mean pressure.
    pub mean_factor: f64,
    /// Dead time d in intervals.
    pub delay: usize,
    /// Estimated pressure at the wheels at the start of the horizon \[bar\].
    pub pressure0: [f64; 4],
    /// The commands in force over intervals 0..d (issued before this invocation) \[bar\].
    pub pending: Vec<[f64; 4]>,
}

impl Actuator {
    /// No hydraulics: the wheel pressure is the command.
    pub fn none() -> Self {
        Actuator::new(0.0, 0, 0.005, [0.0; 4], Vec::new())
    }

    /// Lag `tau` \[s\] (0: none), dead time `delay` intervals of `interval` \[s\], pressure at
    /// the wheels now, and the commands in force over the first `delay` intervals (missing
    /// ones: zero).
    pub fn new(
        tau: f64,
        delay: usize,
        interval: f64,
        pressure0: [f64; 4],
        mut pending: Vec<[f64; 4]>,
    ) -> Self {
        let (decay, mean_factor) = coefficients(tau, interval);
        pending.resize(delay, [0.0; 4]);
        Actuator {
            decay,
            mean_factor,
            delay,
            pressure0,
            pending,
        }
    }

    /// Whether the wheel pressure is the command (no lag, no dead time).
    pub fn is_identity(&self) -> bool {
        self.delay == 0 && self.mean_factor == 0.0
    }

    /// The command in force over interval k for the decision variable `p`.
    fn command(&self, p: &[[f64; 4]], k: usize) -> [f64; 4] {
        if k < self.delay {
            self.pending[k]
        } else {
            p[k - self.delay]
        }
    }

    /// The wheel pressures Q_k, k = 0..N, for the commands `p` (N = p.len()).
    pub fn wheel_pressures(&self, p: &[[f64; 4]]) -> Vec<[f64; 4]> {
        if self.is_identity() {
            return p.to_vec();
        }
        let (a, b) = (self.decay, self.mean_factor);
        let mut s = self.pressure0;
        (0..p.len())
            .map(|k| {
                let c = self.command(p, k);
                let q = std::array::from_fn(|w| b * s[w] + (1.0 - b) * c[w]);
                for w in 0..4 {
                    s[w] = a * s[w] + (1.0 - a) * c[w];
                }
                q
            })
            .collect()
    }

    /// L_kj = dQ_k / dP_j (the same for every wheel), an n x n lower-triangular matrix with
    /// its first d sub-diagonals zero; row k in `out[k]`.
    pub fn sensitivity(&self, n: usize) -> Vec<Vec<f64>> {
        let (a, b) = (self.decay, self.mean_factor);
        let mut l = vec![vec![0.0; n]; n];
        for (k, row) in l.iter_mut().enumerate() {
            // dQ_k / dc_i: (1 - beta) for i = k, beta (1 - a) a^(k-1-i) for i < k
            for i in self.delay..=k {
                let j = i - self.delay;
                row[j] = if i == k {
                    1.0 - b
                } else {
                    b * (1.0 - a) * a.powi((k - 1 - i) as i32)
                };
            }
        }
        l
    }

    /// The pressure at the wheels one interval later, after the command `c` was in force.
    pub fn advance(decay: f64, pressure: [f64; 4], c: [f64; 4]) -> [f64; 4] {
        std::array::from_fn(|w| decay * pressure[w] + (1.0 - decay) * c[w])
    }
}

/// (a, beta) for lag `tau` over an interval `t`: a = exp(-t/tau), beta = tau (1 - a) / t;
/// (0, 0) for tau = 0.
pub fn coefficients(tau: f64, t: f64) -> (f64, f64) {
    if tau > 0.0 && t > 0.0 {
        let a = (-t / tau).exp();
        (a, tau * (1.0 - a) / t)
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
        let mut s = act.pressure0;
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
}
