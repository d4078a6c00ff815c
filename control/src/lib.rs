//! Algorithms that decide brake pressures, free of FMI: the target yaw rate the controllers
//! track, the baseline feed-forward + PID ESC, the inference of an exported RL policy and the
//! predictive safety filter. The maneuvers they are tested on are the `maneuver` crate's.

pub mod baseline;
pub mod fault;
pub mod policy;
pub mod safety_filter;
pub mod target;
