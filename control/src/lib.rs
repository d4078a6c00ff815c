//! Algorithms that decide brake pressures, free of FMI: the target yaw rate the controllers
//! track and the baseline feed-forward + PID ESC (later: policy inference, safety filter).
//! The maneuvers they are tested on are the `maneuver` crate's.

pub mod baseline;
pub mod target;
