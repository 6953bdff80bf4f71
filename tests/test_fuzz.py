"""A few hundred malformed inputs through the command line (scripts/fuzz_inputs.py; the full
run of 10,000 is the documented command in its docstring): every one gets a clean one-line
error or is a valid input, none escapes as a traceback, hangs, is silently accepted although
invalid, or writes outside its folder."""

import importlib.util

import pytest
from conftest import REPO

_spec = importlib.util.spec_from_file_location("fuzz_inputs", REPO / "scripts" / "fuzz_inputs.py")
fuzz_inputs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fuzz_inputs)

BAD = ("traceback", "hang", "escape", "silent", "unnamed")


def test_three_hundred_malformed_inputs(tmp_path):
    rep = fuzz_inputs.fuzz(300, seed=20261215, timeout_s=30.0, memory_gib=None)
    counts = rep["counts"]
    assert sum(counts.values()) == 300 and counts.get("clean", 0) > 200
    assert {k: counts.get(k, 0) for k in BAD} == dict.fromkeys(BAD, 0), {k: rep["examples"].get(k) for k in BAD}


def test_the_fuzzer_sees_a_traceback_and_a_silent_acceptance(monkeypatch, tmp_path):
    """Planted faults: a loader that raises TypeError must count as a traceback, and a
    loader that accepts anything must count invalid variants as silent."""
    from sim import scenario

    real = scenario.load

    def broken(*a, **k):
        raise TypeError("planted")

    monkeypatch.setattr(scenario, "load", broken)
    v = fuzz_inputs.Variant("scenario", "schema_version: 1\n", "planted")
    (tmp_path / "w").mkdir()
    assert fuzz_inputs.run_variant(v, tmp_path / "w", 30.0)[0] == "traceback"
    monkeypatch.setattr(scenario, "load", lambda *a, **k: real(REPO / "scenarios/demo/drop_objects.yaml"))
    v = fuzz_inputs.Variant("scenario", "schema_version: 1\nunknown: 1\n", "planted", invalid=True)
    (tmp_path / "w2").mkdir()
    assert fuzz_inputs.run_variant(v, tmp_path / "w2", 30.0)[0] == "silent"


@pytest.mark.parametrize("name", ["../escape", "../../up"])
def test_the_fuzzer_sees_an_escape(monkeypatch, tmp_path, name):
    """With the name check taken out, a set case named like a path writes outside its folder,
    and the fuzzer says so."""
    import yaml

    from sim import studyset

    monkeypatch.setattr(studyset, "plain_name", lambda n, src, field: n)
    doc = {"schema_version": 1, "kind": "set", "name": "s", "base": "base.yaml", "cases": [{"name": name, "set": {}}]}
    v = fuzz_inputs.Variant("set", yaml.safe_dump(doc), "planted", invalid=True, escape_check=True,
                            files={"base.yaml": yaml.safe_dump(fuzz_inputs.TINY_BASE).encode()})
    work = tmp_path / "root" / "v"
    work.mkdir(parents=True)
    outcome, detail = fuzz_inputs.run_variant(v, work, 60.0)
    assert outcome == "escape", (outcome, detail)
