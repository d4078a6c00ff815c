//! The reference vehicle: a higher-fidelity plant that stands in for CarSim (issue 6). It is
//! different in structure from [`crate::vehicle`] (Vehicle7), not only in parameters, so
//! that calibrating Vehicle7 against its traces and moving a controller from Vehicle7 to it
//! are honest problems. f64 only (no dual numbers): it produces traces, it is not
//! differentiated.
//!
//! - [`model`]: the 14-DOF class model (sprung-mass heave, roll and pitch on springs,
//!   dampers and anti-roll bars; four unsprung masses; four wheel spins), tyre relaxation,
//!   brake hydraulics, steering compliance, aero drag and lift, and its simulator
//!   [`ReferenceVehicle`];
//! - tyres: [`crate::tyre::mf_full`], the one Magic Formula of the crate with the full PAC2002
//!   coefficient set (shifts, camber, combined-slip curvatures, kappa-induced side force,
//!   residual torque), evaluated for the four tyres in SIMD lanes;
//! - [`params`]: the parameter table (Ford Escort + PAC2002 sample tyre, with sources).
//!
//! The four-lane type and its math kernels are [`crate::lanes`].

pub mod model;
pub mod params;
#[cfg(test)]
mod tests;

pub use model::{
    nominal_vehicle7, Integrator, RefOutputs, ReferenceVehicle, SavedReference, MAX_SUBSTEP,
    REF_NX, REF_STATE_NAMES,
};
pub use params::{RefGroup, RefParamInfo, RefParams, N_REF_PARAMS, REF_PARAM_INFO, REF_VEHICLE};
