//! fmi2Reset through `FmuModel::reinstantiate`: a model that keeps a file cache across the
//! reset (`common`'s test model, y = k gain s x with the scale s read from `scale_file`) gets
//! every start value back and runs bit for bit as a fresh instance, including when
//! the file or a parameter changed before or after the reset; a failed reinstantiation
//! leaves the instance as it was.

mod common;

use common::{vr, Keeping};
use fmu_export::instance::{Instance, State};
use fmu_export::testing::ScratchDir;
use std::path::Path;

fn new_inst() -> Instance<Keeping> {
    common::new_inst()
}

/// The serialised FMU state: the layer's state and every variable and internal value (the
/// cache is not part of it).
fn state_bytes(i: &Instance<Keeping>) -> Vec<u8> {
    i.serialize(&i.snapshot().unwrap()).unwrap()
}

/// Sets the parameters, runs 0.5 s at 10 ms with u = 2 from 0.2 s on, terminates; returns
/// y at every communication point, as bits.
fn run(i: &mut Instance<Keeping>, k: Option<f64>, file: Option<&Path>) -> Vec<u64> {
    if let Some(k) = k {
        i.set_real(&[vr::K], &[k]).unwrap();
    }
    if let Some(f) = file {
        i.set_string(&[vr::SCALE_FILE], &[f.display().to_string()])
            .unwrap();
    }
    i.setup_experiment(0.0, Some(0.5)).unwrap();
    i.enter_initialization_mode().unwrap();
    let mut y = [0.0];
    i.get_real(&[vr::Y], &mut y).unwrap();
    i.exit_initialization_mode().unwrap();
    let mut out = vec![y[0].to_bits()];
    for n in 0..50 {
        if n == 20 {
            i.set_real(&[vr::U], &[2.0]).unwrap();
        }
        i.do_step(n as f64 * 0.01, 0.01).unwrap();
        i.get_real(&[vr::Y], &mut y).unwrap();
        out.push(y[0].to_bits());
    }
    i.terminate().unwrap();
    out
}

#[test]
fn reset_gives_a_fresh_instance_that_keeps_only_the_cache() {
    let d = ScratchDir::new("reset-fresh");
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
}

#[test]
fn a_file_or_parameter_changed_around_the_reset_is_honoured() {
    let d = ScratchDir::new("reset-changed");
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
    a.set_string(&[vr::SCALE_FILE], &[file.display().to_string()])
        .unwrap();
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
    a.set_string(&[vr::SCALE_FILE], &[other.display().to_string()])
        .unwrap();
    a.setup_experiment(0.0, None).unwrap();
    a.enter_initialization_mode().unwrap();
    let e = a.exit_initialization_mode().unwrap_err();
    assert!(e.message.contains("No such file"), "{}", e.message);
    // and the instance can be reset out of the error state
    a.reset().unwrap();
    assert_eq!(state_bytes(&a), state_bytes(&new_inst()));
}

#[test]
fn a_failed_reinstantiation_leaves_the_instance_as_it_was() {
    let mut a = new_inst();
    a.set_integer(&[vr::MODE], &[5]).unwrap();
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
