"""Throughput of yawguard.YawVectorEnv against a pure-Python loop over FMPy's FMU2Slave of
plant7 (BENCHMARKS.md, issue 15).

    .venv/bin/python python/bench/bench_env.py [--envs 1024] [--seconds 5] [--repeat 3]
        [--decision-steps 10,1] [--fmu dist/plant7.fmu | --no-fmpy]

One **env step** = one decision: the four pressures set once and held for k plant steps of
1 ms (k = `decision_steps`; the config's k is 10). Measured for k = 10 and k = 1:

- `YawVectorEnv.step` from Python, N environments (SAME_STEP autoreset), fixed actions: env
  steps/s = N * calls / wall time (what a gymnasium trainer gets, numpy in and out);
- `EnvCore.run_fixed` (the same environments stepped in Rust without returning to Python
  between steps): the environment's own rate, for the cost of the Python crossing;
- FMPy: one plant7 instance, per env step setReal(5 inputs), k x doStep(1 ms), getReal(the
  15 observation signals the env returns: 14 plant outputs + the driver's target, here the
  plant's yaw rate stands in): what a pure-Python loop over FMUs pays per env step. It has no
  driver, target or reward, so it does less work than one env step.

Prints one line per measurement (best and median of `--repeat` rounds) and the ratios.
"""

import argparse
import os
import shutil
import statistics
import time
from pathlib import Path

import numpy as np

import yawguard

ROOT = Path(__file__).resolve().parents[2]


def bench_vector(n, k, seconds, repeat):
    env = yawguard.YawVectorEnv(num_envs=n, scenario="fmvss126", decision_steps=k)
    env.reset(seed=1)
    act = np.zeros((n, 4))
    act[1::2, 3] = 10.0  # half the cars brake one wheel a little, as bench-env does
    py_rates, rust_rates, cpu_rates = [], [], []
    for _ in range(repeat):
        calls, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            for _ in range(20):
                env.step(act)
            calls += 20
        py_rates.append(n * calls / (time.perf_counter() - t0))
        cpu_rates.append(n * calls / (time.process_time() - c0))
        steps = max(1, int(py_rates[-1] * seconds / n))
        t0 = time.perf_counter()
        plant_steps = env.core.run_fixed(act, steps)
        rust_rates.append(plant_steps / k / (time.perf_counter() - t0))
    return py_rates, rust_rates, cpu_rates


def bench_fmpy(fmu, k, seconds, repeat):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(fmu))
    d = extract(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="plant")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.exitInitializationMode()
    inputs = [vr[n] for n in ("steering_wheel_angle", "brake_pressure_fl", "brake_pressure_fr",
                              "brake_pressure_rl", "brake_pressure_rr")]
    obs = [vr[o["name"]] for o in yawguard.OBSERVATION if o["name"] in vr]
    obs += [vr["yaw_rate"]] * (15 - len(obs))
    h = 1e-3
    rates = []
    n = 0
    for _ in range(repeat):
        steps, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for _ in range(100):
                s.setReal(inputs, [0.01, 0.0, 0.0, 0.0, 10.0])
                for _ in range(k):
                    s.doStep(currentCommunicationPoint=n * h, communicationStepSize=h)
                    n += 1
                s.getReal(obs)
            steps += 100
        rates.append(steps / (time.perf_counter() - t0))
    s.terminate()
    s.freeInstance()
    shutil.rmtree(d, ignore_errors=True)
    return rates


def fmt(rates):
    return f"best {max(rates) / 1e6:.3f} M/s, median {statistics.median(rates) / 1e6:.3f} M/s"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--envs", type=int, default=1024)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--decision-steps", default="10,1",
                    help="action periods k to measure, comma-separated")
    ap.add_argument("--fmu", default=str(ROOT / "dist" / "plant7.fmu"),
                    help="the plant7 FMU of the FMPy loop")
    ap.add_argument("--no-fmpy", action="store_true", help="skip the FMPy loop")
    a = ap.parse_args()
    for k in (int(x) for x in a.decision_steps.split(",")):
        py, rust, cpu = bench_vector(a.envs, k, a.seconds, a.repeat)
        print(f"k = {k}: YawVectorEnv({a.envs}).step from Python: {fmt(py)} env steps "
              f"({max(py) * k / 1e6:.2f} M plant steps/s)")
        print(f"k = {k}: YawVectorEnv per CPU second (all threads of the process): {fmt(cpu)} "
              f"env steps; x{os.cpu_count()} cores = {max(cpu) * os.cpu_count() / 1e6:.2f} M/s "
              f"on free cores")
        print(f"k = {k}: EnvCore.run_fixed (no Python between steps): {fmt(rust)} env steps")
        if a.no_fmpy:
            continue
        fm = bench_fmpy(a.fmu, k, a.seconds / 2, a.repeat)
        print(f"k = {k}: FMPy FMU2Slave loop over plant7: {fmt(fm)} env steps "
              f"({max(fm) * k / 1e6:.4f} M plant steps/s)")
        print(f"k = {k}: ratio YawVectorEnv / FMPy loop: {max(py) / max(fm):.0f}x (best), "
              f"{statistics.median(py) / statistics.median(fm):.0f}x (median)")


if __name__ == "__main__":
    main()
