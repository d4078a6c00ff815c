//! Rules on the description's root and definitions: fmiVersion, names and identifiers of
//! the model, the FMU-state capabilities, UnitDefinitions, TypeDefinitions, LogCategories
//! and the DefaultExperiment.

use std::collections::HashSet;

use super::syntax::is_c_identifier;
use super::Checker;
use crate::types::*;

impl Checker<'_> {
    pub(super) fn header(&mut self) {
        let md = self.md;
        if md.fmi_version != "2.0" {
            self.top(
                "fmi-version",
                format!("fmiVersion must be \"2.0\", not {:?}", md.fmi_version),
            );
        }
        if md.model_name.trim().is_empty() {
            self.top("model-name", "modelName must not be empty".into());
        }
        if md.guid.trim().is_empty() {
            self.top(
                "guid",
                "guid must not be empty (use derive_guid to compute it)".into(),
            );
        }
        let id = &md.co_simulation.model_identifier;
        if !is_c_identifier(id) {
            self.top(
                "model-identifier",
                format!(
                    "modelIdentifier {id:?} must be a C identifier ([A-Za-z_][A-Za-z0-9_]*): it \
                     prefixes the fmi2 functions and names the shared library"
                ),
            );
        }
        for (what, s) in [
            ("modelName", Some(&md.model_name)),
            ("guid", Some(&md.guid)),
            ("description", md.description.as_ref()),
            ("author", md.author.as_ref()),
            ("version", md.version.as_ref()),
            ("copyright", md.copyright.as_ref()),
            ("license", md.license.as_ref()),
            ("generationTool", md.generation_tool.as_ref()),
        ] {
            self.opt_xml_chars(None, what, s);
        }
        let cs = &md.co_simulation;
        if cs.can_serialize_fmu_state && !cs.can_get_and_set_fmu_state {
            self.top(
                "fmu-state",
                "canSerializeFMUstate=true requires canGetAndSetFMUstate=true".into(),
            );
        }
    }

    pub(super) fn units(&mut self) {
        let mut seen = HashSet::new();
        for u in &self.md.unit_definitions {
            if u.name.is_empty() {
                self.top("unit-unique", "a unit name must not be empty".into());
            } else if !seen.insert(u.name.as_str()) {
                self.top(
                    "unit-unique",
                    format!("unit {:?} is defined more than once", u.name),
                );
            }
            self.xml_chars(None, "unit name", &u.name);
            if let Some(b) = &u.base_unit {
                if !b.factor.is_finite() || b.factor == 0.0 || !b.offset.is_finite() {
                    self.top(
                        "unit-factor",
                        format!(
                            "unit {:?}: BaseUnit factor {} must be finite and non-zero and offset \
                             {} finite",
                            u.name, b.factor, b.offset
                        ),
                    );
                }
            }
            let mut dseen = HashSet::new();
            for d in &u.display_units {
                if d.name.is_empty() {
                    self.top(
                        "display-unit",
                        format!("unit {:?}: a DisplayUnit name must not be empty", u.name),
                    );
                } else if !dseen.insert(d.name.as_str()) {
                    self.top(
                        "display-unit",
                        format!(
                            "unit {:?}: DisplayUnit {:?} is defined more than once",
                            u.name, d.name
                        ),
                    );
                }
                self.xml_chars(None, "display unit name", &d.name);
                if !d.factor.is_finite() || d.factor == 0.0 || !d.offset.is_finite() {
                    self.top(
                        "unit-factor",
                        format!(
                            "unit {:?}, DisplayUnit {:?}: factor {} must be finite and non-zero \
                             and offset {} finite",
                            u.name, d.name, d.factor, d.offset
                        ),
                    );
                }
            }
        }
    }

    /// Whether `unit` is declared, and if `display` is given, whether it is one of its
    /// display units. Reports under `variable` (or at top level for type definitions).
    pub(super) fn unit_refs(
        &mut self,
        variable: Option<&str>,
        unit: Option<&String>,
        display: Option<&String>,
    ) {
        let md = self.md;
        let report = |c: &mut Self, rule, message| match variable {
            Some(v) => c.var(v, rule, message),
            None => c.top(rule, message),
        };
        let def = unit.and_then(|u| md.unit_definitions.iter().find(|d| &d.name == u));
        if let (Some(u), None) = (unit, def) {
            report(
                self,
                "unit-declared",
                format!("unit {u:?} is not declared in UnitDefinitions"),
            );
        }
        if let Some(d) = display {
            match (unit, def) {
                (None, _) => report(
                    self,
                    "display-unit-declared",
                    format!("displayUnit {d:?} is given without a unit"),
                ),
                (Some(u), Some(def)) if !def.display_units.iter().any(|x| &x.name == d) => report(
                    self,
                    "display-unit-declared",
                    format!("displayUnit {d:?} is not a DisplayUnit of unit {u:?}"),
                ),
                _ => {}
            }
        }
    }

    pub(super) fn types(&mut self) {
        let md = self.md;
        let mut seen = HashSet::new();
        for t in &md.type_definitions {
            if t.name.is_empty() {
                self.top("type-unique", "a type name must not be empty".into());
            } else if !seen.insert(t.name.as_str()) {
                self.top(
                    "type-unique",
                    format!("type {:?} is defined more than once", t.name),
                );
            }
            if md.model_variables.iter().any(|v| v.name == t.name) {
                self.var(
                    &t.name,
                    "type-unique",
                    format!(
                        "type {:?} has the name of a variable (the schema requires them to differ)",
                        t.name
                    ),
                );
            }
            self.xml_chars(None, "type name", &t.name);
            self.opt_xml_chars(None, "type description", t.description.as_ref());
            let what = format!("type {:?}", t.name);
            match &t.kind {
                SimpleTypeKind::Real {
                    quantity,
                    unit,
                    display_unit,
                    min,
                    max,
                    nominal,
                } => {
                    self.opt_xml_chars(None, "quantity", quantity.as_ref());
                    self.opt_xml_chars(None, "unit", unit.as_ref());
                    self.opt_xml_chars(None, "displayUnit", display_unit.as_ref());
                    self.unit_refs(None, unit.as_ref(), display_unit.as_ref());
                    let mut finite = true;
                    for (attr, x) in [("min", min), ("max", max), ("nominal", nominal)] {
                        if let Some(x) = x {
                            if !x.is_finite() {
                                finite = false;
                                self.top("finite", format!("{what}: {attr} is {x}"));
                            }
                        }
                    }
                    if finite {
                        if let (Some(lo), Some(hi)) = (min, max) {
                            if lo > hi {
                                self.top("min-max", format!("{what}: min {lo} > max {hi}"));
                            }
                        }
                        if let Some(n) = nominal {
                            if *n <= 0.0 {
                                self.top(
                                    "nominal-positive",
                                    format!("{what}: nominal {n} must be > 0"),
                                );
                            }
                        }
                    }
                }
                SimpleTypeKind::Integer { quantity, min, max } => {
                    self.opt_xml_chars(None, "quantity", quantity.as_ref());
                    if let (Some(lo), Some(hi)) = (min, max) {
                        if lo > hi {
                            self.top("min-max", format!("{what}: min {lo} > max {hi}"));
                        }
                    }
                }
                SimpleTypeKind::Boolean | SimpleTypeKind::String => {}
                SimpleTypeKind::Enumeration { quantity, items } => {
                    self.opt_xml_chars(None, "quantity", quantity.as_ref());
                    if items.is_empty() {
                        self.top(
                            "enum-items",
                            format!("{what}: an enumeration needs at least one Item"),
                        );
                    }
                    let mut names = HashSet::new();
                    let mut values = HashSet::new();
                    for it in items {
                        self.xml_chars(None, "item name", &it.name);
                        self.opt_xml_chars(None, "item description", it.description.as_ref());
                        if it.name.is_empty() {
                            self.top(
                                "enum-items",
                                format!("{what}: an item name must not be empty"),
                            );
                        } else if !names.insert(it.name.as_str()) {
                            self.top(
                                "enum-items",
                                format!("{what}: item name {:?} appears more than once", it.name),
                            );
                        }
                        if !values.insert(it.value) {
                            self.top(
                                "enum-items",
                                format!("{what}: item value {} appears more than once", it.value),
                            );
                        }
                    }
                }
            }
        }
    }

    pub(super) fn log_categories(&mut self) {
        let mut seen = HashSet::new();
        for c in &self.md.log_categories {
            if c.name.is_empty() {
                self.top(
                    "log-category",
                    "a log category name must not be empty".into(),
                );
            } else if !seen.insert(c.name.as_str()) {
                self.top(
                    "log-category",
                    format!("log category {:?} is declared more than once", c.name),
                );
            }
            self.xml_chars(None, "log category", &c.name);
            self.opt_xml_chars(None, "log category description", c.description.as_ref());
        }
    }

    pub(super) fn default_experiment(&mut self) {
        let Some(de) = &self.md.default_experiment else {
            return;
        };
        let mut finite = true;
        for (attr, x) in [
            ("startTime", de.start_time),
            ("stopTime", de.stop_time),
            ("tolerance", de.tolerance),
            ("stepSize", de.step_size),
        ] {
            if let Some(x) = x {
                if !x.is_finite() {
                    finite = false;
                    self.top(
                        "default-experiment",
                        format!("DefaultExperiment {attr} is {x}, must be finite"),
                    );
                }
            }
        }
        if !finite {
            return;
        }
        if let (Some(t0), Some(t1)) = (de.start_time, de.stop_time) {
            if t0 >= t1 {
                self.top(
                    "default-experiment",
                    format!("DefaultExperiment startTime {t0} must be < stopTime {t1}"),
                );
            }
        }
        if let Some(tol) = de.tolerance {
            if tol <= 0.0 {
                self.top(
                    "default-experiment",
                    format!("DefaultExperiment tolerance {tol} must be > 0"),
                );
            }
        }
        if let Some(h) = de.step_size {
            if h <= 0.0 {
                self.top(
                    "default-experiment",
                    format!("DefaultExperiment stepSize {h} must be > 0"),
                );
            }
        }
    }
}
