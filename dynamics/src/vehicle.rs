//! Vehicle7: the 7-DOF double-track model (body vx, vy, yaw rate + four wheel spins, plus the
//! pose, the six load-transfer filter states and the four lagged slip angles), composed of
//! the subsystem modules in one data flow per evaluation: steering -> loads -> slips -> tyres
//! -> wheels -> aero -> body.
//!
//! # Roll mode of the lateral load transfer
//!
//! The lateral load transfer follows the body roll, and a car's roll mode is an underdamped
//! oscillator (the reference plant's: about 1.3 Hz, damping ratio 0.28), which a first-order
//! lag cannot overshoot. With `roll_frequency` f > 0 the filtered lateral acceleration
//! `ay_load` is the normalised roll angle of a spring-damper body instead: with w = 2 pi f and
//! zeta = `roll_damping`, d^2 ay_load/dt^2 = w^2 (ay - ay_load) - 2 zeta w d ay_load/dt
//! (state `ay_load_rate` = d ay_load/dt), and the loads see the moment of springs *and*
//! dampers, ay_load + (2 zeta / w) ay_load_rate (K phi + C dphi/dt over the roll stiffness);
//! in steady state both are ay, as before. With f = 0 (the default) the lateral transfer
//! is the first-order lag of `load_transfer_lag` and `ay_load_rate` is unused and constant:
//! the model is exactly the one without the roll mode.
//!
//! # Pitch mode of the longitudinal load transfer
//!
//! The same for the longitudinal transfer and the body pitch: with `pitch_frequency` f > 0,
//! w = 2 pi f and zeta = `pitch_damping`, d^2 ax_load/dt^2 = w^2 (ax - ax_load) - 2 zeta w
//! d ax_load/dt (state `ax_load_rate`, after the roll mode's), and the loads see
//! ax_load + (2 zeta / w) ax_load_rate. With f = 0 (the default) `ax_load` is the first-order
//! lag of `load_transfer_lag` and `ax_load_rate` is unused and constant.
//!
//! # Heave mode of the total vertical load
//!
//! The loads of a rigid body always sum to m g; a sprung body bounces when it pitches and
//! rolls (the springs are not symmetric about the pitch axis, the lateral forces jack it up),
//! and while it accelerates vertically the wheels carry more or less (the reference plant's
//! total load swings by +-700 N around a braking in a turn). With `heave_frequency` f > 0 the
//! states `heave` (h) and `heave_rate` follow d^2 h/dt^2 = w^2 (h* - h) - 2 zeta w dh/dt,
//! w = 2 pi f, zeta = `heave_damping`, towards the quasi-static heave
//! h* = `heave_pitch_gain` ax_load + `heave_roll_gain` ay_load^2 (driven by the load filters:
//! the body's pitch and roll displacements), and the total load changes by m d^2 h/dt^2,
//! shared by the axles as the weight is. In steady state it is 0. With f = 0 (the default)
//! both states are unused and constant.
//!
//! # Tyre lateral relaxation
//!
//! A tyre builds up side force over a rolling distance, not at once (Pacejka 2006, sect. 7.2;
//! the reference plant's PAC2002 tyres have it). Per tyre the state `tan_slip_angle` is the
//! lagged tan(slip angle) a' that the Magic Formula sees, with
//! sigma d(tan a')/dt = v_y,w - d tan a', d = the slip denominator (|v_x,w| held above
//! `slip_v_low`, [`crate::wheel::slip_denominator`], as the reference holds it), sigma the
//! axle's `relaxation_length_front` / `_rear`. In steady state tan a' = v_y,w / d, the
//! quasi-static slip; at speed v the side force lags the kinematic slip by sigma / v (0.5 m at
//! 20 m/s: 25 ms). An axle with sigma = 0 (the default) uses the quasi-static slip, and its
//! two states are unused and constant: the model is then exactly the one without relaxation
//! (and its derivative w.r.t. that length is 0, so a calibration must start it above 0).
//! Explicit steps need h v / sigma below about 2 (Heun): sigma above 2 cm at 1 ms and 40 m/s.
//! The `slip_angle` outputs stay the kinematic slip angles (as the reference's `slip_angle`).
//!
//! Everything is generic over [`Scalar`]; [`step`] is one fixed step of Heun's 2nd-order
//! Runge-Kutta scheme (or classical RK4 with [`step_with`]) with the input held over the step
//! (zero-order hold, as an FMI master provides it).

use crate::aero::{aero_forces, AeroForces};
use crate::body::{body_rates, wheel_positions};
use crate::load_transfer::{normal_loads, normal_loads_heaved};
use num_dual::{Dual64, DualNum};

use crate::params::Params;
use crate::scalar::{max_c, sin_cos, smooth_sign, Scalar};
use crate::steering::{compliance_angle, kinematic_angles};
use crate::tyre::four::{local_jets4, LocalJet};
use crate::tyre::{cornering_stiffness, pneumatic_trail, TyreForces, TyreModel};
use crate::wheel::{brake_torques, slip_denominator, slips, spin_acceleration};
use crate::GRAVITY;

/// Number of state variables.
pub const NX: usize = 20;

/// Index of the roll-mode state (`ay_load_rate`) in [`STATE_NAMES`].
pub const ROLL_RATE: usize = 12;
/// Index of the pitch-mode state (`ax_load_rate`) in [`STATE_NAMES`].
pub const PITCH_RATE: usize = 13;
/// Index of the heave-mode states (`heave`, then `heave_rate`) in [`STATE_NAMES`].
pub const HEAVE: usize = 14;
/// Index of the first lagged slip state (`tan_slip_angle_fl`) in [`STATE_NAMES`].
pub const LAGGED_SLIP: usize = 16;
/// Number of load-transfer filter states ([`load_filters`]: ax_load, ay_load, ay_load_rate,
/// ax_load_rate, heave, heave_rate).
pub const N_LOAD_FILTERS: usize = 6;
/// Number of input variables.
pub const NU: usize = 9;

/// Names of the state vector entries, in [`State::to_array`] order.
pub const STATE_NAMES: [&str; NX] = [
    "vx",
    "vy",
    "yaw_rate",
    "x",
    "y",
    "yaw",
    "wheel_speed_fl",
    "wheel_speed_fr",
    "wheel_speed_rl",
    "wheel_speed_rr",
    "ax_load",
    "ay_load",
    "ay_load_rate",
    "ax_load_rate",
    "heave",
    "heave_rate",
    "tan_slip_angle_fl",
    "tan_slip_angle_fr",
    "tan_slip_angle_rl",
    "tan_slip_angle_rr",
];

/// Names of the input vector entries, in [`Input::to_array`] order (CONVENTIONS.md names).
pub const INPUT_NAMES: [&str; NU] = [
    "steering_wheel_angle",
    "brake_pressure_fl",
    "brake_pressure_fr",
    "brake_pressure_rl",
    "brake_pressure_rr",
    "drive_torque_fl",
    "drive_torque_fr",
    "drive_torque_rl",
    "drive_torque_rr",
];

/// The integrated state: observable body and wheel states, the pose, the internal
/// load-transfer filter states (with the roll mode's rate) and the lagged slip angles. Wheel
/// order FL, FR, RL, RR; ISO 8855 axes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<T> {
    /// Longitudinal velocity of the CG, body axes [m/s].
    pub vx: T,
    /// Lateral velocity of the CG, body axes [m/s].
    pub vy: T,
    /// Yaw rate [rad/s].
    pub yaw_rate: T,
    /// Ground-frame x position of the CG \[m\].
    pub x: T,
    /// Ground-frame y position of the CG \[m\].
    pub y: T,
    /// Yaw angle \[rad\].
    pub yaw: T,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [T; 4],
    /// Filtered longitudinal acceleration that drives the load transfer [m/s^2].
    pub ax_load: T,
    /// Filtered lateral acceleration that drives the load transfer [m/s^2].
    pub ay_load: T,
    /// d ay_load / dt of the roll mode (unused and constant when `roll_frequency` is 0)
    /// [m/s^3].
    pub ay_load_rate: T,
    /// d ax_load / dt of the pitch mode (unused and constant when `pitch_frequency` is 0)
    /// [m/s^3].
    pub ax_load_rate: T,
    /// The heave mode's body height change (unused and constant when `heave_frequency` is 0)
    /// \[m\].
    pub heave: T,
    /// d heave / dt [m/s].
    pub heave_rate: T,
    /// Lagged tan(slip angle) each tyre sees (tyre lateral relaxation; unused and constant on
    /// an axle whose relaxation length is 0) \[1\].
    pub tan_slip_angle: [T; 4],
}

impl<T: Copy> State<T> {
    /// The state as a vector in [`STATE_NAMES`] order.
    #[inline(always)]
    pub fn to_array(&self) -> [T; NX] {
        let w = self.wheel_speed;
        let a = self.tan_slip_angle;
        [
            self.vx,
            self.vy,
            self.yaw_rate,
            self.x,
            self.y,
            self.yaw,
            w[0],
            w[1],
            w[2],
            w[3],
            self.ax_load,
            self.ay_load,
            self.ay_load_rate,
            self.ax_load_rate,
            self.heave,
            self.heave_rate,
            a[0],
            a[1],
            a[2],
            a[3],
        ]
    }

    /// The state from a vector in [`STATE_NAMES`] order.
    #[inline(always)]
    pub fn from_array(a: &[T; NX]) -> Self {
        State {
            vx: a[0],
            vy: a[1],
            yaw_rate: a[2],
            x: a[3],
            y: a[4],
            yaw: a[5],
            wheel_speed: [a[6], a[7], a[8], a[9]],
            ax_load: a[10],
            ay_load: a[11],
            ay_load_rate: a[12],
            ax_load_rate: a[13],
            heave: a[14],
            heave_rate: a[15],
            tan_slip_angle: [a[16], a[17], a[18], a[19]],
        }
    }
}

impl<T: Scalar> State<T> {
    /// Straight driving at `vx` [m/s], wheels free rolling, at the origin.
    pub fn straight(p: &Params<T>, vx: f64) -> Self {
        let w = T::c(vx) * p.wheel_radius().recip();
        State {
            vx: T::c(vx),
            vy: T::c(0.0),
            yaw_rate: T::c(0.0),
            x: T::c(0.0),
            y: T::c(0.0),
            yaw: T::c(0.0),
            wheel_speed: [w; 4],
            ax_load: T::c(0.0),
            ay_load: T::c(0.0),
            ay_load_rate: T::c(0.0),
            tan_slip_angle: [T::c(0.0); 4],
            ax_load_rate: T::c(0.0),
            heave: T::c(0.0),
            heave_rate: T::c(0.0),
        }
    }

    /// Cast to another scalar (real parts only).
    pub fn re(&self) -> State<f64> {
        State::from_array(&self.to_array().map(|v| v.re()))
    }
}

/// The inputs, held constant over a step. Brake pressures in bar (CONVENTIONS.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Input<T> {
    /// Steering-wheel angle \[rad\] (positive: left).
    pub steering_wheel_angle: T,
    /// Wheel brake pressures \[bar\] (negative values count as 0).
    pub brake_pressure: [T; 4],
    /// Wheel drive torques [N.m].
    pub drive_torque: [T; 4],
}

impl<T: Copy> Input<T> {
    /// The input as a vector in [`INPUT_NAMES`] order.
    pub fn to_array(&self) -> [T; NU] {
        let b = self.brake_pressure;
        let d = self.drive_torque;
        [
            self.steering_wheel_angle,
            b[0],
            b[1],
            b[2],
            b[3],
            d[0],
            d[1],
            d[2],
            d[3],
        ]
    }

    /// The input from a vector in [`INPUT_NAMES`] order.
    pub fn from_array(a: &[T; NU]) -> Self {
        Input {
            steering_wheel_angle: a[0],
            brake_pressure: [a[1], a[2], a[3], a[4]],
            drive_torque: [a[5], a[6], a[7], a[8]],
        }
    }
}

impl<T: Scalar> Input<T> {
    /// Steering only, no brakes, no drive.
    pub fn steer(steering_wheel_angle: f64) -> Self {
        Input {
            steering_wheel_angle: T::c(steering_wheel_angle),
            brake_pressure: [T::c(0.0); 4],
            drive_torque: [T::c(0.0); 4],
        }
    }
}

impl Default for Input<f64> {
    fn default() -> Self {
        Input::steer(0.0)
    }
}

/// Everything one evaluation of the model knows: the augmented state z of the paper and the
/// plant outputs of CONVENTIONS.md. Tyre forces are in wheel axes; wheel order FL, FR, RL, RR.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs<T> {
    /// Longitudinal velocity [m/s].
    pub vx: T,
    /// Lateral velocity [m/s].
    pub vy: T,
    /// Longitudinal specific force at the CG, as an IMU reads it (dvx/dt - vy r) [m/s^2].
    pub ax: T,
    /// Lateral specific force at the CG, as an IMU reads it (dvy/dt + vx r) [m/s^2].
    pub ay: T,
    /// Yaw rate [rad/s].
    pub yaw_rate: T,
    /// Yaw angle \[rad\].
    pub yaw: T,
    /// Ground-frame x \[m\].
    pub x: T,
    /// Ground-frame y \[m\].
    pub y: T,
    /// Side slip angle atan2(vy, vx) \[rad\].
    pub beta: T,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [T; 4],
    /// Longitudinal slip ratios (braking negative) \[1\].
    pub slip_ratio: [T; 4],
    /// Slip angles, ISO: atan(v_y / |v_x|) of the contact point in wheel axes \[rad\]
    /// (a positive slip angle produces a negative lateral force).
    pub slip_angle: [T; 4],
    /// Normal loads \[N\].
    pub fz: [T; 4],
    /// Road-wheel angles of the front wheels [FL, FR] \[rad\].
    pub road_wheel_angle: [T; 2],
    /// Brake pressure at the wheel \[bar\] (the command: this model has no hydraulics).
    pub brake_pressure_actual: [T; 4],
    /// Brake torques [N.m].
    pub brake_torque: [T; 4],
    /// Tyre longitudinal forces, wheel axes \[N\].
    pub tyre_fx: [T; 4],
    /// Tyre lateral forces, wheel axes \[N\].
    pub tyre_fy: [T; 4],
    /// Tyre aligning moments [N.m].
    pub tyre_mz: [T; 4],
    /// Aerodynamic force along body x \[N\].
    pub aero_fx: T,
    /// Aerodynamic force along body y \[N\].
    pub aero_fy: T,
    /// Aerodynamic yaw moment [N.m].
    pub aero_mz: T,
    /// Total yaw moment about the CG (tyres + aero) [N.m].
    pub yaw_moment: T,
    /// Filtered longitudinal acceleration driving load transfer [m/s^2].
    pub ax_load: T,
    /// Filtered lateral acceleration driving load transfer [m/s^2].
    pub ay_load: T,
}

/// Per-step quantities that depend only on parameters and inputs.
struct Prepared<T> {
    pos: [(T, T); 4],
    delta_kin: [T; 2],
    /// (sin, cos) of the kinematic road-wheel angles when there is no compliance steer
    /// (then the angles are constant over the step).
    trig_kin: Option<[(T, T); 2]>,
    /// Front-axle share of the lateral force, m lr / L, for the compliance estimate.
    front_mass: T,
    brake: [T; 4],
    drive: [T; 4],
    inv_tau: T,
    /// The roll mode (w^2, 2 zeta w, 2 zeta / w); `None` when `roll_frequency` is 0 (the
    /// first-order lag `inv_tau` drives the lateral transfer).
    roll: Option<(T, T, T)>,
    /// The pitch mode (w^2, 2 zeta w, 2 zeta / w); `None` when `pitch_frequency` is 0 (the
    /// first-order lag `inv_tau` drives the longitudinal transfer).
    pitch: Option<(T, T, T)>,
    /// The heave mode; `None` when `heave_frequency` is 0.
    heave: Option<HeaveMode<T>>,
    tyre: TyreModel<T>,
    /// 1 / relaxation length of the front and rear tyres; `None` where it is 0 (quasi-static).
    inv_sigma: [Option<T>; 2],
}

/// The roll mode's coefficients (w^2, 2 zeta w, 2 zeta / w), w = 2 pi `roll_frequency`;
/// `None` when the frequency is 0 (switched off whatever its derivative parts, as the
/// relaxation lengths are).
#[inline(always)]
fn roll_mode<T: Scalar>(p: &Params<T>) -> Option<(T, T, T)> {
    second_order(p.roll_frequency(), p.roll_damping())
}

/// (w^2, 2 zeta w, 2 zeta / w) of a mode of frequency `f` \[Hz\] (w = 2 pi f) and damping
/// ratio `zeta`; `None` when `f` is 0.
#[inline(always)]
fn second_order<T: Scalar>(f: T, zeta: T) -> Option<(T, T, T)> {
    (f.re() != 0.0).then(|| {
        let w = f * std::f64::consts::TAU;
        let zw = zeta * w * 2.0;
        (w * w, zw, zeta * 2.0 * w.recip())
    })
}

/// The pitch mode's coefficients (w^2, 2 zeta w, 2 zeta / w), w = 2 pi `pitch_frequency`;
/// `None` when the frequency is 0 (as [`roll_mode`]).
#[inline(always)]
fn pitch_mode<T: Scalar>(p: &Params<T>) -> Option<(T, T, T)> {
    second_order(p.pitch_frequency(), p.pitch_damping())
}

/// The heave mode's coefficients: w^2 and 2 zeta w (w = 2 pi `heave_frequency`), the
/// quasi-static heave's gains on ax_load and ay_load^2, and the mass that turns its
/// acceleration into load.
#[derive(Clone, Copy, Debug)]
struct HeaveMode<T> {
    w2: T,
    zw: T,
    pitch_gain: T,
    roll_gain: T,
    mass: T,
}

/// The heave mode of `p`; `None` when the frequency is 0 (as [`roll_mode`]).
#[inline(always)]
fn heave_mode<T: Scalar>(p: &Params<T>) -> Option<HeaveMode<T>> {
    second_order(p.heave_frequency(), p.heave_damping()).map(|(w2, zw, _)| HeaveMode {
        w2,
        zw,
        pitch_gain: p.heave_pitch_gain(),
        roll_gain: p.heave_roll_gain(),
        mass: p.mass(),
    })
}

impl<T: Scalar> HeaveMode<T> {
    /// The quasi-static heave h* = pitch_gain ax_load + roll_gain ay_load^2 \[m\].
    #[inline(always)]
    fn target(&self, ax_load: T, ay_load: T) -> T {
        ax_load * self.pitch_gain + ay_load * ay_load * self.roll_gain
    }
}

/// The heave acceleration d heave_rate / dt = w^2 (h* - heave) - 2 zeta w heave_rate towards
/// the quasi-static heave h* ([`HeaveMode::target`]) [m/s^2].
#[inline(always)]
fn heave_acceleration<T: Scalar>(h: &HeaveMode<T>, ax_load: T, ay_load: T, heave: T, rate: T) -> T {
    (h.target(ax_load, ay_load) - heave) * h.w2 - rate * h.zw
}

#[inline(always)]
fn prepare<T: Scalar>(p: &Params<T>, u: &Input<T>) -> Prepared<T> {
    let delta_kin = kinematic_angles(p, u.steering_wheel_angle);
    let trig_kin = if p.steering_compliance().is_exact_zero() {
        Some([sin_cos(delta_kin[0]), sin_cos(delta_kin[1])])
    } else {
        None
    };
    Prepared {
        pos: wheel_positions(p),
        delta_kin,
        trig_kin,
        front_mass: p.mass() * p.lr() * (p.lf() + p.lr()).recip(),
        brake: brake_torques(p, &u.brake_pressure),
        drive: u.drive_torque,
        inv_tau: p.load_transfer_lag().recip(),
        roll: roll_mode(p),
        pitch: pitch_mode(p),
        heave: heave_mode(p),
        tyre: TyreModel::new(p),
        // a length of 0 switches the lag off whatever its derivative parts (the derivative
        // w.r.t. it is then 0: the model without relaxation does not depend on it)
        inv_sigma: [p.relaxation_length_front(), p.relaxation_length_rear()]
            .map(|s| (s.re() != 0.0).then(|| s.recip())),
    }
}

/// One evaluation: derivative and all intermediate quantities.
struct Eval<T> {
    dx: [T; NX],
    delta: [T; 2],
    fz: [T; 4],
    kappa: [T; 4],
    /// Kinematic (quasi-static) tan(slip angle).
    tan_alpha: [T; 4],
    tyre: [TyreForces<T>; 4],
    aero: AeroForces<T>,
    ax: T,
    ay: T,
    yaw_moment: T,
}

/// The tyre formula's inputs at one evaluation (and what the rest of it needs from their
/// computation).
#[derive(Clone, Copy)]
struct TyreInputs<T> {
    delta: [T; 2],
    trig: [(T, T); 2],
    fz: [T; 4],
    kappa: [T; 4],
    /// Kinematic (quasi-static) tan(slip angle).
    tan_alpha: [T; 4],
    /// The tan(slip angle) the formula sees (the lagged one on a relaxed axle).
    tan_tyre: [T; 4],
    /// d(lagged slip)/dt.
    dlag: [T; 4],
    /// Longitudinal wheel-frame speeds.
    vxw: [T; 4],
    /// The heave mode's acceleration d heave_rate / dt (0 without the mode) [m/s^2].
    heave_acc: T,
}

#[inline(always)]
fn tyre_inputs<T: Scalar>(p: &Params<T>, pre: &Prepared<T>, s: &[T; NX]) -> TyreInputs<T> {
    let (vx, vy, r) = (s[0], s[1], s[2]);
    let ay_load = s[11];

    // steering
    let (delta, trig) = match pre.trig_kin {
        Some(t) => (pre.delta_kin, t),
        None => {
            let dc = compliance_angle(p, pre.front_mass * ay_load);
            let d = [pre.delta_kin[0] + dc, pre.delta_kin[1] + dc];
            (d, [sin_cos(d[0]), sin_cos(d[1])])
        }
    };

    // load transfer (through the roll mode's springs and dampers when it is on)
    let ay_roll = match pre.roll {
        None => ay_load,
        Some((_, _, c)) => ay_load + s[ROLL_RATE] * c,
    };
    let ax_pitch = match pre.pitch {
        None => s[10],
        Some((_, _, c)) => s[10] + s[PITCH_RATE] * c,
    };
    // the heave: the body's vertical acceleration times the mass on the wheels
    let (fz, heave_acc) = match &pre.heave {
        None => (normal_loads(p, ax_pitch, ay_roll), T::c(0.0)),
        Some(h) => {
            let acc = heave_acceleration(h, s[10], ay_load, s[HEAVE], s[HEAVE + 1]);
            (
                normal_loads_heaved(p, ax_pitch, ay_roll, Some(h.mass * acc)),
                acc,
            )
        }
    };

    // slips
    let zero = T::c(0.0);
    let mut kappa = [zero; 4];
    let mut tan_alpha = [zero; 4];
    let mut tan_tyre = [zero; 4];
    let mut dlag = [zero; 4];
    let mut vxws = [zero; 4];
    for i in 0..4 {
        let (px, py) = pre.pos[i];
        let vxc = vx - r * py;
        let vyc = vy + r * px;
        let (vxw, vyw) = if i < 2 {
            let (sd, cd) = trig[i];
            (vxc * cd + vyc * sd, vyc * cd - vxc * sd)
        } else {
            (vxc, vyc)
        };
        vxws[i] = vxw;
        (kappa[i], tan_alpha[i]) = slips(p, s[6 + i], vxw, vyw);
        tan_tyre[i] = match pre.inv_sigma[i / 2] {
            None => tan_alpha[i],
            Some(inv_sigma) => {
                let lagged = s[LAGGED_SLIP + i];
                dlag[i] = (vyw - slip_denominator(p, vxw) * lagged) * inv_sigma;
                lagged
            }
        };
    }
    TyreInputs {
        delta,
        trig,
        fz,
        kappa,
        tan_alpha,
        tan_tyre,
        dlag,
        vxw: vxws,
        heave_acc,
    }
}

#[inline(always)]
fn evaluate<T: Scalar>(p: &Params<T>, pre: &Prepared<T>, s: &[T; NX]) -> Eval<T> {
    evaluate_parts(p, pre, s).0
}

/// [`evaluate`], with the tyre formula's inputs and, when the formula took its chain-rule
/// path, its local jets ([`TyreModel::forces4_jets`]).
#[inline(always)]
fn evaluate_parts<T: Scalar>(
    p: &Params<T>,
    pre: &Prepared<T>,
    s: &[T; NX],
) -> (Eval<T>, TyreInputs<T>, Option<[LocalJet; 4]>) {
    let (vx, vy, r, yaw) = (s[0], s[1], s[2], s[5]);
    let (ax_load, ay_load) = (s[10], s[11]);
    let inputs = tyre_inputs(p, pre, s);
    let TyreInputs {
        delta,
        trig,
        fz,
        kappa,
        tan_alpha,
        tan_tyre,
        dlag,
        heave_acc,
        ..
    } = inputs;
    let zero = T::c(0.0);
    let mut fxb = [zero; 4];
    let mut fyb = [zero; 4];
    let mut mzb = [zero; 4];
    let mut domega = [zero; 4];
    // the four tyres in one (SIMD) evaluation of the formula
    let (tyre, jets) = pre.tyre.forces4_jets(fz, tan_tyre, kappa);
    for i in 0..4 {
        let (px, py) = pre.pos[i];
        let f = tyre[i];
        let (bx, by) = if i < 2 {
            let (sd, cd) = trig[i];
            (f.fx * cd - f.fy * sd, f.fx * sd + f.fy * cd)
        } else {
            (f.fx, f.fy)
        };
        fxb[i] = bx;
        fyb[i] = by;
        mzb[i] = px * by - py * bx + f.mz;
        domega[i] = spin_acceleration(p, s[6 + i], f.fx, fz[i], pre.brake[i], pre.drive[i]);
    }

    // aero and body; sums pair left and right so the model is exactly mirror symmetric
    let aero = aero_forces(p, vx, vy);
    let sfx = (fxb[0] + fxb[1]) + (fxb[2] + fxb[3]) + aero.fx;
    let sfy = (fyb[0] + fyb[1]) + (fyb[2] + fyb[3]) + aero.fy;
    let smz = (mzb[0] + mzb[1]) + (mzb[2] + mzb[3]) + aero.mz;
    let b = body_rates(p, vx, vy, r, yaw, sfx, sfy, smz);
    let (day_load, droll) = match pre.roll {
        None => ((b.ay - ay_load) * pre.inv_tau, zero),
        Some((w2, zw, _)) => {
            let rate = s[ROLL_RATE];
            (rate, (b.ay - ay_load) * w2 - rate * zw)
        }
    };
    let (dax_load, dpitch) = match pre.pitch {
        None => ((b.ax - ax_load) * pre.inv_tau, zero),
        Some((w2, zw, _)) => {
            let rate = s[PITCH_RATE];
            (rate, (b.ax - ax_load) * w2 - rate * zw)
        }
    };

    let dx = [
        b.dvx,
        b.dvy,
        b.dr,
        b.dx,
        b.dy,
        r,
        domega[0],
        domega[1],
        domega[2],
        domega[3],
        dax_load,
        day_load,
        droll,
        dpitch,
        if pre.heave.is_some() {
            s[HEAVE + 1]
        } else {
            zero
        },
        heave_acc,
        dlag[0],
        dlag[1],
        dlag[2],
        dlag[3],
    ];
    let eval = Eval {
        dx,
        delta,
        fz,
        kappa,
        tan_alpha,
        tyre,
        aero,
        ax: b.ax,
        ay: b.ay,
        yaw_moment: smz,
    };
    (eval, inputs, jets)
}

/// Time derivative of the state (the model's ODE right-hand side) for input `u`.
pub fn derivative<T: Scalar>(p: &Params<T>, x: &State<T>, u: &Input<T>) -> [T; NX] {
    let pre = prepare(p, u);
    evaluate(p, &pre, &x.to_array()).dx
}

/// The right-hand side for one input held (what [`derivative`] computes from the parameters
/// and the input alone, once): for evaluations at several states with the same input, e.g.
/// the stages of one step.
pub struct Rhs<T>(Prepared<T>);

impl<T: Scalar> Rhs<T> {
    /// For parameters `p` and input `u`.
    pub fn new(p: &Params<T>, u: &Input<T>) -> Self {
        Rhs(prepare(p, u))
    }

    /// [`derivative`] at state `s` (array order of [`State::to_array`]) with the parameters
    /// this was made for.
    pub fn derivative(&self, p: &Params<T>, s: &[T; NX]) -> [T; NX] {
        evaluate(p, &self.0, s).dx
    }

    /// [`step_with`] from `x` over `h` \[s\] with the parameters and the input this was made
    /// for (the same numbers, without preparing the input's part again).
    pub fn step(&self, method: Integrator, p: &Params<T>, x: &State<T>, h: f64) -> State<T> {
        step_prepared(method, p, &self.0, x, h)
    }
}

impl<T: Scalar> Rhs<T> {
    /// [`Rhs::derivative`] at state `s`, and the real parts of its tyre data that the
    /// columns of [`Rhs::<f64>::state_columns`] need (`re`: the same right-hand side in
    /// `f64`, whose tyre constants give the jets when the formula did not evaluate them).
    pub(crate) fn derivative_tyres(
        &self,
        p: &Params<T>,
        s: &[T; NX],
        re: &Rhs<f64>,
    ) -> ([T; NX], TyreSnapshot) {
        let (e, t, jets) = evaluate_parts(p, &self.0, s);
        let re4 = |a: [T; 4]| a.map(|v| v.re());
        let (fz, tan_tyre, kappa) = (re4(t.fz), re4(t.tan_tyre), re4(t.kappa));
        let snapshot = TyreSnapshot {
            trig: t.trig.map(|(sd, cd)| (sd.re(), cd.re())),
            fz,
            tan_tyre,
            kappa,
            vxw: re4(t.vxw),
            jets: jets.unwrap_or_else(|| local_jets4(&re.0.tyre.consts, fz, tan_tyre, kappa)),
            ground_velocity: (e.dx[3].re(), e.dx[4].re()),
        };
        (e.dx, snapshot)
    }
}

/// The real parts of one evaluation's tyre data: what the columns of
/// [`Rhs::<f64>::state_columns`] and [`Rhs::lagged_slip_columns`] are made from.
#[derive(Clone, Copy, Debug)]
pub(crate) struct TyreSnapshot {
    /// (sin, cos) of the front road-wheel angles.
    trig: [(f64, f64); 2],
    /// Normal loads.
    fz: [f64; 4],
    /// The tan(slip angle) the formula sees.
    tan_tyre: [f64; 4],
    /// Slip ratios.
    kappa: [f64; 4],
    /// Longitudinal wheel-frame speeds.
    vxw: [f64; 4],
    /// The formula's values and local derivatives at these inputs ([`local_jets4`]).
    jets: [LocalJet; 4],
    /// The evaluation's ground-frame velocity (dx/dt, dy/dt).
    ground_velocity: (f64, f64),
}

/// One direction of the state that moves the right-hand side only through the tyres' loads
/// and slip ratios, the wheels' spin equations and the load filters' own rates.
struct TyreDirection {
    /// d Fz_i.
    fz: [f64; 4],
    /// d kappa_i.
    kappa: [f64; 4],
    /// d omega_i.
    omega: [f64; 4],
    /// d ax_load.
    ax_load: f64,
    /// d ay_load_rate.
    roll_rate: f64,
    /// d ax_load_rate.
    pitch_rate: f64,
    /// d heave_rate.
    heave_rate: f64,
    /// d (d heave_rate / dt), the heave acceleration's derivative along the direction.
    heave_acc: f64,
}

impl TyreDirection {
    /// A direction that moves only the wheels (no load-filter state).
    fn wheels() -> Self {
        TyreDirection {
            fz: [0.0; 4],
            kappa: [0.0; 4],
            omega: [0.0; 4],
            ax_load: 0.0,
            roll_rate: 0.0,
            pitch_rate: 0.0,
            heave_rate: 0.0,
            heave_acc: 0.0,
        }
    }
}

/// Columns of df/ds that [`Rhs::<f64>::state_columns`] gives without dual numbers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct StateColumns {
    /// d f / d yaw (only the ground-frame velocity depends on it).
    pub yaw: [f64; NX],
    /// d f / d wheel_speed_i.
    pub wheel_speed: [[f64; NX]; 4],
    /// d f / d ax_load.
    pub ax_load: [f64; NX],
    /// d f / d ay_load_rate (`None` without the roll mode: then nothing depends on it).
    pub roll_rate: Option<[f64; NX]>,
    /// d f / d ax_load_rate (`None` without the pitch mode: then nothing depends on it).
    pub pitch_rate: Option<[f64; NX]>,
    /// d f / d heave and d f / d heave_rate (`None` without the heave mode).
    pub heave: Option<[[f64; NX]; 2]>,
}

impl Rhs<f64> {
    /// The columns d f / d (tan_slip_angle_i) of the four lagged slips at state `s` (zero on
    /// an axle without relaxation), exactly, without dual numbers: a lagged slip enters only
    /// its own tyre's formula input and its own lag equation, so its column is the tyre's
    /// force-to-derivative map (the linear sums of [`derivative`]: rotation into the body
    /// frame, 1 / mass, 1 / yaw inertia, the load filters, -radius / wheel inertia) applied
    /// to d (Fx, Fy, Mz) / d tan a' from the formula's jet, plus the lag equation's own
    /// -d / sigma.
    pub fn lagged_slip_columns(&self, p: &Params<f64>, s: &[f64; NX]) -> [[f64; NX]; 4] {
        self.lagged_slip_columns_reusing(p, s, None)
    }

    /// [`Rhs::lagged_slip_columns`], taking the tyre formula's jets from `t` (an evaluation at
    /// the same state, e.g. in dual numbers) where they are those of this evaluation's inputs:
    /// when the `f64` tyre inputs equal `t`'s bit for bit. (They need not: the input's part of
    /// a dual right-hand side can differ from the `f64` one in the last bit, e.g. `tan` is
    /// sin / cos for dual numbers, so the jets are evaluated anew then.)
    pub(crate) fn lagged_slip_columns_reusing(
        &self,
        p: &Params<f64>,
        s: &[f64; NX],
        t: Option<&TyreSnapshot>,
    ) -> [[f64; NX]; 4] {
        let ti = tyre_inputs(p, &self.0, s);
        let same =
            |a: &[f64; 4], b: &[f64; 4]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        let jets = match t {
            Some(t)
                if same(&ti.fz, &t.fz)
                    && same(&ti.tan_tyre, &t.tan_tyre)
                    && same(&ti.kappa, &t.kappa) =>
            {
                t.jets
            }
            _ => local_jets4(&self.0.tyre.consts, ti.fz, ti.tan_tyre, ti.kappa),
        };
        let snapshot = TyreSnapshot {
            trig: ti.trig,
            fz: ti.fz,
            tan_tyre: ti.tan_tyre,
            kappa: ti.kappa,
            vxw: ti.vxw,
            jets,
            ground_velocity: (0.0, 0.0),
        };
        self.lagged_slip_columns_at(p, &snapshot)
    }

    /// [`Rhs::lagged_slip_columns`] from a snapshot of the tyre data.
    fn lagged_slip_columns_at(&self, p: &Params<f64>, t: &TyreSnapshot) -> [[f64; NX]; 4] {
        let pre = &self.0;
        let jets = &t.jets;
        let inv_m = p.mass().recip();
        let inv_iz = p.yaw_inertia().recip();
        let spin = -p.wheel_radius() * p.wheel_inertia().recip();
        let mut cols = [[0.0; NX]; 4];
        for (i, c) in cols.iter_mut().enumerate() {
            let Some(inv_sigma) = pre.inv_sigma[i / 2] else {
                continue;
            };
            // d/d tan a' (index 2 of the jet: load, tan alpha, kappa after the value)
            let (fx, fy, mz) = (jets[i][0][2], jets[i][1][2], jets[i][2][2]);
            let (px, py) = pre.pos[i];
            let (bx, by) = if i < 2 {
                let (sd, cd) = t.trig[i];
                (fx * cd - fy * sd, fx * sd + fy * cd)
            } else {
                (fx, fy)
            };
            let (ax, ay) = (bx * inv_m, by * inv_m);
            c[0] = ax;
            c[1] = ay;
            c[2] = (px * by - py * bx + mz) * inv_iz;
            c[6 + i] = fx * spin;
            match pre.pitch {
                None => c[10] = ax * pre.inv_tau,
                Some((w2, _, _)) => c[PITCH_RATE] = ax * w2,
            }
            match pre.roll {
                None => c[11] = ay * pre.inv_tau,
                Some((w2, _, _)) => c[ROLL_RATE] = ay * w2,
            }
            c[LAGGED_SLIP + i] = -slip_denominator(p, t.vxw[i]) * inv_sigma;
        }
        cols
    }

    /// The columns d f / d s of the yaw angle, the four wheel speeds, `ax_load` and (with
    /// their modes) `ay_load_rate`, `ax_load_rate`, `heave` and `heave_rate` at state `s`, from
    /// the tyre data `t` of an evaluation there (`p1`: the parameters as [`Dual64`]), without
    /// carrying them as dual directions.
    ///
    /// The yaw angle enters only the ground-frame velocity (its column: that velocity rotated
    /// by 90 degrees); a wheel speed only its own slip ratio and spin equation; the load
    /// filters' states only the normal loads (through [`normal_loads_heaved`]' inputs) and the
    /// load filters' rates. So each of the others is the tyres' force-to-derivative map of
    /// [`derivative`] applied to the formula's jets along the load and the slip ratio, plus
    /// those direct terms. The sums and products are those the dual numbers of [`derivative`]
    /// carry for that direction, in the same order (terms that are exactly zero for it left
    /// out: adding a zero does not change a sum), and the sub-functions with a derivative of
    /// their own (the loads, the friction's smooth sign) run on [`Dual64`]: the columns are
    /// those of the dual directions, bit for bit (test `state_columns_are_the_dual_directions`).
    pub(crate) fn state_columns(
        &self,
        p: &Params<f64>,
        p1: &Params<Dual64>,
        s: &[f64; NX],
        t: &TyreSnapshot,
    ) -> StateColumns {
        let pre = &self.0;
        // yaw: (dx, dy) = (vx c - vy s, vx s + vy c) of `body_rates`, so d/d yaw is
        // (-dy, dx): the dual direction's (-s vx) - c vy and c vx + (-s) vy are these sums
        // negated and reordered, the same rounded numbers
        let mut yaw = [0.0; NX];
        yaw[3] = -t.ground_velocity.1;
        yaw[4] = t.ground_velocity.0;
        let radius = p.wheel_radius();
        let wheel_speed = std::array::from_fn(|i| {
            let mut d = TyreDirection::wheels();
            // kappa = (omega R - v_x) / d
            d.kappa[i] = radius * slip_denominator(p, t.vxw[i]).recip();
            d.omega[i] = 1.0;
            self.direction_column(p, p1, s, t, &d)
        });
        // the loads' inputs: the pitch mode's ax_load + c ax_load_rate, the roll mode's
        // ay_load + c ay_load_rate (without a mode, the filter state alone) and the heave
        // mode's load; `e`: the direction's (ax_load, ay_load_rate, ax_load_rate, heave,
        // heave_rate), through the same functions as the dual numbers
        let heave1 = heave_mode(p1);
        let direction = |e: [f64; 5]| -> TyreDirection {
            let axl = Dual64::new(s[10], e[0]);
            let ayl = Dual64::from(s[11]);
            let ax_pitch = match pre.pitch {
                None => axl,
                Some((_, _, c)) => axl + Dual64::new(s[PITCH_RATE], e[2]) * c,
            };
            let ay_roll = match pre.roll {
                None => ayl,
                Some((_, _, c)) => ayl + Dual64::new(s[ROLL_RATE], e[1]) * c,
            };
            let (fz, heave_acc) = match &heave1 {
                None => (normal_loads(p1, ax_pitch, ay_roll), 0.0),
                Some(h) => {
                    let (hv, hr) = (Dual64::new(s[HEAVE], e[3]), Dual64::new(s[HEAVE + 1], e[4]));
                    let acc = heave_acceleration(h, axl, ayl, hv, hr);
                    let fz = normal_loads_heaved(p1, ax_pitch, ay_roll, Some(h.mass * acc));
                    (fz, acc.eps)
                }
            };
            TyreDirection {
                fz: fz.map(|f| f.eps),
                ax_load: e[0],
                roll_rate: e[1],
                pitch_rate: e[2],
                heave_rate: e[4],
                heave_acc,
                ..TyreDirection::wheels()
            }
        };
        let by_ax = direction([1.0, 0.0, 0.0, 0.0, 0.0]);
        let roll_rate = pre
            .roll
            .map(|_| self.direction_column(p, p1, s, t, &direction([0.0, 1.0, 0.0, 0.0, 0.0])));
        let pitch_rate = pre
            .pitch
            .map(|_| self.direction_column(p, p1, s, t, &direction([0.0, 0.0, 1.0, 0.0, 0.0])));
        let heave = pre.heave.as_ref().map(|_| {
            [
                self.direction_column(p, p1, s, t, &direction([0.0, 0.0, 0.0, 1.0, 0.0])),
                self.direction_column(p, p1, s, t, &direction([0.0, 0.0, 0.0, 0.0, 1.0])),
            ]
        });
        StateColumns {
            yaw,
            wheel_speed,
            ax_load: self.direction_column(p, p1, s, t, &by_ax),
            roll_rate,
            pitch_rate,
            heave,
        }
    }

    /// d f / d s along one [`TyreDirection`] (see [`Rhs::<f64>::state_columns`]).
    fn direction_column(
        &self,
        p: &Params<f64>,
        p1: &Params<Dual64>,
        s: &[f64; NX],
        t: &TyreSnapshot,
        d: &TyreDirection,
    ) -> [f64; NX] {
        let pre = &self.0;
        let r = p.wheel_radius();
        let inv_j = p.wheel_inertia().recip();
        let mut c = [0.0; NX];
        let mut fxb = [0.0; 4];
        let mut fyb = [0.0; 4];
        let mut mzb = [0.0; 4];
        for i in 0..4 {
            let jet = &t.jets[i];
            // `chain4`: (d fz j_fz + d tan j_tan) + d kappa j_kappa (tan alpha' not moved)
            let g = |j: &[f64; 4]| d.fz[i] * j[1] + d.kappa[i] * j[3];
            let (fx, fy, mz) = (g(&jet[0]), g(&jet[1]), g(&jet[2]));
            let (px, py) = pre.pos[i];
            let (bx, by) = if i < 2 {
                let (sd, cd) = t.trig[i];
                (fx * cd - fy * sd, fx * sd + fy * cd)
            } else {
                (fx, fy)
            };
            fxb[i] = bx;
            fyb[i] = by;
            mzb[i] = px * by - py * bx + mz;
            // `spin_acceleration`: friction = (T_b + f_r Fz R) sgn(omega / eps)
            let omega = Dual64::new(s[6 + i], d.omega[i]);
            let sign = smooth_sign(omega * p1.brake_omega_eps().recip());
            let torque = pre.brake[i] + p.rolling_resistance() * t.fz[i] * r;
            let friction = d.fz[i] * p.rolling_resistance() * r * sign.re + sign.eps * torque;
            c[6 + i] = (-friction - r * fx - p.wheel_damping() * d.omega[i]) * inv_j;
        }
        let sfx = (fxb[0] + fxb[1]) + (fxb[2] + fxb[3]);
        let sfy = (fyb[0] + fyb[1]) + (fyb[2] + fyb[3]);
        let smz = (mzb[0] + mzb[1]) + (mzb[2] + mzb[3]);
        let inv_m = p.mass().recip();
        let (ax, ay) = (sfx * inv_m, sfy * inv_m);
        c[0] = ax;
        c[1] = ay;
        c[2] = smz * p.yaw_inertia().recip();
        match pre.pitch {
            None => c[10] = (ax - d.ax_load) * pre.inv_tau,
            Some((w2, zw, _)) => {
                c[10] = d.pitch_rate;
                c[PITCH_RATE] = (ax - d.ax_load) * w2 - d.pitch_rate * zw;
            }
        }
        match pre.roll {
            None => c[11] = ay * pre.inv_tau,
            Some((w2, zw, _)) => {
                c[11] = d.roll_rate;
                c[ROLL_RATE] = ay * w2 - d.roll_rate * zw;
            }
        }
        if pre.heave.is_some() {
            c[HEAVE] = d.heave_rate;
            c[HEAVE + 1] = d.heave_acc;
        }
        c
    }
}

#[inline(always)]
fn axpy<T: Scalar>(x: &[T; NX], a: f64, k: &[T; NX]) -> [T; NX] {
    std::array::from_fn(|i| x[i] + k[i] * a)
}

/// Fixed-step integration scheme of [`step_with`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum Integrator {
    /// Heun's method (explicit trapezoid), 2nd order, 2 model evaluations per step. At 1 ms it
    /// changes a 9 s sine-with-dwell yaw-rate trace by ~1e-5 rad/s when the step is halved.
    #[default]
    Heun,
    /// Classical Runge-Kutta, 4th order, 4 evaluations per step (~1e-9 rad/s at 1 ms).
    Rk4,
}

impl Integrator {
    /// Convergence order of the scheme.
    pub fn order(self) -> u32 {
        match self {
            Integrator::Heun => 2,
            Integrator::Rk4 => 4,
        }
    }

    /// The Butcher tableau (a, b) of the scheme, stage by stage: the coefficients
    /// [`step_with`] applies (the Jacobian chains its stages with them).
    pub fn tableau(self) -> (&'static [&'static [f64]], &'static [f64]) {
        match self {
            Integrator::Heun => (&[&[], &[1.0]], &[0.5, 0.5]),
            Integrator::Rk4 => (
                &[&[], &[0.5], &[0.0, 0.5], &[0.0, 0.0, 1.0]],
                &[1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0],
            ),
        }
    }
}

/// One step of length `h` \[s\] with the default scheme ([`Integrator::Heun`]), input held.
#[inline]
pub fn step<T: Scalar>(p: &Params<T>, x: &State<T>, u: &Input<T>, h: f64) -> State<T> {
    step_with(Integrator::Heun, p, x, u, h)
}

/// One step of length `h` \[s\] with scheme `method`, input held over the step.
#[inline]
pub fn step_with<T: Scalar>(
    method: Integrator,
    p: &Params<T>,
    x: &State<T>,
    u: &Input<T>,
    h: f64,
) -> State<T> {
    step_prepared(method, p, &prepare(p, u), x, h)
}

/// [`step_with`] with the input's part of the right-hand side prepared.
#[inline(always)]
fn step_prepared<T: Scalar>(
    method: Integrator,
    p: &Params<T>,
    pre: &Prepared<T>,
    x: &State<T>,
    h: f64,
) -> State<T> {
    let s0 = x.to_array();
    let k1 = evaluate(p, pre, &s0).dx;
    let s1 = match method {
        Integrator::Heun => {
            let k2 = evaluate(p, pre, &axpy(&s0, h, &k1)).dx;
            let h2 = 0.5 * h;
            std::array::from_fn(|i| s0[i] + (k1[i] + k2[i]) * h2)
        }
        Integrator::Rk4 => {
            let k2 = evaluate(p, pre, &axpy(&s0, 0.5 * h, &k1)).dx;
            let k3 = evaluate(p, pre, &axpy(&s0, 0.5 * h, &k2)).dx;
            let k4 = evaluate(p, pre, &axpy(&s0, h, &k3)).dx;
            let h6 = h / 6.0;
            std::array::from_fn(|i| s0[i] + (k1[i] + (k2[i] + k3[i]) * 2.0 + k4[i]) * h6)
        }
    };
    State::from_array(&s1)
}

/// Advances by a communication step `h` \[s\] (finite, > 0) in the fewest equal sub-steps of
/// at most `max_step` \[s\] ([`step`] each, input held): what a plant does when its caller's
/// step is longer than the model's integration step. A step within 1e-9 relative of a
/// multiple of `max_step` is not split once more for rounding (1 ms at 1 ms is one step).
pub fn step_substeps<T: Scalar>(
    p: &Params<T>,
    x: &State<T>,
    u: &Input<T>,
    h: f64,
    max_step: f64,
) -> State<T> {
    let n = substeps(h, max_step);
    let dt = h / n as f64;
    let mut x = *x;
    for _ in 0..n {
        x = step(p, &x, u, dt);
    }
    x
}

/// The number of equal sub-steps of at most `max_step` that [`step_substeps`] splits `h` into.
pub fn substeps(h: f64, max_step: f64) -> usize {
    ((h / max_step) - 1e-9).ceil().max(1.0) as usize
}

/// The outputs (augmented state z and plant outputs) at state `x` with input `u`.
pub fn outputs<T: Scalar>(p: &Params<T>, x: &State<T>, u: &Input<T>) -> Outputs<T> {
    let pre = prepare(p, u);
    let e = evaluate(p, &pre, &x.to_array());
    Outputs {
        vx: x.vx,
        vy: x.vy,
        ax: e.ax,
        ay: e.ay,
        yaw_rate: x.yaw_rate,
        yaw: x.yaw,
        x: x.x,
        y: x.y,
        beta: x.vy.atan2(x.vx),
        wheel_speed: x.wheel_speed,
        slip_ratio: e.kappa,
        slip_angle: e.tan_alpha.map(|t| t.atan()),
        fz: e.fz,
        road_wheel_angle: e.delta,
        brake_pressure_actual: u.brake_pressure.map(|v| max_c(v, 0.0)),
        brake_torque: pre.brake,
        tyre_fx: e.tyre.map(|f| f.fx),
        tyre_fy: e.tyre.map(|f| f.fy),
        tyre_mz: e.tyre.map(|f| f.mz),
        aero_fx: e.aero.fx,
        aero_fy: e.aero.fy,
        aero_mz: e.aero.mz,
        yaw_moment: e.yaw_moment,
        ax_load: x.ax_load,
        ay_load: x.ay_load,
    }
}

/// The observable state of the paper (what a trace provides): accelerations as an IMU reads
/// them, body velocities, wheel speeds, yaw rate (road-wheel angles follow from the input).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measurement<T> {
    /// Longitudinal specific force [m/s^2].
    pub ax: T,
    /// Lateral specific force [m/s^2].
    pub ay: T,
    /// Longitudinal velocity [m/s].
    pub vx: T,
    /// Lateral velocity [m/s].
    pub vy: T,
    /// Yaw rate [rad/s].
    pub yaw_rate: T,
    /// Wheel spin speeds [rad/s].
    pub wheel_speed: [T; 4],
}

impl<T: Copy> From<&Outputs<T>> for Measurement<T> {
    /// The measured signals of the plant interface, read from the model's own outputs (what
    /// a simulated sensor gives; tests and benchmarks close the loop this way).
    fn from(o: &Outputs<T>) -> Self {
        Measurement {
            ax: o.ax,
            ay: o.ay,
            vx: o.vx,
            vy: o.vy,
            yaw_rate: o.yaw_rate,
            wheel_speed: o.wheel_speed,
        }
    }
}

/// InitState(u, x) of the paper: a complete, consistent model state from measurements.
///
/// Body velocities and wheel speeds are taken as measured, the load-transfer filters start at
/// the measured accelerations (so the normal loads are those the measured accelerations imply;
/// the roll mode at rest there), the lagged slip angles at the kinematic ones (their steady
/// state), the pose at the origin.
/// The returned outputs are the augmented state z: road-wheel angles from the input, slip
/// angles and ratios, normal loads, tyre and aero forces.
pub fn init_state<T: Scalar>(
    p: &Params<T>,
    u: &Input<T>,
    m: &Measurement<T>,
) -> (State<T>, Outputs<T>) {
    init_state_filtered(p, u, m, load_filters_at_rest(p, m.ax, m.ay))
}

/// The load-transfer filter states at rest at the accelerations (ax, ay): the filtered
/// accelerations equal to them, the modes' rates 0, the heave at its quasi-static value.
pub fn load_filters_at_rest<T: Scalar>(p: &Params<T>, ax: T, ay: T) -> [T; N_LOAD_FILTERS] {
    let zero = T::c(0.0);
    let heave = match heave_mode(p) {
        None => zero,
        Some(h) => h.target(ax, ay),
    };
    [ax, ay, zero, zero, heave, zero]
}

/// [`init_state`] with the load-transfer filter states given: `filters` = (ax_load, ay_load,
/// ay_load_rate, ax_load_rate, heave, heave_rate), e.g. from [`load_filters`] over the
/// measured accelerations before the start (the car may be rolling, pitching or bouncing
/// there; [`init_state`] starts every mode at rest).
pub fn init_state_filtered<T: Scalar>(
    p: &Params<T>,
    u: &Input<T>,
    m: &Measurement<T>,
    filters: [T; N_LOAD_FILTERS],
) -> (State<T>, Outputs<T>) {
    let zero = T::c(0.0);
    let x = State {
        vx: m.vx,
        vy: m.vy,
        yaw_rate: m.yaw_rate,
        x: zero,
        y: zero,
        yaw: zero,
        wheel_speed: m.wheel_speed,
        ax_load: filters[0],
        ay_load: filters[1],
        ay_load_rate: filters[2],
        ax_load_rate: filters[3],
        heave: filters[4],
        heave_rate: filters[5],
        tan_slip_angle: [zero; 4],
    };
    let x = State {
        tan_slip_angle: kinematic_tan_slip(p, &x, u),
        ..x
    };
    let z = outputs(p, &x, u);
    (x, z)
}

/// How far back \[s\] the load-transfer filters remember their input: ten time constants
/// of the slowest (the lag `load_transfer_lag`, and 1 / (zeta w) of the roll, pitch and
/// heave modes), after which an older input's share is below exp(-10).
pub fn load_filter_memory<T: Scalar>(p: &Params<T>) -> f64 {
    let lag = p.load_transfer_lag().re();
    let decay = |f: f64, zeta: f64| {
        if f > 0.0 {
            1.0 / (zeta * f * std::f64::consts::TAU)
        } else {
            0.0
        }
    };
    let roll = decay(p.roll_frequency().re(), p.roll_damping().re());
    let pitch = decay(p.pitch_frequency().re(), p.pitch_damping().re());
    let heave = decay(p.heave_frequency().re(), p.heave_damping().re());
    10.0 * lag.max(roll).max(pitch).max(heave)
}

/// The load-transfer filter states (ax_load, ay_load, ay_load_rate, ax_load_rate, heave,
/// heave_rate) after the model's filters ran over measured accelerations `acc` = (ax, ay)
/// [m/s^2] sampled every `dt` \[s\] (oldest first; a Heun step per interval, the
/// measurements at its two ends where the model evaluates its own accelerations), from rest
/// at the first:
/// the filter part of InitState when the measurements before the start are known (see
/// [`load_filter_memory`] for how many matter). Empty `acc` gives zeros.
pub fn load_filters<T: Scalar>(p: &Params<T>, acc: &[(f64, f64)], dt: f64) -> [T; N_LOAD_FILTERS] {
    let Some(&(ax0, ay0)) = acc.first() else {
        return [T::c(0.0); N_LOAD_FILTERS];
    };
    let mut f = load_filters_at_rest(p, T::c(ax0), T::c(ay0));
    for w in acc.windows(2) {
        f = advance_load_filters(p, &f, w[0], w[1], dt);
    }
    f
}

/// The load-transfer filter states `f` (as [`load_filters`] gives them) one Heun step of
/// `dt` \[s\] later, driven by the measured accelerations (ax, ay) [m/s^2] `from` at the
/// start and `to` at the end of the step: the model's own filter equations with the
/// measurement in place of the model's accelerations (what [`load_filters`] repeats, and what
/// an observer runs between calls).
pub fn advance_load_filters<T: Scalar>(
    p: &Params<T>,
    f: &[T; N_LOAD_FILTERS],
    from: (f64, f64),
    to: (f64, f64),
    dt: f64,
) -> [T; N_LOAD_FILTERS] {
    let inv_tau = p.load_transfer_lag().recip();
    let roll = roll_mode(p);
    let pitch = pitch_mode(p);
    let heave = heave_mode(p);
    let rate = |f: &[T; N_LOAD_FILTERS], (ax, ay): (f64, f64)| -> [T; N_LOAD_FILTERS] {
        let (dax, dpitch) = match pitch {
            None => ((T::c(ax) - f[0]) * inv_tau, T::c(0.0)),
            Some((w2, zw, _)) => (f[3], (T::c(ax) - f[0]) * w2 - f[3] * zw),
        };
        let (day, droll) = match roll {
            None => ((T::c(ay) - f[1]) * inv_tau, T::c(0.0)),
            Some((w2, zw, _)) => (f[2], (T::c(ay) - f[1]) * w2 - f[2] * zw),
        };
        let (dheave, dheave_rate) = match &heave {
            None => (T::c(0.0), T::c(0.0)),
            Some(h) => (f[5], heave_acceleration(h, f[0], f[1], f[4], f[5])),
        };
        [dax, day, droll, dpitch, dheave, dheave_rate]
    };
    let k1 = rate(f, from);
    let s1: [T; N_LOAD_FILTERS] = std::array::from_fn(|i| f[i] + k1[i] * dt);
    let k2 = rate(&s1, to);
    std::array::from_fn(|i| f[i] + (k1[i] + k2[i]) * (0.5 * dt))
}

/// The kinematic (quasi-static) tan(slip angle) of each tyre at state `x` with input `u`:
/// the steady state of the lagged slips (they do not depend on the lagged slips themselves).
pub fn kinematic_tan_slip<T: Scalar>(p: &Params<T>, x: &State<T>, u: &Input<T>) -> [T; 4] {
    let pre = prepare(p, u);
    evaluate(p, &pre, &x.to_array()).tan_alpha
}

/// Wheel speeds [rad/s] at zero slip for body velocities (vx, vy, r) and steering input `u`
/// (for initialising when no wheel speeds are measured).
pub fn free_rolling_wheel_speeds<T: Scalar>(
    p: &Params<T>,
    u: &Input<T>,
    vx: T,
    vy: T,
    yaw_rate: T,
) -> [T; 4] {
    let d = kinematic_angles(p, u.steering_wheel_angle);
    let pos = wheel_positions(p);
    std::array::from_fn(|i| {
        let (px, py) = pos[i];
        let vxc = vx - yaw_rate * py;
        let vyc = vy + yaw_rate * px;
        let vxw = if i < 2 {
            let (s, c) = d[i].sin_cos();
            vxc * c + vyc * s
        } else {
            vxc
        };
        vxw * p.wheel_radius().recip()
    })
}

/// Linear single-track quantities at the static loads (what the target yaw rate uses).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearHandling {
    /// Front axle cornering stiffness [N/rad] (both tyres, including compliance steer).
    pub cf: f64,
    /// Rear axle cornering stiffness [N/rad] (both tyres).
    pub cr: f64,
    /// Pneumatic trail of the front tyres at zero slip \[m\].
    pub trail_front: f64,
    /// Pneumatic trail of the rear tyres at zero slip \[m\].
    pub trail_rear: f64,
    /// Wheelbase L = lf + lr \[m\].
    pub wheelbase: f64,
    /// Textbook understeer gradient K_us = m (lr/Cf - lf/Cr) / L [rad.s2/m] (> 0 understeer;
    /// Rajamani section 8.5, REFERENCE-DATA.md), ignoring the tyres' aligning moments.
    pub understeer_gradient_no_trail: f64,
    /// Understeer gradient of this model [rad.s2/m], the aligning moments included:
    /// K_us = m ((lr + t_r)/Cf - (lf - t_f)/Cr) / (L - t_f + t_r). The trail moves each axle's
    /// force rearwards, which adds understeer (for the default car it doubles K_us).
    pub understeer_gradient: f64,
    /// Steering ratio \[1\].
    pub steering_ratio: f64,
}

impl LinearHandling {
    /// Steady-state yaw rate [rad/s] of the linear single-track model for road-wheel angle
    /// `delta` \[rad\] at speed `vx` [m/s]: vx delta / (L + K_us vx^2), with the model's K_us.
    pub fn steady_yaw_rate(&self, delta: f64, vx: f64) -> f64 {
        vx * delta / (self.wheelbase + self.understeer_gradient * vx * vx)
    }
}

/// Axle cornering stiffnesses, trails and understeer gradients at the static loads.
///
/// Compliance steer c reduces the front axle stiffness to Cf / (1 + c Cf), since the model's
/// compliance angle is c times the steady-state front-axle force estimate m lr/L ay.
pub fn linear_handling(p: &Params<f64>) -> LinearHandling {
    let l = p.lf() + p.lr();
    let fzf = p.mass() * GRAVITY * p.lr() / (2.0 * l);
    let fzr = p.mass() * GRAVITY * p.lf() / (2.0 * l);
    let cf0 = 2.0 * cornering_stiffness(p, fzf);
    let cf = cf0 / (1.0 + p.steering_compliance() * cf0);
    let cr = 2.0 * cornering_stiffness(p, fzr);
    let tf = pneumatic_trail(p, fzf);
    let tr = pneumatic_trail(p, fzr);
    let m = p.mass();
    LinearHandling {
        cf,
        cr,
        trail_front: tf,
        trail_rear: tr,
        wheelbase: l,
        understeer_gradient_no_trail: m * (p.lr() / cf - p.lf() / cr) / l,
        understeer_gradient: m * ((p.lr() + tr) / cf - (p.lf() - tf) / cr) / (l - tf + tr),
        steering_ratio: p.steering_ratio(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::P;
    use crate::reference::{model::nominal_vehicle7, RefParams};
    use num_dual::{Derivative, DualSVec64};

    /// Parameter sets: the nominal reference mapping (compliance steer, roll mode, tyre
    /// relaxation) and the defaults with each of the two sub-models on and off.
    fn sets() -> Vec<Params<f64>> {
        let nominal = *nominal_vehicle7(&RefParams::default()).params();
        let mut v = vec![nominal];
        for (roll, relax, pitch) in [
            (0.0, 0.0, 0.0),
            (1.3, 0.0, 0.0),
            (0.0, 0.4, 0.0),
            (1.3, 0.4, 0.0),
            (0.0, 0.0, 1.2),
            (1.3, 0.0, 1.2),
            (0.0, 0.4, 1.2),
        ] {
            let mut p = Params::defaults();
            p[P::roll_frequency] = roll;
            p[P::roll_damping] = 0.28;
            p[P::pitch_frequency] = pitch;
            p[P::pitch_damping] = 0.33;
            p[P::relaxation_length_front] = relax;
            p[P::relaxation_length_rear] = relax;
            v.push(p);
        }
        let mut compliant = nominal;
        compliant[P::roll_frequency] = 0.0;
        v.push(compliant);
        let mut no_pitch = nominal;
        no_pitch[P::pitch_frequency] = 0.0;
        v.push(no_pitch);
        // the heave mode with its couplings, with and without the other modes
        let mut heave = nominal;
        heave[P::heave_pitch_gain] = 0.002;
        heave[P::heave_roll_gain] = 5e-5;
        v.push(heave);
        let mut heave_alone = Params::defaults();
        heave_alone[P::heave_frequency] = 1.8;
        heave_alone[P::heave_damping] = 0.3;
        heave_alone[P::heave_pitch_gain] = -0.003;
        heave_alone[P::heave_roll_gain] = 1e-4;
        v.push(heave_alone);
        v
    }

    /// States of a braked corner: from a roll-out, then with one wheel nearly locked (the
    /// friction's smooth sign between its saturations), a rolling car, and a wheel lifted.
    fn states(p: &Params<f64>) -> Vec<(State<f64>, Input<f64>)> {
        let u = Input {
            steering_wheel_angle: 1.4,
            brake_pressure: [60.0, 0.0, 25.0, 5.0],
            drive_torque: [0.0, 0.0, 10.0, -10.0],
        };
        let mut x = State::straight(p, 24.0);
        for _ in 0..600 {
            x = step(p, &x, &u, 1e-3);
        }
        let mut locked = x;
        locked.wheel_speed[0] = 4.0;
        locked.wheel_speed[3] = -2.0;
        let mut rolling = x;
        rolling.ay_load_rate = 9.0;
        rolling.ax_load = -4.0;
        rolling.ax_load_rate = -12.0;
        rolling.heave = -0.005;
        rolling.heave_rate = 0.04;
        let mut lifted = x;
        lifted.ay_load = 14.0;
        let eps = p.brake_omega_eps();
        assert!(
            locked.wheel_speed.iter().any(|w| w.abs() < eps),
            "a wheel in the smooth sign"
        );
        let fz = outputs(p, &lifted, &u).fz;
        assert!(
            fz.iter().any(|&f| f < 50.0),
            "a wheel (nearly) lifted: {fz:?}"
        );
        vec![(x, u), (locked, u), (rolling, u), (lifted, u)]
    }

    /// The columns of `state_columns` are those of the dual directions they replace, bit for
    /// bit: the right-hand side with every state seeded (20 directions) gives the same numbers.
    #[test]
    fn state_columns_are_the_dual_directions() {
        type D = DualSVec64<NX>;
        for p in sets() {
            let p1: Params<Dual64> = p.cast();
            let pd: Params<D> = p.cast();
            for (x, u) in states(&p) {
                let s = x.to_array();
                let xd: [D; NX] = std::array::from_fn(|v| D::from_re(s[v]).derivative(v));
                let ud = Input::from_array(&u.to_array().map(D::from_re));
                let full = derivative(&pd, &State::from_array(&xd), &ud);
                let col = |v: usize| -> [f64; NX] {
                    std::array::from_fn(|r| match &full[r].eps {
                        Derivative(Some(e)) => e[v],
                        Derivative(None) => 0.0,
                    })
                };
                // the snapshot of a dual evaluation with the filter's four directions
                type D4 = DualSVec64<4>;
                let seeds = [0, 1, 2, 11];
                let x4: [D4; NX] =
                    std::array::from_fn(|v| match seeds.iter().position(|&c| c == v) {
                        Some(c) => D4::from_re(s[v]).derivative(c),
                        None => D4::from_re(s[v]),
                    });
                let u4 = Input::from_array(&u.to_array().map(D4::from_re));
                let re = Rhs::new(&p, &u);
                let (_, tyres) = Rhs::new(&p.cast(), &u4).derivative_tyres(&p.cast(), &x4, &re);
                let cols = re.state_columns(&p, &p1, &s, &tyres);
                let mut expect = vec![(5, cols.yaw), (10, cols.ax_load)];
                for w in 0..4 {
                    expect.push((6 + w, cols.wheel_speed[w]));
                }
                match cols.roll_rate {
                    Some(c) => expect.push((ROLL_RATE, c)),
                    None => assert!(p.roll_frequency() == 0.0),
                }
                if p.roll_frequency() == 0.0 {
                    assert!(col(ROLL_RATE).iter().all(|&v| v == 0.0), "rate unused");
                }
                match cols.pitch_rate {
                    Some(c) => expect.push((PITCH_RATE, c)),
                    None => assert!(p.pitch_frequency() == 0.0),
                }
                if p.pitch_frequency() == 0.0 {
                    assert!(col(PITCH_RATE).iter().all(|&v| v == 0.0), "rate unused");
                }
                match cols.heave {
                    Some([h, hr]) => {
                        expect.push((HEAVE, h));
                        expect.push((HEAVE + 1, hr));
                    }
                    None => assert!(p.heave_frequency() == 0.0),
                }
                if p.heave_frequency() == 0.0 {
                    for v in [HEAVE, HEAVE + 1] {
                        assert!(col(v).iter().all(|&c| c == 0.0), "heave unused");
                    }
                }
                for (v, c) in expect {
                    assert_eq!(c, col(v), "column {v} ({})", STATE_NAMES[v]);
                }
                // and the lagged slips' columns with the snapshot's jets as without
                assert_eq!(
                    re.lagged_slip_columns_reusing(&p, &s, Some(&tyres)),
                    re.lagged_slip_columns(&p, &s)
                );
            }
        }
    }
}
