"""The plant contract (aircraft_models/plant.py), one suite that every plant passes.

Each test runs on every plant of harness/plants.py: the analytic plant, JSBSim, and any plant added there.
Tolerances are the looser plant's: JSBSim's trim leaves residual accelerations of about
1e-3 ft/s^2 and its engine settles within 0.1 %, where the analytic plant is exact to
round-off; the plant-specific tests (tests/test_plant.py, tests/test_jsbsim_plant.py) hold
each to its own numbers.

| test                         | verifies                                                          |
|------------------------------|-------------------------------------------------------------------|
| conforms_to_protocol         | isinstance(plant, Plant)                                          |
| reset_returns_the_trim       | the first observation is the trim, accelerations near zero        |
| held_trim_stays_put          | the trim controls held 5 s keep U within 0.05 ft/s, theta 0.01 deg |
| reset_to_a_perturbed_state   | the first observation is the requested state                      |
| steps_and_telemetry_finite   | 1 s of steps: finite observations; telemetry finite floats, same keys |
| reset_starts_healthy         | faults set in one run are gone after the next reset               |
| faults_and_atmosphere_act    | a thrust failure reduces the achieved thrust; a headwind is the body wind |
| identical_runs_identical     | the same run twice gives the same trace (same process)            |
| leaving_the_envelope         | a plant leaving its envelope terminates the step with a reason    |
| misuse_raises_plant_error    | step / set_faults / set_atmosphere before reset, a bad dt, use after close |
"""
import math

import numpy as np
import pytest

from aircraft_models.aircraft import load_aircraft
from aircraft_models.failures import HEALTHY, PlantFaults
from aircraft_models.plant import Plant, PlantError
from aircraft_models.states import Controls
from aircraft_models.wind import AtmosphereSpec
from harness import plants

from .conftest import scenario_for

V0, H0 = 168.9, 1000.0
#: every plant of harness/plants.py (JSBSim's tests carry the jsbsim mark)
PLANTS = [pytest.param(n, marks=pytest.mark.jsbsim) if n == "jsbsim" else n for n in plants.names()]


def make(kind: str) -> Plant:
    """Plant ``kind`` as a scenario with the defaults flies it (cessna182 analytic, c172p on JSBSim)."""
    sc = scenario_for("ndi")
    return plants.make_plant(kind, load_aircraft(plants.model_aircraft(sc, kind)))


@pytest.fixture(scope="module", params=PLANTS)
def kind(request):
    return request.param


@pytest.fixture(scope="module")
def plant(kind):
    p = make(kind)
    yield p
    p.close()


@pytest.fixture(scope="module")
def trim(plant):
    return plant.trim(V0, H0)


def fly(plant, trim, command, seconds, dt=0.01, initial=None):
    plant.reset(trim, initial if initial is not None else trim.state)
    return [plant.step(command, dt) for _ in range(int(round(seconds / dt)))]


def test_conforms_to_protocol(plant):
    assert isinstance(plant, Plant)


def test_reset_returns_the_trim(plant, trim):
    obs = plant.reset(trim, trim.state)
    assert obs.state == trim.state
    assert obs.controls == trim.controls
    assert abs(obs.Udot) < 1e-3 and abs(obs.Qdot) < 1e-6
    assert trim.residual < 1e-2


def test_held_trim_stays_put(plant, trim):
    res = fly(plant, trim, trim.controls, 5.0)[-1]
    s = res.observation.state
    assert not res.terminated
    assert s.U == pytest.approx(trim.state.U, abs=0.05)
    assert math.degrees(s.theta - trim.state.theta) == pytest.approx(0.0, abs=0.01)
    assert math.degrees(s.Q) == pytest.approx(0.0, abs=0.01)
    assert res.observation.controls.thrust == pytest.approx(trim.controls.thrust, rel=1e-3)


def test_reset_to_a_perturbed_state(plant, trim):
    x0 = trim.state._replace(U=trim.state.U + 12.5, W=trim.state.W + 0.8, Q=math.radians(0.03),
                             theta=trim.state.theta + math.radians(0.3))
    obs = plant.reset(trim, x0)
    assert obs.state == pytest.approx(tuple(x0), abs=1e-9)
    assert obs.controls.elevator == pytest.approx(trim.controls.elevator, abs=1e-12)
    assert obs.controls.thrust == pytest.approx(trim.controls.thrust, rel=1e-2)


def test_steps_and_telemetry_are_finite(plant, trim):
    cmd = Controls(trim.controls.elevator - math.radians(1.0), trim.controls.thrust + 50.0)
    keys = None
    for res in fly(plant, trim, cmd, 1.0):
        o = res.observation
        assert not res.terminated
        assert all(math.isfinite(v) for v in (*o.state, o.Udot, o.Qdot, *o.controls))
        tel = plant.telemetry()
        assert isinstance(tel, dict) and all(isinstance(v, float) and math.isfinite(v) for v in tel.values())
        keys = keys if keys is not None else set(tel)
        assert set(tel) == keys  # the log's columns do not change mid-run


def test_reset_starts_healthy(plant, trim):
    plant.reset(trim, trim.state)
    plant.set_faults(PlantFaults(thrust_scale=0.5))
    plant.reset(trim, trim.state)
    assert plant.faults == HEALTHY
    res = fly(plant, trim, trim.controls, 0.1)[-1]
    assert res.observation.controls.thrust == pytest.approx(trim.controls.thrust, rel=1e-3)


def test_faults_and_atmosphere_act(plant, trim):
    plant.reset(trim, trim.state)
    plant.set_faults(PlantFaults(thrust_scale=0.66))
    obs = plant.step(trim.controls, 0.01).observation
    assert obs.controls.thrust == pytest.approx(0.66 * trim.controls.thrust, rel=5e-3)
    plant.reset(trim, trim.state)
    spec = AtmosphereSpec.model_validate({"wind": {"headwind_fps": 10.0}})
    plant.set_atmosphere(spec, V0, H0, 0.01, np.random.SeedSequence(0))
    for _ in range(5):
        plant.step(trim.controls, 0.01)
    u, w = plant.wind_body()
    # the earth-frame headwind in body axes (pitched by theta, about 2 deg here)
    assert u == pytest.approx(-10.0, rel=2e-3) and abs(w) < 0.5


def _trace(kind, trim):
    p = make(kind)
    try:
        p.reset(trim, trim.state._replace(U=trim.state.U + 5.0))
        rows = []
        for k in range(100):
            if k == 50:
                p.set_faults(PlantFaults(thrust_scale=0.66))
            cmd = Controls(trim.controls.elevator + math.radians(0.5 * math.sin(0.05 * k)), trim.controls.thrust + k)
            o = p.step(cmd, 0.01).observation
            rows.append((*o.state, o.Udot, o.Qdot, *o.controls, *p.telemetry().values()))
        return np.array(rows)
    finally:
        p.close()


def test_identical_runs_are_identical(kind, trim):
    assert np.array_equal(_trace(kind, trim), _trace(kind, trim))


def test_leaving_the_envelope_terminates(kind, trim):
    import dataclasses

    p = make(kind)
    try:
        p.envelope = dataclasses.replace(p.envelope, theta_max_deg=3.0)
        p.reset(trim, trim.state)
        for _ in range(500):
            res = p.step(Controls(math.radians(-15.0), trim.controls.thrust), 0.01)
            if res.terminated:
                break
        assert res.terminated and "pitch angle" in res.reason
    finally:
        p.close()


def test_misuse_raises_plant_error(kind, trim):
    p = make(kind)
    calm = AtmosphereSpec()
    try:
        with pytest.raises(PlantError, match="before reset"):
            p.step(trim.controls, 0.01)
        with pytest.raises(PlantError, match="before reset"):
            p.set_faults(PlantFaults(thrust_scale=0.5))
        with pytest.raises(PlantError, match="before reset"):
            p.set_atmosphere(calm, V0, H0, 0.01, np.random.SeedSequence(0))
        p.reset(trim, trim.state)
        for dt in (0.0, -0.01, math.nan, math.inf):
            with pytest.raises(PlantError, match="control step"):
                p.step(trim.controls, dt)
    finally:
        p.close()
    p.close()  # closing twice is harmless
    for use in (lambda: p.trim(V0, H0), lambda: p.reset(trim, trim.state), lambda: p.step(trim.controls, 0.01)):
        with pytest.raises(PlantError, match="after close"):
            use()


def test_a_controller_that_raises_at_the_start_ends_the_run_failed_with_its_first_step():
    """The Python loop: a controller raising on its first update is a ``failed`` run saying why, with the
    start logged (trim controls), not an IndexError from a run of no steps."""
    from aircraft_models.analytic import AnalyticPlant
    from harness.loop.simulate import ReferenceSchedule, simulate
    from harness.run import controller_model

    from .conftest import build_controller

    class Raising(type(build_controller("ndi"))):  # no compiled form: the Python loop flies it
        compiled = None

        def update(self, t, obs, ref, dt):
            raise ValueError("no inverse at this state")

    c182 = load_aircraft("cessna182")
    plant = AnalyticPlant(c182)
    trim = plant.trim(168.9, 1000.0)
    ndi = build_controller("ndi")
    ctrl = Raising.__new__(Raising)
    ctrl.__dict__.update(ndi.__dict__)
    r = simulate(plant, ctrl, controller_model(c182, 168.9, 1000.0), trim, trim.state, ReferenceSchedule(trim),
                 1.0, 0.01)
    assert r.status == "failed" and "controller raised at t = 0.00 s: ValueError: no inverse" in r.reason
    assert len(r.t) == 1 and r.t_end == 0.0 and math.isclose(r.channels["U_fps"][0], trim.state.U, rel_tol=1e-9)
