//! A randomised FMI call sequence on the export layer's C entry points (issue 18,
//! reliability): random call order, random value references (known and unknown), NaN and
//! huge values, NULL pointers with non-zero lengths, lengths from 0 to 8, random times and
//! step sizes, FMU states got, set, serialized and freed, instances freed and created
//! again. The test passes when the process survives every call, every return value is a
//! valid fmi2Status, and the layer refuses what it must. `YAWGUARD_FUZZ_CALLS` sets the
//! number of calls (default 20 000 here; scripts/reliability.sh runs 1 000 000).

mod common;

use common::{callbacks, quiet_logger, vr, Keeping};
use fmu_export::entry;
use fmu_export::ffi::*;
use rand::{RngExt, SeedableRng};
use std::ffi::{c_char, c_int, CString};

fn valid(s: Fmi2Status) -> bool {
    matches!(
        s,
        Fmi2Status::Ok
            | Fmi2Status::Warning
            | Fmi2Status::Discard
            | Fmi2Status::Error
            | Fmi2Status::Fatal
            | Fmi2Status::Pending
    )
}

#[test]
fn random_call_sequences_never_crash() {
    let calls: u64 = std::env::var("YAWGUARD_FUZZ_CALLS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(20_000);
    let seed: u64 = std::env::var("YAWGUARD_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(18);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let guid = CString::new(fmu_export::instance::describe::<Keeping>().unwrap().1.guid).unwrap();
    let bad_guid = CString::new("{not-the-guid}").unwrap();
    let name = CString::new("fuzz").unwrap();
    let res = CString::new("file:///tmp/fuzz%20dir/resources/").unwrap();
    let text = CString::new("some text").unwrap();
    // outlives every instance; dropped at the end (valgrind counts no leak of the test's own)
    let cb_box = Box::new(callbacks(quiet_logger));
    let cb: &Fmi2CallbackFunctions = &cb_box;
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        0.0,
        -0.0,
        1.0,
        -1.0,
        150.0,
        f64::MIN_POSITIVE,
    ];
    let mut comp: Fmi2Component = std::ptr::null_mut();
    let mut states: Vec<Fmi2FmuState> = Vec::new();
    let mut stats = [0u64; 6];
    let mut instantiated = 0u64;
    let mut t = 0.0f64;
    for _ in 0..calls {
        if comp.is_null() {
            let g = if rng.random_bool(0.05) {
                &bad_guid
            } else {
                &guid
            };
            let ty = if rng.random_bool(0.05) {
                0
            } else {
                FMI2_CO_SIMULATION
            };
            // SAFETY: valid strings and callbacks (the layer copies what it keeps).
            comp = unsafe {
                entry::instantiate::<Keeping>(
                    name.as_ptr(),
                    ty,
                    g.as_ptr(),
                    res.as_ptr(),
                    cb,
                    0,
                    rng.random_bool(0.5) as c_int,
                )
            };
            if !comp.is_null() {
                instantiated += 1;
                t = 0.0;
            }
            continue;
        }
        let n: usize = rng.random_range(0..=8);
        let mut vr = [0u32; 8];
        for v in vr.iter_mut() {
            *v = if rng.random_bool(0.9) {
                rng.random_range(1..=vr::SCALE_FILE)
            } else {
                rng.random_range(0..1000)
            };
        }
        let mut reals = [0.0f64; 8];
        for r in reals.iter_mut() {
            *r = if rng.random_bool(0.3) {
                specials[rng.random_range(0..specials.len())]
            } else {
                rng.random_range(-120.0..120.0)
            };
        }
        let mut ints = [0i32; 8];
        for i in ints.iter_mut() {
            *i = rng.random_range(-2..6);
        }
        let null_vr = rng.random_bool(0.05);
        let vrp = if null_vr {
            std::ptr::null()
        } else {
            vr.as_ptr()
        };
        let mut strings: [*const c_char; 8] = [text.as_ptr(); 8];
        if rng.random_bool(0.05) {
            strings[0] = std::ptr::null();
        }
        // SAFETY: every pointer is valid for n elements or NULL; the layer must refuse NULL.
        let status = unsafe {
            match rng.random_range(0..24) {
                0 => entry::setup_experiment::<Keeping>(
                    comp,
                    rng.random_bool(0.5) as c_int,
                    1e-6,
                    if rng.random_bool(0.9) { 0.0 } else { reals[0] },
                    rng.random_bool(0.5) as c_int,
                    10.0,
                ),
                1 => entry::enter_initialization_mode::<Keeping>(comp),
                2 => entry::exit_initialization_mode::<Keeping>(comp),
                3..=5 => {
                    let h = if rng.random_bool(0.9) { 0.01 } else { reals[1] };
                    let s = entry::do_step::<Keeping>(comp, t, h, 1);
                    if s == Fmi2Status::Ok && h.is_finite() {
                        t += h;
                    }
                    s
                }
                6 => entry::get_real::<Keeping>(
                    comp,
                    vrp,
                    n,
                    if rng.random_bool(0.05) {
                        std::ptr::null_mut()
                    } else {
                        reals.as_mut_ptr()
                    },
                ),
                7 | 8 => entry::set_real::<Keeping>(comp, vrp, n, reals.as_ptr()),
                9 => entry::get_integer::<Keeping>(comp, vrp, n, ints.as_mut_ptr()),
                10 => entry::set_integer::<Keeping>(comp, vrp, n, ints.as_ptr()),
                11 => entry::get_boolean::<Keeping>(comp, vrp, n, ints.as_mut_ptr()),
                12 => entry::set_boolean::<Keeping>(comp, vrp, n, ints.as_ptr()),
                13 => {
                    let mut out: [*const c_char; 8] = [std::ptr::null(); 8];
                    entry::get_string::<Keeping>(comp, vrp, n, out.as_mut_ptr())
                }
                14 => entry::set_string::<Keeping>(comp, vrp, n, strings.as_ptr()),
                15 => entry::terminate::<Keeping>(comp),
                16 => entry::reset::<Keeping>(comp),
                17 => {
                    let mut st: Fmi2FmuState = std::ptr::null_mut();
                    let s = entry::get_fmu_state::<Keeping>(comp, &mut st);
                    if !st.is_null() {
                        states.push(st);
                    }
                    s
                }
                18 => match states.last() {
                    Some(&st) => entry::set_fmu_state::<Keeping>(comp, st),
                    None => entry::set_fmu_state::<Keeping>(comp, std::ptr::null_mut()),
                },
                19 => match states.pop() {
                    Some(mut st) => entry::free_fmu_state::<Keeping>(comp, &mut st),
                    None => entry::free_fmu_state::<Keeping>(comp, std::ptr::null_mut()),
                },
                20 => match states.last() {
                    Some(&st) => {
                        let mut size = 0usize;
                        let s = entry::serialized_fmu_state_size::<Keeping>(comp, st, &mut size);
                        if s == Fmi2Status::Ok && size < 1 << 20 {
                            let mut buf = vec![0 as c_char; size];
                            // a wrong (short) length now and then
                            let len = if rng.random_bool(0.1) { size / 2 } else { size };
                            let s = entry::serialize_fmu_state::<Keeping>(
                                comp,
                                st,
                                buf.as_mut_ptr(),
                                len,
                            );
                            if s == Fmi2Status::Ok {
                                if rng.random_bool(0.2) && !buf.is_empty() {
                                    let k = rng.random_range(0..buf.len());
                                    buf[k] = buf[k].wrapping_add(1);
                                }
                                let mut back: Fmi2FmuState = std::ptr::null_mut();
                                let s = entry::deserialize_fmu_state::<Keeping>(
                                    comp,
                                    buf.as_ptr(),
                                    buf.len(),
                                    &mut back,
                                );
                                if !back.is_null() {
                                    states.push(back);
                                }
                                s
                            } else {
                                s
                            }
                        } else {
                            s
                        }
                    }
                    None => Fmi2Status::Ok,
                },
                21 => {
                    let mut v = 0.0;
                    entry::get_real_status::<Keeping>(comp, rng.random_range(0..5), &mut v)
                }
                22 => {
                    let mut v = 0;
                    entry::get_boolean_status::<Keeping>(comp, rng.random_range(0..5), &mut v)
                }
                _ => {
                    // free the instance (and its states) now and then
                    if rng.random_bool(0.2) {
                        for mut st in states.drain(..) {
                            entry::free_fmu_state::<Keeping>(comp, &mut st);
                        }
                        entry::free_instance::<Keeping>(comp);
                        comp = std::ptr::null_mut();
                    }
                    Fmi2Status::Ok
                }
            }
        };
        assert!(valid(status), "invalid status {status:?}");
        stats[status as usize] += 1;
    }
    if !comp.is_null() {
        // SAFETY: the live instance and its states, freed once.
        unsafe {
            for mut st in states.drain(..) {
                entry::free_fmu_state::<Keeping>(comp, &mut st);
            }
            entry::free_instance::<Keeping>(comp);
        }
    }
    drop(cb_box);
    eprintln!(
        "{calls} calls (seed {seed}), {instantiated} instances: ok {}, warning {}, discard {}, error {}, fatal {}",
        stats[0], stats[1], stats[2], stats[3], stats[4]
    );
    assert!(instantiated > 0);
    assert!(
        stats[0] > calls / 10,
        "most calls should be refused only sometimes"
    );
    assert!(stats[3] > 0, "bad calls must be refused");
}
