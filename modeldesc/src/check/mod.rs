//! The FMI 2.0 rule checker, applied before writing so that no FMU ships a description that a
//! tool (FMPy's `validate_fmu`, the official XSD) would refuse. Every problem is reported, not
//! just the first, each with a short rule id and the variable it concerns.
//!
//! Rule ids (see [`RULES`]): the standard's references are to FMI 2.0.4, section 2.2. The
//! rules are grouped by what they look at, one file each: `header.rs` (the root attributes,
//! units, types, log categories, default experiment), `variables.rs` (each ScalarVariable),
//! `structure.rs` (ModelStructure) and [`syntax`] (names and XML characters). There are rules only for what
//! the types of this crate can express, which is what yawguard's FMUs declare (see
//! [`crate::types`]): features they never emit (ModelExchange attributes, structured names,
//! exposed states and their derivatives, dependency lists, the independent variable, source
//! files, a generation date) have neither fields nor rules.

mod header;
mod structure;
pub mod syntax;
mod variables;

use std::fmt;

use crate::types::*;
use syntax::is_xml_char;
pub use syntax::{is_c_identifier, name_syntax};

/// One broken rule: which variable (if any), a short rule id, and what is wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The variable's name, when the problem concerns one variable.
    pub variable: Option<String>,
    /// A short, stable rule id from [`RULES`], such as `"causality-variability"`.
    pub rule: &'static str,
    /// What is wrong and what was expected.
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.variable {
            Some(v) => write!(f, "variable \"{v}\" [{}]: {}", self.rule, self.message),
            None => write!(f, "[{}]: {}", self.rule, self.message),
        }
    }
}

/// Every rule id the checker can report, with a one-line summary (for documentation and
/// for tests that make sure each rule has an example it rejects).
pub const RULES: &[(&str, &str)] = &[
    ("fmi-version", "fmiVersion is \"2.0\""),
    ("model-name", "modelName is not empty"),
    ("guid", "guid is not empty"),
    (
        "model-identifier",
        "modelIdentifier is a non-empty C identifier",
    ),
    (
        "xml-char",
        "strings hold only characters XML 1.0 can carry (no NUL, no C0 controls but tab/LF/CR)",
    ),
    (
        "fmu-state",
        "canSerializeFMUstate requires canGetAndSetFMUstate",
    ),
    ("unit-unique", "unit names are unique and not empty"),
    (
        "unit-factor",
        "BaseUnit and DisplayUnit factors are finite and non-zero, offsets finite",
    ),
    (
        "display-unit",
        "display unit names are unique within their unit and not empty",
    ),
    (
        "type-unique",
        "type names are unique, not empty, and differ from every variable name",
    ),
    (
        "enum-items",
        "an enumeration type has items with unique names and unique values",
    ),
    (
        "log-category",
        "log category names are unique and not empty",
    ),
    (
        "default-experiment",
        "startTime < stopTime, tolerance > 0, stepSize > 0, all finite",
    ),
    (
        "model-variables",
        "ModelVariables has at least one ScalarVariable (the schema requires one)",
    ),
    ("name-empty", "variable names are not empty"),
    ("name-unique", "variable names are unique"),
    (
        "name-syntax",
        "names follow the flat naming convention (no control characters)",
    ),
    (
        "value-reference-unique",
        "value references are unique per base type (Integer and Enumeration share one)",
    ),
    (
        "causality-variability",
        "the causality/variability combination is legal",
    ),
    ("type-variability", "only Real variables may be continuous"),
    (
        "initial-allowed",
        "initial is allowed for the causality/variability (none for input and independent)",
    ),
    (
        "start-required",
        "a start value is given for initial exact/approx, inputs, parameters and constants",
    ),
    ("start-forbidden", "no start value for initial calculated"),
    ("finite", "no NaN or infinite start/min/max/nominal"),
    ("min-max", "min <= max"),
    ("start-range", "min <= start <= max"),
    ("nominal-positive", "nominal > 0"),
    (
        "input-range",
        "a Real input declares min and max (yawguard: inputs refuse values outside their physical range)",
    ),
    (
        "unit-declared",
        "a Real's unit is declared in UnitDefinitions",
    ),
    (
        "display-unit-declared",
        "a Real's displayUnit is a DisplayUnit of its unit",
    ),
    (
        "declared-type",
        "declaredType names a TypeDefinition of the same base type",
    ),
    (
        "enum-value",
        "Enumeration start/min/max are item values of the declared type",
    ),
    ("unknown-index", "ModelStructure indices are in range"),
    (
        "outputs",
        "Outputs lists exactly the causality=output variables, ascending",
    ),
    (
        "initial-unknowns",
        "InitialUnknowns lists exactly the expected variables, ascending",
    ),
];

/// Applies the FMI 2.0 rules to `md`; `Err` lists every problem found.
pub fn check(md: &ModelDescription) -> Result<(), Vec<Problem>> {
    let mut c = Checker {
        md,
        problems: Vec::new(),
    };
    c.header();
    c.units();
    c.types();
    c.log_categories();
    c.default_experiment();
    c.variables();
    c.structure();
    if c.problems.is_empty() {
        Ok(())
    } else {
        Err(c.problems)
    }
}

/// Collects problems while walking one description; each rule family adds its methods in its
/// own module.
struct Checker<'a> {
    md: &'a ModelDescription,
    problems: Vec<Problem>,
}

/// The base type of a variable or simple type, for declaredType and value-reference rules.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Base {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl Base {
    fn of_kind(k: &VariableKind) -> Base {
        match k {
            VariableKind::Real(_) => Base::Real,
            VariableKind::Integer(_) => Base::Integer,
            VariableKind::Boolean { .. } => Base::Boolean,
            VariableKind::String { .. } => Base::String,
            VariableKind::Enumeration(_) => Base::Enumeration,
        }
    }

    fn of_type(k: &SimpleTypeKind) -> Base {
        match k {
            SimpleTypeKind::Real { .. } => Base::Real,
            SimpleTypeKind::Integer { .. } => Base::Integer,
            SimpleTypeKind::Boolean => Base::Boolean,
            SimpleTypeKind::String => Base::String,
            SimpleTypeKind::Enumeration { .. } => Base::Enumeration,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Base::Real => "Real",
            Base::Integer => "Integer",
            Base::Boolean => "Boolean",
            Base::String => "String",
            Base::Enumeration => "Enumeration",
        }
    }

    /// The value-reference space: Integer and Enumeration share fmi2GetInteger.
    fn vr_space(self) -> &'static str {
        match self {
            Base::Enumeration => "Integer",
            b => b.name(),
        }
    }
}

impl Checker<'_> {
    fn top(&mut self, rule: &'static str, message: String) {
        self.problems.push(Problem {
            variable: None,
            rule,
            message,
        });
    }

    fn var(&mut self, name: &str, rule: &'static str, message: String) {
        self.problems.push(Problem {
            variable: Some(name.to_string()),
            rule,
            message,
        });
    }

    /// Refuses characters XML 1.0 cannot represent (quick-xml escapes `<>&'"` and tab/LF/CR
    /// as character references, so those are fine).
    fn xml_chars(&mut self, variable: Option<&str>, what: &str, s: &str) {
        if let Some(ch) = s.chars().find(|&ch| !is_xml_char(ch)) {
            let message = format!(
                "{what} {s:?} contains the character U+{:04X}, which XML 1.0 cannot carry",
                ch as u32
            );
            match variable {
                Some(v) => self.var(v, "xml-char", message),
                None => self.top("xml-char", message),
            }
        }
    }

    fn opt_xml_chars(&mut self, variable: Option<&str>, what: &str, s: Option<&String>) {
        if let Some(s) = s {
            self.xml_chars(variable, what, s);
        }
    }
}

fn fmt_f(x: Option<f64>) -> String {
    x.map(|x| x.to_string()).unwrap_or_else(|| "-".into())
}

fn fmt_i(x: Option<i32>) -> String {
    x.map(|x| x.to_string()).unwrap_or_else(|| "-".into())
}
