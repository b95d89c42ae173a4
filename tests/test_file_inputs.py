"""Files and inputs (issue 19, items 14-17): binary files, over-long names, a full disk and loose typing give
one line and a non-zero exit, never a traceback, and nothing earlier is lost."""
import errno
import hashlib
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from harness.cli.main import main
from harness.report import output
from harness.report.output import MANIFEST

ROOT = Path(__file__).parents[1]
MINI = {"name": "mini", "aircraft": "cessna182", "trim": {"airspeed_fps": 168.9, "altitude_ft": 1000},
        "duration_s": 0.5, "dt_s": 0.01, "controllers": ["ndi"], "initial_offset": {"U_fps": 5.0}}


def _scenario(tmp_path: Path, **changes) -> Path:
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({**MINI, **changes}))
    return p


def _one_line(capsys) -> str:
    # a scenario that leaves no final window is warned about before it flies; the error is the one line after
    err = "".join(ln for ln in capsys.readouterr().err.splitlines(keepends=True) if not ln.startswith("warning: "))
    assert err.count("\n") == 1 and err.startswith("harness: error: ") and "Traceback" not in err, err
    return err


def _tree(d: Path) -> dict[str, str]:
    """Every file under ``d`` with the sha256 of its bytes."""
    return {str(p.relative_to(d)): hashlib.sha256(p.read_bytes()).hexdigest() for p in d.rglob("*") if p.is_file()}


# -- 14: binary files ----------------------------------------------------------------------------------

BINARY = {"random bytes": np.random.default_rng(3).bytes(3000),
          "latin-1 text": "weight_lbf: 2650 # é\n".encode("latin-1"), "NUL bytes": b"name: x\0\0\n",
          "a list": b"- 1\n- 2\n", "unclosed": b"mass: {weight_lbf: [\n"}


@pytest.mark.parametrize("content", sorted(BINARY))
@pytest.mark.parametrize("command", ["trim --aircraft", "fidelity --model"])
def test_a_binary_or_damaged_aircraft_file_is_one_line(tmp_path, capsys, command, content, monkeypatch):
    """``harness trim --aircraft BINARY.yaml`` and ``harness fidelity --model BINARY.yaml`` ended in a
    UnicodeDecodeError traceback."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "BINARY.yaml"
    path.write_bytes(BINARY[content])
    assert main([*command.split(), str(path)]) == 2
    assert str(path) in _one_line(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["BINARY.yaml"]  # no report folder


@pytest.mark.parametrize("depth", [150, 600])
def test_a_deeply_nested_aircraft_file_is_one_line(tmp_path, capsys, depth):
    """libyaml parses nesting PyYAML's recursion refused (about 490 levels): refused all the same, by its depth."""
    path = tmp_path / "deep.yaml"
    path.write_text("mass: " + "[" * depth + "]" * depth + "\n")
    assert main(["trim", "--aircraft", str(path)]) == 2
    assert "nested too deeply for aircraft data" in _one_line(capsys)


def test_aircraft_names_the_system_cannot_look_at_are_one_line(capsys):
    for name in ("a" * 300 + ".yaml", "with\0nul.yaml", "x" * 300):
        assert main(["trim", "--aircraft", name]) == 2
        _one_line(capsys)


def test_an_aircraft_file_with_a_misspelt_key_names_it_first(tmp_path, capsys):
    data = yaml.safe_load((ROOT / "aircraft_models" / "data" / "cessna182.yaml").read_text())
    data["mass"]["weight_lbs"] = data["mass"].pop("weight_lbf")
    (tmp_path / "ac.yaml").write_text(yaml.safe_dump(data))
    assert main(["trim", "--aircraft", str(tmp_path / "ac.yaml")]) == 2
    assert "mass.weight_lbs: unknown key (did you mean weight_lbf?)" in _one_line(capsys)


# -- 15: over-long output names ---------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["a" * 300, "a" * 250, "d" * 300 + "/result"])
def test_an_over_long_output_name_is_one_line_and_creates_nothing(tmp_path, capsys, monkeypatch, name):
    """``--out DIR/<300 characters>`` ended in ``OSError: File name too long`` (check_replaceable); 250
    characters fit the file system but not the staging name beside it."""
    import harness.run

    monkeypatch.setattr(harness.run, "run_scenario", lambda *a, **k: pytest.fail("flown"))
    scenario = _scenario(tmp_path)
    assert main(["run", str(scenario), "--out", str(tmp_path / "DIR" / name)]) == 2
    assert "too long" in _one_line(capsys)
    assert not (tmp_path / "DIR").exists()


# -- 16: a full disk -----------------------------------------------------------------------------------

def _enospc(path) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


@pytest.mark.parametrize("where", ["timeseries", "summary", "manifest", "plots"])
def test_a_full_disk_is_one_line_and_keeps_the_earlier_result(tmp_path, capsys, monkeypatch, where):
    """Writes that fail with ENOSPC (what ``harness run`` met in a 200 KiB tmpfs), at each stage of writing a
    result: one line naming the cause, exit 2, the earlier result intact, no staging folder left beside it."""
    scenario, out = _scenario(tmp_path), tmp_path / "runs" / "mini"
    assert main(["run", str(scenario), "--out", str(out), "--no-plots"]) == 3  # 0.5 s: no final window, undetermined
    before = _tree(out)
    capsys.readouterr()
    if where == "timeseries":  # the large file: part of it written, then the disk is full
        import pyarrow.csv

        def write_csv(table, sink, *a, **k):  # as pyarrow reports it: errno set, no file name
            part = b"controller,t_s\n" * 100  # into the file, or a chunk's buffer (results._write_csv)
            sink.write(part) if hasattr(sink, "write") else Path(sink).write_bytes(part)
            raise OSError(errno.ENOSPC, "Error writing bytes to file. Detail: [errno 28] No space left on device")
        monkeypatch.setattr(pyarrow.csv, "write_csv", write_csv)
    elif where in ("summary", "manifest"):
        real = Path.write_text
        name = "summary.json" if where == "summary" else MANIFEST

        def write_text(self, data, *a, **k):
            if self.name == name:
                real(self, data[: len(data) // 2], *a, **k)
                raise _enospc(self)
            return real(self, data, *a, **k)
        monkeypatch.setattr(Path, "write_text", write_text)
    else:
        import matplotlib.figure

        def savefig(self, fname, *a, **k):
            raise _enospc(fname)
        monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    extra = [] if where == "plots" else ["--no-plots"]
    assert main(["run", str(scenario), "--out", str(out), *extra]) == 2
    err = _one_line(capsys)
    assert "No space left on device" in err and str(out) in err and "previous result is unchanged" in err, err
    assert _tree(out) == before
    assert sorted(p.name for p in out.parent.iterdir()) == ["mini"]


def test_a_full_disk_for_a_single_file_keeps_the_earlier_file(tmp_path, monkeypatch):
    """write_atomic (JUnit reports, fitted models, critics): the old file stays, the temporary one goes."""
    path = tmp_path / "report.xml"
    output.write_atomic(path, b"old")

    def fsync(fd):
        raise _enospc(path)
    monkeypatch.setattr(output.os, "fsync", fsync)
    with pytest.raises(output.OutputError, match="No space left on device; the previous file is unchanged"):
        output.write_atomic(path, b"new")
    assert path.read_bytes() == b"old" and sorted(p.name for p in tmp_path.iterdir()) == ["report.xml"]


# -- 17: loose typing --------------------------------------------------------------------------------------

@pytest.mark.parametrize("field, value, expected", [
    ("duration_s", "40", "duration_s: Input should be a valid number"),
    ("dt_s", True, "dt_s: Input should be a valid number"),
    ("seed", 1.5, "seed: Input should be a valid integer"),
    ("trim", {"airspeed_fps": "168.9", "altitude_ft": 1000}, "trim.airspeed_fps: Input should be a valid number"),
    ("failures", [{"kind": "thrust_scale", "factor": "0.5", "after_s": 0.1}], "failures.0.factor"),
    ("sensors", [{"signal": "Q", "bias": "0.1"}], "sensors.0.bias"),
    ("atmosphere", {"wind": {"headwind_fps": "10"}}, "atmosphere.wind.headwind_fps"),
    ("description", 5, "description: Input should be a valid string"),
])
def test_a_string_for_a_number_is_refused_not_flown(tmp_path, capsys, field, value, expected):
    assert main(["run", str(_scenario(tmp_path, **{field: value})), "--out", str(tmp_path / "o")]) == 2
    assert expected in _one_line(capsys)
    assert not (tmp_path / "o").exists()


def test_numbers_as_yaml_writes_them_are_accepted(tmp_path, capsys):
    """A YAML int for a float (``duration_s: 1``) and an exponent without a sign or a dot (``1e4``, a string in
    YAML 1.1) are numbers; a quoted number is not."""
    from harness.scenario import load_scenario

    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump({**MINI, "duration_s": 1}) + "paper_jperf: {ndi: 2.5e4}\n")
    sc = load_scenario(p)
    assert sc.duration_s == 1.0 and sc.paper_jperf == {"ndi": 25000.0}
    p.write_text(yaml.safe_dump(MINI) + "paper_jperf: {ndi: '2.5e4'}\n")
    assert main(["run", str(p)]) == 2 and "paper_jperf.ndi: Input should be a valid number" in _one_line(capsys)


@pytest.mark.parametrize("args", [["run", "S", "--out", ""], ["run", ""], ["trim", "--aircraft", ""],
                                  ["fit-model", "--out", ""], ["regress", "S", "--baseline", " "],
                                  ["fidelity", "S", "--out", ""]])
def test_an_empty_path_is_refused_not_taken_for_the_default(tmp_path, capsys, monkeypatch, args):
    """``--out ""`` silently wrote to runs/<name>; every empty path or name is now refused, naming the option."""
    monkeypatch.chdir(tmp_path)
    scenario = str(_scenario(tmp_path))
    assert main([scenario if a == "S" else a for a in args]) == 2
    err = _one_line(capsys)
    assert "an empty value" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.yaml"]


@pytest.mark.parametrize("typo, expected", [
    ({"durration_s": 4.0}, "durration_s: unknown key (did you mean duration_s?)"),
    ({"trim": {"airspeed_fps": 168.9, "altitude": 1000}}, "trim.altitude: unknown key (did you mean altitude_ft?)"),
    ({"gainz": {"ku": 0.2}}, "gainz: unknown key (did you mean gains?)"),
    ({"failures": [{"kind": "thrust_scale", "facter": 0.5, "after_s": 0.1}]},
     "failures.0.facter: unknown key (did you mean factor?)"),
    ({"criteria": {"jperf": {"mx": 1.0}}}, "criteria.jperf.mx: unknown key (did you mean max?)"),
])
def test_a_misspelt_key_is_named_with_its_close_match(tmp_path, capsys, typo, expected):
    """A misspelt required key read "duration_s: Field required (and 1 more)", which hid the typo."""
    raw = {**MINI, **typo}
    if "durration_s" in typo:
        del raw["duration_s"]
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(raw))
    assert main(["run", str(tmp_path / "s.yaml")]) == 2
    assert expected in _one_line(capsys)


def test_a_misspelt_suite_key_is_named_with_its_close_match(tmp_path, capsys):
    (tmp_path / "suite.yaml").write_text(yaml.safe_dump({"nmae": "t", "scenarios": []}))
    assert main(["regress", str(tmp_path / "suite.yaml"), "--baseline", str(tmp_path / "b")]) == 2
    assert "nmae: unknown key (did you mean name?)" in _one_line(capsys)


def test_fit_model_out_with_a_trailing_slash_is_a_folder(tmp_path, monkeypatch):
    """``fit-model --out newdir/`` for a folder that does not exist yet was taken for a file name."""
    from harness.cli.fit import fit_output

    monkeypatch.chdir(tmp_path)
    assert fit_output("newdir/", "c172p") == Path("newdir") / "c172p.yaml"
    assert fit_output(str(tmp_path / "other") + "/", "c172p") == tmp_path / "other" / "c172p.yaml"
    assert fit_output("c172p.yaml", "c172p") == Path("c172p.yaml")
    assert not (tmp_path / "newdir").exists()  # checked before the identification, nothing created yet
