//! `EnvCore`: N environments of `learn::rl::env` (one closed loop driver + plant each, the
//! same code and the same config file as `yawguard train`) stepped in parallel on rayon's
//! pool with the GIL released, exchanging flat numpy arrays (no Python object per
//! environment). The Python classes `yawguard.YawEnv` and `yawguard.YawVectorEnv` wrap it.
//!
//! Seeding is the trainer's: environment i's episode e is drawn with
//! `mix_seed(base_i, i, e)`, where `reset(seeds)` sets every `base_i` (one seed for all, or one
//! per environment) and the episode counters to 0; so N environments reset with seed s play
//! exactly the episodes `VecEnv::new(setup, N, s)` plays.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, PoisonError};

use control::policy::{ACTION, ACT_DIM, OBSERVATION, OBS_DIM};
use learn::rl::config::{NoiseConfig, ScenarioSpec, StageConfig, TrainConfig};
use learn::rl::env::{mix_seed, Env, EnvSetup, Vehicle};
use numpy::prelude::*;
use numpy::{PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

/// Bounds of the observation space, [`OBSERVATION`] order, in the signal's unit. Wide
/// enough that no maneuver of the configs reaches them (250 km/h is 231 rad/s of wheel spin
/// at 0.3 m; 400 bar is the largest `p_max`; 720 deg the largest steering amplitude, 12.6
/// rad); observations are clipped to them so that they always lie in the space.
pub const OBS_LOW: [f64; OBS_DIM] = [
    -50.0, -50.0, -50.0, -50.0, // wheel speeds [rad/s]
    -20.0, -20.0, -20.0, -20.0, // pressures at the wheels [bar]
    -80.0, -100.0, -80.0, -100.0, // vy [m/s], ay [m/s2], vx [m/s], ax [m/s2]
    -15.0, -20.0, -20.0, // steering-wheel angle [rad], yaw rate, target [rad/s]
];
/// Upper bounds of the observation space (see [`OBS_LOW`]).
pub const OBS_HIGH: [f64; OBS_DIM] = [
    400.0, 400.0, 400.0, 400.0, 420.0, 420.0, 420.0, 420.0, 80.0, 100.0, 80.0, 100.0, 15.0, 20.0,
    20.0,
];

/// One stage of the env: its setup and its promotion rule (curriculum only).
struct Stage {
    name: String,
    setup: Arc<EnvSetup>,
    min_episodes: usize,
    max_episodes: usize,
    promote_rmse_deg_s: f64,
}

/// What one environment's step produced besides its observations (which the workers write
/// into the returned arrays directly).
#[derive(Default, Clone, Copy)]
struct Out {
    reward: f64,
    terms: [f64; 4],
    done: bool,
    time: f64,
    ret: f64,
    rmse: f64,
    max_beta: f64,
    scenario: i64,
    length: i64,
}

/// The Rust side of `YawEnv`/`YawVectorEnv`: N environments, their seeds and (for the
/// curriculum) the stage they are in.
#[pyclass(module = "yawguard._yawguard")]
pub struct EnvCore {
    stages: Vec<Stage>,
    stage: usize,
    curriculum: bool,
    noise: bool,
    autoreset: bool,
    /// The environments (behind a mutex only to make the class `Sync`; `&mut self` methods
    /// reach them without locking).
    envs: Mutex<Vec<Env>>,
    env_stage: Vec<usize>,
    base: Vec<u64>,
    episodes: Vec<u64>,
    needs_reset: Vec<bool>,
    lengths: Vec<i64>,
    recent: VecDeque<f64>,
    window: usize,
    stage_episodes: usize,
    p_max: f64,
    decision_steps: usize,
    step: f64,
    episode_time: f64,
    decisions: usize,
    vehicle: String,
    config: TrainConfig,
}

fn err(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// The scenario kinds a fixed-scenario environment can pick out of the config.
fn kind_of(s: &ScenarioSpec) -> &'static str {
    s.name()
}

/// The stages an environment of `scenario` plays: the whole curriculum, one stage by name,
/// or one maneuver kind (its specs, with their weights, from the first stage that has it).
fn select(cfg: &TrainConfig, scenario: &str) -> Result<(Vec<StageConfig>, bool), String> {
    let kinds = ["fmvss126", "jturn", "dlc", "free"];
    if scenario == "curriculum" {
        return Ok((cfg.stages.clone(), true));
    }
    if let Some(s) = cfg.stages.iter().find(|s| s.name == scenario) {
        return Ok((vec![s.clone()], false));
    }
    if kinds.contains(&scenario) {
        for s in &cfg.stages {
            let specs: Vec<ScenarioSpec> = s
                .scenarios
                .iter()
                .filter(|x| kind_of(x) == scenario)
                .cloned()
                .collect();
            if !specs.is_empty() {
                return Ok((
                    vec![StageConfig {
                        name: scenario.to_string(),
                        scenarios: specs,
                        ..s.clone()
                    }],
                    false,
                ));
            }
        }
        return Err(format!(
            "scenario '{scenario}': no stage of the config has a {scenario} episode"
        ));
    }
    let names: Vec<&str> = cfg.stages.iter().map(|s| s.name.as_str()).collect();
    Err(format!(
        "scenario '{scenario}': expected 'curriculum', one of {kinds:?} or a stage name of the config {names:?}"
    ))
}

impl EnvCore {
    fn n(&self) -> usize {
        self.env_stage.len()
    }

    fn fresh_env(&self, stage: usize) -> Env {
        make_env(&self.stages[stage].setup, self.noise)
    }

    /// Counts a finished episode for the curriculum; promotes when the stage's rule says so.
    fn finished(&mut self, rmse: f64) {
        if !self.curriculum {
            return;
        }
        self.stage_episodes += 1;
        self.recent.push_back(rmse);
        while self.recent.len() > self.window {
            self.recent.pop_front();
        }
        let st = &self.stages[self.stage];
        let mean = self.recent.iter().sum::<f64>() / self.recent.len().max(1) as f64;
        let promote = (self.stage_episodes >= st.min_episodes
            && self.recent.len() >= self.window
            && mean <= st.promote_rmse_deg_s)
            || self.stage_episodes >= st.max_episodes;
        if promote && self.stage + 1 < self.stages.len() {
            self.stage += 1;
            self.stage_episodes = 0;
            self.recent.clear();
        }
    }
}

/// An environment of `setup`, without noise unless `noise`.
fn make_env(setup: &Arc<EnvSetup>, noise: bool) -> Env {
    let mut e = Env::new(setup.clone());
    if !noise {
        e.set_noise(NoiseConfig::none());
    }
    e
}

/// Resets an environment into its next episode, first replacing it by one of the current
/// stage (`stage`, `setup`) if it belongs to another.
fn reset_one(
    env: &mut Env,
    env_stage: &mut usize,
    stage: usize,
    setup: &Arc<EnvSetup>,
    noise: bool,
    seed: u64,
) -> [f64; OBS_DIM] {
    if *env_stage != stage {
        *env = make_env(setup, noise);
        *env_stage = stage;
    }
    clip(env.reset(seed))
}

fn clip(mut o: [f64; OBS_DIM]) -> [f64; OBS_DIM] {
    for (i, v) in o.iter_mut().enumerate() {
        *v = if v.is_nan() {
            0.0
        } else {
            v.clamp(OBS_LOW[i], OBS_HIGH[i])
        };
    }
    o
}

#[pymethods]
impl EnvCore {
    /// `num_envs` environments of `scenario` ("curriculum", "fmvss126", "jturn", "dlc",
    /// "free" or a stage name) of the training config at `config` (None: the default
    /// config, i.e. scenarios/train.toml); `decision_steps` overrides the config's action
    /// period (plant steps per env step); `noise=False` turns the sensor and actuator noise
    /// off; with `autoreset` an environment whose episode ended starts the next one in the
    /// same step.
    #[new]
    #[pyo3(signature = (num_envs, config=None, scenario="curriculum", decision_steps=None, noise=true, autoreset=true))]
    fn new(
        num_envs: usize,
        config: Option<PathBuf>,
        scenario: &str,
        decision_steps: Option<usize>,
        noise: bool,
        autoreset: bool,
    ) -> PyResult<EnvCore> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1"));
        }
        let mut cfg = match &config {
            Some(p) => TrainConfig::load(p).map_err(err)?,
            None => TrainConfig::default(),
        };
        if let Some(k) = decision_steps {
            if k == 0 {
                return Err(PyValueError::new_err("decision_steps must be at least 1"));
            }
            cfg.env.decision_steps = k;
        }
        let (stage_cfgs, curriculum) = select(&cfg, scenario).map_err(err)?;
        let vehicle = Vehicle::load(cfg.env.params.as_deref()).map_err(err)?;
        let vname = vehicle.name(cfg.env.plant);
        let per_iteration = cfg.ppo.num_envs;
        let stages: Vec<Stage> = stage_cfgs
            .into_iter()
            .map(|s| Stage {
                setup: Arc::new(EnvSetup::new(
                    cfg.env.clone(),
                    cfg.reward.clone(),
                    vehicle.clone(),
                    s.scenarios.clone(),
                )),
                name: s.name,
                min_episodes: s.min_iterations * per_iteration,
                max_episodes: s.max_iterations * per_iteration,
                promote_rmse_deg_s: s.promote_rmse_deg_s,
            })
            .collect();
        let setup = stages[0].setup.clone();
        let mut core = EnvCore {
            p_max: cfg.env.p_max,
            decision_steps: cfg.env.decision_steps,
            step: cfg.env.step,
            episode_time: cfg.env.episode_time,
            decisions: setup.decisions(),
            window: cfg.ppo.eval_episodes,
            stages,
            stage: 0,
            curriculum,
            noise,
            autoreset,
            envs: Mutex::new(Vec::new()),
            env_stage: vec![0; num_envs],
            base: vec![cfg.seed; num_envs],
            episodes: vec![0; num_envs],
            needs_reset: vec![true; num_envs],
            lengths: vec![0; num_envs],
            recent: VecDeque::new(),
            stage_episodes: 0,
            vehicle: vname,
            config: cfg,
        };
        core.envs = Mutex::new((0..num_envs).map(|_| core.fresh_env(0)).collect());
        Ok(core)
    }

    /// Number of environments.
    #[getter]
    fn num_envs(&self) -> usize {
        self.n()
    }

    /// Plant steps per env step (the action period k).
    #[getter]
    fn decision_steps(&self) -> usize {
        self.decision_steps
    }

    /// Plant step [s].
    #[getter]
    fn plant_step(&self) -> f64 {
        self.step
    }

    /// Episode length [s].
    #[getter]
    fn episode_time(&self) -> f64 {
        self.episode_time
    }

    /// Env steps per episode (the last one may be shorter than k plant steps).
    #[getter]
    fn episode_steps(&self) -> usize {
        self.decisions
    }

    /// Largest pressure an action may command [bar].
    #[getter]
    fn p_max(&self) -> f64 {
        self.p_max
    }

    /// The vehicle (and plant) the environments simulate.
    #[getter]
    fn vehicle(&self) -> String {
        self.vehicle.clone()
    }

    /// Index of the current stage (always 0 but for the curriculum).
    #[getter]
    fn stage(&self) -> usize {
        self.stage
    }

    /// Names of the stages.
    #[getter]
    fn stage_names(&self) -> Vec<String> {
        self.stages.iter().map(|s| s.name.clone()).collect()
    }

    /// Names of the scenarios of each stage (an episode's `scenario` index is into its
    /// stage's list).
    #[getter]
    fn scenario_names(&self) -> Vec<Vec<String>> {
        self.stages
            .iter()
            .map(|s| {
                s.setup
                    .scenarios
                    .iter()
                    .map(|x| x.name().to_string())
                    .collect()
            })
            .collect()
    }

    /// Moves the curriculum to stage `i` (environments change at their next reset).
    fn set_stage(&mut self, i: usize) -> PyResult<()> {
        if i >= self.stages.len() {
            return Err(PyIndexError::new_err(format!(
                "stage {i}: there are {} stages",
                self.stages.len()
            )));
        }
        self.stage = i;
        self.stage_episodes = 0;
        self.recent.clear();
        Ok(())
    }

    /// The config in force, as JSON (for metadata and reproducibility).
    fn config_json(&self) -> PyResult<String> {
        serde_json::to_string(&self.config).map_err(err)
    }

    /// Observation and action signals: lists of (name, unit, description), and the bounds.
    fn spaces<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let sig = |s: &[control::policy::SignalInfo]| -> Vec<(String, String, String)> {
            s.iter()
                .map(|x| (x.name.into(), x.unit.into(), x.description.into()))
                .collect()
        };
        d.set_item("observation", sig(&OBSERVATION))?;
        d.set_item("action", sig(&ACTION))?;
        d.set_item("obs_low", PyArray1::from_slice(py, &OBS_LOW))?;
        d.set_item("obs_high", PyArray1::from_slice(py, &OBS_HIGH))?;
        d.set_item("act_low", PyArray1::from_slice(py, &[0.0; ACT_DIM]))?;
        d.set_item("act_high", PyArray1::from_slice(py, &[self.p_max; ACT_DIM]))?;
        Ok(d)
    }

    /// Starts the next episode of every environment; `seeds`: None (go on with each
    /// environment's stream), one seed for all, or one per environment (episode counters
    /// restart at 0). Returns the observations, shape (N, 15).
    #[pyo3(signature = (seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let n = self.n();
        if let Some(s) = seeds {
            match s.len() {
                1 => self.base = vec![s[0]; n],
                m if m == n => self.base = s,
                m => {
                    return Err(PyValueError::new_err(format!(
                        "{m} seeds for {n} environments: give one seed or one per environment"
                    )))
                }
            }
            self.episodes = vec![0; n];
        }
        let stage = self.stage;
        let (setup, noise) = (self.stages[stage].setup.clone(), self.noise);
        let (envs, env_stage, base, episodes) = (
            self.envs.get_mut().unwrap_or_else(PoisonError::into_inner),
            &mut self.env_stage,
            &self.base,
            &mut self.episodes,
        );
        let obs: Vec<[f64; OBS_DIM]> = py.detach(|| {
            envs.par_iter_mut()
                .zip(env_stage.par_iter_mut())
                .zip(episodes.par_iter_mut())
                .enumerate()
                .map(|(i, ((env, es), ep))| {
                    let seed = mix_seed(base[i], i as u64, *ep);
                    *ep += 1;
                    reset_one(env, es, stage, &setup, noise, seed)
                })
                .collect()
        });
        self.needs_reset = vec![false; n];
        self.lengths = vec![0; n];
        let flat: Vec<f64> = obs.into_iter().flatten().collect();
        PyArray1::from_vec(py, flat).reshape([n, OBS_DIM])
    }

    /// Steps every environment with its pressures (shape (N, 4), bar; clipped to
    /// [0, p_max], NaN as 0), k plant steps each, in parallel. Returns a dict of arrays:
    /// obs (N, 15), reward, terminated, truncated, time (s, at the end of the step),
    /// final_obs (N, 15) and done mask (the observation that ended an episode, when
    /// autoreset replaced `obs` by the next episode's first), reward terms, and for the
    /// episodes that ended their return, length, yaw-rate RMSE [deg/s], largest side slip
    /// [deg] and scenario index.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.n();
        let shape = actions.shape();
        if shape != [n, ACT_DIM] {
            return Err(PyValueError::new_err(format!(
                "actions of shape {shape:?}; expected ({n}, {ACT_DIM})"
            )));
        }
        if !self.autoreset {
            if let Some(i) = self.needs_reset.iter().position(|&b| b) {
                return Err(PyRuntimeError::new_err(format!(
                    "environment {i}: its episode has ended (or never started); call reset() first"
                )));
            }
        }
        let acts: Vec<f64> = match actions.as_slice() {
            Ok(s) => s.to_vec(),
            Err(_) => actions.as_array().iter().copied().collect(),
        };
        let stage = self.stage;
        let (setup, noise) = (self.stages[stage].setup.clone(), self.noise);
        let autoreset = self.autoreset;
        let (envs, env_stage, base, episodes, lengths) = (
            self.envs.get_mut().unwrap_or_else(PoisonError::into_inner),
            &mut self.env_stage,
            &self.base,
            &mut self.episodes,
            &mut self.lengths,
        );
        // The two (N, 15) arrays are written by the workers in place; the per-environment
        // scalars come back in `outs` (a tenth of the bytes) and are scattered below.
        let obs_arr = PyArray2::<f64>::zeros(py, [n, OBS_DIM], false);
        let fin_arr = PyArray2::<f64>::zeros(py, [n, OBS_DIM], false);
        let mut obs_rw = obs_arr.readwrite();
        let mut fin_rw = fin_arr.readwrite();
        let (obs_s, fin_s) = (obs_rw.as_slice_mut()?, fin_rw.as_slice_mut()?);
        let outs: Vec<Out> = py.detach(|| {
            envs.par_iter_mut()
                .zip(env_stage.par_iter_mut())
                .zip(episodes.par_iter_mut())
                .zip(lengths.par_iter_mut())
                .zip(acts.par_chunks(ACT_DIM))
                .zip(obs_s.par_chunks_mut(OBS_DIM))
                .zip(fin_s.par_chunks_mut(OBS_DIM))
                .with_min_len(16)
                .enumerate()
                .map(|(i, ((((((env, es), ep), len), a), obs), fin))| {
                    let a: [f64; ACT_DIM] = [a[0], a[1], a[2], a[3]];
                    let r = env.step(&a);
                    *len += 1;
                    let o = clip(r.obs);
                    obs.copy_from_slice(&o);
                    let mut out = Out {
                        reward: r.reward,
                        terms: [
                            r.terms.tracking,
                            r.terms.direction,
                            r.terms.slip,
                            r.terms.effort,
                        ],
                        done: r.done,
                        time: env.time(),
                        ..Out::default()
                    };
                    if r.done {
                        let s = env.stats();
                        fin.copy_from_slice(&o);
                        out.ret = s.ret;
                        out.rmse = s.rmse_deg_s;
                        out.max_beta = s.max_beta_deg;
                        out.scenario = s.scenario as i64;
                        out.length = *len;
                        if autoreset {
                            let seed = mix_seed(base[i], i as u64, *ep);
                            *ep += 1;
                            *len = 0;
                            obs.copy_from_slice(&reset_one(env, es, stage, &setup, noise, seed));
                        }
                    }
                    out
                })
                .collect()
        });
        drop((obs_rw, fin_rw));
        for (i, o) in outs.iter().enumerate() {
            if o.done {
                self.needs_reset[i] = !self.autoreset;
                self.finished(o.rmse);
            }
        }
        let col = |f: &dyn Fn(&Out) -> f64| -> Vec<f64> { outs.iter().map(f).collect() };
        let d = PyDict::new(py);
        let done: Vec<bool> = outs.iter().map(|o| o.done).collect();
        d.set_item("obs", obs_arr)?;
        d.set_item("reward", PyArray1::from_vec(py, col(&|o| o.reward)))?;
        // Episodes end only by their time limit: truncated, never terminated.
        d.set_item("terminated", PyArray1::from_vec(py, vec![false; n]))?;
        d.set_item("truncated", PyArray1::from_vec(py, done.clone()))?;
        d.set_item("done", PyArray1::from_vec(py, done))?;
        d.set_item("time", PyArray1::from_vec(py, col(&|o| o.time)))?;
        d.set_item("final_obs", fin_arr)?;
        for (k, name) in ["tracking", "direction", "slip", "effort"]
            .iter()
            .enumerate()
        {
            d.set_item(
                format!("reward_{name}"),
                PyArray1::from_vec(py, col(&|o| o.terms[k])),
            )?;
        }
        d.set_item("episode_return", PyArray1::from_vec(py, col(&|o| o.ret)))?;
        d.set_item(
            "episode_length",
            PyArray1::from_vec(py, outs.iter().map(|o| o.length).collect::<Vec<_>>()),
        )?;
        d.set_item(
            "episode_rmse_deg_s",
            PyArray1::from_vec(py, col(&|o| o.rmse)),
        )?;
        d.set_item(
            "episode_max_beta_deg",
            PyArray1::from_vec(py, col(&|o| o.max_beta)),
        )?;
        d.set_item(
            "episode_scenario",
            PyArray1::from_vec(py, outs.iter().map(|o| o.scenario).collect::<Vec<_>>()),
        )?;
        Ok(d)
    }

    /// Steps every environment `steps` times with fixed pressures (shape (N, 4)) without
    /// returning the intermediate results (autoreset as in `step`): the environment's own
    /// throughput, without the per-step crossing into Python. Returns the plant steps taken.
    fn run_fixed(
        &mut self,
        py: Python<'_>,
        actions: PyReadonlyArray2<'_, f64>,
        steps: usize,
    ) -> PyResult<u64> {
        let n = self.n();
        if actions.shape() != [n, ACT_DIM] {
            return Err(PyValueError::new_err(format!(
                "actions of shape {:?}; expected ({n}, {ACT_DIM})",
                actions.shape()
            )));
        }
        let acts: Vec<f64> = actions.as_array().iter().copied().collect();
        let k = self.decision_steps as u64;
        let (envs, base, episodes) = (
            self.envs.get_mut().unwrap_or_else(PoisonError::into_inner),
            &self.base,
            &mut self.episodes,
        );
        py.detach(|| {
            envs.par_iter_mut()
                .zip(episodes.par_iter_mut())
                .zip(acts.par_chunks(ACT_DIM))
                .enumerate()
                .for_each(|(i, ((env, ep), a))| {
                    let a = [a[0], a[1], a[2], a[3]];
                    for _ in 0..steps {
                        if env.step(&a).done {
                            env.reset(mix_seed(base[i], i as u64, *ep));
                            *ep += 1;
                        }
                    }
                })
        });
        Ok(n as u64 * steps as u64 * k)
    }
}
