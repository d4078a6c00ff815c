//! The writer: exact output for a tiny description, structure and values of the sample read
//! back with quick-xml, refusal of invalid descriptions, and exact round-trip of reals.

use std::collections::BTreeMap;

use quick_xml::events::Event;
use quick_xml::{Reader, XmlVersion};

use super::{ra, real, sample};
use crate::types::*;
use crate::write::{format_real, to_xml, WriteError};

/// The smallest useful description: one input, one output.
fn tiny() -> ModelDescription {
    let mut u = real("u", 1, Causality::Input, Variability::Continuous);
    ra(&mut u).start = Some(1e-5);
    ra(&mut u).min = Some(-1.0);
    ra(&mut u).max = Some(1.0);
    let y = real("y", 2, Causality::Output, Variability::Continuous);
    ModelDescription {
        fmi_version: "2.0".into(),
        model_name: "tiny".into(),
        guid: "{00000000-0000-0000-0000-000000000000}".into(),
        description: None,
        author: None,
        version: None,
        copyright: None,
        license: None,
        generation_tool: None,
        number_of_event_indicators: None,
        co_simulation: CoSimulation {
            model_identifier: "tiny".into(),
            ..Default::default()
        },
        unit_definitions: vec![],
        type_definitions: vec![],
        log_categories: vec![],
        default_experiment: None,
        model_variables: vec![u, y],
        model_structure: ModelStructure {
            outputs: vec![Unknown::new(2)],
            initial_unknowns: vec![Unknown::new(2)],
        },
    }
}

#[test]
fn tiny_description_exact_text() {
    let xml = to_xml(&tiny()).unwrap();
    let expected = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="tiny" guid="{00000000-0000-0000-0000-000000000000}" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="tiny" needsExecutionTool="false" canHandleVariableCommunicationStepSize="false" canInterpolateInputs="false" maxOutputDerivativeOrder="0" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="false" canGetAndSetFMUstate="false" canSerializeFMUstate="false" providesDirectionalDerivative="false"/>
  <ModelVariables>
    <!-- Index of variable = "1" -->
    <ScalarVariable name="u" valueReference="1" causality="input" variability="continuous">
      <Real min="-1" max="1" start="0.00001"/>
    </ScalarVariable>
    <!-- Index of variable = "2" -->
    <ScalarVariable name="y" valueReference="2" causality="output" variability="continuous">
      <Real/>
    </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2"/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="2"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#;
    assert_eq!(xml, expected);
}

#[test]
fn empty_model_structure_is_still_written() {
    let mut md = tiny();
    md.model_variables[1].causality = Causality::Local;
    md.model_structure = ModelStructure::default();
    let xml = to_xml(&md).unwrap();
    assert!(
        xml.contains("  </ModelVariables>\n  <ModelStructure/>\n"),
        "{xml}"
    );
}

/// One element read back: name, attributes (unescaped), depth.
#[derive(Debug)]
struct Elem {
    name: String,
    depth: usize,
    attrs: BTreeMap<String, String>,
}

/// Parses `xml` with quick-xml into its elements in document order, and its comments.
fn parse(xml: &str) -> (Vec<Elem>, Vec<String>) {
    let mut reader = Reader::from_str(xml);
    let mut elems = Vec::new();
    let mut comments = Vec::new();
    let mut depth = 0;
    loop {
        let ev = reader.read_event().expect("well-formed XML");
        let (start, empty) = match &ev {
            Event::Start(e) => (Some(e.clone()), false),
            Event::Empty(e) => (Some(e.clone()), true),
            Event::End(_) => {
                depth -= 1;
                (None, false)
            }
            Event::Comment(c) => {
                comments.push(c.to_string());
                (None, false)
            }
            Event::Eof => break,
            _ => (None, false),
        };
        if let Some(e) = start {
            let name = e.name().as_ref().to_string();
            let mut attrs = BTreeMap::new();
            for a in e.attributes() {
                let a = a.expect("well-formed attribute");
                let key = a.key.as_ref().to_string();
                let value = a.normalized_value(XmlVersion::Implicit1_0).unwrap();
                assert!(
                    attrs.insert(key.clone(), value.into_owned()).is_none(),
                    "duplicate attribute {key}"
                );
            }
            elems.push(Elem { name, depth, attrs });
            if !empty {
                depth += 1;
            }
        }
    }
    assert_eq!(depth, 0);
    (elems, comments)
}

#[test]
fn sample_reads_back_in_schema_order() {
    let md = sample();
    let xml = to_xml(&md).unwrap();
    assert!(xml.starts_with("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"));
    let (elems, comments) = parse(&xml);

    let top: Vec<&str> = elems
        .iter()
        .filter(|e| e.depth == 1)
        .map(|e| e.name.as_str())
        .collect();
    assert_eq!(
        top,
        [
            "CoSimulation",
            "UnitDefinitions",
            "TypeDefinitions",
            "LogCategories",
            "DefaultExperiment",
            "ModelVariables",
            "ModelStructure"
        ]
    );
    let ms: Vec<&str> = elems
        .iter()
        .filter(|e| e.depth == 2)
        .map(|e| e.name.as_str())
        .skip_while(|n| *n != "Outputs")
        .collect();
    assert_eq!(ms, ["Outputs", "InitialUnknowns"]);

    let root = &elems[0];
    assert_eq!(root.name, "fmiModelDescription");
    assert_eq!(root.attrs["guid"], md.guid);
    assert!(!root.attrs.contains_key("generationDateAndTime"));
    assert_eq!(root.attrs["variableNamingConvention"], "flat");
    assert_eq!(root.attrs["numberOfEventIndicators"], "0");

    // One comment per variable, numbered from 1.
    let want: Vec<String> = (1..=md.model_variables.len())
        .map(|i| format!(" Index of variable = \"{i}\" "))
        .collect();
    assert_eq!(comments, want);

    // Variables in order, with their attributes.
    let svs: Vec<&Elem> = elems
        .iter()
        .filter(|e| e.name == "ScalarVariable")
        .collect();
    assert_eq!(svs.len(), md.model_variables.len());
    for (sv, v) in svs.iter().zip(&md.model_variables) {
        assert_eq!(sv.attrs["name"], v.name);
        assert_eq!(sv.attrs["valueReference"], v.value_reference.to_string());
        assert_eq!(sv.attrs["causality"], v.causality.as_str());
        assert_eq!(sv.attrs["variability"], v.variability.as_str());
        assert_eq!(
            sv.attrs.get("initial").map(String::as_str),
            v.initial.map(|i| i.as_str())
        );
        assert_eq!(sv.attrs.get("description"), v.description.as_ref());
    }
    let label = svs.iter().find(|e| e.attrs["name"] == "label").unwrap();
    assert_eq!(
        label.attrs["description"], "a <label> & \"quotes\"\nover two lines",
        "escaping, including the newline, survives the round trip"
    );

    // Type elements follow their ScalarVariable.
    let types: Vec<&Elem> = elems
        .windows(2)
        .filter(|w| w[0].name == "ScalarVariable")
        .map(|w| &w[1])
        .collect();
    let names: Vec<&str> = types.iter().map(|e| e.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "Real",
            "Real",
            "Real",
            "Real",
            "Real",
            "Real",
            "Real",
            "Real",
            "Enumeration",
            "Integer",
            "Boolean",
            "String"
        ]
    );
    assert_eq!(types[0].attrs["unit"], "rad");
    assert_eq!(types[0].attrs["displayUnit"], "deg");
    assert_eq!(types[2].attrs["declaredType"], "Length");
    assert_eq!(types[2].attrs["nominal"], "2.7");
    assert_eq!(types[6].attrs["start"], "-0");
    assert!(!types[7].attrs.contains_key("derivative"));
    assert_eq!(types[8].attrs["declaredType"], "Mode");
    assert_eq!(types[8].attrs["start"], "1");
    assert_eq!(types[10].attrs["start"], "true");
    assert_eq!(types[11].attrs["start"], "x < y & 'z'");

    // Units: exponents only when non-zero, factor only when not 1.
    let base_units: Vec<&Elem> = elems.iter().filter(|e| e.name == "BaseUnit").collect();
    assert_eq!(base_units.len(), md.unit_definitions.len());
    let rad = &base_units[0];
    assert_eq!(rad.attrs.len(), 1);
    assert_eq!(rad.attrs["rad"], "1");
    let deg = elems
        .iter()
        .find(|e| e.name == "DisplayUnit" && e.attrs["name"] == "deg")
        .unwrap();
    let f: f64 = deg.attrs["factor"].parse().unwrap();
    assert_eq!(f, 180.0 / std::f64::consts::PI);

    let items: Vec<&Elem> = elems.iter().filter(|e| e.name == "Item").collect();
    assert_eq!(items.len(), 2);
    assert_eq!(items[1].attrs["value"], "2");

    let de = elems
        .iter()
        .find(|e| e.name == "DefaultExperiment")
        .unwrap();
    assert_eq!(de.attrs["stepSize"], "0.001");
    assert!(!de.attrs.contains_key("tolerance"));

    // ModelStructure.
    let unknowns: Vec<&Elem> = elems.iter().filter(|e| e.name == "Unknown").collect();
    let index: Vec<&str> = unknowns.iter().map(|u| u.attrs["index"].as_str()).collect();
    assert_eq!(index, ["6", "9", "5", "6"]);
    assert!(unknowns.iter().all(|u| u.attrs.len() == 1), "index only");
}

#[test]
fn invalid_description_is_refused_with_all_problems() {
    let mut md = sample();
    ra(&mut md.model_variables[0]).start = None;
    md.model_name.clear();
    let err = to_xml(&md).unwrap_err();
    let WriteError::Invalid(problems) = &err else {
        panic!("unexpected error {err}");
    };
    assert_eq!(problems.len(), 2, "{problems:?}");
    let text = err.to_string();
    assert!(text.contains("2 problem(s)"), "{text}");
    assert!(text.contains("steering_wheel_angle"), "{text}");
    assert!(text.contains("[model-name]"), "{text}");
}

#[test]
fn writing_is_deterministic() {
    assert_eq!(to_xml(&sample()).unwrap(), to_xml(&sample()).unwrap());
}

/// xs:double lexical space without INF/NaN: `[+-]?(d+(.d*)?|.d+)([eE][+-]?d+)?`.
fn is_xs_double(s: &str) -> bool {
    let s = s.strip_prefix(['+', '-']).unwrap_or(s);
    let (mantissa, exp) = match s.find(['e', 'E']) {
        Some(i) => (&s[..i], Some(&s[i + 1..])),
        None => (s, None),
    };
    let digits = |x: &str| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit());
    let mantissa_ok = match mantissa.split_once('.') {
        None => digits(mantissa),
        Some((a, b)) => (digits(a) && (b.is_empty() || digits(b))) || (a.is_empty() && digits(b)),
    };
    let exp_ok = exp.is_none_or(|e| digits(e.strip_prefix(['+', '-']).unwrap_or(e)));
    mantissa_ok && exp_ok
}

#[test]
fn reals_round_trip_exactly_and_are_xs_doubles() {
    let mut values = vec![
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.1,
        1.0 / 3.0,
        1e-5,
        -1e-5,
        1e-6,
        1e5,
        1e15,
        1e16,
        1e17,
        123456789012345680.0,
        1e300,
        -1e-300,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        5e-324,
        f64::EPSILON,
        std::f64::consts::PI,
        180.0 / std::f64::consts::PI,
        2.7,
        0.85,
        9.81,
        1e-3,
    ];
    // Plus pseudo-random bit patterns (a fixed xorshift, no dependency).
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    for _ in 0..20_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let v = f64::from_bits(x);
        if v.is_finite() {
            values.push(v);
        }
    }
    for v in values {
        let s = format_real(v);
        assert!(is_xs_double(&s), "{v:e} written as {s:?}");
        let back: f64 = s.parse().unwrap();
        assert_eq!(back.to_bits(), v.to_bits(), "{v:e} written as {s:?}");
        assert!(s.len() <= 24, "{v:e} written as {s:?} (too long)");
    }
    assert_eq!(format_real(1e-5), "0.00001");
    assert_eq!(format_real(1e5), "100000");
    assert_eq!(format_real(-0.0), "-0");
    assert_eq!(format_real(3.0), "3");
    assert_eq!(format_real(1e-7), "1e-7");
    assert_eq!(format_real(1e300), "1e300");
    assert_eq!(format_real(2.5e16), "2.5e16");
}

#[test]
fn reals_in_the_xml_read_back_to_the_same_bits() {
    let mut md = tiny();
    let tricky = [0.1 + 0.2, 1e-5, 6.02214076e23, -1.5e-12, 1.0 / 3.0];
    md.model_variables.truncate(1);
    md.model_structure = ModelStructure::default();
    for (i, t) in tricky.iter().enumerate() {
        let mut p = real(
            &format!("p{i}"),
            10 + i as u32,
            Causality::Parameter,
            Variability::Fixed,
        );
        ra(&mut p).start = Some(*t);
        md.model_variables.push(p);
    }
    let xml = to_xml(&md).unwrap();
    let (elems, _) = parse(&xml);
    let starts: Vec<f64> = elems
        .iter()
        .filter(|e| e.name == "Real")
        .skip(1)
        .map(|e| e.attrs["start"].parse().unwrap())
        .collect();
    assert_eq!(starts.len(), tricky.len());
    for (a, b) in starts.iter().zip(tricky) {
        assert_eq!(a.to_bits(), b.to_bits());
    }
}
