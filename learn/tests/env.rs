//! The RL environment against known answers (the master's closed loops of RESULTS.md,
//! section 1) and its determinism.

use control::baseline::{Baseline, BaselineInput, BaselineParams, BrakeModel};
use learn::rl::config::{EnvConfig, NoiseConfig, RewardConfig, ScenarioSpec, TrainConfig};
use learn::rl::env::{Env, EnvSetup, VecEnv, Vehicle};
use std::sync::Arc;

/// FMVSS 126 sine with dwell 100 deg at 80 km/h starting at 1 s on the default (BMW 320i)
/// Vehicle7, mu 1, no noise: the system `scenarios/fmvss126_*.toml` in the environment.
fn swd_setup(decision_steps: usize) -> Arc<EnvSetup> {
    let env = EnvConfig {
        decision_steps,
        noise: NoiseConfig::none(),
        ..EnvConfig::default()
    };
    let vehicle = Vehicle {
        set: dynamics::ParameterSet::bmw_320i(),
        reference: dynamics::reference::RefParams::escort(),
    };
    let sc = ScenarioSpec::SineWithDwell {
        weight: 1.0,
        amplitude_deg: [100.0, 100.0],
        speed_kmh: [80.0, 80.0],
        mu: [1.0, 1.0],
        start_time: [1.0, 1.0],
    };
    Arc::new(EnvSetup::new(
        env,
        RewardConfig::default(),
        vehicle,
        vec![sc],
    ))
}

#[test]
fn open_loop_matches_the_masters_fmvss126_run() {
    // RESULTS.md section 1: open loop 22.87 deg/s, beta 23.7 deg, speed at the end 9.5 m/s
    let mut env = Env::new(swd_setup(10));
    env.reset(3);
    while !env.done() {
        env.step(&[0.0; 4]);
    }
    let s = env.stats();
    assert!((s.rmse_deg_s - 22.87).abs() < 0.01, "{s:?}");
    assert!((s.max_beta_deg - 23.7).abs() < 0.1, "{s:?}");
    assert!((s.vx_end - 9.5).abs() < 0.1, "{s:?}");
}

#[test]
fn baseline_through_the_environment_matches_the_masters_closed_loop() {
    // the baseline ESC acting every 1 ms on the environment's observations gives the
    // master's driver -> baseline -> plant result (RESULTS.md: 3.10 deg/s, speed 14.6 m/s)
    let mut env = Env::new(swd_setup(1));
    let mut o = env.reset(5);
    let mut b = Baseline::new(BaselineParams::default(), BrakeModel::default());
    while !env.done() {
        let inp = BaselineInput {
            yaw_rate: o[13],
            yaw_rate_target: o[14],
            vx: o[10],
            ay: o[9],
        };
        let p = b.step(&inp, 1e-3);
        o = env.step(&p).obs;
    }
    let s = env.stats();
    assert!((s.rmse_deg_s - 3.10).abs() < 0.01, "{s:?}");
    assert!((s.vx_end - 14.6).abs() < 0.1, "{s:?}");
}

fn run_vec(setup: &Arc<EnvSetup>, seed: u64, threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut v = VecEnv::new(setup.clone(), 6, seed);
        let mut bits = Vec::new();
        for o in v.reset() {
            bits.extend(o.map(f64::to_bits));
        }
        for k in 0..120 {
            let a: Vec<[f64; 4]> = (0..6)
                .map(|i| [((i + k) % 5) as f64 * 10.0, 0.0, 5.0, (k % 3) as f64])
                .collect();
            for (r, st) in v.step(&a) {
                bits.extend(r.obs.map(f64::to_bits));
                bits.push(r.reward.to_bits());
                if let Some(s) = st {
                    bits.push(s.rmse_deg_s.to_bits());
                }
            }
        }
        bits
    })
}

#[test]
fn vector_environment_is_reproducible_across_thread_counts() {
    // the default stage-3 mix (lane change, free driving, sine with dwell, J-turn), with
    // noise, 1.2 s episodes so that auto-reset happens inside the run
    let cfg = TrainConfig::default();
    let env = EnvConfig {
        episode_time: 1.2,
        ..cfg.env.clone()
    };
    let setup = Arc::new(EnvSetup::new(
        env,
        cfg.reward.clone(),
        Vehicle::load(None).unwrap(),
        cfg.stages[2].scenarios.clone(),
    ));
    let a = run_vec(&setup, 42, 1);
    let b = run_vec(&setup, 42, 2);
    let c = run_vec(&setup, 43, 2);
    assert_eq!(a, b, "same seed, other thread count: same bits");
    assert_ne!(a, c, "another seed gives other episodes");
}

#[test]
fn reference_plant_environment_runs_and_brakes_reduce_speed() {
    let cfg = TrainConfig::default();
    let env = EnvConfig {
        plant: learn::rl::config::PlantKind::Reference,
        episode_time: 2.0,
        noise: NoiseConfig::none(),
        ..cfg.env.clone()
    };
    let setup = Arc::new(EnvSetup::new(
        env,
        cfg.reward.clone(),
        Vehicle::load(None).unwrap(),
        cfg.stages[0].scenarios.clone(),
    ));
    let mut free = Env::new(setup.clone());
    let mut braked = Env::new(setup);
    free.reset(9);
    braked.reset(9);
    let mut last = None;
    while !free.done() {
        free.step(&[0.0; 4]);
        last = Some(braked.step(&[30.0; 4]));
    }
    let (f, b) = (free.stats(), braked.stats());
    assert!(b.vx_end < f.vx_end - 1.0, "{f:?} {b:?}");
    // the observed pressures at the wheels follow the command through the hydraulics
    let o = last.unwrap().obs;
    assert!(o[4..8].iter().all(|p| (p - 30.0).abs() < 1.0), "{o:?}");
}

/// The Vehicle7 plant brakes through the brake line of its parameter set, the one source of
/// it: with `scenarios/train_calibrated.toml` the pressures at the wheels (observations 4..8)
/// are the calibrated file's line (`dynamics::BrakeLine` of its `brake_lag` and
/// `brake_dead_time`, over 50 ms of dead time) run on the commands, at the end of each step;
/// with the default
/// BMW 320i set, which has none, they are the commands.
#[test]
fn the_plant_has_its_parameter_sets_brake_line() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap();
    let cfg = TrainConfig::load(&root.join("scenarios/train_calibrated.toml")).unwrap();
    let file = dynamics::ParameterSet::load(root.join("scenarios/calibrated/params.toml")).unwrap();
    let calibrated = Vehicle::load(cfg.env.params.as_deref()).unwrap();
    assert_eq!(calibrated.set.params(), file.params());
    assert!(file.params().brake_dead_time() > 0.05 && file.params().brake_lag() > 0.01);
    let bmw = Vehicle {
        set: dynamics::ParameterSet::bmw_320i(),
        reference: calibrated.reference,
    };
    for (vehicle, line_on) in [(calibrated, true), (bmw, false)] {
        let env = EnvConfig {
            decision_steps: 1,
            noise: NoiseConfig::none(),
            ..cfg.env.clone()
        };
        let mut line = dynamics::BrakeLine::from_params(vehicle.set.params(), env.step);
        assert_eq!(line.is_off(), !line_on);
        let setup = Arc::new(EnvSetup::new(
            env,
            cfg.reward.clone(),
            vehicle,
            cfg.stages[0].scenarios.clone(),
        ));
        let mut e = Env::new(setup);
        e.reset(4);
        let mut first_nonzero = None;
        for i in 0..150 {
            let cmd = if i < 100 {
                [50.0, 60.0, 20.0, 30.0]
            } else {
                [0.0; 4]
            };
            let o = e.step(&cmd).obs;
            line.step(cmd);
            assert_eq!(&o[4..8], &line.pressure()[..], "step {i}");
            if first_nonzero.is_none() && o[4] > 0.0 {
                first_nonzero = Some(i);
            }
        }
        let first = first_nonzero.unwrap();
        if line_on {
            assert!((50..=55).contains(&first), "{first}");
        } else {
            assert_eq!(first, 0);
        }
    }
}
