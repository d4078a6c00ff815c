//! The simulator API ([`ReferenceVehicle`]: parameters, state, held input, brake delay line,
//! stepping, outputs, save and restore) and the output record.

use std::cell::RefCell;
use std::collections::VecDeque;

use super::super::params::RefParams;
use super::derived::{kinematic_angles, Derived};
use super::equilibrium::equilibrium_straight;
use super::integrate::{substep_count, substeps, Ab2Memory, Integrator, Known};
use super::rhs::{evaluate_once, Prepared, StateTerms};
use super::state::{idx, same_bits, REF_NX};
use super::MAX_SUBSTEP;
use crate::lanes::L4;
use crate::vehicle::Input;

/// Everything the reference plant reports at a communication point.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RefOutputs {
    /// Longitudinal velocity of the CG [m/s].
    pub vx: f64,
    /// Lateral velocity of the CG [m/s].
    pub vy: f64,
    /// Longitudinal acceleration of the CG, yaw frame (IMU without gravity) [m/s^2].
    pub ax: f64,
    /// Lateral acceleration of the CG [m/s^2].
    pub ay: f64,
    /// Yaw rate [rad/s].
    pub yaw_rate: f64,
    /// Yaw angle \[rad\].
    pub yaw: f64,
    /// Ground-frame x \[m\].
    pub x: f64,
    /// Ground-frame y \[m\].
    pub y: f64,
    /// Side slip angle atan2(vy, vx) \[rad\].
    pub beta: f64,
    /// Roll angle of the sprung mass, left side up positive \[rad\].
    pub roll: f64,
    /// Pitch angle of the sprung mass, nose down positive \[rad\].
    pub pitch: f64,
    /// Roll rate [rad/s].
    pub roll_rate: f64,
    /// Pitch rate [rad/s].
    pub pitch_rate: f64,
    /// Heave of the sprung CG from static \[m\].
    pub heave: f64,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [f64; 4],
    /// Kinematic slip ratio (omega R_e - v_x) / max(|v_x|, v_low) \[1\].
    pub slip_ratio: [f64; 4],
    /// Kinematic slip angle atan(v_y / max(|v_x|, v_low)) \[rad\].
    pub slip_angle: [f64; 4],
    /// Lagged slip ratio the tyre force follows \[1\].
    pub tyre_slip_ratio: [f64; 4],
    /// Lagged slip angle the tyre force follows \[rad\].
    pub tyre_slip_angle: [f64; 4],
    /// Tyre normal loads \[N\].
    pub fz: [f64; 4],
    /// Road-wheel angles [FL, FR] (kinematic + compliance) \[rad\].
    pub road_wheel_angle: [f64; 2],
    /// Wheel brake pressures after dead time and lag \[bar\].
    pub brake_pressure_actual: [f64; 4],
    /// Brake torques [N.m].
    pub brake_torque: [f64; 4],
    /// Tyre longitudinal forces, wheel axes \[N\].
    pub tyre_fx: [f64; 4],
    /// Tyre lateral forces, wheel axes \[N\].
    pub tyre_fy: [f64; 4],
    /// Tyre aligning moments [N.m].
    pub tyre_mz: [f64; 4],
    /// Camber angles, outward positive \[rad\].
    pub camber: [f64; 4],
    /// Suspension compressions from static \[m\].
    pub suspension_compression: [f64; 4],
    /// Effective rolling radii \[m\].
    pub rolling_radius: [f64; 4],
    /// Aerodynamic drag \[N\].
    pub aero_drag: f64,
    /// Aerodynamic lift, front and rear axle \[N\].
    pub aero_lift: [f64; 2],
}

/// The reference vehicle as a simulator: parameters, state, held input, the brake delay
/// line; [`ReferenceVehicle::step`] advances one communication step.
#[derive(Clone, Debug)]
pub struct ReferenceVehicle {
    params: RefParams,
    derived: Derived,
    /// The state vector (see [`idx`]).
    pub state: [f64; REF_NX],
    /// Time of the state \[s\].
    pub time: f64,
    input: Input<f64>,
    /// Brake commands with the time from which each applies, oldest first.
    history: VecDeque<(f64, [f64; 4])>,
    /// Command before the first history entry (the initial command).
    initial_command: [f64; 4],
    /// Integration scheme.
    pub integrator: Integrator,
    /// Largest internal step \[s\].
    pub max_substep: f64,
    /// Multistep memory of [`Integrator::Ab2`].
    pub memory: Option<Ab2Memory>,
    /// The last steering-wheel angle and its kinematic road-wheel angles (derived data).
    kinematic_cache: Option<(f64, [f64; 2])>,
    /// What [`ReferenceVehicle::outputs`] evaluated, left for the next step's first sub-step
    /// (used only while the state has the same bits and the parameters are unchanged; its
    /// derivative only under the same inputs).
    known: RefCell<Option<Known>>,
}

/// What determines a [`ReferenceVehicle`] (its serialised form; derived data is rebuilt).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SavedReference {
    /// Parameter values in table order.
    pub params: Vec<f64>,
    /// State vector.
    pub state: Vec<f64>,
    /// Time \[s\].
    pub time: f64,
    /// Held input in [`crate::vehicle::INPUT_NAMES`] order.
    pub input: Vec<f64>,
    /// Brake delay line: (time, command).
    pub history: Vec<(f64, [f64; 4])>,
    /// Initial brake command.
    pub initial_command: [f64; 4],
    /// Integration scheme.
    pub integrator: Integrator,
    /// Largest internal step \[s\].
    pub max_substep: f64,
    /// Multistep memory: derivative at the start of the last sub-step, and its length.
    pub memory: Option<(Vec<f64>, f64)>,
    /// The delayed brake command of that sub-step (absent: the memory is dropped).
    #[serde(default)]
    pub memory_pressure: Option<[f64; 4]>,
    /// The state that derivative was evaluated at (absent: the memory is dropped).
    #[serde(default)]
    pub memory_state: Option<Vec<f64>>,
    /// The steering changed since that derivative was computed.
    #[serde(default)]
    pub memory_stale: bool,
}

impl ReferenceVehicle {
    /// A vehicle at rest at the origin with parameters `params`.
    pub fn new(params: RefParams) -> Self {
        Self::straight(params, 0.0, 0.0)
    }

    /// A vehicle with parameters `params` running straight at `vx0` [m/s] at time `t0`: what
    /// [`ReferenceVehicle::new`] and then [`ReferenceVehicle::reset_straight`] give, with the
    /// equilibrium solved once instead of twice.
    pub fn straight(params: RefParams, vx0: f64, t0: f64) -> Self {
        let derived = Derived::new(&params);
        let mut v = ReferenceVehicle {
            params,
            derived,
            state: [0.0; REF_NX],
            time: 0.0,
            input: Input::default(),
            history: VecDeque::new(),
            initial_command: [0.0; 4],
            integrator: Integrator::default(),
            max_substep: MAX_SUBSTEP,
            memory: None,
            kinematic_cache: None,
            known: RefCell::new(None),
        };
        v.reset_straight(vx0, t0);
        v
    }

    /// The parameters.
    pub fn params(&self) -> &RefParams {
        &self.params
    }

    /// The derived constants.
    pub fn derived(&self) -> &Derived {
        &self.derived
    }

    /// Replace the parameters (derived constants are rebuilt; the state is kept).
    pub fn set_params(&mut self, params: RefParams) {
        self.params = params;
        self.derived = Derived::new(&self.params);
        self.memory = None;
        self.kinematic_cache = None;
        *self.known.get_mut() = None;
    }

    /// The held input.
    pub fn input(&self) -> &Input<f64> {
        &self.input
    }

    /// Hold input `u` without stepping (the outputs then show its kinematic steer; brake
    /// commands enter the delay line at the next step).
    pub fn hold_input(&mut self, u: &Input<f64>) {
        let old = self.input;
        if let Some(m) = self.memory.as_mut() {
            if old.steering_wheel_angle.to_bits() != u.steering_wheel_angle.to_bits() {
                // steering enters through the road-wheel angles: the derivative is recomputed
                // from the kept state terms at the next step (`substeps_impl`)
                m.stale = true;
            } else {
                // drive torques enter only the spin equations, linearly (dw/dt = (T_d - ...)
                // / J): the memory becomes the derivative under the new torques
                for i in 0..4 {
                    m.f[idx::OMEGA + i] +=
                        (u.drive_torque[i] - old.drive_torque[i]) * self.derived.inv_j;
                }
            }
        }
        self.input = *u;
    }

    /// Straight running at `vx0` [m/s] at time `t0`, in the quasi-static equilibrium of the
    /// vertical, spin and slip states for that speed (aero lift, drag and rolling resistance
    /// included), brakes released, inputs zero.
    pub fn reset_straight(&mut self, vx0: f64, t0: f64) {
        self.input = Input::default();
        self.history.clear();
        self.initial_command = [0.0; 4];
        self.time = t0;
        self.memory = None;
        self.state = equilibrium_straight(&self.params, &self.derived, vx0);
    }

    fn prepared(&self) -> Prepared {
        let u = &self.input;
        let swa = u.steering_wheel_angle;
        Prepared {
            delta_kin: match self.kinematic_cache {
                Some((a, delta)) if a.to_bits() == swa.to_bits() => delta,
                _ => kinematic_angles(&self.params, swa),
            },
            drive: L4::new(u.drive_torque),
            pressure_delayed: L4::default(),
        }
    }

    /// The brake command in force at time `t` after the dead time.
    fn delayed_command(&self, t: f64) -> [f64; 4] {
        let td = t - self.params.brake_dead_time() + 1e-9;
        let mut cmd = self.initial_command;
        for (ti, c) in &self.history {
            if *ti <= td {
                cmd = *c;
            } else {
                break;
            }
        }
        cmd
    }

    /// Advance by `h` \[s\] with input `u` held (sub-steps of at most `max_substep`).
    pub fn step(&mut self, u: &Input<f64>, h: f64) {
        // The inputs jump at communication points (zero-order hold). The AB2 memory (the
        // derivative of the last sub-step) must be that of the current right-hand side: new
        // parameters drop it (the step starts with a Heun sub-step); a new steering angle
        // has it recomputed from its kept state terms; new drive torques and delayed brake
        // commands, which enter linearly and in one equation each, correct it exactly
        // (`hold_input`, `substeps_impl`).
        self.hold_input(u);
        let t0 = self.time;
        self.history
            .push_back((t0, u.brake_pressure.map(|v| v.max(0.0))));
        let n = substep_count(h, self.max_substep);
        let dt = h / n as f64;
        let mut delayed = [L4::default(); 8];
        let pre = self.prepared();
        self.kinematic_cache = Some((u.steering_wheel_angle, pre.delta_kin));
        // the outputs' state terms, if they are of this state (same bits; they depend on
        // nothing else but the parameters, whose change drops them)
        let cache = self.known.borrow();
        let mut known = cache.as_ref().filter(|k| same_bits(&k.x, &self.state));
        let mut k = 0;
        while k < n {
            let m = (n - k).min(delayed.len());
            for (j, slot) in delayed.iter_mut().take(m).enumerate() {
                *slot = L4::new(self.delayed_command(t0 + (k + j) as f64 * dt));
            }
            substeps(
                self.integrator,
                &self.params,
                &self.derived,
                &pre,
                &delayed[..m],
                &mut self.state,
                dt,
                &mut self.memory,
                known.take(),
            );
            k += m;
        }
        self.time = t0 + h;
        // forget commands that can no longer be in force
        let keep_after = self.time - self.params.brake_dead_time() - 1e-9;
        while self.history.len() > 1 && self.history[1].0 <= keep_after {
            let (_, c) = self.history.pop_front().unwrap_or_default();
            self.initial_command = c;
        }
    }

    /// The outputs at the current state and held input.
    pub fn outputs(&self) -> RefOutputs {
        let mut out = RefOutputs::default();
        self.outputs_into(&mut out);
        out
    }

    /// [`ReferenceVehicle::outputs`] written to `out` (no copy of the record).
    pub fn outputs_into(&self, out: &mut RefOutputs) {
        let mut pre = self.prepared();
        pre.pressure_delayed = L4::new(self.delayed_command(self.time));
        let s = &self.state;
        // the next step's first sub-step starts from this state: it needs only the rest
        let mut known = self.known.borrow_mut();
        let k = known.get_or_insert_with(|| Known {
            x: [0.0; REF_NX],
            terms: StateTerms::default(),
            pre: Prepared::default(),
            f: [0.0; REF_NX],
        });
        k.x = *s;
        k.pre = pre;
        k.f = evaluate_once(
            &self.params,
            &self.derived,
            &pre,
            s,
            Some(out),
            Some(&mut k.terms),
        );
    }

    /// The serialisable form.
    pub fn save(&self) -> SavedReference {
        SavedReference {
            params: self.params.v.to_vec(),
            state: self.state.to_vec(),
            time: self.time,
            input: self.input.to_array().to_vec(),
            history: self.history.iter().copied().collect(),
            initial_command: self.initial_command,
            integrator: self.integrator,
            max_substep: self.max_substep,
            memory: self.memory.map(|m| (m.f.to_vec(), m.h)),
            memory_pressure: self.memory.map(|m| m.pressure.to_array()),
            memory_state: self.memory.map(|m| m.x.to_vec()),
            memory_stale: self.memory.is_some_and(|m| m.stale),
        }
    }

    /// Rebuild from [`ReferenceVehicle::save`]'s output (missing entries keep defaults).
    pub fn restore(s: &SavedReference) -> Self {
        let mut params = RefParams::escort();
        for (d, v) in params.v.iter_mut().zip(&s.params) {
            *d = *v;
        }
        let mut v = ReferenceVehicle::new(params);
        for (d, x) in v.state.iter_mut().zip(&s.state) {
            *d = *x;
        }
        v.time = s.time;
        let mut u = [0.0; crate::vehicle::NU];
        for (d, x) in u.iter_mut().zip(&s.input) {
            *d = *x;
        }
        v.input = Input::from_array(&u);
        v.history = s.history.iter().copied().collect();
        v.initial_command = s.initial_command;
        v.integrator = s.integrator;
        v.max_substep = s.max_substep;
        // the memory's parts must all be there (and the right size), or it is dropped
        v.memory = (|| {
            let (f, h) = s.memory.as_ref()?;
            Some(Ab2Memory {
                f: f.as_slice().try_into().ok()?,
                h: *h,
                x: s.memory_state.as_ref()?.as_slice().try_into().ok()?,
                pressure: L4::new(s.memory_pressure?),
                terms: StateTerms::default(),
                has_terms: false,
                stale: s.memory_stale,
            })
        })();
        v
    }
}
