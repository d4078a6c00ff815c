//! Gives the driver's target yaw rate and the baseline ESC the reference vehicle's nominal
//! data (the Vehicle7 mapping of the reference parameters,
//! `reference::model::nominal_vehicle7`, and its linear handling), so a closed loop built for
//! plant7 runs against the reference plant with matching geometry. Prints `yawguard --set`
//! flags:
//!
//! `cargo run -q --release -p dynamics --example nominal_handling -- driver` (the target's
//! steering ratio, wheelbase and understeer gradient), or `-- baseline FILE` (writes the
//! nominal set as a parameter file, the format of `dynamics::param_file`, and prints the
//! flag that points the baseline's `vehicle_file` at it).

use dynamics::reference::model::nominal_vehicle7;
use dynamics::reference::RefParams;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let set = nominal_vehicle7(&RefParams::escort());
    let l = dynamics::linear_handling(set.params());
    let flags: Vec<(String, String)> = match args.iter().map(String::as_str).collect::<Vec<_>>()[..]
    {
        ["driver"] => vec![
            ("driver.steering_ratio".into(), l.steering_ratio.to_string()),
            ("driver.wheelbase".into(), l.wheelbase.to_string()),
            (
                "driver.understeer_gradient".into(),
                l.understeer_gradient.to_string(),
            ),
        ],
        ["baseline", file] => {
            if let Err(e) = set.save(file) {
                eprintln!("nominal_handling: {e}");
                std::process::exit(1);
            }
            let path = std::path::absolute(file).unwrap_or_else(|_| file.into());
            vec![("baseline.vehicle_file".into(), path.display().to_string())]
        }
        _ => {
            eprintln!("usage: nominal_handling driver | nominal_handling baseline FILE");
            std::process::exit(2);
        }
    };
    let out: Vec<String> = flags
        .iter()
        .map(|(k, x)| format!("--set {k}={x}"))
        .collect();
    println!("{}", out.join(" "));
}
