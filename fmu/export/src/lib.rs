//! The FMI 2.0 Co-Simulation export layer, written once. A model implements [`FmuModel`]
//! (its variable table, initialise, step; its state is the serde value of the model) and
//! `export_fmu!(Model);` in a cdylib crate exports every fmi2* function for it.
//!
//! The layer owns the state machine, the GUID check, resource-URI decoding, logging with
//! categories, panic catching at every entry point, null/length checks, refusal of NaN and
//! out-of-range values and of unknown value references, the NaN guard on outputs (after
//! initialisation, and on every fmi2GetReal of an output), FMU state get/set/serialize (the
//! serialised header carries a layout tag derived from the state type, [`layout`], so that a
//! state written by a build with another state layout is refused, not misread), and
//! fmi2Reset: a fresh model from [`FmuModel::reinstantiate`] (by default `instantiate` again;
//! an adapter overrides it to keep caches it checks before each use, such as a
//! [`kept::FileCache`] of the file a parameter names) with the start values applied.
//! Besides the fmi2* symbols, the library exports `yawguard_model_description_xml`,
//! `yawguard_documentation_html` and `yawguard_generated_resources`
//! ([`FmuModel::generated_resources`]), from which packaging writes the FMU archive: the XML
//! comes from the binary itself, so the two cannot disagree.
//!
//! The full check of a model (its variable table and every FMI 2.0 rule, [`model::validate`])
//! runs when packaging and in the test `export_fmu!` adds to every FMU crate; fmi2Instantiate
//! only builds the table's index and derives the GUID.

pub mod entry;
pub mod ffi;
pub mod instance;
pub mod kept;
pub mod layout;
pub mod log;
pub mod model;
pub mod ranges;
pub mod table;
pub mod testing;
pub mod uri;

pub use instance::{Instance, State};
pub use kept::{FileCache, Reads};
pub use log::Log;
pub use model::{Context, FmuModel, ModelInfo, StepOutcome};
pub use modeldesc;
pub use table::{Start, Table, Variable};
pub use uri::resource_file;

/// Exports the FMI 2.0 Co-Simulation C API for a type implementing [`FmuModel`].
/// Use it once, in the crate root of a `cdylib`.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {
        mod __fmi2_exports {
            use super::*;
            use std::ffi::{c_char, c_int, c_void};
            use $crate::entry as e;
            use $crate::ffi::*;
            type M = $model;

            /// fmi2GetTypesPlatform.
            #[no_mangle]
            pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
                e::get_types_platform()
            }
            /// fmi2GetVersion.
            #[no_mangle]
            pub extern "C" fn fmi2GetVersion() -> *const c_char {
                e::get_version()
            }
            /// fmi2SetDebugLogging.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetDebugLogging(
                c: Fmi2Component,
                on: Fmi2Boolean,
                n: usize,
                cats: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { e::set_debug_logging::<M>(c, on, n, cats) }
            }
            /// fmi2Instantiate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Instantiate(
                name: Fmi2String,
                fmu_type: c_int,
                guid: Fmi2String,
                resources: Fmi2String,
                functions: *const Fmi2CallbackFunctions,
                visible: Fmi2Boolean,
                logging_on: Fmi2Boolean,
            ) -> Fmi2Component {
                unsafe {
                    e::instantiate::<M>(
                        name, fmu_type, guid, resources, functions, visible, logging_on,
                    )
                }
            }
            /// fmi2FreeInstance.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeInstance(c: Fmi2Component) {
                unsafe { e::free_instance::<M>(c) }
            }
            /// fmi2SetupExperiment.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetupExperiment(
                c: Fmi2Component,
                tol_defined: Fmi2Boolean,
                tol: f64,
                start: f64,
                stop_defined: Fmi2Boolean,
                stop: f64,
            ) -> Fmi2Status {
                unsafe { e::setup_experiment::<M>(c, tol_defined, tol, start, stop_defined, stop) }
            }
            /// fmi2EnterInitializationMode.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2EnterInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { e::enter_initialization_mode::<M>(c) }
            }
            /// fmi2ExitInitializationMode.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2ExitInitializationMode(c: Fmi2Component) -> Fmi2Status {
                unsafe { e::exit_initialization_mode::<M>(c) }
            }
            /// fmi2Terminate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Terminate(c: Fmi2Component) -> Fmi2Status {
                unsafe { e::terminate::<M>(c) }
            }
            /// fmi2Reset.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2Reset(c: Fmi2Component) -> Fmi2Status {
                unsafe { e::reset::<M>(c) }
            }
            /// fmi2GetReal.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut f64,
            ) -> Fmi2Status {
                unsafe { e::get_real::<M>(c, vr, n, v) }
            }
            /// fmi2GetInteger.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { e::get_integer::<M>(c, vr, n, v) }
            }
            /// fmi2GetBoolean.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { e::get_boolean::<M>(c, vr, n, v) }
            }
            /// fmi2GetString.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { e::get_string::<M>(c, vr, n, v) }
            }
            /// fmi2SetReal.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetReal(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const f64,
            ) -> Fmi2Status {
                unsafe { e::set_real::<M>(c, vr, n, v) }
            }
            /// fmi2SetInteger.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetInteger(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { e::set_integer::<M>(c, vr, n, v) }
            }
            /// fmi2SetBoolean.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetBoolean(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { e::set_boolean::<M>(c, vr, n, v) }
            }
            /// fmi2SetString.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetString(
                c: Fmi2Component,
                vr: *const Fmi2ValueReference,
                n: usize,
                v: *const Fmi2String,
            ) -> Fmi2Status {
                unsafe { e::set_string::<M>(c, vr, n, v) }
            }
            /// fmi2GetFMUstate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { e::get_fmu_state::<M>(c, s) }
            }
            /// fmi2SetFMUstate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { e::set_fmu_state::<M>(c, s) }
            }
            /// fmi2FreeFMUstate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2FreeFMUstate(
                c: Fmi2Component,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { e::free_fmu_state::<M>(c, s) }
            }
            /// fmi2SerializedFMUstateSize.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
                c: Fmi2Component,
                s: Fmi2FmuState,
                size: *mut usize,
            ) -> Fmi2Status {
                unsafe { e::serialized_fmu_state_size::<M>(c, s, size) }
            }
            /// fmi2SerializeFMUstate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SerializeFMUstate(
                c: Fmi2Component,
                s: Fmi2FmuState,
                buf: *mut Fmi2Byte,
                size: usize,
            ) -> Fmi2Status {
                unsafe { e::serialize_fmu_state::<M>(c, s, buf, size) }
            }
            /// fmi2DeSerializeFMUstate.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
                c: Fmi2Component,
                buf: *const Fmi2Byte,
                size: usize,
                s: *mut Fmi2FmuState,
            ) -> Fmi2Status {
                unsafe { e::deserialize_fmu_state::<M>(c, buf, size, s) }
            }
            /// fmi2GetDirectionalDerivative.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
                c: Fmi2Component,
                _unknown: *const Fmi2ValueReference,
                _n_unknown: usize,
                _known: *const Fmi2ValueReference,
                _n_known: usize,
                _dv_known: *const f64,
                _dv_unknown: *mut f64,
            ) -> Fmi2Status {
                unsafe { e::get_directional_derivative::<M>(c) }
            }
            /// fmi2SetRealInputDerivatives.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _n: usize,
                _order: *const Fmi2Integer,
                _v: *const f64,
            ) -> Fmi2Status {
                unsafe { e::set_real_input_derivatives::<M>(c) }
            }
            /// fmi2GetRealOutputDerivatives.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
                c: Fmi2Component,
                _vr: *const Fmi2ValueReference,
                _n: usize,
                _order: *const Fmi2Integer,
                _v: *mut f64,
            ) -> Fmi2Status {
                unsafe { e::get_real_output_derivatives::<M>(c) }
            }
            /// fmi2DoStep.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2DoStep(
                c: Fmi2Component,
                t: f64,
                h: f64,
                no_prior: Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { e::do_step::<M>(c, t, h, no_prior) }
            }
            /// fmi2CancelStep.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2CancelStep(c: Fmi2Component) -> Fmi2Status {
                unsafe { e::cancel_step::<M>(c) }
            }
            /// fmi2GetStatus.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStatus(
                c: Fmi2Component,
                kind: c_int,
                v: *mut c_int,
            ) -> Fmi2Status {
                unsafe { e::get_status::<M>(c, kind, v) }
            }
            /// fmi2GetRealStatus.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetRealStatus(
                c: Fmi2Component,
                kind: c_int,
                v: *mut f64,
            ) -> Fmi2Status {
                unsafe { e::get_real_status::<M>(c, kind, v) }
            }
            /// fmi2GetIntegerStatus.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetIntegerStatus(
                c: Fmi2Component,
                kind: c_int,
                _v: *mut Fmi2Integer,
            ) -> Fmi2Status {
                unsafe { e::get_integer_status::<M>(c, kind) }
            }
            /// fmi2GetBooleanStatus.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetBooleanStatus(
                c: Fmi2Component,
                kind: c_int,
                v: *mut Fmi2Boolean,
            ) -> Fmi2Status {
                unsafe { e::get_boolean_status::<M>(c, kind, v) }
            }
            /// fmi2GetStringStatus.
            /// # Safety
            /// Called by the FMI environment with the arguments the standard describes.
            #[no_mangle]
            pub unsafe extern "C" fn fmi2GetStringStatus(
                c: Fmi2Component,
                kind: c_int,
                _v: *mut Fmi2String,
            ) -> Fmi2Status {
                unsafe { e::get_string_status::<M>(c, kind) }
            }

            static XML: std::sync::OnceLock<std::ffi::CString> = std::sync::OnceLock::new();
            static HTML: std::sync::OnceLock<std::ffi::CString> = std::sync::OnceLock::new();
            static RESOURCES: std::sync::OnceLock<std::ffi::CString> = std::sync::OnceLock::new();

            /// The modelDescription.xml of this binary (or `error: ...`), for packaging.
            #[no_mangle]
            pub extern "C" fn yawguard_model_description_xml() -> *const c_char {
                XML.get_or_init(|| {
                    std::ffi::CString::new(e::model_description_xml::<M>()).unwrap_or_default()
                })
                .as_ptr()
            }
            /// documentation/index.html of this binary (or `error: ...`), for packaging.
            #[no_mangle]
            pub extern "C" fn yawguard_documentation_html() -> *const c_char {
                HTML.get_or_init(|| {
                    std::ffi::CString::new(e::documentation_html::<M>()).unwrap_or_default()
                })
                .as_ptr()
            }
            /// The generated resources/ files of this binary as JSON `[[path, contents], ...]`
            /// (or `error: ...`), for packaging.
            #[no_mangle]
            pub extern "C" fn yawguard_generated_resources() -> *const c_char {
                RESOURCES
                    .get_or_init(|| {
                        std::ffi::CString::new(e::generated_resources_json::<M>())
                            .unwrap_or_default()
                    })
                    .as_ptr()
            }
            #[allow(dead_code)]
            fn _opaque(_: *mut c_void) {}

            /// Every FMU crate gets this test by construction: the full check of its
            /// variable table and modelDescription (duplicate value references, setters,
            /// every FMI 2.0 rule), which instantiation does not run.
            #[cfg(test)]
            #[test]
            fn model_description_passes_the_full_check() {
                if let Err(e) = $crate::model::validate::<M>() {
                    panic!("{e}");
                }
            }

            /// Every FMU crate gets this test by construction too: the layout tag of its
            /// serialised state can be derived from its state type
            /// (`fmu_export::layout`), so fmi2SerializeFMUstate can write it.
            #[cfg(test)]
            #[test]
            fn state_layout_can_be_derived() {
                if let Err(e) = $crate::instance::state_layout_tag::<M>() {
                    panic!("{e}");
                }
            }
        }
    };
}
