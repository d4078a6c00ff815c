//! The full check of a model (`model::validate`) runs where the FMU is packaged and tested,
//! not in fmi2Instantiate: a model with two variables on one value reference, or an input
//! without a setter, or a start outside its range, is refused there with a message naming
//! the variables, and packaging gets `error: ...` instead of an XML text.

use fmu_export::entry::model_description_xml;
use fmu_export::model::validate;
use fmu_export::{Context, FmuModel, Log, ModelInfo, StepOutcome, Variable};
use serde::{Deserialize, Serialize};

/// Which defect the model's table has.
trait Defect {
    fn variables() -> Vec<Variable<Model<Self>>>
    where
        Self: Sized;
}

#[derive(Clone, Debug, Serialize, Deserialize)]
struct Model<D> {
    a: f64,
    #[serde(skip)]
    _d: std::marker::PhantomData<D>,
}

impl<D: Defect + Clone + std::fmt::Debug + Send + 'static> FmuModel for Model<D>
where
    Model<D>: Serialize + for<'de> Deserialize<'de>,
{
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "defective",
            model_identifier: "defective",
            description: "a model with a defect in its table",
            version: "0.0.1",
            default_experiment: None,
            type_definitions: vec![],
        }
    }
    fn variables() -> Vec<Variable<Self>> {
        D::variables()
    }
    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Model {
            a: 0.0,
            _d: std::marker::PhantomData,
        })
    }
    fn initialize(&mut self, _log: &Log, _t: f64) -> Result<(), String> {
        Ok(())
    }
    fn do_step(&mut self, _log: &Log, _t: f64, _h: f64) -> Result<StepOutcome, String> {
        Ok(StepOutcome::Done)
    }
}

macro_rules! defect {
    ($name:ident, $vars:expr) => {
        #[derive(Clone, Debug, Serialize, Deserialize)]
        struct $name;
        impl Defect for $name {
            fn variables() -> Vec<Variable<Model<Self>>> {
                $vars
            }
        }
    };
}

defect!(
    Sound,
    vec![
        Variable::real("a", 1, |m: &Model<Sound>| m.a)
            .set_real(|m, v| m.a = v)
            .parameter(1.0.into())
            .unit("m"),
        Variable::real("b", 2, |m: &Model<Sound>| 2.0 * m.a)
            .output()
            .unit("m"),
    ]
);
defect!(
    SharedReference,
    vec![
        Variable::real("a", 1, |m: &Model<SharedReference>| m.a)
            .set_real(|m, v| m.a = v)
            .parameter(1.0.into()),
        Variable::real("b", 1, |m: &Model<SharedReference>| m.a).output(),
    ]
);
defect!(
    NoSetter,
    vec![Variable::real("u", 1, |m: &Model<NoSetter>| m.a).input(0.0.into())]
);
defect!(
    StartOutOfRange,
    vec![Variable::real("a", 1, |m: &Model<StartOutOfRange>| m.a)
        .set_real(|m, v| m.a = v)
        .parameter(5.0.into())
        .range(0.0, 1.0)]
);

#[test]
fn a_sound_model_passes_and_packages() {
    let md = validate::<Model<Sound>>().unwrap();
    assert_eq!(md.model_variables.len(), 2);
    assert!(model_description_xml::<Model<Sound>>().starts_with("<?xml"));
}

#[test]
fn two_variables_on_one_value_reference_are_refused() {
    let e = validate::<Model<SharedReference>>().unwrap_err();
    assert!(
        e.contains("'a' and 'b' share the Real value reference 1"),
        "{e}"
    );
    let xml = model_description_xml::<Model<SharedReference>>();
    assert!(xml.starts_with("error: ") && xml.contains("share"), "{xml}");
}

#[test]
fn an_input_without_setter_is_refused() {
    let e = validate::<Model<NoSetter>>().unwrap_err();
    assert!(e.contains("'u' (causality input) has no setter"), "{e}");
}

#[test]
fn an_fmi_rule_is_checked_too() {
    let e = validate::<Model<StartOutOfRange>>().unwrap_err();
    assert!(e.contains("start-range") && e.contains("\"a\""), "{e}");
}
