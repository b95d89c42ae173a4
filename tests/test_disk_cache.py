"""The user cache (aircraft_models.cache): atomic JSON entries, corrupt ones recomputed, and the JSBSim values kept
in it (the thrust map, the trim's linearisation) equal cold and warm."""
import json

import numpy as np
import pytest

from aircraft_models import cache


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv(cache.CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.delenv(cache.DISABLE_ENV, raising=False)
    return tmp_path / "cache"


def counting(value):
    calls = []

    def compute():
        calls.append(1)
        return value
    return compute, calls


def test_warm_reads_cold_value_and_changed_key_recomputes(root):
    compute, calls = counting({"x": [0.1, 1 / 3, 1e-300], "n": (1, 2)})
    cold = cache.cached_json("k", {"a": 1.5}, compute)
    warm = cache.cached_json("k", {"a": 1.5}, compute)
    assert calls == [1] and cold == warm == {"x": [0.1, 1 / 3, 1e-300], "n": [1, 2]}
    cache.cached_json("k", {"a": 1.5000001}, compute)
    assert calls == [1, 1]
    assert len(list((root / "k").glob("*.json"))) == 2
    assert not list((root / "k").glob("*.tmp"))  # the atomic write's temporary file renamed away


@pytest.mark.parametrize("content", ["{not json", json.dumps({"key": {"a": 2}, "value": 7}), json.dumps([1, 2]), ""])
def test_corrupt_or_foreign_entry_is_recomputed(root, content):
    compute, calls = counting(5)
    cache.cached_json("k", {"a": 1}, compute)
    (entry,) = (root / "k").glob("*.json")
    entry.write_text(content)
    assert cache.cached_json("k", {"a": 1}, compute) == 5 and calls == [1, 1]
    assert json.loads(entry.read_text())["value"] == 5  # rewritten


def test_leaves_other_files_alone_and_survives_unwritable_root(root, tmp_path, monkeypatch):
    (root / "k").mkdir(parents=True)
    mine = root / "k" / "notes.txt"
    mine.write_text("user's")
    compute, _ = counting(3)
    assert cache.cached_json("k", {"a": 1}, compute) == 3
    assert mine.read_text() == "user's"
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv(cache.CACHE_ENV, str(blocker / "below-a-file"))
    assert cache.cached_json("k", {"a": 1}, compute) == 3  # computed, not kept


def test_disable_env_bypasses(root, monkeypatch):
    monkeypatch.setenv(cache.DISABLE_ENV, "1")
    compute, calls = counting(1)
    cache.cached_json("k", {}, compute)
    cache.cached_json("k", {}, compute)
    assert calls == [1, 1] and not root.exists()


def test_files_hash_follows_content(tmp_path):
    d = tmp_path / "def"
    d.mkdir()
    (d / "a.xml").write_text("<a/>")
    h = cache.files_hash([d])
    (d / "a.xml").write_text("<b/>")
    assert cache.files_hash([d]) != h


@pytest.mark.slow
@pytest.mark.jsbsim
def test_jsbsim_thrust_map_and_linearisation_equal_cold_and_warm(root, monkeypatch):
    pytest.importorskip("jsbsim")
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.jsbsim import plant as jp
    from harness.analysis import linear

    monkeypatch.setattr(jp, "_THRUST_MAPS", {})
    monkeypatch.setattr(linear, "_JSBSIM_PLANTS", {})
    a = load_aircraft("c172p")
    V, h = a.design_condition.airspeed_fps, a.design_condition.altitude_ft
    cold = linear.jsbsim_plant(a, V, h)
    cold_map = jp._THRUST_MAPS[("c172p", float(h))]
    assert {p.parent.name for p in root.rglob("*.json")} == {"jsbsim-thrust-map", "jsbsim-linear"}
    jp._THRUST_MAPS.clear()
    linear._JSBSIM_PLANTS.clear()
    plant = jp.JSBSimPlant.for_model(a)
    try:
        warm_map = plant.thrust_map(h)
        key = plant.disk_key(altitude_ft=float(h))
        other = jp.JSBSimPlant(plant.model, settings=plant.settings.model_copy(update={"map_thrust_step_lbf": 5.0}))
        assert other.disk_key(altitude_ft=float(h)) != key  # changed settings: another entry, recomputed
        other.close()
    finally:
        plant.close()
    warm = linear.jsbsim_plant(a, V, h)
    np.testing.assert_array_equal(warm_map.rows, cold_map.rows)  # read back, not re-measured: exactly equal
    for m in "ABCD":
        np.testing.assert_array_equal(getattr(warm, m), getattr(cold, m))
    assert warm.state_names == cold.state_names and warm.kind == "jsbsim"
    # the key names the definition's content, JSBSim's version, the settings and the code
    assert {"jsbsim", "definition", "settings", "code", "altitude_ft"} <= set(key)
    assert key["settings"]["map_thrust_step_lbf"] == plant.settings.map_thrust_step_lbf


def test_the_margins_about_the_trim_equal_cold_and_warm_and_follow_the_gains(root, monkeypatch):
    """harness.analysis keeps the analysis about the trim in the user cache: a warm run reads the cold run's
    margins (not recomputed: the linearisation is not called), a changed gain is another entry."""
    import harness.analysis as an
    import harness.analysis.linear as linear
    from harness.loop.simulate import RunResult
    from harness.scenario import parse_scenario

    step = {"name": "margins_cache", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0},
            "duration_s": 5.0, "controllers": ["ndi"]}
    ok = RunResult("ndi", "analytic", np.zeros(0), {}, {}, "ok", "")
    monkeypatch.setattr(an, "_AT_TRIM_CACHE", {})
    cold = an.analyse_run(parse_scenario(step), ok)
    assert cold["metrics"]["margin_elevator_gain_db"] > 0
    assert [p.parent.name for p in root.rglob("*.json")] == ["analysis-at-trim"]
    an._AT_TRIM_CACHE.clear()
    monkeypatch.setattr(linear, "linearise_loop", lambda *a, **k: pytest.fail("a warm run linearised"))
    assert an.analyse_run(parse_scenario(step), ok) == cold
    an._AT_TRIM_CACHE.clear()
    monkeypatch.undo()  # the real linearisation again, the same root
    monkeypatch.setenv(cache.CACHE_ENV, str(root))
    monkeypatch.delenv(cache.DISABLE_ENV, raising=False)
    monkeypatch.setattr(an, "_AT_TRIM_CACHE", {})
    other = an.analyse_run(parse_scenario({**step, "gains": {"ku": 0.4, "kq": 1.0, "ktheta": 2.0}}), ok)
    assert len(list(root.rglob("*.json"))) == 2 and other["metrics"] != cold["metrics"]


def test_a_hit_of_the_process_cache_is_each_runs_own_copy(root, monkeypatch):
    """The analysis about the trim kept in the process is copied out: a run that changes its copy (judge_run pops
    the metrics) leaves the next run's whole."""
    import harness.analysis as an
    from harness.loop.simulate import RunResult
    from harness.scenario import parse_scenario

    sc = parse_scenario({"name": "margins_copy", "aircraft": "cessna182", "duration_s": 5.0, "controllers": ["ndi"],
                         "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000.0}})
    ok = RunResult("ndi", "analytic", np.zeros(0), {}, {}, "ok", "")
    monkeypatch.setattr(an, "_AT_TRIM_CACHE", {})
    first = an.analyse_run(sc, ok)
    hit = an.analyse_run(sc, ok)
    assert hit == first and hit["metrics"] is not first["metrics"]
    hit.pop("metrics")
    hit["margins"]["elevator"].clear()
    hit["margins_linearised"]["gains"].append(1.0)
    again = an.analyse_run(sc, ok)
    assert again == first and again["metrics"]["margin_elevator_gain_db"] > 0


def test_analytic_trims_kept_on_disk_equal_cold_and_warm_errors_too(root):
    from aircraft_models import trim
    from aircraft_models.aircraft import load_aircraft

    a = load_aircraft("cessna182")
    V, h = a.design_condition.airspeed_fps, a.design_condition.altitude_ft
    was = trim.keep_on_disk()
    try:
        def solves():
            trim.trim_level_flight.cache_clear()
            trim.steady_state.cache_clear()
            level = trim.trim_level_flight(a, V, h)
            with pytest.raises(trim.TrimError) as too_slow:
                trim.trim_level_flight(a, 5.0, h)
            return level, trim.steady_point(a, level, level.state.U + 10.0, level.state.theta, h), str(too_slow.value)

        cold = solves()
        assert {p.parent.name for p in root.rglob("*.json")} == {"analytic-trim"}
        assert cold == solves()  # read back: exactly equal, the error's message too
        trim.keep_on_disk(False)
        assert cold == solves()  # and equal to the solves themselves
    finally:
        trim.keep_on_disk(was)
        trim.trim_level_flight.cache_clear()
        trim.steady_state.cache_clear()
