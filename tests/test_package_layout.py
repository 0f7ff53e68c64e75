"""The Python package's layout: every module documents its concern, the modules import each other
without a cycle, and the public names stay importable from where scripts import them."""

from __future__ import annotations

import ast
import importlib
import types
from pathlib import Path

import siloflow as sf

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "siloflow"


def _modules() -> dict[str, Path]:
    mods = {}
    for p in sorted(PACKAGE.rglob("*.py")):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        mods[".".join(parts)] = p
    return mods


def _imports(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports (at the top or inside a function), without its
    own parent packages (which Python initialises before any module of theirs)."""
    pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    targets: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                full = ".".join(base + ([node.module] if node.module else []))
            else:
                full = node.module or ""
            targets.add(full)
            targets.update(f"{full}.{a.name}" for a in node.names)
    out = set()
    for t in targets:
        parts = t.split(".")
        out.update(".".join(parts[:i]) for i in range(1, len(parts) + 1) if ".".join(parts[:i]) in mods)
    return {m for m in out if m != name and not name.startswith(m + ".")}


def test_every_module_has_a_docstring():
    for name, path in _modules().items():
        assert ast.get_docstring(ast.parse(path.read_text())), name


def test_no_import_cycles():
    mods = _modules()
    graph = {m: _imports(m, p, mods) for m, p in mods.items()}
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            assert state.get(n) != 1, " -> ".join(stack[stack.index(n):] + [n])
            if n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [])


def test_public_names_stay_where_they_were():
    import siloflow.analysis as an
    import siloflow.cli as cli
    import siloflow.converge as cv

    # One Run: the one Silo.run returns is the one the analysis reads.
    assert sf.Run is an.Run is importlib.import_module("siloflow.silo").Run
    for name in an.__all__ + ["Fit", "Analysis", "load_run", "analyze", "velocity_profile"]:
        assert hasattr(an, name), name
    assert isinstance(cv, types.ModuleType) and sf.converge is cv and callable(cv)
    for name in cv.__all__ + ["converge", "study", "contact_study", "window_results", "main"]:
        assert hasattr(cv, name), name
    for name in ("ArgumentParser", "UsageError", "run_subcommand", "main", "entry"):
        assert hasattr(cli, name), name
