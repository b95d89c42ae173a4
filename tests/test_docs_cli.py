"""The docs match the tool: every option of every command is in the README's Commands table, and the
figures the docs quote that the shipped code can give back quickly are the ones it gives (issue 26 item 4).
"""
from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def _commands_table() -> dict[str, list[tuple[str, str]]]:
    """The README's Commands table: per command, its rows as (synopsis cell, description cell)."""
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    rows: dict[str, list[tuple[str, str]]] = {}
    for line in section.splitlines():
        m = re.match(r"\| `harness ([a-z-]+)(.*?)` \| (.*) \|$", line)
        if m:
            rows.setdefault(m.group(1), []).append((m.group(1) + m.group(2), m.group(3)))
    return rows


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    from harness.cli.main import build_parser

    parser = build_parser()  # every plugin registers
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _long_options(p: argparse.ArgumentParser) -> set[str]:
    return {s for a in p._actions for s in a.option_strings if s.startswith("--") and s != "--help"}


@pytest.fixture(scope="module")
def table():
    return _commands_table()


@pytest.fixture(scope="module")
def commands():
    return _subcommands()


def test_every_command_has_a_row(table, commands):
    assert sorted(set(commands) - set(table)) == []
    assert sorted(set(table) - set(commands)) == []  # a row of a command the tool does not have


def test_every_option_of_every_command_is_in_its_row(table, commands):
    missing = {name: sorted(opt for opt in _long_options(p)
                            if not any(opt in FLAG.findall(" ".join(r)) for r in table.get(name, [])))
               for name, p in commands.items()}
    assert {k: v for k, v in missing.items() if v} == {}


def test_every_option_in_a_synopsis_is_an_option_of_that_command(table, commands):
    unknown = {name: sorted(set(FLAG.findall(syn)) - _long_options(commands[name]))
               for name, rows in table.items() if name in commands for syn, _ in rows}
    assert {k: v for k, v in unknown.items() if v} == {}


def test_the_table_check_catches_a_missing_option(table, commands):
    """The check above can fail: a row without one of its command's options is caught."""
    syn, desc = table["run"][0]
    stripped = [(syn.replace("--format", ""), desc.replace("--format", ""))]
    assert "--format" in _long_options(commands["run"])
    assert not any("--format" in FLAG.findall(" ".join(r)) for r in stripped)


# -- figures the docs quote ---------------------------------------------------------------------------

def test_table1_trim_quoted_in_interpretation_is_what_harness_trim_gives():
    """docs/interpretation.md quotes the Table 1 trim of cessna182 to 4-5 digits; `harness trim` computes it."""
    from aircraft_models.aircraft import load_aircraft
    from aircraft_models.trim import trim_level_flight

    line = next(ln for ln in (ROOT / "docs/interpretation.md").read_text(encoding="utf-8").splitlines()
                if "closes on Table 1" in ln)
    quoted = dict(re.findall(r"\b(U|W|theta|elevator|thrust) (-?\d+\.\d+)(?: deg| lbf)? \(", line))
    assert set(quoted) == {"U", "W", "theta", "elevator", "thrust"}
    d = trim_level_flight(load_aircraft("cessna182"), 168.9, 1000.0).as_dict()
    now = {"U": d["U_fps"], "W": d["W_fps"], "theta": d["theta_deg"], "elevator": d["elevator_deg"],
           "thrust": d["thrust_lbf"]}
    for k, text in quoted.items():
        half_digit = 0.5 * 10.0 ** -len(text.split(".")[1])
        assert abs(now[k] - float(text)) <= half_digit * 1.01, (k, text, now[k])


def _shipped_critics() -> dict[str, dict]:
    from controllers.snac import SHIPPED_DIR

    return {json.loads(p.read_text())["aircraft"]: json.loads(p.read_text())
            for p in sorted(SHIPPED_DIR.glob("snac-*.json"))}


def _named_in(sentence_pattern: str, text: str) -> set[str]:
    m = re.search(sentence_pattern, text, re.S)
    assert m, sentence_pattern
    return set(re.findall(r"`([a-z0-9_]+)`", m.group(0)))


def test_the_critics_the_docs_say_ship_are_the_shipped_ones():
    """README and docs/snac.md name the aircraft whose critic ships; each named one is shipped and loads."""
    from aircraft_models.aircraft import load_aircraft
    from controllers.snac import SHIPPED_DIR, artifact_key, critic_settings, read_artifact

    shipped = set(_shipped_critics())
    assert _named_in(r"Critics for [^.]* ship with the package", README.read_text(encoding="utf-8")) == shipped
    snac_md = (ROOT / "docs/snac.md").read_text(encoding="utf-8")
    assert _named_in(r"Critics for [^.]* ship with the package", snac_md) == shipped
    for name in shipped:  # found under the key the current data and settings give, and verified
        aircraft = load_aircraft(name)
        settings = critic_settings(aircraft)
        read_artifact(SHIPPED_DIR / f"{artifact_key(aircraft, settings)}.json", aircraft, settings)


def test_training_figures_in_snac_md_are_the_shipped_metadata():
    """docs/snac.md's training row quotes each shipped critic's stages, cycles and recorded wall time; the text its
    contraction per cycle and Bellman residuals."""
    snac_md = (ROOT / "docs/snac.md").read_text(encoding="utf-8")
    row = next(ln for ln in snac_md.splitlines() if ln.startswith("| training wall time"))
    for name, meta in _shipped_critics().items():
        stages = meta["stages"]
        cycles = sum(s["iterations"] for s in stages)
        quote = f"{name}: {len(stages)} stages, {cycles} cycles, {meta['wall_time_s']:.1f} s"
        assert quote in row, (quote, row)
    from controllers.snac import SNACSettings

    bar = f"stage k of {1 + len(SNACSettings().stages)}"  # harness train's bar: the pre-training, then each stage
    assert bar in row and bar in " ".join(" ".join(r) for r in _commands_table()["train"])
    c182 = _shipped_critics()["cessna182"]
    gamma = re.search(r"contracts the slowest mode by gamma = rho\(M\)\^n = (\d\.\d+)", snac_md)
    assert gamma and float(gamma.group(1)) == pytest.approx(c182["contraction_per_cycle"], abs=5e-4)
    bellman = [100 * s["bellman_residual"] for s in c182["stages"]]
    quoted = re.search(r"(\d\.\d)-(\d\.\d) % for the shipped cessna182 critic, (\d\.\d+) % at its last stage", snac_md)
    assert quoted, "docs/snac.md: the Bellman residuals of the shipped critic"
    lo, hi, last = (float(v) for v in quoted.groups())
    assert (lo, hi, last) == pytest.approx((min(bellman), max(bellman), bellman[-1]), abs=0.051)


def test_nightly_campaigns_as_the_readme_describes_them():
    """README: the nightly suite flies four seeded campaigns of a dozen samples each on the analytic plant
    (tests/test_regress.py checks that the baseline covers the suite)."""
    import yaml

    from harness.studies.regress import load_suite

    assert "four seeded campaigns of a dozen samples each on the analytic plant" in README.read_text(encoding="utf-8")
    _, entries = load_suite(ROOT / "regression/nightly.yaml")
    campaigns = [e for e in entries if e.kind == "campaign"]
    assert len(campaigns) == 4
    for e in campaigns:
        spec = yaml.safe_load(e.path.read_text())
        assert (spec["samples"], "seed" in spec, tuple(e.plants)) == (12, True, ("analytic",)), e.name


def test_grid_sizes_and_defaults_the_readme_quotes():
    """The fit-model grid (36 trims for the c172p), the fidelity grid and falsify's shrink budget."""
    from aircraft_models.jsbsim.settings import load_jsbsim_data
    from harness.falsify.search import DEFAULT_SHRINK_BUDGET
    from harness.studies.fidelity import ENVELOPE

    rows = {name: " ".join(" ".join(r) for r in rs) for name, rs in _commands_table().items()}
    s = load_jsbsim_data("c172p").identification
    assert f"({len(s.grid_airspeeds_fps) * len(s.grid_altitudes_ft)} for the c172p" in rows["fit-model"]
    grid = (", ".join(f"{v:g}" for v in ENVELOPE["airspeed_fps"]) + " ft/s x "
            + ", ".join(f"{v:g}" for v in ENVELOPE["altitude_ft"]) + " ft")
    assert f"(default {grid})" in rows["fidelity"]
    assert f"`--shrink-budget` simulations, default {DEFAULT_SHRINK_BUDGET}," in rows["falsify"]


def test_model_fingerprint_quoted_in_snac_md_is_the_codes_and_the_shipped_critics():
    """docs/snac.md names the current model-equation fingerprint; the code computes it and both shipped
    critics record it (else `harness run` would refuse them as "the model code changed")."""
    from controllers.snac import model_fingerprint

    snac_md = (ROOT / "docs/snac.md").read_text(encoding="utf-8")
    quoted = re.search(r"Both record the current fingerprint, ([0-9a-f]{16})", snac_md)
    assert quoted, "docs/snac.md: the sentence naming the current fingerprint"
    assert quoted.group(1) == model_fingerprint()
    assert {m["model_fingerprint"] for m in _shipped_critics().values()} == {model_fingerprint()}
