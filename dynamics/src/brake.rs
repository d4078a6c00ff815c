//! The brake line: the one discrete model of the brake hydraulics between a wheel's pressure
//! command and the pressure at the wheel (REFERENCE-DATA.md "Brakes": about 40 ms dead time,
//! then a first-order lag of 13-50 ms; the reference plant has 40 ms and 30 ms).
//!
//! Per wheel, in continuous time: c(t) = u(t - T_d) (dead time `brake_dead_time`), then
//! tau dp/dt = c - p (lag `brake_lag`). Its parameters are Vehicle7's
//! ([`crate::P::brake_lag`], [`crate::P::brake_dead_time`]), so parameter files, freezing by
//! group (`wheel_brake`) or name, the plant7 FMU's parameters and calibration all take them
//! from the one table; the defaults are 0 (no hydraulics: the line is the identity, bit for
//! bit, and plant7's results without it do not change).
//!
//! # Why an input pre-filter, not states of Vehicle7
//!
//! The line's output depends only on the commands, never on the vehicle state: it is a
//! linear filter in front of the model's input. Putting its states (4 lags, and a delay
//! buffer that no finite state vector holds exactly) into [`crate::State`] would grow NX
//! from 12 to 16 and with it every state Jacobian (`step_jacobian`: 12 x 21 now), the
//! safety filter's condensed prediction (its cost grows with NX) and the calibration's
//! dual roll-outs, for a block whose Jacobian is known in closed form. So [`BrakeLine`] keeps
//! its state (lag states and the delay buffer) beside the vehicle state, in whoever steps the
//! car: the plant7 FMU, the RL environment, the calibration roll-outs; and the safety filter
//! builds its affine command-to-pressure map on the prediction grid from the same model
//! (`control::safety_filter::actuator`).
//!
//! # Discretisation (exact for commands held over a step)
//!
//! A master holds each command over its step [t_k, t_k + h) (zero-order hold). With
//! T_d = (n + f) h, n whole steps and 0 <= f < 1, the delayed command over step k is
//! u_(k-n-1) on the first part [t_k, t_k + f h) and u_(k-n) on the rest. The lag is
//! integrated exactly over each part (a = exp(-f h / tau), b = exp(-(1 - f) h / tau)):
//!
//! ```text
//! p_m     = p_k + (1 - a) (u_(k-n-1) - p_k)          pressure at t_k + f h
//! p_(k+1) = p_m + (1 - b) (u_(k-n)   - p_m)
//! q_k     = u_(k-n) + f (u_(k-n-1) - u_(k-n))
//!           + g_a (p_k - u_(k-n-1)) + g_b (p_m - u_(k-n)),  g_a = tau (1 - a) / h, g_b = tau (1 - b) / h
//! ```
//!
//! q_k is the exact mean pressure over the step: what Vehicle7, whose input is held over a
//! step, is driven with (the brake torque is linear in the pressure). With f = 0 this is the
//! classic ZOH form p_(k+1) = a p_k + (1 - a) u_(k-n), q_k = beta p_k + (1 - beta) u_(k-n),
//! beta = tau (1 - a) / h; without a lag, q_k = u_(k-n) + f (u_(k-n-1) - u_(k-n)), i.e. a
//! fractional delay by linear interpolation.
//!
//! **A dead time that is not a whole number of steps** is kept fractional, not rounded: the
//! formulas above are exact for held commands and differentiable in T_d through f (and in
//! tau), so calibration can fit the dead time with the same dual numbers as every other
//! parameter (rounding would make its derivative zero and the fitted value a multiple of the
//! step). The derivative in T_d has a kink where T_d crosses a whole step (the held commands'
//! jumps); between, it is smooth. At `brake_lag` = 0 the model has no lag and its derivative
//! w.r.t. the lag is taken as 0 (the one-sided derivative is not represented): a fit that
//! should use a lag starts from a positive one.
//!
//! Negative commands count as 0 (as in Vehicle7's brake torque and the reference plant).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::params::Params;
use crate::scalar::{exp, max_c, Scalar};
use crate::vehicle::{Input, State};

/// The coefficients of the line for one step length: they depend on the parameters only.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BrakeCoefficients<T> {
    /// Step length h \[s\].
    pub step: f64,
    /// Whole steps n of the dead time.
    pub delay: usize,
    /// Fraction f of a step of the dead time beyond `delay` (0 <= f < 1).
    pub frac: T,
    /// Whether the line has a lag (`brake_lag` > 0).
    pub has_lag: bool,
    /// 1 - exp(-f h / tau): the lag's response over the first part of the step.
    pub rise_first: T,
    /// 1 - exp(-(1 - f) h / tau): the lag's response over the rest of the step.
    pub rise_second: T,
    /// tau (1 - exp(-f h / tau)) / h: weight of the first part's transient in the mean.
    pub mean_first: T,
    /// tau (1 - exp(-(1 - f) h / tau)) / h: weight of the rest's transient in the mean.
    pub mean_second: T,
    /// No lag and no dead time: the line is the identity.
    pub off: bool,
}

impl<T: Scalar> BrakeCoefficients<T> {
    /// Coefficients for lag `lag` \[s\] (<= 0: none), dead time `dead_time` \[s\] (>= 0) and
    /// step `h` \[s\] (> 0).
    pub fn new(lag: T, dead_time: T, h: f64) -> Self {
        let zero = T::c(0.0);
        let r = dead_time.re() / h;
        let (delay, frac) = if r > 0.0 && r.is_finite() {
            let n = (r + 1e-9).floor();
            let mut f = dead_time * (1.0 / h) - n;
            if f.re() < 0.0 {
                // a whole number of steps up to rounding: f = 0, the derivative kept
                f -= T::c(f.re());
            }
            (n as usize, f)
        } else {
            (0, dead_time * (1.0 / h))
        };
        let has_lag = lag.re() > 0.0;
        let off = !has_lag && dead_time.is_exact_zero();
        let (rise_first, rise_second, mean_first, mean_second) = if has_lag {
            let k = lag.recip() * (-h);
            let rise_first = if frac.is_exact_zero() {
                zero
            } else {
                T::c(1.0) - exp(k * frac)
            };
            let rise_second = T::c(1.0) - exp(k * (T::c(1.0) - frac));
            let l = lag * (1.0 / h);
            (rise_first, rise_second, l * rise_first, l * rise_second)
        } else {
            (zero, zero, zero, zero)
        };
        BrakeCoefficients {
            step: h,
            delay,
            frac,
            has_lag,
            rise_first,
            rise_second,
            mean_first,
            mean_second,
            off,
        }
    }

    /// The coefficients of Vehicle7's parameters `brake_lag`, `brake_dead_time` for step `h`.
    pub fn from_params(p: &Params<T>, h: f64) -> Self {
        BrakeCoefficients::new(p.brake_lag(), p.brake_dead_time(), h)
    }
}

/// The state of the four wheels' brake lines: the pressure at each wheel and the commands on
/// their way (the delay buffer), with the coefficients of one step length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BrakeLine<T> {
    coef: BrakeCoefficients<T>,
    /// Pressure at the wheels at the current time \[bar\].
    pressure: [T; 4],
    /// The last `delay + 1` commands, oldest first.
    history: VecDeque<[T; 4]>,
}

impl<T: Scalar> BrakeLine<T> {
    /// A released line (no pressure, no commands on their way) with coefficients `coef`.
    pub fn new(coef: BrakeCoefficients<T>) -> Self {
        let mut line = BrakeLine {
            coef,
            pressure: [T::c(0.0); 4],
            history: VecDeque::with_capacity(coef.delay + 2),
        };
        line.reset([T::c(0.0); 4]);
        line
    }

    /// A released line with Vehicle7's hydraulics parameters for step `h`.
    pub fn from_params(p: &Params<T>, h: f64) -> Self {
        BrakeLine::new(BrakeCoefficients::from_params(p, h))
    }

    /// A line at pressure `pressure` with the commands `history` (oldest first) issued
    /// before; missing older ones equal the oldest given (or `pressure` if none), extra
    /// older ones are dropped.
    pub fn with_history(coef: BrakeCoefficients<T>, pressure: [T; 4], history: &[[T; 4]]) -> Self {
        let mut line = BrakeLine::new(coef);
        line.pressure = pressure;
        let need = coef.delay + 1;
        let fill = history.first().copied().unwrap_or(pressure);
        line.history.clear();
        let skip = history.len().saturating_sub(need);
        for _ in history.len()..need {
            line.history.push_back(fill);
        }
        line.history.extend(history[skip..].iter().copied());
        line
    }

    /// Steady state at pressure `pressure`: the wheels at it and every command on its way
    /// equal to it.
    pub fn reset(&mut self, pressure: [T; 4]) {
        let pressure = pressure.map(|v| max_c(v, 0.0));
        self.pressure = pressure;
        self.history.clear();
        for _ in 0..=self.coef.delay {
            self.history.push_back(pressure);
        }
    }

    /// The coefficients.
    pub fn coefficients(&self) -> &BrakeCoefficients<T> {
        &self.coef
    }

    /// Whether the line is the identity (no lag, no dead time).
    pub fn is_off(&self) -> bool {
        self.coef.off
    }

    /// The pressure at the wheels now (the end of the last step) \[bar\].
    pub fn pressure(&self) -> [T; 4] {
        self.pressure
    }

    /// The commands on their way, oldest first (`delay + 1` of them).
    pub fn history(&self) -> impl Iterator<Item = &[T; 4]> {
        self.history.iter()
    }

    /// One step with the command `command` \[bar\] held over it: returns the mean pressure at
    /// the wheels over the step (what to drive Vehicle7 with over that step) and advances.
    #[inline]
    pub fn step(&mut self, command: [T; 4]) -> [T; 4] {
        let command = command.map(|v| max_c(v, 0.0));
        let c = &self.coef;
        if c.off {
            self.pressure = command;
            return command;
        }
        self.history.push_back(command);
        let old = self.history.pop_front().unwrap_or(command); // u_(k-n-1)
        let new = self.history.front().copied().unwrap_or(command); // u_(k-n)
        let f = c.frac;
        let mut mean = [T::c(0.0); 4];
        for w in 0..4 {
            let interp = new[w] + f * (old[w] - new[w]);
            if c.has_lag {
                let p = self.pressure[w];
                let pm = p + c.rise_first * (old[w] - p);
                let pn = pm + c.rise_second * (new[w] - pm);
                mean[w] = interp + c.mean_first * (p - old[w]) + c.mean_second * (pm - new[w]);
                self.pressure[w] = pn;
            } else {
                mean[w] = interp;
                self.pressure[w] = new[w];
            }
        }
        mean
    }
}

impl BrakeLine<f64> {
    /// The same line, its pressure and the commands on their way kept, with the
    /// coefficients of `p` for a step of length `h` (a no-op when that is its step already).
    pub fn set_step(&mut self, p: &Params<f64>, h: f64) {
        if (self.coef.step - h).abs() > 1e-12 * h {
            let last: Vec<[f64; 4]> = self.history.iter().copied().collect();
            *self =
                BrakeLine::with_history(BrakeCoefficients::from_params(p, h), self.pressure, &last);
        }
    }
}

/// Vehicle7 over `h` with `line` in front of its brake input (the commands held over `h`):
/// [`crate::substeps`]`(h, max_step)` equal sub-steps, the line stepped on each; with the
/// line off, exactly [`crate::step_substeps`].
pub fn step_substeps_braked(
    p: &Params<f64>,
    x: &State<f64>,
    u: &Input<f64>,
    line: &mut BrakeLine<f64>,
    h: f64,
    max_step: f64,
) -> State<f64> {
    if line.is_off() {
        return crate::step_substeps(p, x, u, h, max_step);
    }
    let n = crate::substeps(h, max_step);
    let dt = h / n as f64;
    line.set_step(p, dt);
    let mut x = *x;
    let mut wheel = *u;
    for _ in 0..n {
        wheel.brake_pressure = line.step(u.brake_pressure);
        x = crate::step(p, &x, &wheel, dt);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_dual::Dual64;

    /// Continuous response to a unit step of the command at t = 0 (line released before).
    fn analytic(t: f64, tau: f64, td: f64) -> f64 {
        if t <= td {
            0.0
        } else if tau > 0.0 {
            1.0 - (-(t - td) / tau).exp()
        } else {
            1.0
        }
    }

    /// Mean of [`analytic`] over [t0, t0 + h].
    fn analytic_mean(t0: f64, h: f64, tau: f64, td: f64) -> f64 {
        let integral = |t: f64| {
            if t <= td {
                0.0
            } else if tau > 0.0 {
                (t - td) - tau * (1.0 - (-(t - td) / tau).exp())
            } else {
                t - td
            }
        };
        (integral(t0 + h) - integral(t0)) / h
    }

    /// Step response: p(t) = 1 - exp(-(t - Td) / tau) at every step end and its exact mean over
    /// every step, for whole and fractional dead times, with and without a lag.
    #[test]
    fn step_response_is_the_continuous_one() {
        let h = 1e-3;
        for &(tau, td) in &[
            (0.03, 0.04),
            (0.03, 0.0123),
            (0.013, 0.0),
            (0.05, 0.0005),
            (0.0, 0.0374),
            (0.0, 0.04),
        ] {
            let mut line = BrakeLine::new(BrakeCoefficients::new(tau, td, h));
            assert!(!line.is_off());
            for k in 0..200 {
                let q = line.step([1.0, 0.0, 2.0, -5.0]);
                let t0 = k as f64 * h;
                let want_p = analytic(t0 + h, tau, td);
                let want_q = analytic_mean(t0, h, tau, td);
                assert!(
                    (line.pressure()[0] - want_p).abs() < 1e-12,
                    "tau {tau} td {td} k {k}: {} vs {want_p}",
                    line.pressure()[0]
                );
                assert!((q[0] - want_q).abs() < 1e-12, "tau {tau} td {td} k {k}");
                assert!((q[2] - 2.0 * want_q).abs() < 1e-12);
                assert_eq!(q[1], 0.0);
                assert_eq!(q[3], 0.0, "negative commands count as 0");
            }
        }
    }

    /// Without lag and dead time the line is the identity, bit for bit (plant7 unchanged).
    #[test]
    fn off_is_the_identity() {
        let mut line = BrakeLine::from_params(&Params::defaults(), 1e-3);
        assert!(line.is_off());
        for k in 0..10 {
            let c = [k as f64 * 1.7, 0.3, 1e-300, 199.9];
            assert_eq!(line.step(c), c);
        }
    }

    /// A line started with a history continues like one that was stepped through it.
    #[test]
    fn history_continues_the_line() {
        let coef = BrakeCoefficients::new(0.02, 0.0072, 1e-3);
        let cmds: Vec<[f64; 4]> = (0..40)
            .map(|k| [(k % 7) as f64 * 10.0, 1.0, 0.0, 3.0])
            .collect();
        let mut a = BrakeLine::new(coef);
        for c in &cmds[..20] {
            a.step(*c);
        }
        let hist: Vec<[f64; 4]> = a.history().copied().collect();
        let mut b = BrakeLine::with_history(coef, a.pressure(), &hist);
        for c in &cmds[20..] {
            assert_eq!(a.step(*c), b.step(*c));
        }
    }

    /// The exact derivatives w.r.t. lag and dead time (dual numbers) against central finite
    /// differences of a loss over a varied command sequence, at fractional dead times.
    #[test]
    fn derivatives_match_finite_differences() {
        let h = 1e-3;
        let cmds: Vec<f64> = (0..150)
            .map(|k| 80.0 * ((k as f64) * 0.07).sin().max(0.0) + (k % 11) as f64)
            .collect();
        let loss = |tau: Dual64, td: Dual64| {
            let mut line = BrakeLine::new(BrakeCoefficients::new(tau, td, h));
            let mut acc = Dual64::from(0.0);
            for (k, &c) in cmds.iter().enumerate() {
                let q = line.step([Dual64::from(c); 4]);
                acc += q[0] * (1.0 + 0.01 * k as f64) + line.pressure()[3] * 0.5;
            }
            acc
        };
        for &(tau, td) in &[(0.03, 0.0403), (0.013, 0.0007), (0.05, 0.0226)] {
            let d_tau = loss(Dual64::new(tau, 1.0), Dual64::from(td)).eps;
            let d_td = loss(Dual64::from(tau), Dual64::new(td, 1.0)).eps;
            let e = 1e-7;
            let fd = |dt: f64, dd: f64| {
                (loss(Dual64::from(tau + dt), Dual64::from(td + dd)).re
                    - loss(Dual64::from(tau - dt), Dual64::from(td - dd)).re)
                    / (2.0 * e)
            };
            let (fd_tau, fd_td) = (fd(e, 0.0), fd(0.0, e));
            assert!(
                (d_tau - fd_tau).abs() <= 1e-5 * fd_tau.abs().max(1.0),
                "d/dlag {d_tau} vs {fd_tau}"
            );
            assert!(
                (d_td - fd_td).abs() <= 1e-5 * fd_td.abs().max(1.0),
                "d/ddead {d_td} vs {fd_td}"
            );
            assert!(d_td.abs() > 1.0 && d_tau.abs() > 1.0);
        }
    }
}
