//! The steering trace shipped in resources/ (the default `replay_file`): it parses, and it is
//! what the human-like generator makes for its seed (regenerate with
//! `cargo test -p fmu-driver --test sample -- --ignored`).

use maneuver::free::{HumanParams, HumanSteering, SteeringTable};

const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/resources/sample_steering.csv");

fn generate() -> String {
    let g = HumanSteering::new(HumanParams {
        seed: 7,
        start_time: 0.5,
        duration: 9.0,
        ..HumanParams::default()
    });
    let mut s = String::from("time,steering_wheel_angle\n");
    for i in 0..=1000 {
        let t = i as f64 * 0.01;
        s.push_str(&format!("{t:.2},{:.6}\n", g.angle(t)));
    }
    s
}

#[test]
#[ignore]
fn regenerate_sample() {
    std::fs::write(FILE, generate()).unwrap();
}

#[test]
fn sample_parses_and_matches_the_generator() {
    let text = std::fs::read_to_string(FILE).unwrap();
    assert_eq!(text, generate());
    let t = SteeringTable::from_csv(&text).unwrap();
    assert_eq!(t.time.len(), 1001);
    assert_eq!(t.time[1000], 10.0);
}
