"""driver through FMPy: the FMVSS 126 sine-with-dwell profile and its markers, the J-turn
ramp, the target yaw rate of control::target, the ISO 3888-2 path follower closing the loop
over a kinematic bicycle stepped here, seeded free driving, replay of the shipped and of a
user CSV, and refused settings (the maneuver crate; REFERENCE-DATA.md "Maneuvers")."""

import math

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from conftest import fmu_path

DEG = math.pi / 180.0
F, DWELL = 0.7, 0.5


def starts():
    """The driver's Real start values (the vehicle numbers of its target are those of the
    dynamics defaults; read here, not retyped)."""
    md = read_model_description(str(fmu_path("driver")))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.type == "Real" and v.start is not None}


def sim(stop=4.0, vx=22.0, **start):
    inp = np.array([(0.0, vx), (stop, vx)], dtype=[("time", float), ("vx", float)])
    return simulate_fmu(str(fmu_path("driver")), stop_time=stop, output_interval=0.001,
                        input=inp, start_values=start)


def at(res, t):
    return float(np.interp(t, res["time"], res["steering_wheel_angle"]))


@pytest.mark.parametrize("direction", [1, -1])
def test_sine_with_dwell_profile_and_markers(direction):
    a, t0 = 120 * DEG, 1.0
    res = sim(maneuver=1, amplitude=a, direction=direction, start_time=t0)
    s = direction
    T = 1.0 / F
    assert at(res, 0.5) == 0.0
    assert at(res, t0 + 0.25 * T) == pytest.approx(s * a, abs=1e-5)
    assert at(res, t0 + 0.5 * T) == pytest.approx(0.0, abs=1e-2)
    for dt in (0.005, 0.2, 0.45):
        assert at(res, t0 + 0.75 * T + dt) == pytest.approx(-s * a, abs=1e-6)
    cos = t0 + T + DWELL
    assert at(res, cos + 0.01) == 0.0
    bos = t0 + math.asin(5 * DEG / a) / (2 * math.pi * F)
    assert res["bos_time"][-1] == pytest.approx(bos, abs=1e-12)
    assert res["cos_time"][-1] == pytest.approx(cos, abs=1e-12)
    active = res["maneuver_active"]
    assert not active[0] and active[np.searchsorted(res["time"], 2.0)]


def test_j_turn_ramp():
    res = sim(maneuver=3, amplitude=180 * DEG, direction=-1, start_time=0.5, jturn_rate=1000 * DEG)
    assert at(res, 0.5) == 0.0
    assert at(res, 0.59) == pytest.approx(-90 * DEG, abs=1e-9)
    assert at(res, 0.68) == pytest.approx(-180 * DEG, abs=1e-9)
    assert at(res, 3.0) == pytest.approx(-180 * DEG, abs=1e-12)
    assert res["cos_time"][-1] == pytest.approx(0.68, abs=1e-12)


def test_target_yaw_rate_is_the_single_track_steady_state():
    p = starts()
    res = sim(maneuver=1, amplitude=20 * DEG, lag_time_constant=0.0)
    vx = 22.0
    expect = vx * (res["steering_wheel_angle"] / p["steering_ratio"]) / (
        p["wheelbase"] + p["understeer_gradient"] * vx**2)
    assert np.allclose(res["yaw_rate_target"], expect, atol=1e-12)
    assert np.max(np.abs(expect)) > 0.05


def lanes_iso3888_2(b, x0):
    """REFERENCE-DATA.md: 12 m at 1.1b+0.25, gap 13.5, 11 m at b+1 starting 1 m beyond lane
    1's left edge, gap 12.5, 12 m at 3 m (right edge in line with lane 1's)."""
    w1 = 1.1 * b + 0.25
    l1 = (x0, x0 + 12.0, -w1 / 2, w1 / 2)
    l2 = (l1[1] + 13.5, l1[1] + 24.5, w1 / 2 + 1.0, w1 / 2 + 1.0 + b + 1.0)
    l3 = (l2[1] + 12.5, l2[1] + 24.5, -w1 / 2, -w1 / 2 + 3.0)
    return [l1, l2, l3]


def test_iso3888_2_path_follower_closes_the_loop_on_a_kinematic_bicycle(slave_factory):
    s = slave_factory("driver")
    fmu = s.fmu
    p = starts()
    v, L, ratio = 80 / 3.6, p["wheelbase"], p["steering_ratio"]
    fmu.setupExperiment(startTime=0.0)
    fmu.setInteger([s.vr["maneuver"]], [5])
    for k, val in {"wheelbase": L, "steering_ratio": ratio, "understeer_gradient": 0.0,
                   "vx": v}.items():
        s.set(k, val)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    x = y = psi = 0.0
    h = 0.001
    b, length = p["vehicle_width"], 4.5
    lanes = lanes_iso3888_2(b, p["dlc_start_x"])
    worst = math.inf
    for n in range(int(5.0 / h)):
        fmu.setReal([s.vr["x"], s.vr["y"], s.vr["yaw"], s.vr["vx"]], [x, y, psi, v])
        fmu.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
        swa = s.get("steering_wheel_angle")
        x += v * math.cos(psi) * h
        y += v * math.sin(psi) * h
        psi += v * math.tan(swa / ratio) / L * h
        for (xa, xb, ya, yb) in lanes:
            for px, py in ((0.5, 0.5), (0.5, -0.5), (-0.5, 0.5), (-0.5, -0.5)):
                cx = x + math.cos(psi) * px * length - math.sin(psi) * py * b
                cy = y + math.sin(psi) * px * length + math.cos(psi) * py * b
                if xa <= cx <= xb:
                    worst = min(worst, cy - ya, yb - cy)
    assert x > lanes[2][1], "did not reach the end of the course"
    assert worst > 0.0, f"body left a lane by {-worst:.3f} m"
    assert abs(s.get("path_lateral_error")) < 0.05


def test_free_driving_is_seeded_and_limited():
    a = sim(stop=9.0, maneuver=6, seed=3, free_max_amplitude=90 * DEG, free_max_rate=300 * DEG)
    b = sim(stop=9.0, maneuver=6, seed=3, free_max_amplitude=90 * DEG, free_max_rate=300 * DEG)
    c = sim(stop=9.0, maneuver=6, seed=4, free_max_amplitude=90 * DEG, free_max_rate=300 * DEG)
    swa = a["steering_wheel_angle"]
    assert np.array_equal(swa, b["steering_wheel_angle"])
    assert not np.array_equal(swa, c["steering_wheel_angle"])
    assert np.max(np.abs(swa)) <= 90 * DEG + 1e-12
    assert np.max(np.abs(np.diff(swa))) / 0.001 <= 300 * DEG * 1.001
    assert np.std(swa) > 5 * DEG


def test_replay_of_the_shipped_sample():
    import zipfile
    import io
    text = zipfile.ZipFile(fmu_path("driver")).read("resources/sample_steering.csv").decode()
    data = np.genfromtxt(io.StringIO(text), delimiter=",", names=True)
    res = sim(stop=5.0, maneuver=7)
    expect = np.interp(res["time"], data["time"], data["steering_wheel_angle"])
    assert np.allclose(res["steering_wheel_angle"], expect, atol=1e-12)
    assert np.max(np.abs(expect)) > 0.05


def test_replay_of_a_user_file(tmp_path):
    p = tmp_path / "trace.csv"
    p.write_text("time,steering_wheel_angle\n0,0\n1,0.5\n2,-0.5\n")
    res = sim(stop=3.0, maneuver=7, replay_file=str(p))
    assert at(res, 0.5) == pytest.approx(0.25, abs=1e-12)
    assert at(res, 1.5) == pytest.approx(0.0, abs=1e-12)
    assert at(res, 2.5) == pytest.approx(-0.5, abs=1e-12)


def test_bad_settings_are_refused_with_a_message(slave_factory, tmp_path):
    s = slave_factory("driver")
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.setInteger([s.vr["direction"]], [0])
    s.fmu.enterInitializationMode()
    with pytest.raises(Exception):
        s.fmu.exitInitializationMode()
    assert s.logged("direction")
    t = slave_factory("driver")
    t.fmu.setupExperiment(startTime=0.0)
    t.fmu.setInteger([t.vr["maneuver"]], [7])
    missing = str(tmp_path / "missing.csv")
    t.fmu.setString([t.vr["replay_file"]], [missing])
    t.fmu.enterInitializationMode()
    with pytest.raises(Exception):
        t.fmu.exitInitializationMode()
    assert t.logged("missing.csv")
