//! Vehicle physics for yawguard (see ../../ARCHITECTURE.md, "dynamics"): the differentiable
//! 7-DOF double-track model of the paper's section "Preliminary", built from one module per
//! physical subsystem and generic over the scalar type, so the same code runs with `f64` and
//! with num-dual dual numbers for exact Jacobians.
//!
//! - [`tyre`]: Pacejka Magic Formula (Fx, Fy, Mz; load dependence, combined slip), its
//!   coefficients, and the four tyres in one SIMD evaluation;
//! - [`lanes`]: the four-lane f64 type (`wide`) and its math kernels;
//! - [`steering`]: ratio, Ackermann, compliance steer;
//! - [`wheel`]: spin dynamics, brake torque, regularised slips;
//! - [`brake`]: the brake line (hydraulics' dead time and lag) in front of the brake input,
//!   one discrete model for every place that simulates it;
//! - [`load_transfer`]: static + quasi-static longitudinal/lateral transfer;
//! - [`aero`]: drag, side force, yaw moment vs speed and side slip;
//! - [`body`]: planar rigid-body equations and pose;
//! - [`bicycle`]: a nonlinear single-track model at constant speed (a small test plant for
//!   maneuvers and drivers, not a calibrated vehicle);
//! - [`vehicle`]: Vehicle7 (state, input, outputs, fixed-step integration, InitState, linear
//!   handling);
//! - [`params`], [`param_file`]: the parameter table, freeze masks, the TOML file format;
//! - [`jacobian`]: exact step Jacobians w.r.t. state, input and parameters.
//!
//! # Using it
//!
//! ```
//! use dynamics::{outputs, step, Input, ParameterSet, State, PARAM_INFO};
//!
//! let set = ParameterSet::bmw_320i();          // or ParameterSet::load("fitted.toml")?
//! let p = *set.params();                        // Params<f64>, index with P or p.mass()
//! let mut x = State::straight(&p, 80.0 / 3.6);  // free rolling at 80 km/h
//! let u = Input { steering_wheel_angle: 0.5, brake_pressure: [0.0, 0.0, 0.0, 10.0],
//!                 drive_torque: [0.0; 4] };     // rad, bar, N.m
//! for _ in 0..1000 {
//!     x = step(&p, &x, &u, dynamics::DEFAULT_STEP); // 1 ms, Heun (2nd order)
//! }
//! let y = outputs(&p, &x, &u);                  // CONVENTIONS.md plant outputs + tyre forces
//! assert!(y.yaw_rate > 0.0 && y.slip_ratio[3] < 0.0);
//! for info in PARAM_INFO.iter() {               // name, group, unit, default, min, max, ...
//!     assert!(info.min <= info.default && info.default <= info.max);
//! }
//! ```
//!
//! Derivatives: [`step_jacobian`] (state + input, exact), [`step_param_jacobian`] (any
//! parameter subset, e.g. [`ParameterSet::free_indices`]), or call [`step`] with
//! `Params<DualSVec64<N>>`, `State<...>`, `Input<...>` seeded as you like.
//!
//! Conventions (../shared/CONVENTIONS.md): ISO 8855 axes and signs, SI units inside, brake
//! pressures in bar at the API, wheel order FL, FR, RL, RR.

#![warn(missing_docs)]

pub mod aero;
pub mod bicycle;
pub mod body;
pub mod brake;
pub mod jacobian;
pub mod lanes;
pub mod load_transfer;
pub mod param_file;
pub mod params;
pub mod reference;
pub mod scalar;
pub mod steering;
pub mod tyre;
pub mod vehicle;
pub mod wheel;

pub use brake::{step_substeps_braked, BrakeCoefficients, BrakeLine};
pub use jacobian::{
    step_jacobian, step_jacobian_with, step_param_jacobian, step_param_jacobian_with,
    BrakeJacobian, StepJacobian,
};
pub use param_file::FORMAT_VERSION;
pub use params::{
    index_of, Group, ParamError, ParamInfo, ParameterSet, Params, N_PARAMS, P, PARAM_INFO,
};
pub use scalar::Scalar;
pub use vehicle::{
    advance_load_filters, derivative, free_rolling_wheel_speeds, init_state, init_state_filtered,
    kinematic_tan_slip, linear_handling, load_filter_memory, load_filters, load_filters_at_rest,
    outputs, step, step_substeps, step_with, substeps, Input, Integrator, LinearHandling,
    Measurement, Outputs, State, HEAVE, INPUT_NAMES, LAGGED_SLIP, NU, NX, N_LOAD_FILTERS,
    PITCH_RATE, ROLL_RATE, STATE_NAMES,
};

/// Standard gravity [m/s^2] (the value the control crate uses too).
pub const GRAVITY: f64 = 9.80665;

/// The step size the project runs at \[s\] (CONVENTIONS.md: 1 ms grid).
pub const DEFAULT_STEP: f64 = 1e-3;
