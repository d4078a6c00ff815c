//! The start guess of a calibration: the reference vehicle's configuration mapped onto
//! Vehicle7's parameters (as the paper starts from CarSim's vehicle configuration).
//!
//! The mapping (`dynamics::reference::model::nominal_vehicle7`: whole-car mass, inertia and
//! CG position, tracks, roll-stiffness split, steering ratio, Ackermann, compliance steer,
//! effective rolling radius, wheel and brake data, the PAC2002 coefficients in Vehicle7's sign
//! convention, drag) still sits in dynamics while that file is being split; it moves here
//! afterwards.

use dynamics::reference::model::nominal_vehicle7;
use dynamics::reference::params::RefParams;
use dynamics::ParameterSet;

/// The reference car (the `reference` FMU's default Ford Escort set) as a Vehicle7
/// parameter set.
pub fn reference_vehicle() -> ParameterSet {
    nominal_vehicle7(&RefParams::escort())
}
