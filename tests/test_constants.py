"""Each physical constant has one home, aircraft_models/constants.py (the ISA values: atmosphere.py),
and its value is the definition's."""
from __future__ import annotations

import ast
import inspect
import math
from pathlib import Path

import pytest

from aircraft_models import constants
from aircraft_models.aircraft import MassData
from aircraft_models.constants import G_FPS2, KT_TO_FPS
from harness.judge.metrics import run_metrics

ROOT = Path(__file__).resolve().parent.parent
#: value -> its one home; a float literal within 1e-4 of one of these elsewhere is a second copy
HOMES = {G_FPS2: "aircraft_models/constants.py", KT_TO_FPS: "aircraft_models/constants.py",
         math.pi / 180.0: "math.radians", 180.0 / math.pi: "math.degrees"}


def test_values_are_the_definitions():
    m = 0.3048  # ft, exactly
    assert G_FPS2 == pytest.approx(9.80665 / m, abs=5e-5)  # the paper's 32.174
    assert KT_TO_FPS == pytest.approx(1852.0 / 3600.0 / m, rel=1e-7)


def test_defaults_are_the_constant():
    assert MassData.model_fields["g_fps2"].default == G_FPS2
    assert inspect.signature(run_metrics).parameters["g_fps2"].default == G_FPS2


def _is_pi(n: ast.AST) -> bool:
    return isinstance(n, ast.Attribute) and n.attr == "pi"


def _copies(path: Path) -> list[tuple[int, float]]:
    """(line, value) of every float literal in ``path`` that repeats one of :data:`HOMES`, and of every
    hand-written ``pi / 180`` or ``180 / pi``."""
    out = []
    for n in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(n, ast.Constant) and isinstance(n.value, float) \
                and any(math.isclose(n.value, v, rel_tol=1e-4) for v in HOMES):
            out.append((n.lineno, n.value))
        elif isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div) and (_is_pi(n.left) or _is_pi(n.right)):
            other = n.right if _is_pi(n.left) else n.left
            if isinstance(other, ast.Constant) and other.value == 180:
                out.append((n.lineno, math.pi / 180.0 if _is_pi(n.left) else 180.0 / math.pi))
    return out


def test_no_second_copy_in_the_code():
    home = Path(constants.__file__).resolve()
    found = {str(p.relative_to(ROOT)): c for pkg in ("aircraft_models", "controllers", "harness")
             for p in sorted((ROOT / pkg).rglob("*.py")) if p.resolve() != home and (c := _copies(p))}
    assert found == {}, f"physical constants written out again (use aircraft_models.constants): {found}"


def test_the_scan_sees_a_copy(tmp_path):
    p = tmp_path / "m.py"
    p.write_text("import math\n\ndef f(x):\n    return x * 32.174 + 57.29578\n\nrad = math.pi / 180.0\n")
    assert sorted(line for line, _ in _copies(p)) == [4, 4, 6]
