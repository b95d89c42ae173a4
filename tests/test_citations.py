"""One spelling for equation citations, the README's: "Eq. 6", "Eqs. 6-7", "Eqs. 20, 23" (never "Eq. (6)")."""
from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: "Eq. (6)", "Eqs. (6)-(7)", "Eq.13": a parenthesised number or no space after the abbreviation
OTHER_SPELLING = re.compile(r"\bEqs?\.\s*\(\d|\bEqs?\.\d")
#: files rewritten in parallel work on the compiled loop (issue 18 item 1); their citations follow there
ELSEWHERE = {"controllers/compiled.py"}


def _sources() -> list[Path]:
    out = [p for pkg in ("harness", "controllers", "aircraft_models") for p in (ROOT / pkg).rglob("*")
           if p.suffix in (".py", ".yaml", ".md")]
    return out + sorted((ROOT / "docs").glob("*.md")) + [ROOT / "README.md"]  # docs/reproduction*: generated


def other_spellings(text: str) -> list[str]:
    """The citations of ``text`` not in the README's style."""
    return [m.group(0) for m in OTHER_SPELLING.finditer(text)]


def test_one_spelling():
    found = {str(p.relative_to(ROOT)): hits for p in _sources()
             if str(p.relative_to(ROOT)) not in ELSEWHERE and (hits := other_spellings(p.read_text(encoding="utf-8")))}
    assert found == {}


def test_the_scan_sees_the_other_spellings():
    assert other_spellings("Eq. (6), Eqs. (6)-(7), J(Eq.13), Eq. 6, Eqs. 6-7, Eqs. 20, 23 (Eq. 42)") == [
        "Eq. (6", "Eqs. (6", "Eq.1"]
