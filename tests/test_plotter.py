"""The figures drawn in child processes, one a figure (harness.report.plotter): the same PNGs as drawn in-process,
a child's error raised in the parent, a dead child's figure drawn in the parent, and no child left behind."""
from __future__ import annotations

import os
import signal

import pytest

from harness.report.plots import plot_outcome
from harness.report.plotter import Plotter
from harness.run import run_scenario
from harness.scenario import parse_scenario

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="the plotter forks")

STEP = {"name": "plotter", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0},
        "duration_s": 4.0, "commands": [{"channel": "theta", "time_s": 1.0, "size": 0.5}], "controllers": ["ndi"],
        "analysis": {"margins": False}}


@pytest.fixture(scope="module")
def outcome():
    return run_scenario(parse_scenario(STEP))


def started() -> Plotter:
    p = Plotter.start()
    if p is None:
        pytest.skip("one core: the plotter draws in-process")
    return p


def gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


@pytest.mark.slow
def test_the_child_draws_the_figures_drawn_in_process(outcome, tmp_path):
    (tmp_path / "here").mkdir()
    (tmp_path / "there").mkdir()
    here = plot_outcome(outcome, tmp_path / "here")
    p = started()
    pids = p.pids
    assert len(pids) == 2  # one child a figure
    try:
        p.draw(outcome, tmp_path / "there")
        there = p.wait()
    finally:
        p.close()
    assert [q.name for q in there] == [q.name for q in here] == ["response.png", "telemetry.png"]
    for a, b in zip(here, there):
        assert a.read_bytes() == b.read_bytes()
    assert all(gone(pid) for pid in pids)


@pytest.mark.slow
def test_the_childs_error_is_raised_in_the_parent(outcome, tmp_path):
    p = started()
    try:
        p.draw(outcome, tmp_path / "no" / "such" / "folder")
        with pytest.raises(FileNotFoundError):
            p.wait()
    finally:
        p.close()


@pytest.mark.slow
@pytest.mark.parametrize("dead", [[0], [1], [0, 1]], ids=["response", "telemetry", "both"])
def test_a_dead_childs_figure_is_drawn_here(outcome, tmp_path, dead):
    p = started()
    try:
        for i in dead:
            pid = p._children[i].pid
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            p._children[i].pid = None
        p.draw(outcome, tmp_path)
        assert [q.name for q in p.wait()] == ["response.png", "telemetry.png"]
    finally:
        p.close()
    assert (tmp_path / "response.png").stat().st_size > 0 and (tmp_path / "telemetry.png").stat().st_size > 0


def test_close_without_a_job_ends_the_child(outcome):
    p = started()
    pids = p.pids
    p.close()
    p.close()  # twice: harmless
    assert pids and all(gone(pid) for pid in pids)
