"""gymnasium environments over the Rust RL environment of `learn::rl` (the one `yawguard
train` trains on, configured by the same file, scenarios/train.toml).

One **env step** is one decision of the policy: the four wheel pressures [bar] are held for
k plant steps of 1 ms, k = the config's `env.decision_steps` (10 by default: the policy acts
at 100 Hz, as trained and as the policy FMU runs); `decision_steps=` overrides k. An episode
is the config's `episode_time` (9 s: 900 env steps at k = 10) and ends by its time limit
only, so it is always *truncated*, never *terminated*.

- :class:`YawEnv` is a ``gymnasium.Env`` of one environment;
- :class:`YawVectorEnv` is a ``gymnasium.vector.VectorEnv`` of N, all stepped in Rust in
  parallel (rayon, the GIL released), exchanging (N, ...) numpy arrays. Its autoreset mode is
  ``SAME_STEP``: an environment whose episode ended starts the next one within the same
  ``step``; the observation that ended it is ``infos["final_obs"][i]`` (where
  ``infos["_final_obs"][i]``), and ``infos["episode"]`` holds its return, length, yaw-rate
  RMSE [deg/s], largest side slip [deg] and scenario.

Observation: :data:`OBSERVATION` (15 signals, names and units of CONVENTIONS.md, with
sensor noise as configured); action: :data:`ACTION` (4 pressures in [0, p_max] bar).
Both spaces' ``metadata`` (the env's ``metadata["observation"]`` / ``["action"]``) list the
names, units and descriptions.

Seeding follows gymnasium: ``reset(seed=s)`` makes the next episodes a function of s alone;
for the vector env, environment i's episode e is drawn with the trainer's
``mix_seed(s, i, e)``, so N environments reset with seed s play exactly the episodes of the
Rust ``VecEnv::new(setup, N, s)``.
"""

from __future__ import annotations

import json
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _yawguard
from .render import plot_yaw_rate

#: Scenario names accepted by the environments (besides a stage name of the config).
SCENARIOS = ("curriculum", "fmvss126", "jturn", "dlc", "free")


def _spaces(core) -> tuple[spaces.Box, spaces.Box, dict]:
    s = core.spaces()
    obs = spaces.Box(low=s["obs_low"], high=s["obs_high"], dtype=np.float64)
    act = spaces.Box(low=s["act_low"], high=s["act_high"], dtype=np.float64)
    meta = {
        "observation": [{"name": n, "unit": u, "description": d} for n, u, d in s["observation"]],
        "action": [{"name": n, "unit": u, "description": d} for n, u, d in s["action"]],
    }
    return obs, act, meta


def _metadata(core, meta: dict, render_modes) -> dict:
    k = core.decision_steps
    return {
        "render_modes": render_modes,
        "render_fps": int(round(1.0 / (k * core.plant_step))),
        "observation": meta["observation"],
        "action": meta["action"],
        "env_step": f"{k} plant steps of {core.plant_step} s (the policy's decision period)",
        "decision_steps": k,
        "plant_step_s": core.plant_step,
        "episode_time_s": core.episode_time,
        "episode_steps": core.episode_steps,
        "vehicle": core.vehicle,
        "stages": core.stage_names,
    }


def _info(out: dict, i=None) -> dict:
    keys = ("time", "reward_tracking", "reward_direction", "reward_slip", "reward_effort")
    if i is None:
        return {k: out[k] for k in keys}
    return {k: float(out[k][i]) for k in keys}


class YawEnv(gym.Env):
    """One closed loop of driver, plant (Vehicle7 with the config's parameter file, or the
    reference plant) and the agent's four brake pressures.

    Args:
        config: a training config (TOML, the format of scenarios/train.toml); None: the
            default config (identical to scenarios/train.toml).
        scenario: "fmvss126", "jturn", "dlc", "free" (that maneuver's episodes of the
            config), a stage name of the config, or "curriculum" (the config's stages in
            order, promoted as ``YawVectorEnv`` documents).
        decision_steps: plant steps per env step (default: the config's).
        noise: sensor and actuator noise as configured (False: none).
        render_mode: None or "rgb_array" (yaw rate and its target over the episode).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100}

    def __init__(self, config=None, scenario="fmvss126", decision_steps=None, noise=True,
                 render_mode=None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self._core = _yawguard.EnvCore(1, None if config is None else str(config), scenario,
                                       decision_steps, noise, False)
        self.observation_space, self.action_space, meta = _spaces(self._core)
        self.metadata = _metadata(self._core, meta, ["rgb_array"])
        self.render_mode = render_mode
        self.scenario = scenario
        self._trace: list[tuple[float, float, float]] = []
        self._done = True

    @property
    def core(self):
        """The Rust environment (``yawguard._yawguard.EnvCore``)."""
        return self._core

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        # The episode's seed comes from the env's generator: reset(seed=s) fixes the
        # following episodes, reset() goes on with the stream.
        s = int(self.np_random.integers(0, 2**63 - 1))
        obs = self._core.reset([s])[0]
        self._done = False
        self._trace = [(0.0, float(obs[13]), float(obs[14]))]
        return obs, {"time": 0.0, "scenario": self.scenario}

    def step(self, action):
        if self._done:
            raise RuntimeError("the episode has ended: call reset() first")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (4,):
            raise ValueError(f"action of shape {a.shape}; expected (4,)")
        a = a.reshape(1, 4)
        out = self._core.step(a)
        obs = out["obs"][0]
        truncated = bool(out["truncated"][0])
        info = _info(out, 0)
        if truncated:
            self._done = True
            info["episode"] = {
                "r": float(out["episode_return"][0]),
                "l": int(out["episode_length"][0]),
                "rmse_deg_s": float(out["episode_rmse_deg_s"][0]),
                "max_beta_deg": float(out["episode_max_beta_deg"][0]),
                "scenario": int(out["episode_scenario"][0]),
            }
        self._trace.append((info["time"], float(obs[13]), float(obs[14])))
        return obs, float(out["reward"][0]), False, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return plot_yaw_rate(np.array(self._trace), self._core.episode_time)


class YawVectorEnv(VectorEnv):
    """N environments of :class:`YawEnv`'s kind stepped together in Rust (parallel on all
    cores, the GIL released): ``reset`` and ``step`` take and return (N, ...) numpy arrays.

    Args:
        num_envs: number of environments N.
        config, scenario, decision_steps, noise: as :class:`YawEnv` (scenario default:
            "curriculum").
        render_mode: None or "rgb_array" (a frame of environment 0).

    Curriculum: all environments play the current stage; a stage is promoted (at each
    environment's next reset) when, after its ``min_iterations * ppo.num_envs`` episodes,
    the mean yaw-rate RMSE of the last ``ppo.eval_episodes`` finished episodes is at most its
    ``promote_rmse_deg_s``, or after ``max_iterations * ppo.num_envs`` episodes: the
    trainer's rule counted in episodes (the trainer evaluates a noise-free deterministic
    policy instead). ``set_stage(i)`` moves it by hand; ``stage`` tells where it is.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100,
                "autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(self, num_envs: int = 1, config=None, scenario="curriculum",
                 decision_steps=None, noise=True, render_mode=None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self._core = _yawguard.EnvCore(int(num_envs), None if config is None else str(config),
                                       scenario, decision_steps, noise, True)
        self.num_envs = int(num_envs)
        self.single_observation_space, self.single_action_space, meta = _spaces(self._core)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = _metadata(self._core, meta, ["rgb_array"])
        self.metadata["autoreset_mode"] = AutoresetMode.SAME_STEP
        self.render_mode = render_mode
        self.scenario = scenario
        self._seeded = False
        self._trace: list[tuple[float, float, float]] = []

    @property
    def core(self):
        """The Rust environments (``yawguard._yawguard.EnvCore``)."""
        return self._core

    @property
    def stage(self) -> int:
        """The curriculum's current stage (index into ``metadata["stages"]``)."""
        return self._core.stage

    def set_stage(self, i: int) -> None:
        """Moves the curriculum to stage i; each environment changes at its next reset."""
        self._core.set_stage(i)

    def config(self) -> dict:
        """The training config in force (after `decision_steps`), as a dict."""
        return json.loads(self._core.config_json())

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is None and not self._seeded:
            seed = int(np.random.SeedSequence().entropy % (2**63))
        if seed is None:
            seeds = None
        elif isinstance(seed, (list, tuple, np.ndarray)):
            seeds = [int(s) for s in seed]
        else:
            seeds = [int(seed)]
        if seed is not None:
            self._np_random, self._np_random_seed = gym.utils.seeding.np_random(
                seeds[0] if len(seeds) == 1 else None)
        self._seeded = True
        obs = self._core.reset(seeds)
        self._trace = [(0.0, float(obs[0, 13]), float(obs[0, 14]))]
        return obs, {}

    def step(self, actions):
        a = np.ascontiguousarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 4):
            raise ValueError(f"actions of shape {a.shape}; expected ({self.num_envs}, 4)")
        out = self._core.step(a)
        done = out["done"]
        infos: dict[str, Any] = _info(out)
        if done.any():
            infos["final_obs"] = out["final_obs"]
            infos["_final_obs"] = done
            infos["episode"] = {
                "r": out["episode_return"],
                "l": out["episode_length"],
                "rmse_deg_s": out["episode_rmse_deg_s"],
                "max_beta_deg": out["episode_max_beta_deg"],
                "scenario": out["episode_scenario"],
            }
            infos["_episode"] = done
        if self.render_mode is not None:
            if done[0]:
                self._trace = []
            o = out["obs"][0]
            self._trace.append((0.0 if done[0] else float(out["time"][0]), float(o[13]),
                                float(o[14])))
        return out["obs"], out["reward"], out["terminated"], out["truncated"], infos

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return plot_yaw_rate(np.array(self._trace), self._core.episode_time)
