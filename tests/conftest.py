import math
import os
import shutil
import tempfile

import pytest

from aircraft_models.aircraft import load_aircraft
from aircraft_models.trim import trim_level_flight
from harness.run import controller_model


@pytest.fixture(scope="session")
def c182():
    return load_aircraft("cessna182")


@pytest.fixture(scope="session")
def c182_trim(c182):
    return trim_level_flight(c182, 168.9, 1000.0)


@pytest.fixture(scope="session")
def c182_model(c182):
    return controller_model(c182, 168.9, 1000.0)


@pytest.fixture(scope="session")
def loopback_cluster():
    """One dask ``LocalCluster`` on 127.0.0.1 (one worker process of one thread) for the tests that compare a
    cluster's rows with the process pool's: started once a session, its worker importing the harness once.
    A test that takes it is marked ``xdist_group("loopback_cluster")`` (they then run on one pytest worker)."""
    pytest.importorskip("dask.distributed")
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        yield cluster


def table3_initial(trim, row: int):
    """Table 3 initial conditions (physical), from the Table 2 scales."""
    s = trim.state
    return {
        1: s._replace(U=s.U + 12.5),
        2: s._replace(U=s.U - 25.0),
        3: s._replace(U=s.U + 12.5, W=s.W + 0.2 * 4.17, Q=math.radians(0.2 * 0.154),
                      theta=s.theta + math.radians(0.2 * 1.49)),
        4: s._replace(U=s.U + 25.0),
    }[row]


def pytest_configure(config):
    """The user cache (aircraft_models.cache: JSBSim's thrust maps and trim linearisations, trained critics) in
    a folder of this session, made by the process that starts the session and inherited by pytest-xdist's
    workers: what one test computes the others read, nothing is read from or written to the user's own cache
    (each session starts cold, as CI does), and the folder goes at the end. numba's cache is its own
    ($NUMBA_CACHE_DIR), untouched."""
    from aircraft_models.cache import CACHE_ENV

    if not hasattr(config, "workerinput"):
        config.session_cache = tempfile.mkdtemp(prefix="harness-tests-cache-")
        os.environ[CACHE_ENV] = config.session_cache


def pytest_unconfigure(config):
    if getattr(config, "session_cache", None):
        shutil.rmtree(config.session_cache, ignore_errors=True)


def pytest_addoption(parser):
    parser.addoption("--update-golden", action="store_true", help="rewrite tests/golden/*.csv.gz")


def scenario_for(controller: str, aircraft: str = "cessna182", **fields):
    """A scenario file's contents with everything else at the schema's defaults (what a user flies)."""
    from harness.scenario import parse_scenario

    return parse_scenario({"name": "t", "aircraft": aircraft, "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0},
                           "duration_s": 1.0, "controllers": [controller], **fields})


def build_controller(controller: str, aircraft: str = "cessna182", **fields):
    """``controller`` built as `harness run` builds it: scenario -> settings -> registry."""
    from controllers import registry
    from harness.run import controller_settings

    sc = scenario_for(controller, aircraft, **fields)
    return registry.build(controller, controller_settings(sc, load_aircraft(sc.aircraft)))


def default_inversion(model):
    """NDI's inversion with the schema's default inverse and pitch-rate feedback."""
    from controllers.ndi import NDIInversion
    from harness.scenario import NDISpec

    spec = NDISpec()
    return NDIInversion(model, spec.inverse, spec.pitch_rate_feedback)


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist, the slow tests are handed out first: the longest ones (a critic's retraining, the
    JSBSim envelope grid) then run beside the many short ones instead of alone at the end. Each worker
    collects, so every worker reorders the same way (xdist requires identical collections); a run in one
    process (`-n 0`) keeps the file order, and with it each module-scoped fixture set up once."""
    if hasattr(config, "workerinput"):
        items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: file order within each
