"""The modelDescription checker against FMPy's validator: for every causality x variability
x initial x (start or not) of one Real and one Integer variable next to a valid sample
(written by `cargo run -p modeldesc --example write_samples -- combinations DIR`), whatever
the checker accepts FMPy accepts too, and whatever FMPy refuses the checker refuses; the
checker is stricter in one known place only: it refuses an `initial` attribute on an input,
as the FMI 2.0 standard's table says, where FMPy lets `initial="exact"` pass."""

import subprocess

from fmpy.validation import validate_fmu

from conftest import ROOT


def write(kind, d):
    subprocess.run(
        ["cargo", "run", "--quiet", "-p", "modeldesc", "--example", "write_samples", "--",
         kind, str(d)],
        cwd=ROOT,
        check=True,
    )


def test_the_samples_validate(tmp_path):
    write("samples", tmp_path)
    dirs = sorted(p for p in tmp_path.iterdir() if p.is_dir())
    assert [d.name for d in dirs] == ["minimal", "sample"]
    for d in dirs:
        assert validate_fmu(str(d)) == [], d.name


def test_checker_and_fmpy_agree_on_every_combination(tmp_path):
    write("combinations", tmp_path)
    lines = (tmp_path / "manifest.txt").read_text().splitlines()
    assert len(lines) == 400
    stricter, accepted = [], 0
    for line in lines:
        n, verdict, base, causality, variability, initial, start = line.split(" ")
        ours = verdict == "accepted"
        accepted += ours
        problems = validate_fmu(str(tmp_path / n))
        if ours:
            assert problems == [], f"FMPy refuses what the checker accepts: {line}: {problems}"
        elif not problems:
            stricter.append((verdict, causality, initial))
    assert accepted > 20, "the combinations should include legal ones"
    # Where the checker is stricter than FMPy it is on purpose, and only on inputs: the
    # initial attribute FMI 2.0 does not allow there, and our rule that every Real input
    # declares its physical range (min/max), which FMPy does not require.
    ours_only = {"initial-allowed", "input-range"}
    assert stricter and all(
        c == "input" and set(v.removeprefix("refused(").removesuffix(")").split(",")) <= ours_only
        for v, c, _ in stricter
    ), stricter
