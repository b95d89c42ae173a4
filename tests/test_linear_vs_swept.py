"""The two ways of measuring a loop agree (issue 21): the closed loop linearised with the adaptation frozen
(harness.analysis.linear) against a multisine swept through the nonlinear simulation
(harness.analysis.sweep), NDI at the paper's gains (scenarios/pitch_doublet.yaml), broken at each plant
input. Both are reduced to margins the same way: python-control's stability_margins over the sweep's
coherent frequencies (0.05-10 rad/s), the linear loop evaluated at the same frequencies.

Tolerances: 0.5 dB in gain margin, 2 deg in phase margin (issue 21), and the same 0.5 dB / 2 deg on the
loop's gain and phase at four frequencies across the band.
"""
from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest

from harness.analysis import sweep
from harness.analysis.linear import linearise_loop
from harness.scenario import load_scenario

SCENARIO = Path(__file__).parents[1] / "scenarios" / "pitch_doublet.yaml"


def _compare(plant: str, break_point: str):
    sc = load_scenario(SCENARIO)
    fr = sweep.sweep_loop(sc, "ndi", plant, break_point).response.coherent(0.8)
    w = fr.omega_rad_s
    L = linearise_loop(sc, "ndi", plant).loop(break_point)
    swept = control.stability_margins(fr.to_frd())
    linear = control.stability_margins(control.frd(L(1j * w), w))
    points = [(fr.response[i], complex(L(1j * w[i]))) for i in (len(w) // 6, len(w) // 3, len(w) // 2, 2 * len(w) // 3)]
    return swept, linear, points


def _db(x: float) -> float:
    return 20.0 * math.log10(x) if math.isfinite(x) and x > 0 else math.inf


@pytest.mark.parametrize("break_point", ["elevator", "throttle"])
def test_linearised_and_swept_margins_agree_analytic(break_point):
    """Measured: elevator GM 39.45 / 39.61 dB (the phase crossing at 0.94 rad/s inside the band; the
    margin-setting one at 22 rad/s is beyond it), PM 84.28 / 83.47 deg; throttle PM 112.37 / 112.41 deg."""
    swept, linear, points = _compare("analytic", break_point)
    gs, gl = _db(swept[0]), _db(linear[0])
    assert (math.isinf(gs) and math.isinf(gl)) or abs(gs - gl) < 0.5, (gs, gl)
    assert abs(swept[1] - linear[1]) < 2.0, (swept[1], linear[1])
    for a, b in points:
        assert abs(_db(abs(a)) - _db(abs(b))) < 0.5
        assert abs(math.degrees(np.angle(a / b))) < 2.0


@pytest.mark.slow
@pytest.mark.jsbsim
def test_linearised_and_swept_elevator_gain_margin_agree_jsbsim():
    """On the c172p the elevator gain margins agree: swept 7.71 dB at 1.12 rad/s, linearised 8.06 dB at
    1.22 rad/s (measured)."""
    swept, linear, _ = _compare("jsbsim", "elevator")
    assert abs(_db(swept[0]) - _db(linear[0])) < 0.5, (_db(swept[0]), _db(linear[0]))


@pytest.mark.slow
@pytest.mark.jsbsim
@pytest.mark.xfail(strict=True, reason="finding: on JSBSim the linearised loop misses the c172p's low-frequency "
                   "response. Elevator PM swept 126.0 deg at 0.087 rad/s, linearised 104.9 deg at 0.151 rad/s "
                   "(1.4 dB apart at 0.4 rad/s). The throttle loop is further off: phase -89 / -58 deg at 0.4 rad/s "
                   "and -134 / -79 deg at 0.8 rad/s (the engine and propeller lag FGLinearization's thrust map "
                   "leaves out). Measured on the commit that added this test")
def test_linearised_and_swept_phase_margins_agree_jsbsim():
    for break_point in ("elevator", "throttle"):
        swept, linear, _ = _compare("jsbsim", break_point)
        assert abs(swept[1] - linear[1]) < 2.0, (break_point, swept[1], linear[1])
