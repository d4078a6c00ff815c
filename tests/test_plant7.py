"""plant7 through FMPy: a 9 s sine steer at 80 km/h against the linear single-track model
built from the FMU's own calculated cornering stiffnesses; braking physics; parameters by
name; refusal of bad parameters."""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi1 import FMICallException

from conftest import fmu_path

G = 9.80665
H = 0.001


def starts(md):
    return {v.name: float(v.start) for v in md.modelVariables if v.start is not None}


def steer_signal(amp_deg, freq, stop=9.0, t0=1.0):
    t = np.arange(0.0, stop + H / 2, H)
    swa = np.where(t > t0, math.radians(amp_deg) * np.sin(2 * math.pi * freq * (t - t0)), 0.0)
    return np.array(list(zip(t, swa)), dtype=[("time", float), ("steering_wheel_angle", float)])


def bicycle(p, cf, cr, vx, swa, h=H):
    """Linear single-track model (Rajamani 2.3): states vy, r; inputs delta(t) and the
    plant's own vx(t); integrated with RK4 at 1 ms, inputs held over each step."""
    m, iz, lf, lr = p["mass"], p["yaw_inertia"], p["lf"], p["lr"]
    vy = r = 0.0
    out = [0.0]
    for k in range(len(swa) - 1):
        d, u = swa[k] / p["steering_ratio"], vx[k]

        def f(vy, r):
            af = d - (vy + lf * r) / u
            ar = -(vy - lr * r) / u
            fyf, fyr = cf * af, cr * ar
            return (fyf + fyr) / m - u * r, (lf * fyf - lr * fyr) / iz

        k1 = f(vy, r)
        k2 = f(vy + h / 2 * k1[0], r + h / 2 * k1[1])
        k3 = f(vy + h / 2 * k2[0], r + h / 2 * k2[1])
        k4 = f(vy + h * k3[0], r + h * k3[1])
        vy += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        r += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        out.append(r)
    return np.array(out)


@pytest.fixture(scope="module")
def sine_run():
    path = str(fmu_path("plant7"))
    sig = steer_signal(10.0, 0.7)
    res = simulate_fmu(
        path,
        stop_time=9.0,
        output_interval=H,
        input=sig,
        start_values={"vx0": 80 / 3.6},
        output=None,
    )
    return sig, res


def test_sine_steer_outputs_are_finite(sine_run):
    _, res = sine_run
    assert len(res) == 9001
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), name


def test_sine_steer_yaw_response_in_single_track_range(sine_run, slave_factory):
    """10 deg steering-wheel amplitude at 0.7 Hz, 80 km/h: about 0.2 g, the linear range.
    The 7-DOF yaw rate must follow the linear single-track model with the same cornering
    stiffnesses: peak yaw rate within 10 %, RMS difference below 10 % of the peak."""
    sig, res = sine_run
    s = slave_factory("plant7")
    s.start({"vx0": 80 / 3.6})
    p = starts(s.md)
    cf, cr = s.get("cornering_stiffness_front"), s.get("cornering_stiffness_rear")
    r_lin = bicycle(p, cf, cr, res["vx"], sig["steering_wheel_angle"])
    r = res["yaw_rate"]
    assert np.max(np.abs(res["ay"])) < 0.3 * G
    peak_lin, peak = np.max(np.abs(r_lin)), np.max(np.abs(r))
    assert 0.05 < peak_lin < 0.2  # rad/s: the range the single-track model predicts
    assert abs(peak - peak_lin) / peak_lin < 0.10, (peak, peak_lin)
    rms = math.sqrt(np.mean((r - r_lin) ** 2))
    assert rms / peak_lin < 0.10, rms


def test_initial_speed_is_vx0(slave_factory):
    s = slave_factory("plant7")
    s.start({"vx0": 15.0})
    assert s.get("vx") == 15.0
    radius = starts(s.md)["wheel_radius"]
    assert abs(s.get("wheel_speed_fl") - 15.0 / radius) < 1e-12


def test_straight_braking_within_friction_and_wheels_never_backwards(slave_factory):
    """Hard braking from 90 km/h on road friction scale mu: each tyre's |Fx| stays within
    its Magic Formula peak mu*lambda_mux*(PDX1 + PDX2 dfz)*Fz (Pacejka 2006, 4.3.2), the
    deceleration within the largest of those coefficients times g plus drag and rolling
    resistance, and no wheel turns backwards."""
    p = starts(slave_factory("plant7").md)
    t = np.array([0.0, 0.5, 0.5001, 6.0])
    pr = [0.0, 0.0, 120.0, 120.0]
    sig = np.array(
        [(tt, pp, pp, pp * 0.6, pp * 0.6) for tt, pp in zip(t, pr)],
        dtype=[("time", float)] + [(f"brake_pressure_{w}", float) for w in ("fl", "fr", "rl", "rr")],
    )
    for mu in (1.0, 0.4):
        res = simulate_fmu(
            str(fmu_path("plant7")),
            stop_time=6.0,
            output_interval=H,
            input=sig,
            start_values={"vx0": 25.0, "mu": mu},
        )
        peak_coeff = []
        for w in ("fl", "fr", "rl", "rr"):
            fz = res[f"fz_{w}"]
            dfz = (fz - p["tyre_fz0"]) / p["tyre_fz0"]
            coeff = mu * p["lambda_mux"] * (p["pdx1"] + p["pdx2"] * dfz)
            assert np.all(np.abs(res[f"tyre_fx_{w}"]) <= coeff * fz * (1 + 1e-9) + 1e-6), w
            assert np.min(res[f"wheel_speed_{w}"]) >= -1e-6, w
            peak_coeff.append(np.max(coeff))
        drag = 0.5 * p["air_density"] * p["frontal_area"] * p["drag_coefficient"] * 25.0**2
        bound = max(peak_coeff) * G + drag / p["mass"] + p["rolling_resistance"] * G
        ax = res["ax"]
        assert np.min(ax) >= -bound * (1 + 1e-6), (mu, np.min(ax), bound)
        assert np.min(ax[600:1500]) < -0.5 * mu * G  # it does brake hard
        assert res["vx"][-1] < 25.0


def test_parameters_settable_by_name_change_the_response(slave_factory):
    heavy = simulate_fmu(
        str(fmu_path("plant7")),
        stop_time=3.0,
        output_interval=H,
        input=steer_signal(10.0, 0.7, stop=3.0),
        start_values={"vx0": 20.0, "yaw_inertia": 3000.0},
    )
    light = simulate_fmu(
        str(fmu_path("plant7")),
        stop_time=3.0,
        output_interval=H,
        input=steer_signal(10.0, 0.7, stop=3.0),
        start_values={"vx0": 20.0},
    )
    assert np.max(np.abs(heavy["yaw_rate"] - light["yaw_rate"])) > 1e-3


def test_out_of_range_parameter_refused(slave_factory):
    s = slave_factory("plant7")
    with pytest.raises(FMICallException):
        s.set("mass", -5.0)
    assert s.logged("'mass' refused: outside")
    with pytest.raises(FMICallException):
        s.set("brake_pressure_fl", 500.0)
    assert s.logged("'brake_pressure_fl' refused: outside [0, 200] bar")



@pytest.mark.parametrize("lag, dead", [(0.03, 0.04), (0.02, 0.0125)])
def test_brake_line_step_response(lag, dead):
    """With brake_lag and brake_dead_time set, the pressure at the wheel follows a command
    step at t0 as 1 - exp(-(t - t0 - Td) / tau) (dynamics::brake: exact for held commands,
    fractional dead times too) and the wheel is braked only once pressure arrives; by default
    (both 0) the pressure at the wheel is the command."""
    t0, p0 = 0.2, 100.0
    sig = np.array(
        [(0.0, 0.0), (t0, 0.0), (t0, p0), (1.0, p0)],
        dtype=[("time", float), ("brake_pressure_fl", float)],
    )

    def run(start):
        return simulate_fmu(
            str(fmu_path("plant7")), stop_time=1.0, output_interval=H, input=sig,
            start_values={"vx0": 20.0, **start},
        )

    res, off = run({"brake_lag": lag, "brake_dead_time": dead}), run({})
    tt = res["time"]
    want = np.where(tt > t0 + dead, p0 * (1.0 - np.exp(-(tt - t0 - dead) / lag)), 0.0)
    got = res["brake_pressure_actual_fl"]
    assert np.max(np.abs(got - want)) < 1e-9 * p0, np.max(np.abs(got - want))
    assert np.all(res["brake_pressure_actual_fr"] == 0.0)
    k0, k1 = int(round(t0 / H)), int(round((t0 + dead) / H))
    on = off["brake_pressure_actual_fl"]  # the command, from the step after t0 on
    assert np.allclose(on[k0 + 1 :], p0, rtol=1e-12) and np.all(on[: k0 + 1] == 0.0)
    w_res, w_off = res["wheel_speed_fl"], off["wheel_speed_fl"]
    assert abs(w_res[k1] - w_res[k0]) < 0.06  # coasting (drag, rolling resistance) until the pressure arrives
    assert w_off[k0] - w_off[k1] > 0.1  # without the line the wheel slows at once


def test_tyre_relaxation_lags_the_side_force():
    """With relaxation_length_front/_rear set, a steering step at 20 m/s builds up lateral
    acceleration later than the quasi-static default (the front tyres' sigma / v = 25 ms) and
    ends in the same steady corner; by default (both 0) the plant is the quasi-static one."""
    t0 = 0.2
    sig = np.array(
        [(0.0, 0.0), (t0, 0.0), (t0, math.radians(30.0)), (3.0, math.radians(30.0))],
        dtype=[("time", float), ("steering_wheel_angle", float)],
    )

    def run(start):
        return simulate_fmu(
            str(fmu_path("plant7")), stop_time=3.0, output_interval=H, input=sig,
            start_values={"vx0": 20.0, **start},
        )

    lag = run({"relaxation_length_front": 0.5, "relaxation_length_rear": 0.4})
    off = run({})
    k = int(round((t0 + 0.01) / H)) + 1  # 10 ms after the step
    assert lag["ay"][k] < 0.7 * off["ay"][k], (lag["ay"][k], off["ay"][k])
    assert off["ay"][k] > 0.5
    assert abs(lag["yaw_rate"][-1] - off["yaw_rate"][-1]) < 1e-3 * abs(off["yaw_rate"][-1])
