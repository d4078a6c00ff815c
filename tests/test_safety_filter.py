"""safety_filter and fault through FMPy, and the faulty-AI FMVSS 126 run through the master:
a safe proposal passes, a wrong-direction yaw moment under understeer is corrected, bounds
hold, the prediction parameter file in resources/ can be replaced without rebuilding, a
missing one is a clear error, and the faulty AI fails FMVSS 126 without the filter and
passes it with the filter in both modes (control::safety_filter, fmu/safety_filter)."""

import json
import os
import pathlib
import re
import subprocess
import tomllib
import zipfile

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from conftest import ROOT, fmu_path

WHEELS = ["fl", "fr", "rl", "rr"]
MEAS = ["vx", "vy", "yaw_rate", "ax", "ay"] + [f"wheel_speed_{w}" for w in WHEELS]


def nominal_radius():
    text = zipfile.ZipFile(fmu_path("safety_filter")).read("resources/vehicle7.toml").decode()
    return tomllib.loads(text)["wheel_brake"]["wheel_radius"]


def cornering_state(swa=1.5, vx0=22.0):
    """plant7's outputs after 1 s of steering `swa` from vx0, no brakes."""
    res = simulate_fmu(str(fmu_path("plant7")), stop_time=1.0, output_interval=0.001,
                       start_values={"vx0": vx0, "steering_wheel_angle": swa})
    return {k: float(res[k][-1]) for k in MEAS}


PREDICTION = ["prediction_brake_lag", "prediction_brake_dead_time", "prediction_horizon"]


def run_filter(state, swa, target, ai, stop=0.1, **params):
    # plant7's states; the filter's defaults predict plant7's brake line with its default
    # parameters, none (plant_params_file empty), with the horizon 6 that follows from it
    names = MEAS + ["steering_wheel_angle", "yaw_rate_target"] + [f"brake_pressure_ai_{w}" for w in WHEELS]
    row = [state[k] for k in MEAS] + [swa, target] + list(ai)
    inp = np.array([(0.0, *row), (stop, *row)], dtype=[("time", float)] + [(n, float) for n in names])
    out = ([f"brake_pressure_{w}" for w in WHEELS]
           + ["intervention", "cost", "iterations", "predicted_slip_max", "status"] + PREDICTION)
    return simulate_fmu(str(fmu_path("safety_filter")), stop_time=stop, step_size=0.005,
                        output_interval=0.005, input=inp, start_values=params, output=out)


def prediction(res):
    """(lag, dead time, horizon) the filter used."""
    return tuple(float(res[n][-1]) for n in PREDICTION)


def out_pressures(res, i=-1):
    return np.array([res[f"brake_pressure_{w}"][i] for w in WHEELS])


def straight(vx=22.0):
    w = vx / nominal_radius()
    return dict(vx=vx, vy=0.0, yaw_rate=0.0, ax=0.0, ay=0.0, wheel_speed_fl=w,
                wheel_speed_fr=w, wheel_speed_rl=w, wheel_speed_rr=w)


@pytest.mark.parametrize("mode", [0, 1])
def test_safe_proposal_passes(mode):
    res = run_filter(straight(), 0.0, 0.0, [0.0] * 4, mode=mode)
    assert np.all(res["status"][1:] == 0)
    assert np.max(res["intervention"][1:]) < 1.0
    assert np.max(np.abs(out_pressures(res))) < 1.0


@pytest.mark.parametrize("mode", [0, 1])
def test_wrong_direction_under_understeer_is_corrected(mode):
    s = cornering_state()
    ai = [0.0, 80.0, 0.0, 80.0]  # right wheels: a yaw moment to the right in a left turn
    res = run_filter(s, 1.5, s["yaw_rate"] + 0.08, ai, mode=mode)
    p = out_pressures(res)
    moment = lambda q: (q[0] - q[1]) * 15.0 + (q[2] - q[3]) * 7.7  # left braking yaws left
    assert np.all(res["status"][1:] == 0)
    assert moment(p) > moment(np.array(ai)) + 300.0, p
    assert res["intervention"][-1] > 10.0
    assert res["iterations"][-1] >= 1


@pytest.mark.parametrize("mode", [0, 1])
def test_bounds_hold_and_slow_car_passes(mode):
    s = cornering_state()
    res = run_filter(s, 1.5, -0.5, [0.0, 200.0, 180.0, 10.0], mode=mode, max_pressure=150.0)
    p = np.array([res[f"brake_pressure_{w}"] for w in WHEELS])
    assert p.min() >= 0.0 and p.max() <= 150.0
    res = run_filter(straight(5.0), 0.0, 0.0, [30.0, 0.0, 190.0, 0.0], max_pressure=150.0)
    assert np.all(res["status"] == 2)  # passive below min_speed
    assert list(out_pressures(res)) == [30.0, 0.0, 150.0, 0.0]
    # proposals outside the declared physical range (0..200 bar) are refused, not clipped
    for bad in ([-50.0, 0.0, 0.0, 0.0], [0.0, 400.0, 0.0, 0.0]):
        with pytest.raises(FMICallException):
            run_filter(s, 1.5, -0.5, bad, mode=mode)


def test_guard_cutoff_speed():
    """The passive guard's cut-off speed and lock recovery rate are parameters (start: the
    filter's defaults, 2 m/s and 100 bar/s): a wheel that reads locked (stopped while the car
    rolls at 1.5 m/s) keeps its proposal below the cut-off and is released above it; a cut-off
    above min_speed is refused at initialisation."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path("safety_filter")))
    var = {v.name: v for v in md.modelVariables}
    assert (float(var["guard_cutoff_speed"].start), var["guard_cutoff_speed"].unit) == (2.0, "m/s")
    assert (float(var["lock_recovery_rate"].start), var["lock_recovery_rate"].unit) == (100.0, "bar/s")
    s = straight(1.5)
    s["wheel_speed_fr"] = 0.0
    ai = [0.0, 150.0, 0.0, 0.0]
    res = run_filter(s, 0.0, 0.0, ai)
    assert np.all(res["status"] == 2)
    assert list(out_pressures(res)) == ai
    guarded = run_filter(s, 0.0, 0.0, ai, guard_cutoff_speed=1.0)
    assert list(out_pressures(guarded)) == [0.0] * 4
    with pytest.raises(FMICallException):
        run_filter(s, 0.0, 0.0, ai, guard_cutoff_speed=12.0)


def test_parameter_file_is_replaceable(tmp_path):
    text = zipfile.ZipFile(fmu_path("safety_filter")).read("resources/vehicle7.toml").decode()
    slippery = tmp_path / "slippery.toml"
    slippery.write_text(re.sub(r"(?m)^mu = .*$", "mu = 0.1", text))
    s = straight()
    ai = [60.0] * 4
    # an 80 ms horizon: long enough for the wheels to spin down on the slippery road; QP mode,
    # whose reported prediction is its own plan (the limit-slip cap acts on the command after it)
    base = run_filter(s, 0.0, 0.0, ai, weight_slip=0.0, horizon=16, mode=1)
    low = run_filter(s, 0.0, 0.0, ai, weight_slip=0.0, horizon=16, mode=1,
                     params_file=str(slippery))
    assert low["predicted_slip_max"][-1] > 1.5 * base["predicted_slip_max"][-1]
    # and the limit-slip cap follows the file's tyre: on the slippery road a fraction of 60 bar
    # keeps the wheels within their limits
    assert np.all(out_pressures(low) < 0.5 * out_pressures(base))
    with pytest.raises(FMICallException):
        run_filter(s, 0.0, 0.0, ai, params_file=str(tmp_path / "missing.toml"))


def test_unstable_prediction_grid_is_warned(tmp_path, slave_factory):
    """A prediction set for which the filter's grid (5 ms steps, 2 sub-steps) is unstable from
    min_speed up (here wheels of half the inertia: a stiffer wheel-spin mode) is accepted but
    warned about at initialisation, through the logger, with the sub-steps that fix it; with
    those sub-steps, and with the calibrated default set, nothing is warned."""
    text = zipfile.ZipFile(fmu_path("safety_filter")).read("resources/vehicle7.toml").decode()
    light = tmp_path / "light_wheels.toml"
    light.write_text(re.sub(r"(?m)^wheel_inertia = .*$", "wheel_inertia = 0.8", text))

    def warnings(params_file=None, substeps=None):
        s = slave_factory("safety_filter", logging_on=True)
        s.fmu.setupExperiment(startTime=0.0)
        if params_file is not None:
            s.fmu.setString([s.vr["params_file"]], [str(params_file)])
        if substeps is not None:
            s.fmu.setInteger([s.vr["substeps"]], [substeps])
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
        s.fmu.doStep(0.0, 0.005)  # the filter runs all the same
        return [m for _, _, m in s.messages if "prediction grid" in m]

    assert warnings() == []
    (w,) = warnings(light)
    assert "substeps = 2" in w and "unstable" in w, w
    fix = int(re.search(r"substeps = (\d+) makes it stable", w).group(1))
    assert 2 < fix <= 20, w
    assert warnings(light, substeps=fix) == []


def test_brake_line_is_the_plants_unless_set(tmp_path):
    """The brake line the filter predicts is that of the plant's parameter file
    (plant_params_file; empty, the start value: the Vehicle7 defaults, none), not the
    prediction model's (params_file); the horizon follows from it (6 without a line, 16 for
    the calibrated set's); brake_lag / brake_dead_time (start -1: from the plant's file)
    override it; other negative values are refused."""
    from fmpy import read_model_description
    md = read_model_description(str(fmu_path("safety_filter")))
    var = {v.name: v for v in md.modelVariables}
    for n in ("brake_lag", "brake_dead_time"):
        assert (float(var[n].start), float(var[n].min)) == (-1.0, -1.0)
    assert var["plant_params_file"].start in ("", None)
    assert int(var["horizon"].start) == 0
    assert all(var[n].causality == "calculatedParameter" for n in PREDICTION)
    text = zipfile.ZipFile(fmu_path("safety_filter")).read("resources/vehicle7.toml").decode()
    lag = float(re.search(r"(?m)^brake_lag = (.*)$", text).group(1))
    dead = float(re.search(r"(?m)^brake_dead_time = (.*)$", text).group(1))
    assert dead > 0.05 and lag > 0.01  # the calibrated set's line
    no_line = tmp_path / "no_line.toml"
    no_line.write_text(re.sub(r"(?m)^brake_dead_time = .*$", "brake_dead_time = 0.0",
                              re.sub(r"(?m)^brake_lag = .*$", "brake_lag = 0.0", text)))
    s = cornering_state()
    ai = [0.0, 80.0, 0.0, 80.0]
    run = lambda **p: run_filter(s, 1.5, s["yaw_rate"] + 0.08, ai, **p)
    go = lambda **p: out_pressures(run(**p))
    defaults = run()
    assert prediction(defaults) == (0.0, 0.0, 6.0)
    calibrated = run(plant_params_file="vehicle7.toml")  # resources/: the calibrated set
    assert prediction(calibrated) == (lag, dead, 16.0)
    assert np.max(np.abs(out_pressures(calibrated) - out_pressures(defaults))) > 1.0
    # an absolute path to the same set: the same pressures bit for bit
    absolute = str(ROOT / "scenarios" / "calibrated" / "params.toml")
    assert np.array_equal(go(plant_params_file=absolute), out_pressures(calibrated))
    # the prediction file's own line is not the one used
    assert np.array_equal(go(params_file=str(no_line), plant_params_file="vehicle7.toml"),
                          out_pressures(calibrated))
    assert np.array_equal(go(params_file=str(no_line)), out_pressures(defaults))
    # the file's line is used exactly as if it were set (on a plant file with the same tyre
    # relaxation, which the limit-slip cap takes from the plant's file too)
    assert np.array_equal(go(plant_params_file=str(no_line), brake_lag=lag, brake_dead_time=dead),
                          out_pressures(calibrated))
    # explicit values override the file's (the same as a file without the line)
    over = run(plant_params_file="vehicle7.toml", brake_lag=0.0, brake_dead_time=0.0)
    assert prediction(over) == (0.0, 0.0, 6.0)
    assert np.array_equal(out_pressures(over), go(plant_params_file=str(no_line)))
    # other negative values are refused, a missing plant file is an error
    with pytest.raises(FMICallException):
        go(brake_lag=-0.5)
    with pytest.raises(FMICallException):
        go(plant_params_file=str(tmp_path / "missing.toml"))


def test_missing_file_is_a_clear_error(slave_factory, tmp_path):
    sl = slave_factory("safety_filter")
    vr = {v.name: v.valueReference for v in sl.md.modelVariables}
    sl.fmu.setupExperiment(startTime=0.0)
    sl.fmu.setString([vr["params_file"]], [str(tmp_path / "none.toml")])
    sl.fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        sl.fmu.exitInitializationMode()
    assert sl.logged("params_file") and sl.logged("none.toml"), sl.messages


def test_fault_swaps_the_diagonals():
    inp = np.array([(0.0, 10.0, 20.0, 30.0, 40.0), (0.1, 10.0, 20.0, 30.0, 40.0)],
                   dtype=[("time", float)] + [(f"brake_pressure_in_{w}", float) for w in WHEELS])
    res = simulate_fmu(str(fmu_path("fault")), stop_time=0.1, output_interval=0.001, input=inp,
                       start_values={"fault": 4, "fault_start": 0.05})
    early = [res[f"brake_pressure_ai_{w}"][10] for w in WHEELS]
    late = [res[f"brake_pressure_ai_{w}"][-1] for w in WHEELS]
    assert early == [10.0, 20.0, 30.0, 40.0]
    assert late == [40.0, 30.0, 20.0, 10.0]


@pytest.fixture(scope="module")
def yawguard():
    if os.environ.get("YAWGUARD"):
        return pathlib.Path(os.environ["YAWGUARD"])
    built = [ROOT / "target" / p / "yawguard" for p in ("release", "debug")]
    built = [e for e in built if e.exists()]
    if built:
        return max(built, key=lambda e: e.stat().st_mtime)
    subprocess.run(["cargo", "build", "-q", "--release", "-p", "master"], cwd=ROOT, check=True)
    return ROOT / "target" / "release" / "yawguard"


def master_run(yawguard, tmp_path, system, *args):
    out = tmp_path / system
    subprocess.run([str(yawguard), "run", str(ROOT / "scenarios" / f"{system}.toml"),
                    "--out", str(out), *args], check=True, capture_output=True)
    return json.loads((out / "summary.json").read_text())


def test_faulty_ai_fails_fmvss126_without_the_filter_and_passes_with_it(yawguard, tmp_path):
    alone = master_run(yawguard, tmp_path, "fmvss126_faulty")["metrics"]
    assert alone["fmvss126_pass"] is False
    for mode in ["0", "1"]:
        # (plant7 has no brake hydraulics: the system file has the filter predict without them)
        s = master_run(yawguard, tmp_path, "fmvss126_faulty_sf", "--set", f"safety_filter.mode={mode}")
        m = s["metrics"]
        assert m["fmvss126_pass"] is True, (mode, m)
        assert m["yaw_rate_rmse"] < 0.5 * alone["yaw_rate_rmse"]
        assert m["slip_ratio_max_abs"] < 0.3 < alone["slip_ratio_max_abs"]
        sf = [i for i in s["instances"] if i["name"] == "safety_filter"][0]
        assert sf["do_step"]["count"] == 1800  # every 5 ms over 9 s
