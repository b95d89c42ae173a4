"""SNAC-NDI's closed-form gains (Eqs. 29, 32) and the adaptive bias corrector (Eqs. 38-39)."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize

from aircraft_models.states import Controls, LongitudinalState, Observation
from controllers.abc import BiasCorrector
from controllers.ndi import NDIInversion
from controllers.snac_ndi import gain_ku, gains_kq_ktheta

RNG = np.random.default_rng(7)
CASES = [tuple(RNG.normal(size=5)) for _ in range(20)]


@pytest.mark.parametrize("kp, y1, y1dot, r1, r2", [(abs(c[0]) + 0.1, c[1], c[2], 10.0, 1.0) for c in CASES])
def test_eq29_minimises_eq28(kp, y1, y1dot, r1, r2):
    def J(k):  # Eq. (28) with NDI's y1' = -ku y1
        return 0.5 * r1 * (y1dot - (-k[0] * y1)) ** 2 + 0.5 * r2 * (k[0] - kp) ** 2

    best = minimize(J, [kp], method="BFGS", options={"gtol": 1e-12}).x[0]
    assert gain_ku(kp, y1, y1dot, r1, r2) == pytest.approx(best, abs=1e-6)


@pytest.mark.parametrize("c", CASES)
def test_eq32_minimises_eq30(c):
    kq_p, kth_p, s, y2, y2dd = abs(c[0]) + 0.5, abs(c[1]) + 0.5, c[2], c[3], 3 * c[4]
    r1, r2 = 10.0, 1.0

    def J(k):  # Eq. (30) with NDI's y2'' = -kq s - ktheta y2
        return 0.5 * r1 * (y2dd + k[0] * s + k[1] * y2) ** 2 + 0.5 * r2 * ((k[0] - kq_p) ** 2 + (k[1] - kth_p) ** 2)

    best = minimize(J, [kq_p, kth_p], method="BFGS", options={"gtol": 1e-12}).x
    kq, kth = gains_kq_ktheta(kq_p, kth_p, s, y2, y2dd, r1, r2)
    np.testing.assert_allclose([kq, kth], best, atol=1e-6)
    # and it is a fixed point of the paper's printed pair, each in terms of the other (Eq. 32)
    assert kq == pytest.approx((r2 * kq_p - r1 * (y2dd * s + kth * s * y2)) / (r1 * s * s + r2))
    assert kth == pytest.approx((r2 * kth_p - r1 * (y2dd * y2 + kq * s * y2)) / (r1 * y2 * y2 + r2))


def test_gains_stay_put_at_the_origin():
    assert gain_ku(0.2, 0.0, 0.0, 10, 1) == 0.2
    assert gains_kq_ktheta(1.0, 2.0, 0.0, 0.0, 0.0, 10, 1) == (1.0, 2.0)


def _obs(Udot, Qdot):
    return Observation(LongitudinalState(168.8, 5.6, 0.0, 0.033), Udot, Qdot, Controls(0.0, 200.0))


def test_bias_corrector_update_law(c182_model):
    """One step of Eq. (38): W <- W + (-sigma W + eta E), E = desired - achieved (Eq. 39)."""
    inv = NDIInversion(c182_model)
    abc = BiasCorrector(0.01, 0.13, 1e-4)
    nu1, nu3 = 0.04, 0.5  # normalised x1', x3'
    Udot_des, Qdot_des = nu1 * inv.xs[0], math.degrees(nu3 * inv.xs[2])
    out = abc.correct(_obs(0.0, 0.0), nu1, nu3, inv, 0.01)
    assert out == pytest.approx((nu1, nu3))  # no previous command yet: nothing learnt
    achieved_U, achieved_Q = 0.3 * Udot_des, math.radians(0.5 * Qdot_des)
    out = abc.correct(_obs(achieved_U, achieved_Q), nu1, nu3, inv, 0.01)
    assert abc.w_u == pytest.approx(0.01 * 0.7 * Udot_des)
    assert abc.w_q == pytest.approx(0.13 * 0.5 * Qdot_des)
    assert out[0] * inv.xs[0] == pytest.approx(Udot_des + abc.w_u)
    assert math.degrees(out[1] * inv.xs[2]) == pytest.approx(Qdot_des + abc.w_q)


def test_bias_corrector_converges_to_the_shortfall_and_stays_bounded(c182_model):
    """Against a plant that delivers its command less a constant 1.5 ft/s^2, the weight converges
    to that shortfall; sigma-modification bounds it below eta E / sigma."""
    inv = NDIInversion(c182_model)
    abc = BiasCorrector(0.01, 0.13, 1e-4)
    nu1 = 0.02
    Udot = 0.0
    for _ in range(5000):
        corrected, _ = abc.correct(_obs(Udot, 0.0), nu1, 0.0, inv, 0.01)
        Udot = corrected * inv.xs[0] - 1.5
    assert abc.w_u == pytest.approx(1.5, rel=0.02)
    assert abs(abc.w_q) < 1e-12
