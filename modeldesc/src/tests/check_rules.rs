//! One rejected example per checker rule (asserting the rule id and the variable named), plus
//! the grammar and date-time helpers and the "report everything" behaviour.

use super::{ra, real, sample};
use crate::check::{check, is_c_identifier, name_syntax, Problem, RULES};
use crate::types::*;

/// Asserts that `md` is refused with a problem of `rule` about `variable`.
fn assert_rejects(md: &ModelDescription, rule: &str, variable: Option<&str>) -> Vec<Problem> {
    let problems = check(md).expect_err("the checker accepted an invalid description");
    assert!(
        problems
            .iter()
            .any(|p| p.rule == rule && p.variable.as_deref() == variable),
        "expected a [{rule}] problem about {variable:?}, got:\n{}",
        problems
            .iter()
            .map(|p| format!("  {p}"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    for p in &problems {
        assert!(
            RULES.iter().any(|(id, _)| *id == p.rule),
            "rule id {:?} is not listed in RULES",
            p.rule
        );
    }
    problems
}

fn var<'a>(md: &'a mut ModelDescription, name: &str) -> &'a mut ScalarVariable {
    md.model_variables
        .iter_mut()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("no variable {name}"))
}

/// Generates one test per (test name, rule id, variable, mutation of the sample), and the
/// list of rule ids covered, which `every_rule_has_a_rejected_example` compares to RULES.
macro_rules! rule_tests {
    ($($test:ident: $rule:literal, $var:expr, |$md:ident| $body:block)*) => {
        $(
            #[test]
            fn $test() {
                let mut owned = sample();
                {
                    let $md: &mut ModelDescription = &mut owned;
                    $body
                }
                assert_rejects(&owned, $rule, $var);
            }
        )*
        const COVERED: &[&str] = &[$($rule),*];
    };
}

rule_tests! {
    fmi_version_must_be_2_0: "fmi-version", None, |md| {
        md.fmi_version = "3.0".into();
    }
    model_name_must_not_be_empty: "model-name", None, |md| {
        md.model_name = " ".into();
    }
    guid_must_not_be_empty: "guid", None, |md| {
        md.guid.clear();
    }
    model_identifier_must_be_a_c_identifier: "model-identifier", None, |md| {
        md.co_simulation.model_identifier = "target-yaw-rate".into();
    }
    model_identifier_must_not_be_empty: "model-identifier", None, |md| {
        md.co_simulation.model_identifier.clear();
    }
    control_characters_are_refused: "xml-char", Some("vx"), |md| {
        var(md, "vx").description = Some("bell \u{7}".into());
    }
    serialize_needs_get_and_set: "fmu-state", None, |md| {
        md.co_simulation.can_get_and_set_fmu_state = false;
    }
    unit_names_unique: "unit-unique", None, |md| {
        let again = md.unit_definitions[0].clone();
        md.unit_definitions.push(again);
    }
    unit_factor_not_zero: "unit-factor", None, |md| {
        md.unit_definitions[0].base_unit = Some(BaseUnit::default().scaled(0.0));
    }
    display_unit_names_unique: "display-unit", None, |md| {
        let rad = &mut md.unit_definitions[0];
        let again = rad.display_units[0].clone();
        rad.display_units.push(again);
    }
    type_names_unique: "type-unique", None, |md| {
        let again = md.type_definitions[0].clone();
        md.type_definitions.push(again);
    }
    enum_item_values_unique: "enum-items", None, |md| {
        if let SimpleTypeKind::Enumeration { items, .. } = &mut md.type_definitions[1].kind {
            items[1].value = items[0].value;
        }
    }
    log_categories_unique: "log-category", None, |md| {
        let again = md.log_categories[0].clone();
        md.log_categories.push(again);
    }
    stop_time_after_start_time: "default-experiment", None, |md| {
        md.default_experiment.as_mut().unwrap().stop_time = Some(0.0);
    }
    at_least_one_variable: "model-variables", None, |md| {
        md.model_variables.clear();
        md.model_structure = ModelStructure::default();
    }
    names_not_empty: "name-empty", None, |md| {
        var(md, "vx").name.clear();
    }
    names_unique: "name-unique", Some("steering_wheel_angle"), |md| {
        var(md, "vx").name = "steering_wheel_angle".into();
    }
    flat_names_without_tab: "name-syntax", Some("v\tx"), |md| {
        var(md, "vx").name = "v\tx".into();
    }
    value_references_unique_per_type: "value-reference-unique", Some("vx"), |md| {
        var(md, "vx").value_reference = 0; // steering_wheel_angle's
    }
    causality_variability_legal: "causality-variability", Some("vx"), |md| {
        var(md, "vx").variability = Variability::Fixed;
    }
    only_reals_are_continuous: "type-variability", Some("count"), |md| {
        var(md, "count").variability = Variability::Continuous;
    }
    inputs_have_no_initial: "initial-allowed", Some("vx"), |md| {
        var(md, "vx").initial = Some(Initial::Exact);
    }
    inputs_need_start: "start-required", Some("vx"), |md| {
        ra(var(md, "vx")).start = None;
    }
    calculated_has_no_start: "start-forbidden", Some("yaw_rate_target"), |md| {
        ra(var(md, "yaw_rate_target")).start = Some(0.0);
    }
    start_must_be_finite: "finite", Some("vx"), |md| {
        ra(var(md, "vx")).start = Some(f64::NAN);
    }
    min_not_above_max: "min-max", Some("wheelbase"), |md| {
        ra(var(md, "wheelbase")).min = Some(6.0);
    }
    start_within_min_max: "start-range", Some("wheelbase"), |md| {
        ra(var(md, "wheelbase")).start = Some(10.0);
    }
    nominal_positive: "nominal-positive", Some("wheelbase"), |md| {
        ra(var(md, "wheelbase")).nominal = Some(0.0);
    }
    real_input_declares_its_range: "input-range", Some("vx"), |md| {
        ra(var(md, "vx")).max = None;
    }
    unit_must_be_declared: "unit-declared", Some("vx"), |md| {
        ra(var(md, "vx")).unit = Some("km/h".into());
    }
    display_unit_must_belong_to_unit: "display-unit-declared", Some("steering_wheel_angle"), |md| {
        ra(var(md, "steering_wheel_angle")).display_unit = Some("grad".into());
    }
    declared_type_must_exist: "declared-type", Some("wheelbase"), |md| {
        ra(var(md, "wheelbase")).declared_type = Some("Mass".into());
    }
    enumeration_start_is_an_item: "enum-value", Some("mode"), |md| {
        if let VariableKind::Enumeration(a) = &mut var(md, "mode").kind {
            a.start = Some(3);
        }
    }
    unknown_index_in_range: "unknown-index", None, |md| {
        md.model_structure.initial_unknowns.push(Unknown::new(13));
    }
    outputs_list_every_output: "outputs", Some("mode"), |md| {
        md.model_structure.outputs.pop();
    }
    initial_unknowns_list_calculated_parameters: "initial-unknowns", Some("gain"), |md| {
        md.model_structure.initial_unknowns.remove(0);
    }
}

#[test]
fn every_rule_has_a_rejected_example() {
    let missing: Vec<&str> = RULES
        .iter()
        .map(|(id, _)| *id)
        .filter(|id| !COVERED.contains(id))
        .collect();
    assert!(missing.is_empty(), "rules without a test: {missing:?}");
    let mut ids: Vec<&str> = RULES.iter().map(|(id, _)| *id).collect();
    ids.sort();
    ids.dedup();
    assert_eq!(ids.len(), RULES.len(), "duplicate rule ids");
}

// More examples for the rules with several cases.

#[test]
fn integer_and_enumeration_share_value_references() {
    let mut md = sample();
    var(&mut md, "count").value_reference = 0; // mode (Enumeration) has 0
    assert_rejects(&md, "value-reference-unique", Some("count"));
    // Different base types may reuse a number: the sample has Real, Enumeration, Boolean
    // and String variables with value reference 0 and is valid.
    assert_eq!(check(&sample()), Ok(()));
}

#[test]
fn parameters_and_constants_need_start() {
    let mut md = sample();
    ra(var(&mut md, "wheelbase")).start = None;
    assert_rejects(&md, "start-required", Some("wheelbase"));

    let mut md = sample();
    let mut c = real("pi", 50, Causality::Local, Variability::Constant);
    ra(&mut c).unit = Some("1".into());
    md.model_variables.push(c);
    assert_rejects(&md, "start-required", Some("pi"));
    ra(md.model_variables.last_mut().unwrap()).start = Some(std::f64::consts::PI);
    assert_eq!(check(&md), Ok(()));
}

#[test]
fn approx_needs_start_and_exact_output_is_not_an_initial_unknown() {
    let mut md = sample();
    var(&mut md, "yaw_rate_target").initial = Some(Initial::Approx);
    assert_rejects(&md, "start-required", Some("yaw_rate_target"));
    ra(var(&mut md, "yaw_rate_target")).start = Some(0.0);
    assert_eq!(check(&md), Ok(()));

    var(&mut md, "yaw_rate_target").initial = Some(Initial::Exact);
    assert_rejects(&md, "initial-unknowns", Some("yaw_rate_target"));
}

#[test]
fn illegal_initial_for_parameter() {
    let mut md = sample();
    var(&mut md, "wheelbase").initial = Some(Initial::Calculated);
    assert_rejects(&md, "initial-allowed", Some("wheelbase"));
}

#[test]
fn infinite_and_nan_values_everywhere() {
    let mut md = sample();
    ra(var(&mut md, "wheelbase")).max = Some(f64::INFINITY);
    ra(var(&mut md, "vx")).nominal = Some(f64::NEG_INFINITY);
    md.default_experiment.as_mut().unwrap().step_size = Some(f64::NAN);
    md.unit_definitions[1].display_units[0].factor = f64::INFINITY;
    assert_rejects(&md, "finite", Some("wheelbase"));
    assert_rejects(&md, "finite", Some("vx"));
    assert_rejects(&md, "default-experiment", None);
    assert_rejects(&md, "unit-factor", None);
}

#[test]
fn default_experiment_step_and_tolerance_positive() {
    let mut md = sample();
    md.default_experiment.as_mut().unwrap().step_size = Some(0.0);
    assert_rejects(&md, "default-experiment", None);
    let mut md = sample();
    md.default_experiment.as_mut().unwrap().tolerance = Some(-1e-6);
    assert_rejects(&md, "default-experiment", None);
}

#[test]
fn declared_type_of_other_base_type() {
    let mut md = sample();
    ra(var(&mut md, "wheelbase")).declared_type = Some("Mode".into());
    assert_rejects(&md, "declared-type", Some("wheelbase"));
}

#[test]
fn declared_type_supplies_unit_and_range() {
    // wheelbase has no unit of its own: it is "m" from type Length, display "mm".
    let mut md = sample();
    md.unit_definitions.retain(|u| u.name != "m");
    let problems = check(&md).unwrap_err();
    assert!(problems.iter().any(|p| p.rule == "unit-declared"));

    // Length has min 0: a negative start is out of range.
    let mut md = sample();
    let a = ra(var(&mut md, "wheelbase"));
    a.min = None;
    a.start = Some(-1.0);
    assert_rejects(&md, "start-range", Some("wheelbase"));
}

#[test]
fn display_unit_needs_a_unit() {
    let mut md = sample();
    ra(var(&mut md, "vx")).display_unit = Some("km/h".into());
    assert_eq!(check(&md), Ok(()), "km/h is a display unit of m/s");
    ra(var(&mut md, "vx")).unit = None;
    assert_rejects(&md, "display-unit-declared", Some("vx"));
}

#[test]
fn integer_ranges() {
    let mut md = sample();
    if let VariableKind::Integer(a) = &mut var(&mut md, "count").kind {
        a.max = Some(-1);
    }
    assert_rejects(&md, "min-max", Some("count"));
}

#[test]
fn outputs_ascending_and_only_outputs() {
    let mut md = sample();
    md.model_structure.outputs.reverse();
    assert_rejects(&md, "outputs", None);

    let mut md = sample();
    md.model_structure.outputs.insert(0, Unknown::new(2));
    assert_rejects(&md, "outputs", Some("vx"));
}

#[test]
fn initial_unknowns_are_computed_outputs_and_calculated_parameters() {
    let mut md = sample();
    md.model_structure.initial_unknowns.pop(); // yaw_rate_target
    assert_rejects(&md, "initial-unknowns", Some("yaw_rate_target"));

    // A local is never an initial unknown (no exposed states), whatever its initial.
    let mut md = sample();
    md.model_structure.initial_unknowns.push(Unknown::new(8)); // lag_rate, initial calculated
    assert_rejects(&md, "initial-unknowns", Some("lag_rate"));
}

#[test]
fn type_names_differ_from_variable_names() {
    let mut md = sample();
    md.type_definitions[0].name = "vx".into();
    ra(var(&mut md, "wheelbase")).declared_type = Some("vx".into());
    assert_rejects(&md, "type-unique", Some("vx"));
}

#[test]
fn enumeration_type_needs_items() {
    let mut md = sample();
    md.type_definitions[1].kind = SimpleTypeKind::Enumeration {
        quantity: None,
        items: vec![],
    };
    assert_rejects(&md, "enum-items", None);
}

#[test]
fn all_problems_are_reported() {
    let mut md = sample();
    md.model_name.clear();
    ra(var(&mut md, "vx")).start = None;
    ra(var(&mut md, "wheelbase")).start = Some(99.0);
    var(&mut md, "count").variability = Variability::Continuous;
    md.model_structure.outputs.clear();
    let problems = check(&md).unwrap_err();
    let got: Vec<(&str, Option<&str>)> = problems
        .iter()
        .map(|p| (p.rule, p.variable.as_deref()))
        .collect();
    for want in [
        ("model-name", None),
        ("start-required", Some("vx")),
        ("start-range", Some("wheelbase")),
        ("type-variability", Some("count")),
        ("outputs", Some("yaw_rate_target")),
        ("outputs", Some("mode")),
    ] {
        assert!(got.contains(&want), "missing {want:?} in {got:?}");
    }
}

#[test]
fn problem_display_names_variable_and_rule() {
    let mut md = sample();
    ra(var(&mut md, "vx")).start = None;
    let problems = check(&md).unwrap_err();
    let text = problems[0].to_string();
    assert!(text.contains("\"vx\""), "{text}");
    assert!(text.contains("[start-required]"), "{text}");
    let top = Problem {
        variable: None,
        rule: "guid",
        message: "empty".into(),
    };
    assert_eq!(top.to_string(), "[guid]: empty");
}

#[test]
fn flat_names() {
    assert_eq!(name_syntax("a b.c[1] 'x' der(y)"), Ok(()));
    assert!(name_syntax("a\nb").is_err());
    assert!(name_syntax("a\rb").is_err());
}

#[test]
fn c_identifiers() {
    for ok in ["a", "_", "target_yaw_rate", "Plant7", "_x9"] {
        assert!(is_c_identifier(ok), "{ok}");
    }
    for bad in ["", "7plant", "a-b", "a.b", "a b", "ä"] {
        assert!(!is_c_identifier(bad), "{bad}");
    }
}
