"""`python -m yawguard.fmpy_run` (the system file stepped by FMPy's FMU2Slave) against
`yawguard run` (the Rust master) on every system file under scenarios/: the same columns and,
on our FMUs, the same numbers to 1e-12 (they agree bit for bit). This proves whole systems
interoperable, not only single FMUs: connections with gain and offset, multi-rate instances,
parameters, CSV inputs, both schemes."""

import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv

from conftest import ROOT

SYSTEMS = sorted(p for p in (ROOT / "scenarios").rglob("*.toml") if "[[instance]]" in p.read_text())


@pytest.fixture(scope="module")
def master_bin():
    if os.environ.get("YAWGUARD"):
        return pathlib.Path(os.environ["YAWGUARD"])
    target = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    exe = target / "release" / "yawguard"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "master"], cwd=ROOT, check=True)
    return exe


def fmpy_run(system, out, *args):
    r = subprocess.run([sys.executable, "-m", "yawguard.fmpy_run", str(system), "--out", str(out),
                        *args], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return read_csv(str(out / "result.csv"))


def master_run(exe, system, out, *args):
    r = subprocess.run([str(exe), "run", str(system), "--out", str(out), *args],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return read_csv(str(out / "result.csv"))


def assert_same(ours, theirs, tol=1e-12):
    assert ours.dtype.names == theirs.dtype.names
    assert len(ours) == len(theirs)
    np.testing.assert_array_equal(ours["time"], theirs["time"])
    worst = max((np.max(np.abs(ours[n].astype(float) - theirs[n].astype(float))), n)
                for n in ours.dtype.names[1:])
    assert worst[0] <= tol, f"{worst[1]}: max difference {worst[0]}"


def test_every_system_file_is_found():
    names = {p.name for p in SYSTEMS}
    assert "fmvss126_policy.toml" in names and "target_from_csv.toml" in names
    assert "train.toml" not in names
    assert len(SYSTEMS) >= 20


@pytest.mark.parametrize("system", SYSTEMS, ids=[str(p.relative_to(ROOT / "scenarios")) for p in SYSTEMS])
def test_fmpy_run_equals_the_master(master_bin, system, tmp_path):
    ours = master_run(master_bin, system, tmp_path / "master")
    theirs = fmpy_run(system, tmp_path / "fmpy")
    assert len(theirs) > 1
    assert_same(ours, theirs)


def test_overrides_and_stop(master_bin, tmp_path):
    system = ROOT / "scenarios" / "jturn_baseline.toml"
    args = ["--stop", "2.5", "--set", "plant.mass=1400", "--set", "driver.amplitude=2.0"]
    ours = master_run(master_bin, system, tmp_path / "master", *args)
    theirs = fmpy_run(system, tmp_path / "fmpy", *args)
    assert theirs["time"][-1] == 2.5
    assert_same(ours, theirs)
    base = fmpy_run(system, tmp_path / "base", "--stop", "2.5")
    assert np.max(np.abs(base["plant.yaw_rate"] - theirs["plant.yaw_rate"])) > 1e-3


def test_start_value_override_as_the_master(master_bin, tmp_path):
    # the J-turn file steers to 180 deg; @start drops that setting so the driver FMU's start
    # value (100 deg) holds, in FMPy's run as in the master's
    system = ROOT / "scenarios" / "jturn_policy_sf.toml"
    args = ["--stop", "1.5", "--set", "driver.amplitude=@start"]
    ours = master_run(master_bin, system, tmp_path / "master", *args)
    theirs = fmpy_run(system, tmp_path / "fmpy", *args)
    assert_same(ours, theirs)
    base = fmpy_run(system, tmp_path / "base", "--stop", "1.5")
    swa = "driver.steering_wheel_angle"
    assert np.max(np.abs(base[swa])) == pytest.approx(np.pi, abs=1e-9)
    assert np.max(np.abs(theirs[swa])) == pytest.approx(np.radians(100.0), abs=1e-9)
    names = [n for n in base.dtype.names if n.startswith("safety_filter.brake_pressure_")]
    assert names
    assert max(np.max(np.abs(base[n] - theirs[n])) for n in names) > 1e-6


@pytest.mark.parametrize("scheme", ["jacobi", "gauss-seidel"])
def test_gain_offset_multirate_and_schemes(master_bin, tmp_path, scheme):
    # a system that exercises what the committed files do not: gain and offset on a
    # connection, the Jacobi scheme, a coarser recording, a slower baseline
    text = (ROOT / "scenarios" / "jturn_baseline_sf.toml").read_text()
    text = text.replace('fmu = "../dist/', f'fmu = "{ROOT}/dist/')
    text = text.replace('scheme = "gauss-seidel"', f'scheme = "{scheme}"\nrecord_every = 7')
    text = text.replace('to = "plant.steering_wheel_angle"',
                        'to = "plant.steering_wheel_angle"\ngain = 0.8\noffset = 0.01', 1)
    text = text.replace('name = "baseline"\n', 'name = "baseline"\nevery = 3\n', 1)
    text = text.replace('record = ["driver.*",', 'record = ["driver.*", "plant.steering_wheel_angle",')
    assert text.count("gain = 0.8") == 1 and "every = 3" in text
    system = tmp_path / "sys.toml"
    system.write_text(text)
    ours = master_run(master_bin, system, tmp_path / "master", "--stop", "3.0")
    theirs = fmpy_run(system, tmp_path / "fmpy", "--stop", "3.0")
    assert len(theirs) == 3000 // 7 + 2  # every 7th tick and the last
    assert_same(ours, theirs)
    # the gain and offset are applied (Jacobi: to the driver's output of one tick earlier)
    swa = theirs["driver.steering_wheel_angle"]
    plant = theirs["plant.steering_wheel_angle"]
    assert np.max(np.abs(swa)) > 1.0
    if scheme == "gauss-seidel":
        np.testing.assert_allclose(plant[1:], 0.8 * swa[1:] + 0.01, rtol=0, atol=1e-12)
    else:
        assert np.max(np.abs(plant[1:] - (0.8 * swa[1:] + 0.01))) < 0.05
