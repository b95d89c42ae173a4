"""Fuzzing every reader of a user's or a damaged file (issue 19): scenario, regression suite, aircraft data
file, critic metadata and ``baseline.json``. Random bytes and mutations of a valid file (bytes flipped,
cut or inserted; values replaced by other types, keys deleted or added, numbers turned into strings) go
through the in-process CLI (:func:`harness.cli.main.main`). Each either is refused with exit 2 and one line
``harness: error: ...``, or is accepted and reaches the flight, which is replaced here by a stub (these
tests are about reading, not flying). An exception out of ``main`` is a traceback: the test fails.

Deterministic (``derandomize``: the same examples on every run and machine) and small (tens of examples per
reader), so the whole file takes seconds.
"""
from __future__ import annotations

import contextlib
import copy
import io
import json
import shutil
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import harness.run
import harness.studies.regress
from aircraft_models.aircraft import load_aircraft
from controllers import snac
from harness.cli.main import main

ROOT = Path(__file__).parents[1]
FUZZ = settings(max_examples=60, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

SCENARIO = {"name": "fuzz", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
            "duration_s": 2.0, "dt_s": 0.01, "seed": 3, "initial_offset": {"U_fps": 1.0},
            "commands": [{"channel": "U", "time_s": 0.5, "size": 2.0}],
            "controllers": ["ndi", "snac_ndi+abc"], "gains": {"ku": 0.2, "kq": 1.0, "ktheta": 2.0},
            "failures": [{"kind": "thrust_scale", "factor": 0.7, "after_s": 1.0}],
            "sensors": [{"signal": "Q", "bias": 0.1, "noise_sigma": 0.05}],
            "atmosphere": {"wind": {"headwind_fps": 5.0}, "gusts": [{"time_s": 1.0, "length_s": 0.5, "w_fps": 2.0}]},
            "criteria": {"overshoot_U_pct": {"max": 40.0, "reason": "fuzz"}}, "paper_jperf": {"ndi": 1.0e4}}
SUITE = {"name": "fuzz", "plants": ["analytic"], "decimate": 10,
         "tolerances": {"metrics": {"*": {"abs": 1e-6, "rel": 1e-3}}, "traces": {"U_fps": {"abs": 0.01}}},
         "scenarios": [{"scenario": "s.yaml", "tolerances": {"traces": {"theta_deg": {"abs": 0.005}}}}]}


class Flew(Exception):
    """The file was accepted and the command went on to fly."""


# -- strategies -------------------------------------------------------------------------------------

LEAVES = st.one_of(st.none(), st.booleans(), st.integers(-10**9, 10**9), st.floats(), st.text(max_size=12),
                   st.sampled_from(["", "40", "1e400", "nan", "-0", "cessna182", "ndi", "U", "\0", "é" * 3]))
VALUES = st.recursive(LEAVES, lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=8), c, max_size=3),
                      max_leaves=6)


def _mutate(draw, node):
    """One mutation somewhere under ``node`` (a walk down, seven times in eight at each level, then an edit
    there: mostly deep in the file, where a damaged value is hardest to notice)."""
    if isinstance(node, (dict, list)) and node and draw(st.integers(0, 7)) > 0:
        k = draw(st.sampled_from(list(node) if isinstance(node, dict) else range(len(node))))
        node[k] = _mutate(draw, node[k])
        return node
    action = draw(st.sampled_from(["replace", "stringify", "delete", "add", "empty"]))
    if action == "stringify" and not isinstance(node, (dict, list)):
        return str(node)  # the commonest typing mistake: a quoted number
    if action == "delete" and isinstance(node, dict) and node:
        del node[draw(st.sampled_from(sorted(node, key=str)))]
        return node
    if action == "delete" and isinstance(node, list) and node:
        del node[draw(st.integers(0, len(node) - 1))]
        return node
    if action == "add" and isinstance(node, dict):
        node[draw(st.text(max_size=10))] = draw(VALUES)
        return node
    if action == "add" and isinstance(node, list):
        node.append(draw(VALUES))
        return node
    if action == "empty":
        return type(node)() if isinstance(node, (dict, list, str)) else None
    return draw(VALUES)


@st.composite
def mutated(draw, doc):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        doc = _mutate(draw, doc)
    return doc


@st.composite
def damaged_bytes(draw, blob: bytes):
    """``blob`` with bytes flipped, a part cut out or random bytes inserted, or cut short."""
    b = bytearray(blob)
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "cut", "insert", "truncate"]))
        i = draw(st.integers(0, max(0, len(b) - 1)))
        if kind == "flip" and b:
            b[i] ^= draw(st.integers(1, 255))
        elif kind == "cut":
            del b[i:i + draw(st.integers(1, 64))]
        elif kind == "insert":
            b[i:i] = draw(st.binary(min_size=1, max_size=16))
        else:
            del b[i:]
    return bytes(b)


def file_contents(doc, dump) -> st.SearchStrategy[bytes]:
    """Random bytes, damaged bytes of the valid file, or a mutated structure written as the file is."""
    valid = dump(doc)
    structures = mutated(doc).map(dump)
    return st.one_of(st.binary(max_size=600), damaged_bytes(valid), structures, structures)  # structures twice


def _yaml(doc) -> bytes:
    return yaml.safe_dump(doc, allow_unicode=True).encode()


def _json(doc) -> bytes:
    return json.dumps(doc, indent=1).encode()


# -- the check ----------------------------------------------------------------------------------------

def _cli(args: list[str]) -> tuple[int | str, str]:
    """``main(args)`` in process: its exit code (or "flew"), and what it printed to stderr."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc: int | str = main(args)
        except Flew:
            rc = "flew"
    return rc, err.getvalue()


def _judge(rc, err: str, accepted=("flew",)) -> None:
    if rc == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("harness: error: "), err
        assert "Traceback" not in err
    else:
        assert rc in accepted, (rc, err)


@pytest.fixture
def no_flight(monkeypatch):
    def fly(*a, **k):
        raise Flew
    monkeypatch.setattr(harness.run, "run_scenario", fly)
    monkeypatch.setattr(harness.studies.regress, "fly_scenario", fly)
    monkeypatch.setattr(harness.studies.regress, "fly_campaign", fly)


@pytest.fixture
def fresh_critics(monkeypatch, tmp_path):
    """An empty user cache; the process's critic cache emptied for every example (see ``_clear``)."""
    monkeypatch.setenv(snac.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(snac, "_CRITICS", {})


# -- the readers -----------------------------------------------------------------------------------------

@pytest.mark.slow
@FUZZ
@given(blob=file_contents(SCENARIO, _yaml))
def test_scenario_files(no_flight, fresh_critics, blob):
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "s.yaml").write_bytes(blob)
        snac._CRITICS.clear()
        _judge(*_cli(["run", str(Path(d) / "s.yaml"), "--out", str(Path(d) / "out")]))


@pytest.mark.slow
@FUZZ
@given(blob=file_contents(SUITE, _yaml))
def test_regression_suites(no_flight, fresh_critics, blob):
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "s.yaml").write_bytes(_yaml(SCENARIO))
        (Path(d) / "suite.yaml").write_bytes(blob)
        snac._CRITICS.clear()
        _judge(*_cli(["regress", str(Path(d) / "suite.yaml"), "--baseline", str(Path(d) / "b"),
                      "--update-baseline"]))


AIRCRAFT = yaml.safe_load((ROOT / "aircraft_models" / "data" / "cessna182.yaml").read_text())


@pytest.mark.slow
@FUZZ
@given(blob=file_contents(AIRCRAFT, _yaml))
def test_aircraft_data_files(blob):
    """Read and trimmed (``harness trim``): a file that validates may still not trim (one line, exit 2)."""
    with tempfile.TemporaryDirectory() as d:
        (Path(d) / "ac.yaml").write_bytes(blob)
        _judge(*_cli(["trim", "--aircraft", str(Path(d) / "ac.yaml")]), accepted=(0,))


KEY = snac.artifact_key(load_aircraft("cessna182"), snac.SNACSettings())
CRITIC = json.loads((snac.SHIPPED_DIR / f"{KEY}.json").read_text())


@pytest.mark.slow
@FUZZ
@given(blob=file_contents(CRITIC, _json))
def test_critic_metadata(no_flight, fresh_critics, blob):
    """The metadata of a critic in the user cache (found before the shipped one), read before anything flies."""
    with tempfile.TemporaryDirectory() as d:
        cache = snac.cache_dir()
        cache.mkdir(parents=True, exist_ok=True)
        shutil.copy(snac.SHIPPED_DIR / f"{KEY}.npz", cache / f"{KEY}.npz")
        (cache / f"{KEY}.json").write_bytes(blob)
        (Path(d) / "s.yaml").write_bytes(_yaml(SCENARIO))
        snac._CRITICS.clear()
        _judge(*_cli(["run", str(Path(d) / "s.yaml"), "--out", str(Path(d) / "out")]))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """A suite, the baseline it wrote, and the cases of one real flight (replayed for every example)."""
    d = tmp_path_factory.mktemp("flown")
    (d / "s.yaml").write_bytes(_yaml({**SCENARIO, "controllers": ["ndi"], "duration_s": 1.0}))
    (d / "suite.yaml").write_bytes(_yaml({**SUITE, "scenarios": [{"scenario": "s.yaml"}]}))
    cases: list = []
    real = harness.studies.regress.fly_scenario

    def recording(*a, **k):
        cases.extend(real(*a, **k))
        return cases
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(harness.studies.regress, "fly_scenario", recording)
        assert main(["regress", str(d / "suite.yaml"), "--baseline", str(d / "baseline"), "--update-baseline"]) == 0
    return d, cases


def test_the_baseline_fuzz_starts_from_a_baseline_that_passes(flown, monkeypatch):
    d, cases = flown
    monkeypatch.setattr(harness.studies.regress, "fly_scenario", lambda *a, **k: cases)
    rc, err = _cli(["regress", str(d / "suite.yaml"), "--baseline", str(d / "baseline"), "--out", str(d / "o")])
    assert rc == 0, err


@pytest.mark.slow
@FUZZ
@given(data=st.data())
def test_baseline_json(flown, monkeypatch, data):
    """A damaged ``baseline.json``: refused (exit 2), or read and compared with the replayed flight (exit 0 or
    1, a failing case then naming what differs); the report and JUnit file are written either way."""
    d, cases = flown
    doc = json.loads((d / "baseline" / "baseline.json").read_text())
    blob = data.draw(file_contents(doc, _json))
    monkeypatch.setattr(harness.studies.regress, "fly_scenario", lambda *a, **k: cases)
    monkeypatch.setattr(harness.studies.regress, "figure_png", lambda fig: b"")  # the overlays: plotting, not reading
    with tempfile.TemporaryDirectory() as w:
        base = Path(w) / "baseline"
        shutil.copytree(d / "baseline", base)
        (base / "baseline.json").write_bytes(blob)
        _judge(*_cli(["regress", str(d / "suite.yaml"), "--baseline", str(base), "--out", str(Path(w) / "out"),
                      "--junit", str(Path(w) / "junit.xml")]), accepted=(0, 1))
