"""The batched campaign path (issue 25, item 1) gives what the per-sample path gives: Eq. 42 scored through
one kernel over the logged channels equals the Python composition of :func:`harness.judge.cost.jperf` and
:func:`~harness.judge.cost.normalised_cost`; the samples' fast validation refuses what the schema refuses,
with the same line; the column-wise part files hold the rows the per-row tables held."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from harness.judge.cost import desired_vector, jperf, normalised_cost
from harness.judge.metrics import air_relative
from harness.run import prepare_scenario, run_scenario, score
from harness.scenario import load_scenario


def _reference_score(r, desired, model, segments) -> dict:
    """Eq. 42, Eq. 13 and the final errors as the harness scored them before one kernel did (cost_signals
    stacked, each integral of :func:`jperf` over a copy)."""
    t, sig = r.t, r.cost_signals()
    out = {"jperf": jperf(t, sig, desired)}
    ends = [s[0] for s in segments[1:]] + [math.inf]
    total = 0.0
    for (t0, point), t1 in zip(segments, ends):
        i0, i1 = np.searchsorted(t, t0 - 1e-9, "left"), np.searchsorted(t, t1 + 1e-9, "right")
        if i1 - i0 >= 2:
            total += jperf(t[i0:i1], sig[i0:i1], point)
    out["jperf_tracking"] = total
    X, U = model.norm.cost_deviations_to_normalised(sig - desired_vector(desired))
    out["j_normalised"] = normalised_cost(t, X, U)
    air = air_relative(r.channels)
    out["final_U_error_fps"] = float(air["U_fps"][-1] - r.channels["U_ref_fps"][-1])
    out["final_theta_error_deg"] = float(r.channels["theta_deg"][-1] - r.channels["theta_ref_deg"][-1])
    return out


ROOT = Path(__file__).resolve().parents[1]


def _trapezoid(t, sig, desired, scale=None) -> float:
    """Eq. 42 written out in numpy (an integrand, then the trapezoidal rule): independent of the kernels."""
    from controllers.base import QC_PAPER, RC_PAPER

    e = (sig - desired_vector(desired)) / (1.0 if scale is None else scale)
    f = 0.5 * (e * e) @ np.array([*QC_PAPER, *RC_PAPER])
    return float(np.sum(0.5 * np.diff(t) * (f[1:] + f[:-1])))


@pytest.mark.parametrize("path", ["scenarios/engine_fail.yaml", "campaigns/nominal_base.yaml"])
def test_score_equals_the_python_composition_of_eq_42(path):
    # nominal_base: turbulence (the wind logged: an air-relative final error) and doublets (tracking segments)
    sc = load_scenario(ROOT / path)
    sc = sc.model_copy(update={"controllers": sc.controllers[:2], "duration_s": min(sc.duration_s, 25.0)})
    setup = prepare_scenario(sc)
    out = run_scenario(sc)
    for r in out.runs:
        ref = _reference_score(r, setup.desired, setup.model, setup.segments)
        r.info.clear()
        score(r, setup.desired, setup.model, setup.segments)
        for key, want in ref.items():
            assert r.info[key] == pytest.approx(want, rel=1e-12, abs=1e-12), (r.controller, key)
        # and Eq. 42 and Eq. 13 against their definitions, summed in another order
        sig = r.cost_signals()
        assert r.info["jperf"] == pytest.approx(_trapezoid(r.t, sig, setup.desired), rel=1e-9)
        assert r.info["j_normalised"] == pytest.approx(
            _trapezoid(r.t, sig, setup.desired, setup.model.norm.cost_scale()), rel=1e-9)


@pytest.mark.parametrize("name", sorted(p.stem for p in (ROOT / "campaigns").glob("*.yaml")
                                        if "scenario:" in p.read_text()))
def test_a_sample_validated_against_the_shared_fields_is_the_sample_validated_whole(name):
    from harness.campaign.runner import load_campaign

    c = load_campaign(ROOT / "campaigns" / f"{name}.yaml")
    for plant in (None, "jsbsim"):
        for k in sorted({0, 1, c.n_samples // 2, c.n_samples - 1}):
            fast, whole = c.scenario(k, plant), c.scenario_full(k, plant)
            assert fast == whole and fast.model_fields_set == whole.model_fields_set, (name, plant, k)
            assert fast.model_dump() == whole.model_dump()
        assert c._shared[plant or ""] is not None  # the shared fields were taken: the fast path was tested


def test_a_bad_dispersed_value_is_refused_with_the_line_of_the_whole_validation(tmp_path):
    import yaml

    from harness.campaign.runner import CampaignError, load_campaign

    raw = yaml.safe_load((ROOT / "campaigns" / "thrust_scale.yaml").read_text())
    raw["scenario"] = str(ROOT / "scenarios" / "engine_fail.yaml")
    raw["dispersions"]["failures.0.after_s"] = {"uniform": [2, 60]}  # past the 40 s run for some samples
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(raw))
    c = load_campaign(tmp_path / "c.yaml")
    bad = [k for k in range(c.n_samples) if c.values(k)["failures.0.after_s"] > 40]
    assert bad and bad[0] != 0
    c.scenario(0)  # the shared fields are taken from sample 0
    with pytest.raises(CampaignError) as fast:
        c.scenario(bad[0])
    with pytest.raises(CampaignError) as whole:
        c.scenario_full(bad[0])
    assert str(fast.value) == str(whole.value)
    line = str(fast.value)
    assert f"sample {bad[0]} (failures.0.after_s = " in line and "after the end of the run" in line


def test_the_results_table_from_the_parts_in_memory_is_the_table_read_back_from_disk(tmp_path, monkeypatch):
    import pyarrow.parquet as pq
    import yaml

    from harness.campaign import runner

    raw = yaml.safe_load((ROOT / "campaigns" / "nominal_calm.yaml").read_text())
    raw.update(samples=5, controllers=["ndi"], scenario=str(ROOT / "campaigns" / "nominal_calm_base.yaml"))
    raw["dispersions"]["duration_s"] = {"constant": 21}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(raw))
    out = tmp_path / "out"
    hits, real = [], runner.Written.get
    monkeypatch.setattr(runner.Written, "get", lambda self, path: hits.append(real(self, path)) or hits[-1])
    runner.run_campaign(tmp_path / "c.yaml", out, workers=0, batch=2, progress=False, report=False)
    monkeypatch.undo()
    assert hits and all(h is not None for h in hits)  # every part was taken from memory
    c = runner.load_campaign(tmp_path / "c.yaml")
    a = pq.read_table(out / "results.parquet")  # made from the parts in memory, as they were written
    b = pq.read_table(runner.write_results(out, c, tmp_path / "b.parquet"))  # from the part files
    assert a.schema.equals(b.schema, check_metadata=True)
    assert str(a.to_pylist()) == str(b.to_pylist())  # NaN is NaN here (a table of NaNs is not equal to itself)
    # a part replaced since it was kept is read from disk, not from memory
    part = sorted((out / runner.PARTS).glob("*.parquet"))[0]
    written = runner.Written()
    written.add(part, pq.read_table(part))
    assert written.rows == 2 and written.get(part) is not None
    os.utime(part, ns=(1, 1))  # as another process's write would change it
    assert written.get(part) is None
