//! A serialised FMU state is read only by a binary whose state type has the same layout:
//! two builds of one model with the same variable table (so the same GUID) whose state
//! structs differ only in the order of two fields, the change postcard cannot see. The
//! newer build refuses the older build's bytes with fmi2Error and a message through the FMI
//! logger, instead of restoring them with the two values exchanged.

mod common;

use common::{callbacks, logged, recording_logger};
use fmu_export::entry;
use fmu_export::ffi::*;
use fmu_export::instance::{describe, Instance, Snapshot, STATE_HEADER_LEN};
use fmu_export::{Context, FmuModel, Log, ModelInfo, StepOutcome, Variable};
use serde::{Deserialize, Serialize};
use std::ffi::{c_char, CString};

/// One build of the model `layout`: x' = u, y = k x, with the state fields in the order
/// given. Every build has the same info and variables, so the same GUID.
macro_rules! build {
    ($name:ident { $($field:ident),* }) => {
        #[derive(Clone, Debug, Serialize, Deserialize)]
        struct $name {
            $($field: f64),*
        }

        impl FmuModel for $name {
            fn info() -> ModelInfo {
                ModelInfo {
                    model_name: "layout",
                    model_identifier: "layout",
                    description: "one model, two builds with their state fields reordered",
                    version: "0.0.1",
                    default_experiment: None,
                    type_definitions: vec![],
                }
            }

            fn variables() -> Vec<Variable<Self>> {
                vec![
                    Variable::real("u", 1, |m: &Self| m.u)
                        .set_real(|m, v| m.u = v)
                        .input(1.0.into())
                        .unit("1"),
                    Variable::real("k", 2, |m: &Self| m.k)
                        .set_real(|m, v| m.k = v)
                        .parameter(3.0.into())
                        .unit("1"),
                    Variable::real("y", 3, |m: &Self| m.y).output().unit("1"),
                ]
            }

            fn instantiate(_ctx: &Context) -> Result<Self, String> {
                Ok($name {
                    $($field: 0.0),*
                })
            }

            fn initialize(&mut self, _log: &Log, _t: f64) -> Result<(), String> {
                self.x = 0.0;
                self.y = 0.0;
                Ok(())
            }

            fn do_step(&mut self, _log: &Log, _t: f64, h: f64) -> Result<StepOutcome, String> {
                self.x += self.u * h;
                self.y = self.k * self.x;
                Ok(StepOutcome::Done)
            }
        }
    };
}

build!(Older { u, x, k, y });
build!(Newer { u, k, x, y });

fn new_inst<M: FmuModel>() -> Instance<M> {
    let guid = describe::<M>().unwrap().1.guid;
    let ctx = Context {
        instance_name: "layout".into(),
        resources: None,
    };
    Instance::new(&guid, ctx, Log::silent()).unwrap()
}

/// The serialised state of `M` after 0.5 s with u = 1, k = 3: x = 0.5, y = 1.5.
fn saved<M: FmuModel>() -> Vec<u8> {
    let mut i = new_inst::<M>();
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    for n in 0..5 {
        i.do_step(n as f64 * 0.1, 0.1).unwrap();
    }
    i.serialize(&i.snapshot().unwrap()).unwrap()
}

#[test]
fn a_state_of_another_layout_is_refused_though_postcard_would_read_it() {
    assert_eq!(
        describe::<Older>().unwrap().1.guid,
        describe::<Newer>().unwrap().1.guid,
        "the two builds must share the GUID, or the GUID check alone would refuse"
    );
    let old = saved::<Older>();

    // What the header guards against: postcard reads the older bytes as the newer state
    // without an error, with x and k exchanged.
    let misread: Snapshot<Newer> = postcard::from_bytes(&old[STATE_HEADER_LEN..]).unwrap();
    let mut wrong = new_inst::<Newer>();
    wrong.restore(&misread).unwrap();
    assert_eq!((wrong.model().k, wrong.model().x), (0.5, 3.0));

    // The newer build refuses them, naming the model and both layout tags.
    let newer = new_inst::<Newer>();
    let e = newer.deserialize(&old).unwrap_err();
    assert_eq!(e.status, Fmi2Status::Error);
    assert!(
        e.message.contains("saved-state layout differs")
            && e.message.contains("'layout'")
            && e.message.contains("layout tag"),
        "{}",
        e.message
    );
    // and reads its own, and the older build its own
    let own = newer.deserialize(&saved::<Newer>()).unwrap();
    let mut i = new_inst::<Newer>();
    i.restore(&own).unwrap();
    assert_eq!((i.model().k, i.model().x), (3.0, 0.5));
    new_inst::<Older>().deserialize(&old).unwrap();
    // the older build refuses the newer bytes too
    assert!(new_inst::<Older>()
        .deserialize(&saved::<Newer>())
        .unwrap_err()
        .message
        .contains("saved-state layout differs"));
}

#[test]
fn through_the_c_api_the_refusal_is_fmi2error_and_logged() {
    let old = saved::<Older>();
    let name = CString::new("newer-build").unwrap();
    let guid = CString::new(describe::<Newer>().unwrap().1.guid).unwrap();
    let cb = Box::leak(Box::new(callbacks(recording_logger)));
    // SAFETY: valid strings and callbacks; the buffer is valid for its length; the state
    // pointer is a valid out-pointer.
    unsafe {
        let c = entry::instantiate::<Newer>(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            guid.as_ptr(),
            std::ptr::null(),
            cb,
            0,
            0,
        );
        assert!(!c.is_null());
        let before = logged("saved-state layout differs").len();
        let mut st: Fmi2FmuState = std::ptr::null_mut();
        let status = entry::deserialize_fmu_state::<Newer>(
            c,
            old.as_ptr() as *const c_char,
            old.len(),
            &mut st,
        );
        assert_eq!(status, Fmi2Status::Error);
        assert!(st.is_null(), "no state is handed out");
        let msgs = logged("saved-state layout differs");
        assert_eq!(msgs.len(), before + 1, "logged once, with logging off");
        let (status, category, message) = msgs.last().unwrap();
        assert_eq!(*status, Fmi2Status::Error as i32);
        assert_eq!(category, "logStatusError");
        assert!(
            message.starts_with("fmi2DeSerializeFMUstate: "),
            "{message}"
        );
        // the instance goes on: its own state reads back
        let mut own: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(entry::get_fmu_state::<Newer>(c, &mut own), Fmi2Status::Ok);
        let mut size = 0usize;
        assert_eq!(
            entry::serialized_fmu_state_size::<Newer>(c, own, &mut size),
            Fmi2Status::Ok
        );
        let mut buf = vec![0 as c_char; size];
        assert_eq!(
            entry::serialize_fmu_state::<Newer>(c, own, buf.as_mut_ptr(), size),
            Fmi2Status::Ok
        );
        assert_eq!(
            entry::deserialize_fmu_state::<Newer>(c, buf.as_ptr(), size, &mut st),
            Fmi2Status::Ok
        );
        assert_eq!(entry::set_fmu_state::<Newer>(c, st), Fmi2Status::Ok);
        entry::free_fmu_state::<Newer>(c, &mut st);
        entry::free_fmu_state::<Newer>(c, &mut own);
        entry::free_instance::<Newer>(c);
    }
}

#[test]
fn older_header_versions_and_states_of_other_models_are_named_as_such() {
    let old = saved::<Older>();
    let newer = new_inst::<Newer>();
    // a version-1 header (no layout tag): refused by its version
    let mut v1 = old[..8].to_vec();
    v1.extend_from_slice(&1u16.to_le_bytes());
    v1.extend_from_slice(&old[STATE_HEADER_LEN..]);
    let e = newer.deserialize(&v1).unwrap_err();
    assert!(e.message.contains("format version 1"), "{}", e.message);
    // a state of another model (other GUID) is refused by its GUID, whatever its layout
    let mut other = old.clone();
    let at = STATE_HEADER_LEN + 2; // past the GUID string's length byte and its '{'
    other[at] = if other[at] == b'0' { b'1' } else { b'0' };
    let e = newer.deserialize(&other).unwrap_err();
    assert!(e.message.contains("belongs to GUID"), "{}", e.message);
    // a header cut short
    let e = newer.deserialize(&old[..STATE_HEADER_LEN - 4]).unwrap_err();
    assert!(e.message.contains("cut short"), "{}", e.message);
}
