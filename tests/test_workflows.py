"""The GitHub workflows parse, trigger as documented, and run the README's commands."""
import re
import shlex
from pathlib import Path

import yaml

ROOT = Path(__file__).parents[1]
WORKFLOWS = ROOT / ".github" / "workflows"


def _load(name: str) -> dict:
    data = yaml.safe_load((WORKFLOWS / name).read_text())
    assert isinstance(data, dict) and data.get("jobs"), name
    data["on"] = data.get("on", data.get(True))  # YAML 1.1 reads the key `on` as True
    return data


def _runs(data: dict) -> list[str]:
    return [s["run"].strip() for job in data["jobs"].values() for s in job["steps"] if "run" in s]


def _readme_commands() -> list[str]:
    """Every command line of the README's bash blocks, split at '&&'."""
    blocks = re.findall(r"```bash\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    return [c.strip() for b in blocks for line in b.splitlines() for c in line.split("&&") if c.strip()]


def test_ci_runs_ci_run_on_push_and_pull_request():
    ci = _load("ci.yml")
    assert "push" in ci["on"] and "pull_request" in ci["on"]
    assert _runs(ci) == ["bash .ci/run"]
    ci_run = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert ci_run in (ROOT / "README.md").read_text()  # .ci/run is the README's test command verbatim


def test_nightly_is_scheduled_and_calls_the_readme_commands():
    nightly = _load("nightly.yml")
    crons = [s["cron"] for s in nightly["on"]["schedule"]]
    assert crons and all(len(c.split()) == 5 for c in crons)
    assert "workflow_dispatch" in nightly["on"]
    readme = _readme_commands()
    commands = [c.strip() for run in _runs(nightly) for c in run.split("&&")]
    for c in commands:
        assert c in readme, f"nightly runs {c!r}, which the README does not give"
    assert ".venv/bin/python -m pytest" in commands
    regress = shlex.split(next(c for c in commands if " regress " in c))
    assert regress[1:3] == ["regress", "regression/nightly.yaml"]
    opts = dict(zip(regress[3::2], regress[4::2]))
    assert opts["--baseline"] == "regression/baseline"
    upload = next(s for job in nightly["jobs"].values() for s in job["steps"]
                  if s.get("uses", "").startswith("actions/upload-artifact@"))
    paths = upload["with"]["path"].split()
    assert opts["--junit"] in paths and f"{opts['--out']}/report.html" in paths
    assert upload.get("if") == "always()"  # the reports matter most when the regression fails


def test_the_nightly_tier_is_left_out_of_the_default_run_and_run_every_night():
    """pyproject's addopts leave out the tests marked nightly; the nightly workflow runs them (the README's
    command); each is marked slow too, so that the fast subset (`-m "not slow"`, which replaces addopts' -m)
    leaves them out as well."""
    import tomllib

    addopts = shlex.split(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]["ini_options"]
                          ["addopts"])
    assert addopts[addopts.index("-m") + 1] == "not nightly"
    commands = [c.strip() for run in _runs(_load("nightly.yml")) for c in run.split("&&")]
    assert ".venv/bin/python -m pytest -m nightly" in commands
    nightly = 0
    for path in (ROOT / "tests").glob("test_*.py"):
        # the decorators above each test function, as one block of lines
        for block in re.findall(r"((?:^@.*\n)+)(?:async )?def test_", path.read_text(), re.M):
            if "@pytest.mark.nightly" in block:
                nightly += 1
                assert "@pytest.mark.slow" in block, f"{path.name}: a nightly test that is not marked slow"
    assert nightly >= 1
