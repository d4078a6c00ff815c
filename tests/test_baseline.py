"""baseline through FMPy: one-sided braking on the right wheel for each sign of over- and
understeer, the moment-to-pressure chain p = 2M/track R_w / K_b with the car's numbers of
the FMU's vehicle model (the defaults: plant7's start values; or a parameter file), the dead
band, the speed gate, and the pressure and pressure-rate limits (control::baseline;
REFERENCE-DATA.md "Baseline ESC", "Brakes")."""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from conftest import fmu_path

WHEELS = ["fl", "fr", "rl", "rr"]
CAR = ["yaw_inertia", "track_front", "track_rear", "wheel_radius", "brake_gain_front",
       "brake_gain_rear"]


def car_numbers(slave_factory, vehicle_file=None):
    """The car the baseline FMU uses (its calculated parameters after initialisation)."""
    s = slave_factory("baseline")
    s.fmu.setupExperiment(startTime=0.0)
    if vehicle_file is not None:
        s.fmu.setString([s.vr["vehicle_file"]], [str(vehicle_file)])
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    return {n: s.get(n) for n in CAR}


def plant7_starts():
    md = read_model_description(str(fmu_path("plant7")))
    return {v.name: float(v.start) for v in md.modelVariables if v.name in CAR}


def run(r, r_des, vx=22.0, stop=0.5, **start):
    inp = np.array(
        [(0.0, r, r_des, vx, vx * r), (stop, r, r_des, vx, vx * r)],
        dtype=[("time", float), ("yaw_rate", float), ("yaw_rate_target", float),
               ("vx", float), ("ay", float)],
    )
    return simulate_fmu(str(fmu_path("baseline")), stop_time=stop, output_interval=0.001,
                        input=inp, start_values=start)


def pressures(res, i=-1):
    return np.array([res[f"brake_pressure_ai_{w}"][i] for w in WHEELS])


@pytest.mark.parametrize(
    "r,r_des,wheel,moment_sign,mode",
    [
        (0.5, 0.3, 1, -1, 1),     # oversteer to the left: outer (right) front, right yaw moment
        (-0.5, -0.3, 0, +1, 1),   # oversteer to the right: outer (left) front
        (0.2, 0.4, 2, +1, 2),     # understeer to the left: inner (left) rear, left yaw moment
        (-0.2, -0.4, 3, -1, 2),   # understeer to the right: inner (right) rear
    ],
)
def test_brakes_one_wheel_in_the_right_direction(r, r_des, wheel, moment_sign, mode):
    res = run(r, r_des)
    p = pressures(res)
    assert p[wheel] > 0.0
    assert all(p[i] == 0.0 for i in range(4) if i != wheel), p
    assert np.sign(res["yaw_moment_demand"][-1]) == moment_sign
    assert res["intervention"][-1] == mode


def test_the_default_car_is_plant7s(slave_factory):
    # One source of truth: the baseline's car is the vehicle plant7 starts with.
    assert car_numbers(slave_factory) == plant7_starts()


def test_moment_to_pressure_chain(slave_factory):
    car = car_numbers(slave_factory)
    kp, db = 15000.0, 0.035
    res = run(0.5, 0.3, ki=0.0, derivative_time=0.0, feedforward_gain=0.0, kp=kp, dead_band=db)
    m = kp * (0.2 - db)
    assert res["yaw_moment_demand"][-1] == pytest.approx(-m, rel=1e-9)
    expect = 2.0 * m / car["track_front"] * car["wheel_radius"] / car["brake_gain_front"]
    assert res["brake_pressure_ai_fr"][-1] == pytest.approx(expect, rel=1e-9)
    # The rear axle uses its own track and gain.
    res = run(0.2, 0.4, ki=0.0, derivative_time=0.0, feedforward_gain=0.0, kp=kp, dead_band=db)
    expect = 2.0 * kp * (0.2 - db) / car["track_rear"] * car["wheel_radius"] / car["brake_gain_rear"]
    assert res["brake_pressure_ai_rl"][-1] == pytest.approx(expect, rel=1e-9)


def test_a_parameter_file_replaces_the_car(slave_factory, tmp_path):
    # A Vehicle7 parameter file (dynamics::param_file) that doubles the rear brake gain and
    # changes the rear track: the baseline reads them, the rest stays the default.
    base = plant7_starts()
    f = tmp_path / "car.toml"
    f.write_text(
        'format_version = 1\nvehicle = "test car"\n'
        f"[chassis]\ntrack_rear = 1.5\n[wheel_brake]\nbrake_gain_rear = {2 * base['brake_gain_rear']!r}\n"
    )
    car = car_numbers(slave_factory, f)
    assert car == {**base, "track_rear": 1.5, "brake_gain_rear": 2 * base["brake_gain_rear"]}
    default = run(0.2, 0.4, ki=0.0, derivative_time=0.0, feedforward_gain=0.0)
    other = run(0.2, 0.4, ki=0.0, derivative_time=0.0, feedforward_gain=0.0, vehicle_file=str(f))
    ratio = default["brake_pressure_ai_rl"][-1] / other["brake_pressure_ai_rl"][-1]
    assert ratio == pytest.approx(2.0 * 1.5 / base["track_rear"], rel=1e-9)


def test_a_bad_vehicle_file_is_refused_by_name(slave_factory, tmp_path):
    s = slave_factory("baseline")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setString([s.vr["vehicle_file"]], [str(tmp_path / "missing.toml")])
    with pytest.raises(Exception):
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
    assert s.logged("vehicle_file") and s.logged("missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text('format_version = 1\nvehicle = "x"\n[wheel_brake]\nbrake_gain_rear = -3.0\n')
    s = slave_factory("baseline")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setString([s.vr["vehicle_file"]], [str(bad)])
    with pytest.raises(Exception):
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
    assert s.logged("brake_gain_rear")


def test_dead_band_and_speed_gate():
    assert np.all(pressures(run(0.30, 0.32)) == 0.0)
    assert np.all(pressures(run(0.5, 0.1, vx=3.0)) == 0.0)


def test_pressure_and_rate_limits():
    res = run(3.0, 0.0, stop=1.0)
    fr = res["brake_pressure_ai_fr"]
    assert np.max(np.diff(fr)) <= 1000.0 * 0.001 + 1e-9  # rise rate 1000 bar/s
    assert fr[-1] == 200.0
    assert np.max(fr) <= 200.0
    res = run(3.0, 0.0, stop=1.0, max_pressure=80.0, pressure_rise_rate=400.0)
    fr = res["brake_pressure_ai_fr"]
    assert fr[-1] == 80.0
    assert np.max(np.diff(fr)) <= 400.0 * 0.001 + 1e-9


def test_starts_at_rest(slave_factory):
    s = slave_factory("baseline")
    s.start()
    assert [s.get(f"brake_pressure_ai_{w}") for w in WHEELS] == [0.0] * 4


def closed_loop_rmse(slave_factory, controlled, amplitude_deg=100.0, stop=6.0):
    """driver -> plant7 (<- baseline) at 1 ms through FMPy; yaw-rate RMSE [deg/s] between
    target and actual from 1 s (the sine starts at 1 s) to the end."""
    d, p, b = (slave_factory(n) for n in ("driver", "plant7", "baseline"))
    for s in (d, p, b):
        s.fmu.setupExperiment(startTime=0.0)
    d.fmu.setInteger([d.vr["maneuver"]], [1])
    d.set("amplitude", amplitude_deg * np.pi / 180.0)
    d.set("vx", 80 / 3.6)
    for s in (d, p, b):
        s.fmu.enterInitializationMode()
        s.fmu.exitInitializationMode()
    h, err = 0.001, []
    for n in range(int(round(stop / h))):
        out = {k: p.get(k) for k in ("x", "y", "yaw", "vx", "yaw_rate", "ay")}
        for k in ("x", "y", "yaw", "vx"):
            d.set(k, out[k])
        target = d.get("yaw_rate_target")
        p.set("steering_wheel_angle", d.get("steering_wheel_angle"))
        if controlled:
            for k in ("yaw_rate", "vx", "ay"):
                b.set(k, out[k])
            b.set("yaw_rate_target", target)
            for w in WHEELS:
                p.set(f"brake_pressure_{w}", b.get(f"brake_pressure_ai_{w}"))
        if n * h >= 1.0:
            err.append(target - out["yaw_rate"])
        for s in (d, p, b):
            s.fmu.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
    return float(np.sqrt(np.mean(np.square(err)))) * 180.0 / np.pi


def test_baseline_lowers_yaw_rate_rmse_on_fmvss126_with_plant7(slave_factory):
    open_loop = closed_loop_rmse(slave_factory, controlled=False)
    closed = closed_loop_rmse(slave_factory, controlled=True)
    assert closed < 0.5 * open_loop, (open_loop, closed)
