"""Evaluates a policy file on the registered environments, 1024 episodes at once: the mean
yaw-rate RMSE [deg/s] and return with the policy against no braking. Needs only the package
(numpy, gymnasium).

    .venv/bin/python python/examples/evaluate_policy.py [--policy fmu/policy/resources/policy.json] [--envs 64]

A Python RL library trains on the same vector env, e.g. stable-baselines3 (extra
dependencies: stable-baselines3, torch) through gymnasium's vector API; its policy goes
back into the policy FMU with yawguard.export_policy.
"""

import argparse
from pathlib import Path

import numpy as np

import yawguard

ROOT = Path(__file__).resolve().parents[2]


def evaluate(scenario, act, n, seed=0):
    env = yawguard.YawVectorEnv(num_envs=n, scenario=scenario, noise=False)
    obs, _ = env.reset(seed=seed)
    for _ in range(env.metadata["episode_steps"]):
        obs, rew, term, trunc, info = env.step(act(obs))
    ep = info["episode"]  # every environment ended its episode in this last step
    return float(np.mean(ep["rmse_deg_s"])), float(np.mean(ep["r"]))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", type=Path, default=ROOT / "fmu/policy/resources/policy.json")
    ap.add_argument("--envs", type=int, default=64)
    a = ap.parse_args()
    policy = yawguard.Policy(a.policy)
    print(f"{policy}\n{'scenario':<12} {'RMSE policy':>12} {'RMSE none':>10} {'return policy':>14} {'return none':>12}")
    for scenario in ("fmvss126", "jturn", "dlc", "free"):
        rp, gp = evaluate(scenario, policy.act, a.envs)
        rn, gn = evaluate(scenario, lambda o: np.zeros((len(o), 4)), a.envs)
        print(f"{scenario:<12} {rp:>12.3f} {rn:>10.3f} {gp:>14.1f} {gn:>12.1f}")


if __name__ == "__main__":
    main()
