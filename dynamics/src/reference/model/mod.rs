//! The reference vehicle model: a 14-DOF class double-track vehicle (sprung mass: longitudinal,
//! lateral, yaw, heave, roll, pitch; four unsprung masses moving vertically; four wheel
//! spins) with tyre relaxation, brake hydraulics and steering compliance, 36 states in all.
//!
//! # Structure (what Vehicle7 does not have)
//!
//! - **Suspension**: a linear spring and damper at each corner between the sprung mass and
//!   the unsprung mass, an anti-roll bar per axle (roll stiffness K_arb, i.e. a force pair
//!   K_arb / T^2 times the left-right difference of the compressions), roll centres (the
//!   lateral link forces act along the line from the contact patch to the roll centre:
//!   geometric load transfer and jacking), camber from body roll and camber gain, and the
//!   tyres as vertical springs with damping. Normal loads come from the tyre deflections, so
//!   load transfer is dynamic (roll, pitch, heave, wheel hop), not quasi-static.
//! - **Sprung-mass roll and pitch** about a roll axis through the roll centres and a pitch axis
//!   at ground level (no anti-dive / anti-squat: the published set gives none), coupled with
//!   the lateral / longitudinal motion (the sprung CG moves when the body rolls or pitches):
//!   m a_y - m_s h' (p' cos phi - p^2 sin phi) = sum Fy,
//!   (I_x + m_s h'^2 cos^2 phi) p' - m_s h' cos phi a_y = m_s g h' sin phi + M_susp + ...,
//!   and the same for pitch (Rajamani, *Vehicle Dynamics and Control*, 2nd ed., sect. 8.x
//!   roll-plane model; CommonRoad multi-body model for the data). The unsprung masses carry
//!   their own share of load transfer directly to the tyres (as for a rigid axle).
//! - **Tyres**: the full PAC2002 Magic Formula of [`crate::tyre::mf_full`] (shifts, camber, combined-slip
//!   curvatures, kappa-induced side force, residual torque) on lagged slips: first-order
//!   relaxation sigma dkappa'/dt = (omega R_e - v_x) - d kappa', sigma_a d(tan alpha')/dt =
//!   v_y - d tan alpha' (d = |v_x| held above `slip_v_low`), with PAC2002's load-dependent
//!   relaxation lengths; load-dependent effective rolling radius (BREFF, DREFF, FREFF) for the
//!   slip and loaded radius R0 - Fz/Cz as the lever arm of Fx; rolling resistance QSY1 Fz R0.
//!   Left tyres use the mirrored property set (as a left-side tyre in Adams), so the car is
//!   left-right symmetric although the set has ply-steer / conicity shifts.
//! - **Brake hydraulics**: dead time (a delay line of the commands) then a first-order lag,
//!   per wheel; the lagged pressure is an output.
//! - **Steering**: ratio and Ackermann geometry, then compliance: each front road wheel turns
//!   by M_k / K_kp, M_k the moment about its kingpin (aligning moment, caster trail times Fy,
//!   scrub radius times Fx).
//! - **Aero**: drag at the sprung CG height, lift at each axle.
//!
//! # Frames, signs, reference point
//!
//! ISO 8855 (CONVENTIONS.md). Planar states vx, vy, yaw rate are those of the whole car's
//! CG (the total-mass CG at rest), so ax = sum Fx / m and ay = sum Fy / m are what an IMU at
//! the CG reads in the yaw frame (no gravity components). Roll phi > 0 lifts the left side
//! (positive in a left turn); pitch theta > 0 is nose down (positive when braking).
//!
//! # Integration
//!
//! Fixed sub-steps of at most `max_substep` (0.5 ms by default) inside each communication
//! step, with the inputs held; brake commands enter the delay line at the communication
//! point. [`Integrator::Ab2`] is the default (2nd order, 1 evaluation per sub-step); its
//! memory is carried across communication steps and kept exact when the inputs jump
//! ([`Ab2Memory`]). Heun and RK4 are there for comparison (the convergence test).

mod derived;
mod equilibrium;
mod integrate;
mod nominal;
mod rhs;
mod state;
mod vehicle;

pub use derived::{coefficients, kinematic_angles, Derived, LaneTyre, MAX_SUBSTEP};
pub use equilibrium::equilibrium_straight;
pub use integrate::{substep_count, Ab2Memory, Integrator};
pub use nominal::nominal_vehicle7;
pub use rhs::{
    eval, eval_finish, evaluate, evaluate_once, finish, state_terms, Prepared, StateTerms,
};
pub use state::{idx, REF_NX, REF_STATE_NAMES};
pub use vehicle::{RefOutputs, ReferenceVehicle, SavedReference};
