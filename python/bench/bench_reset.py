"""What fmi2Reset costs against a fresh instance, through FMPy's FMU2Slave (BENCHMARKS.md,
"fmi2Reset").

    .venv/bin/python python/bench/bench_reset.py [--dist dist] [--cycles 300] [--repeat 3]
        [FMU ...]   (default: policy reference safety_filter)

One **cycle** is what a parameter sweep does to get an instance ready for its next run; what
is timed ends with fmi2ExitInitializationMode (one fmi2DoStep and fmi2Terminate follow,
untimed, so the next cycle starts from a finished run):

- fresh: FMPy's FMU2Slave made and fmi2Instantiate, fmi2SetupExperiment, the parameters
  set, fmi2EnterInitializationMode, fmi2ExitInitializationMode (fmi2FreeInstance after the
  untimed part). FMU2Slave loads the library and binds its functions, and its
  freeInstance unloads it: "fresh" pays that, as a script that makes a new FMU2Slave per
  run does; "fresh, library loaded" makes one FMU2Slave and calls fmi2Instantiate and
  fmi2FreeInstance on it, which leaves the FMU's own cost of a new instance;
- reset: fmi2Reset on the one instance, then the same calls from fmi2SetupExperiment;
- reset, changed: as reset, with a parameter the FMU keeps something for changed at every
  cycle (reference: `vx0` alternating 20 / 21 m/s, so the start equilibrium is solved
  again; the others have no such parameter and skip this line).

Each cycle is timed alone (`time.perf_counter_ns`); a round is `--cycles` cycles, and the
line shows the median cycle of the best round (by median) and that round's fastest cycle,
in microseconds. The FMU is extracted once; the cost of FMPy's ctypes calls is in every
line alike.
"""

import argparse
import shutil
import statistics
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

ROOT = Path(__file__).resolve().parents[2]

# What each FMU gets set before initialisation (a plausible sweep point), and the parameter
# whose change the "reset, changed" line alternates (name, two values), if any.
SETUP = {
    "reference": ({"vx0": 20.0}, ("vx0", (20.0, 21.0))),
    "plant7": ({"vx0": 20.0}, None),
    "policy": ({"vx": 20.0}, None),
    "safety_filter": ({"vx": 20.0}, None),
}


def bench(path, cycles, repeat):
    md = read_model_description(str(path))
    unzip = extract(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    ident = md.coSimulation.modelIdentifier
    starts, vary = SETUP.get(ident, ({}, None))
    h = float(md.defaultExperiment.stepSize) if md.defaultExperiment else 0.001

    def slave():
        return FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident,
                         instanceName="bench")

    def ready(fmu, values):
        fmu.setupExperiment(startTime=0.0)
        for name, x in values.items():
            fmu.setReal([vr[name]], [x])
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()

    def finish(fmu):
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
        fmu.terminate()

    def fresh_round(loaded):
        kept = slave() if loaded else None
        out = []
        for _ in range(cycles):
            t0 = time.perf_counter_ns()
            fmu = kept or slave()
            fmu.instantiate()
            ready(fmu, starts)
            out.append(time.perf_counter_ns() - t0)
            finish(fmu)
            if loaded:
                fmu.fmi2FreeInstance(fmu.component)
            else:
                fmu.freeInstance()
        if kept is not None:
            kept.freeLibrary()
        return out

    def reset_round(changed):
        fmu = slave()
        fmu.instantiate()
        ready(fmu, starts)
        finish(fmu)
        out = []
        for k in range(cycles):
            values = dict(starts)
            if changed:
                values[vary[0]] = vary[1][(k + 1) % 2]
            t0 = time.perf_counter_ns()
            fmu.reset()
            ready(fmu, values)
            out.append(time.perf_counter_ns() - t0)
            finish(fmu)
        fmu.freeInstance()
        return out

    lines = [("fresh", lambda: fresh_round(False)),
             ("fresh, library loaded", lambda: fresh_round(True)),
             ("reset", lambda: reset_round(False))]
    if vary:
        lines.append((f"reset, {vary[0]} changed", lambda: reset_round(True)))
    for label, f in lines:
        rounds = [f() for _ in range(repeat)]
        best = min(rounds, key=statistics.median)
        print(f"{ident:14s} {label:22s} median {statistics.median(best) / 1e3:8.1f} us"
              f"   fastest {min(best) / 1e3:8.1f} us   ({cycles} cycles, best of {repeat})",
              flush=True)
    shutil.rmtree(unzip, ignore_errors=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("fmus", nargs="*", default=["policy", "reference", "safety_filter"])
    ap.add_argument("--dist", type=Path, default=ROOT / "dist")
    ap.add_argument("--cycles", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    for name in a.fmus:
        p = a.dist / f"{name}.fmu"
        if not p.exists():
            raise SystemExit(f"{p} is missing: run `cargo run --release -p packaging` first")
        bench(p, a.cycles, a.repeat)


if __name__ == "__main__":
    main()
