//! Rules on each ScalarVariable: names and value references, causality, variability,
//! initial and start, and the type element (declared type, units, ranges, finiteness).

use std::collections::HashMap;

use super::syntax::name_syntax;
use super::{fmt_f, fmt_i, Base, Checker};
use crate::types::*;

impl<'a> Checker<'a> {
    fn find_type(&self, name: &str) -> Option<&'a SimpleType> {
        self.md.type_definitions.iter().find(|t| t.name == name)
    }

    pub(super) fn variables(&mut self) {
        let md = self.md;
        let mut names: HashMap<&str, usize> = HashMap::new();
        let mut vrs: HashMap<(&'static str, u32), &str> = HashMap::new();
        if md.model_variables.is_empty() {
            self.top(
                "model-variables",
                "ModelVariables must have at least one ScalarVariable".into(),
            );
        }
        for (i, v) in md.model_variables.iter().enumerate() {
            let n = v.name.as_str();
            // Names.
            if n.is_empty() {
                self.top(
                    "name-empty",
                    format!("variable {} (index {}) has an empty name", i, i + 1),
                );
            } else if let Some(first) = names.get(n) {
                self.var(
                    n,
                    "name-unique",
                    format!(
                        "the name is used by variables {} and {} (1-based indices)",
                        first + 1,
                        i + 1
                    ),
                );
            } else {
                names.insert(n, i);
            }
            self.xml_chars(Some(n), "name", n);
            self.opt_xml_chars(Some(n), "description", v.description.as_ref());
            if !n.is_empty() {
                if let Err(why) = name_syntax(n) {
                    self.var(n, "name-syntax", why);
                }
            }

            // Value references.
            let base = Base::of_kind(&v.kind);
            if let Some(other) = vrs.insert((base.vr_space(), v.value_reference), n) {
                self.var(
                    n,
                    "value-reference-unique",
                    format!(
                        "{} value reference {} is already used by variable {other:?} (aliases are \
                         not supported)",
                        base.vr_space(),
                        v.value_reference
                    ),
                );
            }

            self.causality_and_start(v);

            self.kind(v);
        }
    }

    /// Causality, variability, initial and the presence of a start value.
    fn causality_and_start(&mut self, v: &ScalarVariable) {
        let n = v.name.as_str();
        let (c, var) = (v.causality, v.variability);
        if !combination_allowed(c, var) {
            self.var(
                n,
                "causality-variability",
                format!(
                    "causality=\"{}\" with variability=\"{}\" is not allowed",
                    c.as_str(),
                    var.as_str()
                ),
            );
            // initial and start rules are undefined for an illegal combination.
            return;
        }
        if var == Variability::Continuous && !matches!(v.kind, VariableKind::Real(_)) {
            self.var(
                n,
                "type-variability",
                format!(
                    "a {} variable cannot be continuous (use discrete, or a Real)",
                    v.kind.type_name()
                ),
            );
        }
        if let Some(init) = v.initial {
            let allowed = allowed_initials(c, var);
            if !allowed.contains(&init) {
                let list: Vec<&str> = allowed.iter().map(|i| i.as_str()).collect();
                self.var(
                    n,
                    "initial-allowed",
                    format!(
                        "initial=\"{}\" is not allowed for causality=\"{}\" variability=\"{}\" \
                         (allowed: {})",
                        init.as_str(),
                        c.as_str(),
                        var.as_str(),
                        if list.is_empty() {
                            "none, the attribute must be absent".to_string()
                        } else {
                            list.join(", ")
                        }
                    ),
                );
                return;
            }
        }
        let eff = v.effective_initial();
        let has_start = v.kind.has_start();
        let needs = matches!(eff, Some(Initial::Exact | Initial::Approx))
            || c == Causality::Input
            || c == Causality::Parameter
            || var == Variability::Constant;
        let forbidden = eff == Some(Initial::Calculated);
        if needs && !has_start {
            let why = if c == Causality::Input {
                "an input".to_string()
            } else if var == Variability::Constant {
                "a constant".to_string()
            } else if c == Causality::Parameter {
                "a parameter".to_string()
            } else {
                format!("initial=\"{}\"", eff.map(|i| i.as_str()).unwrap_or("?"))
            };
            self.var(n, "start-required", format!("{why} needs a start value"));
        }
        if forbidden && has_start {
            let why = format!(
                "initial=\"calculated\"{}",
                if v.initial.is_none() {
                    " (the default for this causality/variability)"
                } else {
                    ""
                }
            );
            self.var(
                n,
                "start-forbidden",
                format!("{why} must not have a start value"),
            );
        }
    }

    /// The type element: declared type, units, ranges, finiteness.
    fn kind(&mut self, v: &ScalarVariable) {
        let n = v.name.as_str();
        let base = Base::of_kind(&v.kind);
        let declared = match &v.kind {
            VariableKind::Real(a) => a.declared_type.as_deref(),
            VariableKind::Integer(a) => a.declared_type.as_deref(),
            VariableKind::Enumeration(a) => Some(a.declared_type.as_str()),
            VariableKind::Boolean { .. } | VariableKind::String { .. } => None,
        };
        let ty = match declared {
            None => None,
            Some(d) => match self.find_type(d) {
                None => {
                    self.var(
                        n,
                        "declared-type",
                        format!("declaredType {d:?} is not in TypeDefinitions"),
                    );
                    None
                }
                Some(t) if Base::of_type(&t.kind) != base => {
                    self.var(
                        n,
                        "declared-type",
                        format!(
                            "declaredType {d:?} is a {} type, the variable a {}",
                            Base::of_type(&t.kind).name(),
                            base.name()
                        ),
                    );
                    None
                }
                Some(t) => Some(t),
            },
        };
        if let Some(d) = declared {
            self.xml_chars(Some(n), "declaredType", d);
        }
        match &v.kind {
            VariableKind::Real(a) => self.real(v, a, ty),
            VariableKind::Integer(a) => {
                self.opt_xml_chars(Some(n), "quantity", a.quantity.as_ref());
                let (tmin, tmax) = match ty.map(|t| &t.kind) {
                    Some(SimpleTypeKind::Integer { min, max, .. }) => (*min, *max),
                    _ => (None, None),
                };
                self.int_range(n, a.min.or(tmin), a.max.or(tmax), a.start);
            }
            VariableKind::Enumeration(a) => {
                self.opt_xml_chars(Some(n), "quantity", a.quantity.as_ref());
                if let Some(SimpleTypeKind::Enumeration { items, .. }) = ty.map(|t| &t.kind) {
                    for (attr, x) in [("start", a.start), ("min", a.min), ("max", a.max)] {
                        if let Some(x) = x {
                            if !items.iter().any(|it| it.value == x) {
                                let values: Vec<String> =
                                    items.iter().map(|it| it.value.to_string()).collect();
                                self.var(
                                    n,
                                    "enum-value",
                                    format!(
                                        "{attr} {x} is not an item value of {:?} (values: {})",
                                        a.declared_type,
                                        values.join(", ")
                                    ),
                                );
                            }
                        }
                    }
                    let lo = items.iter().map(|it| it.value).min();
                    let hi = items.iter().map(|it| it.value).max();
                    self.int_range(n, a.min.or(lo), a.max.or(hi), a.start);
                } else {
                    self.int_range(n, a.min, a.max, a.start);
                }
            }
            VariableKind::Boolean { .. } => {}
            VariableKind::String { start } => {
                self.opt_xml_chars(Some(n), "start", start.as_ref());
            }
        }
    }

    fn int_range(&mut self, n: &str, min: Option<i32>, max: Option<i32>, start: Option<i32>) {
        if let (Some(lo), Some(hi)) = (min, max) {
            if lo > hi {
                self.var(n, "min-max", format!("min {lo} > max {hi}"));
                return;
            }
        }
        if let Some(s) = start {
            if min.is_some_and(|lo| s < lo) || max.is_some_and(|hi| s > hi) {
                self.var(
                    n,
                    "start-range",
                    format!("start {s} is outside [{}, {}]", fmt_i(min), fmt_i(max)),
                );
            }
        }
    }

    fn real(&mut self, v: &ScalarVariable, a: &RealAttrs, ty: Option<&SimpleType>) {
        let n = v.name.as_str();
        self.opt_xml_chars(Some(n), "quantity", a.quantity.as_ref());
        self.opt_xml_chars(Some(n), "unit", a.unit.as_ref());
        self.opt_xml_chars(Some(n), "displayUnit", a.display_unit.as_ref());
        let (tunit, tdisplay, tmin, tmax, tnominal) = match ty.map(|t| &t.kind) {
            Some(SimpleTypeKind::Real {
                unit,
                display_unit,
                min,
                max,
                nominal,
                ..
            }) => (unit.as_ref(), display_unit.as_ref(), *min, *max, *nominal),
            _ => (None, None, None, None, None),
        };
        // Effective attributes: the variable's own, else the declared type's.
        let unit = a.unit.as_ref().or(tunit);
        let display = a.display_unit.as_ref().or(tdisplay);
        // Only report unit problems the type definition did not already report.
        if a.unit.is_some() || a.display_unit.is_some() {
            self.unit_refs(Some(n), unit, display);
        }

        let mut finite = true;
        for (attr, x) in [
            ("start", a.start),
            ("min", a.min),
            ("max", a.max),
            ("nominal", a.nominal),
        ] {
            if let Some(x) = x {
                if !x.is_finite() {
                    finite = false;
                    self.var(n, "finite", format!("{attr} is {x}, must be finite"));
                }
            }
        }
        let (min, max, nominal) = (a.min.or(tmin), a.max.or(tmax), a.nominal.or(tnominal));
        if finite
            && [min, max, nominal]
                .iter()
                .all(|x| x.is_none_or(f64::is_finite))
        {
            let mut range_ok = true;
            if let (Some(lo), Some(hi)) = (min, max) {
                if lo > hi {
                    range_ok = false;
                    self.var(n, "min-max", format!("min {lo} > max {hi}"));
                }
            }
            if let (true, Some(s)) = (range_ok, a.start) {
                if min.is_some_and(|lo| s < lo) || max.is_some_and(|hi| s > hi) {
                    self.var(
                        n,
                        "start-range",
                        format!("start {s} is outside [{}, {}]", fmt_f(min), fmt_f(max)),
                    );
                }
            }
            if let Some(nom) = nominal {
                if nom <= 0.0 {
                    self.var(n, "nominal-positive", format!("nominal {nom} must be > 0"));
                }
            }
        }
        if v.causality == Causality::Input && (min.is_none() || max.is_none()) {
            self.var(
                n,
                "input-range",
                format!(
                    "a Real input declares its physical range (min {}, max {}): values outside are refused",
                    fmt_f(min),
                    fmt_f(max)
                ),
            );
        }
    }
}
