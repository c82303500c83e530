"""The golden session files in proto/session_v1/: the reader does what index.json says,
and the generator still writes the same bytes (the format of v1 never changes)."""
import importlib.util
import json

import pytest

from conftest import ROOT
from virtooair import session

HERE = ROOT / "proto" / "session_v1"
INDEX = json.loads((HERE / "index.json").read_text())
pytestmark = pytest.mark.timeout(30)


@pytest.mark.parametrize("case", INDEX, ids=[c["name"] for c in INDEX])
def test_reader_matches_index(case):
    path = HERE / f"{case['name']}.vts"
    assert path.stat().st_size == case["bytes"]
    if case["error"]:
        with pytest.raises(getattr(session, case["error"])):
            session.load(path)
        return
    s = session.load(path)
    assert len(s.samples) == case["samples"]
    for w in case["warnings"]:
        assert any(w in got for got in s.warnings), (w, s.warnings)
    if not case["warnings"]:
        assert s.warnings == []


def test_generator_reproduces_the_files():
    spec = importlib.util.spec_from_file_location("make_examples", HERE / "make_examples.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    for name, (data, _) in mod.examples().items():
        assert (HERE / f"{name}.vts").read_bytes() == data, name
