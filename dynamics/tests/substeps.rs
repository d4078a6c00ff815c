//! Sub-stepping of a long communication step (`step_substeps`, what the plant7 FMU does when
//! a master steps it coarser than 1 ms): the split, bit identity with the steps it stands
//! for, and that the split is what keeps a coarse step accurate.

use dynamics::{step, step_substeps, substeps, Input, Params, State, DEFAULT_STEP};

fn cornering() -> (Params<f64>, State<f64>, Input<f64>) {
    let p = Params::defaults();
    let x = State::straight(&p, 80.0 / 3.6);
    let u = Input {
        steering_wheel_angle: 1.2,
        brake_pressure: [0.0, 30.0, 0.0, 0.0],
        drive_torque: [0.0; 4],
    };
    (p, x, u)
}

#[test]
fn split_is_the_fewest_equal_steps_within_the_limit() {
    let m = DEFAULT_STEP;
    assert_eq!(substeps(1e-3, m), 1);
    assert_eq!(substeps(0.5e-3, m), 1);
    // rounding of a multiple does not add a step; anything beyond it does
    assert_eq!(substeps(3.0 * 1e-3 * (1.0 + 1e-12), m), 3);
    assert_eq!(substeps(0.1 + 0.2 - 0.3 + 3e-3, m), 3);
    assert_eq!(substeps(2.5e-3, m), 3);
    assert_eq!(substeps(3.01e-3, m), 4);
    assert_eq!(substeps(0.1, m), 100);
}

#[test]
fn one_step_at_the_limit_is_step_bit_for_bit() {
    let (p, x, u) = cornering();
    assert_eq!(
        step_substeps(&p, &x, &u, 1e-3, DEFAULT_STEP),
        step(&p, &x, &u, 1e-3)
    );
}

#[test]
fn a_long_step_is_its_equal_sub_steps_bit_for_bit() {
    let (p, x, u) = cornering();
    let h = 2.5e-3;
    let mut y = x;
    for _ in 0..3 {
        y = step(&p, &y, &u, h / 3.0);
    }
    assert_eq!(step_substeps(&p, &x, &u, h, DEFAULT_STEP), y);
}

#[test]
fn sub_steps_keep_a_coarse_step_on_the_fine_trajectory() {
    // 0.2 s of hard cornering with one-sided braking in 20 ms communication steps: with
    // 1 ms sub-steps it lands within 1e-4 (relative, yaw rate) of 0.1 ms steps; one Heun
    // step of 20 ms per communication step does not.
    let (p, x0, u) = cornering();
    let (mut fine, mut split, mut coarse) = (x0, x0, x0);
    for _ in 0..2000 {
        fine = step(&p, &fine, &u, 1e-4);
    }
    for _ in 0..10 {
        split = step_substeps(&p, &split, &u, 0.02, DEFAULT_STEP);
        coarse = step(&p, &coarse, &u, 0.02);
    }
    let err = |x: &State<f64>| (x.yaw_rate - fine.yaw_rate).abs() / fine.yaw_rate.abs();
    assert!(fine.yaw_rate > 0.1, "the car turns: {}", fine.yaw_rate);
    assert!(err(&split) < 1e-4, "sub-stepped: {}", err(&split));
    assert!(
        err(&coarse) > 10.0 * err(&split),
        "coarse {} split {}",
        err(&coarse),
        err(&split)
    );
}
