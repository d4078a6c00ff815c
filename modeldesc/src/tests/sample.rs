//! The sample description the tests mutate, shared with the `write_samples` example (which
//! includes this file), hence the `modeldesc::` paths.

use modeldesc::types::*;
use modeldesc::units;

/// A Real variable with the given causality/variability and no other attributes.
pub fn real(name: &str, vr: u32, c: Causality, v: Variability) -> ScalarVariable {
    ScalarVariable {
        name: name.into(),
        value_reference: vr,
        description: None,
        causality: c,
        variability: v,
        initial: None,
        kind: VariableKind::Real(RealAttrs::default()),
    }
}

/// The Real attributes of a variable (panics for other kinds: test helper).
pub fn ra(v: &mut ScalarVariable) -> &mut RealAttrs {
    match &mut v.kind {
        VariableKind::Real(a) => a,
        k => panic!("not a Real: {k:?}"),
    }
}

/// A valid description exercising every part of the schema the types hold: inputs,
/// parameters of every base type, a calculated parameter, outputs, locals (one with initial
/// exact), an enumeration output, a discrete Integer, units with display units, type
/// definitions, log categories and a default experiment.
///
/// Indices (1-based): 1 steering_wheel_angle, 2 vx, 3 wheelbase, 4 friction_limit_factor,
/// 5 gain, 6 yaw_rate_target, 7 lag_state, 8 lag_rate, 9 mode, 10 count, 11 enabled,
/// 12 label.
pub fn sample() -> ModelDescription {
    use Causality as C;
    use Variability as V;
    let mut vars = Vec::new();

    let mut v = real("steering_wheel_angle", 0, C::Input, V::Continuous);
    v.description = Some("driver steering wheel angle".into());
    ra(&mut v).unit = Some("rad".into());
    ra(&mut v).display_unit = Some("deg".into());
    ra(&mut v).start = Some(0.0);
    ra(&mut v).min = Some(-20.0);
    ra(&mut v).max = Some(20.0);
    vars.push(v);

    let mut v = real("vx", 1, C::Input, V::Continuous);
    ra(&mut v).unit = Some("m/s".into());
    ra(&mut v).start = Some(20.0);
    ra(&mut v).min = Some(0.0);
    ra(&mut v).max = Some(100.0);
    vars.push(v);

    let mut v = real("wheelbase", 2, C::Parameter, V::Fixed);
    let a = ra(&mut v);
    a.declared_type = Some("Length".into());
    a.start = Some(2.7);
    a.min = Some(0.5);
    a.max = Some(5.0);
    a.nominal = Some(2.7);
    vars.push(v);

    let mut v = real("friction_limit_factor", 3, C::Parameter, V::Tunable);
    ra(&mut v).unit = Some("1".into());
    ra(&mut v).start = Some(0.85);
    vars.push(v);

    let mut v = real("gain", 4, C::CalculatedParameter, V::Fixed);
    ra(&mut v).unit = Some("1/s".into());
    vars.push(v);

    let mut v = real("yaw_rate_target", 5, C::Output, V::Continuous);
    ra(&mut v).unit = Some("rad/s".into());
    ra(&mut v).display_unit = Some("deg/s".into());
    vars.push(v);

    let mut v = real("lag_state", 6, C::Local, V::Continuous);
    v.initial = Some(Initial::Exact);
    ra(&mut v).start = Some(-0.0);
    vars.push(v);

    vars.push(real("lag_rate", 7, C::Local, V::Continuous));

    vars.push(ScalarVariable {
        name: "mode".into(),
        value_reference: 0,
        description: Some("controller mode".into()),
        causality: C::Output,
        variability: V::Discrete,
        initial: Some(Initial::Exact),
        kind: VariableKind::Enumeration(EnumerationAttrs {
            declared_type: "Mode".into(),
            start: Some(1),
            ..Default::default()
        }),
    });

    vars.push(ScalarVariable {
        name: "count".into(),
        value_reference: 1,
        description: None,
        causality: C::Local,
        variability: V::Discrete,
        initial: None,
        kind: VariableKind::Integer(IntegerAttrs {
            min: Some(0),
            ..Default::default()
        }),
    });

    vars.push(ScalarVariable {
        name: "enabled".into(),
        value_reference: 0,
        description: None,
        causality: C::Parameter,
        variability: V::Fixed,
        initial: None,
        kind: VariableKind::Boolean { start: Some(true) },
    });

    vars.push(ScalarVariable {
        name: "label".into(),
        value_reference: 0,
        description: Some("a <label> & \"quotes\"\nover two lines".into()),
        causality: C::Parameter,
        variability: V::Fixed,
        initial: None,
        kind: VariableKind::String {
            start: Some("x < y & 'z'".into()),
        },
    });

    let unit_names = ["rad", "m/s", "m", "1", "1/s", "rad/s"];
    let mut md = ModelDescription {
        fmi_version: "2.0".into(),
        model_name: "sample".into(),
        guid: String::new(),
        description: Some("a sample description for the tests".into()),
        author: Some("yawguard developers".into()),
        version: Some("0.1.0".into()),
        copyright: None,
        license: Some("MIT OR Apache-2.0".into()),
        generation_tool: Some("modeldesc tests".into()),
        number_of_event_indicators: Some(0),
        co_simulation: CoSimulation {
            model_identifier: "sample_model".into(),
            can_handle_variable_communication_step_size: true,
            can_get_and_set_fmu_state: true,
            can_serialize_fmu_state: true,
            ..Default::default()
        },
        unit_definitions: unit_names
            .iter()
            .map(|n| units::lookup(n).expect("known unit"))
            .collect(),
        type_definitions: vec![
            SimpleType {
                name: "Length".into(),
                description: None,
                kind: SimpleTypeKind::Real {
                    quantity: Some("Length".into()),
                    unit: Some("m".into()),
                    display_unit: Some("mm".into()),
                    min: Some(0.0),
                    max: None,
                    nominal: None,
                },
            },
            SimpleType {
                name: "Mode".into(),
                description: Some("controller mode".into()),
                kind: SimpleTypeKind::Enumeration {
                    quantity: None,
                    items: vec![
                        EnumItem {
                            name: "off".into(),
                            value: 1,
                            description: None,
                        },
                        EnumItem {
                            name: "on".into(),
                            value: 2,
                            description: Some("braking allowed".into()),
                        },
                    ],
                },
            },
        ],
        log_categories: vec![LogCategory {
            name: "logAll".into(),
            description: Some("all messages".into()),
        }],
        default_experiment: Some(DefaultExperiment {
            start_time: Some(0.0),
            stop_time: Some(10.0),
            tolerance: None,
            step_size: Some(1e-3),
        }),
        model_variables: vars,
        model_structure: ModelStructure {
            outputs: vec![Unknown::new(6), Unknown::new(9)],
            initial_unknowns: vec![Unknown::new(5), Unknown::new(6)],
        },
    };
    md.guid = modeldesc::derive_guid(&md);
    md
}
