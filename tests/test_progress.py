"""Progress of the long phases (issue 26 item 2): what each job tells its bar adds up to the bar's total,
so a bar reaches its end when the job does and its time-left estimate counts the work really left."""
from __future__ import annotations

import math
from pathlib import Path

import pandas as pd
import pytest
import yaml

from harness.progress import progress_bar

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


def test_progress_bar_estimates_the_time_left_from_the_average_rate():
    """``average``: the rate is steps over the time since the start, so ``update(0)`` (the elapsed time
    kept ticking) does not upset the estimate."""
    with progress_bar(4, "t", unit="stage", average=True) as bar:
        bar.update(1)
        for _ in range(5):
            bar.update(0)
        d = bar.format_dict
    assert d["unit"] == "stage" and d["n"] == 1 and d["total"] == 4
    assert d["rate"] is None  # no recent-rate estimate: tqdm falls back to n / elapsed


@pytest.mark.slow
def test_training_reports_every_finished_stage_once():
    """train_critic marks the pre-training and each telescopic stage done exactly once, in order."""
    pytest.importorskip("torch")
    from aircraft_models.aircraft import load_aircraft
    from controllers import snac
    from controllers.snac_training import train_critic

    tiny = snac.SNACSettings(dt_s=0.05, stage_step=0.5, samples_per_stage=64, holdout_samples=32, target_steps=20,
                             max_iterations=4, tolerance=1.0, fit_iterations=15, pretrain_iterations=60,
                             pretrain_tolerance=0.2)
    calls: list[tuple[str, float, int, bool]] = []
    train_critic(load_aircraft("cessna182"), tiny, progress=lambda *a: calls.append(a))
    done = [(label, c) for label, c, _, finished in calls if finished]
    assert done == [("pre-training", tiny.domain)] + [(f"|X|<={c:.2f}", c) for c in tiny.stages]
    assert calls[-1][3]  # the last call closes the last stage


@pytest.mark.slow
def test_reproduce_counts_each_case_then_the_report(tmp_path):
    """reproduce() finishes len(scenarios) + 1 units, the report last, and says what it is doing between."""
    from harness.scenario import parse_scenario
    from harness.studies.reproduce import reproduce

    raw = yaml.safe_load((SCENARIOS / "pitch_step_bad_gains.yaml").read_text())
    raw.update(duration_s=5.0, controllers=["ndi"], paper_jperf={"ndi": 4.809e4}, paper_notes={})
    sc = parse_scenario(raw, "pitch_step_bad_gains.yaml")
    calls: list[tuple[int, str]] = []
    reproduce([sc], tmp_path / "rep", progress=lambda done, what: calls.append((done, what)))
    assert sum(d for d, _ in calls) == 2
    assert [w for d, w in calls if d] == ["pitch_step_bad_gains: done", "report written"]
    assert {"pitch_step_bad_gains: flying", "pitch_step_bad_gains: plots", "Fig. 7 margins"} <= {w for _, w in calls}


@pytest.mark.slow
def test_regress_report_counts_one_overlay_per_moved_case_with_a_trace():
    """html_report calls progress once per overlay it draws, which is what overlays_to_draw says."""
    from harness.studies.regress import Case, CaseResult, Moved, html_report, overlays_to_draw

    t = pd.DataFrame({"t_s": [0.0, 0.1], "U_fps": [1.0, 2.0]})
    moved = [Moved("jperf", 1.0, 2.0, 0.1, 10.0)]
    results = [CaseResult(Case("a", "analytic", "ndi", "ok", "pass", {}, trace=t), moved, base_trace=t),
               CaseResult(Case("b", "analytic", "ndi", "ok", "pass", {}, trace=t), []),  # within tolerance
               CaseResult(Case("c", "analytic", "ndi", "ok", "pass", {}), [], missing_baseline=True),
               CaseResult(Case("d", "analytic", "ndi", "ok", "pass", {}, trace=t),
                          [Moved("t_end_s", 1, 2, 0, math.inf)])]
    calls: list[int] = []
    html_report("s", results, [], {}, progress=calls.append)
    assert overlays_to_draw(results) == len(calls) == 2
