//! Code shared by the export layer's integration tests: the FMI callback struct a test
//! passes to `fmi2Instantiate`, with a logger written once, and a logger that records.

use fmu_export::ffi::Fmi2CallbackFunctions;
use std::ffi::{c_char, c_int, c_void, CStr};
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
