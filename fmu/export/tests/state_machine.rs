//! The FMI 2.0 Co-Simulation state machine of the export layer, call by call and state by
//! state, on the test model of `common` (the one without a reinstantiate hook of its own);
//! and the C entry points' handling of panics, NULL pointers, wrong GUIDs and FMU states.

mod common;

use common::{callbacks, count_logged, recording_logger, Integrator};
use fmu_export::entry;
use fmu_export::ffi::*;
use fmu_export::instance::{describe, shared_table, Instance, State};
use fmu_export::{Context, Log};
use std::ffi::{c_char, c_int, CString};

fn guid() -> String {
    describe::<Integrator>().unwrap().1.guid
}

fn new_inst() -> Instance<Integrator> {
    common::new_inst()
}

/// An instance driven into `s`.
fn in_state(s: State) -> Instance<Integrator> {
    let mut i = new_inst();
    if s == State::Instantiated {
        return i;
    }
    i.setup_experiment(0.0, Some(10.0)).unwrap();
    if matches!(s, State::StepFailed | State::Error) {
        i.set_integer(&[5], &[if s == State::Error { 1 } else { 2 }])
            .unwrap();
    }
    i.enter_initialization_mode().unwrap();
    if s == State::InitializationMode {
        return i;
    }
    i.exit_initialization_mode().unwrap();
    match s {
        State::StepComplete => {}
        State::StepFailed | State::Error => {
            let mut n = 0;
            while i.do_step(n as f64 * 0.1, 0.1) == Ok(Fmi2Status::Ok) {
                n += 1;
            }
        }
        State::Terminated => {
            i.terminate().unwrap();
        }
        _ => unreachable!(),
    }
    assert_eq!(i.state(), s);
    i
}

const STATES: [State; 6] = [
    State::Instantiated,
    State::InitializationMode,
    State::StepComplete,
    State::StepFailed,
    State::Terminated,
    State::Error,
];

/// (call name, the states FMI 2.0 allows it in, the call)
type Call = (
    &'static str,
    Vec<State>,
    fn(&mut Instance<Integrator>) -> bool,
);

fn calls() -> Vec<Call> {
    use State::*;
    vec![
        ("fmi2SetupExperiment", vec![Instantiated], |i| {
            i.setup_experiment(0.0, None).is_ok()
        }),
        ("fmi2EnterInitializationMode", vec![Instantiated], |i| {
            i.enter_initialization_mode().is_ok()
        }),
        (
            "fmi2ExitInitializationMode",
            vec![InitializationMode],
            |i| i.exit_initialization_mode().is_ok(),
        ),
        ("fmi2DoStep", vec![StepComplete], |i| {
            let t = i.time();
            i.do_step(t, 0.001).is_ok()
        }),
        (
            "fmi2Terminate",
            vec![StepComplete, StepFailed, Error],
            |i| i.terminate().is_ok(),
        ),
        (
            "fmi2Reset",
            vec![
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
            |i| i.reset().is_ok(),
        ),
        (
            "fmi2GetReal",
            vec![
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
            |i| {
                let mut v = [0.0];
                i.get_real(&[4], &mut v).is_ok()
            },
        ),
        (
            "fmi2SetReal(input)",
            vec![Instantiated, InitializationMode, StepComplete],
            |i| i.set_real(&[1], &[1.0]).is_ok(),
        ),
        (
            "fmi2SetReal(fixed parameter)",
            vec![Instantiated, InitializationMode],
            |i| i.set_real(&[2], &[2.0]).is_ok(),
        ),
        (
            "fmi2SetReal(tunable parameter)",
            vec![Instantiated, InitializationMode, StepComplete],
            |i| i.set_real(&[3], &[2.0]).is_ok(),
        ),
        (
            "fmi2GetFMUstate",
            vec![
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
            |i| i.snapshot().is_ok(),
        ),
        (
            "fmi2SetDebugLogging",
            vec![
                Instantiated,
                InitializationMode,
                StepComplete,
                StepFailed,
                Terminated,
                Error,
            ],
            |i| i.set_debug_logging(true, &[]).is_ok(),
        ),
        (
            "fmi2GetRealStatus",
            vec![StepComplete, StepFailed, Terminated],
            |i| i.require_status("fmi2GetRealStatus").is_ok(),
        ),
    ]
}

#[test]
fn every_call_in_every_state() {
    for (name, allowed, call) in calls() {
        for s in STATES {
            let mut i = in_state(s);
            let ok = call(&mut i);
            assert_eq!(
                ok,
                allowed.contains(&s),
                "{name} in state {s:?}: accepted = {ok}, allowed = {}",
                allowed.contains(&s)
            );
            if !ok {
                // A call refused for the state changes nothing.
                assert_eq!(
                    i.state(),
                    s,
                    "{name} refused in {s:?} must not change state"
                );
            }
        }
    }
}

#[test]
fn outputs_cannot_be_set_and_unknown_references_are_refused() {
    let mut i = in_state(State::StepComplete);
    let e = i.set_real(&[4], &[1.0]).unwrap_err();
    assert!(e.message.contains("'y'"), "{}", e.message);
    let e = i.set_real(&[99], &[1.0]).unwrap_err();
    assert!(e.message.contains("unknown Real value reference 99"));
    let mut v = [0.0];
    assert!(i.get_real(&[99], &mut v).is_err());
    // A Real value reference is not an Integer one.
    let mut n = [0];
    assert!(i.get_integer(&[1], &mut n).is_err());
    assert_eq!(i.state(), State::StepComplete);
}

#[test]
fn nan_and_out_of_range_refused_and_nothing_applied() {
    let mut i = in_state(State::StepComplete);
    i.set_real(&[1], &[2.0]).unwrap();
    let e = i.set_real(&[1], &[f64::NAN]).unwrap_err();
    assert!(e.message.contains("'u'") && e.message.contains("not finite"));
    let e = i.set_real(&[1], &[1e3]).unwrap_err();
    assert!(e.message.contains("outside [-100, 100]"), "{}", e.message);
    // A batch with one bad value applies none of them.
    let e = i.set_real(&[3, 1], &[5.0, f64::INFINITY]);
    assert!(e.is_err());
    let mut v = [0.0; 2];
    i.get_real(&[1, 3], &mut v).unwrap();
    assert_eq!(v, [2.0, 1.0]);
    let e = i.set_integer(&[5], &[9]);
    assert!(e.is_err());
    assert_eq!(i.state(), State::StepComplete);
}

#[test]
fn start_values_come_from_the_table() {
    let mut i = in_state(State::InitializationMode);
    let mut v = [0.0; 3];
    i.get_real(&[1, 2, 3], &mut v).unwrap();
    assert_eq!(v, [0.0, 1.0, 1.0]);
    assert_eq!(i.get_string(&[6]).unwrap(), vec!["hello".to_string()]);
    let mut b = [true];
    i.get_boolean(&[7], &mut b).unwrap();
    assert!(!b[0]);
}

/// Without a `reinstantiate` of its own a model is instantiated again at fmi2Reset: every
/// value is the start value again, and the layer's time and state are a fresh instance's.
#[test]
fn reset_without_the_hook_is_a_fresh_instance() {
    let mut i = in_state(State::StepComplete);
    i.set_real(&[1, 3], &[2.0, 4.0]).unwrap();
    for n in 0..10 {
        i.do_step(n as f64 * 0.1, 0.1).unwrap();
    }
    i.reset().unwrap();
    let fresh = new_inst();
    assert_eq!(format!("{:?}", i.model()), format!("{:?}", fresh.model()));
    assert_eq!((i.state(), i.time()), (State::Instantiated, 0.0));
    assert_eq!(
        i.serialize(&i.snapshot().unwrap()).unwrap(),
        fresh.serialize(&fresh.snapshot().unwrap()).unwrap()
    );
}

#[test]
fn stepping_integrates_and_checks_time() {
    let mut i = in_state(State::StepComplete);
    i.set_real(&[1], &[2.0]).unwrap();
    for n in 0..100 {
        i.do_step(n as f64 * 0.001, 0.001).unwrap();
    }
    let mut y = [0.0];
    i.get_real(&[4], &mut y).unwrap();
    assert!((y[0] - 0.2).abs() < 1e-12);
    // Wrong communication point, zero and NaN step sizes, and past stopTime are refused.
    assert!(i.do_step(0.5, 0.001).is_err());
    assert!(i.do_step(0.1, 0.0).is_err());
    assert!(i.do_step(0.1, f64::NAN).is_err());
    assert!(i.do_step(0.1, 100.0).is_err());
    assert_eq!(i.state(), State::StepComplete);
}

#[test]
fn non_finite_output_is_refused_when_read() {
    let mut i = new_inst();
    i.set_integer(&[5], &[4]).unwrap();
    i.setup_experiment(0.0, None).unwrap();
    i.enter_initialization_mode().unwrap();
    i.exit_initialization_mode().unwrap();
    i.set_real(&[1], &[1.0]).unwrap();
    let mut y = [0.0];
    for n in 0..5 {
        i.do_step(n as f64 * 0.1, 0.1).unwrap();
        i.get_real(&[4], &mut y).unwrap();
    }
    assert!((y[0] - 0.5).abs() < 1e-12);
    // the step from 0.5 makes y NaN: the step itself succeeds, reading y is an error that
    // names it, and the instance is in the error state
    assert_eq!(i.do_step(0.5, 0.1).unwrap(), Fmi2Status::Ok);
    let e = i.get_real(&[1, 4], &mut [0.0, 0.0]).unwrap_err();
    assert_eq!(e.status, Fmi2Status::Error);
    assert!(e.message.contains("output 'y' is NaN"), "{}", e.message);
    assert_eq!(i.state(), State::Error);
    assert!(i.do_step(0.6, 0.1).is_err());
}

#[test]
fn discard_sets_terminated_and_last_successful_time() {
    let mut i = in_state(State::StepComplete);
    i.set_real(&[1], &[1.0]).unwrap();
    // mode can only be set before initialisation; start again with mode 2.
    let mut i2 = new_inst();
    i2.set_integer(&[5], &[2]).unwrap();
    i2.setup_experiment(0.0, None).unwrap();
    i2.enter_initialization_mode().unwrap();
    i2.exit_initialization_mode().unwrap();
    let mut n = 0;
    let status = loop {
        let s = i2.do_step(n as f64 * 0.1, 0.1).unwrap();
        if s != Fmi2Status::Ok {
            break s;
        }
        n += 1;
    };
    assert_eq!(status, Fmi2Status::Discard);
    assert_eq!(i2.state(), State::StepFailed);
    assert!(i2.terminated());
    assert!((i2.last_successful_time() - 0.5).abs() < 1e-12);
    assert!(i.do_step(0.0, 0.1).is_ok());
}

#[test]
fn snapshot_restore_and_serialize_continue_identically() {
    let mut a = in_state(State::StepComplete);
    a.set_real(&[1], &[3.0]).unwrap();
    for n in 0..10 {
        a.do_step(n as f64 * 0.01, 0.01).unwrap();
    }
    let snap = a.snapshot().unwrap();
    let bytes = a.serialize(&snap).unwrap();
    for n in 10..20 {
        a.do_step(n as f64 * 0.01, 0.01).unwrap();
    }
    let mut ya = [0.0];
    a.get_real(&[4], &mut ya).unwrap();

    // Restore in the same instance.
    a.restore(&snap).unwrap();
    for n in 10..20 {
        a.do_step(n as f64 * 0.01, 0.01).unwrap();
    }
    let mut yb = [0.0];
    a.get_real(&[4], &mut yb).unwrap();
    assert_eq!(ya[0].to_bits(), yb[0].to_bits());

    // Deserialize into a fresh instance.
    let mut c = new_inst();
    let s2 = c.deserialize(&bytes).unwrap();
    c.restore(&s2).unwrap();
    assert_eq!(c.state(), State::StepComplete);
    for n in 10..20 {
        c.do_step(n as f64 * 0.01, 0.01).unwrap();
    }
    let mut yc = [0.0];
    c.get_real(&[4], &mut yc).unwrap();
    assert_eq!(ya[0].to_bits(), yc[0].to_bits());

    // Damaged bytes, another format version and foreign bytes are refused.
    assert!(c.deserialize(&bytes[..bytes.len() - 3]).is_err());
    let mut v = bytes.clone();
    v[8] = 99;
    assert!(c
        .deserialize(&v)
        .unwrap_err()
        .message
        .contains("format version 99"));
    assert!(c.deserialize(b"not a state at all").is_err());
}

#[test]
fn wrong_guid_refused() {
    let r = Instance::<Integrator>::new(
        "{00000000-0000-0000-0000-000000000000}",
        Context {
            instance_name: "i".into(),
            resources: None,
        },
        Log::silent(),
    );
    assert!(r.err().unwrap().contains("does not match"));
}

/// The table and GUID an instantiation checks against are built once and shared: the same
/// GUID as the full description gives, the same table for every call.
#[test]
fn instances_share_one_table_and_guid() {
    let (a, ga) = shared_table::<Integrator>();
    let (b, gb) = shared_table::<Integrator>();
    assert!(std::sync::Arc::ptr_eq(&a, &b));
    assert_eq!(ga.unwrap(), guid());
    assert_eq!(gb.unwrap(), guid());
    // instances made after the first still check and run
    for _ in 0..3 {
        let i = in_state(State::StepComplete);
        assert_eq!(i.state(), State::StepComplete);
    }
}

// ---- the C entry points ----

fn c_instantiate(guid: &str, logging: bool) -> Fmi2Component {
    let name = CString::new("entry").unwrap();
    let g = CString::new(guid).unwrap();
    let res = CString::new("file:///tmp/some%20dir/resources").unwrap();
    let cb = Box::leak(Box::new(callbacks(recording_logger)));
    unsafe {
        entry::instantiate::<Integrator>(
            name.as_ptr(),
            FMI2_CO_SIMULATION,
            g.as_ptr(),
            res.as_ptr(),
            cb,
            0,
            logging as c_int,
        )
    }
}

fn logged_containing(text: &str) -> bool {
    count_logged(text) > 0
}

#[test]
fn entry_points_catch_panics_and_bad_pointers() {
    let c = c_instantiate(&guid(), false);
    assert!(!c.is_null());
    unsafe {
        let mode_vr = [5u32];
        assert_eq!(
            entry::set_integer::<Integrator>(c, mode_vr.as_ptr(), 1, [3].as_ptr()),
            Fmi2Status::Ok
        );
        assert_eq!(
            entry::setup_experiment::<Integrator>(c, 0, 0.0, 0.0, 0, 0.0),
            Fmi2Status::Ok
        );
        // doStep before initialisation: error, logged even with logging off.
        assert_eq!(
            entry::do_step::<Integrator>(c, 0.0, 0.1, 0),
            Fmi2Status::Error
        );
        assert!(logged_containing(
            "fmi2DoStep is not allowed in state Instantiated"
        ));
        assert_eq!(
            entry::enter_initialization_mode::<Integrator>(c),
            Fmi2Status::Ok
        );
        assert_eq!(
            entry::exit_initialization_mode::<Integrator>(c),
            Fmi2Status::Ok
        );
        // NULL array with a length.
        let mut out = [0.0];
        assert_eq!(
            entry::get_real::<Integrator>(c, std::ptr::null(), 1, out.as_mut_ptr()),
            Fmi2Status::Error
        );
        assert!(logged_containing("vr is NULL"));
        // A panic in the model becomes fmi2Error and the Error state.
        let mut t = 0.0;
        let status = loop {
            let s = entry::do_step::<Integrator>(c, t, 0.1, 0);
            if s != Fmi2Status::Ok {
                break s;
            }
            t += 0.1;
        };
        assert_eq!(status, Fmi2Status::Error);
        assert!(logged_containing("deliberate panic in do_step"));
        // Outputs can still be read for debugging, and the instance can be reset.
        let vr = [4u32];
        assert_eq!(
            entry::get_real::<Integrator>(c, vr.as_ptr(), 1, out.as_mut_ptr()),
            Fmi2Status::Ok
        );
        assert_eq!(entry::reset::<Integrator>(c), Fmi2Status::Ok);
        // FMU state through the C API.
        let mut st: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(
            entry::get_fmu_state::<Integrator>(c, &mut st),
            Fmi2Status::Ok
        );
        let mut size = 0usize;
        assert_eq!(
            entry::serialized_fmu_state_size::<Integrator>(c, st, &mut size),
            Fmi2Status::Ok
        );
        let mut buf = vec![0 as c_char; size];
        assert_eq!(
            entry::serialize_fmu_state::<Integrator>(c, st, buf.as_mut_ptr(), size - 1),
            Fmi2Status::Error
        );
        assert_eq!(
            entry::serialize_fmu_state::<Integrator>(c, st, buf.as_mut_ptr(), size),
            Fmi2Status::Ok
        );
        let mut st2: Fmi2FmuState = std::ptr::null_mut();
        assert_eq!(
            entry::deserialize_fmu_state::<Integrator>(c, buf.as_ptr(), size, &mut st2),
            Fmi2Status::Ok
        );
        assert_eq!(entry::set_fmu_state::<Integrator>(c, st2), Fmi2Status::Ok);
        // A pointer that is not an FMU state is refused.
        let mut fake = [0u64; 8];
        assert_eq!(
            entry::set_fmu_state::<Integrator>(c, fake.as_mut_ptr() as Fmi2FmuState),
            Fmi2Status::Error
        );
        assert_eq!(
            entry::free_fmu_state::<Integrator>(c, &mut st),
            Fmi2Status::Ok
        );
        assert!(st.is_null());
        assert_eq!(
            entry::free_fmu_state::<Integrator>(c, &mut st2),
            Fmi2Status::Ok
        );
        // Unknown log category.
        let cat = CString::new("logNothing").unwrap();
        let cats = [cat.as_ptr()];
        assert_eq!(
            entry::set_debug_logging::<Integrator>(c, 1, 1, cats.as_ptr()),
            Fmi2Status::Error
        );
        entry::free_instance::<Integrator>(c);
        // NULL component.
        assert_eq!(
            entry::do_step::<Integrator>(std::ptr::null_mut(), 0.0, 0.1, 0),
            Fmi2Status::Error
        );
    }
}

#[test]
fn instantiate_refuses_wrong_guid_and_model_exchange() {
    assert!(c_instantiate("{wrong}", false).is_null());
    assert!(logged_containing("GUID '{wrong}' does not match"));
    let name = CString::new("me").unwrap();
    let g = CString::new(guid()).unwrap();
    let cb = callbacks(recording_logger);
    let c = unsafe {
        entry::instantiate::<Integrator>(
            name.as_ptr(),
            FMI2_MODEL_EXCHANGE,
            g.as_ptr(),
            std::ptr::null(),
            &cb,
            0,
            0,
        )
    };
    assert!(c.is_null());
    assert!(logged_containing("supports only Co-Simulation"));
}

#[test]
fn instances_are_independent_across_threads() {
    let run = |u: f64| {
        let mut i = in_state(State::StepComplete);
        i.set_real(&[1], &[u]).unwrap();
        for n in 0..1000 {
            i.do_step(n as f64 * 0.001, 0.001).unwrap();
        }
        let mut y = [0.0];
        i.get_real(&[4], &mut y).unwrap();
        y[0]
    };
    let handles: Vec<_> = (1..=4)
        .map(|k| std::thread::spawn(move || run(k as f64)))
        .collect();
    for (k, h) in handles.into_iter().enumerate() {
        let y = h.join().unwrap();
        assert!((y - (k + 1) as f64).abs() < 1e-9, "thread {k}: {y}");
    }
}

#[test]
fn categories_follow_logging_on_and_set_debug_logging() {
    let name = CString::new("cats").unwrap();
    let g = CString::new(guid()).unwrap();
    let bad_uri = CString::new("http://example/res-cats").unwrap();
    let cb = Box::leak(Box::new(callbacks(recording_logger)));
    let count = count_logged;
    for logging_on in [0, 1] {
        let before = count("res-cats");
        let c = unsafe {
            entry::instantiate::<Integrator>(
                name.as_ptr(),
                FMI2_CO_SIMULATION,
                g.as_ptr(),
                bad_uri.as_ptr(),
                cb,
                0,
                logging_on,
            )
        };
        assert!(!c.is_null());
        // The warning about the resource URI is sent only with logging on.
        assert_eq!(count("res-cats") - before, logging_on as usize);
        unsafe {
            // Turn warnings on alone: a refused setupExperiment is an error (always sent),
            // and an unknown category is refused.
            let w = CString::new("logStatusWarning").unwrap();
            let cats = [w.as_ptr()];
            assert_eq!(
                entry::set_debug_logging::<Integrator>(c, 1, 1, cats.as_ptr()),
                Fmi2Status::Ok
            );
            let before = count("stopTime -1");
            assert_eq!(
                entry::setup_experiment::<Integrator>(c, 0, 0.0, 0.0, 1, -1.0),
                Fmi2Status::Error
            );
            assert_eq!(count("stopTime -1") - before, 1);
            entry::free_instance::<Integrator>(c);
        }
    }
}
