import numpy as np
import pandas as pd

from harness.judge.compare import compare_traces


def _df(theta):
    t = np.arange(len(theta)) * 0.1
    return pd.DataFrame({"controller": "ndi", "t_s": t, "theta_deg": theta})


def test_reports_worst_time_delta_reference_and_value():
    ref = _df(np.zeros(50))
    cand = ref.copy()
    cand.loc[30, "theta_deg"] = 0.5
    (d,) = compare_traces(ref, cand, {"theta_deg": 1e-3})
    assert (d.channel, d.t_s, d.delta, d.reference, d.value) == ("theta_deg", 3.0, 0.5, 0.0, 0.5)
    assert compare_traces(ref, ref.copy(), {"theta_deg": 0.0}) == []


def test_nan_in_one_trace_and_a_shorter_run_are_differences():
    ref = _df(np.zeros(10))
    cand = ref.copy()
    cand.loc[4, "theta_deg"] = np.nan
    assert compare_traces(ref, cand, {"theta_deg": 1.0})[0].t_s == 0.4
    assert compare_traces(ref, ref.iloc[:5], {"theta_deg": 1.0})[0].channel == "t_s"
