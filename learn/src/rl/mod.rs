//! Reinforcement learning of the brake policy: the paper's curriculum-trained MLP proposing
//! four wheel pressures, trained with PPO on our own fast models.
//!
//! - [`config`]: `train.toml` (environment, noise, reward weights, PPO, curriculum);
//! - [`env`]: the closed loop driver + plant (Vehicle7 with a parameter file, or the
//!   reference plant) + policy as an environment, and [`env::VecEnv`], N of them on all cores;
//! - [`reward`]: the reward, its final form in the module doc;
//! - [`ppo`]: PPO on candle;
//! - [`train`]: the curriculum, checkpoints, learning curves, export (`yawguard train`).
//!
//! # Choices
//!
//! **candle, not burn.** The networks are two MLPs of a few thousand weights; what matters
//! is a small, CPU-only dependency tree that builds in a minute and gives exact f64
//! gradients. candle-core (without default features: no CUDA, Metal, MKL) is one crate with
//! a CPU backend, reverse-mode autodiff on its tensors and safetensors support; burn needs a
//! backend crate plus its autodiff wrapper and a much larger tree (and the version of
//! candle-core after 0.9 pulls in a tokenizer library, so 0.9 is pinned). We use only its
//! tensors and autodiff; Adam (20 lines) is ours so that its moments go into checkpoints and a
//! resumed run continues bit for bit.
//!
//! **f64 throughout.** The roll-outs sample through `control::policy` (the code the FMU
//! runs), the update evaluates the same network in candle: in f64 both agree to rounding, so
//! the log-probabilities of the update are those of the actions taken, and an exported
//! policy gives the trained actions to 1e-12.
//!
//! **The policy acts every 10 ms** (`env.decision_steps = 10`; the plant steps at 1 ms).
//! The yaw dynamics at 80 km/h have time constants of 0.1-0.3 s and the reference plant's
//! brake hydraulics a 40 ms dead time, so 100 Hz gives several decisions per time constant;
//! with gamma = 0.99 (the paper's) the discount horizon is then about 1 s, the length of a
//! sine-with-dwell half-wave and its dwell, and a 9 s episode is 900 decisions. At 1 ms
//! the same gamma would look only 0.1 s ahead (too short to see a spin coming) and every
//! episode would cost ten times the samples. The safety filter runs at 200 Hz behind it.
//!
//! **Episodes.** Every iteration each of the N environments plays one whole 9 s episode
//! (a time limit, so the last step bootstraps with the value of the final state); fixed
//! lengths need no auto-reset bookkeeping inside a roll-out and make the batch shape fixed.

pub mod bench;
pub mod config;
pub mod env;
pub mod plot;
pub mod ppo;
pub mod reward;
pub mod train;

use control::policy::{Policy, ACTION, OBSERVATION, OBS_DIM};

/// The `yawguard run --set` flags that give a system the vehicle `v`: every Vehicle7
/// parameter on the plant7 instance `plant`, the linear handling (`control::target`) on the
/// driver instance `driver`, and on the baseline instance `baseline` the parameter file
/// `vehicle_file` (which the caller writes with the set); an empty name leaves that
/// instance out.
pub fn flags(
    v: &env::Vehicle,
    plant: &str,
    driver: &str,
    baseline: &str,
    vehicle_file: &std::path::Path,
) -> Vec<String> {
    let p = v.set.params();
    let mut out = Vec::new();
    if !plant.is_empty() {
        for (i, info) in dynamics::PARAM_INFO.iter().enumerate() {
            out.push(format!("--set {plant}.{}={}", info.name, p.v[i]));
        }
    }
    if !driver.is_empty() {
        let t = control::target::TargetParams::for_vehicle(p);
        out.push(format!(
            "--set {driver}.steering_ratio={}",
            t.steering_ratio
        ));
        out.push(format!("--set {driver}.wheelbase={}", t.wheelbase));
        out.push(format!(
            "--set {driver}.understeer_gradient={}",
            t.understeer_gradient
        ));
    }
    if !baseline.is_empty() {
        out.push(format!(
            "--set {baseline}.vehicle_file={}",
            vehicle_file.display()
        ));
    }
    out
}

/// The policy's pressures for each row of a CSV of observations (a header with every
/// observation name, any order, other columns ignored); CSV with the action names.
pub fn act_csv(policy: &Policy, text: &str) -> Result<String, String> {
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty file")?
        .split(',')
        .map(str::trim)
        .collect();
    let cols: Vec<usize> = OBSERVATION
        .iter()
        .map(|o| {
            header
                .iter()
                .position(|h| *h == o.name)
                .ok_or_else(|| format!("no column '{}'", o.name))
        })
        .collect::<Result<_, _>>()?;
    let mut out = ACTION.iter().map(|a| a.name).collect::<Vec<_>>().join(",") + "\n";
    let mut s = policy.scratch();
    for (n, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let mut o = [0.0; OBS_DIM];
        for (j, &c) in cols.iter().enumerate() {
            o[j] = cells
                .get(c)
                .and_then(|x| x.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "line {}: column '{}' is not a finite number",
                        n + 2,
                        OBSERVATION[j].name
                    )
                })?;
        }
        let p = policy.act_with(&o, &mut s);
        out += &p.map(|x| format!("{x:?}")).join(",");
        out.push('\n');
    }
    Ok(out)
}
