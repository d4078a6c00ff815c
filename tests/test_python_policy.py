"""Policies and parameter files from Python: yawguard.Policy gives the numbers of the Rust
inference (`yawguard-learn policy-act`) and of the policy FMU (FMPy) for the committed
policy; a policy written from numpy weights by yawguard.export_policy reads back with the
same weights, acts as the formula of its doc computed in numpy, and drops into the policy FMU;
yawguard.load_params reads the calibrated parameter file."""

import json
import tomllib

import numpy as np
import pytest

import yawguard
from conftest import ROOT
from test_policy import OBS, POLICY, fmu_actions, learn_bin, observations, rust_actions  # noqa: F401


def as_matrix(obs):
    return np.column_stack([obs[name] for name in OBS])


def test_policy_equals_rust_inference_and_the_fmu(slave_factory, learn_bin, tmp_path):  # noqa: F811
    obs = observations(200, seed=12)
    got = yawguard.Policy(POLICY).act(as_matrix(obs))
    assert got.shape == (200, 4)
    np.testing.assert_array_equal(got, rust_actions(learn_bin, POLICY, obs, tmp_path))
    np.testing.assert_allclose(got, fmu_actions(slave_factory, obs), rtol=0, atol=1e-12)
    # one observation at a time: the same numbers
    p = yawguard.Policy(POLICY)
    np.testing.assert_array_equal(p.act(as_matrix(obs)[7]), got[7])
    assert p.layers[0] == 15 and p.layers[-1] == 4
    assert p.decision_period == pytest.approx(0.01)
    assert "Vehicle7" in p.vehicle or p.vehicle


def numpy_policy(layers, activation, mean, std, clip, low, high, o):
    """The formula of yawguard.export_policy's doc, in numpy."""
    x = np.clip((o - mean) / std, -clip, clip)
    for k, (w, b) in enumerate(layers):
        x = x @ w.T + b
        if k + 1 < len(layers):
            x = np.tanh(x) if activation == "tanh" else np.maximum(x, 0.0)
    return low + (high - low) * np.clip((x + 1.0) / 2.0, 0.0, 1.0)


@pytest.mark.parametrize("activation", ["relu", "tanh"])
def test_exported_numpy_policy_round_trips(slave_factory, tmp_path, activation):
    rng = np.random.default_rng(3)
    sizes = [15, 32, 16, 4]
    layers = [(rng.normal(0, 0.4, (sizes[i + 1], sizes[i])), rng.normal(0, 0.1, sizes[i + 1]))
              for i in range(3)]
    obs = observations(100, seed=5)
    o = as_matrix(obs)
    mean, std = o.mean(axis=0), o.std(axis=0) + 0.1
    low, high = np.zeros(4), np.array([200.0, 200.0, 120.0, 120.0])
    path = yawguard.export_policy(tmp_path / "mine", layers, obs_mean=mean, obs_std=std, low=low,
                                  high=high, vehicle="test car", activation=activation,
                                  obs_clip=5.0, training={"by": "numpy"})
    assert path == tmp_path / "mine" / "policy.json"
    spec = json.loads(path.read_text())
    assert spec["format"] == "yawguard-policy" and spec["layers"] == sizes
    assert [e["name"] for e in spec["observation"]] == OBS
    assert spec["training"] == {"by": "numpy"}
    p = yawguard.Policy(path)
    for (w, b), (w2, b2) in zip(layers, p.weights()):
        np.testing.assert_array_equal(w, w2)
        np.testing.assert_array_equal(b, b2)
    want = numpy_policy(layers, activation, mean, std, 5.0, low, high, o)
    got = p.act(o)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.ptp(got, axis=0).max() > 1.0
    # the policy FMU reads it through its policy_file parameter
    fmu = fmu_actions(slave_factory, obs, {"policy_file": str(path)})
    np.testing.assert_allclose(fmu, got, rtol=0, atol=1e-12)


def test_export_refuses_inconsistent_weights(tmp_path):
    w = [(np.zeros((8, 15)), np.zeros(8)), (np.zeros((4, 9)), np.zeros(4))]
    kw = dict(obs_mean=np.zeros(15), obs_std=np.ones(15), low=np.zeros(4),
              high=np.full(4, 200.0), vehicle="v")
    with pytest.raises(ValueError, match="layer 1 takes 9 inputs"):
        yawguard.export_policy(tmp_path, w, **kw)
    good = [(np.zeros((8, 15)), np.zeros(8)), (np.zeros((4, 8)), np.zeros(4))]
    with pytest.raises(ValueError, match="wheel_speed_fl"):
        yawguard.export_policy(tmp_path, good, **{**kw, "obs_std": np.zeros(15)})
    with pytest.raises(ValueError, match="obs_mean: 3 values"):
        yawguard.export_policy(tmp_path, good, **{**kw, "obs_mean": np.zeros(3)})
    with pytest.raises(ValueError, match="activation"):
        yawguard.export_policy(tmp_path, good, **kw, activation="gelu")


def test_load_params_reads_the_calibrated_set(tmp_path):
    f = ROOT / "scenarios" / "calibrated" / "params.toml"
    ps = yawguard.load_params(f)
    raw = tomllib.loads(f.read_text())
    assert ps.vehicle == raw["vehicle"]
    values = ps.to_dict()
    assert len(values) == len(ps) == len(ps.names)
    for group in ("chassis", "steering", "wheel_brake", "tyre", "aero"):
        for name, v in raw.get(group, {}).items():
            assert values[name] == v and ps[name] == v
    assert set(ps.frozen) == set(raw.get("frozen", ps.frozen))
    info = yawguard.ParameterSet.info()
    assert info["mass"][1] == "kg"
    # the text round-trips through the Rust writer
    (tmp_path / "p.toml").write_text(ps.to_toml())
    assert yawguard.load_params(tmp_path / "p.toml").to_dict() == values
    bad = tmp_path / "bad.toml"
    bad.write_text('format_version = 1\nvehicle = "x"\n[chassis]\nmas = 1.0\n')
    with pytest.raises(ValueError, match="mas"):
        yawguard.load_params(bad)
    with pytest.raises(ValueError, match="missing.toml"):
        yawguard.load_params(tmp_path / "missing.toml")
