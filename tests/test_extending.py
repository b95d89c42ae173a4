"""One place to add things (docs/extending.md): a plant is its module plus a row of harness/plants.py, whose
names are the scenario schema's, a regression suite's and every ``--plant`` option's; a controller is its
module plus a row of controllers/registry.py. Each new row is flown like a built-in one."""
from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

import pytest

from aircraft_models.analytic import AnalyticPlant
from controllers import registry
from controllers.ndi import NDIController
from harness import plants
from harness.cli.main import build_parser
from harness.run import run_scenario
from harness.scenario import ScenarioError
from harness.studies.regress import Suite

from .conftest import scenario_for

ROOT = Path(__file__).resolve().parent.parent


class ToyPlant(AnalyticPlant):
    """A plant of its own module in all but the file: the analytic physics under another name."""

    name = "toy"


@pytest.fixture
def toy(monkeypatch):
    """The one row a new plant adds."""
    monkeypatch.setitem(plants.PLANTS, "toy", plants.PlantEntry(lambda aircraft, sc: ToyPlant(aircraft)))


def _plant_options(parser: argparse.ArgumentParser) -> dict[str, tuple[str, ...]]:
    """command -> the choices of its ``--plant`` option, for every command that has one."""
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {cmd: tuple(a.choices) for cmd, p in sub.choices.items() for a in p._actions
            if "--plant" in a.option_strings}


def test_every_plant_option_offers_the_table():
    options = _plant_options(build_parser())
    assert set(options) == {"run", "trim", "reproduce", "regress", "campaign", "margins", "falsify"}
    assert all(choices == ("analytic", "jsbsim") == plants.names() for choices in options.values())


def test_an_unknown_plant_is_refused_with_the_known_ones():
    with pytest.raises(ScenarioError, match=r"plant: unknown plant 'nope'; known: analytic, jsbsim"):
        scenario_for("ndi", plant="nope")
    with pytest.raises(ValueError, match="unknown plant"):
        Suite(name="s", plants=["nope"])
    with pytest.raises(ValueError, match="unknown plant 'nope'"):
        plants.make_plant("nope", None)


def test_a_new_plant_is_one_row(toy):
    """With the row alone: the schemas accept it, every --plant offers it, and a scenario flies on it
    (the controllers modelling the scenario's aircraft; no paper costs, which are the analytic aircraft's)."""
    assert all("toy" in choices for choices in _plant_options(build_parser()).values())
    assert Suite(name="s", plants=["analytic", "toy"]).plants == ["analytic", "toy"]
    sc = scenario_for("ndi", plant="toy", paper_jperf={"ndi": 1.0})
    assert plants.model_aircraft(sc, "toy") == "cessna182"
    outcome = run_scenario(sc)
    (run,) = outcome.runs
    assert (run.plant, run.status, len(run.t)) == ("toy", "ok", 101)
    assert sc.paper("ndi", run.plant) == (None, "") and sc.paper("ndi", "analytic") == (1.0, "")


@pytest.mark.slow
def test_the_analytic_path_never_imports_jsbsim():
    code = ("import sys\nfrom harness.scenario import parse_scenario\nfrom harness.plants import make_plant\n"
            "from aircraft_models.aircraft import load_aircraft\n"
            "sc = parse_scenario({'name': 't', 'aircraft': 'cessna182', 'duration_s': 1, 'controllers': ['ndi'],"
            " 'trim': {'airspeed_fps': 168.9, 'altitude_ft': 1000}})\n"
            "make_plant(sc.plant, load_aircraft(sc.aircraft), sc).trim(168.9, 1000.0)\n"
            "print(sorted(m for m in sys.modules if 'jsbsim' in m))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": ""}, timeout=120, check=True)
    assert out.stdout.strip() == "[]"


class ToyController(NDIController):
    """A controller of its own class (so no compiled kernel flies it: the Python loop does)."""


def test_a_new_controller_is_one_row(monkeypatch):
    """With the row alone: a scenario lists it, with and without a bias corrector, and flies it."""
    def factory(settings, adaptation, label):
        return ToyController(settings.gains, settings.inverse, settings.pitch_rate_feedback, adaptation, label)

    monkeypatch.setitem(registry.CONTROLLERS, "toy_ndi", registry.ControllerEntry(factory))
    registry._table.cache_clear()
    try:
        outcome = run_scenario(scenario_for("toy_ndi", controllers=["toy_ndi", "toy_ndi+abc", "ndi"],
                                            commands=[{"channel": "theta", "time_s": 0.2, "size": 1.0}]))
    finally:
        registry._table.cache_clear()
    toy, toy_abc, ndi = outcome.runs
    assert [r.status for r in outcome.runs] == ["ok"] * 3 and toy_abc.controller == "toy_ndi+abc"
    assert "abc_w_pitch" in toy_abc.telemetry
    assert abs(toy.channels["theta_deg"] - ndi.channels["theta_deg"]).max() < 1e-9  # Python loop = compiled
