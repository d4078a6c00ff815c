//! Code shared by the export layer's integration tests: the FMI callback struct a test
//! passes to `fmi2Instantiate`, with a logger written once, a logger that records, and the
//! test model they drive.

use fmu_export::ffi::Fmi2CallbackFunctions;
use fmu_export::instance::{describe, Instance};
use fmu_export::{Context, FileCache, FmuModel, Log, ModelInfo, Start, StepOutcome, Variable};
use serde::{Deserialize, Serialize};
use std::ffi::{c_char, c_int, c_void, CStr};
use std::path::PathBuf;
use std::sync::Mutex;

/// A logger as stable Rust can write it: the FMI 2.0 signature without the C varargs.
pub type PlainLogger =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// A logger that drops every message.
#[allow(dead_code)] // not every test binary that includes this module calls every item
pub unsafe extern "C" fn quiet_logger(
    _env: *mut c_void,
    _name: *const c_char,
    _status: c_int,
    _category: *const c_char,
    _message: *const c_char,
) {
}

/// The callback struct with `logger` as the FMI logger, no memory callbacks, no
/// stepFinished and a null component environment.
#[allow(dead_code)] // not every test binary that includes this module calls every item
pub fn callbacks(logger: PlainLogger) -> Fmi2CallbackFunctions {
    Fmi2CallbackFunctions {
        // SAFETY: stable Rust cannot define a C-variadic function; the export layer never
        // passes variadic arguments (the message is preformatted, and a '%' in it is
        // escaped), so a callee that reads none is called correctly.
        logger: Some(unsafe {
            std::mem::transmute::<
                PlainLogger,
                unsafe extern "C" fn(
                    *mut c_void,
                    *const c_char,
                    c_int,
                    *const c_char,
                    *const c_char,
                    ...
                ),
            >(logger)
        }),
        allocate_memory: None,
        free_memory: None,
        step_finished: None,
        component_environment: std::ptr::null_mut(),
    }
}

/// What [`recording_logger`] received: status, category, message.
static MESSAGES: Mutex<Vec<(i32, String, String)>> = Mutex::new(Vec::new());

/// A logger that records every message (of every instance of the test binary).
#[allow(dead_code)] // not every test binary that includes this module calls every item
pub unsafe extern "C" fn recording_logger(
    _env: *mut c_void,
    _name: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // SAFETY: the layer passes valid NUL-terminated strings.
    let text = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    MESSAGES
        .lock()
        .unwrap()
        .push((status, text(category), text(message)));
}

/// How many recorded messages contain `text`.
#[allow(dead_code)] // not every test binary that includes this module calls every item
pub fn count_logged(text: &str) -> usize {
    MESSAGES
        .lock()
        .unwrap()
        .iter()
        .filter(|(_, _, m)| m.contains(text))
        .count()
}

/// The recorded messages that contain `text`: status, category, message.
#[allow(dead_code)] // not every test binary that includes this module calls every item
pub fn logged(text: &str) -> Vec<(i32, String, String)> {
    MESSAGES
        .lock()
        .unwrap()
        .iter()
        .filter(|(_, _, m)| m.contains(text))
        .cloned()
        .collect()
}

/// The export layer's test model: y = k gain s x with x' = u, where the scale s is the
/// number in the file `scale_file` names (1 when it is empty), read through a [`FileCache`];
/// a variable of every base type; `mode` selects a failure from t = 0.5 on: 1 = error,
/// 2 = discard, 3 = panic, 4 = the output becomes NaN; 5 = fmi2Reset refuses (where the
/// model keeps its cache).
///
/// `KEEPS`: whether fmi2Reset keeps the file cache ([`FmuModel::reinstantiate`] of its own)
/// or makes a fresh model (the trait's default). [`Integrator`] is the model without.
#[allow(dead_code)] // not every test binary that includes this module reads every field
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Model<const KEEPS: bool> {
    pub u: f64,
    pub x: f64,
    pub k: f64,
    pub gain: f64,
    pub mode: i32,
    pub y: f64,
    pub label: String,
    pub flag: bool,
    pub scale_file: String,
    pub scale: f64,
    #[serde(skip)]
    pub cache: FileCache<PathBuf, f64>,
    /// How many times `reinstantiate` ran (kept across it, for the tests).
    #[serde(skip)]
    pub reinstantiations: u32,
}

/// The test model whose fmi2Reset makes a fresh model.
#[allow(dead_code)] // not every test binary that includes this module uses it
pub type Integrator = Model<false>;

/// The test model that keeps its file cache across fmi2Reset.
#[allow(dead_code)] // not every test binary that includes this module uses it
pub type Keeping = Model<true>;

/// Value references of [`Model`]'s variables.
#[allow(dead_code)] // not every test binary that includes this module uses every one
pub mod vr {
    pub const U: u32 = 1;
    pub const K: u32 = 2;
    pub const GAIN: u32 = 3;
    pub const Y: u32 = 4;
    pub const MODE: u32 = 5;
    pub const LABEL: u32 = 6;
    pub const FLAG: u32 = 7;
    pub const SCALE_FILE: u32 = 8;
}

impl<const KEEPS: bool> Model<KEEPS> {
    fn info_of() -> ModelInfo {
        ModelInfo {
            model_name: "integrator",
            model_identifier: "integrator",
            description: "test integrator",
            version: "0.0.1",
            default_experiment: None,
            type_definitions: vec![],
        }
    }

    fn variables_of() -> Vec<Variable<Self>> {
        vec![
            Variable::real("u", vr::U, |m: &Self| m.u)
                .set_real(|m, v| m.u = v)
                .input(0.0.into())
                .unit("m/s")
                .range(-100.0, 100.0),
            Variable::real("k", vr::K, |m: &Self| m.k)
                .set_real(|m, v| m.k = v)
                .parameter(1.0.into())
                .unit("1"),
            Variable::real("gain", vr::GAIN, |m: &Self| m.gain)
                .set_real(|m, v| m.gain = v)
                .parameter(1.0.into())
                .tunable()
                .unit("1"),
            Variable::real("y", vr::Y, |m: &Self| m.y)
                .output()
                .unit("m"),
            Variable::integer("mode", vr::MODE, |m: &Self| m.mode)
                .set_integer(|m, v| m.mode = v)
                .parameter(Start::Integer(0))
                .integer_range(0, 5),
            Variable::string("label", vr::LABEL, |m: &Self| m.label.clone())
                .set_string(|m, v| m.label = v)
                .parameter(Start::String("hello".into())),
            Variable::boolean("flag", vr::FLAG, |m: &Self| m.flag)
                .set_boolean(|m, v| m.flag = v)
                .input(Start::Boolean(false)),
            Variable::string("scale_file", vr::SCALE_FILE, |m: &Self| {
                m.scale_file.clone()
            })
            .set_string(|m, v| m.scale_file = v)
            .parameter(Start::String(String::new())),
        ]
    }

    fn fresh(_ctx: &Context) -> Result<Self, String> {
        Ok(Model {
            // not the start values: the table's are applied after instantiate and reset
            u: 7.0,
            x: 3.0,
            k: 99.0,
            gain: 0.0,
            mode: 1,
            y: 0.0,
            label: String::new(),
            flag: true,
            scale_file: "not the start".into(),
            scale: 0.0,
            cache: FileCache::default(),
            reinstantiations: 0,
        })
    }

    fn init(&mut self) -> Result<(), String> {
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

    fn step(&mut self, t: f64, h: f64) -> Result<StepOutcome, String> {
        if t >= 0.5 - 1e-12 {
            match self.mode {
                1 => return Err("model failure for the test".into()),
                2 => {
                    return Ok(StepOutcome::Discard {
                        reason: "end reached".into(),
                        terminate: true,
                    })
                }
                3 => panic!("deliberate panic in do_step"),
                4 => {
                    self.y = f64::NAN;
                    return Ok(StepOutcome::Done);
                }
                _ => {}
            }
        }
        self.x += self.u * h;
        self.y = self.k * self.gain * self.scale * self.x;
        Ok(StepOutcome::Done)
    }
}

/// `FmuModel` for a [`Model`] by its inherent functions, with the extra items given.
macro_rules! fmu_model {
    ($keeps:literal $($extra:item)*) => {
        impl FmuModel for Model<$keeps> {
            fn info() -> ModelInfo {
                Self::info_of()
            }
            fn variables() -> Vec<Variable<Self>> {
                Self::variables_of()
            }
            fn instantiate(ctx: &Context) -> Result<Self, String> {
                Self::fresh(ctx)
            }
            fn initialize(&mut self, _log: &Log, _t: f64) -> Result<(), String> {
                self.init()
            }
            fn do_step(&mut self, _log: &Log, t: f64, h: f64) -> Result<StepOutcome, String> {
                self.step(t, h)
            }
            $($extra)*
        }
    };
}

fmu_model!(false);
fmu_model!(
    true
    fn reinstantiate(&mut self, ctx: &Context) -> Result<Self, String> {
        if self.mode == 5 {
            return Err("refused for the test".into());
        }
        let mut m = Self::fresh(ctx)?;
        m.cache = std::mem::take(&mut self.cache);
        m.reinstantiations = self.reinstantiations + 1;
        Ok(m)
    }
);

/// A fresh instance of `M` with `M`'s GUID and a silent log.
#[allow(dead_code)] // not every test binary that includes this module uses it
pub fn new_inst<M: FmuModel>() -> Instance<M> {
    let guid = describe::<M>().unwrap().1.guid;
    let ctx = Context {
        instance_name: "i".into(),
        resources: None,
    };
    Instance::new(&guid, ctx, Log::silent()).unwrap()
}
