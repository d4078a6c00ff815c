//! The committed default configuration and the built-in defaults agree; bad files are
//! refused with the key named.

use learn::rl::config::TrainConfig;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

#[test]
fn scenarios_train_toml_is_the_default() {
    let cfg = TrainConfig::load(&root().join("scenarios/train.toml")).unwrap();
    assert_eq!(cfg, TrainConfig::default());
}

#[test]
fn bad_configurations_are_refused_with_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.toml");
    let check = |text: &str, want: &str| {
        std::fs::write(&p, text).unwrap();
        let e = format!("{:#}", TrainConfig::load(&p).unwrap_err());
        assert!(e.contains(want), "{text}: {e}");
        assert!(e.contains("t.toml"), "{e}");
    };
    check("[ppo]\nnum_env = 3\n", "num_env");
    check("[env]\ndecision_steps = 0\n", "decision_steps");
    check("[env]\np_max = -1.0\n", "p_max");
    check(
        "[[stages]]\nname = \"x\"\nmin_iterations = 1\nmax_iterations = 3\npromote_rmse_deg_s = 1.0\nscenarios = [{ kind = \"sine_with_dwell\", amplitude_deg = [100.0, 50.0], speed_kmh = [80.0, 80.0], mu = [1.0, 1.0] }]\n",
        "amplitude_deg",
    );
    check(
        "[[stages]]\nname = \"x\"\nmin_iterations = 1\nmax_iterations = 3\npromote_rmse_deg_s = 1.0\nscenarios = [{ kind = \"drifting\" }]\n",
        "drifting",
    );
    check("[env.randomize]\nyaw_inertia = [1.2, 0.8]\n", "yaw_inertia");
    check("[env.randomize]\nyaw_inertai = [0.9, 1.1]\n", "yaw_inertai");
    check(
        "[env]\nplant = \"reference\"\n[env.randomize]\nbrake_gain = [0.9, 1.1]\n",
        "brake_gain",
    );
    // the brake line is the parameter set's: the old keys say where it goes now
    for key in ["brake_lag", "brake_dead_time"] {
        let text = format!("[env]\n{key} = 0.04\n");
        check(&text, &format!("env.{key} = 0.04"));
        check(
            &text,
            "[wheel_brake] table of the parameter file env.params",
        );
        check(&text, "brake_lag = 0.03 s, brake_dead_time = 0.04 s");
    }
    let missing = dir.path().join("none.toml");
    let e = format!("{:#}", TrainConfig::load(&missing).unwrap_err());
    assert!(e.contains("none.toml"), "{e}");
}
