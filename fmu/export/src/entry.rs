//! The bodies of the fmi2* C entry points, generic over the model. Each converts the C
//! arguments (null and length checks), catches panics, and calls [`Instance`].
//!
//! # Safety
//!
//! Every function here is called by `export_fmu!` with the arguments of the C call. They
//! trust the environment only as far as FMI 2.0 requires: pointers are checked for null,
//! component and FMU-state pointers for this layer's magic tag, and array arguments are
//! read only for the lengths given.

use crate::ffi::*;
use crate::instance::{CallError, CallResult, Instance, Snapshot};
use crate::log::Log;
use crate::model::{Context, FmuModel};
use std::any::Any;
use std::ffi::{c_int, c_void, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

const INSTANCE_MAGIC: u64 = 0x5941_5747_494e_5354; // "YAWGINST"
const STATE_MAGIC: u64 = 0x5941_5747_5354_4154; // "YAWGSTAT"

struct Handle<M: FmuModel> {
    magic: u64,
    inst: Instance<M>,
}

struct StateHandle<M> {
    magic: u64,
    snap: Snapshot<M>,
}

fn panic_text(p: Box<dyn Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic payload".to_string()
    }
}

unsafe fn cstr<'a>(p: Fmi2String) -> Option<&'a str> {
    if p.is_null() {
        None
    } else {
        // SAFETY: FMI strings are NUL-terminated and live for the call.
        unsafe { CStr::from_ptr(p) }.to_str().ok()
    }
}

/// Runs `f` on the instance behind `c`, catching panics. A panic puts the instance in the
/// Error state and is logged; it never crosses the C boundary.
unsafe fn with<M: FmuModel>(
    c: Fmi2Component,
    call: &str,
    f: impl FnOnce(&mut Instance<M>) -> CallResult,
) -> Fmi2Status {
    if c.is_null() {
        return Fmi2Status::Error;
    }
    // SAFETY: c was returned by `instantiate::<M>` (checked by the magic tag below).
    let h = unsafe { &mut *(c as *mut Handle<M>) };
    if h.magic != INSTANCE_MAGIC {
        return Fmi2Status::Error;
    }
    match catch_unwind(AssertUnwindSafe(|| f(&mut h.inst))) {
        Ok(Ok(s)) => s,
        Ok(Err(CallError { status, .. })) => status,
        Err(p) => {
            let msg = panic_text(p);
            h.inst.poison();
            h.inst
                .log
                .error(&format!("{call}: internal error (panic caught): {msg}"));
            Fmi2Status::Error
        }
    }
}

/// A slice from a C array, refusing a null pointer with a non-zero length.
unsafe fn slice<'a, T>(
    inst: &Instance<impl FmuModel>,
    call: &str,
    what: &str,
    p: *const T,
    n: usize,
) -> CallResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(inst.fail(
            Fmi2Status::Error,
            format!("{call}: {what} is NULL but {n} elements were announced"),
        ));
    }
    // SAFETY: the environment promises n readable elements at p.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

unsafe fn slice_mut<'a, T>(
    inst: &Instance<impl FmuModel>,
    call: &str,
    what: &str,
    p: *mut T,
    n: usize,
) -> CallResult<&'a mut [T]> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() {
        return Err(inst.fail(
            Fmi2Status::Error,
            format!("{call}: {what} is NULL but {n} elements were announced"),
        ));
    }
    // SAFETY: the environment promises n writable elements at p.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}

/// fmi2GetTypesPlatform.
pub fn get_types_platform() -> *const std::ffi::c_char {
    c"default".as_ptr()
}

/// fmi2GetVersion.
pub fn get_version() -> *const std::ffi::c_char {
    c"2.0".as_ptr()
}

/// fmi2Instantiate: returns NULL (after logging why) for a wrong fmuType or GUID, missing
/// arguments, or a model that refuses to start.
///
/// # Safety
/// See the module documentation.
pub unsafe fn instantiate<M: FmuModel>(
    instance_name: Fmi2String,
    fmu_type: c_int,
    guid: Fmi2String,
    resource_location: Fmi2String,
    functions: *const Fmi2CallbackFunctions,
    _visible: Fmi2Boolean,
    logging_on: Fmi2Boolean,
) -> Fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: checked for null; the struct lives for the instance's lifetime (FMI 2.0).
        let (logger, env) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.component_environment),
            None => (None, std::ptr::null_mut()),
        };
        let name = unsafe { cstr(instance_name) }.unwrap_or("");
        let log = Log::new(logger, env, name, logging_on != 0);
        if instance_name.is_null() || name.is_empty() {
            log.error("fmi2Instantiate: instanceName is NULL or empty");
            return std::ptr::null_mut();
        }
        if fmu_type != FMI2_CO_SIMULATION {
            log.error(&format!(
                "fmi2Instantiate: fmuType {fmu_type} requested; this FMU supports only \
                 Co-Simulation (fmi2CoSimulation = 1)"
            ));
            return std::ptr::null_mut();
        }
        let Some(guid) = (unsafe { cstr(guid) }) else {
            log.error("fmi2Instantiate: fmuGUID is NULL or not UTF-8");
            return std::ptr::null_mut();
        };
        let resources = match unsafe { cstr(resource_location) } {
            None | Some("") => None,
            Some(uri) => match crate::uri::resource_dir(uri) {
                Ok(p) => Some(p),
                Err(m) => {
                    log.warning(&format!(
                        "fmi2Instantiate: {m}; continuing without a resources directory"
                    ));
                    None
                }
            },
        };
        let ctx = Context {
            instance_name: name.to_string(),
            resources,
        };
        match Instance::<M>::new(guid, ctx, log) {
            Ok(inst) => Box::into_raw(Box::new(Handle {
                magic: INSTANCE_MAGIC,
                inst,
            })) as Fmi2Component,
            Err(m) => {
                let log = Log::new(logger, env, name, true);
                log.error(&format!("fmi2Instantiate: {m}"));
                std::ptr::null_mut()
            }
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

/// fmi2FreeInstance.
///
/// # Safety
/// See the module documentation.
pub unsafe fn free_instance<M: FmuModel>(c: Fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let p = c as *mut Handle<M>;
        // SAFETY: c came from `instantiate::<M>`; the tag is cleared before freeing so a
        // second free of the same pointer is recognised in most cases.
        unsafe {
            if (*p).magic == INSTANCE_MAGIC {
                (*p).magic = 0;
                drop(Box::from_raw(p));
            }
        }
    }));
}

/// fmi2SetDebugLogging.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_debug_logging<M: FmuModel>(
    c: Fmi2Component,
    logging_on: Fmi2Boolean,
    n: usize,
    categories: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetDebugLogging", |i| {
            let cats = slice(i, "fmi2SetDebugLogging", "categories", categories, n)?;
            let mut names = Vec::with_capacity(n);
            for &p in cats {
                match cstr(p) {
                    Some(s) => names.push(s.to_string()),
                    None => {
                        return Err(i.fail(
                            Fmi2Status::Error,
                            "fmi2SetDebugLogging: a category is NULL or not UTF-8".into(),
                        ))
                    }
                }
            }
            i.set_debug_logging(logging_on != 0, &names)
        })
    }
}

/// fmi2SetupExperiment.
///
/// # Safety
/// See the module documentation.
pub unsafe fn setup_experiment<M: FmuModel>(
    c: Fmi2Component,
    _tolerance_defined: Fmi2Boolean,
    _tolerance: f64,
    start: f64,
    stop_defined: Fmi2Boolean,
    stop: f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetupExperiment", |i| {
            i.setup_experiment(start, (stop_defined != 0).then_some(stop))
        })
    }
}

/// fmi2EnterInitializationMode.
///
/// # Safety
/// See the module documentation.
pub unsafe fn enter_initialization_mode<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2EnterInitializationMode", |i| {
            i.enter_initialization_mode()
        })
    }
}

/// fmi2ExitInitializationMode.
///
/// # Safety
/// See the module documentation.
pub unsafe fn exit_initialization_mode<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2ExitInitializationMode", |i| {
            i.exit_initialization_mode()
        })
    }
}

/// fmi2Terminate.
///
/// # Safety
/// See the module documentation.
pub unsafe fn terminate<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2Terminate", |i| i.terminate()) }
}

/// fmi2Reset.
///
/// # Safety
/// See the module documentation.
pub unsafe fn reset<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2Reset", |i| i.reset()) }
}

/// fmi2GetReal.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_real<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetReal", |i| {
            let vrs = slice(i, "fmi2GetReal", "vr", vr, n)?;
            let out = slice_mut(i, "fmi2GetReal", "value", value, n)?;
            i.get_real(vrs, out)
        })
    }
}

/// fmi2GetInteger.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_integer<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Integer,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetInteger", |i| {
            let vrs = slice(i, "fmi2GetInteger", "vr", vr, n)?;
            let out = slice_mut(i, "fmi2GetInteger", "value", value, n)?;
            i.get_integer(vrs, out)
        })
    }
}

/// fmi2GetBoolean.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_boolean<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetBoolean", |i| {
            let vrs = slice(i, "fmi2GetBoolean", "vr", vr, n)?;
            let out = slice_mut(i, "fmi2GetBoolean", "value", value, n)?;
            let mut b = vec![false; n];
            let s = i.get_boolean(vrs, &mut b)?;
            for (o, x) in out.iter_mut().zip(b) {
                *o = x as Fmi2Boolean;
            }
            Ok(s)
        })
    }
}

/// fmi2GetString.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_string<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *mut Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetString", |i| {
            let vrs = slice(i, "fmi2GetString", "vr", vr, n)?;
            let out = slice_mut(i, "fmi2GetString", "value", value, n)?;
            let strings = i.get_string(vrs)?;
            i.string_buffer = strings
                .into_iter()
                .map(|s| CString::new(s.replace('\0', " ")).unwrap_or_default())
                .collect();
            for (o, s) in out.iter_mut().zip(&i.string_buffer) {
                *o = s.as_ptr();
            }
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2SetReal.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_real<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetReal", |i| {
            let vrs = slice(i, "fmi2SetReal", "vr", vr, n)?;
            let vals = slice(i, "fmi2SetReal", "value", value, n)?;
            i.set_real(vrs, vals)
        })
    }
}

/// fmi2SetInteger.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_integer<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Integer,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetInteger", |i| {
            let vrs = slice(i, "fmi2SetInteger", "vr", vr, n)?;
            let vals = slice(i, "fmi2SetInteger", "value", value, n)?;
            i.set_integer(vrs, vals)
        })
    }
}

/// fmi2SetBoolean.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_boolean<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetBoolean", |i| {
            let vrs = slice(i, "fmi2SetBoolean", "vr", vr, n)?;
            let vals = slice(i, "fmi2SetBoolean", "value", value, n)?;
            let b: Vec<bool> = vals.iter().map(|&x| x != 0).collect();
            i.set_boolean(vrs, &b)
        })
    }
}

/// fmi2SetString.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_string<M: FmuModel>(
    c: Fmi2Component,
    vr: *const Fmi2ValueReference,
    n: usize,
    value: *const Fmi2String,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetString", |i| {
            let vrs = slice(i, "fmi2SetString", "vr", vr, n)?;
            let vals = slice(i, "fmi2SetString", "value", value, n)?;
            let mut s = Vec::with_capacity(n);
            for (k, &p) in vals.iter().enumerate() {
                match cstr(p) {
                    Some(x) => s.push(x.to_string()),
                    None => {
                        return Err(i.fail(
                            Fmi2Status::Error,
                            format!(
                                "fmi2SetString: value for value reference {} is NULL or not UTF-8",
                                vrs[k]
                            ),
                        ))
                    }
                }
            }
            i.set_string(vrs, &s)
        })
    }
}

unsafe fn state_ref<'a, M: FmuModel>(
    i: &Instance<M>,
    call: &str,
    s: Fmi2FmuState,
) -> CallResult<&'a mut StateHandle<M>> {
    if s.is_null() {
        return Err(i.fail(Fmi2Status::Error, format!("{call}: FMUstate is NULL")));
    }
    // SAFETY: s was made by `get_fmu_state`/`deserialize_fmu_state` of this model (tag
    // checked below).
    let h = unsafe { &mut *(s as *mut StateHandle<M>) };
    if h.magic != STATE_MAGIC {
        return Err(i.fail(
            Fmi2Status::Error,
            format!("{call}: FMUstate was not made by this FMU or was freed"),
        ));
    }
    Ok(h)
}

/// fmi2GetFMUstate: a new state, or an overwrite of the one `*state` points to.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_fmu_state<M: FmuModel>(c: Fmi2Component, state: *mut Fmi2FmuState) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetFMUstate", |i| {
            if state.is_null() {
                return Err(i.fail(
                    Fmi2Status::Error,
                    "fmi2GetFMUstate: FMUstate argument is NULL".into(),
                ));
            }
            let snap = i.snapshot()?;
            if (*state).is_null() {
                *state = Box::into_raw(Box::new(StateHandle {
                    magic: STATE_MAGIC,
                    snap,
                })) as Fmi2FmuState;
            } else {
                state_ref::<M>(i, "fmi2GetFMUstate", *state)?.snap = snap;
            }
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2SetFMUstate.
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_fmu_state<M: FmuModel>(c: Fmi2Component, state: Fmi2FmuState) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetFMUstate", |i| {
            let h = state_ref::<M>(i, "fmi2SetFMUstate", state)?;
            i.restore(&h.snap)
        })
    }
}

/// fmi2FreeFMUstate: frees `*state` and sets it to NULL; NULL is accepted.
///
/// # Safety
/// See the module documentation.
pub unsafe fn free_fmu_state<M: FmuModel>(
    c: Fmi2Component,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2FreeFMUstate", |i| {
            if state.is_null() || (*state).is_null() {
                return Ok(Fmi2Status::Ok);
            }
            let h = state_ref::<M>(i, "fmi2FreeFMUstate", *state)?;
            h.magic = 0;
            drop(Box::from_raw(h as *mut StateHandle<M>));
            *state = std::ptr::null_mut();
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2SerializedFMUstateSize.
///
/// # Safety
/// See the module documentation.
pub unsafe fn serialized_fmu_state_size<M: FmuModel>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    size: *mut usize,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SerializedFMUstateSize", |i| {
            let h = state_ref::<M>(i, "fmi2SerializedFMUstateSize", state)?;
            if size.is_null() {
                return Err(i.fail(
                    Fmi2Status::Error,
                    "fmi2SerializedFMUstateSize: size is NULL".into(),
                ));
            }
            *size = i.serialize(&h.snap)?.len();
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2SerializeFMUstate.
///
/// # Safety
/// See the module documentation.
pub unsafe fn serialize_fmu_state<M: FmuModel>(
    c: Fmi2Component,
    state: Fmi2FmuState,
    buffer: *mut Fmi2Byte,
    size: usize,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SerializeFMUstate", |i| {
            let h = state_ref::<M>(i, "fmi2SerializeFMUstate", state)?;
            let bytes = i.serialize(&h.snap)?;
            if size < bytes.len() {
                return Err(i.fail(
                    Fmi2Status::Error,
                    format!(
                        "fmi2SerializeFMUstate: buffer of {size} bytes is smaller than the {} \
                         bytes fmi2SerializedFMUstateSize reports",
                        bytes.len()
                    ),
                ));
            }
            let out = slice_mut(
                i,
                "fmi2SerializeFMUstate",
                "serializedState",
                buffer,
                bytes.len(),
            )?;
            for (o, b) in out.iter_mut().zip(&bytes) {
                *o = *b as Fmi2Byte;
            }
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2DeSerializeFMUstate.
///
/// # Safety
/// See the module documentation.
pub unsafe fn deserialize_fmu_state<M: FmuModel>(
    c: Fmi2Component,
    buffer: *const Fmi2Byte,
    size: usize,
    state: *mut Fmi2FmuState,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2DeSerializeFMUstate", |i| {
            if state.is_null() {
                return Err(i.fail(
                    Fmi2Status::Error,
                    "fmi2DeSerializeFMUstate: FMUstate argument is NULL".into(),
                ));
            }
            let bytes = slice(
                i,
                "fmi2DeSerializeFMUstate",
                "serializedState",
                buffer as *const u8,
                size,
            )?;
            let snap = i.deserialize(bytes)?;
            if !(*state).is_null() {
                if let Ok(h) = state_ref::<M>(i, "fmi2DeSerializeFMUstate", *state) {
                    h.snap = snap;
                    return Ok(Fmi2Status::Ok);
                }
            }
            *state = Box::into_raw(Box::new(StateHandle {
                magic: STATE_MAGIC,
                snap,
            })) as Fmi2FmuState;
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false).
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_directional_derivative<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetDirectionalDerivative", |i| {
            Err(i.fail(
                Fmi2Status::Error,
                "fmi2GetDirectionalDerivative: not provided by this FMU \
                 (providesDirectionalDerivative=false)"
                    .into(),
            ))
        })
    }
}

/// fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false).
///
/// # Safety
/// See the module documentation.
pub unsafe fn set_real_input_derivatives<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2SetRealInputDerivatives", |i| {
            Err(i.fail(
                Fmi2Status::Error,
                "fmi2SetRealInputDerivatives: this FMU cannot interpolate inputs \
                 (canInterpolateInputs=false)"
                    .into(),
            ))
        })
    }
}

/// fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder=0).
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_real_output_derivatives<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetRealOutputDerivatives", |i| {
            Err(i.fail(
                Fmi2Status::Error,
                "fmi2GetRealOutputDerivatives: this FMU provides no output derivatives \
                 (maxOutputDerivativeOrder=0)"
                    .into(),
            ))
        })
    }
}

/// fmi2DoStep.
///
/// # Safety
/// See the module documentation.
pub unsafe fn do_step<M: FmuModel>(
    c: Fmi2Component,
    t: f64,
    h: f64,
    _no_set_prior: Fmi2Boolean,
) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2DoStep", |i| i.do_step(t, h)) }
}

/// fmi2CancelStep.
///
/// # Safety
/// See the module documentation.
pub unsafe fn cancel_step<M: FmuModel>(c: Fmi2Component) -> Fmi2Status {
    unsafe { with::<M>(c, "fmi2CancelStep", |i| i.cancel_step()) }
}

fn kind_name(kind: c_int) -> String {
    match kind {
        FMI2_DO_STEP_STATUS => "fmi2DoStepStatus".into(),
        FMI2_PENDING_STATUS => "fmi2PendingStatus".into(),
        FMI2_LAST_SUCCESSFUL_TIME => "fmi2LastSuccessfulTime".into(),
        FMI2_TERMINATED => "fmi2Terminated".into(),
        k => format!("unknown kind {k}"),
    }
}

fn no_status(i: &Instance<impl FmuModel>, call: &str, kind: c_int) -> CallError {
    i.fail(
        Fmi2Status::Error,
        format!(
            "{call}({}): no such status here; doStep is synchronous, so only \
             fmi2GetRealStatus(fmi2LastSuccessfulTime) and fmi2GetBooleanStatus(fmi2Terminated) \
             are answered",
            kind_name(kind)
        ),
    )
}

/// fmi2GetStatus: doStep never returns fmi2Pending, so no kind is answered.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_status<M: FmuModel>(c: Fmi2Component, kind: c_int, _v: *mut c_int) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetStatus", |i| {
            i.require_status("fmi2GetStatus")?;
            Err(no_status(i, "fmi2GetStatus", kind))
        })
    }
}

/// fmi2GetRealStatus: fmi2LastSuccessfulTime.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_real_status<M: FmuModel>(
    c: Fmi2Component,
    kind: c_int,
    v: *mut f64,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetRealStatus", |i| {
            i.require_status("fmi2GetRealStatus")?;
            if kind != FMI2_LAST_SUCCESSFUL_TIME {
                return Err(no_status(i, "fmi2GetRealStatus", kind));
            }
            if v.is_null() {
                return Err(i.fail(Fmi2Status::Error, "fmi2GetRealStatus: value is NULL".into()));
            }
            *v = i.last_successful_time();
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2GetIntegerStatus: no integer status kind exists for this FMU.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_integer_status<M: FmuModel>(c: Fmi2Component, kind: c_int) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetIntegerStatus", |i| {
            i.require_status("fmi2GetIntegerStatus")?;
            Err(no_status(i, "fmi2GetIntegerStatus", kind))
        })
    }
}

/// fmi2GetBooleanStatus: fmi2Terminated.
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_boolean_status<M: FmuModel>(
    c: Fmi2Component,
    kind: c_int,
    v: *mut Fmi2Boolean,
) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetBooleanStatus", |i| {
            i.require_status("fmi2GetBooleanStatus")?;
            if kind != FMI2_TERMINATED {
                return Err(no_status(i, "fmi2GetBooleanStatus", kind));
            }
            if v.is_null() {
                return Err(i.fail(
                    Fmi2Status::Error,
                    "fmi2GetBooleanStatus: value is NULL".into(),
                ));
            }
            *v = i.terminated() as Fmi2Boolean;
            Ok(Fmi2Status::Ok)
        })
    }
}

/// fmi2GetStringStatus: fmi2PendingStatus never applies (no asynchronous steps).
///
/// # Safety
/// See the module documentation.
pub unsafe fn get_string_status<M: FmuModel>(c: Fmi2Component, kind: c_int) -> Fmi2Status {
    unsafe {
        with::<M>(c, "fmi2GetStringStatus", |i| {
            i.require_status("fmi2GetStringStatus")?;
            Err(no_status(i, "fmi2GetStringStatus", kind))
        })
    }
}

/// The text of modelDescription.xml for this model after the full check
/// ([`crate::model::validate`]), or `error: ...` if it is invalid.
pub fn model_description_xml<M: FmuModel>() -> String {
    match catch_unwind(|| {
        crate::model::validate::<M>()
            .and_then(|md| modeldesc::to_xml(&md).map_err(|e| e.to_string()))
    }) {
        Ok(Ok(xml)) => xml,
        Ok(Err(m)) => format!("error: {m}"),
        Err(p) => format!("error: panic while describing the model: {}", panic_text(p)),
    }
}

/// documentation/index.html for this model, or `error: ...`.
pub fn documentation_html<M: FmuModel>() -> String {
    match catch_unwind(|| {
        crate::instance::describe::<M>().map(|(_, md)| crate::model::documentation_html(&md))
    }) {
        Ok(Ok(html)) => html,
        Ok(Err(m)) => format!("error: {m}"),
        Err(p) => format!("error: panic while describing the model: {}", panic_text(p)),
    }
}

/// The model's generated resources as a JSON array of `[path, contents]` pairs, or
/// `error: ...`.
pub fn generated_resources_json<M: FmuModel>() -> String {
    match catch_unwind(M::generated_resources) {
        Ok(files) => serde_json::to_string(&files)
            .unwrap_or_else(|e| format!("error: generated resources: {e}")),
        Err(p) => format!(
            "error: panic while generating the resources: {}",
            panic_text(p)
        ),
    }
}

/// Keeps a `*mut c_void` type name in scope for the macro's signatures.
pub type Opaque = c_void;
