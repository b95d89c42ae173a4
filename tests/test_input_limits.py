"""Bad input never crashes: one line naming the file and field, exit 2, nothing written.

| test | what it guards |
|---|---|
| non_finite_* | NaN/infinity refused in every float of the schema |
| duplicate_key / alias | YAML where the last value would silently win, or a tiny file expands |
| size / binary / utf8 / nesting | files that are not a scenario |
| step_limit | duration/dt that cannot be meant, with the estimate |
| unbuildable_combination | snac+abc refused when the file is read |
| trim_* | trim outside the atmosphere, non-finite, converged-but-refused |
| shipped_scenario_from_anywhere | the paper's cases run by name from any directory |
"""
import pytest
import yaml

from harness.cli.main import main
from harness.scenario import MAX_FILE_BYTES, MAX_STEPS, ScenarioError, load_scenario

GOOD = {"name": "mini", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 3.0, "dt_s": 0.01, "controllers": ["ndi"], "initial_offset": {"U_fps": 5.0}}


def _refused(tmp_path, capsys, text: str | bytes, expected: str) -> str:
    p = tmp_path / "s.yaml"
    p.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    assert main(["run", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert str(p) in err and expected in err, err
    assert sorted(q.name for q in tmp_path.iterdir()) == ["s.yaml"]
    return err


NON_FINITE = {
    "initial_offset": {"initial_offset": {"U_fps": ".nan"}},
    "commands.0.size": {"commands": [{"channel": "U", "time_s": 1.0, "size": ".inf"}]},
    "adaptation.learning_rate_pitch": {"adaptation": {"learning_rate_pitch": ".inf"}},
    "paper_jperf.ndi": {"paper_jperf": {"ndi": "-.inf"}},
    "cost_reference.U_fps": {"cost_reference": {"U_fps": ".nan"}},
    "trim.airspeed_fps": {"trim": {"airspeed_fps": ".inf", "altitude_ft": 1000}},
}


@pytest.mark.parametrize("field", sorted(NON_FINITE))
def test_non_finite_numbers_refused(tmp_path, capsys, field):
    text = yaml.safe_dump({**GOOD, **NON_FINITE[field]}).replace("'", "")  # .nan, .inf as YAML floats
    assert yaml.safe_load(text)  # the YAML itself is fine
    _refused(tmp_path, capsys, text, field.split(".")[0])


def test_duplicate_key_refused(tmp_path, capsys):
    text = yaml.safe_dump(GOOD) + "duration_s: 40\n"
    err = _refused(tmp_path, capsys, text, "duplicate key 'duration_s'")
    assert "line" in err


def test_alias_refused(tmp_path, capsys):
    _refused(tmp_path, capsys, yaml.safe_dump(GOOD) + "paper_notes: &a {ndi: x}\ndescription: *a\n", "aliases")


def test_size_limit_stated(tmp_path, capsys):
    text = yaml.safe_dump(GOOD) + "description: \"" + "x" * MAX_FILE_BYTES + "\"\n"
    _refused(tmp_path, capsys, text, f"limit of {MAX_FILE_BYTES} bytes")


def test_binary_and_non_utf8_refused(tmp_path, capsys):
    _refused(tmp_path, capsys, b"\x89PNG\r\n\x1a\n\0\0\0", "binary")
    _refused(tmp_path, capsys, yaml.safe_dump(GOOD).encode() + b"description: caf\xe9\n", "not UTF-8")


@pytest.mark.slow
def test_deep_nesting_refused(tmp_path, capsys):
    _refused(tmp_path, capsys, "[" * 100_000, "nested too deeply")
    _refused(tmp_path, capsys, "a: " + "[" * 50 + "]" * 50, "nested too deeply")


def test_step_limit_with_estimate(tmp_path, capsys):
    err = _refused(tmp_path, capsys, yaml.safe_dump({**GOOD, "dt_s": 1e-9, "duration_s": 30.0}), "steps per controller")
    assert "3e+10" in err and f"{MAX_STEPS:.0e}" in err and "GiB" in err
    load_scenario_ok = {**GOOD, "duration_s": 100.0, "dt_s": 0.0001}  # exactly at the limit: accepted
    p = tmp_path / "ok.yaml"
    p.write_text(yaml.safe_dump(load_scenario_ok))
    assert load_scenario(p).dt_s == 0.0001


@pytest.mark.parametrize("entry", ["snac+abc", "lqr+abc"])
def test_unbuildable_combination_refused_when_read(tmp_path, capsys, entry):
    _refused(tmp_path, capsys, yaml.safe_dump({**GOOD, "controllers": [entry]}), "no adaptive variant")


@pytest.mark.parametrize("name", [".", "..", ".hidden", "-x"])
def test_names_that_leave_or_hide_in_the_output_root_refused(tmp_path, capsys, name):
    _refused(tmp_path, capsys, yaml.safe_dump({**GOOD, "name": name}), "name:")


@pytest.mark.parametrize("args, expected", [
    (["--altitude", "1e6"], "outside the atmosphere model"),
    (["--altitude", "-10000"], "outside the atmosphere model"),
    (["--altitude", "nan"], "not a finite number"),
    (["--airspeed", "inf"], "not a finite number"),
    (["--airspeed", "30"], "too slow to fly level"),
])
def test_trim_bad_condition_one_line(capsys, args, expected):
    assert main(["trim", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err and "converged" not in err, err


def test_shipped_scenario_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for spelling in ("engine_fail", "engine_fail.yaml", "scenarios/engine_fail.yaml"):
        assert load_scenario(spelling).name == "engine_fail"
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario("no_such_case")


@pytest.mark.parametrize("command", [["campaign"], ["regress"]])
def test_campaign_and_suite_files_are_read_as_strictly_as_scenarios(tmp_path, capsys, command):
    """One strict reader (harness.scenario.read_yaml) for every YAML file a user writes: a duplicate key
    in a campaign or a regression suite is refused with one line, exit 2, nothing written."""
    path = tmp_path / "f.yaml"
    path.write_text("name: a\nsamples: 2\nname: b\n")
    out = tmp_path / "out"
    extra = ["--baseline", str(tmp_path / "base")] if command == ["regress"] else []
    assert main([*command, str(path), "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "duplicate key 'name'" in err, err
    assert not out.exists()
