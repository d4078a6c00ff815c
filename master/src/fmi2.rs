//! A thin, owned layer over the FMI 2.0 Co-Simulation C ABI.
//!
//! The shared library `binaries/linux64/<modelIdentifier>.so` is opened with
//! `libloading`; every entry point the master calls is resolved once into a
//! plain function pointer, so a call in the stepping loop costs one indirect
//! call and nothing else (no logging wrapper, no allocation).
//!
//! Why not the calling layer of `fmi-rs` (whose modelDescription reader and
//! validator this crate does use): its `FMU2<CS>` passes `fmi2Instantiate` a
//! pointer to a callback struct on the stack (an FMU that keeps the pointer, which
//! FMI 2.0 permits, would read freed memory), converts the raw status integer to a
//! Rust enum without checking it, is not `Send` (the Jacobi scheme steps instances
//! on worker threads), and allocates in `fmi2GetString`. Here the callback struct
//! and the logger environment live in boxes owned by the [`Instance`] until
//! `fmi2FreeInstance` has returned.

use std::collections::VecDeque;
use std::ffi::{c_char, c_int, c_void, CStr, CString};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::Mutex;

use thiserror::Error;

/// `fmi2OK`.
pub const OK: c_int = 0;
/// `fmi2Warning`.
pub const WARNING: c_int = 1;
/// `fmi2Discard`.
pub const DISCARD: c_int = 2;
/// `fmi2Error`.
pub const ERROR: c_int = 3;
/// `fmi2Fatal`.
pub const FATAL: c_int = 4;
/// `fmi2Pending`.
pub const PENDING: c_int = 5;

/// Human-readable name of an fmi2Status value.
pub fn status_name(status: c_int) -> &'static str {
    match status {
        OK => "fmi2OK",
        WARNING => "fmi2Warning",
        DISCARD => "fmi2Discard",
        ERROR => "fmi2Error",
        FATAL => "fmi2Fatal",
        PENDING => "fmi2Pending",
        _ => "an invalid fmi2Status",
    }
}

type Component = *mut c_void;
type LoggerFn =
    unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char, ...);

#[repr(C)]
struct CallbackFunctions {
    logger: Option<LoggerFn>,
    allocate_memory: Option<unsafe extern "C" fn(usize, usize) -> *mut c_void>,
    free_memory: Option<unsafe extern "C" fn(*mut c_void)>,
    step_finished: Option<unsafe extern "C" fn(*mut c_void, c_int)>,
    component_environment: *mut c_void,
}

extern "C" {
    fn yawguard_fmi2_logger(
        env: *mut c_void,
        instance: *const c_char,
        status: c_int,
        category: *const c_char,
        message: *const c_char,
        ...
    );
    fn calloc(n: usize, size: usize) -> *mut c_void;
    fn free(p: *mut c_void);
}

type SinkFn = unsafe extern "C" fn(*mut c_void, *const c_char, c_int, *const c_char, *const c_char);

/// The component environment handed to the FMU. `repr(C)` with the sink first:
/// the C shim reads the first pointer-sized field to find the sink.
#[repr(C)]
struct LogEnv {
    sink: SinkFn,
    instance: String,
    /// Minimum status printed to stderr (0 = everything, 1 = warnings and worse).
    echo_level: AtomicI32,
    recent: Mutex<VecDeque<String>>,
}

const RECENT_MESSAGES: usize = 16;

unsafe extern "C" fn log_sink(
    env: *mut c_void,
    _instance: *const c_char,
    status: c_int,
    category: *const c_char,
    message: *const c_char,
) {
    // Never unwind into C.
    let _ = std::panic::catch_unwind(|| {
        if env.is_null() {
            return;
        }
        // SAFETY: env is the LogEnv registered with this instance; it outlives it.
        let env = unsafe { &*(env as *const LogEnv) };
        let text = |p: *const c_char| {
            if p.is_null() {
                String::new()
            } else {
                // SAFETY: the FMU passes NUL-terminated strings.
                unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
            }
        };
        let category = text(category);
        let message = text(message);
        let line = format!(
            "[{}] {} [{}] {}",
            env.instance,
            status_name(status),
            category,
            message.trim_end()
        );
        if status >= env.echo_level.load(Ordering::Relaxed) {
            eprintln!("{line}");
        }
        if let Ok(mut recent) = env.recent.lock() {
            if recent.len() == RECENT_MESSAGES {
                recent.pop_front();
            }
            recent.push_back(line);
        }
    });
}

/// Errors while loading a binary or instantiating it.
#[derive(Debug, Error)]
pub enum LoadError {
    /// `dlopen` failed.
    #[error("cannot load the FMU binary {path}: {message}")]
    Open {
        /// The shared library.
        path: PathBuf,
        /// What the dynamic loader said.
        message: String,
    },
    /// A required FMI 2.0 function is not exported.
    #[error("the FMU binary {path} does not export the FMI 2.0 function {symbol}")]
    Symbol {
        /// The shared library.
        path: PathBuf,
        /// The missing function.
        symbol: String,
    },
    /// `fmi2Instantiate` returned NULL.
    #[error("fmi2Instantiate returned NULL for instance '{instance}'{}", fmt_messages(.messages))]
    Instantiate {
        /// The instance name.
        instance: String,
        /// The last messages the FMU logged.
        messages: Vec<String>,
    },
    /// A string argument contained a NUL byte.
    #[error("the string {0:?} contains a NUL byte")]
    Nul(String),
}

fn fmt_messages(messages: &[String]) -> String {
    if messages.is_empty() {
        String::new()
    } else {
        format!("; the FMU logged:\n  {}", messages.join("\n  "))
    }
}

/// The function pointers of one loaded FMU binary.
#[derive(Clone, Copy)]
#[allow(clippy::type_complexity)]
struct Api {
    instantiate: unsafe extern "C" fn(
        *const c_char,
        c_int,
        *const c_char,
        *const c_char,
        *const CallbackFunctions,
        c_int,
        c_int,
    ) -> Component,
    free_instance: unsafe extern "C" fn(Component),
    set_debug_logging: unsafe extern "C" fn(Component, c_int, usize, *const *const c_char) -> c_int,
    setup_experiment: unsafe extern "C" fn(Component, c_int, f64, f64, c_int, f64) -> c_int,
    enter_initialization_mode: unsafe extern "C" fn(Component) -> c_int,
    exit_initialization_mode: unsafe extern "C" fn(Component) -> c_int,
    terminate: unsafe extern "C" fn(Component) -> c_int,
    get_real: unsafe extern "C" fn(Component, *const u32, usize, *mut f64) -> c_int,
    get_integer: unsafe extern "C" fn(Component, *const u32, usize, *mut c_int) -> c_int,
    get_boolean: unsafe extern "C" fn(Component, *const u32, usize, *mut c_int) -> c_int,
    get_string: unsafe extern "C" fn(Component, *const u32, usize, *mut *const c_char) -> c_int,
    set_real: unsafe extern "C" fn(Component, *const u32, usize, *const f64) -> c_int,
    set_integer: unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> c_int,
    set_boolean: unsafe extern "C" fn(Component, *const u32, usize, *const c_int) -> c_int,
    set_string: unsafe extern "C" fn(Component, *const u32, usize, *const *const c_char) -> c_int,
    do_step: unsafe extern "C" fn(Component, f64, f64, c_int) -> c_int,
    get_boolean_status: Option<unsafe extern "C" fn(Component, c_int, *mut c_int) -> c_int>,
    get_real_status: Option<unsafe extern "C" fn(Component, c_int, *mut f64) -> c_int>,
    get_version: unsafe extern "C" fn() -> *const c_char,
    get_types_platform: unsafe extern "C" fn() -> *const c_char,
}

/// A loaded FMU shared library.
pub struct Binary {
    path: PathBuf,
    api: Api,
    lib: libloading::Library,
}

/// Whether the loader's reason is a missing Python C API symbol (`Py_*`, `_Py*`).
fn needs_python(reason: &str) -> bool {
    reason.contains("undefined symbol: Py") || reason.contains("undefined symbol: _Py")
}

/// libpython for Python-based FMUs, loaded once per process with RTLD_GLOBAL.
mod python {
    use std::path::{Path, PathBuf};
    use std::sync::{Mutex, OnceLock};

    /// `Ok(what was loaded)` or `Err(what was tried)`, decided once.
    static LOADED: OnceLock<Result<String, String>> = OnceLock::new();
    /// The binaries already told about.
    static ANNOUNCED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

    /// Candidates: $YAWGUARD_LIBPYTHON alone when set; else the library of the `python3`
    /// on PATH (sysconfig LIBDIR/INSTSONAME, with its prefix for PYTHONHOME), then the
    /// loader's own search for libpython3.13 .. 3.8.
    fn candidates() -> Vec<(String, Option<String>)> {
        if let Ok(p) = std::env::var("YAWGUARD_LIBPYTHON") {
            return vec![(p, None)];
        }
        let mut out = Vec::new();
        let probe = std::process::Command::new("python3")
            .args([
                "-c",
                "import sys, sysconfig; print(sysconfig.get_config_var('LIBDIR')); print(sysconfig.get_config_var('INSTSONAME')); print(sys.base_prefix)",
            ])
            .output();
        if let Ok(o) = probe {
            let text = String::from_utf8_lossy(&o.stdout).into_owned();
            let lines: Vec<&str> = text.lines().collect();
            if let [dir, so, prefix, ..] = lines[..] {
                out.push((format!("{dir}/{so}"), Some(prefix.to_string())));
            }
        }
        for minor in (8..=13).rev() {
            out.push((format!("libpython3.{minor}.so.1.0"), None));
        }
        out
    }

    /// Loads libpython globally (once); sets PYTHONHOME to the prefix of the `python3`
    /// it came from when PYTHONHOME is not set, so that an embedded interpreter finds its
    /// standard library.
    pub(super) fn load_libpython() -> Result<String, String> {
        LOADED
            .get_or_init(|| {
                let mut tried = Vec::new();
                for (lib, prefix) in candidates() {
                    // SAFETY: loading libpython runs its initialisers, nothing else.
                    match unsafe {
                        libloading::os::unix::Library::open(
                            Some(&lib),
                            libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_GLOBAL,
                        )
                    } {
                        Ok(l) => {
                            // stays loaded for the process: the FMU's code refers to it
                            std::mem::forget(l);
                            let mut note = format!("{lib} with RTLD_GLOBAL");
                            if let Some(prefix) = prefix {
                                if std::env::var_os("PYTHONHOME").is_none() {
                                    // SAFETY: set before any instance of the FMU exists;
                                    // the master's other threads read no environment here.
                                    unsafe { std::env::set_var("PYTHONHOME", &prefix) };
                                    note += &format!(" and PYTHONHOME={prefix}");
                                }
                            }
                            return Ok(note);
                        }
                        Err(e) => tried.push(format!("{lib}: {e}")),
                    }
                }
                Err(tried.join("; "))
            })
            .clone()
    }

    /// Says once per binary what was loaded for it.
    pub(super) fn announce(path: &Path, note: &str) {
        let mut seen = ANNOUNCED.lock().unwrap_or_else(|p| p.into_inner());
        if !seen.iter().any(|p| p == path) {
            seen.push(path.to_path_buf());
            eprintln!(
                "note: {} is a Python-based FMU (it needs the Python C API): loaded {note}",
                path.display()
            );
        }
    }
}

/// An error with its sources ("dlopen failed: <what dlerror said>"): libloading keeps the
/// loader's own words in the source.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let part = s.to_string();
        if !text.contains(&part) {
            text = format!("{text}: {part}");
        }
        src = s.source();
    }
    text
}

/// The dynamic loader's reason, without the path it starts with (dlerror says
/// "PATH: reason"; the error names the path already).
fn loader_reason(path: &Path, message: &str) -> String {
    let p = path.display().to_string();
    let m = message.trim();
    for prefix in [format!("{p}: "), format!("{p}:")] {
        if let Some(rest) = m.strip_prefix(&prefix) {
            return rest.trim().to_string();
        }
    }
    // libloading may prefix its own words; cut at the path if it appears
    match m.find(&format!("{p}: ")) {
        Some(i) => format!("{}{}", &m[..i], &m[i + p.len() + 2..]),
        None => m.to_string(),
    }
}

/// Resolves one function; its type comes from the field it is assigned to.
fn load<T: Copy>(lib: &libloading::Library, path: &Path, name: &str) -> Result<T, LoadError> {
    let mut cname = name.as_bytes().to_vec();
    cname.push(0);
    // SAFETY: T is the function type FMI 2.0 declares for `name`.
    unsafe { lib.get::<T>(cname.as_slice()) }
        .map(|s| *s)
        .map_err(|_| LoadError::Symbol {
            path: path.to_path_buf(),
            symbol: name.to_string(),
        })
}

macro_rules! sym {
    ($lib:expr, $path:expr, $name:literal) => {
        load(&$lib, $path, $name)?
    };
}

impl Binary {
    /// Opens the shared library and resolves the FMI 2.0 CS functions.
    pub fn open(path: &Path) -> Result<Binary, LoadError> {
        // SAFETY: loading a shared library runs its initialisers; that is the
        // contract of an FMU binary.
        let lib = unsafe {
            libloading::os::unix::Library::open(
                Some(path),
                libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL,
            )
        }
        .or_else(|e| {
            let reason = loader_reason(path, &error_chain(&e));
            if !needs_python(&reason) {
                return Err(LoadError::Open {
                    path: path.to_path_buf(),
                    message: reason,
                });
            }
            // A Python-based FMU (pythonfmu: needsExecutionTool="true") expects the host
            // to provide the Python C API: load libpython globally, then try again.
            match python::load_libpython() {
                Ok(note) => {
                    // SAFETY: as above.
                    let lib = unsafe {
                        libloading::os::unix::Library::open(
                            Some(path),
                            libloading::os::unix::RTLD_NOW | libloading::os::unix::RTLD_LOCAL,
                        )
                    }
                    .map_err(|e| LoadError::Open {
                        path: path.to_path_buf(),
                        message: format!(
                            "{} (after loading {note})",
                            loader_reason(path, &error_chain(&e))
                        ),
                    })?;
                    python::announce(path, &note);
                    Ok(lib)
                }
                Err(tried) => Err(LoadError::Open {
                    path: path.to_path_buf(),
                    message: format!(
                        "{reason}; it is a Python-based FMU and needs libpython loaded globally before it, which failed ({tried}); set YAWGUARD_LIBPYTHON=/path/to/libpython3.X.so.1.0 (the library of the Python its export was made with) and PYTHONHOME to that Python's prefix (plus PYTHONPATH for its packages), or start with LD_PRELOAD=/path/to/libpython3.X.so.1.0"
                    ),
                }),
            }
        })?;
        let lib: libloading::Library = lib.into();
        let get_boolean_status = load(&lib, path, "fmi2GetBooleanStatus").ok();
        let get_real_status = load(&lib, path, "fmi2GetRealStatus").ok();
        let api = Api {
            instantiate: sym!(lib, path, "fmi2Instantiate"),
            free_instance: sym!(lib, path, "fmi2FreeInstance"),
            set_debug_logging: sym!(lib, path, "fmi2SetDebugLogging"),
            setup_experiment: sym!(lib, path, "fmi2SetupExperiment"),
            enter_initialization_mode: sym!(lib, path, "fmi2EnterInitializationMode"),
            exit_initialization_mode: sym!(lib, path, "fmi2ExitInitializationMode"),
            terminate: sym!(lib, path, "fmi2Terminate"),
            get_real: sym!(lib, path, "fmi2GetReal"),
            get_integer: sym!(lib, path, "fmi2GetInteger"),
            get_boolean: sym!(lib, path, "fmi2GetBoolean"),
            get_string: sym!(lib, path, "fmi2GetString"),
            set_real: sym!(lib, path, "fmi2SetReal"),
            set_integer: sym!(lib, path, "fmi2SetInteger"),
            set_boolean: sym!(lib, path, "fmi2SetBoolean"),
            set_string: sym!(lib, path, "fmi2SetString"),
            do_step: sym!(lib, path, "fmi2DoStep"),
            get_boolean_status,
            get_real_status,
            get_version: sym!(lib, path, "fmi2GetVersion"),
            get_types_platform: sym!(lib, path, "fmi2GetTypesPlatform"),
        };
        Ok(Binary {
            path: path.to_path_buf(),
            api,
            lib,
        })
    }

    /// The path the library was loaded from.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What `fmi2GetVersion` returns.
    pub fn version(&self) -> String {
        // SAFETY: returns a static NUL-terminated string.
        unsafe { cstr_or_empty((self.api.get_version)()) }
    }

    /// What `fmi2GetTypesPlatform` returns.
    pub fn types_platform(&self) -> String {
        // SAFETY: returns a static NUL-terminated string.
        unsafe { cstr_or_empty((self.api.get_types_platform)()) }
    }

    /// Calls `fmi2Instantiate` (fmi2CoSimulation) and returns the owned instance.
    pub fn instantiate(
        self,
        instance_name: &str,
        guid: &str,
        resource_uri: Option<&str>,
        debug_logging: bool,
    ) -> Result<Instance, LoadError> {
        let env = Box::new(LogEnv {
            sink: log_sink,
            instance: instance_name.to_string(),
            echo_level: AtomicI32::new(if debug_logging { OK } else { WARNING }),
            recent: Mutex::new(VecDeque::new()),
        });
        let callbacks = Box::new(CallbackFunctions {
            logger: Some(yawguard_fmi2_logger),
            allocate_memory: Some(calloc),
            free_memory: Some(free),
            step_finished: None,
            component_environment: &*env as *const LogEnv as *mut c_void,
        });
        let name_c = cstring(instance_name)?;
        let guid_c = cstring(guid)?;
        let res_c = resource_uri.map(cstring).transpose()?;
        // SAFETY: arguments are valid NUL-terminated strings and boxed callbacks
        // that live as long as the returned Instance.
        let comp = unsafe {
            (self.api.instantiate)(
                name_c.as_ptr(),
                1, // fmi2CoSimulation
                guid_c.as_ptr(),
                res_c.as_ref().map_or(std::ptr::null(), |c| c.as_ptr()),
                &*callbacks,
                0,
                c_int::from(debug_logging),
            )
        };
        if comp.is_null() {
            let messages = env
                .recent
                .lock()
                .map(|r| r.iter().cloned().collect())
                .unwrap_or_default();
            return Err(LoadError::Instantiate {
                instance: instance_name.to_string(),
                messages,
            });
        }
        let inst = Instance {
            name: instance_name.to_string(),
            api: self.api,
            comp,
            env,
            callbacks,
            binary: Some(self),
            fatal: false,
        };
        if debug_logging {
            // SAFETY: valid component; zero categories means "all".
            unsafe { (inst.api.set_debug_logging)(inst.comp, 1, 0, std::ptr::null()) };
        }
        Ok(inst)
    }
}

fn cstring(s: &str) -> Result<CString, LoadError> {
    CString::new(s).map_err(|_| LoadError::Nul(s.to_string()))
}

unsafe fn cstr_or_empty(p: *const c_char) -> String {
    if p.is_null() {
        String::new()
    } else {
        unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
    }
}

/// One instantiated FMU (an `fmi2Component`) with the library that holds its code.
///
/// The raw `set_*`/`get_*`/`do_step` methods return the raw fmi2Status integer;
/// they do not allocate and are meant for the stepping loop.
pub struct Instance {
    name: String,
    api: Api,
    comp: Component,
    env: Box<LogEnv>,
    #[allow(dead_code)]
    callbacks: Box<CallbackFunctions>,
    binary: Option<Binary>,
    fatal: bool,
}

// SAFETY: FMI 2.0 allows an instance to be called from any thread as long as the
// calls are not concurrent; `&mut self` on every call guarantees that.
unsafe impl Send for Instance {}

impl Instance {
    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Records that a call returned fmi2Fatal: no further call is made, not
    /// even fmi2FreeInstance, and the library stays loaded (FMI 2.0, 2.1.3).
    pub fn mark_fatal(&mut self) {
        self.fatal = true;
    }

    /// The last messages the FMU logged (for error reports).
    pub fn recent_messages(&self) -> Vec<String> {
        self.env
            .recent
            .lock()
            .map(|r| r.iter().cloned().collect())
            .unwrap_or_default()
    }

    /// `fmi2SetupExperiment` (no tolerance).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> c_int {
        // SAFETY: valid component.
        unsafe {
            (self.api.setup_experiment)(
                self.comp,
                0,
                0.0,
                start,
                c_int::from(stop.is_some()),
                stop.unwrap_or(0.0),
            )
        }
    }

    /// `fmi2EnterInitializationMode`.
    pub fn enter_initialization_mode(&mut self) -> c_int {
        // SAFETY: valid component.
        unsafe { (self.api.enter_initialization_mode)(self.comp) }
    }

    /// `fmi2ExitInitializationMode`.
    pub fn exit_initialization_mode(&mut self) -> c_int {
        // SAFETY: valid component.
        unsafe { (self.api.exit_initialization_mode)(self.comp) }
    }

    /// `fmi2Terminate`.
    pub fn terminate(&mut self) -> c_int {
        // SAFETY: valid component.
        unsafe { (self.api.terminate)(self.comp) }
    }

    /// `fmi2DoStep(t, h, noSetFMUStatePriorToCurrentPoint = true)`.
    #[inline]
    pub fn do_step(&mut self, t: f64, h: f64) -> c_int {
        // SAFETY: valid component.
        unsafe { (self.api.do_step)(self.comp, t, h, 1) }
    }

    /// `fmi2SetReal`; `vrs` and `values` have equal length.
    #[inline]
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.set_real)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetReal`; `vrs` and `values` have equal length.
    #[inline]
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.get_real)(self.comp, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) }
    }

    /// `fmi2SetInteger` (also used for Enumeration).
    #[inline]
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.set_integer)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetInteger`.
    #[inline]
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.get_integer)(self.comp, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) }
    }

    /// `fmi2SetBoolean` (fmi2Boolean is a C int).
    #[inline]
    pub fn set_boolean(&mut self, vrs: &[u32], values: &[i32]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.set_boolean)(self.comp, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// `fmi2GetBoolean`.
    #[inline]
    pub fn get_boolean(&mut self, vrs: &[u32], values: &mut [i32]) -> c_int {
        debug_assert_eq!(vrs.len(), values.len());
        if vrs.is_empty() {
            return OK;
        }
        // SAFETY: slices of equal length.
        unsafe { (self.api.get_boolean)(self.comp, vrs.as_ptr(), vrs.len(), values.as_mut_ptr()) }
    }

    /// `fmi2SetString` for one variable.
    pub fn set_string(&mut self, vr: u32, value: &str) -> Result<c_int, LoadError> {
        let c = cstring(value)?;
        let p = c.as_ptr();
        // SAFETY: one valid string pointer.
        Ok(unsafe { (self.api.set_string)(self.comp, &vr, 1, &p) })
    }

    /// `fmi2GetString` for one variable.
    pub fn get_string(&mut self, vr: u32) -> (c_int, String) {
        let mut p: *const c_char = std::ptr::null();
        // SAFETY: one output slot.
        let status = unsafe { (self.api.get_string)(self.comp, &vr, 1, &mut p) };
        // SAFETY: the FMU returns a NUL-terminated string or NULL.
        (status, unsafe { cstr_or_empty(p) })
    }

    /// `fmi2GetBooleanStatus(fmi2Terminated)`, if the FMU exports it.
    pub fn terminated(&mut self) -> Option<bool> {
        let f = self.api.get_boolean_status?;
        let mut v: c_int = 0;
        // SAFETY: valid component and output pointer; 3 = fmi2Terminated.
        let status = unsafe { f(self.comp, 3, &mut v) };
        (status <= WARNING).then_some(v != 0)
    }

    /// `fmi2GetRealStatus(fmi2LastSuccessfulTime)`, if the FMU exports it and answers.
    pub fn last_successful_time(&mut self) -> Option<f64> {
        let f = self.api.get_real_status?;
        let mut v = f64::NAN;
        // SAFETY: valid component and output pointer; 2 = fmi2LastSuccessfulTime.
        let status = unsafe { f(self.comp, 2, &mut v) };
        (status <= WARNING && v.is_finite()).then_some(v)
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        if self.fatal {
            // Leak the component and keep the code mapped.
            if let Some(b) = self.binary.take() {
                std::mem::forget(b);
            }
            return;
        }
        if !self.comp.is_null() {
            // SAFETY: valid component, freed once.
            unsafe { (self.api.free_instance)(self.comp) };
            self.comp = std::ptr::null_mut();
        }
        // The library is unloaded only after fmi2FreeInstance returned.
        drop(self.binary.take().map(|b| b.lib));
    }
}
