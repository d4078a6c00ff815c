//! fmi2Reset through `FmuModel::reinstantiate`: a model that keeps a file cache across the
//! reset gets every start value back and runs bit for bit as a fresh instance, including when
//! the file or a parameter changed before or after the reset; a failed reinstantiation
//! leaves the instance as it was.

use fmu_export::instance::{describe, Instance, State};
use fmu_export::{Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// x' = u, y = k s x, where the scale s is the number in the file `scale_file` names (1 when
/// it is empty), read through a [`FileCache`] kept across fmi2Reset.
#[derive(Clone, Debug, Serialize, Deserialize)]
struct Scaled {
    u: f64,
    x: f64,
    k: f64,
    scale_file: String,
    scale: f64,
    fail_reset: i32,
    y: f64,
    #[serde(skip)]
    cache: FileCache<PathBuf, f64>,
    /// How many times `reinstantiate` ran (kept, for the tests).
    #[serde(skip)]
    reinstantiations: u32,
}

impl FmuModel for Scaled {
    fn info() -> ModelInfo {
        ModelInfo {
            model_name: "scaled",
            model_identifier: "scaled",
            description: "test model with a file cache kept across fmi2Reset",
            version: "0.0.1",
            default_experiment: None,
            type_definitions: vec![],
        }
    }

    fn variables() -> Vec<Variable<Self>> {
        vec![
            Variable::real("u", 1, |m: &Self| m.u)
                .set_real(|m, v| m.u = v)
                .input(0.5.into())
                .unit("1")
                .range(-100.0, 100.0),
            Variable::real("k", 2, |m: &Self| m.k)
                .set_real(|m, v| m.k = v)
                .parameter(1.0.into())
                .unit("1"),
            Variable::real("y", 3, |m: &Self| m.y).output().unit("1"),
            Variable::string("scale_file", 4, |m: &Self| m.scale_file.clone())
                .set_string(|m, v| m.scale_file = v)
                .parameter(Start::String(String::new())),
            Variable::integer("fail_reset", 5, |m: &Self| m.fail_reset)
                .set_integer(|m, v| m.fail_reset = v)
                .parameter(Start::Integer(0))
                .integer_range(0, 1),
        ]
    }

    fn instantiate(_ctx: &Context) -> Result<Self, String> {
        Ok(Scaled {
            // not the start values: the table's are applied after instantiate and reset
            u: 7.0,
            x: 3.0,
            k: 99.0,
            scale_file: "not the start".into(),
            scale: 0.0,
            fail_reset: 1,
            y: 0.0,
            cache: FileCache::default(),
            reinstantiations: 0,
        })
    }

    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        if self.fail_reset != 0 {
            return Err("refused for the test".into());
        }
        let mut m = Self::instantiate(ctx)?;
        m.cache = std::mem::take(&mut self.cache);
        m.reinstantiations = self.reinstantiations + 1;
        Ok(m)
    }

    fn initialize(&mut self, _log: &Log, _t: f64) -> Result<(), String> {
        self.scale = if self.scale_file.is_empty() {
            1.0
        } else {
            let path = PathBuf::from(&self.scale_file);
            let (s, _) = self.cache.get(path.clone(), |r| {
                let text = r.read_to_string(&path).map_err(|e| e.to_string())?;
                text.trim().parse::<f64>().map_err(|e| e.to_string())
            })?;
            *s
        };
        self.x = 0.0;
        self.y = 0.0;
        Ok(())
    }

    fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
        self.x += self.u * h;
        self.y = self.k * self.scale * self.x;
        Ok(StepOutcome::Done)
    }
}

fn new_inst() -> Instance<Scaled> {
    let guid = describe::<Scaled>().unwrap().1.guid;
    let ctx = Context {
        instance_name: "s".into(),
        resources: None,
    };
    Instance::new(&guid, ctx, Log::silent()).unwrap()
}

/// The serialised FMU state: the layer's state and every variable and internal value (the
/// cache is not part of it).
fn state_bytes(i: &Instance<Scaled>) -> Vec<u8> {
    i.serialize(&i.snapshot().unwrap()).unwrap()
}

/// Sets the parameters, runs 0.5 s at 10 ms with u = 2 from 0.2 s on, terminates; returns
/// y at every communication point, as bits.
fn run(i: &mut Instance<Scaled>, k: Option<f64>, file: Option<&Path>) -> Vec<u64> {
    if let Some(k) = k {
        i.set_real(&[2], &[k]).unwrap();
    }
    if let Some(f) = file {
        i.set_string(&[4], &[f.display().to_string()]).unwrap();
    }
    i.setup_experiment(0.0, Some(0.5)).unwrap();
    i.enter_initialization_mode().unwrap();
    let mut y = [0.0];
    i.get_real(&[3], &mut y).unwrap();
    i.exit_initialization_mode().unwrap();
    let mut out = vec![y[0].to_bits()];
    for n in 0..50 {
        if n == 20 {
            i.set_real(&[1], &[2.0]).unwrap();
        }
        i.do_step(n as f64 * 0.01, 0.01).unwrap();
        i.get_real(&[3], &mut y).unwrap();
        out.push(y[0].to_bits());
    }
    i.terminate().unwrap();
    out
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("yawguard-reset-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn reset_gives_a_fresh_instance_that_keeps_only_the_cache() {
    let d = temp_dir("fresh");
    let file = d.join("scale.txt");
    std::fs::write(&file, "2.5").unwrap();
    let mut a = new_inst();
    let first = run(&mut a, Some(3.0), Some(&file));
    assert_eq!(a.model().cache.loads(), 1);
    a.reset().unwrap();
    assert_eq!(a.model().reinstantiations, 1);
    // every variable and internal value as a fresh instance has it (start values, not
    // instantiate's), and the layer's state too
    let fresh = new_inst();
    assert_eq!(a.state(), State::Instantiated);
    assert_eq!(state_bytes(&a), state_bytes(&fresh));
    assert_eq!(a.model().k, 1.0);
    assert_eq!(a.model().scale_file, "");
    // the same run again: the same bits, from the kept value (no second read of the value)
    let mut fresh = fresh;
    assert_eq!(run(&mut a, Some(3.0), Some(&file)), first);
    assert_eq!(run(&mut fresh, Some(3.0), Some(&file)), first);
    assert_eq!(a.model().cache.loads(), 1);
    assert_eq!(state_bytes(&a), state_bytes(&fresh));
    // reset from every state FMI allows it in (here: initialisation mode and step complete)
    a.reset().unwrap();
    a.setup_experiment(0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    a.reset().unwrap();
    assert_eq!(state_bytes(&a), state_bytes(&new_inst()));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_file_or_parameter_changed_around_the_reset_is_honoured() {
    let d = temp_dir("changed");
    let (file, other) = (d.join("scale.txt"), d.join("other.txt"));
    std::fs::write(&file, "2.5").unwrap();
    std::fs::write(&other, "4").unwrap();
    let mut a = new_inst();
    run(&mut a, None, Some(&file));
    // the file rewritten (same length, at once) between the run and the reset
    std::fs::write(&file, "7.5").unwrap();
    a.reset().unwrap();
    let want = run(&mut new_inst(), None, Some(&file));
    assert_eq!(run(&mut a, None, Some(&file)), want);
    assert_eq!(a.model().cache.loads(), 2);
    // rewritten between the reset and the initialisation
    a.reset().unwrap();
    a.set_string(&[4], &[file.display().to_string()]).unwrap();
    std::fs::write(&file, "0.5").unwrap();
    let want = run(&mut new_inst(), None, Some(&file));
    assert_eq!(run(&mut a, None, None), want);
    // another file, another parameter value, and back to the start values
    a.reset().unwrap();
    assert_eq!(
        run(&mut a, Some(2.0), Some(&other)),
        run(&mut new_inst(), Some(2.0), Some(&other))
    );
    a.reset().unwrap();
    assert_eq!(run(&mut a, None, None), run(&mut new_inst(), None, None));
    // the file gone: the error a fresh instance reports, not the kept value
    a.reset().unwrap();
    std::fs::remove_file(&other).unwrap();
    a.set_string(&[4], &[other.display().to_string()]).unwrap();
    a.setup_experiment(0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    let e = a.exit_initialization_mode().unwrap_err();
    assert!(e.message.contains("No such file"), "{}", e.message);
    // and the instance can be reset out of the error state
    a.reset().unwrap();
    assert_eq!(state_bytes(&a), state_bytes(&new_inst()));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_failed_reinstantiation_leaves_the_instance_as_it_was() {
    let mut a = new_inst();
    a.set_integer(&[5], &[1]).unwrap();
    a.setup_experiment(0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    a.exit_initialization_mode().unwrap();
    a.do_step(0.0, 0.01).unwrap();
    let before = state_bytes(&a);
    let e = a.reset().unwrap_err();
    assert!(
        e.message.contains("fmi2Reset: refused for the test"),
        "{}",
        e.message
    );
    assert_eq!(a.state(), State::StepComplete);
    assert_eq!(state_bytes(&a), before);
    a.do_step(0.01, 0.01).unwrap();
}
