//! The units yawguard's FMUs use, declared once: name, SI base-unit exponents and display
//! units. An FMU's `UnitDefinitions` is built from the units its variables name.

use crate::types::{BaseUnit, DisplayUnit, Unit};

const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

/// One known unit: (name, base unit, display units as (name, factor)).
type Known = (&'static str, BaseUnit, &'static [(&'static str, f64)]);

/// Every unit yawguard's FMUs may name.
const KNOWN: &[Known] = &[
    ("1", BaseUnit::si(0, 0, 0, 0), &[("%", 100.0)]),
    ("s", BaseUnit::si(0, 0, 1, 0), &[("ms", 1e3)]),
    ("1/s", BaseUnit::si(0, 0, -1, 0), &[]),
    ("Hz", BaseUnit::si(0, 0, -1, 0), &[]),
    ("m", BaseUnit::si(0, 1, 0, 0), &[("mm", 1e3), ("km", 1e-3)]),
    ("m2", BaseUnit::si(0, 2, 0, 0), &[]),
    ("m/s", BaseUnit::si(0, 1, -1, 0), &[("km/h", 3.6)]),
    ("m/s2", BaseUnit::si(0, 1, -2, 0), &[]),
    ("s2/m", BaseUnit::si(0, -1, 2, 0), &[]),
    // heave per longitudinal acceleration, and per squared lateral acceleration
    ("s2", BaseUnit::si(0, 0, 2, 0), &[]),
    ("s4/m", BaseUnit::si(0, -1, 4, 0), &[]),
    ("rad", BaseUnit::si(0, 0, 0, 1), &[("deg", DEG_PER_RAD)]),
    (
        "rad/s",
        BaseUnit::si(0, 0, -1, 1),
        &[("deg/s", DEG_PER_RAD)],
    ),
    (
        "rad/s2",
        BaseUnit::si(0, 0, -2, 1),
        &[("deg/s2", DEG_PER_RAD)],
    ),
    ("1/rad", BaseUnit::si(0, 0, 0, -1), &[]),
    ("rad/m", BaseUnit::si(0, -1, 0, 1), &[]),
    ("1/rad2", BaseUnit::si(0, 0, 0, -2), &[]),
    ("rad/N", BaseUnit::si(-1, -1, 2, 1), &[]),
    ("kg", BaseUnit::si(1, 0, 0, 0), &[]),
    ("kg.m2", BaseUnit::si(1, 2, 0, 0), &[]),
    ("kg/m3", BaseUnit::si(1, -3, 0, 0), &[]),
    ("N", BaseUnit::si(1, 1, -2, 0), &[("kN", 1e-3)]),
    ("N/m", BaseUnit::si(1, 0, -2, 0), &[]),
    ("N.s/m", BaseUnit::si(1, 0, -1, 0), &[]),
    ("N/rad", BaseUnit::si(1, 1, -2, -1), &[]),
    ("N.m", BaseUnit::si(1, 2, -2, 0), &[]),
    ("N.m/rad", BaseUnit::si(1, 2, -2, -1), &[]),
    ("N.m.s/rad", BaseUnit::si(1, 2, -1, -1), &[]),
    ("Pa", BaseUnit::si(1, -1, -2, 0), &[("bar", 1e-5)]),
    // 1 bar = 1e5 Pa: brake pressures at every FMU interface (CONVENTIONS.md).
    (
        "bar",
        BaseUnit::si(1, -1, -2, 0).scaled(1e5),
        &[("MPa", 0.1)],
    ),
    ("bar/s", BaseUnit::si(1, -1, -3, 0).scaled(1e5), &[]),
    // Brake gain: torque per pressure, N.m/bar = 1e-5 m3.
    ("N.m/bar", BaseUnit::si(0, 3, 0, 0).scaled(1e-5), &[]),
];

/// The definition of a unit yawguard knows, or `None`.
pub fn lookup(name: &str) -> Option<Unit> {
    KNOWN
        .iter()
        .find(|(n, _, _)| *n == name)
        .map(|(n, base, displays)| Unit {
            name: (*n).to_string(),
            base_unit: Some(*base),
            display_units: displays
                .iter()
                .map(|(d, f)| DisplayUnit {
                    name: (*d).to_string(),
                    factor: *f,
                    offset: 0.0,
                })
                .collect(),
        })
}

/// Names of every known unit, for error messages.
pub fn known_names() -> Vec<&'static str> {
    KNOWN.iter().map(|(n, _, _)| *n).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bar_is_1e5_pascal() {
        let bar = lookup("bar").unwrap().base_unit.unwrap();
        let pa = lookup("Pa").unwrap().base_unit.unwrap();
        assert_eq!((bar.kg, bar.m, bar.s), (pa.kg, pa.m, pa.s));
        assert_eq!(bar.factor, 1e5);
    }

    #[test]
    fn names_unique_and_unknown_refused() {
        let mut names = known_names();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(n, names.len());
        assert!(lookup("furlong").is_none());
    }
}
