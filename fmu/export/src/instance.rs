//! One FMU instance: the FMI 2.0 Co-Simulation state machine around a model, written in safe
//! Rust. The C entry points in [`crate::entry`] only convert pointers and call these methods.

use crate::ffi::Fmi2Status;
use crate::log::Log;
use crate::model::{build_description, Context, FmuModel, StepOutcome};
use crate::table::{Access, BaseType, Table, Variable};
use modeldesc::{Causality, Initial, Variability, VariableKind};
use serde::{Deserialize, Serialize};
use std::any::{Any, TypeId};
use std::ffi::CString;
use std::sync::{Arc, Mutex};

/// The states of FMI 2.0 section 4.2.4 (stepInProgress never lasts: doStep is synchronous).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
    Fatal,
}

impl State {
    /// The standard's name of the state, for messages.
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::StepFailed => "StepFailed",
            State::StepCanceled => "StepCanceled",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }
}

use State as S;

/// Where each group of calls is allowed (FMI 2.0.4, table of section 4.2.4).
pub mod allowed {
    use super::State as S;
    /// fmi2SetupExperiment, fmi2EnterInitializationMode.
    pub const SETUP: &[S] = &[S::Instantiated];
    /// fmi2ExitInitializationMode.
    pub const EXIT_INIT: &[S] = &[S::InitializationMode];
    /// fmi2DoStep.
    pub const DO_STEP: &[S] = &[S::StepComplete];
    /// fmi2Terminate.
    pub const TERMINATE: &[S] = &[S::StepComplete, S::StepFailed, S::StepCanceled, S::Error];
    /// fmi2Reset, fmi2SetDebugLogging, and the FMU-state functions.
    pub const ANY_BUT_FATAL: &[S] = &[
        S::Instantiated,
        S::InitializationMode,
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
    ];
    /// fmi2GetReal and friends.
    pub const GET: &[S] = &[
        S::InitializationMode,
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
        S::Error,
    ];
    /// fmi2SetReal and friends (which variables, see `Instance::check_settable`).
    pub const SET: &[S] = &[S::Instantiated, S::InitializationMode, S::StepComplete];
    /// fmi2GetStatus and friends.
    pub const STATUS: &[S] = &[
        S::StepComplete,
        S::StepFailed,
        S::StepCanceled,
        S::Terminated,
    ];
}

/// The error of a refused call: the status to return and the message already logged.
#[derive(Debug, Clone, PartialEq)]
pub struct CallError {
    pub status: Fmi2Status,
    pub message: String,
}

/// Result of an FMI call: the status to return on success (fmi2OK, fmi2Warning, fmi2Discard).
pub type CallResult<T = Fmi2Status> = Result<T, CallError>;

/// Magic of a serialised FMU state.
const STATE_MAGIC: &[u8; 8] = b"YAWGSTAT";
/// Version of the header after the magic, which is this version itself and then the layout
/// tag ([`crate::layout`]) of what follows. The tag covers the layer's [`Snapshot`] and the
/// model in it, so this number changes only with the header.
const STATE_FORMAT_VERSION: u16 = 2;
/// The length of a serialised state's header: magic, format version, layout tag; the
/// snapshot (postcard) follows.
pub const STATE_HEADER_LEN: usize = STATE_MAGIC.len() + 2 + 16;

/// A saved FMU state (fmi2GetFMUstate): the model and the layer's own state.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Snapshot<M> {
    /// Guards against a foreign pointer or a state of another model. The first field: a
    /// serialised state's GUID is read before the rest, to name a state of another model as
    /// such whatever its layout.
    guid: String,
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    terminated: bool,
    last_successful_time: f64,
    model: M,
}

/// One instance of model `M`.
pub struct Instance<M: FmuModel> {
    /// The name given at instantiation.
    pub name: String,
    /// The logger.
    pub log: Log,
    table: Arc<Table<M>>,
    guid: String,
    ctx: Context,
    model: M,
    state: State,
    time: f64,
    start_time: f64,
    stop_time: Option<f64>,
    /// The model asked to end the run (Discard with terminate).
    terminated: bool,
    last_successful_time: f64,
    /// Something was set in initialisation mode since the last `initialize`.
    init_dirty: bool,
    /// Strings handed out by fmi2GetString, valid until the next call.
    pub string_buffer: Vec<CString>,
}

/// The model's table and description (with its GUID), unchecked: what fmi2Instantiate
/// needs. The checks run at packaging and in tests ([`crate::model::validate`]).
pub fn describe<M: FmuModel>() -> Result<(Table<M>, modeldesc::ModelDescription), String> {
    let table = Table::new(M::variables());
    let md = build_description(&M::info(), &table)?;
    Ok((table, md))
}

type Shared = (TypeId, Box<dyn Any + Send + Sync>);

/// The tables of [`shared_table`], per model type.
static SHARED: Mutex<Vec<Shared>> = Mutex::new(Vec::new());

/// Frees the shared tables when the library is unloaded (`dlclose`) or the process ends: a
/// master that loads and unloads an FMU many times leaks nothing. Instances still alive
/// then (a host that unloads without fmi2FreeInstance) keep their own references.
extern "C" fn free_shared_tables() {
    let taken = std::mem::take(&mut *SHARED.lock().unwrap_or_else(|e| e.into_inner()));
    drop(taken);
}

#[cfg(target_os = "linux")]
#[used]
#[link_section = ".fini_array"]
static FREE_SHARED_TABLES: extern "C" fn() = free_shared_tables;

/// The value [`SHARED`] holds for `key`, made by `make` (outside the lock) the first time.
fn shared<T: Clone + Send + Sync + 'static>(key: TypeId, make: impl FnOnce() -> T) -> T {
    let find = |known: &[Shared]| {
        known
            .iter()
            .find(|(t, _)| *t == key)
            .and_then(|(_, e)| e.downcast_ref::<T>())
            .cloned()
    };
    if let Some(e) = find(&SHARED.lock().unwrap_or_else(|e| e.into_inner())) {
        return e;
    }
    let made = make();
    let mut known = SHARED.lock().unwrap_or_else(|e| e.into_inner());
    // another thread may have made it meanwhile: every instance sees the first one
    if let Some(e) = find(&known) {
        return e;
    }
    known.push((key, Box::new(made.clone())));
    made
}

/// `M`'s table and the GUID of its description ([`describe`]), built once per process and
/// model type and shared by its instances: both are functions of the static table, and
/// rendering and hashing the modelDescription at every fmi2Instantiate was most of what
/// an instantiation cost.
pub fn shared_table<M: FmuModel>() -> (Arc<Table<M>>, Result<String, String>) {
    shared(TypeId::of::<M>(), || {
        let table = Table::new(M::variables());
        let guid = build_description(&M::info(), &table).map(|md| md.guid);
        (Arc::new(table), guid)
    })
}

/// The layout tag of `M`'s serialised state ([`crate::layout`]: the shape of [`Snapshot`]
/// with `M` in it), traced once per process and model type, at the first serialisation.
pub fn state_layout_tag<M: FmuModel>() -> Result<[u8; 16], String> {
    shared(
        TypeId::of::<Snapshot<M>>(),
        crate::layout::tag::<Snapshot<M>>,
    )
}

impl<M: FmuModel> Instance<M> {
    /// fmi2Instantiate, after the C layer has checked the pointers and the fmuType.
    pub fn new(guid_given: &str, ctx: Context, log: Log) -> Result<Self, String> {
        let (table, guid) = shared_table::<M>();
        let guid = guid?;
        if guid_given != guid {
            return Err(format!(
                "GUID '{guid_given}' does not match this binary's '{guid}': the modelDescription.xml \
                 and binaries/ come from different builds"
            ));
        }
        let mut model = M::instantiate(&ctx)?;
        table.apply_starts(&mut model);
        Ok(Instance {
            name: ctx.instance_name.clone(),
            log,
            table,
            guid,
            ctx,
            model,
            state: S::Instantiated,
            time: 0.0,
            start_time: 0.0,
            stop_time: None,
            terminated: false,
            last_successful_time: 0.0,
            init_dirty: true,
            string_buffer: Vec::new(),
        })
    }

    /// The current state.
    pub fn state(&self) -> State {
        self.state
    }

    /// The model (for tests of adapters).
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The communication time reached.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Logs `message` with `status` and returns it as the call's error.
    pub fn fail(&self, status: Fmi2Status, message: String) -> CallError {
        self.log.log(status, &message);
        CallError { status, message }
    }

    /// Refuses a call in a state the standard does not allow it in; the state is unchanged.
    pub fn require(&self, call: &str, states: &[State]) -> CallResult<()> {
        if states.contains(&self.state) {
            Ok(())
        } else {
            let list: Vec<_> = states.iter().map(|s| s.name()).collect();
            Err(self.fail(
                Fmi2Status::Error,
                format!(
                    "{call} is not allowed in state {} (allowed in: {})",
                    self.state.name(),
                    list.join(", ")
                ),
            ))
        }
    }

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> CallResult {
        self.require("fmi2SetDebugLogging", allowed::ANY_BUT_FATAL)?;
        self.log
            .set_debug_logging(on, categories)
            .map_err(|m| self.fail(Fmi2Status::Error, format!("fmi2SetDebugLogging: {m}")))?;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> CallResult {
        self.require("fmi2SetupExperiment", allowed::SETUP)?;
        if !start.is_finite() {
            return Err(self.fail(
                Fmi2Status::Error,
                format!("fmi2SetupExperiment: startTime {start} is not finite"),
            ));
        }
        if let Some(stop) = stop {
            if !(stop.is_finite() && stop >= start) {
                return Err(self.fail(
                    Fmi2Status::Error,
                    format!("fmi2SetupExperiment: stopTime {stop} is not a finite time >= startTime {start}"),
                ));
            }
        }
        self.start_time = start;
        self.stop_time = stop;
        self.time = start;
        self.last_successful_time = start;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.require("fmi2EnterInitializationMode", allowed::SETUP)?;
        self.state = S::InitializationMode;
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    fn run_initialize(&mut self) -> CallResult<()> {
        if self.init_dirty {
            let r = self.model.initialize(&self.log, self.start_time);
            if let Err(m) = r {
                self.state = S::Error;
                return Err(self.fail(Fmi2Status::Error, format!("initialisation failed: {m}")));
            }
            self.init_dirty = false;
        }
        Ok(())
    }

    /// fmi2ExitInitializationMode: computes the initial outputs and checks them.
    pub fn exit_initialization_mode(&mut self) -> CallResult {
        self.require("fmi2ExitInitializationMode", allowed::EXIT_INIT)?;
        self.init_dirty = true;
        self.run_initialize()?;
        self.check_outputs("fmi2ExitInitializationMode")?;
        self.state = S::StepComplete;
        Ok(Fmi2Status::Ok)
    }

    fn check_outputs(&mut self, call: &str) -> CallResult<()> {
        let bad = self.table.real_outputs().find_map(|v| match &v.access {
            Access::Real { get, .. } => {
                let x = get(&self.model);
                (!x.is_finite()).then(|| (v.desc.name.clone(), x))
            }
            _ => None,
        });
        match bad {
            Some((name, x)) => Err(self.output_not_finite(call, &name, x)),
            None => Ok(()),
        }
    }

    /// The error of an output that is not finite (the instance goes to the error state).
    fn output_not_finite(&mut self, call: &str, name: &str, x: f64) -> CallError {
        self.state = S::Error;
        self.fail(
            Fmi2Status::Error,
            format!(
                "{call} at t = {}: output '{name}' is {x}; the model left its valid range",
                self.time
            ),
        )
    }

    /// fmi2DoStep.
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult {
        self.require("fmi2DoStep", allowed::DO_STEP)?;
        if !(h.is_finite() && h > 0.0) {
            return Err(self.fail(
                Fmi2Status::Error,
                format!("fmi2DoStep: communicationStepSize {h} must be finite and > 0"),
            ));
        }
        let tol = 1e-9 * self.time.abs().max(h).max(1.0);
        if !t.is_finite() || (t - self.time).abs() > tol {
            return Err(self.fail(
                Fmi2Status::Error,
                format!(
                    "fmi2DoStep: currentCommunicationPoint {t} is not the FMU's time {} (no rollback)",
                    self.time
                ),
            ));
        }
        if let Some(stop) = self.stop_time {
            if t + h > stop + 1e-9 * stop.abs().max(1.0) {
                return Err(self.fail(
                    Fmi2Status::Error,
                    format!("fmi2DoStep: step to {} goes past stopTime {stop}", t + h),
                ));
            }
        }
        match self.model.do_step(&self.log, t, h) {
            Ok(StepOutcome::Done) => {
                self.time = t + h;
                self.last_successful_time = self.time;
                // non-finite outputs are refused by fmi2GetReal when read
                Ok(Fmi2Status::Ok)
            }
            Ok(StepOutcome::Discard { reason, terminate }) => {
                self.state = S::StepFailed;
                self.terminated = terminate;
                self.log.log(
                    Fmi2Status::Discard,
                    &format!("fmi2DoStep at t = {t}: {reason}"),
                );
                Ok(Fmi2Status::Discard)
            }
            Err(m) => {
                self.state = S::Error;
                Err(self.fail(Fmi2Status::Error, format!("fmi2DoStep at t = {t}: {m}")))
            }
        }
    }

    /// fmi2CancelStep: doStep never runs asynchronously, so there is nothing to cancel.
    pub fn cancel_step(&mut self) -> CallResult {
        Err(self.fail(
            Fmi2Status::Error,
            "fmi2CancelStep: no step is in progress (canRunAsynchronuously=false)".into(),
        ))
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> CallResult {
        self.require("fmi2Terminate", allowed::TERMINATE)?;
        self.state = S::Terminated;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2Reset: back to Instantiated with the start values, as after fmi2Instantiate; the
    /// model is [`FmuModel::reinstantiate`]'s (a fresh one, with whatever caches the adapter
    /// keeps).
    pub fn reset(&mut self) -> CallResult {
        self.require("fmi2Reset", allowed::ANY_BUT_FATAL)?;
        let mut model = match self.model.reinstantiate(&self.ctx) {
            Ok(m) => m,
            Err(m) => return Err(self.fail(Fmi2Status::Error, format!("fmi2Reset: {m}"))),
        };
        self.table.apply_starts(&mut model);
        self.model = model;
        self.state = S::Instantiated;
        self.time = 0.0;
        self.start_time = 0.0;
        self.stop_time = None;
        self.terminated = false;
        self.last_successful_time = 0.0;
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    fn lookup(&self, call: &str, ty: BaseType, vr: u32) -> CallResult<&Variable<M>> {
        self.table.lookup(ty, vr).ok_or_else(|| {
            self.fail(
                Fmi2Status::Error,
                format!(
                    "{call}: unknown {} value reference {vr} (this FMU has no such variable)",
                    ty.name()
                ),
            )
        })
    }

    /// Whether the standard lets this variable be set in the current state.
    fn check_settable(&self, call: &str, v: &Variable<M>) -> CallResult<()> {
        let d = &v.desc;
        let init = d.effective_initial();
        let ok = d.variability != Variability::Constant
            && v.settable()
            && match self.state {
                // (1): initial exact or approx; inputs carry their start too.
                S::Instantiated => {
                    matches!(init, Some(Initial::Exact | Initial::Approx))
                        || d.causality == Causality::Input
                }
                // (3): initial exact, or an input.
                S::InitializationMode => {
                    init == Some(Initial::Exact) || d.causality == Causality::Input
                }
                // (6): inputs and tunable parameters.
                S::StepComplete => {
                    d.causality == Causality::Input
                        || (d.causality == Causality::Parameter
                            && d.variability == Variability::Tunable)
                }
                _ => false,
            };
        if ok {
            Ok(())
        } else {
            Err(self.fail(
                Fmi2Status::Error,
                format!(
                    "{call}: variable '{}' (causality {}, variability {}) cannot be set in state {}",
                    d.name,
                    d.causality.as_str(),
                    d.variability.as_str(),
                    self.state.name()
                ),
            ))
        }
    }

    fn before_get(&mut self, call: &str) -> CallResult<()> {
        self.require(call, allowed::GET)?;
        if self.state == S::InitializationMode {
            self.run_initialize()?;
        }
        Ok(())
    }

    /// fmi2GetReal. An output that is not finite is an error (the NaN guard of the steps:
    /// checked where the values are read, so a step costs no pass over every output).
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> CallResult {
        self.before_get("fmi2GetReal")?;
        let mut bad = None;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            let v = self.lookup("fmi2GetReal", BaseType::Real, *vr)?;
            match &v.access {
                Access::Real { get, .. } => *o = get(&self.model),
                _ => unreachable!("table indexes by base type"),
            }
            if !o.is_finite() && v.desc.causality == Causality::Output && bad.is_none() {
                bad = Some((v.desc.name.clone(), *o));
            }
        }
        match bad {
            Some((name, x)) => Err(self.output_not_finite("fmi2GetReal", &name, x)),
            None => Ok(Fmi2Status::Ok),
        }
    }

    /// fmi2GetInteger (Integer and Enumeration variables).
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> CallResult {
        self.before_get("fmi2GetInteger")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            match &self
                .lookup("fmi2GetInteger", BaseType::Integer, *vr)?
                .access
            {
                Access::Integer { get, .. } => *o = get(&self.model),
                _ => unreachable!("table indexes by base type"),
            }
        }
        Ok(Fmi2Status::Ok)
    }

    /// fmi2GetBoolean.
    pub fn get_boolean(&mut self, vrs: &[u32], out: &mut [bool]) -> CallResult {
        self.before_get("fmi2GetBoolean")?;
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            match &self
                .lookup("fmi2GetBoolean", BaseType::Boolean, *vr)?
                .access
            {
                Access::Boolean { get, .. } => *o = get(&self.model),
                _ => unreachable!("table indexes by base type"),
            }
        }
        Ok(Fmi2Status::Ok)
    }

    /// fmi2GetString: the strings stay valid until the next call on this instance.
    pub fn get_string(&mut self, vrs: &[u32]) -> CallResult<Vec<String>> {
        self.before_get("fmi2GetString")?;
        let mut out = Vec::with_capacity(vrs.len());
        for vr in vrs {
            match &self.lookup("fmi2GetString", BaseType::String, *vr)?.access {
                Access::String { get, .. } => out.push(get(&self.model)),
                _ => unreachable!("table indexes by base type"),
            }
        }
        Ok(out)
    }

    /// fmi2SetReal: every value is checked (known, settable now, finite, within min/max)
    /// before any is applied, so a refused call changes nothing.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult {
        self.require("fmi2SetReal", allowed::SET)?;
        for (vr, x) in vrs.iter().zip(values) {
            let v = self.lookup("fmi2SetReal", BaseType::Real, *vr)?;
            self.check_settable("fmi2SetReal", v)?;
            if !x.is_finite() {
                return Err(self.fail(
                    Fmi2Status::Error,
                    format!(
                        "fmi2SetReal: value {x} for '{}' refused: not finite",
                        v.desc.name
                    ),
                ));
            }
            if let VariableKind::Real(a) = &v.desc.kind {
                let lo = a.min.unwrap_or(f64::NEG_INFINITY);
                let hi = a.max.unwrap_or(f64::INFINITY);
                if *x < lo || *x > hi {
                    let unit = a.unit.as_deref().unwrap_or("");
                    let c = crate::ranges::compact;
                    return Err(self.fail(
                        Fmi2Status::Error,
                        format!(
                            "fmi2SetReal: value {} {unit} for '{}' refused: outside [{}, {}] {unit}",
                            c(*x),
                            v.desc.name,
                            c(lo),
                            c(hi)
                        ),
                    ));
                }
            }
        }
        for (vr, x) in vrs.iter().zip(values) {
            if let Some(Variable {
                access: Access::Real { set: Some(s), .. },
                ..
            }) = self.table.lookup(BaseType::Real, *vr)
            {
                s(&mut self.model, *x);
            }
        }
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2SetInteger (Integer and Enumeration variables), checked like fmi2SetReal.
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        self.require("fmi2SetInteger", allowed::SET)?;
        for (vr, x) in vrs.iter().zip(values) {
            let v = self.lookup("fmi2SetInteger", BaseType::Integer, *vr)?;
            self.check_settable("fmi2SetInteger", v)?;
            let (lo, hi) = match &v.desc.kind {
                VariableKind::Integer(a) => (a.min, a.max),
                VariableKind::Enumeration(a) => (a.min, a.max),
                _ => (None, None),
            };
            let (lo, hi) = (lo.unwrap_or(i32::MIN), hi.unwrap_or(i32::MAX));
            if *x < lo || *x > hi {
                return Err(self.fail(
                    Fmi2Status::Error,
                    format!(
                        "fmi2SetInteger: value {x} for '{}' refused: outside [{lo}, {hi}]",
                        v.desc.name
                    ),
                ));
            }
        }
        for (vr, x) in vrs.iter().zip(values) {
            if let Some(Variable {
                access: Access::Integer { set: Some(s), .. },
                ..
            }) = self.table.lookup(BaseType::Integer, *vr)
            {
                s(&mut self.model, *x);
            }
        }
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2SetBoolean.
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> CallResult {
        self.require("fmi2SetBoolean", allowed::SET)?;
        for vr in vrs {
            let v = self.lookup("fmi2SetBoolean", BaseType::Boolean, *vr)?;
            self.check_settable("fmi2SetBoolean", v)?;
        }
        for (vr, x) in vrs.iter().zip(values) {
            if let Some(Variable {
                access: Access::Boolean { set: Some(s), .. },
                ..
            }) = self.table.lookup(BaseType::Boolean, *vr)
            {
                s(&mut self.model, *x);
            }
        }
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2SetString.
    pub fn set_string(&mut self, vrs: &[u32], values: &[String]) -> CallResult {
        self.require("fmi2SetString", allowed::SET)?;
        for vr in vrs {
            let v = self.lookup("fmi2SetString", BaseType::String, *vr)?;
            self.check_settable("fmi2SetString", v)?;
        }
        for (vr, x) in vrs.iter().zip(values) {
            if let Some(Variable {
                access: Access::String { set: Some(s), .. },
                ..
            }) = self.table.lookup(BaseType::String, *vr)
            {
                s(&mut self.model, x.clone());
            }
        }
        self.init_dirty = true;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2GetStatus / Real / Integer / Boolean / String status: only the kinds that mean
    /// something for a synchronous slave are answered.
    pub fn require_status(&self, call: &str) -> CallResult<()> {
        self.require(call, allowed::STATUS)
    }

    /// fmi2LastSuccessfulTime.
    pub fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    /// fmi2Terminated: the model asked to end the simulation.
    pub fn terminated(&self) -> bool {
        self.terminated
    }

    /// fmi2GetFMUstate.
    pub fn snapshot(&self) -> CallResult<Snapshot<M>> {
        self.require("fmi2GetFMUstate", allowed::ANY_BUT_FATAL)?;
        Ok(Snapshot {
            guid: self.guid.clone(),
            state: self.state,
            time: self.time,
            start_time: self.start_time,
            stop_time: self.stop_time,
            terminated: self.terminated,
            last_successful_time: self.last_successful_time,
            model: self.model.clone(),
        })
    }

    /// fmi2SetFMUstate.
    pub fn restore(&mut self, s: &Snapshot<M>) -> CallResult {
        self.require("fmi2SetFMUstate", allowed::ANY_BUT_FATAL)?;
        if s.guid != self.guid {
            return Err(self.fail(
                Fmi2Status::Error,
                format!(
                    "fmi2SetFMUstate: the state belongs to GUID {}, this FMU is {}",
                    s.guid, self.guid
                ),
            ));
        }
        self.state = s.state;
        self.time = s.time;
        self.start_time = s.start_time;
        self.stop_time = s.stop_time;
        self.terminated = s.terminated;
        self.last_successful_time = s.last_successful_time;
        self.model = s.model.clone();
        self.init_dirty = false;
        Ok(Fmi2Status::Ok)
    }

    /// fmi2SerializeFMUstate's bytes: magic, format version, the layout tag of this binary's
    /// state type ([`state_layout_tag`]), then the snapshot (postcard).
    pub fn serialize(&self, s: &Snapshot<M>) -> CallResult<Vec<u8>> {
        self.require("fmi2SerializeFMUstate", allowed::ANY_BUT_FATAL)?;
        let err = |m: String| self.fail(Fmi2Status::Error, format!("fmi2SerializeFMUstate: {m}"));
        let tag = state_layout_tag::<M>().map_err(|e| {
            err(format!(
                "the layout of this model's state cannot be derived, so no state of it can be \
                 serialised: {e}"
            ))
        })?;
        let mut out = STATE_MAGIC.to_vec();
        out.extend_from_slice(&STATE_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&tag);
        let body =
            postcard::to_stdvec(s).map_err(|e| err(format!("cannot encode the state: {e}")))?;
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// fmi2DeSerializeFMUstate: refuses foreign bytes, other format versions, states of
    /// other GUIDs and states whose layout tag is not this binary's (bytes that a build with
    /// another state type wrote, which postcard could misread without an error).
    pub fn deserialize(&self, bytes: &[u8]) -> CallResult<Snapshot<M>> {
        self.require("fmi2DeSerializeFMUstate", allowed::ANY_BUT_FATAL)?;
        let err = |m: String| self.fail(Fmi2Status::Error, format!("fmi2DeSerializeFMUstate: {m}"));
        let n = STATE_MAGIC.len();
        if bytes.len() < n + 2 || &bytes[..n] != STATE_MAGIC {
            return Err(err(
                "the bytes are not a serialized yawguard FMU state".into()
            ));
        }
        let version = u16::from_le_bytes([bytes[n], bytes[n + 1]]);
        if version != STATE_FORMAT_VERSION {
            return Err(err(format!(
                "state format version {version}, this FMU reads version {STATE_FORMAT_VERSION}"
            )));
        }
        if bytes.len() < STATE_HEADER_LEN {
            return Err(err("the state is damaged: its header is cut short".into()));
        }
        let mut tag = [0u8; 16];
        tag.copy_from_slice(&bytes[n + 2..STATE_HEADER_LEN]);
        let body = &bytes[STATE_HEADER_LEN..];
        // the GUID first (the snapshot's first field, a string in every layout)
        let guid = postcard::take_from_bytes::<String>(body)
            .map_err(|e| err(format!("the state is damaged: {e}")))?
            .0;
        if guid != self.guid {
            return Err(err(format!(
                "the state belongs to GUID {guid}, this FMU is {}",
                self.guid
            )));
        }
        let ours = state_layout_tag::<M>().map_err(|e| {
            err(format!(
                "the layout of this model's state cannot be derived, so no state can be \
                 checked: {e}"
            ))
        })?;
        if tag != ours {
            return Err(err(format!(
                "the state was saved by a build of '{}' whose saved-state layout differs from \
                 this binary's (layout tag {}, this binary's {}): its bytes would be misread, so \
                 it is refused; restore it with the build that saved it",
                M::info().model_identifier,
                crate::layout::tag_hex(&tag),
                crate::layout::tag_hex(&ours)
            )));
        }
        postcard::from_bytes(body).map_err(|e| err(format!("the state is damaged: {e}")))
    }

    /// After a caught panic: the instance can no longer be trusted to step.
    pub fn poison(&mut self) {
        self.state = S::Error;
    }

    /// The model description's GUID.
    pub fn guid(&self) -> &str {
        &self.guid
    }
}
