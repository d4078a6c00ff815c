//! The variable table: each FMU variable declared once, with its FMI attributes and its
//! accessors. The runtime get/set and the modelDescription.xml are both generated from it.

use modeldesc::{
    Causality, EnumerationAttrs, Initial, IntegerAttrs, RealAttrs, ScalarVariable, Variability,
    VariableKind,
};
use std::collections::HashMap;

type Get<M, T> = Box<dyn Fn(&M) -> T + Send + Sync>;
type Set<M, T> = Box<dyn Fn(&mut M, T) + Send + Sync>;

/// How the layer reads and writes one variable of model `M`.
pub enum Access<M> {
    /// A Real variable.
    Real {
        get: Get<M, f64>,
        set: Option<Set<M, f64>>,
    },
    /// An Integer or Enumeration variable.
    Integer {
        get: Get<M, i32>,
        set: Option<Set<M, i32>>,
    },
    /// A Boolean variable.
    Boolean {
        get: Get<M, bool>,
        set: Option<Set<M, bool>>,
    },
    /// A String variable.
    String {
        get: Get<M, String>,
        set: Option<Set<M, String>>,
    },
}

/// The four FMI base types, for value-reference namespaces and error messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum BaseType {
    Real,
    Integer,
    Boolean,
    String,
}

impl BaseType {
    /// The C type name, as in `fmi2GetReal`.
    pub fn name(self) -> &'static str {
        match self {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
            BaseType::Boolean => "Boolean",
            BaseType::String => "String",
        }
    }
}

/// One variable: its modelDescription entry and its accessors.
pub struct Variable<M> {
    /// The FMI attributes as written to modelDescription.xml.
    pub desc: ScalarVariable,
    /// The accessors.
    pub access: Access<M>,
}

impl<M> Variable<M> {
    fn new(name: &str, vr: u32, kind: VariableKind, access: Access<M>) -> Self {
        Variable {
            desc: ScalarVariable {
                name: name.to_string(),
                value_reference: vr,
                description: None,
                causality: Causality::Local,
                variability: Variability::Continuous,
                initial: None,
                kind,
            },
            access,
        }
    }

    /// A Real variable read by `get`; by default a continuous local.
    pub fn real(name: &str, vr: u32, get: impl Fn(&M) -> f64 + Send + Sync + 'static) -> Self {
        Self::new(
            name,
            vr,
            VariableKind::Real(RealAttrs::default()),
            Access::Real {
                get: Box::new(get),
                set: None,
            },
        )
    }

    /// A Real parameter in one call: accessors, start value, unit, admissible range and
    /// description (the common shape of a model's fixed parameters).
    #[allow(clippy::too_many_arguments)]
    pub fn real_parameter(
        name: &str,
        vr: u32,
        get: impl Fn(&M) -> f64 + Send + Sync + 'static,
        set: impl Fn(&mut M, f64) + Send + Sync + 'static,
        start: f64,
        unit: &str,
        range: (f64, f64),
        text: &str,
    ) -> Self {
        Self::real(name, vr, get)
            .set_real(set)
            .parameter(start.into())
            .unit(unit)
            .range(range.0, range.1)
            .describe(text)
    }

    /// An Integer variable read by `get`; by default a discrete local.
    pub fn integer(name: &str, vr: u32, get: impl Fn(&M) -> i32 + Send + Sync + 'static) -> Self {
        let mut v = Self::new(
            name,
            vr,
            VariableKind::Integer(IntegerAttrs::default()),
            Access::Integer {
                get: Box::new(get),
                set: None,
            },
        );
        v.desc.variability = Variability::Discrete;
        v
    }

    /// An Enumeration variable of the declared type `type_name`, read as its item value.
    pub fn enumeration(
        name: &str,
        vr: u32,
        type_name: &str,
        get: impl Fn(&M) -> i32 + Send + Sync + 'static,
    ) -> Self {
        let mut v = Self::new(
            name,
            vr,
            VariableKind::Enumeration(EnumerationAttrs {
                declared_type: type_name.to_string(),
                ..Default::default()
            }),
            Access::Integer {
                get: Box::new(get),
                set: None,
            },
        );
        v.desc.variability = Variability::Discrete;
        v
    }

    /// A Boolean variable read by `get`; by default a discrete local.
    pub fn boolean(name: &str, vr: u32, get: impl Fn(&M) -> bool + Send + Sync + 'static) -> Self {
        let mut v = Self::new(
            name,
            vr,
            VariableKind::Boolean { start: None },
            Access::Boolean {
                get: Box::new(get),
                set: None,
            },
        );
        v.desc.variability = Variability::Discrete;
        v
    }

    /// A String variable read by `get`; by default a discrete local.
    pub fn string(name: &str, vr: u32, get: impl Fn(&M) -> String + Send + Sync + 'static) -> Self {
        let mut v = Self::new(
            name,
            vr,
            VariableKind::String { start: None },
            Access::String {
                get: Box::new(get),
                set: None,
            },
        );
        v.desc.variability = Variability::Discrete;
        v
    }

    /// The setter of a Real variable (inputs and parameters need one).
    pub fn set_real(mut self, set: impl Fn(&mut M, f64) + Send + Sync + 'static) -> Self {
        match &mut self.access {
            Access::Real { set: s, .. } => *s = Some(Box::new(set)),
            _ => panic!("set_real on non-Real variable {}", self.desc.name),
        }
        self
    }

    /// The setter of an Integer or Enumeration variable.
    pub fn set_integer(mut self, set: impl Fn(&mut M, i32) + Send + Sync + 'static) -> Self {
        match &mut self.access {
            Access::Integer { set: s, .. } => *s = Some(Box::new(set)),
            _ => panic!("set_integer on non-Integer variable {}", self.desc.name),
        }
        self
    }

    /// The setter of a Boolean variable.
    pub fn set_boolean(mut self, set: impl Fn(&mut M, bool) + Send + Sync + 'static) -> Self {
        match &mut self.access {
            Access::Boolean { set: s, .. } => *s = Some(Box::new(set)),
            _ => panic!("set_boolean on non-Boolean variable {}", self.desc.name),
        }
        self
    }

    /// The setter of a String variable.
    pub fn set_string(mut self, set: impl Fn(&mut M, String) + Send + Sync + 'static) -> Self {
        match &mut self.access {
            Access::String { set: s, .. } => *s = Some(Box::new(set)),
            _ => panic!("set_string on non-String variable {}", self.desc.name),
        }
        self
    }

    /// The one-line description shown in tools and in documentation/index.html.
    pub fn describe(mut self, text: &str) -> Self {
        self.desc.description = Some(text.to_string());
        self
    }

    /// Causality input (continuous for Real, discrete otherwise) with its start value.
    pub fn input(mut self, start: Start) -> Self {
        self.desc.causality = Causality::Input;
        self.start(start)
    }

    /// Causality output, initial calculated.
    pub fn output(mut self) -> Self {
        self.desc.causality = Causality::Output;
        self
    }

    /// Causality parameter, variability fixed (settable before initialisation only).
    pub fn parameter(mut self, start: Start) -> Self {
        self.desc.causality = Causality::Parameter;
        self.desc.variability = Variability::Fixed;
        self.start(start)
    }

    /// Causality calculatedParameter, variability fixed: derived from parameters.
    pub fn calculated_parameter(mut self) -> Self {
        self.desc.causality = Causality::CalculatedParameter;
        self.desc.variability = Variability::Fixed;
        self
    }

    /// Variability tunable: a parameter that may also change between steps.
    pub fn tunable(mut self) -> Self {
        self.desc.variability = Variability::Tunable;
        self
    }

    /// Variability discrete.
    pub fn discrete(mut self) -> Self {
        self.desc.variability = Variability::Discrete;
        self
    }

    /// An explicit `initial` attribute.
    pub fn initial(mut self, initial: Initial) -> Self {
        self.desc.initial = Some(initial);
        self
    }

    /// The start value (type must match the variable's).
    pub fn start(mut self, start: Start) -> Self {
        let name = self.desc.name.clone();
        match (&mut self.desc.kind, start) {
            (VariableKind::Real(a), Start::Real(v)) => a.start = Some(v),
            (VariableKind::Integer(a), Start::Integer(v)) => a.start = Some(v),
            (VariableKind::Enumeration(a), Start::Integer(v)) => a.start = Some(v),
            (VariableKind::Boolean { start }, Start::Boolean(v)) => *start = Some(v),
            (VariableKind::String { start }, Start::String(v)) => *start = Some(v),
            (_, s) => panic!("start value {s:?} does not fit the type of variable {name}"),
        }
        self
    }

    fn real_attrs(&mut self) -> &mut RealAttrs {
        match &mut self.desc.kind {
            VariableKind::Real(a) => a,
            _ => panic!("Real attribute on non-Real variable {}", self.desc.name),
        }
    }

    /// The unit (must be one of `modeldesc::units`).
    pub fn unit(mut self, unit: &str) -> Self {
        self.real_attrs().unit = Some(unit.to_string());
        self
    }

    /// The display unit tools show by default (a display unit of the variable's unit).
    pub fn display_unit(mut self, unit: &str) -> Self {
        self.real_attrs().display_unit = Some(unit.to_string());
        self
    }

    /// Lower bound: values below it are refused by fmi2SetReal.
    pub fn min(mut self, min: f64) -> Self {
        self.real_attrs().min = Some(min);
        self
    }

    /// Upper bound: values above it are refused by fmi2SetReal.
    pub fn max(mut self, max: f64) -> Self {
        self.real_attrs().max = Some(max);
        self
    }

    /// Both bounds.
    pub fn range(self, min: f64, max: f64) -> Self {
        self.min(min).max(max)
    }

    /// The physical range of the interface signal of this variable's name
    /// ([`crate::ranges::signal_range`]); unchanged when the name is not one (the
    /// modelDescription check then asks for an explicit [`Variable::range`] on an input).
    pub fn signal_range(self) -> Self {
        match crate::ranges::signal_range(&self.desc.name) {
            Some((lo, hi)) => self.range(lo, hi),
            None => self,
        }
    }

    /// Nominal value (for scaling in tools).
    pub fn nominal(mut self, nominal: f64) -> Self {
        self.real_attrs().nominal = Some(nominal);
        self
    }

    /// Bounds of an Integer or Enumeration variable.
    pub fn integer_range(mut self, min: i32, max: i32) -> Self {
        match &mut self.desc.kind {
            VariableKind::Integer(a) => {
                a.min = Some(min);
                a.max = Some(max);
            }
            VariableKind::Enumeration(a) => {
                a.min = Some(min);
                a.max = Some(max);
            }
            _ => panic!("integer_range on variable {}", self.desc.name),
        }
        self
    }

    /// The base type of the variable.
    pub fn base_type(&self) -> BaseType {
        match self.access {
            Access::Real { .. } => BaseType::Real,
            Access::Integer { .. } => BaseType::Integer,
            Access::Boolean { .. } => BaseType::Boolean,
            Access::String { .. } => BaseType::String,
        }
    }

    /// Whether a setter exists.
    pub fn settable(&self) -> bool {
        match &self.access {
            Access::Real { set, .. } => set.is_some(),
            Access::Integer { set, .. } => set.is_some(),
            Access::Boolean { set, .. } => set.is_some(),
            Access::String { set, .. } => set.is_some(),
        }
    }
}

/// A start value for the builder.
#[derive(Debug, Clone, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl From<f64> for Start {
    fn from(v: f64) -> Self {
        Start::Real(v)
    }
}

impl From<i32> for Start {
    fn from(v: i32) -> Self {
        Start::Integer(v)
    }
}

impl From<bool> for Start {
    fn from(v: bool) -> Self {
        Start::Boolean(v)
    }
}

impl From<&str> for Start {
    fn from(v: &str) -> Self {
        Start::String(v.to_string())
    }
}

/// The index of a [`Table`].
enum Index {
    /// Per base type, index + 1 into the variables by value reference (0: none): for small
    /// value references, a lookup is one load.
    Dense([Vec<u32>; 4]),
    /// (base type, value reference, index), sorted, binary-searched: for large ones.
    Sorted(Vec<(BaseType, u32, usize)>),
}

/// All variables of a model, indexed by (base type, value reference).
pub struct Table<M> {
    vars: Vec<Variable<M>>,
    /// Where each (base type, value reference) is in `vars` (every fmi2Get/Set call makes
    /// one lookup per value reference: no hashing).
    index: Index,
    /// Indices of Real outputs, checked for NaN after initialisation.
    real_outputs: Vec<usize>,
}

impl<M> Table<M> {
    /// Builds the index. Nothing is checked here (this runs at every fmi2Instantiate):
    /// [`Table::validate`] refuses what the index would hide, a second variable on a
    /// (type, value reference), which the index leaves out.
    pub fn new(vars: Vec<Variable<M>>) -> Self {
        let mut seen: HashMap<(BaseType, u32), usize> = HashMap::new();
        let mut real_outputs = Vec::new();
        for (i, v) in vars.iter().enumerate() {
            seen.entry((v.base_type(), v.desc.value_reference))
                .or_insert(i);
            if v.desc.causality == Causality::Output && v.base_type() == BaseType::Real {
                real_outputs.push(i);
            }
        }
        let mut sorted: Vec<(BaseType, u32, usize)> =
            seen.into_iter().map(|((t, vr), i)| (t, vr, i)).collect();
        sorted.sort_unstable();
        let max_vr = sorted
            .iter()
            .map(|&(_, vr, _)| vr as usize)
            .max()
            .unwrap_or(0);
        let index = if max_vr <= 4 * vars.len() + 4096 {
            let mut d: [Vec<u32>; 4] = Default::default();
            for &(t, vr, i) in &sorted {
                let col = &mut d[t as usize];
                if col.len() <= vr as usize {
                    col.resize(vr as usize + 1, 0);
                }
                col[vr as usize] = i as u32 + 1;
            }
            Index::Dense(d)
        } else {
            Index::Sorted(sorted)
        };
        Table {
            vars,
            index,
            real_outputs,
        }
    }

    /// What the XML checker cannot see: one variable per (type, value reference), and
    /// setters where the causality needs them. Run by packaging and by the test every
    /// `export_fmu!` generates ([`crate::model::validate`]), not at instantiation.
    pub fn validate(&self) -> Result<(), String> {
        let mut seen: HashMap<(BaseType, u32), usize> = HashMap::new();
        for (i, v) in self.vars.iter().enumerate() {
            let key = (v.base_type(), v.desc.value_reference);
            if let Some(&j) = seen.get(&key) {
                return Err(format!(
                    "variables '{}' and '{}' share the {} value reference {}",
                    self.vars[j].desc.name,
                    v.desc.name,
                    key.0.name(),
                    key.1
                ));
            }
            seen.insert(key, i);
            let needs_setter = matches!(v.desc.causality, Causality::Input | Causality::Parameter);
            if needs_setter && !v.settable() {
                return Err(format!(
                    "variable '{}' (causality {}) has no setter",
                    v.desc.name,
                    v.desc.causality.as_str()
                ));
            }
        }
        Ok(())
    }

    /// The variables in declaration order (the order of ModelVariables).
    pub fn vars(&self) -> &[Variable<M>] {
        &self.vars
    }

    /// The variable of a base type and value reference.
    pub fn lookup(&self, ty: BaseType, vr: u32) -> Option<&Variable<M>> {
        let i = match &self.index {
            Index::Dense(d) => (*d[ty as usize].get(vr as usize)? as usize).checked_sub(1)?,
            Index::Sorted(sorted) => {
                let k = sorted
                    .binary_search_by(|&(t, r, _)| (t, r).cmp(&(ty, vr)))
                    .ok()?;
                sorted[k].2
            }
        };
        Some(&self.vars[i])
    }

    /// The variable with this name.
    pub fn by_name(&self, name: &str) -> Option<&Variable<M>> {
        self.vars.iter().find(|v| v.desc.name == name)
    }

    /// Real outputs, for the NaN guard after initialisation.
    pub fn real_outputs(&self) -> impl Iterator<Item = &Variable<M>> {
        self.real_outputs.iter().map(|&i| &self.vars[i])
    }

    /// Applies every declared start value that has a setter: the table is the one source of
    /// the start values, whatever the model's constructor chose.
    pub fn apply_starts(&self, model: &mut M) {
        for v in &self.vars {
            match (&v.access, &v.desc.kind) {
                (Access::Real { set: Some(s), .. }, VariableKind::Real(a)) => {
                    a.start.into_iter().for_each(|x| s(model, x))
                }
                (Access::Integer { set: Some(s), .. }, VariableKind::Integer(a)) => {
                    a.start.into_iter().for_each(|x| s(model, x))
                }
                (Access::Integer { set: Some(s), .. }, VariableKind::Enumeration(a)) => {
                    a.start.into_iter().for_each(|x| s(model, x))
                }
                (Access::Boolean { set: Some(s), .. }, VariableKind::Boolean { start }) => {
                    start.iter().for_each(|x| s(model, *x))
                }
                (Access::String { set: Some(s), .. }, VariableKind::String { start }) => {
                    start.iter().for_each(|x| s(model, x.clone()))
                }
                _ => {}
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct M {
        a: f64,
    }

    #[test]
    fn duplicate_value_reference_refused() {
        let t = Table::<M>::new(vec![
            Variable::real("a", 1, |m: &M| m.a),
            Variable::real("b", 1, |m: &M| m.a),
        ]);
        assert!(t
            .validate()
            .unwrap_err()
            .contains("share the Real value reference 1"));
        // the index keeps the first
        assert_eq!(t.lookup(BaseType::Real, 1).unwrap().desc.name, "a");
    }

    #[test]
    fn same_vr_other_type_allowed() {
        let t = Table::<M>::new(vec![
            Variable::real("a", 1, |m: &M| m.a),
            Variable::integer("i", 1, |_m: &M| 0),
        ]);
        assert_eq!(t.validate(), Ok(()));
    }

    #[test]
    fn lookup_by_type_and_value_reference_dense_and_sparse() {
        // small value references: the dense index; one huge one: the sorted search
        for big in [7, 4_000_000_000] {
            let t = Table::<M>::new(vec![
                Variable::real("a", 0, |m: &M| m.a),
                Variable::real("b", 3, |m: &M| m.a),
                Variable::integer("i", 3, |_m: &M| 0),
                Variable::real("z", big, |m: &M| m.a),
            ]);
            assert_eq!(matches!(t.index, Index::Dense(_)), big == 7);
            let name = |ty, vr| t.lookup(ty, vr).map(|v| v.desc.name.as_str());
            assert_eq!(name(BaseType::Real, 0), Some("a"));
            assert_eq!(name(BaseType::Real, 3), Some("b"));
            assert_eq!(name(BaseType::Integer, 3), Some("i"));
            assert_eq!(name(BaseType::Real, big), Some("z"));
            assert_eq!(name(BaseType::Integer, 0), None);
            assert_eq!(name(BaseType::Real, 1), None);
            assert_eq!(name(BaseType::Boolean, 3), None);
            assert_eq!(name(BaseType::Real, big + 1), None);
            assert_eq!(name(BaseType::Real, u32::MAX), None);
        }
    }

    #[test]
    fn input_without_setter_refused() {
        let t = Table::<M>::new(vec![Variable::real("a", 1, |m: &M| m.a).input(0.0.into())]);
        assert!(t.validate().unwrap_err().contains("no setter"));
    }

    #[test]
    fn starts_applied() {
        let t = Table::<M>::new(vec![Variable::real("a", 1, |m: &M| m.a)
            .set_real(|m, v| m.a = v)
            .parameter(2.5.into())]);
        let mut m = M { a: 0.0 };
        t.apply_starts(&mut m);
        assert_eq!(m.a, 2.5);
    }
}
