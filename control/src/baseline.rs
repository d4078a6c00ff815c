//! The baseline ESC: feed-forward + PID yaw-moment control on the yaw-rate error, realised
//! by braking one wheel (the paper's baseline, "a feed-forward (model-based) and
//! feed-backward controller (PID)"; ../shared/REFERENCE-DATA.md, "Baseline ESC").
//!
//! Yaw-moment demand, with e = r_des - r (ISO 8855: positive to the left):
//!
//! M = M_ff + Kp e_db + Ki int(e_db) + Kp Td d(e_db)/dt + K_beta beta_rate
//!
//! - e_db is the error through a dead band: zero inside +-dead_band, continuous outside
//!   (sign(e) (|e| - dead_band)), so the controller leaves normal driving alone;
//! - M_ff = k_ff Iz dr_des/dt: the yaw moment the target's own yaw acceleration needs
//!   (rigid-body yaw, Iz r' = M), used only while the controller is engaged (|e| beyond the
//!   dead band), so ordinary steering never brakes;
//! - the derivative and dr_des/dt pass through first-order filters;
//! - anti-windup: the integral is clamped to +-integral_limit / Ki, does not grow while the
//!   pressure command sits at its limit in the direction of the error (conditional
//!   integration), and decays with a time constant while the error is inside the dead band;
//! - beta_rate = ay / vx - r, the side-slip rate of planar kinematics (ay = vx (beta' + r)
//!   for small beta); its gain is 0 by default (yaw-rate control only).
//!
//! Realisation by one-sided braking (van Zanten, "Bosch ESP Systems: 5 Years of
//! Experience", SAE 2000-01-1633): a brake force F on one side gives the yaw moment
//! F track/2, so F = 2|M|/track, T = F R_w, p = T / K_b with the braked axle's track and
//! brake gain. Braking a left wheel yaws the vehicle left (positive M). Oversteer
//! (|r| > |r_des|): the front wheel on the side of M, which is the outer front wheel; otherwise
//! (understeer) the rear wheel on the side of M, the inner rear wheel. Pressures are limited to
//! [0, max_pressure] bar and in rate. Wheel order FL, FR, RL, RR (CONVENTIONS.md).

use dynamics::{ParameterSet, Params};
use serde::{Deserialize, Serialize};

/// What the baseline knows of the car: the yaw inertia of the feed-forward and the chain from
/// yaw moment to brake pressure (tracks, wheel radius, brake gains). Built from a Vehicle7
/// parameter set, never retyped, so the controller's model is the plant's (or the fitted
/// set's) and cannot drift from it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BrakeModel {
    /// Yaw inertia Iz for the feed-forward [kg m^2].
    pub yaw_inertia: f64,
    /// Front track \[m\].
    pub track_front: f64,
    /// Rear track \[m\].
    pub track_rear: f64,
    /// Wheel radius R_w \[m\].
    pub wheel_radius: f64,
    /// Brake torque per pressure, each front wheel, K_b [N.m/bar].
    pub brake_gain_front: f64,
    /// Brake torque per pressure, each rear wheel, K_b [N.m/bar].
    pub brake_gain_rear: f64,
}

impl BrakeModel {
    /// The numbers of a Vehicle7 parameter vector.
    pub fn from_params(p: &Params<f64>) -> Self {
        BrakeModel {
            yaw_inertia: p.yaw_inertia(),
            track_front: p.track_front(),
            track_rear: p.track_rear(),
            wheel_radius: p.wheel_radius(),
            brake_gain_front: p.brake_gain_front(),
            brake_gain_rear: p.brake_gain_rear(),
        }
    }

    /// The numbers of a parameter set (a file of `dynamics::param_file`, or the defaults).
    pub fn from_set(set: &ParameterSet) -> Self {
        Self::from_params(set.params())
    }

    /// The pressure \[bar\] that gives yaw moment `moment` [N.m] (magnitude) by braking one
    /// wheel of the front (`front`) or rear axle, before limits: p = 2|M|/track R_w / K_b.
    pub fn pressure_for_moment(&self, moment: f64, front: bool) -> f64 {
        let (track, gain) = if front {
            (self.track_front, self.brake_gain_front)
        } else {
            (self.track_rear, self.brake_gain_rear)
        };
        2.0 * moment.abs() / track * self.wheel_radius / gain
    }
}

impl Default for BrakeModel {
    /// The default vehicle of `dynamics` (the plant7 FMU's start values).
    fn default() -> Self {
        Self::from_set(&ParameterSet::bmw_320i())
    }
}

/// Parameters of the baseline ESC: its gains and limits (the car's numbers are a
/// [`BrakeModel`]).
///
/// Defaults: the controller gains, dead band and limits are ours, first guesses sized so
/// that a yaw-rate error of 0.1 rad/s asks for about 1.5 kN.m (about 50 bar at a front
/// wheel of the default vehicle), to be tuned on FMVSS 126 with plant7 (issue 5, item 3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BaselineParams {
    /// Proportional gain Kp [N.m per rad/s] (ours: 15000).
    pub kp: f64,
    /// Integral gain Ki [N.m per rad] (ours: 20000, integral time 0.75 s).
    pub ki: f64,
    /// Derivative time Td \[s\]: Kd = Kp Td (ours: 0.02 s).
    pub derivative_time: f64,
    /// Time constant of the derivative and feed-forward filters \[s\] (ours: 0.02 s).
    pub filter_time: f64,
    /// Feed-forward share k_ff of Iz dr_des/dt \[1\] (ours: 0.5).
    pub feedforward_gain: f64,
    /// Side-slip-rate gain K_beta [N.m per rad/s] (ours: 0, off).
    pub beta_rate_gain: f64,
    /// Dead band on the yaw-rate error [rad/s] (ours: 0.035, 2 deg/s).
    pub dead_band: f64,
    /// Largest |Ki int(e)| [N.m] (ours: 2000).
    pub integral_limit: f64,
    /// Decay time constant of the integral inside the dead band \[s\] (ours: 0.2 s).
    pub integral_decay_time: f64,
    /// No braking below this speed [m/s] (ours: 5 m/s; the target is unreliable near
    /// standstill).
    pub min_speed: f64,
    /// Largest pressure \[bar\] (CONVENTIONS.md: 200).
    pub max_pressure: f64,
    /// Largest pressure rise rate [bar/s] (ours: 1000, of the order an ESC pump builds).
    pub pressure_rise_rate: f64,
    /// Largest pressure fall rate [bar/s] (ours: 2000; releasing is faster than building).
    pub pressure_fall_rate: f64,
}

impl Default for BaselineParams {
    fn default() -> Self {
        BaselineParams {
            kp: 15_000.0,
            ki: 20_000.0,
            derivative_time: 0.02,
            filter_time: 0.02,
            feedforward_gain: 0.5,
            beta_rate_gain: 0.0,
            dead_band: 0.035,
            integral_limit: 2000.0,
            integral_decay_time: 0.2,
            min_speed: 5.0,
            max_pressure: 200.0,
            pressure_rise_rate: 1000.0,
            pressure_fall_rate: 2000.0,
        }
    }
}

/// What the controller reads each step (CONVENTIONS.md names).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct BaselineInput {
    /// Measured yaw rate r [rad/s].
    pub yaw_rate: f64,
    /// Target yaw rate r_des [rad/s].
    pub yaw_rate_target: f64,
    /// Longitudinal speed [m/s].
    pub vx: f64,
    /// Lateral acceleration [m/s^2] (for the side-slip rate).
    pub ay: f64,
}

/// Which wheel the controller brakes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Intervention {
    /// No braking.
    None,
    /// Oversteer: an outer front wheel.
    Oversteer,
    /// Understeer: an inner rear wheel.
    Understeer,
}

/// The baseline controller and its state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Parameters.
    pub params: BaselineParams,
    /// The car's numbers.
    pub vehicle: BrakeModel,
    /// Integral of the dead-banded error \[rad\].
    pub integral: f64,
    /// Filtered derivative of the dead-banded error [rad/s^2].
    pub derivative: f64,
    /// Filtered target yaw acceleration [rad/s^2].
    pub target_rate: f64,
    /// Previous dead-banded error [rad/s].
    pub prev_error: f64,
    /// Previous target [rad/s].
    pub prev_target: f64,
    /// Whether prev_* hold a sample.
    pub primed: bool,
    /// Last yaw-moment demand [N.m].
    pub moment: f64,
    /// Last intervention.
    pub intervention: Intervention,
    /// Pressures after the rate limit, FL, FR, RL, RR \[bar\].
    pub pressure: [f64; 4],
}

impl Baseline {
    /// A controller at rest for the car `vehicle`.
    pub fn new(params: BaselineParams, vehicle: BrakeModel) -> Self {
        Baseline {
            params,
            vehicle,
            integral: 0.0,
            derivative: 0.0,
            target_rate: 0.0,
            prev_error: 0.0,
            prev_target: 0.0,
            primed: false,
            moment: 0.0,
            intervention: Intervention::None,
            pressure: [0.0; 4],
        }
    }

    /// The error through the dead band.
    pub fn dead_band(&self, e: f64) -> f64 {
        e.signum() * (e.abs() - self.params.dead_band).max(0.0)
    }

    /// Advances by `h` \[s\] with `inp` held; returns the pressures FL, FR, RL, RR \[bar\].
    pub fn step(&mut self, inp: &BaselineInput, h: f64) -> [f64; 4] {
        let p = self.params;
        let car = self.vehicle;
        let e = inp.yaw_rate_target - inp.yaw_rate;
        let e_db = self.dead_band(e);
        if !self.primed {
            self.prev_error = e_db;
            self.prev_target = inp.yaw_rate_target;
            self.primed = true;
        }
        // Filtered derivatives (backward difference through a first-order lag, exact
        // discretisation of the lag for a held input).
        let a = if p.filter_time > 0.0 {
            1.0 - (-h / p.filter_time).exp()
        } else {
            1.0
        };
        let raw_d = (e_db - self.prev_error) / h;
        let raw_ff = (inp.yaw_rate_target - self.prev_target) / h;
        self.derivative += a * (raw_d - self.derivative);
        self.target_rate += a * (raw_ff - self.target_rate);
        self.prev_error = e_db;
        self.prev_target = inp.yaw_rate_target;

        let mut command = [0.0; 4];
        let engaged = e_db != 0.0 && inp.vx >= p.min_speed;
        if !engaged {
            self.integral *= if p.integral_decay_time > 0.0 {
                (-h / p.integral_decay_time).exp()
            } else {
                0.0
            };
            if inp.vx < p.min_speed {
                self.integral = 0.0;
            }
            self.moment = 0.0;
            self.intervention = Intervention::None;
        } else {
            let beta_rate = inp.ay / inp.vx.max(p.min_speed) - inp.yaw_rate;
            let without_i = p.feedforward_gain * car.yaw_inertia * self.target_rate
                + p.kp * e_db
                + p.kp * p.derivative_time * self.derivative
                + p.beta_rate_gain * beta_rate;
            let oversteer = inp.yaw_rate.abs() > inp.yaw_rate_target.abs();
            let i_max = if p.ki > 0.0 {
                p.integral_limit / p.ki
            } else {
                0.0
            };
            // Conditional integration: not while the command is saturated in e's direction.
            let trial = without_i + p.ki * self.integral;
            let saturated = car.pressure_for_moment(trial, oversteer) >= p.max_pressure
                && trial.signum() == e_db.signum();
            if !saturated {
                self.integral = (self.integral + e_db * h).clamp(-i_max, i_max);
            }
            let m = without_i + p.ki * self.integral;
            self.moment = m;
            if m != 0.0 {
                let left = m > 0.0;
                let wheel = match (oversteer, left) {
                    (true, true) => 0,   // FL: outer front in a right-hand oversteer
                    (true, false) => 1,  // FR: outer front in a left-hand oversteer
                    (false, true) => 2,  // RL: inner rear in a left-hand understeer
                    (false, false) => 3, // RR: inner rear in a right-hand understeer
                };
                command[wheel] = car.pressure_for_moment(m, oversteer).min(p.max_pressure);
                self.intervention = if oversteer {
                    Intervention::Oversteer
                } else {
                    Intervention::Understeer
                };
            } else {
                self.intervention = Intervention::None;
            }
        }
        let (up, down) = (p.pressure_rise_rate * h, p.pressure_fall_rate * h);
        for (q, c) in self.pressure.iter_mut().zip(command) {
            *q = (*q + (c - *q).clamp(-down, up)).clamp(0.0, p.max_pressure);
        }
        self.pressure
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: f64 = 1e-3;

    fn run(b: &mut Baseline, inp: BaselineInput, secs: f64) -> [f64; 4] {
        let n = (secs / H).round() as usize;
        let mut out = [0.0; 4];
        for _ in 0..n {
            out = b.step(&inp, H);
        }
        out
    }

    fn inp(r: f64, r_des: f64) -> BaselineInput {
        BaselineInput {
            yaw_rate: r,
            yaw_rate_target: r_des,
            vx: 22.0,
            ay: 22.0 * r,
        }
    }

    fn only(p: [f64; 4], wheel: usize) -> bool {
        p.iter()
            .enumerate()
            .all(|(i, &x)| if i == wheel { x > 0.0 } else { x == 0.0 })
    }

    #[test]
    fn oversteer_left_brakes_right_front_with_negative_moment() {
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        let p = run(&mut b, inp(0.5, 0.3), 0.3);
        assert!(b.moment < 0.0);
        assert_eq!(b.intervention, Intervention::Oversteer);
        assert!(only(p, 1), "{p:?}");
    }

    #[test]
    fn oversteer_right_brakes_left_front() {
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        let p = run(&mut b, inp(-0.5, -0.3), 0.3);
        assert!(b.moment > 0.0);
        assert!(only(p, 0), "{p:?}");
    }

    #[test]
    fn understeer_left_brakes_left_rear_with_positive_moment() {
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        let p = run(&mut b, inp(0.2, 0.4), 0.3);
        assert!(b.moment > 0.0);
        assert_eq!(b.intervention, Intervention::Understeer);
        assert!(only(p, 2), "{p:?}");
    }

    #[test]
    fn understeer_right_brakes_right_rear() {
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        let p = run(&mut b, inp(-0.2, -0.4), 0.3);
        assert!(b.moment < 0.0);
        assert!(only(p, 3), "{p:?}");
    }

    #[test]
    fn counter_yaw_after_reversal_brakes_the_front_wheel_toward_the_target() {
        // The target has turned left but the vehicle still yaws right, harder than the
        // target: oversteer, a left yaw moment, the left front (the outer wheel of the
        // vehicle's right-hand yaw).
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        let p = run(&mut b, inp(-0.4, 0.2), 0.3);
        assert!(b.moment > 0.0);
        assert!(only(p, 0), "{p:?}");
    }

    #[test]
    fn dead_band_and_low_speed_leave_the_brakes_alone() {
        let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
        assert_eq!(run(&mut b, inp(0.30, 0.32), 0.5), [0.0; 4]);
        let mut slow = inp(0.5, 0.1);
        slow.vx = 3.0;
        assert_eq!(run(&mut b, slow, 0.5), [0.0; 4]);
        assert_eq!(b.dead_band(0.1), 0.1 - 0.035);
        assert_eq!(b.dead_band(-0.01), 0.0);
    }

    #[test]
    fn moment_to_pressure_conversion() {
        let set = ParameterSet::bmw_320i();
        let v = |n: &str| set.get_by_name(n).unwrap();
        let car = BrakeModel::from_set(&set);
        // 1000 N.m at the front: F = 2000/track N, T = F R_w, p = T / K_b.
        let expect = 2.0 * 1000.0 / v("track_front") * v("wheel_radius") / v("brake_gain_front");
        assert!((car.pressure_for_moment(1000.0, true) - expect).abs() < 1e-12);
        let expect_r = 2.0 * 1000.0 / v("track_rear") * v("wheel_radius") / v("brake_gain_rear");
        assert!((car.pressure_for_moment(-1000.0, false) - expect_r).abs() < 1e-12);
        // Proportional part alone, after the pressure has settled (no I: ki = 0, no D/FF).
        let p = BaselineParams::default();
        let mut b = Baseline::new(
            BaselineParams {
                ki: 0.0,
                derivative_time: 0.0,
                feedforward_gain: 0.0,
                ..p
            },
            car,
        );
        let out = run(&mut b, inp(0.5, 0.3), 0.5);
        let m = 15_000.0 * (0.2 - 0.035);
        assert!((b.moment + m).abs() < 1e-6);
        assert!((out[1] - car.pressure_for_moment(m, true)).abs() < 1e-6);
    }

    #[test]
    fn the_car_comes_from_the_parameter_set() {
        // The default is the vehicle of dynamics (the one plant7 starts with), number for
        // number: no second copy to drift.
        let d = dynamics::Params::defaults();
        let car = BrakeModel::default();
        assert_eq!(car.brake_gain_rear, d.brake_gain_rear());
        assert_eq!(car, BrakeModel::from_params(&d));
        // Another set (as a fitted parameter file gives it) changes the pressures.
        let mut set = ParameterSet::bmw_320i();
        set.set_by_name("brake_gain_rear", 2.0 * d.brake_gain_rear())
            .unwrap();
        set.set_by_name("yaw_inertia", 2000.0).unwrap();
        let other = BrakeModel::from_set(&set);
        assert_eq!(other.yaw_inertia, 2000.0);
        let ratio = car.pressure_for_moment(500.0, false) / other.pressure_for_moment(500.0, false);
        assert!((ratio - 2.0).abs() < 1e-12, "{ratio}");
        // ... through the controller too: understeer brakes the rear at half the pressure.
        let p = BaselineParams {
            ki: 0.0,
            derivative_time: 0.0,
            feedforward_gain: 0.0,
            ..BaselineParams::default()
        };
        let (mut a, mut b) = (Baseline::new(p, car), Baseline::new(p, other));
        let (pa, pb) = (
            run(&mut a, inp(0.2, 0.4), 0.5),
            run(&mut b, inp(0.2, 0.4), 0.5),
        );
        assert!(
            pa[2] > 0.0 && (pa[2] / pb[2] - 2.0).abs() < 1e-9,
            "{pa:?} {pb:?}"
        );
    }

    #[test]
    fn pressure_and_rate_limits() {
        let p = BaselineParams::default();
        let mut b = Baseline::new(p, BrakeModel::default());
        let first = b.step(&inp(2.0, 0.0), H);
        assert!(first[1] <= p.pressure_rise_rate * H + 1e-12);
        let out = run(&mut b, inp(2.0, 0.0), 1.0);
        assert_eq!(out[1], p.max_pressure);
        // Release: falls no faster than the fall rate.
        let before = b.pressure[1];
        let after = b.step(&inp(0.0, 0.0), H)[1];
        assert!(before - after <= p.pressure_fall_rate * H + 1e-9);
        let settled = run(&mut b, inp(0.0, 0.0), 0.5);
        assert_eq!(settled, [0.0; 4]);
    }

    #[test]
    fn integral_does_not_wind_up() {
        let p = BaselineParams::default();
        let mut b = Baseline::new(p, BrakeModel::default());
        run(&mut b, inp(0.0, 0.5), 5.0); // saturated understeer for 5 s
        assert!(p.ki * b.integral.abs() <= p.integral_limit + 1e-9);
        // Inside the dead band the integral decays.
        run(&mut b, inp(0.0, 0.0), 1.0);
        assert!(p.ki * b.integral.abs() < 0.01 * p.integral_limit);
    }
}
