//! The `modelDescription.xml` writer and the GUID derivation.
//!
//! [`to_xml`] checks the description first and refuses an invalid one, then emits FMI 2.0 XML
//! (UTF-8, 2-space indent, elements in the order of `fmi2ModelDescription.xsd`) through
//! quick-xml, which does all escaping. [`derive_guid`] hashes a canonical rendering of the
//! same description, so a binary and its XML built from one variable table cannot disagree.

use std::fmt;

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;

use crate::check::{check, Problem};
use crate::types::*;

/// Why [`to_xml`] produced no XML.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The description breaks FMI 2.0 rules; every problem found is listed.
    #[error("invalid modelDescription ({} problem(s)):\n{}", .0.len(), ProblemList(.0))]
    Invalid(Vec<Problem>),
    /// The XML writer failed (not expected when writing into memory).
    #[error("XML writer failed: {0}")]
    Xml(#[from] std::io::Error),
}

/// Formats problems one per line for [`WriteError::Invalid`].
struct ProblemList<'a>(&'a [Problem]);

impl fmt::Display for ProblemList<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "  - {p}")?;
        }
        Ok(())
    }
}

/// Checks `md` against the FMI 2.0 rules and, if it passes, renders it as the text of a
/// `modelDescription.xml`. An invalid description is refused with every problem listed.
pub fn to_xml(md: &ModelDescription) -> Result<String, WriteError> {
    check(md).map_err(WriteError::Invalid)?;
    render(md, RenderMode::Full).map_err(WriteError::Xml)
}

/// A deterministic GUID `{xxxxxxxx-xxxx-xxxx-xxxx-xxxxxxxxxxxx}` for `md`: a UUID v5 over the
/// canonical rendering of the description with `guid` left out, so it depends on every
/// variable and attribute but not on itself.
pub fn derive_guid(md: &ModelDescription) -> String {
    // Rendering into memory cannot fail; should it ever, hash the error text rather than
    // panic (the result is still deterministic).
    let canonical = render(md, RenderMode::Canonical).unwrap_or_else(|e| format!("error: {e}"));
    let namespace = uuid::Uuid::new_v5(&uuid::Uuid::NAMESPACE_URL, GUID_NAMESPACE_URL.as_bytes());
    let id = uuid::Uuid::new_v5(&namespace, canonical.as_bytes());
    format!("{{{}}}", id.hyphenated())
}

/// Names the UUID namespace of yawguard GUIDs; changing it changes every GUID.
const GUID_NAMESPACE_URL: &str = "urn:yawguard:modeldesc:guid:v1";

/// Formats a finite f64 so that it parses back to the same bits and is a valid `xs:double`
/// (no `inf`/`NaN`, which the checker refuses anyway). Uses the shortest round-trip digits,
/// in plain notation for moderate magnitudes and in exponent notation otherwise.
pub fn format_real(x: f64) -> String {
    if !x.is_finite() {
        // Never reached through `to_xml` (the checker refuses non-finite values); these are
        // the xs:double spellings, used only by the canonical rendering for the GUID.
        return if x.is_nan() {
            "NaN".into()
        } else if x > 0.0 {
            "INF".into()
        } else {
            "-INF".into()
        };
    }
    let a = x.abs();
    if a == 0.0 || (1e-5..1e16).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// `true`/`false` as xs:boolean.
fn format_bool(b: bool) -> &'static str {
    if b {
        "true"
    } else {
        "false"
    }
}

/// Whether the GUID and the generation time are written (XML) or left out (GUID input).
#[derive(Clone, Copy, PartialEq, Eq)]
enum RenderMode {
    Full,
    Canonical,
}

/// Builds one element's attributes in order, skipping absent optional ones.
struct Attrs {
    start: BytesStart<'static>,
}

impl Attrs {
    fn new(name: &'static str) -> Self {
        Attrs {
            start: BytesStart::new(name),
        }
    }

    fn s(mut self, key: &str, value: &str) -> Self {
        self.start.push_attribute((key, value));
        self
    }

    fn opt_s(self, key: &str, value: Option<&String>) -> Self {
        match value {
            Some(v) => self.s(key, v),
            None => self,
        }
    }

    fn real(self, key: &str, value: f64) -> Self {
        let v = format_real(value);
        self.s(key, &v)
    }

    fn opt_real(self, key: &str, value: Option<f64>) -> Self {
        match value {
            Some(v) => self.real(key, v),
            None => self,
        }
    }

    fn int<T: fmt::Display>(self, key: &str, value: T) -> Self {
        let v = value.to_string();
        self.s(key, &v)
    }

    fn opt_int<T: fmt::Display>(self, key: &str, value: Option<T>) -> Self {
        match value {
            Some(v) => self.int(key, v),
            None => self,
        }
    }

    fn bool(self, key: &str, value: bool) -> Self {
        self.s(key, format_bool(value))
    }

    fn opt_bool(self, key: &str, value: Option<bool>) -> Self {
        match value {
            Some(v) => self.bool(key, v),
            None => self,
        }
    }
}

/// The quick-xml writer with the few shapes this file needs.
struct Out {
    w: Writer<Vec<u8>>,
}

type IoResult<T = ()> = std::io::Result<T>;

impl Out {
    fn empty(&mut self, a: Attrs) -> IoResult {
        self.w.write_event(Event::Empty(a.start))
    }

    fn open(&mut self, a: Attrs) -> IoResult {
        self.w.write_event(Event::Start(a.start))
    }

    /// Opens an element without attributes.
    fn open_plain(&mut self, name: &'static str) -> IoResult {
        self.open(Attrs::new(name))
    }

    fn close(&mut self, name: &'static str) -> IoResult {
        self.w.write_event(Event::End(BytesEnd::new(name)))
    }

    fn comment(&mut self, text: &str) -> IoResult {
        // The comment text is ours and contains no "--"; quick-xml writes comments verbatim.
        self.w
            .write_event(Event::Comment(BytesText::from_escaped(text.to_owned())))
    }
}

/// Renders without checking: for feeding invalid descriptions to other validators (the
/// `write_samples` example's cross-check against FMPy). Never for an FMU: use [`to_xml`].
pub fn to_xml_unchecked(md: &ModelDescription) -> String {
    render(md, RenderMode::Full).expect("rendering into memory")
}

fn render(md: &ModelDescription, mode: RenderMode) -> IoResult<String> {
    let mut out = Out {
        w: Writer::new_with_indent(Vec::new(), b' ', 2),
    };
    out.w
        .write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;

    let mut root = Attrs::new("fmiModelDescription")
        .s("fmiVersion", &md.fmi_version)
        .s("modelName", &md.model_name);
    if mode == RenderMode::Full {
        root = root.s("guid", &md.guid);
    }
    root = root
        .opt_s("description", md.description.as_ref())
        .opt_s("author", md.author.as_ref())
        .opt_s("version", md.version.as_ref())
        .opt_s("copyright", md.copyright.as_ref())
        .opt_s("license", md.license.as_ref())
        .opt_s("generationTool", md.generation_tool.as_ref())
        .s("variableNamingConvention", "flat")
        .opt_int("numberOfEventIndicators", md.number_of_event_indicators);
    out.open(root)?;

    write_co_simulation(&mut out, &md.co_simulation)?;
    write_units(&mut out, &md.unit_definitions)?;
    write_types(&mut out, &md.type_definitions)?;
    write_log_categories(&mut out, &md.log_categories)?;
    if let Some(de) = &md.default_experiment {
        out.empty(
            Attrs::new("DefaultExperiment")
                .opt_real("startTime", de.start_time)
                .opt_real("stopTime", de.stop_time)
                .opt_real("tolerance", de.tolerance)
                .opt_real("stepSize", de.step_size),
        )?;
    }
    write_variables(&mut out, &md.model_variables)?;
    write_structure(&mut out, &md.model_structure)?;

    out.close("fmiModelDescription")?;
    let mut bytes = out.w.into_inner();
    bytes.push(b'\n');
    String::from_utf8(bytes).map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e))
}

fn write_co_simulation(out: &mut Out, cs: &CoSimulation) -> IoResult {
    let a = Attrs::new("CoSimulation")
        .s("modelIdentifier", &cs.model_identifier)
        .bool("needsExecutionTool", cs.needs_execution_tool)
        .bool(
            "canHandleVariableCommunicationStepSize",
            cs.can_handle_variable_communication_step_size,
        )
        .bool("canInterpolateInputs", cs.can_interpolate_inputs)
        .int("maxOutputDerivativeOrder", cs.max_output_derivative_order)
        // Spelled as in the FMI 2.0 schema.
        .bool("canRunAsynchronuously", cs.can_run_asynchronuously)
        .bool(
            "canBeInstantiatedOnlyOncePerProcess",
            cs.can_be_instantiated_only_once_per_process,
        )
        .bool(
            "canNotUseMemoryManagementFunctions",
            cs.can_not_use_memory_management_functions,
        )
        .bool("canGetAndSetFMUstate", cs.can_get_and_set_fmu_state)
        .bool("canSerializeFMUstate", cs.can_serialize_fmu_state)
        .bool(
            "providesDirectionalDerivative",
            cs.provides_directional_derivative,
        );
    out.empty(a)
}

fn write_units(out: &mut Out, units: &[Unit]) -> IoResult {
    if units.is_empty() {
        return Ok(());
    }
    out.open_plain("UnitDefinitions")?;
    for u in units {
        let a = Attrs::new("Unit").s("name", &u.name);
        if u.base_unit.is_none() && u.display_units.is_empty() {
            out.empty(a)?;
            continue;
        }
        out.open(a)?;
        if let Some(b) = &u.base_unit {
            let mut a = Attrs::new("BaseUnit");
            for (key, e) in [
                ("kg", b.kg),
                ("m", b.m),
                ("s", b.s),
                ("A", b.a),
                ("K", b.k),
                ("mol", b.mol),
                ("cd", b.cd),
                ("rad", b.rad),
            ] {
                if e != 0 {
                    a = a.int(key, e);
                }
            }
            if b.factor != 1.0 {
                a = a.real("factor", b.factor);
            }
            if b.offset != 0.0 {
                a = a.real("offset", b.offset);
            }
            out.empty(a)?;
        }
        for d in &u.display_units {
            let mut a = Attrs::new("DisplayUnit").s("name", &d.name);
            if d.factor != 1.0 {
                a = a.real("factor", d.factor);
            }
            if d.offset != 0.0 {
                a = a.real("offset", d.offset);
            }
            out.empty(a)?;
        }
        out.close("Unit")?;
    }
    out.close("UnitDefinitions")
}

fn write_types(out: &mut Out, types: &[SimpleType]) -> IoResult {
    if types.is_empty() {
        return Ok(());
    }
    out.open_plain("TypeDefinitions")?;
    for t in types {
        out.open(
            Attrs::new("SimpleType")
                .s("name", &t.name)
                .opt_s("description", t.description.as_ref()),
        )?;
        match &t.kind {
            SimpleTypeKind::Real {
                quantity,
                unit,
                display_unit,
                min,
                max,
                nominal,
            } => out.empty(
                Attrs::new("Real")
                    .opt_s("quantity", quantity.as_ref())
                    .opt_s("unit", unit.as_ref())
                    .opt_s("displayUnit", display_unit.as_ref())
                    .opt_real("min", *min)
                    .opt_real("max", *max)
                    .opt_real("nominal", *nominal),
            )?,
            SimpleTypeKind::Integer { quantity, min, max } => out.empty(
                Attrs::new("Integer")
                    .opt_s("quantity", quantity.as_ref())
                    .opt_int("min", *min)
                    .opt_int("max", *max),
            )?,
            SimpleTypeKind::Boolean => out.empty(Attrs::new("Boolean"))?,
            SimpleTypeKind::String => out.empty(Attrs::new("String"))?,
            SimpleTypeKind::Enumeration { quantity, items } => {
                out.open(Attrs::new("Enumeration").opt_s("quantity", quantity.as_ref()))?;
                for item in items {
                    out.empty(
                        Attrs::new("Item")
                            .s("name", &item.name)
                            .int("value", item.value)
                            .opt_s("description", item.description.as_ref()),
                    )?;
                }
                out.close("Enumeration")?;
            }
        }
        out.close("SimpleType")?;
    }
    out.close("TypeDefinitions")
}

fn write_log_categories(out: &mut Out, cats: &[LogCategory]) -> IoResult {
    if cats.is_empty() {
        return Ok(());
    }
    out.open_plain("LogCategories")?;
    for c in cats {
        out.empty(
            Attrs::new("Category")
                .s("name", &c.name)
                .opt_s("description", c.description.as_ref()),
        )?;
    }
    out.close("LogCategories")
}

fn write_variables(out: &mut Out, vars: &[ScalarVariable]) -> IoResult {
    if vars.is_empty() {
        // The schema requires the element even when there are no variables.
        return out.empty(Attrs::new("ModelVariables"));
    }
    out.open_plain("ModelVariables")?;
    for (i, v) in vars.iter().enumerate() {
        out.comment(&format!(" Index of variable = \"{}\" ", i + 1))?;
        let mut a = Attrs::new("ScalarVariable")
            .s("name", &v.name)
            .int("valueReference", v.value_reference)
            .opt_s("description", v.description.as_ref())
            .s("causality", v.causality.as_str())
            .s("variability", v.variability.as_str());
        if let Some(init) = v.initial {
            a = a.s("initial", init.as_str());
        }
        out.open(a)?;
        let t = match &v.kind {
            VariableKind::Real(r) => Attrs::new("Real")
                .opt_s("declaredType", r.declared_type.as_ref())
                .opt_s("quantity", r.quantity.as_ref())
                .opt_s("unit", r.unit.as_ref())
                .opt_s("displayUnit", r.display_unit.as_ref())
                .opt_bool("relativeQuantity", r.relative_quantity)
                .opt_real("min", r.min)
                .opt_real("max", r.max)
                .opt_real("nominal", r.nominal)
                .opt_bool("unbounded", r.unbounded)
                .opt_real("start", r.start),
            VariableKind::Integer(n) => Attrs::new("Integer")
                .opt_s("declaredType", n.declared_type.as_ref())
                .opt_s("quantity", n.quantity.as_ref())
                .opt_int("min", n.min)
                .opt_int("max", n.max)
                .opt_int("start", n.start),
            VariableKind::Boolean { start } => Attrs::new("Boolean").opt_bool("start", *start),
            VariableKind::String { start } => Attrs::new("String").opt_s("start", start.as_ref()),
            VariableKind::Enumeration(e) => Attrs::new("Enumeration")
                .s("declaredType", &e.declared_type)
                .opt_s("quantity", e.quantity.as_ref())
                .opt_int("min", e.min)
                .opt_int("max", e.max)
                .opt_int("start", e.start),
        };
        out.empty(t)?;
        out.close("ScalarVariable")?;
    }
    out.close("ModelVariables")
}

fn write_structure(out: &mut Out, ms: &ModelStructure) -> IoResult {
    if ms.outputs.is_empty() && ms.initial_unknowns.is_empty() {
        // Required by the schema, even when empty.
        return out.empty(Attrs::new("ModelStructure"));
    }
    out.open_plain("ModelStructure")?;
    for (name, list) in [
        ("Outputs", &ms.outputs),
        ("InitialUnknowns", &ms.initial_unknowns),
    ] {
        if list.is_empty() {
            continue;
        }
        out.open_plain(name)?;
        for u in list {
            out.empty(Attrs::new("Unknown").int("index", u.index))?;
        }
        out.close(name)?;
    }
    out.close("ModelStructure")
}
