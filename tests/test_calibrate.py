"""`yawguard calibrate` on real traces of the reference FMU (a short run): the loss decreases,
the outputs have the documented layout, and the fitted file drops into `yawguard run --params`
(which refuses parameters the FMU does not have).

Needs dist/*.fmu and a release build of the master and learn (scripts/test.sh builds them)."""

import json
import os
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
DIST = ROOT / "dist"
RELEASE = ROOT / "target" / "release"


@pytest.fixture(scope="module")
def yawguard():
    exe = pathlib.Path(os.environ.get("YAWGUARD", RELEASE / "yawguard"))
    learn = exe.parent / "yawguard-learn"
    if not exe.exists() or not learn.exists():
        subprocess.run(
            ["cargo", "build", "--release", "-q", "-p", "master", "-p", "learn"], cwd=ROOT, check=True
        )
    return exe


@pytest.fixture(scope="module")
def run(yawguard, tmp_path_factory):
    for f in ("reference", "driver", "plant7"):
        if not (DIST / f"{f}.fmu").exists():
            pytest.fail(f"dist/{f}.fmu is missing: run `cargo run --release -p packaging` first")
    tmp = tmp_path_factory.mktemp("calibrate")
    traces = tmp / "traces"
    only = ["fmvss126_090deg_left", "dlc_iso3888_2_60kmh", "free_60kmh"]
    subprocess.run(
        [str(yawguard), "traces", "--out", str(traces), "--reference", str(DIST / "reference.fmu"),
         "--driver", str(DIST / "driver.fmu")] + [a for n in only for a in ("--only", n)],
        check=True, capture_output=True,
    )
    config = tmp / "calib.toml"
    config.write_text(
        "window = 200\nstride = 200\nbatch = 8\nholdout = 0.15\nlr = 0.03\n"
        "[[stage]]\nname = \"steering and tyre\"\nepochs = 6\ngroups = [\"steering\"]\n"
        "params = [\"pky1\", \"pdy1\", \"lambda_ky\", \"yaw_inertia\", \"cg_height\"]\n"
    )
    out = tmp / "out"
    r = subprocess.run(
        [str(yawguard), "calibrate", "--traces", str(traces), "--out", str(out), "--config",
         str(config), "--seed", "1", "--threads", "2", "--no-progress"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    return out, json.loads((out / "report.json").read_text())


def test_loss_decreases_on_real_traces(run):
    _, rep = run
    assert rep["epochs"] == 6 and len(rep["train_loss"]) == 6
    obj = rep["objective"]
    # the full-batch objective over every training window, start guess vs fitted set
    assert obj["train_fitted"] < 0.95 * obj["train_start"], obj
    assert obj["heldout_fitted"] <= obj["heldout_start"], obj
    assert obj["heldout_fitted"] == min([rep["heldout_start"]] + rep["heldout_loss"])


def test_outputs_have_the_documented_layout(run):
    out, rep = run
    for f in ["params.toml", "report.json", "loss.png", "validation_free_60kmh.png"]:
        assert (out / f).exists(), f
    assert (out / "loss.png").read_bytes()[1:4] == b"PNG"
    for key in ["wall_time_s", "epochs", "train_loss", "validation", "parameters"]:
        assert key in rep
    sig = rep["validation"]["free_60kmh"]
    assert {"yaw_rate_deg_s", "vx_m_s", "vy_m_s", "beta_deg", "ax_m_s2", "ay_m_s2",
            "wheel_speed_rr_rad_s"} <= set(sig)
    p = rep["parameters"]["pky1"]
    assert p["free"] and p["min"] <= p["fitted"] <= p["max"] and p["fitted"] != p["start"]
    assert not rep["parameters"]["mass"]["free"]
    assert rep["parameters"]["mass"]["fitted"] == rep["parameters"]["mass"]["start"]
    text = (out / "params.toml").read_text()
    assert "format_version = 1" in text and "pky1 = " in text


def test_fitted_file_drops_into_yawguard_run(run, yawguard, tmp_path):
    out, rep = run
    system = ROOT / "scenarios" / "fmvss126_baseline.toml"
    r = subprocess.run(
        [str(yawguard), "run", str(system), "--out", str(tmp_path / "a"), "--stop", "0.5",
         "--params", f"plant={out / 'params.toml'}"],
        capture_output=True, text=True,
    )
    assert r.returncode == 0, r.stderr
    # the reference plant has other parameters: refused, naming one
    r = subprocess.run(
        [str(yawguard), "run", str(system), "--out", str(tmp_path / "b"), "--stop", "0.5",
         "--fmu", f"plant={DIST / 'reference.fmu'}", "--params", f"plant={out / 'params.toml'}"],
        capture_output=True, text=True,
    )
    assert r.returncode != 0
    assert "--set plant." in r.stderr and "has no variable" in r.stderr, r.stderr


def test_params_file_values_reach_the_plant(yawguard, tmp_path):
    system = ROOT / "scenarios" / "fmvss126_baseline.toml"
    slow = tmp_path / "slow_steering.toml"
    slow.write_text('format_version = 1\nvehicle = "test"\n[steering]\nsteering_ratio = 30.0\n')
    results = []
    for name, extra in [("plain", []), ("params", ["--params", f"plant={slow}"])]:
        r = subprocess.run(
            [str(yawguard), "run", str(system), "--out", str(tmp_path / name), "--stop", "3"] + extra,
            capture_output=True, text=True,
        )
        assert r.returncode == 0, r.stderr
        results.append((tmp_path / name / "result.csv").read_text())
    assert results[0] != results[1]
    bad = tmp_path / "bad.toml"
    bad.write_text('format_version = 1\nvehicle = "test"\n[steering]\nsteering_ratio = 99.0\n')
    r = subprocess.run(
        [str(yawguard), "run", str(system), "--out", str(tmp_path / "bad"), "--params", f"plant={bad}"],
        capture_output=True, text=True,
    )
    assert r.returncode != 0 and "steering_ratio" in r.stderr and "bounds" in r.stderr, r.stderr
