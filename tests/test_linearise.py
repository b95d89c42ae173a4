"""Open-loop modes of the analytic model (aircraft_models/linearise.py)."""
import math

import numpy as np
import pytest

from aircraft_models.linearise import analytic_jacobian, analytic_modes, modes_of
from aircraft_models.longitudinal import LongitudinalDynamics


def _pair(wn, zeta):
    """2x2 companion block with natural frequency wn and damping ratio zeta."""
    return np.array([[0.0, 1.0], [-wn * wn, -2.0 * zeta * wn]])


def test_modes_are_read_off_a_known_matrix():
    A = np.zeros((4, 4))
    A[:2, :2], A[2:, 2:] = _pair(0.2, 0.05), _pair(5.0, 0.5)
    T = np.random.default_rng(1).normal(size=(4, 4)) + 4 * np.eye(4)  # any change of state coordinates
    sp, ph = modes_of(T @ A @ np.linalg.inv(T))
    assert sp.wn_rad_s == pytest.approx(5.0, rel=1e-9) and sp.zeta == pytest.approx(0.5, rel=1e-9)
    assert ph.wn_rad_s == pytest.approx(0.2, rel=1e-9) and ph.zeta == pytest.approx(0.05, rel=1e-9)
    assert ph.period_s == pytest.approx(2 * math.pi / (0.2 * math.sqrt(1 - 0.05 ** 2)))
    over, _ = modes_of(np.diag([-8.0, -2.0, -0.01, -0.02]))  # a real pair: overdamped
    assert over.wn_rad_s == pytest.approx(4.0) and over.zeta == pytest.approx(10.0 / 8.0)


def test_cessna182_modes_match_an_independent_finite_difference_linearisation(c182, c182_trim):
    """Forward differences of Eqs. (1)-(2), written here apart from the module's central ones."""
    m = analytic_modes(c182, 168.9, 1000.0)
    dyn = LongitudinalDynamics(c182, 1000.0, c182_trim.state.U)
    x0, (de, T) = np.array(c182_trim.state), c182_trim.controls
    f0 = np.array(dyn.derivatives(*x0, de, T))
    A = np.column_stack([(np.array(dyn.derivatives(*(x0 + h * e), de, T)) - f0) / h
                         for h, e in zip((1e-4, 1e-4, 1e-7, 1e-7), np.eye(4))])
    eig = sorted(np.linalg.eigvals(A), key=abs)
    sp_wn = math.sqrt(abs((eig[2] * eig[3]).real))
    ph_wn = math.sqrt(abs((eig[0] * eig[1]).real))
    assert m.short_period.wn_rad_s == pytest.approx(sp_wn, rel=1e-3)
    assert m.phugoid.wn_rad_s == pytest.approx(ph_wn, rel=1e-3)
    assert np.allclose(analytic_jacobian(c182, c182_trim), A, rtol=1e-3, atol=1e-5)
    # physics: a stable, well-damped short period much faster than a lightly damped phugoid
    assert 0.3 < m.short_period.zeta < 1.2 and 0.0 < m.phugoid.zeta < 0.2
    assert m.short_period.wn_rad_s > 10 * m.phugoid.wn_rad_s
    # the phugoid is near Lanchester's sqrt(2) g / U (which neglects the change of drag with speed)
    assert m.phugoid.wn_rad_s == pytest.approx(math.sqrt(2) * c182.mass.g_fps2 / 168.9, rel=0.25)


@pytest.mark.slow
@pytest.mark.jsbsim
def test_fitted_c172p_and_jsbsim_share_their_modes_at_the_fit_condition():
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.linearise import jsbsim_modes

    a = analytic_modes(load_aircraft("c172p"), 168.9, 1000.0)
    j = jsbsim_modes("c172p", 168.9, 1000.0)
    assert a.short_period.wn_rad_s == pytest.approx(j.short_period.wn_rad_s, rel=0.05)
    assert a.short_period.zeta == pytest.approx(j.short_period.zeta, abs=0.05)
    assert a.phugoid.wn_rad_s == pytest.approx(j.phugoid.wn_rad_s, rel=0.15)
    assert a.trim.controls.thrust == pytest.approx(j.trim.controls.thrust, rel=0.05)
