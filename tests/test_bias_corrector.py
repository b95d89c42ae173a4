"""The default bias corrector (``+abc``, issue 23): an elevator offset and a c.g.-like Cm_alpha shift are
model error it corrects, on both plants; the achieved-controls corrector (``+abc_achieved``) cannot see
the offset; the modelled elevator chain is the analytic plant's, so in healthy flight ``+abc`` learns
nothing (docs/interpretation.md, 11)."""
import math
from pathlib import Path

import numpy as np
import pytest

from aircraft_models.actuators import Actuators, elevator_model_kernel, servo_substeps
from aircraft_models.aircraft import load_aircraft
from aircraft_models.analytic import AnalyticPlant
from aircraft_models.states import Controls
from harness.api import scenario_with
from harness.run import run_scenario
from harness.scenario import load_scenario

#: issue 23's offset case: -1.5 deg elevator offset from 2 s, +2 deg pitch step at 4 s, -8 ft/s at 14 s
CASE = Path(__file__).parent / "data" / "elevator_offset_steps.yaml"
#: the issue's acceptance: the case ends within these (deg, ft/s)
THETA_TOL_DEG, U_TOL_FPS = 0.3, 2.0
CG_SHIFT = {"kind": "cm_alpha_true", "factor": 0.4, "after_s": 0.0}


def _fly(plant: str, extra_failures=(), controllers=("ndi+abc", "snac_ndi+abc")):
    sc = load_scenario(CASE)
    sc = scenario_with(sc, controllers=list(controllers),
                       failures=[f.model_dump() for f in sc.failures] + list(extra_failures))
    return {r.controller: r for r in run_scenario(sc, plant_kind=plant).runs}


def _assert_ends_on_command(runs) -> None:
    for c, r in runs.items():
        assert r.status == "ok", (c, r.reason)
        du, dth = r.info["final_U_error_fps"], r.info["final_theta_error_deg"]
        assert abs(dth) <= THETA_TOL_DEG and abs(du) <= U_TOL_FPS, f"{c}: final errors {du:.3g} ft/s, {dth:.3g} deg"


@pytest.mark.slow
@pytest.mark.parametrize("cg_shift", [False, True], ids=["offset", "offset+cm_alpha_true_0.4"])
def test_offset_case_ends_on_the_command_analytic(cg_shift):
    """Analytic plant, with and without the plant's Cm_alpha at 0.4 of its value (measured: at most 0.17 ft/s
    and 0.025 deg)."""
    _assert_ends_on_command(_fly("analytic", [CG_SHIFT] if cg_shift else []))


@pytest.mark.slow
@pytest.mark.parametrize("cg_shift", [False, True], ids=["offset", "offset+cm_alpha_true_0.4"])
def test_offset_case_ends_on_the_command_jsbsim(cg_shift):
    """JSBSim's c172p, with and without its Cm_alpha at 0.4 of its value (measured with the c172p model of
    issue 23's branch: at most 0.02 ft/s and 0.015 deg)."""
    _assert_ends_on_command(_fly("jsbsim", [CG_SHIFT] if cg_shift else []))


@pytest.mark.slow
def test_the_achieved_controls_corrector_cannot_see_an_offset():
    """The sensed surface contains the offset, so the achieved-controls error is blind to it: the case ends
    several degrees nose-high (measured 9.4 deg, 36 ft/s slow)."""
    r = _fly("analytic", controllers=["ndi+abc_achieved"])["ndi+abc_achieved"]
    assert abs(r.info["final_theta_error_deg"]) > 5.0


@pytest.mark.parametrize("aircraft", ["cessna182", "c172p"])
def test_the_modelled_elevator_is_the_analytic_plants(aircraft):
    """Rate limiter, servo and stops as the analytic plant integrates them: the same surface to round-off
    on steps past the rate limit (cessna182: 4 deg/s) and into a stop (c172p: 200 deg/s, -28 deg)."""
    ac = load_aircraft(aircraft)
    plant, act = AnalyticPlant(ac), Actuators(ac.actuators)
    trim = plant.trim(168.9, 1000.0)
    plant.reset(trim, trim.state)
    dt = 0.01
    n = servo_substeps(dt, act.wn)
    de0 = float(trim.controls.elevator)
    model = (de0, de0, 0.0)
    worst = 0.0
    for d in [0.0] * 5 + [3.0] * 100 + [-40.0] * 30 + [2.0] * 100:
        cmd = de0 + math.radians(d)
        obs = plant.step(Controls(cmd, float(trim.controls.thrust)), dt).observation
        model = elevator_model_kernel(*model, cmd, dt, n, act.rate, act.wn2, act.two_zeta_wn, act.de_min,
                                      act.de_max)
        worst = max(worst, abs(model[1] - obs.controls.elevator))
    assert worst < 1e-12


def test_healthy_flight_teaches_it_nothing():
    """No failure on the analytic plant: the controllers' model, actuators included, is exact, so ``+abc``
    flies as ``+abc_achieved`` and its weights stay below 1e-3."""
    sc = scenario_with(load_scenario(CASE), failures=[], controllers=["ndi+abc", "ndi+abc_achieved"])
    runs = {r.controller: r for r in run_scenario(sc).runs}
    a, b = runs["ndi+abc"], runs["ndi+abc_achieved"]
    assert np.abs(a.telemetry["abc_w_pitch"]).max() < 1e-3 and np.abs(a.telemetry["abc_w_velocity"]).max() < 1e-3
    assert np.abs(a.channels["theta_deg"] - b.channels["theta_deg"]).max() < 1e-6
