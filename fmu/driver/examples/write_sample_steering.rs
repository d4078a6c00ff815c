//! Writes the driver's default steering trace, `resources/sample_steering.csv`, from the
//! human-like generator (`driver::sample_steering_csv`):
//! `cargo run -p fmu-driver --example write_sample_steering`.

fn main() {
    let file = concat!(env!("CARGO_MANIFEST_DIR"), "/resources/sample_steering.csv");
    if let Err(e) = std::fs::write(file, driver::sample_steering_csv()) {
        eprintln!("write_sample_steering: {file}: {e}");
        std::process::exit(1);
    }
    println!("wrote {file}");
}
