//! The physical ranges of the signals at our FMU interfaces (CONVENTIONS.md names, our
//! units), declared once: every Real input of our FMUs takes its min/max from here
//! ([`crate::Variable::signal_range`]), so that fmi2SetReal refuses values no vehicle
//! produces (1e300 rad/s steering) instead of propagating them. The bounds are generous:
//! they catch nonsense, not a spinning car.

use std::f64::consts::PI;

/// `(name, min, max)`; a `_fl`.. `_rr` wheel suffix is stripped before the lookup.
const RANGES: &[(&str, f64, f64)] = &[
    // driver and target
    ("steering_wheel_angle", -20.0, 20.0), // rad: ±1146 deg, beyond any steering lock
    ("yaw_rate_target", -20.0, 20.0),      // rad/s
    // body motion
    ("vx", -100.0, 100.0),     // m/s: ±360 km/h
    ("vy", -100.0, 100.0),     // m/s
    ("ax", -100.0, 100.0),     // m/s^2: ±10 g
    ("ay", -100.0, 100.0),     // m/s^2
    ("yaw_rate", -20.0, 20.0), // rad/s
    ("beta", -PI, PI),         // rad: atan2
    ("yaw", -1e4, 1e4),        // rad: 1600 turns
    ("x", -1e7, 1e7),          // m
    ("y", -1e7, 1e7),          // m
    // wheels
    ("wheel_speed", -2000.0, 2000.0), // rad/s: 600 m/s on a 0.3 m wheel
    ("brake_pressure", 0.0, 200.0),   // bar (CONVENTIONS.md)
    ("brake_pressure_actual", 0.0, 200.0),
    ("brake_pressure_ai", 0.0, 200.0),
    ("brake_pressure_in", 0.0, 200.0),
    ("drive_torque", -10_000.0, 10_000.0), // N.m at the wheel
];

/// The physical range of the interface signal `name` (wheel suffix stripped), if it is one.
pub fn signal_range(name: &str) -> Option<(f64, f64)> {
    let base = ["_fl", "_fr", "_rl", "_rr"]
        .iter()
        .find_map(|s| name.strip_suffix(s))
        .unwrap_or(name);
    RANGES
        .iter()
        .find(|(n, _, _)| *n == base)
        .map(|&(_, lo, hi)| (lo, hi))
}

/// A value for a message: shortest form, exponent notation beyond 1e15 (1e300, not 301
/// digits).
pub fn compact(x: f64) -> String {
    if x.is_finite() && x != 0.0 && !(1e-5..1e15).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_compact_values() {
        assert_eq!(signal_range("brake_pressure_rr"), Some((0.0, 200.0)));
        assert_eq!(signal_range("drive_torque_fl"), Some((-10_000.0, 10_000.0)));
        assert_eq!(signal_range("wheel_speed_fr"), Some((-2000.0, 2000.0)));
        assert_eq!(signal_range("mu"), None);
        assert_eq!(compact(1e300), "1e300");
        assert_eq!(compact(-2.5e-7), "-2.5e-7");
        assert_eq!(compact(25.0), "25");
        assert_eq!(compact(f64::NAN), "NaN");
    }
}
