"""Reports a flight-control engineer reads without asking (issue 26): campaign axes and columns named by the
scenario schema's own label and unit, criteria as "62 of 200 (31%)", the report's order, an all-zero telemetry
panel not drawn, units on the telemetry axes, the regress page's noise hidden, the reproduction notes as
footnotes."""
from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from harness.campaign.report import criteria_summary, field_label, html_page, influence, markdown, metric_unit

BASE = {"name": "b", "commands": [{"channel": "U", "time_s": 1.0, "size": 5.0},
                                  {"channel": "theta", "time_s": 5.0, "size": 2.0}],
        "failures": [{"kind": "thrust_scale", "factor": 0.7, "after_s": 3.0},
                     {"kind": "elevator_offset", "offset_deg": 1.0}],
        "sensors": [{"signal": "Q", "noise_sigma": 0.1}, {"signal": "theta", "noise_sigma": 0.05}]}


@pytest.mark.parametrize("path, label, unit", [
    ("failures.0.factor", "thrust_scale failure: factor", "\u00d7 healthy"),
    ("failures.0.after_s", "thrust_scale failure: onset time", "s"),
    ("failures.1.offset_deg", "elevator_offset failure: surface bias", "deg"),
    ("commands.0.size", "command 1 (U): step size", "ft/s"),  # the unit follows the command's channel
    ("commands.1.size", "command 2 (theta): step size", "deg"),
    ("sensors.0.noise_sigma", "Q sensor: white-noise standard deviation", "deg/s"),  # "signal units": Q's
    ("sensors.1.noise_sigma", "theta sensor: white-noise standard deviation", "deg"),
    ("initial_offset.U_fps", "initial offset: U", "ft/s"),  # no description: the name's suffix
    ("trim.airspeed_fps", "trim: true airspeed", "ft/s"),
    ("gains.ku", "gains: ku", "1/s"),
    ("no_such.field", "no_such.field", ""),  # a path the schema does not know is its own label
])
def test_a_dispersed_field_is_named_by_the_schemas_label_and_unit(path, label, unit):
    got = field_label(BASE, path)
    assert got[:2] == (label, unit)


def test_metric_units_come_from_the_name_suffix():
    assert metric_unit("settling_time_U_s") == "s" and metric_unit("overshoot_theta_pct") == "%"
    assert metric_unit("abc_w_pitch_max_dps2") == "deg/s^2" and metric_unit("handling_bandwidth_rad_s") == "rad/s"
    assert metric_unit("jperf") == ""


def _table() -> pd.DataFrame:
    rng = np.random.default_rng(0)
    n = 20
    factor = np.linspace(0.2, 0.9, n)
    onset = rng.permutation(np.linspace(2, 15, n))
    rows = []
    for ctrl in ("ndi+abc", "snac_ndi+abc"):
        for k in range(n):
            # the margin rises with the factor alone: below 0.5 the run fails steady_state_error_U_fps
            margin = (factor[k] - 0.5) / 0.5
            ok = margin >= 0
            rows.append({"sample": k, "seed": k, "failures.0.factor": factor[k], "failures.0.after_s": onset[k],
                         "controller": ctrl, "plant": "analytic", "status": "ok", "reason": "",
                         "verdict": "pass" if ok else "fail",
                         "verdict_reason": "" if ok else "steady_state_error_U_fps 2 > 1", "jperf": 1.0 + k,
                         "metrics.steady_state_error_U_fps": 1 - margin, "metrics.overshoot_U_pct": 5.0,
                         "criteria.steady_state_error_U_fps.passed": ok,
                         "criteria.steady_state_error_U_fps.margin_nd": margin,
                         "criteria.overshoot_U_pct.passed": True, "criteria.overshoot_U_pct.margin_nd": 0.8})
    df = pd.DataFrame(rows)
    for c in df:
        if c.endswith(".passed"):
            df[c] = df[c].astype("boolean")
    return df


def _campaign():
    spec = SimpleNamespace(name="t", description="", sampling="random", seed=1, dispersions={}, grid={})
    return SimpleNamespace(spec=spec, paths=["failures.0.factor", "failures.0.after_s"], n_samples=20,
                           scenario_path="base.yaml", source="c.yaml", base=BASE)


def test_criteria_read_as_a_count_of_runs_and_its_share():
    df = _table()
    head, rows = criteria_summary(df)
    assert head[1:] == ["ndi+abc", "snac_ndi+abc"]
    first = rows[0]  # the criterion failed most comes first
    n_fail = int((df["controller"].eq("ndi+abc") & df["verdict"].eq("fail")).sum())
    assert first[0] == "steady_state_error_U_fps"
    assert first[1] == f"{n_fail} of 20 ({100 * n_fail / 20:.0f}%)"
    assert rows[1] == ["overshoot_U_pct", "0 of 20 (0%)", "0 of 20 (0%)"]
    # a run where a criterion was not judged is not counted
    df.loc[0, "criteria.overshoot_U_pct.passed"] = pd.NA
    assert criteria_summary(df)[1][1][1] == "0 of 19 (0%)"


def test_influence_finds_the_parameter_that_orders_the_margin():
    df = _table()
    g = df[df["controller"] == "ndi+abc"]
    margin = g["criteria.steady_state_error_U_fps.margin_nd"].to_numpy()
    assert influence(g["failures.0.factor"], margin) > 0.9
    assert influence(g["failures.0.after_s"], margin) < 0.5
    # an effect at both ends (a step of either sign) counts too, which a rank correlation would miss
    x = pd.Series(np.linspace(-1, 1, 40))
    assert influence(x, -np.abs(x.to_numpy())) > 0.8 and abs(np.corrcoef(x, -np.abs(x))[0, 1]) < 0.1
    assert math.isnan(influence(pd.Series([1.0, 2.0]), np.array([0.1, 0.2])))


def test_campaign_report_opens_with_pass_rate_then_where_it_fails_then_worst_samples():
    df = _table()
    md = markdown(_campaign(), df, "analytic", {})
    order = [md.index(h) for h in ("## Pass rate", "## Where it fails", "## Worst samples",
                                   "## Metrics (median [5%, 95%])")]
    assert order == sorted(order)
    # the map's parameters, by the stated measure, named by their labels
    assert "The parameters that matter most are thrust_scale failure: factor (\u03b7\u00b2 " in md
    assert "\u03b7\u00b2 of the margin's ranks" in md
    worst_head = next(line for line in md.split("## Worst samples")[1].splitlines() if line.startswith("| sample"))
    assert worst_head.startswith("| sample | thrust_scale failure: factor [\u00d7 healthy] | thrust_scale failure: "
                                 "onset time [s] | verdict |")
    assert "harness campaign c.yaml --sample 0 --export sample_0.yaml && harness run sample_0.yaml" in md
    # the metric table comes grouped and folded
    assert "<details><summary>step responses (2)</summary>" in md and "<summary>costs (1)</summary>" in md
    assert "| overshoot_U_pct | % |" in md
    page = html_page(_campaign(), df, "analytic", {})
    assert page.index("<h2>Pass rate</h2>") < page.index("<h2>Where it fails</h2>") < page.index("<h2>Worst samples")
    assert "<th>thrust_scale failure: onset time [s]</th>" in page and "<th>failures.0.after_s</th>" not in page
    assert "<details><summary>step responses (2)</summary>" in page


def _outcome(rejections: np.ndarray) -> SimpleNamespace:
    t = np.linspace(0, 5, 51)
    run = SimpleNamespace(controller="snac_ndi", verdict="pass", t=t,
                          telemetry={"ku": 0.2 + 0.01 * t, "kq": np.ones_like(t), "gain_rejections": rejections})
    sc = SimpleNamespace(name="s", commands=[], failures=[], duration_s=5.0,
                         ndi=SimpleNamespace(pitch_rate_feedback="eq34"))
    return SimpleNamespace(runs=[run], scenario=sc)


def test_an_all_zero_telemetry_signal_gets_no_panel_and_every_axis_has_a_unit():
    import matplotlib.pyplot as plt

    from harness.report.plots import empty_signals, telemetry_figure, telemetry_label

    out = _outcome(np.zeros(51))
    assert empty_signals(out) == ["gain_rejections"]
    fig = telemetry_figure(out)
    labels = [ax.get_ylabel().replace("\n", " ") for ax in fig.axes if ax.get_visible()]
    plt.close(fig)
    assert labels == ["ku, velocity gain [1/s]", "kq, pitch-rate gain [1/s^2]"]
    assert any("not drawn, zero throughout every run: gain_rejections" in t.get_text() for t in fig.texts)
    rejected = _outcome(np.r_[np.zeros(30), np.ones(21)])  # one rejection: the panel is drawn
    assert empty_signals(rejected) == []
    fig = telemetry_figure(rejected)
    assert sum(ax.get_visible() for ax in fig.axes) == 3
    plt.close(fig)
    assert telemetry_label("kq", "eq23") == "kq, pitch-rate gain [1/s]" and telemetry_label("x") == "x [?]"


def test_regress_page_hides_moves_below_the_stated_noise_threshold():
    from harness.studies.regress import NOISE_RATIO, Moved, _largest_move

    assert _largest_move(Moved("jperf", 1.0, 1.0, 1.0, 0.0005)) == f"< {NOISE_RATIO:g}"
    assert _largest_move(Moved("jperf", 1.0, 1.1, 1.0, 0.2)) == "jperf: 0.2"
    assert _largest_move(None) == "-"


def test_reproduction_notes_are_footnotes_shared_by_rows_with_the_same_note():
    from harness.studies.reproduce import Row, footnotes, html_page, markdown

    long = "a long note that explains why the cost here differs from the paper, in a full sentence"
    rows = [Row("c", "ndi", "ok", 1.0, 1.0, long, "pass"), Row("c", "ndi+abc", "ok", 2.0, 1.0, "", "pass"),
            Row("d", "ndi", "ok", 1.0, 1.0, long, "pass"), Row("d", "snac", "ok", 1.0, 1.0, "another", "pass")]
    assert footnotes(rows) == ([1, None, 1, 2], [long, "another"])
    md = markdown(rows, [], "analytic", fig7=[])
    table = [line for line in md.splitlines() if line.startswith("| c |") or line.startswith("| d |")]
    assert all(long not in line for line in table) and table[0].endswith("| [1](#note-1) |")
    assert f'1. <a id="note-1"></a>{long}' in md and '2. <a id="note-2"></a>another' in md
    page = html_page(rows, [], Path("."), "analytic", fig7=[])
    assert '<td><a href="#note-1">[1]</a></td></tr>' in page and f"<li id='note-1'>{long}</li>" in page
    assert page.count(long) == 1


def test_run_margins_over_whole_columns_agree_with_the_robustness_of_each_run():
    from harness.campaign.report import margins
    from harness.falsify.objective import PENALTY, UNMEASURED, robustness

    df = pd.DataFrame({
        "controller": ["a"] * 6, "status": ["ok", "ok", "diverged", "ok", "ok", "failed"],
        "verdict": ["pass", "fail", "fail", "fail", "undetermined", "fail"],
        "metrics.x": [1.0, 1.0, 1.0, 1.0, 1.0, np.nan],  # the last never flew (its trim failed)
        "criteria.a.passed": pd.array([True, False, True, None, None, None], dtype="boolean"),
        "criteria.a.margin_nd": [0.4, -0.2, 0.3, np.nan, np.nan, np.nan],
        "criteria.flag.passed": pd.array([True, True, True, False, None, None], dtype="boolean"),
        "criteria.flag.margin_nd": [np.nan] * 6,  # a discrete criterion: no continuous margin
    })
    got = margins(df)
    records = df.astype(object).where(df.notna(), None).to_dict("records")
    for i in range(5):
        want = robustness([records[i]])
        assert got.loc[i, "margin"] == pytest.approx(want.margin) and got.loc[i, "criterion"] == (want.criterion or "")
    assert list(got["margin"][:5]) == pytest.approx([0.4, -0.2, PENALTY, PENALTY, UNMEASURED])
    assert list(got["criterion"][:5]) == ["a", "a", "status", "flag", ""]
    assert math.isnan(got.loc[5, "margin"])


def test_fidelity_channel_tables_carry_each_channels_unit():
    from harness.studies.fidelity import channel_unit

    assert [channel_unit(c) for c in ("U_fps", "thrust_lbf", "ku", "ktheta", "abc_w_pitch", "gain_rejections")] == \
        ["ft/s", "lbf", "1/s", "1/s^2", "deg/s^2", "count"]
    assert channel_unit("kq", SimpleNamespace(ndi=SimpleNamespace(pitch_rate_feedback="eq23"))) == "1/s"


def test_the_flown_cell_names_the_floor_the_run_used_on_each_plant():
    """A SNAC-NDI run on JSBSim models the c172p, whose data sets its own gain floor (docs/snac.md): the
    reproduction's *flown* cell says that floor, not the schema's default; a scenario's own floor wins."""
    from harness.api import scenario_with
    from harness.scenario import load_scenario
    from harness.studies.reproduce import variant_of

    sc = load_scenario(Path(__file__).parents[1] / "scenarios" / "engine_fail.yaml")
    assert "floor 0.1/0.5/1" in variant_of(sc, "snac_ndi+abc", "analytic")
    assert "floor 0.14/1/2" in variant_of(sc, "snac_ndi+abc", "jsbsim")
    own = scenario_with(sc, snac_ndi={"min_gains": {"ku": 0.0, "kq": 0.0, "ktheta": 0.0}})
    assert "k > 0" in variant_of(own, "snac_ndi+abc", "jsbsim")


def test_report_prose_shows_code_and_emphasis_not_markdown_marks():
    from harness.report.htmlpage import inline_md

    html = inline_md("*Literal*: `min_gains` 0 (k > 0), 2 * 3")
    assert html == "<em>Literal</em>: <code>min_gains</code> 0 (k &gt; 0), 2 * 3"
