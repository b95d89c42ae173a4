"""Golden-trace regression: every analytic scenario in scenarios/ flies as it did when its golden
trace (tests/golden/<scenario>.csv.gz, every 10th sample) was written.

Regenerate after an intended change with ``pytest tests/test_golden.py --update-golden``;
a mismatch writes ``<scenario>.mismatch.csv.gz`` beside the golden file for inspection.
"""
from pathlib import Path

import pandas as pd
import pytest

from harness.judge.compare import REGRESSION_TOLERANCE, compare_traces
from harness.report.results import timeseries
from harness.run import run_scenario
from harness.scenario import load_scenario

ROOT = Path(__file__).parents[1]
GOLDEN = Path(__file__).parent / "golden"
SCENARIOS = sorted(p for p in (ROOT / "scenarios").glob("*.yaml") if load_scenario(p).plant == "analytic")
COLUMNS = ["controller", "t_s", *REGRESSION_TOLERANCE]


def _trace(path: Path) -> pd.DataFrame:
    df = timeseries(run_scenario(load_scenario(path)))
    return df[df.index % 10 == 0][COLUMNS].reset_index(drop=True)


@pytest.mark.slow
@pytest.mark.parametrize("path", SCENARIOS, ids=[p.stem for p in SCENARIOS])
def test_scenario_matches_golden_trace(path, request):
    trace = _trace(path)
    golden = GOLDEN / f"{path.stem}.csv.gz"
    if request.config.getoption("--update-golden"):
        GOLDEN.mkdir(exist_ok=True)
        trace.to_csv(golden, index=False, float_format="%.10g")
        pytest.skip(f"wrote {golden.name}")
    assert golden.exists(), f"no golden trace {golden.name}: run pytest {__file__} --update-golden"
    diffs = compare_traces(pd.read_csv(golden), trace)
    if diffs:
        trace.to_csv(GOLDEN / f"{path.stem}.mismatch.csv.gz", index=False, float_format="%.10g")
    assert not diffs, "\n".join(map(str, diffs))
