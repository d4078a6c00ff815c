//! The start guess of a calibration: the reference vehicle's configuration mapped onto
//! Vehicle7's parameters (as the paper starts from CarSim's vehicle configuration).
//!
//! The mapping itself is `dynamics::reference::model::nominal_vehicle7` (whole-car mass,
//! inertia and CG position, tracks, roll-stiffness split and roll mode, steering ratio,
//! Ackermann, compliance steer, effective rolling radius, wheel and brake data, the PAC2002
//! coefficients in Vehicle7's sign convention, tyre relaxation, drag). It sits beside the
//! reference model, not here, because the safety filter (its FMU's default prediction set),
//! the RL environment and dynamics' own agreement tests use the same mapping, and none of them
//! may depend on `learn`: one mapping, used by all of them.

use dynamics::reference::model::nominal_vehicle7;
use dynamics::reference::params::RefParams;
use dynamics::ParameterSet;

/// The reference car (the `reference` FMU's default Ford Escort set) as a Vehicle7
/// parameter set.
pub fn reference_vehicle() -> ParameterSet {
    nominal_vehicle7(&RefParams::escort())
}
