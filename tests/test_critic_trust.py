"""Critic trust (issue 19, item 18): a critic's metadata is checked against what its aircraft gives now,
every critic a scenario needs is verified before anything flies, and a change of the model code behind
a cached critic is caught.

How a critic is keyed, precisely: its file name holds the aircraft's name, the hash of every number of
its data file (``AircraftData.content_hash``: all but ``envelope`` and ``jsbsim_model``), the hash of the
training settings and the artifact format. Its metadata holds ``model_fingerprint``, the hash of the code
of Eqs. (6)-(7) and (10)-(12) (``controllers.snac.FINGERPRINT_SOURCES``: ``AffineModel.__init__/fg/xdot``,
``fg_terms``, ``atmosphere.py`` and the training equations), compared with the code as it is when read;
the weights' sha256; and the design trim and normalisation, which are now recomputed from the aircraft
data with the trim code as it is and compared (so a change of the trim solver's result is caught too).
"""
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

import harness.run
from aircraft_models.aircraft import load_aircraft
from controllers import snac
from harness.cli.main import main

ROOT = Path(__file__).parents[1]
SCENARIO = {"name": "short", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
            "duration_s": 0.2, "commands": [{"channel": "U", "time_s": 0.1, "size": 2.0}],
            "controllers": ["ndi", "snac_ndi"]}


@pytest.fixture(autouse=True)
def _isolated(tmp_path, monkeypatch):
    """An empty user cache and a fresh in-process critic cache for every test."""
    monkeypatch.setenv(snac.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(snac, "_CRITICS", {})


def _key() -> str:
    return snac.artifact_key(load_aircraft("cessna182"), snac.SNACSettings())


def _copy_shipped(to: Path) -> Path:
    """The shipped cessna182 critic copied into ``to``; returns its metadata file."""
    to.mkdir(parents=True, exist_ok=True)
    for ext in (".json", ".npz"):
        shutil.copy(snac.SHIPPED_DIR / f"{_key()}{ext}", to / f"{_key()}{ext}")
    return to / f"{_key()}.json"


def _run(tmp_path: Path, scenario: dict = SCENARIO) -> int:
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scenario))
    return main(["run", str(tmp_path / "s.yaml"), "--out", str(tmp_path / "out"), "--no-plots"])


@pytest.fixture
def flights(monkeypatch) -> list:
    """Every scenario flown from here on (the real run_scenario, recorded)."""
    flown: list = []
    real = harness.run.run_scenario

    def recording(sc, *a, **k):
        flown.append(sc.name)
        return real(sc, *a, **k)

    monkeypatch.setattr(harness.run, "run_scenario", recording)
    return flown


@pytest.mark.parametrize("field", ["trim", "normalisation"])
def test_a_cached_critic_whose_metadata_disagrees_with_its_aircraft_is_refused(tmp_path, capsys, field, flights):
    """18a: the shipped critic copied into the cache with its trim (or normalisation) times 1.02 used to fly
    (exit 0); its metadata is now recomputed from the aircraft and the critic refused, naming the field."""
    path = _copy_shipped(snac.cache_dir())
    doc = json.loads(path.read_text())
    if field == "trim":
        doc["trim"] = {k: v * 1.02 for k, v in doc["trim"].items()}
    else:
        doc["normalisation"] = [v * 1.02 for v in doc["normalisation"]]
    path.write_text(json.dumps(doc))
    assert _run(tmp_path) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(path) in err, err
    assert (f"metadata {field}.U_fps is" if field == "trim" else "metadata normalisation U_fps is") in err, err
    assert flights == [] and not (tmp_path / "out").exists()


def test_an_unchanged_cached_critic_is_accepted_and_flown(tmp_path, capsys, flights):
    path = _copy_shipped(snac.cache_dir())
    assert _run(tmp_path) == 3, capsys.readouterr()  # flown; 0.2 s leaves no final window: undetermined
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["provenance"]["controllers"]["snac_ndi"]["critic"]["file"] == str(path)  # the cache copy flew
    assert flights == ["short"]


def test_a_tampered_shipped_critic_is_refused_before_anything_flies(tmp_path, capsys, monkeypatch, flights):
    """18b: a damaged critic used to be refused only when its controller was built, after ndi had flown
    (exit 1, results written); now nothing flies and nothing is written (exit 2)."""
    shipped = tmp_path / "artifacts"
    shutil.copytree(snac.SHIPPED_DIR, shipped)
    monkeypatch.setattr(snac, "SHIPPED_DIR", shipped)
    npz = shipped / f"{_key()}.npz"
    blob = bytearray(npz.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    npz.write_bytes(bytes(blob))
    assert _run(tmp_path) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "checksum" in err and str(shipped / f"{_key()}.json") in err, err
    assert flights == [] and not (tmp_path / "out").exists()


def test_a_regression_suite_checks_every_critic_before_its_first_case(tmp_path, capsys, monkeypatch, flights):
    """18b for ``harness regress``: the critic of the second entry is checked before the first flies."""
    shipped = tmp_path / "artifacts"
    shutil.copytree(snac.SHIPPED_DIR, shipped)
    monkeypatch.setattr(snac, "SHIPPED_DIR", shipped)
    (shipped / f"{_key()}.npz").write_bytes(b"not weights")
    (tmp_path / "a.yaml").write_text(yaml.safe_dump({**SCENARIO, "name": "a", "controllers": ["ndi"]}))
    (tmp_path / "b.yaml").write_text(yaml.safe_dump({**SCENARIO, "name": "b", "controllers": ["snac"]}))
    (tmp_path / "suite.yaml").write_text(yaml.safe_dump({"name": "t", "scenarios": [{"scenario": "a.yaml"},
                                                                                    {"scenario": "b.yaml"}]}))
    rc = main(["regress", str(tmp_path / "suite.yaml"), "--baseline", str(tmp_path / "baseline"),
               "--update-baseline"])
    assert rc == 2 and "checksum" in capsys.readouterr().err
    assert flights == [] and not (tmp_path / "baseline").exists()


def test_a_model_code_change_behind_a_cached_critic_is_caught(tmp_path, capsys, monkeypatch, flights):
    """18c: a critic in the user cache, verified, then one term of F(X) changed in the model code (a copy
    of the fingerprinted files): the same critic is refused, naming the cause."""
    _copy_shipped(snac.cache_dir())
    assert snac.load_critic(load_aircraft("cessna182")).source["file"].startswith(str(snac.cache_dir()))
    code = tmp_path / "code"
    for rel, _ in snac.FINGERPRINT_SOURCES:
        (code / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / rel, code / rel)
    affine = code / "aircraft_models" / "affine.py"
    text = affine.read_text()
    assert "g * cos(th)" in text
    affine.write_text(text.replace("g * cos(th)", "g * sin(th)", 1))
    monkeypatch.setattr(snac, "_ROOT", code)
    snac.model_fingerprint.cache_clear()
    try:
        assert _run(tmp_path) == 2
    finally:
        snac.model_fingerprint.cache_clear()
    err = capsys.readouterr().err
    assert "the model code changed" in err and str(snac.cache_dir()) in err, err
    assert flights == []


@pytest.mark.parametrize("damage", ["trim value a string", "normalisation of booleans", "not an object",
                                    "format true", "random bytes"])
def test_damaged_critic_metadata_is_one_line(tmp_path, capsys, damage, flights):
    path = _copy_shipped(snac.cache_dir())
    doc = json.loads(path.read_text())
    if damage == "trim value a string":
        doc["trim"]["U_fps"] = "168.8"
    elif damage == "normalisation of booleans":
        doc["normalisation"] = [True] * 6
    elif damage == "not an object":
        doc = [doc]
    elif damage == "format true":
        doc["format_version"] = True
    path.write_text(json.dumps(doc))
    if damage == "random bytes":
        path.write_bytes(np.random.default_rng(1).bytes(500))
    assert _run(tmp_path) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("harness: error: SNAC critic "), err
    assert flights == []
