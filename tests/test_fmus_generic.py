"""Every packaged FMU, whatever it models: FMPy validates it with no problem, simulates it
at 1 ms, its archive is laid out as FMI 2.0 says, and it refuses a serialised state of
another layout."""

import zipfile

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Error
from fmpy.validation import validate_fmu

from conftest import all_fmus

FMUS = all_fmus()


def test_dist_is_not_empty():
    assert FMUS, "dist/ holds no FMU: run `cargo run --release -p packaging`"


@pytest.mark.parametrize("path", FMUS, ids=lambda p: p.stem)
def test_validates_with_no_problem(path):
    problems = validate_fmu(str(path))
    assert problems == [], "\n".join(problems)


@pytest.mark.parametrize("path", FMUS, ids=lambda p: p.stem)
def test_archive_layout(path):
    md = read_model_description(str(path))
    ident = md.coSimulation.modelIdentifier
    assert ident == path.stem
    names = zipfile.ZipFile(path).namelist()
    assert "modelDescription.xml" in names
    assert f"binaries/linux64/{ident}.so" in names
    assert "documentation/index.html" in names
    html = zipfile.ZipFile(path).read("documentation/index.html").decode()
    for v in md.modelVariables:
        assert f"<code>{v.name}</code>" in html, f"{v.name} missing from documentation"


@pytest.mark.parametrize("path", FMUS, ids=lambda p: p.stem)
def test_simulates_at_1ms(path):
    res = simulate_fmu(str(path), stop_time=0.2, output_interval=0.001)
    assert len(res) == 201
    assert np.allclose(np.diff(res["time"]), 0.001)
    for name in res.dtype.names:
        assert np.all(np.isfinite(res[name])), name


# The header of a serialised state (fmu/export/src/instance.rs): magic (8 bytes), format
# version (2), the layout tag of the state type (16), then the state.
TAG = slice(10, 26)


@pytest.mark.parametrize("path", FMUS, ids=lambda p: p.stem)
def test_state_of_another_layout_is_refused(path, slave_factory):
    """A serialised state whose layout tag is not this binary's, as a build with another
    state type writes it, is refused with fmi2Error and a message through the logger (with
    logging off); the instance goes on, and its own state still reads back."""
    s = slave_factory(path.stem)
    s.start()
    state = s.fmu.getFMUstate()
    blob = bytes(s.fmu.serializeFMUstate(state))
    s.fmu.freeFMUstate(state)
    other = bytearray(blob)
    other[TAG] = bytes(b ^ 0xFF for b in blob[TAG])
    with pytest.raises(FMICallException) as e:
        s.fmu.deSerializeFMUstate(bytes(other))
    assert e.value.status == fmi2Error
    refusals = [
        (status, category, m)
        for status, category, m in s.messages
        if "saved-state layout differs" in m
    ]
    assert len(refusals) == 1, s.messages
    status, category, message = refusals[0]
    assert (status, category) == (fmi2Error, "logStatusError")
    assert message.startswith("fmi2DeSerializeFMUstate: ")
    assert f"'{path.stem}'" in message
    st = s.fmu.deSerializeFMUstate(blob)
    s.fmu.setFMUstate(st)
    s.fmu.freeFMUstate(st)
    s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
