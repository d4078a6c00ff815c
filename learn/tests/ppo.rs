//! PPO learns, exports what it learned, and resumes exactly.

use control::policy::{Policy, ACT_DIM, OBS_DIM};
use learn::rl::config::{EnvConfig, PpoConfig, ScenarioSpec, StageConfig, TrainConfig};
use learn::rl::ppo::{Episodic, Learner, PpoSettings};
use rand::{RngExt, SeedableRng};

/// A contextual task: the first four observations are targets c_i in [0, 1], the reward is
/// -sum (p_i / p_max - c_i)^2; a random (or untrained) policy scores about -1.3 per step,
/// the optimum 0.
struct Toy {
    rng: rand_chacha::ChaCha8Rng,
    c: [f64; 4],
    t: usize,
}

impl Toy {
    fn obs(&mut self) -> [f64; OBS_DIM] {
        for c in &mut self.c {
            *c = self.rng.random::<f64>();
        }
        let mut o = [0.0; OBS_DIM];
        o[..4].copy_from_slice(&self.c);
        o[4] = self.rng.random::<f64>(); // a distractor
        o
    }
}

impl Episodic for Toy {
    fn reset(&mut self, seed: u64) -> [f64; OBS_DIM] {
        self.rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        self.t = 0;
        self.obs()
    }
    fn step(&mut self, p: &[f64; ACT_DIM]) -> ([f64; OBS_DIM], f64, bool) {
        let r = -(0..4)
            .map(|i| (p[i] / 100.0 - self.c[i]).powi(2))
            .sum::<f64>();
        self.t += 1;
        (self.obs(), r, self.t >= 16)
    }
    fn horizon(&self) -> usize {
        16
    }
}

fn toys(n: usize) -> Vec<Toy> {
    (0..n)
        .map(|_| Toy {
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(0),
            c: [0.0; 4],
            t: 0,
        })
        .collect()
}

fn settings() -> PpoSettings {
    let c = PpoConfig {
        hidden: vec![32, 32],
        minibatch: 256,
        epochs: 5,
        ..PpoConfig::default()
    };
    PpoSettings::from_config(&c, 100.0)
}

fn mean_reward(l: &Learner, seed: u64) -> f64 {
    let b = l.rollout(&mut toys(64), seed, true).unwrap();
    b.rew.iter().sum::<f64>() / b.rew.len() as f64
}

#[test]
fn ppo_learns_the_toy_task() {
    let mut l = Learner::new(settings(), 1e-3, 7).unwrap();
    let mut envs = toys(64);
    let first = l.rollout(&mut envs, 0, false).unwrap();
    l.update_stats(&first);
    let before = mean_reward(&l, 999);
    for it in 0..60 {
        let b = l.rollout(&mut envs, it + 1, false).unwrap();
        l.update(&b, it).unwrap();
        l.update_stats(&b);
    }
    let after = mean_reward(&l, 999);
    // untrained: about -1.3 per step (zero pressure against targets in [0, 1]); the optimum
    // is 0; learning must remove at least 95 % of the error
    assert!(before < -0.8, "before {before}");
    assert!(after > 0.05 * before, "before {before}, after {after}");
}

#[test]
fn exported_policy_gives_the_learners_actions() {
    let mut l = Learner::new(settings(), 1e-3, 3).unwrap();
    let mut envs = toys(16);
    for it in 0..3 {
        let b = l.rollout(&mut envs, it, false).unwrap();
        l.update(&b, it).unwrap();
        l.update_stats(&b);
    }
    let dir = tempfile::tempdir().unwrap();
    let p = l.policy("toy", 0.01).unwrap();
    let json = p.save(dir.path(), "policy").unwrap();
    let q = Policy::load(&json).unwrap();
    let b = l.rollout(&mut envs, 77, true).unwrap();
    let means = l.candle_means(&b.obs).unwrap();
    let mut worst = 0.0f64;
    for (k, raw) in b.raw_obs.iter().enumerate() {
        let a: [f64; ACT_DIM] = std::array::from_fn(|j| means[k * ACT_DIM + j]);
        let from_candle = q.scale(&a);
        let from_file = q.act(raw);
        for j in 0..ACT_DIM {
            worst = worst.max((from_candle[j] - from_file[j]).abs());
        }
    }
    assert!(worst <= 1e-6, "largest difference {worst} bar");
}

fn tiny_config() -> TrainConfig {
    let sc = ScenarioSpec::SineWithDwell {
        weight: 1.0,
        amplitude_deg: [60.0, 200.0],
        speed_kmh: [70.0, 85.0],
        mu: [0.8, 1.0],
        start_time: [0.1, 0.3],
    };
    TrainConfig {
        seed: 11,
        threads: 2,
        env: EnvConfig {
            episode_time: 0.6,
            ..EnvConfig::default()
        },
        ppo: PpoConfig {
            num_envs: 4,
            hidden: vec![8],
            minibatch: 64,
            epochs: 2,
            eval_episodes: 2,
            eval_every: 2,
            checkpoint_every: 2,
            ..PpoConfig::default()
        },
        stages: vec![
            StageConfig {
                name: "a".into(),
                scenarios: vec![sc.clone()],
                min_iterations: 3,
                max_iterations: 3,
                promote_rmse_deg_s: 0.0,
            },
            StageConfig {
                name: "b".into(),
                scenarios: vec![sc],
                min_iterations: 1,
                max_iterations: 2,
                promote_rmse_deg_s: 0.0,
            },
        ],
        ..TrainConfig::default()
    }
}

#[test]
fn a_resumed_run_equals_an_uninterrupted_one() {
    use learn::rl::train::{train, TrainOptions};
    let cfg = tiny_config();
    let full = tempfile::tempdir().unwrap();
    let s = train(&cfg, full.path(), &TrainOptions::default()).unwrap();
    assert!(s.finished);
    assert_eq!(s.iterations, 5);
    let part = tempfile::tempdir().unwrap();
    let stop = TrainOptions {
        max_iterations: Some(4),
        ..TrainOptions::default()
    };
    let s1 = train(&cfg, part.path(), &stop).unwrap();
    assert!(!s1.finished);
    let resume = TrainOptions {
        resume: true,
        ..TrainOptions::default()
    };
    let s2 = train(&cfg, part.path(), &resume).unwrap();
    assert!(s2.finished);
    // The tensors and the metadata, not the file's bytes: safetensors writes its metadata
    // map in hash order, which differs between two writes of the same policy.
    let read = |d: &std::path::Path| {
        let bytes = std::fs::read(d.join("policy.safetensors")).unwrap();
        let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
        let meta: std::collections::BTreeMap<String, String> = header
            .metadata()
            .clone()
            .unwrap_or_default()
            .into_iter()
            .collect();
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let mut tensors: Vec<(String, Vec<u8>)> = st
            .tensors()
            .into_iter()
            .map(|(n, v)| (n, v.data().to_vec()))
            .collect();
        tensors.sort();
        (meta, tensors)
    };
    let (full_meta, full_tensors) = read(full.path());
    assert!(!full_tensors.is_empty());
    assert_eq!(
        (full_meta, full_tensors),
        read(part.path()),
        "same weights bit for bit"
    );
    for f in [
        "curves/a.csv",
        "curves/b.csv",
        "stages/a/policy.json",
        "stages/b/policy.json",
    ] {
        assert!(part.path().join(f).exists(), "{f}");
    }
    let csv = std::fs::read_to_string(part.path().join("curves/a.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}"); // header + 3 iterations
                                                 // resuming a finished run trains nothing more; a missing checkpoint is an error
    let s3 = train(&cfg, part.path(), &resume).unwrap();
    assert_eq!(s3.iterations, 5);
    let none = tempfile::tempdir().unwrap();
    let e = train(&cfg, none.path(), &resume).unwrap_err().to_string();
    assert!(e.contains("no checkpoint"), "{e}");
}
