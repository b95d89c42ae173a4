"""Record the judging fixture (tests/data/judge_runs.npz, judge_runs.json) read by
tests/test_judge_fixture.py: the channels the metrics read of a few analytic runs (float32, read back as
float64) and the metrics, criteria and verdicts the installed code computes from exactly those stored
values, plus detect_oscillation on the test's synthetic signals.

It was run once, at commit 624d62c (before the judging was made fast), so that the test compares the
current implementation against that one's values. Re-running it after a change to harness/judge/metrics.py
makes the test compare the code with itself: do it only for an intended change of a metric's meaning.

    PYTHONPATH=$PWD python tests/data/make_judge_fixture.py
"""
from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from harness.judge.detector import detect_oscillation
from harness.run import run_scenario
from harness.scenario import load_scenario
from tests.test_judge_fixture import rejudge, stored_run, synthetic

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
#: (scenario, controller, samples kept or None): a sustained limit cycle (and the same cut short as
#: diverged), sensor noise (one sustained nz), turbulence, a failure, initial offsets, a doublet, a stuck
#: surface, failing and passing verdicts
RUNS = [("pitch_step_bad_gains", "ndi", None), ("pitch_step_bad_gains", "ndi", 1500), ("sensor_noise", "ndi", None),
        ("sensor_noise", "ndi+abc", None), ("turbulence", "ndi", None), ("engine_fail", "snac_ndi+abc", None),
        ("offset_regulation", "snac_ndi", None), ("velocity_doublet", "snac_ndi_sensed", None),
        ("stuck_elevator", "ndi", None)]
#: what run_metrics reads
CHANNELS = ("U_fps", "W_fps", "Q_dps", "theta_deg", "U_ref_fps", "theta_ref_deg", "elevator_deg",
            "elevator_cmd_deg", "thrust_cmd_lbf", "wind_u_fps", "wind_w_fps")
TELEMETRY = ("ku", "kq", "ktheta", "gain_rejections", "abc_w_velocity", "abc_w_pitch")


def _float(v):
    return float(v) if math.isfinite(float(v)) else repr(float(v))


def main() -> None:
    arrays: dict[str, np.ndarray] = {}
    records = []
    outcomes = {}
    for i, (name, ctrl, cut) in enumerate(RUNS):
        if name not in outcomes:
            outcomes[name] = run_scenario(load_scenario(ROOT / "scenarios" / f"{name}.yaml"))
        o = outcomes[name]
        r = next(x for x in o.runs if x.controller == ctrl)
        n = cut or len(r.t)
        arrays[f"{i}/t"] = r.t[:n]
        for k in CHANNELS:
            if k in r.channels:
                arrays[f"{i}/channels/{k}"] = r.channels[k][:n].astype(np.float32)
        for k in TELEMETRY:
            if k in r.telemetry:
                arrays[f"{i}/telemetry/{k}"] = r.telemetry[k][:n].astype(np.float32)
        info = {k: v for k, v in r.info.items() if k in ("jperf", "j_normalised", "jperf_tracking")}
        record = {"scenario": name, "controller": ctrl, "status": "diverged" if cut else r.status,
                  "alpha_trim": o.plant_trim.alpha, "info": {k: _float(v) for k, v in info.items()}}
        judged = rejudge(stored_run(i, record, arrays), name, o.plant_trim.alpha)
        record.update(metrics={k: _float(v) for k, v in judged.metrics.items()}, verdict=judged.verdict,
                      passed={k: e["passed"] for k, e in judged.criteria.items()})
        records.append(record)
    osc = {key: {k: v if isinstance(v, (bool, int)) else _float(v)
                 for k, v in dataclasses.asdict(detect_oscillation(t, y)).items()}
           for key, (t, y) in synthetic().items()}
    np.savez_compressed(HERE / "judge_runs.npz", **arrays)
    (HERE / "judge_runs.json").write_text(json.dumps({"runs": records, "oscillation": osc}, indent=1) + "\n")


if __name__ == "__main__":
    main()
