"""Runs a yawguard system file with FMPy instead of the Rust master:

    python -m yawguard.fmpy_run SYSTEM.toml --out DIR [--stop T] [--set inst.var=value ...]

(``--set inst.var=@start`` drops the file's setting of the variable: the FMU's start value holds.)

Every FMU the file names is stepped through FMPy's ``FMU2Slave`` with the master's semantics
(master/src/system.rs, master/src/sim/), so that ``DIR/result.csv`` has the columns of
``yawguard run``'s result.csv and, on our FMUs, the same numbers:

- time grid: t_n = start + n h from the integer n (h = ``step``, default 1 ms); the run
  ends at tick n_stop = (stop - start) / h;
- instances step every ``every`` ticks (multi-rate), from t_n to t_min(n+every, n_stop);
  between their steps their outputs hold;
- ``scheme = "gauss-seidel"`` (default): in ``order`` (default: as listed) each instance
  sets its inputs from the latest values (what the instances before it produced this tick),
  steps, and its outputs are read; ``"jacobi"``: every stepping instance's inputs from the
  values at t_n, then every step, then every output;
- connections: to = gain * from + offset (Real), Integer inputs rounded half away from
  zero, Boolean inputs != 0; ``[[input]]`` CSV columns interpolated as the master does
  (linear, or hold for Integer, Boolean and discrete targets or ``interpolation = "hold"``);
- initialisation: per instance setupExperiment(start, stop), ``parameters`` then ``start``
  values (then ``--set``), enterInitializationMode; outputs read; in order inputs set and
  outputs read; exitInitializationMode; outputs read: the row at t0;
- recorded: ``record`` patterns (``*`` and ``?`` over ``instance.variable``, every
  non-String variable that matches, each once, in pattern order; default every non-String
  output), a row every ``record_every`` ticks and at the last; a variable's value is the one
  read after its instance's last step;
- an fmi2Discard from doStep ends the run cleanly there (the rows so far are kept).

Metrics, MCAP and summary.json are the master's business; this writes result.csv only.
"""

from __future__ import annotations

import argparse
import csv
import math
import shutil
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave


#: The ``--set`` value that drops a variable's setting so the FMU's start value holds (as the
#: master's ``@start``).
START_VALUE = "@start"


class SystemError_(Exception):
    """A system file the run cannot use (the message names the key)."""


def _glob(pattern: str, text: str) -> bool:
    """The master's glob (util::glob_match): `*` any run, `?` one character, else literal."""
    p, t = pattern, text
    pi = ti = 0
    star, mark = None, 0
    while ti < len(t):
        if pi < len(p) and (p[pi] == "?" or p[pi] == t[ti]):
            pi += 1
            ti += 1
        elif pi < len(p) and p[pi] == "*":
            star, mark = pi, ti
            pi += 1
        elif star is not None:
            pi = star + 1
            mark += 1
            ti = mark
        else:
            return False
    while pi < len(p) and p[pi] == "*":
        pi += 1
    return pi == len(p)


def _round_half_away(v: float) -> int:
    """f64::round: halves away from zero (Python's round() rounds them to even)."""
    return int(math.copysign(math.floor(abs(v) + 0.5), v))


def _isclose(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= 1e-9 * max(abs(a), abs(b))


class Table:
    """A CSV input (header row with ``time`` first; ``#`` comments, blank lines, spaces and
    true/false allowed), evaluated as master/src/input.rs does (FMPy's Input rules)."""

    def __init__(self, path: Path):
        rows = []
        with open(path, newline="") as f:
            for row in csv.reader(f):
                cells = [c.strip() for c in row]
                if not cells or (len(cells) <= 1 and cells[0] == "") or cells[0].startswith("#"):
                    continue
                rows.append(cells)
        if not rows or rows[0][0] != "time":
            raise SystemError_(f"{path}: the first column must be 'time'")
        self.names = rows[0][1:]

        def num(s):
            lo = s.lower()
            return 1.0 if lo == "true" else 0.0 if lo == "false" else float(s)

        data = [[num(c) for c in r] for r in rows[1:]]
        self.time = [r[0] for r in data]
        self.columns = [[r[c + 1] for r in data] for c in range(len(self.names))]

    def value(self, c: int, time: float, hold: bool) -> float:
        t, col = self.time, self.columns[c]
        if len(t) < 2:
            return col[0]
        i0 = next((i for i, x in enumerate(t) if not x < time), len(t))
        if i0 == 0:
            return col[0]
        if i0 == len(t):
            return col[-1]
        if hold:
            i = i0 - 1
            while i + 1 < len(t) and (t[i + 1] < time or _isclose(time, t[i + 1])):
                i += 1
            return col[i]
        if _isclose(time, t[i0]) and i0 < len(t) - 1 and _isclose(t[i0], t[i0 + 1]):
            while i0 < len(t) - 1 and _isclose(t[i0], t[i0 + 1]):
                i0 += 1
            return col[i0]
        a, b = i0 - 1, i0
        w0 = (t[b] - time) / (t[b] - t[a])
        w1 = 1.0 - w0
        return w0 * col[a] + w1 * col[b]


@dataclass
class Instance:
    """One FMU instance: its model description, slave and resolved inputs/outputs."""

    name: str
    path: Path
    every: int
    md: object
    vars: dict
    settings: list = field(default_factory=list)
    slave: FMU2Slave | None = None
    unzip: str = ""
    # inputs by type: (value reference, source) with source ("slot", slot, gain, offset) or
    # ("ext", input index, column, hold)
    inputs: dict = field(default_factory=lambda: {"Real": [], "Integer": [], "Boolean": []})
    # outputs read after each step: (type, value reference, slot)
    reads: list = field(default_factory=list)
    plan: dict = field(default_factory=dict)


def _value_for(var, value):
    ty = var.type
    if ty == "Real" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if ty in ("Integer", "Enumeration") and isinstance(value, int) and not isinstance(value, bool):
        return int(value)
    if ty == "Boolean" and isinstance(value, bool):
        return value
    if ty == "String" and isinstance(value, str):
        return value
    raise SystemError_(f"'{var.name}' is {ty} but {value!r} was given")


def _text_value(var, text: str):
    ty = var.type
    if ty == "Real":
        return float(text)
    if ty in ("Integer", "Enumeration"):
        return int(text)
    if ty == "Boolean":
        if text.lower() in ("true", "1"):
            return True
        if text.lower() in ("false", "0"):
            return False
        raise SystemError_(f"'{var.name}' is Boolean; cannot use the value '{text}'")
    return text


class System:
    """A system file loaded against the model descriptions of its FMUs."""

    def __init__(self, file: Path, stop: float | None = None, overrides=()):
        self.file = Path(file)
        spec = tomllib.loads(self.file.read_text())
        base = self.file.parent
        self.start = float(spec.get("start", 0.0))
        self.stop = float(stop if stop is not None else spec["stop"])
        self.step = float(spec.get("step", 1e-3))
        n = (self.stop - self.start) / self.step
        r = round(n)
        if r < 0 or abs(n - r) > 1e-9 * max(r, 1.0):
            raise SystemError_(f"{file}: stop - start is not a whole number of steps")
        self.n_stop = int(r)
        self.scheme = spec.get("scheme", "gauss-seidel")
        if self.scheme not in ("gauss-seidel", "jacobi"):
            raise SystemError_(f"{file}: scheme '{self.scheme}'")
        self.record_every = int(spec.get("record_every", 1))
        self.instances: list[Instance] = []
        for k, s in enumerate(spec.get("instance", [])):
            path = base / s["fmu"]
            md = read_model_description(str(path))
            inst = Instance(name=s["name"], path=path, every=int(s.get("every", 1)), md=md,
                            vars={v.name: v for v in md.modelVariables})
            for section in ("parameters", "start"):
                for name, value in s.get(section, {}).items():
                    if name not in inst.vars:
                        raise SystemError_(f"{file}: instance[{k}].{section}.{name}: "
                                           f"'{inst.name}' has no variable '{name}'")
                    inst.settings.append((inst.vars[name], _value_for(inst.vars[name], value)))
            self.instances.append(inst)
        self.by_name = {i.name: n for n, i in enumerate(self.instances)}
        for o in overrides:
            target, text = o.split("=", 1)
            iname, vname = target.strip().split(".", 1)
            inst = self.instances[self.by_name[iname]]
            var = inst.vars[vname]
            inst.settings = [(v, x) for v, x in inst.settings if v.name != var.name]
            if text.strip() == START_VALUE:
                continue  # the FMU's own start value holds
            inst.settings.append((var, _text_value(var, text.strip())))
        names = [i.name for i in self.instances]
        self.order = [self.by_name[n] for n in spec.get("order", names)]
        # recorded variables
        self.record = []
        patterns = spec.get("record")
        for ii, inst in enumerate(self.instances) if patterns is None else ():
            for v in inst.md.modelVariables:
                if v.causality == "output" and v.type != "String":
                    self.record.append((ii, v.name))
        for p in patterns or ():
            for ii, inst in enumerate(self.instances):
                for v in inst.md.modelVariables:
                    if v.type != "String" and _glob(p, f"{inst.name}.{v.name}"):
                        if (ii, v.name) not in self.record:
                            self.record.append((ii, v.name))
        # the value store: every variable that a connection or the recorder reads
        self.slot: dict[tuple[int, str], int] = {}
        needed = [[] for _ in self.instances]
        conns = []
        for c in spec.get("connection", []):
            fi, fv = c["from"].split(".", 1)
            ti, tv = c["to"].split(".", 1)
            f, t = (self.by_name[fi], fv), (self.by_name[ti], tv)
            conns.append((f, t, float(c.get("gain", 1.0)), float(c.get("offset", 0.0))))
            if fv not in needed[f[0]]:
                needed[f[0]].append(fv)
        for ii, v in self.record:
            if v not in needed[ii]:
                needed[ii].append(v)
        rank = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}
        for ii, vs in enumerate(needed):
            inst = self.instances[ii]
            for v in sorted(vs, key=lambda v: rank[inst.vars[v].type]):
                self.slot[(ii, v)] = len(self.slot)
                inst.reads.append((inst.vars[v].type, inst.vars[v].valueReference,
                                   self.slot[(ii, v)]))
        for f, t, gain, offset in conns:
            var = self.instances[t[0]].vars[t[1]]
            ty = "Integer" if var.type == "Enumeration" else var.type
            self.instances[t[0]].inputs[ty].append(
                (var.valueReference, ("slot", self.slot[f], gain, offset)))
        self.tables: list[Table] = []
        for k, inp in enumerate(spec.get("input", [])):
            table = Table(base / inp["file"])
            self.tables.append(table)
            mode = inp.get("interpolation", "linear")
            for col, targets in inp["columns"].items():
                ci = table.names.index(col)
                targets = [targets] if isinstance(targets, str) else targets
                hold = mode == "hold"
                resolved = []
                for tgt in targets:
                    iname, vname = tgt.split(".", 1)
                    var = self.instances[self.by_name[iname]].vars[vname]
                    if var.type != "Real" or var.variability == "discrete":
                        hold = True  # the column is held for every target
                    resolved.append((self.by_name[iname], var))
                for ii, var in resolved:
                    ty = "Integer" if var.type == "Enumeration" else var.type
                    self.instances[ii].inputs[ty].append(
                        (var.valueReference, ("ext", k, ci, hold)))
        self.record_names = [f"{self.instances[ii].name}.{v}" for ii, v in self.record]
        self.record_slots = [self.slot[r] for r in self.record]

    def time_of(self, n: int) -> float:
        return self.start + n * self.step


class Discard(Exception):
    """An instance returned fmi2Discard from fmi2DoStep."""


def run(system: System, out_dir: Path) -> dict:
    """Runs `system`, writing `out_dir`/result.csv; returns {"status", "steps", "rows"}."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sysm = system
    store = [0.0] * len(sysm.slot)
    ext_time = [None]
    ext_cache: dict = {}

    def ext_value(k, c, hold, t):
        if ext_time[0] != t:
            ext_cache.clear()
            ext_time[0] = t
        key = (k, c, hold)
        if key not in ext_cache:
            ext_cache[key] = sysm.tables[k].value(c, t, hold)
        return ext_cache[key]

    def source(src, t):
        if src[0] == "slot":
            _, s, gain, offset = src
            return gain * store[s] + offset
        _, k, c, hold = src
        return ext_value(k, c, hold, t)

    # per instance, resolved once: value references and sources of its inputs, and the
    # value references and store slots of what it reads, by type
    for inst in sysm.instances:
        inst.plan = {
            "in": {ty: ([vr for vr, _ in v], [src for _, src in v])
                   for ty, v in inst.inputs.items() if v},
            "out": {ty: ([vr for t, vr, _ in inst.reads if t in tys],
                         [k for t, _, k in inst.reads if t in tys])
                    for ty, tys in (("Real", ("Real",)), ("Integer", ("Integer", "Enumeration")),
                                    ("Boolean", ("Boolean",)))},
        }

    def set_inputs(inst, t):
        s = inst.slave
        for ty, (vrs, srcs) in inst.plan["in"].items():
            vals = [source(src, t) for src in srcs]
            if ty == "Real":
                s.setReal(vrs, vals)
            elif ty == "Integer":
                s.setInteger(vrs, [_round_half_away(v) for v in vals])
            else:
                s.setBoolean(vrs, [v != 0.0 for v in vals])

    def read_outputs(inst, into):
        s = inst.slave
        out = inst.plan["out"]
        vrs, slots = out["Real"]
        if vrs:
            for k, v in zip(slots, s.getReal(vrs)):
                into[k] = float(v)
        vrs, slots = out["Integer"]
        if vrs:
            for k, v in zip(slots, s.getInteger(vrs)):
                into[k] = float(v)
        vrs, slots = out["Boolean"]
        if vrs:
            for k, v in zip(slots, s.getBoolean(vrs)):
                into[k] = 1.0 if v else 0.0

    def do_step(inst, tick):
        t = sysm.time_of(tick)
        t_end = sysm.time_of(min(tick + inst.every, sysm.n_stop))
        try:
            inst.slave.doStep(currentCommunicationPoint=t, communicationStepSize=t_end - t)
        except Exception as e:  # FMPy raises for any status above fmi2Warning
            if getattr(e, "status", None) == 2:
                raise Discard(f"instance '{inst.name}' returned fmi2Discard at t = {t}") from e
            raise

    work = Path(tempfile.mkdtemp(prefix="yawguard-fmpy-"))
    rows = 0
    status = "completed"
    message = None
    tick = 0
    try:
        for inst in sysm.instances:
            inst.unzip = extract(str(inst.path), unzipdir=str(work / inst.name))
            inst.slave = FMU2Slave(guid=inst.md.guid, unzipDirectory=inst.unzip,
                                   modelIdentifier=inst.md.coSimulation.modelIdentifier,
                                   instanceName=inst.name)
            inst.slave.instantiate()
        with open(out_dir / "result.csv", "w") as f:
            f.write(",".join(["time"] + sysm.record_names) + "\n")

            def sample(tick):
                nonlocal rows
                if tick % sysm.record_every == 0 or tick == sysm.n_stop:
                    f.write(",".join([repr(sysm.time_of(tick))]
                                     + [repr(store[k]) for k in sysm.record_slots]) + "\n")
                    rows += 1

            t0 = sysm.start
            stop = sysm.time_of(sysm.n_stop)
            for inst in sysm.instances:
                s = inst.slave
                s.setupExperiment(startTime=t0, stopTime=stop)
                for var, value in inst.settings:
                    vr = [var.valueReference]
                    if var.type == "Real":
                        s.setReal(vr, [value])
                    elif var.type in ("Integer", "Enumeration"):
                        s.setInteger(vr, [value])
                    elif var.type == "Boolean":
                        s.setBoolean(vr, [value])
                    else:
                        s.setString(vr, [value])
                s.enterInitializationMode()
            for inst in sysm.instances:
                read_outputs(inst, store)
            for i in sysm.order:
                set_inputs(sysm.instances[i], t0)
                read_outputs(sysm.instances[i], store)
            for inst in sysm.instances:
                inst.slave.exitInitializationMode()
            for inst in sysm.instances:
                read_outputs(inst, store)
            sample(0)
            try:
                while tick < sysm.n_stop:
                    t = sysm.time_of(tick)
                    stepping = [sysm.instances[i] for i in sysm.order
                                if tick % sysm.instances[i].every == 0]
                    if sysm.scheme == "gauss-seidel":
                        for inst in stepping:
                            set_inputs(inst, t)
                            do_step(inst, tick)
                            read_outputs(inst, store)
                    else:
                        stepping = [i for i in sysm.instances if tick % i.every == 0]
                        for inst in stepping:
                            set_inputs(inst, t)
                        for inst in stepping:
                            do_step(inst, tick)
                        for inst in stepping:
                            read_outputs(inst, store)
                    tick += 1
                    sample(tick)
            except Discard as d:
                status, message = "discarded", str(d)
    finally:
        for inst in sysm.instances:
            if inst.slave is not None:
                try:
                    inst.slave.terminate()
                except Exception:
                    pass
                inst.slave.freeInstance()
        shutil.rmtree(work, ignore_errors=True)
    return {"status": status, "message": message, "steps": tick, "rows": rows}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m yawguard.fmpy_run", description=__doc__.split("\n\n")[0])
    ap.add_argument("system", type=Path, help="the system file (TOML)")
    ap.add_argument("--out", type=Path, required=True, help="run directory (result.csv)")
    ap.add_argument("--stop", type=float, default=None, help="stop time [s] (overrides the file)")
    ap.add_argument("--set", action="append", default=[], metavar="INST.VAR=VALUE",
                    help="parameter or start value (as `yawguard run --set`)")
    a = ap.parse_args(argv)
    try:
        system = System(a.system, a.stop, a.set)
    except (SystemError_, KeyError, ValueError, OSError) as e:
        print(f"error: {a.system}: {e}", file=sys.stderr)
        return 2
    r = run(system, a.out)
    print(f"{a.system}: {r['status']}, {r['steps']} steps, {r['rows']} rows -> {a.out / 'result.csv'}")
    if r["message"]:
        print(r["message"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
