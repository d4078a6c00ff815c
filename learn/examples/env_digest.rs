//! A digest of the RL environment's episodes, to check that a change leaves them bit for bit
//! the same: for every stage of the default config (FMVSS 126, J-turn, DLC and free driving
//! episodes), on Vehicle7 without a brake line (the default set's set to 0) at k = 10 and
//! k = 1, Vehicle7 with the default set's (40 ms dead time, 30 ms lag) and the reference plant
//! at k = 10, each with the config's noise and without, 6
//! environments play 2 episodes each under pressures that vary per
//! environment and step; every bit of every observation, reward, reward term, `done` flag
//! and episode statistic is hashed (FNV-1a). Run before and after a change and compare:
//! `cargo run --release -p learn --example env_digest`.

use learn::rl::config::{NoiseConfig, PlantKind, TrainConfig};
use learn::rl::env::{EnvSetup, VecEnv, Vehicle};
use std::sync::Arc;

struct Fnv(u64);

impl Fnv {
    fn add(&mut self, x: f64) {
        for b in x.to_bits().to_le_bytes() {
            self.0 = (self.0 ^ b as u64).wrapping_mul(0x100_0000_01b3);
        }
    }
}

fn main() -> anyhow::Result<()> {
    let cfg = TrainConfig::default();
    let mut all = Fnv(0xcbf2_9ce4_8422_2325);
    for (plant, k, hydraulics, noise) in [
        (PlantKind::Vehicle7, 10, false, true),
        (PlantKind::Vehicle7, 1, false, true),
        (PlantKind::Vehicle7, 10, true, true),
        (PlantKind::Reference, 10, false, true),
        (PlantKind::Vehicle7, 10, false, false),
        (PlantKind::Vehicle7, 1, false, false),
        (PlantKind::Vehicle7, 10, true, false),
        (PlantKind::Reference, 10, false, false),
    ] {
        for stage in &cfg.stages {
            let mut env = cfg.env.clone();
            env.plant = plant;
            env.decision_steps = k;
            if !noise {
                env.noise = NoiseConfig::none();
            }
            let mut vehicle = Vehicle::load(env.params.as_deref())?;
            // the nominal set's brake line is the reference car's 40 ms and 30 ms; off: none
            if !hydraulics {
                for name in ["brake_lag", "brake_dead_time"] {
                    vehicle.set.set_by_name(name, 0.0)?;
                }
            }
            let setup = Arc::new(EnvSetup::new(
                env,
                cfg.reward.clone(),
                vehicle,
                stage.scenarios.clone(),
            ));
            let n = 6;
            let mut venv = VecEnv::new(setup.clone(), n, 7);
            let mut h = Fnv(0xcbf2_9ce4_8422_2325);
            for o in venv.reset() {
                o.iter().for_each(|&v| h.add(v));
            }
            for d in 0..2 * setup.decisions() {
                let actions: Vec<[f64; 4]> = (0..n)
                    .map(|i| {
                        let s = ((d * (i + 1)) % 97) as f64;
                        [
                            s,
                            0.5 * s,
                            2.0 * (i as f64),
                            if d % 3 == 0 { 250.0 } else { 0.0 },
                        ]
                    })
                    .collect();
                for (r, stats) in venv.step(&actions) {
                    r.obs.iter().for_each(|&v| h.add(v));
                    h.add(r.reward);
                    let t = r.terms;
                    [t.tracking, t.direction, t.slip, t.effort]
                        .iter()
                        .for_each(|&v| h.add(v));
                    h.add(r.done as u8 as f64);
                    if let Some(s) = stats {
                        let v = [
                            s.scenario as f64,
                            s.ret,
                            s.rmse_deg_s,
                            s.max_beta_deg,
                            s.vx0,
                            s.mu,
                            s.vx_end,
                        ];
                        v.iter().for_each(|&v| h.add(v));
                    }
                }
            }
            let hy = if hydraulics { " hydraulics" } else { "" };
            let no = if noise { "" } else { " no noise" };
            println!(
                "{plant:?}{hy}{no} k = {k:2} {:12}: {:016x}",
                stage.name, h.0
            );
            all.add(f64::from_bits(h.0));
        }
    }
    println!("all: {:016x}", all.0);
    Ok(())
}
