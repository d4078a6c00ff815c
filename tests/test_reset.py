"""fmi2Reset through FMPy, the way a parameter sweep uses it: one instance run with
`simulate_fmu(..., fmu_instance=fmu)`, `fmu.reset()`, run again with other parameters, reset,
run as the first time. Every run equals, bit for bit, the run of a fresh instance with the
same start values, for every packaged FMU; and a file a parameter names, rewritten in place
between two runs, is read again (policy, safety_filter), as a fresh instance would.

The FMUs keep things across the reset (reference: the start equilibrium; policy and
safety_filter: the file they read, while it reads the same); these tests are what says that
keeping them changes no result."""

import json
import pathlib
import shutil

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.simulation import instantiate_fmu

from conftest import ROOT, all_fmus, fmu_path

WHEELS = ["fl", "fr", "rl", "rr"]
PLANT = {"vx0": 20.0, "steering_wheel_angle": 1.0, "brake_pressure_fl": 20.0}
# an understeering car the policy brakes (the rear right and the front right wheel)
MEASURED = {"vx": 20.0, "vy": 0.5, "ay": 3.0, "yaw_rate": 0.1, "yaw_rate_target": 0.6,
            "steering_wheel_angle": 2.0, **{f"wheel_speed_{w}": 20.0 / 0.3 for w in WHEELS}}

# Per FMU: the start values of the first run, and what the second run sets in addition (a
# parameter, where the FMU has one that changes the result within 0.2 s).
SWEEP = {
    "plant7": (PLANT, {"vx0": 24.0}),
    "reference": (PLANT, {"vx0": 24.0, "mu": 0.6}),
    "driver": ({"vx": 20.0, "start_time": 0.05}, {"amplitude": 1.2}),
    "baseline": ({"vx": 20.0, "yaw_rate": 0.1, "yaw_rate_target": 0.4}, {"kp": 0.5}),
    "target_yaw_rate": ({"steering_wheel_angle": 1.0, "vx": 20.0}, {"mu": 0.5}),
    "policy": (MEASURED, {"yaw_rate_target": 0.3}),
    "safety_filter": ({**MEASURED, "brake_pressure_ai_fl": 150.0}, {"max_pressure": 100.0}),
    "fault": ({"brake_pressure_in_fl": 30.0}, {"fault_start": 0.1}),
}


class Reused:
    """One instance of an FMU, run again and again with simulate_fmu and reset between."""

    def __init__(self, path):
        self.path = path
        self.md = read_model_description(str(path))
        self.dir = extract(str(path))
        self.fmu = instantiate_fmu(self.dir, self.md, "CoSimulation")
        step = float(self.md.defaultExperiment.stepSize)
        self.kw = dict(stop_time=0.2, output_interval=step)

    def run(self, start_values):
        res = simulate_fmu(str(self.path), fmu_instance=self.fmu, model_description=self.md,
                           start_values=start_values, **self.kw)
        self.fmu.reset()
        return res

    def fresh(self, start_values):
        return simulate_fmu(str(self.path), start_values=start_values, **self.kw)

    def close(self):
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def same_bits(a, b):
    return a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("path", all_fmus(), ids=lambda p: p.stem)
def test_runs_after_reset_equal_fresh_instances_bit_for_bit(path):
    first, more = SWEEP.get(path.stem, ({}, {}))
    second = {**first, **more}
    r = Reused(path)
    try:
        runs = [r.run(first), r.run(second), r.run(first)]
        fresh = [r.fresh(first), r.fresh(second)]
    finally:
        r.close()
    assert len(runs[0]) == round(0.2 / r.kw["output_interval"]) + 1
    assert same_bits(runs[0], fresh[0]), "first run on a fresh instance"
    assert same_bits(runs[1], fresh[1]), "after fmi2Reset, with the parameter changed"
    assert same_bits(runs[2], fresh[0]), "after fmi2Reset, back to the first start values"
    # the second run's change shows in the outputs (so the comparison above means something)
    assert not same_bits(fresh[0], fresh[1]), f"{more} changed no output"


def rewritten_in_place(name, start, file, rewrite, stop_time=0.2, output=None):
    """Runs `name` with `start` twice on one instance (reset between), rewrites `file` in
    place, resets and runs again; checks the runs against each other and a fresh instance's,
    returns (first run, run after the rewrite)."""
    r = Reused(fmu_path(name))
    r.kw["stop_time"] = stop_time
    if output:
        r.kw["output"] = output
    try:
        base = r.run(start)
        assert same_bits(r.run(start), base), "a rerun on the unchanged file"
        rewrite(file)
        after = r.run(start)
        fresh = r.fresh(start)
    finally:
        r.close()
    assert same_bits(after, fresh), "after the rewrite: not what a fresh instance reads"
    assert not same_bits(after, base), "the rewrite changed no output"
    return base, after


def test_policy_file_rewritten_in_place_is_read_again_after_reset(tmp_path):
    src = ROOT / "fmu" / "policy" / "resources"
    for f in ["policy.json", "policy.safetensors"]:
        shutil.copy(src / f, tmp_path / f)
    file = tmp_path / "policy.json"

    def halve_the_pressure_range(f):
        spec = json.loads(f.read_text())
        for a in spec["action"]:
            a["high"] = 0.5 * a["high"]
        f.write_text(json.dumps(spec))

    base, halved = rewritten_in_place("policy", {**MEASURED, "policy_file": str(file)}, file,
                                      halve_the_pressure_range)
    ai = [f"brake_pressure_ai_{w}" for w in WHEELS]
    got = np.array([halved[a] for a in ai])
    assert got.max() > 1.0
    np.testing.assert_allclose(got, 0.5 * np.array([base[a] for a in ai]), rtol=0, atol=1e-12)


def packaged_resource(name, resource):
    d = extract(str(fmu_path(name)))
    try:
        return (pathlib.Path(d) / "resources" / resource).read_text()
    finally:
        shutil.rmtree(d, ignore_errors=True)


def heavier(f):
    """The parameter file with a 30 % larger mass and yaw inertia."""
    lines = [f"{k.strip()} = {float(v) * 1.3!r}"
             if k.strip() in ("mass", "yaw_inertia") else l
             for l in f.read_text().splitlines()
             for k, v in [l.split("=", 1) if "=" in l else (l, "")]]
    f.write_text("\n".join(lines) + "\n")


def test_safety_filter_parameter_file_rewritten_in_place_is_read_again_after_reset(tmp_path):
    file = tmp_path / "vehicle7.toml"
    file.write_text(packaged_resource("safety_filter", "vehicle7.toml"))
    start = {**SWEEP["safety_filter"][0], "params_file": str(file)}
    rewritten_in_place("safety_filter", start, file, heavier)


def test_baseline_vehicle_file_rewritten_in_place_is_read_again_after_reset(tmp_path):
    file = tmp_path / "car.toml"
    file.write_text(packaged_resource("safety_filter", "vehicle7.toml"))
    start = {**SWEEP["baseline"][0], "vehicle_file": str(file)}
    # the car's numbers are calculated parameters (the pressures are rate-limited at first)
    out = [f"brake_pressure_ai_{w}" for w in WHEELS] + ["yaw_moment_demand", "yaw_inertia"]
    rewritten_in_place("baseline", start, file, heavier, output=out)


def test_driver_replay_file_rewritten_in_place_is_read_again_after_reset(tmp_path):
    file = tmp_path / "steering.csv"
    file.write_text(packaged_resource("driver", "sample_steering.csv"))

    def mirrored(f):
        rows = f.read_text().splitlines()
        f.write_text("\n".join([rows[0]] + [f"{t},{-float(a)!r}" for t, a in
                                            (r.split(",") for r in rows[1:])]) + "\n")

    start = {"vx": 20.0, "maneuver": 7, "replay_file": str(file)}
    rewritten_in_place("driver", start, file, mirrored, stop_time=1.0)
