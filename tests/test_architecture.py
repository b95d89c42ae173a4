"""The layout holds: no import cycle among the project's modules, and no module reads another's private names.

Read from the source (ast), nothing imported: an import inside a function counts as much as one at the top,
since a cycle through a lazy import is still a cycle a reader must untangle.
"""
from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("harness", "aircraft_models", "controllers")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for p in (ROOT / pkg).rglob("*.py"):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module ``name`` refers to (a module, or a package's ``__init__``), or None."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


@functools.cache
def _tree(mod: str) -> ast.Module:
    """``mod``'s syntax tree, parsed once for both tests (parsing every module is most of their time)."""
    return ast.parse(MODULES[mod].read_text())


@functools.cache
def _imports(mod: str) -> list[tuple[str, list[str]]]:
    """(module imported, names taken from it) for every import statement of ``mod``."""
    tree = _tree(mod)
    is_pkg = MODULES[mod].name == "__init__.py"
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = mod.split(".") if is_pkg else mod.split(".")[:-1]
                pkg = pkg[:len(pkg) - node.level + 1]
                base = ".".join(pkg + ([base] if base else []))
            for a in node.names:
                full = f"{base}.{a.name}"
                if full in MODULES:  # `from pkg import module`
                    out.append((full, []))
                else:
                    out.append((base, [a.name]))
    return out


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _ in _imports(m):
            r = _resolve(target)
            if r is not None and r != m and not (MODULES[m].name == "__init__.py" and r.startswith(m + ".")):
                g[m].add(r)
    return g


@pytest.mark.slow
def test_no_import_cycle() -> None:
    g = _graph()
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(g[m]):
            if state.get(n) == 1:
                cycles.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(g):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles: " + "; ".join(" -> ".join(c) for c in cycles)


#: the standard library's public names that start with an underscore (os._exit: how a forked child leaves
#: without running the parent's clean-up)
PUBLIC_UNDERSCORED = {"os._exit"}


def _private_reads(mod: str) -> list[str]:
    """Private names of other project modules that ``mod`` imports, or reads as attributes of
    objects it does not own (``x._name`` where ``x`` is not ``self``/``cls``)."""
    found = [f"{target}.{n}" for target, names in _imports(mod) if _resolve(target) not in (None, mod)
             for n in names if n.startswith("_") and not n.startswith("__")]
    for node in ast.walk(_tree(mod)):
        if (isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__")
                and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))
                and ast.unparse(node) not in PUBLIC_UNDERSCORED):
            # a module-level private name of this module's own, through an alias, is not a cross-module read
            found.append(f"{ast.unparse(node)} (line {node.lineno})")
    return found


def test_no_module_reads_another_modules_private_names() -> None:
    reads = {m: r for m in sorted(MODULES) if (r := _private_reads(m))}
    assert not reads, "private names read across modules:\n" + "\n".join(
        f"  {m}: {', '.join(r)}" for m, r in reads.items())
