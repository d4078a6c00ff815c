//! Prints the `yawguard --set` flags that give the driver's target yaw rate and the baseline
//! ESC the reference vehicle's nominal data (the Vehicle7 mapping of the reference
//! parameters, `reference::model::nominal_vehicle7`, and its linear handling), so a closed
//! loop built for plant7 runs against the reference plant with matching geometry:
//!
//! `cargo run -q --release -p dynamics --example nominal_handling -- driver|baseline`

use dynamics::params::index_of;
use dynamics::reference::model::nominal_vehicle7;
use dynamics::reference::RefParams;

fn main() {
    let which = std::env::args().nth(1).unwrap_or_default();
    let set = nominal_vehicle7(&RefParams::escort());
    let p = set.params();
    let v = |name: &str| p.v[index_of(name).expect("a Vehicle7 parameter")];
    let l = dynamics::linear_handling(p);
    let flags: Vec<(String, f64)> = match which.as_str() {
        "driver" => vec![
            ("driver.steering_ratio".into(), l.steering_ratio),
            ("driver.wheelbase".into(), l.wheelbase),
            ("driver.understeer_gradient".into(), l.understeer_gradient),
        ],
        "baseline" => [
            "yaw_inertia",
            "track_front",
            "track_rear",
            "wheel_radius",
            "brake_gain_front",
            "brake_gain_rear",
        ]
        .iter()
        .map(|n| (format!("baseline.{n}"), v(n)))
        .collect(),
        _ => {
            eprintln!("usage: nominal_handling driver|baseline");
            std::process::exit(2);
        }
    };
    let out: Vec<String> = flags
        .iter()
        .map(|(k, x)| format!("--set {k}={x}"))
        .collect();
    println!("{}", out.join(" "));
}
