"""``harness fidelity``: the same controllers and model on the analytic plant and on JSBSim, with
per-channel verdicts against tolerances; the exit code follows the verdict."""
import json

import pytest
import yaml

from harness.cli.main import main

BASE = {"name": "fid", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 6.0, "dt_s": 0.01, "controllers": ["ndi", "ndi+abc"]}


def _run(tmp_path, *options, **extra):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump({**BASE, **extra}))
    out = tmp_path / "fid"
    rc = main(["fidelity", str(path), "--out", str(out), "--no-open-loop", *options])
    report = json.loads((out / "fidelity.json").read_text())
    return rc, report, out


@pytest.mark.jsbsim
@pytest.mark.slow
def test_held_trim_passes_and_a_step_fails_on_thrust_with_the_exit_code_following(tmp_path):
    """At trim the fitted model and the FDM agree (both hold it); a thrust-hungry velocity step
    exposes the engine dynamics the 3-DOF model lacks: over a tight thrust tolerance it fails, and
    says on which channel, where and by how much."""
    rc, held, out = _run(tmp_path)
    assert rc == 0 and held["verdict"] == "pass"
    row = held["rows"][0]
    assert row["status_analytic"] == row["status_jsbsim"] == "ok"
    assert row["channels"]["U_fps"]["max_abs"] < 0.1 and row["channels"]["theta_deg"]["max_abs"] < 0.01  # 0.086, 0.004
    assert row["channels"]["U_fps"]["rms"] <= row["channels"]["U_fps"]["max_abs"]
    assert {"ku", "abc_w_velocity"} <= set(held["rows"][1]["channels"])  # the controllers' internals
    assert held["rows"][1]["channels"]["abc_w_velocity"]["verdict"] == "-"  # reported, not judged by default
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= 3  # states, controls, internals: embedded
    assert "JSBSim - analytic" in (out / "report.md").read_text() or "JSBSim minus analytic" in html
    assert (out / "states.png").exists() and "![states](states.png)" in (out / "report.md").read_text()

    step = {"commands": [{"channel": "U", "time_s": 1.0, "size": 10.0}]}
    rc, tight, _ = _run(tmp_path, "--tolerance", "thrust_lbf=5/2", **step)
    thrust = tight["rows"][0]["channels"]["thrust_lbf"]
    assert rc == 1 and tight["verdict"] == "fail" and thrust["verdict"] == "fail"
    assert thrust["max_abs"] > 5.0 and 1.0 < thrust["t_max_s"] <= 6.0
    assert thrust["tolerance_max"] == 5.0 and thrust["tolerance_rms"] == 2.0
    rc, loose, _ = _run(tmp_path, "--tolerance", "thrust_lbf=500", "--tolerance", "theta_deg=5",
                        "--tolerance", "Q_dps=5", "--tolerance", "ku=1", **step)
    assert rc == 0 and loose["verdict"] == "pass"
    assert loose["rows"][0]["channels"]["ku"]["verdict"] == "pass"


def test_bad_fidelity_input_exits_2(tmp_path, capsys):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(BASE))
    assert main(["fidelity"]) == 2
    assert main(["fidelity", str(path), "--tolerance", "thrust_lbf=lots", "--out", str(tmp_path / "o")]) == 2
    assert "--tolerance 'thrust_lbf=lots'" in capsys.readouterr().err
    assert main(["fidelity", "--model", "no_such_aircraft", "--out", str(tmp_path / "o")]) == 2
    assert main(["fidelity", "--model", "c172p", "--airspeeds", "120,fast", "--out", str(tmp_path / "o")]) == 2
    assert "--airspeeds '120,fast'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _check_open_loop_report(out, rc: int, envelope: dict) -> None:
    """The open-loop report of ``harness fidelity --model c172p`` over ``envelope``: a case at every grid point,
    every quantity judged with its numbers carried, every case passing (the shipped model, issue 22)."""
    report = json.loads((out / "fidelity.json").read_text())
    cases = report["open_loop"]
    grid = {(V, h) for V in envelope["airspeed_fps"] for h in envelope["altitude_ft"]}
    assert {(c["airspeed_fps"], c["altitude_ft"]) for c in cases} == grid and len(cases) == len(grid)
    assert report["open_loop_envelope"] == {k: list(v) for k, v in envelope.items()}
    assert rc == 0 and report["verdict"] == "pass"
    for c in cases:
        q = {r["quantity"]: r for r in c["rows"]}
        assert {"thrust_lbf", "alpha_deg", "elevator_deg", "sp_wn_rad_s", "sp_zeta", "ph_wn_rad_s", "ph_zeta"} == set(q)
        for r in q.values():  # every number is carried: the difference in tolerances too
            assert r["ratio"] == pytest.approx(r["difference"] / r["tolerance"])
        assert c["verdict"] == "pass", c
        # the phugoid judged is the one JSBSim flies; its FGLinearization's is kept beside it
        assert {"wn_rad_s", "zeta", "fit_rms_fps"} <= set(c["fglinearization_phugoid"])
        assert c["verdict"] == ("pass" if all(r["verdict"] == "pass" for r in c["rows"]) else "fail")
        assert c["failed"] == [r["quantity"] for r in c["rows"] if r["verdict"] == "fail"]
    V, h = min(envelope["airspeed_fps"]), min(envelope["altitude_ft"])
    html = (out / "report.html").read_text()
    assert "what it verifies" in html and f"Case {V:g} ft/s, {h:g} ft" in html and "data:image/png;base64," in html
    assert (out / "envelope_map.png").exists()
    assert "![envelope map](envelope_map.png)" in (out / "report.md").read_text()


@pytest.mark.slow
@pytest.mark.jsbsim
def test_open_loop_report_sets_both_plants_modes_at_the_envelope_grids_corners(tmp_path):
    """The grid's four corners, its slowest and fastest airspeeds at its lowest and highest altitudes: where the
    fitted model is furthest from its anchor (the whole grid is the nightly test below)."""
    from harness.studies.fidelity import ENVELOPE

    corners = {k: (min(v), max(v)) for k, v in ENVELOPE.items()}
    out = tmp_path / "ol"
    rc = main(["fidelity", "--model", "c172p", "--out", str(out),
               "--airspeeds", ",".join(f"{v:g}" for v in corners["airspeed_fps"]),
               "--altitudes", ",".join(f"{v:g}" for v in corners["altitude_ft"])])
    _check_open_loop_report(out, rc, corners)


@pytest.mark.slow
@pytest.mark.nightly  # 20 grid points, FGLinearization about 2.5-5 s each: 1.5-4 minutes (the nightly workflow)
@pytest.mark.jsbsim
def test_open_loop_report_sets_both_plants_modes_across_the_envelope_grid(tmp_path):
    from harness.studies.fidelity import ENVELOPE

    out = tmp_path / "ol"
    rc = main(["fidelity", "--model", "c172p", "--out", str(out)])
    assert len(ENVELOPE["airspeed_fps"]) * len(ENVELOPE["altitude_ft"]) == 20
    _check_open_loop_report(out, rc, ENVELOPE)


# -- open loop over the grid: tolerances, the envelope map and the compact report, from synthetic cases ---------
def _case(V, h, errors=None, error=""):
    """A synthetic open-loop case: each quantity's JSBSim value 1.0 (thrust 200 lbf) and the analytic value off
    by ``errors[q]`` tolerances (default 0.5); ``error``: a plant could not trim."""
    from harness.studies.fidelity import OPEN_LOOP_TOLERANCE, _judge

    if error:
        return {"airspeed_fps": V, "altitude_ft": h, "rows": [], "error": error, "failed": [], "verdict": "fail"}
    rows = []
    for q, t in OPEN_LOOP_TOLERANCE.items():
        ref = 200.0 if q == "thrust_lbf" else 1.0
        rows.append(_judge(q, ref + (errors or {}).get(q, 0.5) * (t["abs"] + t["rel"] * ref), ref))
    failed = [r["quantity"] for r in rows if r["verdict"] != "pass"]
    return {"airspeed_fps": V, "altitude_ft": h, "rows": rows, "error": "", "failed": failed,
            "verdict": "fail" if failed else "pass"}


def _grid_cases():
    """2 airspeeds x 2 altitudes: one passing point, one over on the phugoid, one under on thrust, one untrimmed."""
    return [_case(120.0, 1000.0), _case(200.0, 1000.0, {"ph_wn_rad_s": 1.5}),
            _case(120.0, 8000.0, {"thrust_lbf": -2.0, "alpha_deg": -0.9}),
            _case(200.0, 8000.0, error="JSBSim cannot trim: no steady state")]


def test_open_loop_tolerances_are_the_issues_targets():
    """Trim thrust within 2% of JSBSim, alpha and elevator within 0.1 deg, short-period frequency and damping
    and the phugoid frequency within 5%, the phugoid damping within 0.02; the difference in tolerances is
    signed and 1.0 is the limit."""
    import math

    from harness.studies.fidelity import OPEN_LOOP_TOLERANCE, _judge, tolerance_text

    expect = {"thrust_lbf": (0.0, 0.02), "alpha_deg": (0.1, 0.0), "elevator_deg": (0.1, 0.0),
              "sp_wn_rad_s": (0.0, 0.05), "sp_zeta": (0.0, 0.05), "ph_wn_rad_s": (0.0, 0.05), "ph_zeta": (0.02, 0.0)}
    assert {q: (t["abs"], t["rel"]) for q, t in OPEN_LOOP_TOLERANCE.items()} == expect
    assert all(t["verifies"] for t in OPEN_LOOP_TOLERANCE.values())
    assert tolerance_text("thrust_lbf") == "2% of JSBSim" and tolerance_text("ph_zeta") == "0.02"

    thrust = _judge("thrust_lbf", 203.9, 200.0)
    assert thrust["tolerance"] == pytest.approx(4.0) and thrust["verdict"] == "pass"
    assert thrust["ratio"] == pytest.approx(3.9 / 4.0)
    assert _judge("thrust_lbf", 195.9, 200.0)["verdict"] == "fail"  # 2.05%, under
    assert _judge("thrust_lbf", 195.9, 200.0)["ratio"] == pytest.approx(-4.1 / 4.0)
    assert _judge("alpha_deg", 3.09, 3.0)["verdict"] == "pass" and _judge("alpha_deg", 3.11, 3.0)["verdict"] == "fail"
    assert _judge("elevator_deg", -0.91, -1.0)["verdict"] == "pass"
    assert _judge("elevator_deg", -1.11, -1.0)["verdict"] == "fail"
    assert _judge("sp_zeta", 0.629, 0.6)["verdict"] == "pass"  # relative now: 5% of 0.6 is 0.03
    assert _judge("sp_zeta", 0.632, 0.6)["verdict"] == "fail"
    assert _judge("sp_wn_rad_s", 5.24, 5.0)["verdict"] == "pass"
    assert _judge("sp_wn_rad_s", 4.74, 5.0)["verdict"] == "fail"
    assert _judge("ph_wn_rad_s", 0.219, 0.23)["verdict"] == "pass"
    assert _judge("ph_wn_rad_s", 0.218, 0.23)["verdict"] == "fail"
    ph = _judge("ph_zeta", 0.079, 0.1)
    assert ph["verdict"] == "fail" and ph["ratio"] == pytest.approx(-1.05)
    assert _judge("ph_zeta", 0.119, 0.1)["verdict"] == "pass"
    # a zero tolerance (a relative one about 0) holds only an exact match; a non-finite value fails
    zero = _judge("thrust_lbf", 0.1, 0.0)
    assert zero["verdict"] == "fail" and zero["ratio"] == math.inf
    assert _judge("thrust_lbf", 0.0, 0.0)["ratio"] == 0.0
    bad = _judge("sp_zeta", math.nan, 0.6)
    assert bad["verdict"] == "fail" and math.isnan(bad["ratio"])


def test_envelope_grids_give_each_points_verdict_and_error_in_tolerances():
    import math

    import numpy as np

    from harness.studies.envelope_map import grid_of, ratio_grid, verdict_grid

    cases = _grid_cases()
    assert grid_of(cases) == ([120.0, 200.0], [1000.0, 8000.0])
    assert verdict_grid(cases) == [["pass", "fail"], ["fail", "fail"]]  # rows: altitude ascending
    ph = ratio_grid(cases, "ph_wn_rad_s")
    assert ph.shape == (2, 2) and ph[0, 0] == pytest.approx(0.5) and ph[0, 1] == pytest.approx(1.5)
    assert math.isnan(ph[1, 1])  # no trim: no value
    assert ratio_grid(cases, "thrust_lbf")[1, 0] == pytest.approx(-2.0)
    assert verdict_grid(cases[:3]) == [["pass", "fail"], ["fail", ""]]  # a point the grid lacks
    assert np.isnan(ratio_grid(cases[:3], "thrust_lbf")[1, 1])


@pytest.mark.slow
def test_envelope_map_figure_builds_from_synthetic_cases():
    """A panel per quantity and one of the verdicts; each cell the value and a mark, a failing cell framed,
    an untrimmed point grey and said; the colour bar says what its colours mean."""
    import matplotlib.patches

    from harness.report.htmlpage import figure_png
    from harness.studies.envelope_map import FAIL_MARK, PASS_MARK, envelope_map_figure
    from harness.studies.fidelity import OPEN_LOOP_TOLERANCE, tolerance_text

    qs = list(OPEN_LOOP_TOLERANCE)
    fig = envelope_map_figure(_grid_cases(), qs, "synthetic", {q: tolerance_text(q) for q in qs})
    panels = [ax for ax in fig.axes if ax.get_visible() and ax.get_xlabel() == "true airspeed [ft/s]"]
    assert len(panels) == len(qs) + 1
    assert all(ax.get_ylabel() == "altitude [ft]" for ax in panels)
    assert panels[0].get_title() == "trim thrust [lbf]; tolerance 2% of JSBSim"
    ph = panels[qs.index("ph_wn_rad_s")]
    texts = [t.get_text() for t in ph.texts]
    assert f"+0.50 {PASS_MARK}" in texts and f"+1.50 {FAIL_MARK}" in texts and "no trim" in texts
    assert sum(isinstance(p, matplotlib.patches.Rectangle) for p in ph.patches) == 1  # the failing cell, framed
    verdicts = [t.get_text() for t in panels[-1].texts]
    assert f"{PASS_MARK} pass" in verdicts and f"{FAIL_MARK} no trim" in verdicts
    assert "thrust" in verdicts and "ph wn" in verdicts  # alpha at -0.9 tolerances passes
    bar = [ax for ax in fig.axes if "tolerance" in ax.get_xlabel()]
    assert bar and "within [-1, 1] passes" in bar[0].get_xlabel()
    assert figure_png(fig).startswith(b"\x89PNG")


@pytest.mark.slow
def test_open_loop_report_is_compact_and_carries_every_number(tmp_path):
    """A row per grid point with each quantity's error and mark, the per-case tables collapsed, the map in
    both pages, fidelity.json with every number and the tolerances."""
    from harness.studies.fidelity import OPEN_LOOP_TOLERANCE, write_report

    cases = _grid_cases()
    write_report(tmp_path / "r", "Open-loop fidelity: synthetic", "fail", model="synthetic", cases=cases)
    md = (tmp_path / "r" / "report.md").read_text()
    html = (tmp_path / "r" / "report.html").read_text()
    assert (tmp_path / "r" / "envelope_map.png").read_bytes().startswith(b"\x89PNG")
    assert "![envelope map](envelope_map.png)" in md and "1 of 4 points pass" in md
    assert "| 200 | 1000 | fail | " in md and "(+1.50) \u2717" in md and "(-2.00) \u2717" in md
    assert "| 200 | 8000 | fail | no trim |" in md and "JSBSim cannot trim: no steady state" in md
    assert md.count("<details>") == 4 and "<summary>Case 120 ft/s, 1000 ft: pass</summary>" in md
    assert "| thrust_lbf | 2% of JSBSim | drag polar" in md
    assert html.count("<details>") == 4 and "Case 200 ft/s, 8000 ft: fail" in html
    assert "what it verifies" in html and html.count("data:image/png;base64,") == 2  # the map and the modes
    report = json.loads((tmp_path / "r" / "fidelity.json").read_text())
    assert report["open_loop_envelope"] == {"airspeed_fps": [120.0, 200.0], "altitude_ft": [1000.0, 8000.0]}
    assert report["open_loop_tolerance"] == json.loads(json.dumps(OPEN_LOOP_TOLERANCE))
    row = report["open_loop"][1]["rows"][5]
    assert row["quantity"] == "ph_wn_rad_s" and row["ratio"] == pytest.approx(1.5) and row["verdict"] == "fail"
    assert set(row) >= {"analytic", "jsbsim", "difference", "tolerance", "ratio", "verdict", "verifies"}


def test_open_loop_cases_tick_once_per_grid_point_and_name_the_plant_that_cannot_trim(monkeypatch):
    """open_loop_cases over a grid with the plants' linearisations stubbed: a progress tick per point, a point
    where JSBSim cannot trim a failing case saying so."""
    from types import SimpleNamespace

    import aircraft_models.linearise as linearise
    from aircraft_models.trim import TrimError
    from harness.studies.fidelity import open_loop_cases

    def modes(V, h, scale=1.0):
        mode = SimpleNamespace
        trim = SimpleNamespace(as_dict=lambda: {"thrust_lbf": 200.0 * scale, "alpha_deg": 2.0, "elevator_deg": -1.0})
        return SimpleNamespace(trim=trim, short_period=mode(wn_rad_s=5.0, zeta=0.6, eigenvalues=(-3 + 4j, -3 - 4j)),
                               phugoid=mode(wn_rad_s=0.2 * scale, zeta=0.1, eigenvalues=(-0.02 + 0.2j, -0.02 - 0.2j)))

    def jsbsim(model, V, h):
        if V == 200.0 and h == 8000.0:
            raise TrimError("no steady state")
        return modes(V, h, 1.1 if V == 200.0 else 1.0)

    monkeypatch.setattr(linearise, "analytic_modes", lambda aircraft, V, h: modes(V, h))
    monkeypatch.setattr(linearise, "jsbsim_modes", jsbsim)
    monkeypatch.setattr(linearise, "jsbsim_phugoid", lambda model, V, h: (jsbsim(model, V, h).phugoid, 0.0))
    ticks = []
    cases = open_loop_cases("c172p", {"airspeed_fps": (120.0, 200.0), "altitude_ft": (1000.0, 8000.0)}, ticks.append)
    assert ticks == [1, 1, 1, 1] and len(cases) == 4
    by = {(c["airspeed_fps"], c["altitude_ft"]): c for c in cases}
    assert by[(120.0, 1000.0)]["verdict"] == "pass" and by[(120.0, 1000.0)]["failed"] == []
    assert by[(200.0, 1000.0)]["failed"] == ["thrust_lbf", "ph_wn_rad_s"]
    untrimmed = by[(200.0, 8000.0)]
    assert untrimmed["verdict"] == "fail" and untrimmed["rows"] == []
    assert untrimmed["error"] == "JSBSim cannot trim: no steady state"


def test_grid_options_parse_and_refuse_bad_values():
    from harness.errors import UserError
    from harness.studies.fidelity import parse_grid

    assert parse_grid("200, 120,160,120", "--airspeeds") == (120.0, 160.0, 200.0)
    for bad in ("", "fast", "120,-5", "120,nan", ","):
        with pytest.raises(UserError, match="--airspeeds"):
            parse_grid(bad, "--airspeeds")


def test_channel_differences_and_each_runs_own_verdict():
    """RMS and largest difference (with its time and sign) per channel, judged against the tolerance;
    each run's own verdict and failed criteria are carried beside its cost."""
    import math
    from types import SimpleNamespace

    import numpy as np

    from harness.loop.simulate import CHANNELS, RunResult
    from harness.studies.fidelity import _closed_loop_md, closed_loop_rows

    t = np.arange(4) * 0.1

    def run(plant, U, verdict="", criteria=None):
        ch = {c: np.zeros(4) for c in CHANNELS}
        ch["U_fps"] = np.array(U, dtype=float)
        return RunResult("ndi", plant, t, ch, {"ku": np.full(4, 0.2)}, "ok", info={"jperf": 1.0},
                         criteria=criteria or {}, verdict=verdict)

    a = run("analytic", [0, 0, 0, 0], "pass")
    j = run("jsbsim", [0, 1, -3, 1], "fail", {"theta_oscillation": {"value": 0.2, "limit": 0.1, "passed": False}})
    rows = closed_loop_rows(SimpleNamespace(runs=[a]), SimpleNamespace(runs=[j]),
                            {"U_fps": (2.0, 1.0), "W_fps": (1.0, 0.5)})
    u = rows[0]["channels"]["U_fps"]
    assert u["rms"] == math.sqrt(11 / 4) and u["max_abs"] == 3.0
    assert u["t_max_s"] == 0.2 and u["jsbsim_minus_analytic"] == -3.0
    assert u["verdict"] == "fail" and rows[0]["channels"]["W_fps"]["verdict"] == "pass"
    assert rows[0]["channels"]["Q_dps"]["verdict"] == "-"  # no tolerance given: reported, not judged
    assert rows[0]["verdict"] == "fail"
    assert rows[0]["run_verdict_analytic"] == "pass"
    assert rows[0]["run_verdict_jsbsim"] == "fail (theta_oscillation)"
    md = "\n".join(_closed_loop_md(SimpleNamespace(name="x", description="", jsbsim_aircraft="c172p"), rows))
    assert "| ndi | fail | 1 | pass | 1 | fail (theta_oscillation) |" in md


def test_tolerances_come_from_defaults_then_the_scenario_then_the_command_line():
    from types import SimpleNamespace

    from harness.errors import UserError
    from harness.studies.fidelity import CHANNEL_TOLERANCE, parse_tolerances, scenario_tolerances

    sc = SimpleNamespace(name="s", fidelity_tolerance={"thrust_lbf": {"max": 60, "rms": 20}, "ku": {"max": 0.1}})
    tol = parse_tolerances(["ku=0.05"], scenario_tolerances(sc))
    assert tol["thrust_lbf"] == (60.0, 20.0) and tol["ku"] == (0.05, 0.05)
    assert tol["U_fps"] == CHANNEL_TOLERANCE["U_fps"]
    assert scenario_tolerances(SimpleNamespace(name="s")) == CHANNEL_TOLERANCE  # a schema without the field
    with pytest.raises(UserError, match="fidelity_tolerance.U_fps"):
        scenario_tolerances(SimpleNamespace(name="s", fidelity_tolerance={"U_fps": {"max": -1}}))


def test_a_scenario_sets_its_own_fidelity_tolerances(tmp_path):
    """`fidelity_tolerance:` in a scenario file overrides the defaults per channel; bad values are refused."""
    from harness.scenario import ScenarioError, parse_scenario
    from harness.studies.fidelity import scenario_tolerances

    sc = parse_scenario({**BASE, "fidelity_tolerance": {"thrust_lbf": {"max": 60, "rms": 20}, "theta_deg": {"max": 1}}})
    tol = scenario_tolerances(sc)
    assert tol["thrust_lbf"] == (60.0, 20.0) and tol["theta_deg"] == (1.0, 1.0)
    with pytest.raises(ScenarioError, match="fidelity_tolerance"):
        parse_scenario({**BASE, "fidelity_tolerance": {"U_fps": {"max": -1}}})


@pytest.mark.slow
@pytest.mark.jsbsim
def test_open_loop_doublets_pass_with_the_identified_model_and_fail_with_a_wrong_one(tmp_path):
    """The elevator doublet at the design point: the identified c172p within tolerance on every channel (the
    pitch rate's excursion about 4 deg/s); with Cm_alpha 30% weaker (a wrong short period) it fails on the
    pitch rate. Tolerance: 15% of JSBSim's excursion plus the channel's floor."""
    from pathlib import Path

    from harness.studies.doublets import DOUBLET_FLOOR, DOUBLET_REL, doublet_case

    good = doublet_case("c172p", 170.0, 1000.0, "elevator")
    assert good["verdict"] == "pass"
    q = {r["channel"]: r for r in good["rows"]}
    assert q["Q_dps"]["jsbsim_excursion"] > 2.0
    for ch, r in q.items():
        assert r["tolerance"] == pytest.approx(DOUBLET_REL * r["jsbsim_excursion"] + DOUBLET_FLOOR[ch])
    data = yaml.safe_load((Path(__file__).parents[1] / "aircraft_models" / "data" / "c172p.yaml").read_text())
    data["aero"]["Cm_alpha"] *= 0.7
    wrong = tmp_path / "c172p.yaml"
    wrong.write_text(yaml.safe_dump(data))
    bad = doublet_case(str(wrong), 170.0, 1000.0, "elevator")
    assert bad["verdict"] == "fail" and "Q_dps" in [r["channel"] for r in bad["rows"] if r["verdict"] == "fail"]
