//! Rust types for an FMI 2.0 Co-Simulation `modelDescription.xml`.
//!
//! The types follow the FMI 2.0.4 standard, section 2.2 (fmiModelDescription), restricted to
//! what yawguard's Co-Simulation FMUs declare: no ModelExchange element or attributes, flat
//! variable names, no exposed states (derivatives, `Derivatives`), no dependency lists, no
//! independent variable, no source files, no generation date (it would change the archive
//! on every build). What the types cannot express the writer cannot emit and the checker
//! need not check. Optional XML attributes are `Option`s; `None` means the attribute is not
//! written.

/// The root element `fmiModelDescription`.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelDescription {
    /// Always "2.0" for this crate.
    pub fmi_version: String,
    /// `modelName`: the name of the model as shown to users.
    pub model_name: String,
    /// `guid`: fingerprint of the description; the binary checks it at instantiation.
    pub guid: String,
    /// `description`: one line on what the model is.
    pub description: Option<String>,
    /// `author`: who wrote the model.
    pub author: Option<String>,
    /// `version`: the model's version string.
    pub version: Option<String>,
    /// `copyright`: copyright notice.
    pub copyright: Option<String>,
    /// `license`: license of the model (e.g. an SPDX expression).
    pub license: Option<String>,
    /// `generationTool`: what wrote this description.
    pub generation_tool: Option<String>,
    /// `numberOfEventIndicators`: a ModelExchange count; written only if set.
    pub number_of_event_indicators: Option<u32>,
    /// The `CoSimulation` element (this crate describes CS FMUs only).
    pub co_simulation: CoSimulation,
    /// `UnitDefinitions`: every unit a variable or type names; omitted when empty.
    pub unit_definitions: Vec<Unit>,
    /// `TypeDefinitions`: simple types variables refer to by `declaredType`.
    pub type_definitions: Vec<SimpleType>,
    /// `LogCategories`: the categories fmi2SetDebugLogging accepts.
    pub log_categories: Vec<LogCategory>,
    /// `DefaultExperiment`: suggested start/stop time, tolerance and step size.
    pub default_experiment: Option<DefaultExperiment>,
    /// `ModelVariables` in index order (the 1-based ModelStructure indices refer to it).
    pub model_variables: Vec<ScalarVariable>,
    /// `ModelStructure`: outputs and initial unknowns.
    pub model_structure: ModelStructure,
}

/// The `CoSimulation` element with its capability flags (FMI 2.0 section 4.3.1).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CoSimulation {
    /// `modelIdentifier`: prefix of the C functions and name of the shared library.
    pub model_identifier: String,
    /// `needsExecutionTool`: the FMU needs an external tool to run.
    pub needs_execution_tool: bool,
    /// `canHandleVariableCommunicationStepSize`: doStep accepts varying step sizes.
    pub can_handle_variable_communication_step_size: bool,
    /// `canInterpolateInputs`: inputs can be interpolated with their derivatives.
    pub can_interpolate_inputs: bool,
    /// `maxOutputDerivativeOrder`: highest order fmi2GetRealOutputDerivatives provides.
    pub max_output_derivative_order: u32,
    /// `canRunAsynchronuously` (spelled as in the standard).
    pub can_run_asynchronuously: bool,
    /// `canBeInstantiatedOnlyOncePerProcess`: only one instance per process.
    pub can_be_instantiated_only_once_per_process: bool,
    /// `canNotUseMemoryManagementFunctions`: the FMU ignores the environment's allocator.
    pub can_not_use_memory_management_functions: bool,
    /// `canGetAndSetFMUstate`: fmi2GetFMUstate/fmi2SetFMUstate are supported.
    pub can_get_and_set_fmu_state: bool,
    /// `canSerializeFMUstate`: FMU states can be serialized (needs get/set).
    pub can_serialize_fmu_state: bool,
    /// `providesDirectionalDerivative`: fmi2GetDirectionalDerivative is supported.
    pub provides_directional_derivative: bool,
}

/// Exponents of the SI base units and the affine map `value_SI = factor * value + offset`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BaseUnit {
    /// Exponent of kilogram.
    pub kg: i32,
    /// Exponent of metre.
    pub m: i32,
    /// Exponent of second.
    pub s: i32,
    /// Exponent of ampere (`A`).
    pub a: i32,
    /// Exponent of kelvin (`K`).
    pub k: i32,
    /// Exponent of mole.
    pub mol: i32,
    /// Exponent of candela.
    pub cd: i32,
    /// Exponent of radian.
    pub rad: i32,
    /// `factor` of `value_SI = factor * value + offset` (1 when unscaled; never 0).
    pub factor: f64,
    /// `offset` of `value_SI = factor * value + offset`.
    pub offset: f64,
}

impl Default for BaseUnit {
    /// Dimensionless with the standard's defaults: factor 1, offset 0.
    fn default() -> Self {
        BaseUnit::si(0, 0, 0, 0)
    }
}

impl BaseUnit {
    /// A base unit with the given exponents of kg, m, s and rad, factor 1 and offset 0.
    pub const fn si(kg: i32, m: i32, s: i32, rad: i32) -> Self {
        BaseUnit {
            kg,
            m,
            s,
            a: 0,
            k: 0,
            mol: 0,
            cd: 0,
            rad,
            factor: 1.0,
            offset: 0.0,
        }
    }

    /// The same exponents with another factor (e.g. bar = 1e5 Pa).
    pub const fn scaled(self, factor: f64) -> Self {
        BaseUnit { factor, ..self }
    }
}

/// A `DisplayUnit` of a unit: `value_display = factor * value_unit + offset`.
#[derive(Debug, Clone, PartialEq)]
pub struct DisplayUnit {
    /// Name of the display unit, unique within its unit.
    pub name: String,
    /// `factor` of `value_display = factor * value_unit + offset`.
    pub factor: f64,
    /// `offset` of `value_display = factor * value_unit + offset`.
    pub offset: f64,
}

/// A `Unit` of `UnitDefinitions`.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// Name variables use in `unit`, unique in UnitDefinitions.
    pub name: String,
    /// The unit in SI base units, if given.
    pub base_unit: Option<BaseUnit>,
    /// Display units the unit offers.
    pub display_units: Vec<DisplayUnit>,
}

/// A `SimpleType` of `TypeDefinitions`.
#[derive(Debug, Clone, PartialEq)]
pub struct SimpleType {
    /// Name variables use in `declaredType`; unique, and different from variable names.
    pub name: String,
    /// What the type means.
    pub description: Option<String>,
    /// The base type and the attributes the type fixes.
    pub kind: SimpleTypeKind,
}

/// The base type a `SimpleType` refines, with the attributes it may fix.
#[derive(Debug, Clone, PartialEq)]
pub enum SimpleTypeKind {
    /// A Real type.
    Real {
        /// Physical quantity, e.g. `Length`.
        quantity: Option<String>,
        /// Unit, declared in UnitDefinitions.
        unit: Option<String>,
        /// Default display unit, a DisplayUnit of `unit`.
        display_unit: Option<String>,
        /// Lower bound.
        min: Option<f64>,
        /// Upper bound.
        max: Option<f64>,
        /// Nominal value (> 0).
        nominal: Option<f64>,
    },
    /// An Integer type.
    Integer {
        /// Physical quantity.
        quantity: Option<String>,
        /// Lower bound.
        min: Option<i32>,
        /// Upper bound.
        max: Option<i32>,
    },
    /// A Boolean type.
    Boolean,
    /// A String type.
    String,
    /// Items are (name, value, description), values unique.
    Enumeration {
        /// Physical quantity.
        quantity: Option<String>,
        /// The items (at least one).
        items: Vec<EnumItem>,
    },
}

/// One `Item` of an enumeration type.
#[derive(Debug, Clone, PartialEq)]
pub struct EnumItem {
    /// Item name, unique within the enumeration.
    pub name: String,
    /// Item value, unique within the enumeration.
    pub value: i32,
    /// What the item means.
    pub description: Option<String>,
}

/// A `Category` of `LogCategories`.
#[derive(Debug, Clone, PartialEq)]
pub struct LogCategory {
    /// Category name, unique (e.g. `logAll`).
    pub name: String,
    /// What the category logs.
    pub description: Option<String>,
}

/// `DefaultExperiment`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DefaultExperiment {
    /// `startTime` in s.
    pub start_time: Option<f64>,
    /// `stopTime` in s, after `startTime`.
    pub stop_time: Option<f64>,
    /// `tolerance` (> 0) for an integrator inside the FMU.
    pub tolerance: Option<f64>,
    /// `stepSize` (> 0) in s: the suggested communication step.
    pub step_size: Option<f64>,
}

/// `causality` of a ScalarVariable (FMI 2.0 section 2.2.7).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Causality {
    /// Set by the environment before initialisation (start required).
    Parameter,
    /// Computed from parameters during initialisation.
    CalculatedParameter,
    /// Set by the environment at communication points (start required, no initial).
    Input,
    /// Computed by the FMU and readable by the environment.
    Output,
    #[default]
    /// Internal; may be readable (the default).
    Local,
}

impl Causality {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

/// `variability` of a ScalarVariable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Variability {
    /// Never changes (start required).
    Constant,
    /// Fixed after initialisation.
    Fixed,
    /// Constant between events; the environment may change it between steps.
    Tunable,
    /// Changes only at event instants.
    Discrete,
    #[default]
    /// May change continuously; only for Real variables (the default here).
    Continuous,
}

impl Variability {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// `initial` of a ScalarVariable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Initial {
    /// The start value is used as given.
    Exact,
    /// The start value is an iteration guess.
    Approx,
    /// Computed during initialisation (no start value).
    Calculated,
}

impl Initial {
    /// The XML attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// A `ScalarVariable` of `ModelVariables`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarVariable {
    /// `name`, unique in ModelVariables.
    pub name: String,
    /// `valueReference`, unique per base type (Integer and Enumeration share one).
    pub value_reference: u32,
    /// What the variable means.
    pub description: Option<String>,
    /// `causality`.
    pub causality: Causality,
    /// `variability`.
    pub variability: Variability,
    /// `None`: the attribute is absent and the standard's default applies.
    pub initial: Option<Initial>,
    /// The type element (`Real`, `Integer`, ...) with its attributes.
    pub kind: VariableKind,
}

/// The type element of a ScalarVariable with its attributes.
#[derive(Debug, Clone, PartialEq)]
pub enum VariableKind {
    /// A `Real`.
    Real(RealAttrs),
    /// An `Integer`.
    Integer(IntegerAttrs),
    /// A `Boolean`.
    Boolean {
        /// Start value.
        start: Option<bool>,
    },
    /// A `String`.
    String {
        /// Start value.
        start: Option<String>,
    },
    /// An `Enumeration`.
    Enumeration(EnumerationAttrs),
}

/// Attributes of a `Real` variable.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RealAttrs {
    /// `declaredType`: a Real SimpleType supplying defaults for unset attributes.
    pub declared_type: Option<String>,
    /// Physical quantity.
    pub quantity: Option<String>,
    /// Unit, declared in UnitDefinitions.
    pub unit: Option<String>,
    /// Display unit, a DisplayUnit of the unit.
    pub display_unit: Option<String>,
    /// `relativeQuantity`: the value is a difference (no offset applies).
    pub relative_quantity: Option<bool>,
    /// Lower bound.
    pub min: Option<f64>,
    /// Upper bound.
    pub max: Option<f64>,
    /// Nominal value (> 0).
    pub nominal: Option<f64>,
    /// `unbounded`: the value may grow without bound (no relative tolerance).
    pub unbounded: Option<bool>,
    /// Start value (required or forbidden by causality/variability/initial).
    pub start: Option<f64>,
}

/// Attributes of an `Integer` variable.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct IntegerAttrs {
    /// `declaredType`: an Integer SimpleType.
    pub declared_type: Option<String>,
    /// Physical quantity.
    pub quantity: Option<String>,
    /// Lower bound.
    pub min: Option<i32>,
    /// Upper bound.
    pub max: Option<i32>,
    /// Start value.
    pub start: Option<i32>,
}

/// Attributes of an `Enumeration` variable (declaredType is required).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EnumerationAttrs {
    /// Name of the Enumeration SimpleType (required).
    pub declared_type: String,
    /// Physical quantity.
    pub quantity: Option<String>,
    /// Lower bound, an item value.
    pub min: Option<i32>,
    /// Upper bound, an item value.
    pub max: Option<i32>,
    /// Start value, an item value.
    pub start: Option<i32>,
}

impl VariableKind {
    /// The XML element name of the type.
    pub fn type_name(&self) -> &'static str {
        match self {
            VariableKind::Real(_) => "Real",
            VariableKind::Integer(_) => "Integer",
            VariableKind::Boolean { .. } => "Boolean",
            VariableKind::String { .. } => "String",
            VariableKind::Enumeration(_) => "Enumeration",
        }
    }

    /// Whether a start value is given.
    pub fn has_start(&self) -> bool {
        match self {
            VariableKind::Real(a) => a.start.is_some(),
            VariableKind::Integer(a) => a.start.is_some(),
            VariableKind::Boolean { start } => start.is_some(),
            VariableKind::String { start } => start.is_some(),
            VariableKind::Enumeration(a) => a.start.is_some(),
        }
    }
}

/// One `Unknown` of ModelStructure: a 1-based variable index (no dependency list: the
/// standard then assumes it depends on every known).
#[derive(Debug, Clone, PartialEq)]
pub struct Unknown {
    /// 1-based index into ModelVariables.
    pub index: u32,
}

impl Unknown {
    /// The unknown at `index`.
    pub fn new(index: u32) -> Self {
        Unknown { index }
    }
}

/// `ModelStructure`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ModelStructure {
    /// `Outputs`: every causality=output variable, ascending.
    pub outputs: Vec<Unknown>,
    /// `InitialUnknowns`: what is computed during initialisation, ascending.
    pub initial_unknowns: Vec<Unknown>,
}

/// The `initial` the standard assumes when the attribute is absent (FMI 2.0 table in 2.2.7),
/// or `None` where no initial is defined (inputs) or the combination is illegal.
pub fn default_initial(c: Causality, v: Variability) -> Option<Initial> {
    use Causality as C;
    use Variability as V;
    match (c, v) {
        (C::Output | C::Local, V::Constant) => Some(Initial::Exact),
        (C::Parameter, V::Fixed | V::Tunable) => Some(Initial::Exact),
        (C::CalculatedParameter, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Local, V::Fixed | V::Tunable) => Some(Initial::Calculated),
        (C::Output | C::Local, V::Discrete | V::Continuous) => Some(Initial::Calculated),
        _ => None,
    }
}

/// The `initial` values allowed for a causality/variability pair (FMI 2.0 section 2.2.7).
pub fn allowed_initials(c: Causality, v: Variability) -> &'static [Initial] {
    use Causality as C;
    use Initial as I;
    use Variability as V;
    match (c, v) {
        (C::Output | C::Local, V::Constant) => &[I::Exact],
        (C::Parameter, V::Fixed | V::Tunable) => &[I::Exact],
        (C::CalculatedParameter, V::Fixed | V::Tunable) => &[I::Calculated, I::Approx],
        (C::Local, V::Fixed | V::Tunable) => &[I::Calculated, I::Approx],
        (C::Output | C::Local, V::Discrete | V::Continuous) => {
            &[I::Calculated, I::Exact, I::Approx]
        }
        _ => &[],
    }
}

/// Whether the standard allows this causality with this variability (FMI 2.0 section 2.2.7).
pub fn combination_allowed(c: Causality, v: Variability) -> bool {
    use Causality as C;
    use Variability as V;
    matches!(
        (c, v),
        (C::Output | C::Local, V::Constant)
            | (
                C::Parameter | C::CalculatedParameter | C::Local,
                V::Fixed | V::Tunable
            )
            | (C::Input | C::Output | C::Local, V::Discrete | V::Continuous)
    )
}

impl ScalarVariable {
    /// The `initial` in force: the attribute if given, else the standard's default.
    pub fn effective_initial(&self) -> Option<Initial> {
        self.initial
            .or_else(|| default_initial(self.causality, self.variability))
    }
}
