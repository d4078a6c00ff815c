//! The steering trace shipped in resources/ (the default `replay_file`): it parses, and it is
//! what the human-like generator makes for its seed (`driver::sample_steering_csv`; write it
//! anew with `cargo run -p fmu-driver --example write_sample_steering`).

use maneuver::free::SteeringTable;

const FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/resources/sample_steering.csv");

#[test]
fn sample_parses_and_matches_the_generator() {
    let text = std::fs::read_to_string(FILE).unwrap();
    assert_eq!(text, driver::sample_steering_csv());
    let t = SteeringTable::from_csv(&text).unwrap();
    assert_eq!(t.time.len(), 1001);
    assert_eq!(t.time[1000], 10.0);
    assert!(t.angle.iter().any(|a| a.abs() > 0.05), "the trace steers");
}
