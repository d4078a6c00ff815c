"""yawguard from Python: the RL environments of `learn::rl` as gymnasium environments
(stepped in Rust), policies and parameter files, and FMPy-driven runs of system files.

- :class:`YawEnv`, :class:`YawVectorEnv` (module :mod:`yawguard.env`); registered as
  ``yawguard/FMVSS126-v0``, ``yawguard/JTurn-v0``, ``yawguard/DLC-v0`` and
  ``yawguard/Curriculum-v0`` (``gymnasium.make`` and ``gymnasium.make_vec``);
- :func:`load_params` (a Vehicle7 parameter file), :class:`Policy` (a policy file, evaluated
  by the Rust inference of the policy FMU), :func:`export_policy` (numpy weights to a
  policy file);
- ``python -m yawguard.fmpy_run SYSTEM.toml --out DIR`` (module :mod:`yawguard.fmpy_run`).
"""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np

from ._yawguard import ACT_DIM, OBS_DIM, ParameterSet, Policy, load_params
from ._yawguard import export_policy as _export_policy
from .env import SCENARIOS, YawEnv, YawVectorEnv

__all__ = ["YawEnv", "YawVectorEnv", "Policy", "ParameterSet", "load_params", "export_policy",
           "OBSERVATION", "ACTION", "OBS_DIM", "ACT_DIM", "SCENARIOS", "ENV_IDS"]

_spec = YawEnv(scenario="fmvss126").metadata
#: The observation signals in vector order: dicts of name, unit, description.
OBSERVATION = _spec["observation"]
#: The action signals (wheel pressures FL, FR, RL, RR, bar).
ACTION = _spec["action"]
del _spec

#: Registered gymnasium ids and their scenario.
ENV_IDS = {
    "yawguard/FMVSS126-v0": "fmvss126",
    "yawguard/JTurn-v0": "jturn",
    "yawguard/DLC-v0": "dlc",
    "yawguard/Curriculum-v0": "curriculum",
}

for _id, _scenario in ENV_IDS.items():
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="yawguard.env:YawEnv",
            vector_entry_point="yawguard.env:YawVectorEnv",
            kwargs={"scenario": _scenario},
        )


def export_policy(directory, layers, *, obs_mean, obs_std, low, high, vehicle,
                  activation="relu", obs_clip=10.0, decision_period=0.01, training=None,
                  stem="policy") -> Path:
    """Writes a policy trained anywhere (e.g. in Python) as the policy file pair the policy
    FMU, ``yawguard train``'s exports and :class:`Policy` read: ``<directory>/<stem>.json``
    (layer sizes, activation, normalisation, action ranges, signal names and units, the
    vehicle) and ``<directory>/<stem>.safetensors`` (the f64 weights). Returns the .json path.

    The policy computes, for an observation o in :data:`OBSERVATION` order::

        o_n = clip((o - obs_mean) / obs_std, -obs_clip, obs_clip)
        a   = W_L f(... f(W_1 o_n + b_1) ...) + b_L        f = activation, hidden layers only
        p_i = low_i + (high_i - low_i) * clip((a_i + 1) / 2, 0, 1)     [bar]

    Args:
        directory: where to write (created if needed).
        layers: ``[(W_1, b_1), ..., (W_L, b_L)]``, W of shape (outputs, inputs) as in
            ``torch.nn.Linear.weight``; the first takes 15 inputs, the last gives 4 outputs.
        obs_mean, obs_std: 15 values each (std > 0).
        low, high: the pressure range of each wheel [bar], 4 values each.
        vehicle: the vehicle (parameter set) the policy was trained for.
        activation: "relu" or "tanh".
        obs_clip: clip of the normalised observation.
        decision_period: how often the policy acts [s] (system files step the policy FMU
            with ``every = decision_period / step``).
        training: a JSON-serialisable record of how it was trained (stored in the file).
        stem: file name stem.

    Every size and value is checked (the Rust ``control::policy::Policy::new``); errors name
    what is wrong.
    """
    layers = [(np.ascontiguousarray(w, dtype=np.float64),
               np.ascontiguousarray(b, dtype=np.float64).reshape(-1)) for w, b in layers]
    f64 = lambda v: np.ascontiguousarray(v, dtype=np.float64).reshape(-1)  # noqa: E731
    return Path(_export_policy(
        str(directory), layers, activation, f64(obs_mean), f64(obs_std), float(obs_clip),
        f64(low), f64(high), str(vehicle), float(decision_period),
        None if training is None else json.dumps(training), stem))
