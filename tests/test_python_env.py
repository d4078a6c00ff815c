"""The Python package's gymnasium environments (python/yawguard/env.py over learn::rl::env):
gymnasium's own checker passes on every registered id, the vector env steps N environments
with numpy arrays and SAME_STEP autoreset, seeding is reproducible, and the physics answers
to the actions (pressures reach the wheels and slow the car; the committed policy tracks the
target better than no braking)."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import yawguard
from conftest import ROOT

POLICY = ROOT / "fmu" / "policy" / "resources" / "policy.json"
OBS = [o["name"] for o in yawguard.OBSERVATION]


@pytest.mark.parametrize("env_id", sorted(yawguard.ENV_IDS))
def test_check_env_passes(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_spaces_carry_bounds_and_units():
    env = yawguard.YawEnv()
    assert env.observation_space.shape == (15,) and env.action_space.shape == (4,)
    assert np.all(np.isfinite(env.observation_space.low))
    assert np.all(env.observation_space.low < env.observation_space.high)
    np.testing.assert_array_equal(env.action_space.low, 0.0)
    np.testing.assert_array_equal(env.action_space.high, 200.0)  # p_max of train.toml
    units = {o["name"]: o["unit"] for o in env.metadata["observation"]}
    assert units["yaw_rate"] == "rad/s" and units["brake_pressure_actual_fl"] == "bar"
    assert [a["unit"] for a in env.metadata["action"]] == ["bar"] * 4
    assert env.metadata["decision_steps"] == 10 and env.metadata["episode_steps"] == 900
    # the config file gives the same environment as the default config
    cfg = yawguard.YawEnv(config=ROOT / "scenarios" / "train.toml")
    o1, _ = env.reset(seed=5)
    o2, _ = cfg.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="scenario 'nope'"):
        yawguard.YawEnv(scenario="nope")
    with pytest.raises(ValueError, match="num_envs"):
        yawguard.YawVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="render_mode"):
        yawguard.YawEnv(render_mode="human")
    env = yawguard.YawVectorEnv(num_envs=3, scenario="fmvss126")
    env.reset(seed=1)
    with pytest.raises(ValueError, match=r"\(3, 4\)"):
        env.step(np.zeros((2, 4)))
    single = yawguard.YawEnv()
    with pytest.raises(RuntimeError, match="reset"):
        single.step(np.zeros(4))


def test_pressures_reach_the_wheels_and_slow_the_car():
    # without noise Vehicle7's wheel pressure is the command through the default parameter
    # set's brake line (the nominal mapping's: the reference car's 40 ms dead time, 30 ms lag)
    env = yawguard.YawVectorEnv(num_envs=2, scenario="fmvss126", noise=False)
    obs, _ = env.reset(seed=2)
    vx0 = obs[:, OBS.index("vx")].copy()
    act = np.array([[0.0] * 4, [30.0] * 4])
    wheels = [OBS.index(f"brake_pressure_actual_{w}") for w in ("fl", "fr", "rl", "rr")]
    obs, *_ = env.step(act)  # 10 ms: within the dead time
    np.testing.assert_allclose(obs[:, wheels], 0.0, atol=1e-12)
    for _ in range(49):  # 0.5 s
        obs, rew, term, trunc, info = env.step(act)
    p = obs[:, wheels]
    np.testing.assert_allclose(p[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(p[1], 30.0, atol=1e-3)
    assert np.all(p[1] < 30.0)  # the lag's tail
    dv = vx0 - obs[:, OBS.index("vx")]
    assert dv[1] > dv[0] + 1.0  # 30 bar on every wheel: several m/s^2 of deceleration
    assert obs[1, OBS.index("ax")] < -2.0
    assert np.all(info["reward_effort"][1] < info["reward_effort"][0])
    assert not term.any() and not trunc.any()
    np.testing.assert_allclose(info["time"], 0.5)


def test_vector_env_autoresets_in_the_same_step():
    n = 4
    env = yawguard.YawVectorEnv(num_envs=n, scenario="fmvss126")
    assert env.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, _ = env.reset(seed=11)
    assert obs.shape == (n, 15) and obs.dtype == np.float64
    assert env.observation_space.contains(obs)
    zeros = np.zeros((n, 4))
    for k in range(900):
        obs, rew, term, trunc, info = env.step(zeros)
        assert rew.shape == (n,) and term.shape == (n,) and trunc.shape == (n,)
        if k < 899:
            assert not trunc.any()
    assert trunc.all() and not term.any()  # 9 s at 10 ms: the time limit
    assert info["_final_obs"].all() and info["final_obs"].shape == (n, 15)
    ep = info["episode"]
    np.testing.assert_array_equal(ep["l"], 900)
    assert np.all(ep["rmse_deg_s"] > 0.0) and np.all(np.isfinite(ep["r"]))
    # the next episode has begun: speed back at its initial value, time at 0
    vx = OBS.index("vx")
    assert np.all(np.abs(obs[:, vx] - info["final_obs"][:, vx]) > 1.0)
    obs2, _, _, trunc2, info2 = env.step(zeros)
    assert not trunc2.any() and "final_obs" not in info2
    np.testing.assert_allclose(info2["time"], 0.01)


def test_seeding_is_reproducible():
    def roll(seed, n=3, steps=40):
        env = yawguard.YawVectorEnv(num_envs=n, scenario="curriculum")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for t in range(steps):  # pressures that depend on the environment and the time
            act = np.outer(np.arange(n) + 1.0, [1.0, 2.0, 3.0, 4.0]) * (1.0 + np.sin(0.3 * t))
            obs, *_ = env.step(act)
            out.append(obs)
        return np.array(out)

    a, b, c = roll(7), roll(7), roll(8)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 0.0
    # environment i's episodes depend on (seed, i), not on N
    np.testing.assert_array_equal(roll(7, n=5)[:, :3], a)
    # the single env: reset(seed=s) twice gives the same episode, reset() a new one
    env = yawguard.YawEnv(scenario="jturn")
    o1, _ = env.reset(seed=3)
    o2, _ = env.reset()
    o3, _ = env.reset(seed=3)
    np.testing.assert_array_equal(o1, o3)
    assert np.abs(o1 - o2).max() > 0.0


def run_episode(env, act):
    obs, _ = env.reset(seed=21)
    while True:
        obs, r, term, trunc, info = env.step(act(obs))
        if term or trunc:
            return info["episode"]


def test_committed_policy_tracks_better_than_no_braking():
    policy = yawguard.Policy(POLICY)
    env = yawguard.YawEnv(scenario="fmvss126", noise=False)
    free = run_episode(env, lambda o: np.zeros(4))
    ctrl = run_episode(env, policy.act)
    assert ctrl["l"] == free["l"] == 900
    # the policy was trained on this environment: on a sine with dwell it halves the
    # yaw-rate error (RESULTS.md section 4 reports -50 % against the baseline)
    assert ctrl["rmse_deg_s"] < 0.8 * free["rmse_deg_s"], (ctrl, free)
    assert ctrl["r"] > free["r"]


def test_curriculum_promotes_and_can_be_set():
    env = yawguard.YawVectorEnv(num_envs=2)
    assert env.metadata["stages"] == ["1_fmvss126", "2_jturn", "3_dlc"]
    assert env.stage == 0
    env.set_stage(2)
    env.reset(seed=1)
    assert env.stage == 2
    with pytest.raises(IndexError):
        env.set_stage(3)
    # make_vec builds the vector env from the registry
    v = gym.make_vec("yawguard/DLC-v0", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = v.reset(seed=0)
    assert obs.shape == (3, 15)
    v.close()


def test_render_draws_yaw_rate_and_target():
    env = yawguard.YawEnv(scenario="fmvss126", render_mode="rgb_array", noise=False)
    env.reset(seed=4)
    for _ in range(300):  # 3 s: the sine with dwell has begun
        env.step(np.zeros(4))
    frame = env.render()
    assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8
    red = np.all(frame == [214, 39, 40], axis=-1)
    blue = np.all(frame == [31, 119, 180], axis=-1)
    assert red.sum() > 100 and blue.sum() > 100
    # the curves move: they span many rows
    assert np.ptp(np.nonzero(red)[0]) > 20 and np.ptp(np.nonzero(blue)[0]) > 20
    assert yawguard.YawEnv().render() is None


def test_vector_render_is_environment_0():
    env = yawguard.YawVectorEnv(num_envs=2, scenario="jturn", render_mode="rgb_array")
    env.reset(seed=2)
    for _ in range(250):
        env.step(np.zeros((2, 4)))
    frame = env.render()
    assert frame.shape == (200, 320, 3) and frame.dtype == np.uint8
    assert np.all(frame == [31, 119, 180], axis=-1).sum() > 100
    assert yawguard.YawVectorEnv(num_envs=2).render() is None
