"""policy through FMPy: the FMU's pressures equal control::policy's for the same
observations (computed by `yawguard-learn policy-act`, the Rust inference without FMI), a
replacement policy file drops in through the `policy_file` parameter without rebuilding, and
a broken policy file is refused with a message."""

import json
import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest

from conftest import ROOT, fmu_path

OBS = ["wheel_speed_fl", "wheel_speed_fr", "wheel_speed_rl", "wheel_speed_rr",
       "brake_pressure_actual_fl", "brake_pressure_actual_fr", "brake_pressure_actual_rl",
       "brake_pressure_actual_rr", "vy", "ay", "vx", "ax", "steering_wheel_angle", "yaw_rate",
       "yaw_rate_target"]
ACT = [f"brake_pressure_ai_{w}" for w in ["fl", "fr", "rl", "rr"]]
POLICY = ROOT / "fmu" / "policy" / "resources" / "policy.json"


@pytest.fixture(scope="module")
def learn_bin():
    """yawguard-learn, built in release mode (cached by cargo: the same packages as
    scripts/test.sh builds, so the same features and no second build)."""
    cargo = os.environ.get("CARGO", "cargo")
    subprocess.run([cargo, "build", "--release", "-q", "-p", "master", "-p", "learn"],
                   cwd=ROOT, check=True)
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target / "release" / "yawguard-learn"


def observations(n, seed=4):
    """Plausible observations: speeds about 20 m/s, pressures, accelerations, steering."""
    rng = np.random.default_rng(seed)
    vx = rng.uniform(5.0, 30.0, n)
    o = {f"wheel_speed_{w}": vx / 0.3 + rng.normal(0, 3.0, n) for w in ["fl", "fr", "rl", "rr"]}
    for w in ["fl", "fr", "rl", "rr"]:
        o[f"brake_pressure_actual_{w}"] = np.clip(rng.normal(20.0, 40.0, n), 0, 200)
    o.update(vy=rng.normal(0, 1.0, n), ay=rng.normal(0, 5.0, n), vx=vx, ax=rng.normal(-1, 2, n),
             steering_wheel_angle=rng.normal(0, 1.5, n), yaw_rate=rng.normal(0, 0.4, n),
             yaw_rate_target=rng.normal(0, 0.4, n))
    return o


def rust_actions(learn_bin, policy, obs, tmp_path):
    csv = tmp_path / "obs.csv"
    cols = list(obs)
    rows = np.column_stack([obs[c] for c in cols])
    csv.write_text(",".join(cols) + "\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in rows) + "\n")
    out = subprocess.run([str(learn_bin), "policy-act", "--policy", str(policy), "--input", str(csv)],
                         check=True, capture_output=True, text=True).stdout.strip().splitlines()
    assert out[0].split(",") == ACT
    return np.array([[float(x) for x in line.split(",")] for line in out[1:]])


def fmu_actions(slave_factory, obs, start=None):
    s = slave_factory("policy")
    s.fmu.setupExperiment(startTime=0.0)
    for name, value in (start or {}).items():
        s.fmu.setString([s.vr[name]], [value])
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    n = len(obs["vx"])
    out = np.zeros((n, 4))
    for k in range(n):
        for name in OBS:
            s.set(name, obs[name][k])
        s.fmu.doStep(currentCommunicationPoint=0.01 * k, communicationStepSize=0.01)
        out[k] = [s.get(a) for a in ACT]
    return out


def test_fmu_equals_control_policy(slave_factory, learn_bin, tmp_path):
    obs = observations(200)
    want = rust_actions(learn_bin, POLICY, obs, tmp_path)
    got = fmu_actions(slave_factory, obs)
    assert np.all((got >= 0.0) & (got <= 200.0))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    # not a constant: the policy answers to its inputs
    assert np.ptp(got, axis=0).max() > 1.0


def test_replacement_policy_drops_in(slave_factory, learn_bin, tmp_path):
    # the same network with its pressure range halved: another policy file, no rebuild
    d = tmp_path / "other"
    d.mkdir()
    spec = json.loads(POLICY.read_text())
    for a in spec["action"]:
        a["high"] = 0.5 * a["high"]
    (d / "policy.json").write_text(json.dumps(spec))
    shutil.copy(POLICY.parent / spec["weights"], d / spec["weights"])
    obs = observations(50, seed=9)
    base = fmu_actions(slave_factory, obs)
    other = fmu_actions(slave_factory, obs, {"policy_file": str(d / "policy.json")})
    np.testing.assert_allclose(other, 0.5 * base, rtol=0, atol=1e-12)
    np.testing.assert_allclose(other, rust_actions(learn_bin, d / "policy.json", obs, tmp_path),
                               rtol=0, atol=1e-12)


def test_broken_policy_file_is_refused(slave_factory, tmp_path):
    bad = tmp_path / "policy.json"
    bad.write_text('{"format": "yawguard-policy", "version": 1}')
    s = slave_factory("policy")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setString([s.vr["policy_file"]], [str(bad)])
    s.fmu.enterInitializationMode()
    with pytest.raises(Exception):
        s.fmu.exitInitializationMode()
    assert s.logged("policy.json"), s.messages


def test_policy_read_once_per_instance_and_a_changed_file_honoured(slave_factory, tmp_path):
    """The policy file is read once per initialisation although the export layer initialises
    before every read in initialisation mode and again at its end (the master's
    initialisation reads outputs, sets inputs and reads again); a policy_file set after the
    policy was read, in initialisation mode or after fmi2Reset, is the one used. fmi2Reset
    keeps the policy last read: the same, unchanged file is not read again
    (tests/test_reset.py: a file rewritten in place is)."""
    d = tmp_path / "other"
    d.mkdir()
    spec = json.loads(POLICY.read_text())
    for a in spec["action"]:
        a["high"] = 0.5 * a["high"]
    other = d / "policy.json"
    other.write_text(json.dumps(spec))
    shutil.copy(POLICY.parent / spec["weights"], d / spec["weights"])
    obs = observations(1, seed=5)
    s = slave_factory("policy", logging_on=True)

    def reads():
        return [m for _, _, m in s.messages if m.startswith("policy: ")]

    def initialise(file_in_init_mode=None):
        s.fmu.setupExperiment(startTime=0.0)
        s.fmu.enterInitializationMode()
        s.get(ACT[0])
        for name in OBS:
            s.set(name, obs[name][0])
        s.get(ACT[0])
        if file_in_init_mode:
            s.fmu.setString([s.vr["policy_file"]], [file_in_init_mode])
            s.get(ACT[0])
        s.fmu.exitInitializationMode()
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        return np.array([s.get(a) for a in ACT])

    base = initialise()
    assert len(reads()) == 1 and "other" not in reads()[0], reads()
    assert base.max() > 1.0, base
    # set in initialisation mode after the default file was read: read, and used
    s.fmu.reset()
    halved = initialise(file_in_init_mode=str(other))
    assert str(other) in reads()[-1], reads()
    np.testing.assert_allclose(halved, 0.5 * base, rtol=0, atol=1e-12)
    # after fmi2Reset the start value (the packaged policy) is back
    s.fmu.reset()
    np.testing.assert_array_equal(initialise(), base)
    assert "other" not in reads()[-1], reads()
    n = len(reads())
    # reset again, the same file: the policy kept, not read again
    s.fmu.reset()
    np.testing.assert_array_equal(initialise(), base)
    assert len(reads()) == n, reads()
