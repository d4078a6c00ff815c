//! Units as an FMU declares them: a variable's `unit` names a `<Unit>` of the
//! modelDescription's `UnitDefinitions`, whose `<BaseUnit>` gives the SI exponents and the
//! affine map to SI (`value_SI = factor * value + offset`). Two units convert into each
//! other when their exponents agree; the conversion is then `to = gain * from + offset`.

use fmi_rs::model_description::Unit;

/// A resolved unit: its name, SI exponents (kg, m, s, A, K, mol, cd, rad), factor, offset.
#[derive(Debug, Clone, PartialEq)]
pub struct UnitDef {
    /// The unit's name (`km/h`).
    pub name: String,
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
    /// `value_SI = factor * value + offset`.
    pub factor: f64,
    /// See `factor`.
    pub offset: f64,
}

impl UnitDef {
    /// The definition of fmi-rs's `<Unit>` `u`; `None` without a `<BaseUnit>` or with a
    /// factor that is zero or not finite.
    pub fn from_fmi(u: &Unit) -> Option<UnitDef> {
        let b = u.baseUnit.as_ref()?;
        Self::checked(
            &u.name,
            [b.kg, b.m, b.s, b.A, b.K, b.mol, b.cd, b.rad],
            b.factor,
            b.offset,
        )
    }

    fn checked(name: &str, exponents: [i32; 8], factor: f64, offset: f64) -> Option<UnitDef> {
        (factor.is_finite() && factor != 0.0 && offset.is_finite()).then(|| UnitDef {
            name: name.to_string(),
            exponents,
            factor,
            offset,
        })
    }

    /// Every `<Unit>` of the `<UnitDefinitions>` of a modelDescription's XML tree that has a
    /// usable `<BaseUnit>`. (fmi-rs 0.3.4 looks for a misspelt `UnitDefintions` element and
    /// so never returns any; the master reads them from the tree fmi-rs parses.)
    pub fn from_tree(doc: &roxmltree::Document) -> Vec<UnitDef> {
        let root = doc.root_element();
        let Some(defs) = root.children().find(|n| n.has_tag_name("UnitDefinitions")) else {
            return Vec::new();
        };
        defs.children()
            .filter(|n| n.has_tag_name("Unit"))
            .filter_map(|u| {
                let name = u.attribute("name")?;
                let b = u.children().find(|n| n.has_tag_name("BaseUnit"))?;
                let int = |a: &str| -> Option<i32> {
                    b.attribute(a).map_or(Some(0), |v| v.trim().parse().ok())
                };
                let real = |a: &str, d: f64| -> Option<f64> {
                    b.attribute(a).map_or(Some(d), |v| v.trim().parse().ok())
                };
                let e = [
                    int("kg")?,
                    int("m")?,
                    int("s")?,
                    int("A")?,
                    int("K")?,
                    int("mol")?,
                    int("cd")?,
                    int("rad")?,
                ];
                Self::checked(name, e, real("factor", 1.0)?, real("offset", 0.0)?)
            })
            .collect()
    }

    /// The exponents written as a product of SI units, e.g. `m.s-1`, for messages.
    pub fn dimension(&self) -> String {
        const NAMES: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];
        let parts: Vec<String> = NAMES
            .iter()
            .zip(self.exponents)
            .filter(|(_, e)| *e != 0)
            .map(|(n, e)| {
                if e == 1 {
                    n.to_string()
                } else {
                    format!("{n}{e}")
                }
            })
            .collect();
        if parts.is_empty() {
            "1".into()
        } else {
            parts.join(".")
        }
    }
}

/// An affine map `to = gain * from + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// Gain.
    pub gain: f64,
    /// Offset.
    pub offset: f64,
}

impl Affine {
    /// The identity.
    pub const IDENTITY: Affine = Affine {
        gain: 1.0,
        offset: 0.0,
    };

    /// Whether this is the identity up to rounding (1e-12 relative).
    pub fn is_identity(&self) -> bool {
        (self.gain - 1.0).abs() <= 1e-12 && self.offset.abs() <= 1e-12
    }

    /// The inverse map (`from = (to - offset) / gain`).
    pub fn inverse(&self) -> Affine {
        Affine {
            gain: 1.0 / self.gain,
            offset: -self.offset / self.gain,
        }
    }

    /// `self` after `first`: x -> self(first(x)).
    pub fn after(&self, first: Affine) -> Affine {
        Affine {
            gain: self.gain * first.gain,
            offset: self.gain * first.offset + self.offset,
        }
    }

    /// Applies the map.
    #[inline]
    pub fn apply(&self, x: f64) -> f64 {
        self.gain * x + self.offset
    }
}

/// What comparing the units of two ends gives.
#[derive(Debug, Clone, PartialEq)]
pub enum Conversion {
    /// Nothing to do: the same unit name, or a unit missing on one end (no claim made).
    Same,
    /// Different units of the same dimension: convert with this map.
    Convert(Affine),
    /// Different dimensions (deg/s into m): refuse.
    Incompatible {
        /// The source unit and its dimension.
        from: String,
        /// The destination unit and its dimension.
        to: String,
    },
    /// Different names, and at least one has no usable definition: warn, do not convert.
    Unresolved {
        /// The names that have no definition.
        names: Vec<String>,
    },
}

/// Compares the unit of a source with the unit of a destination (names as declared, with
/// their definitions where the FMU gives them).
pub fn compare(
    from: Option<&str>,
    from_def: Option<&UnitDef>,
    to: Option<&str>,
    to_def: Option<&UnitDef>,
) -> Conversion {
    let (Some(fu), Some(tu)) = (from, to) else {
        return Conversion::Same;
    };
    if fu == tu {
        return Conversion::Same;
    }
    match (from_def, to_def) {
        (Some(f), Some(t)) => {
            if f.exponents != t.exponents {
                return Conversion::Incompatible {
                    from: format!("{fu} ({})", f.dimension()),
                    to: format!("{tu} ({})", t.dimension()),
                };
            }
            // SI = f.factor * x + f.offset; to = (SI - t.offset) / t.factor
            let gain = f.factor / t.factor;
            let offset = (f.offset - t.offset) / t.factor;
            let a = Affine { gain, offset };
            if a.is_identity() {
                Conversion::Same
            } else {
                Conversion::Convert(a)
            }
        }
        _ => Conversion::Unresolved {
            names: [(fu, from_def), (tu, to_def)]
                .iter()
                .filter(|(_, d)| d.is_none())
                .map(|(n, _)| n.to_string())
                .collect(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn def(name: &str, e: [i32; 8], factor: f64, offset: f64) -> UnitDef {
        UnitDef {
            name: name.into(),
            exponents: e,
            factor,
            offset,
        }
    }

    #[test]
    fn conversions_follow_the_base_units() {
        let ms = def("m/s", [0, 1, -1, 0, 0, 0, 0, 0], 1.0, 0.0);
        let kmh = def("km/h", [0, 1, -1, 0, 0, 0, 0, 0], 1.0 / 3.6, 0.0);
        let degps = def(
            "deg/s",
            [0, 0, -1, 0, 0, 0, 0, 1],
            std::f64::consts::PI / 180.0,
            0.0,
        );
        let m = def("m", [0, 1, 0, 0, 0, 0, 0, 0], 1.0, 0.0);
        let k = def("K", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 0.0);
        let c = def("degC", [0, 0, 0, 0, 1, 0, 0, 0], 1.0, 273.15);
        let Conversion::Convert(a) = compare(Some("km/h"), Some(&kmh), Some("m/s"), Some(&ms))
        else {
            panic!()
        };
        assert!((a.apply(36.0) - 10.0).abs() < 1e-12);
        assert!((a.inverse().apply(10.0) - 36.0).abs() < 1e-12);
        let Conversion::Convert(a) = compare(Some("degC"), Some(&c), Some("K"), Some(&k)) else {
            panic!()
        };
        assert!((a.apply(20.0) - 293.15).abs() < 1e-12);
        assert!(matches!(
            compare(Some("deg/s"), Some(&degps), Some("m"), Some(&m)),
            Conversion::Incompatible { .. }
        ));
        assert_eq!(
            compare(Some("furlong"), None, Some("m"), Some(&m)),
            Conversion::Unresolved {
                names: vec!["furlong".into()]
            }
        );
        assert_eq!(compare(Some("m"), None, Some("m"), None), Conversion::Same);
        assert_eq!(compare(None, None, Some("m"), Some(&m)), Conversion::Same);
        assert_eq!(degps.dimension(), "s-1.rad");
    }
}
