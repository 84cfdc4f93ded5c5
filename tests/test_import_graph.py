"""The project's Python imports run one way: no import circle among the modules of ``envs/``,
``policies/``, ``embodiments/`` and ``cluster/``, and no module imports a higher layer.

Every ``import`` / ``from ... import`` statement counts, the ones inside functions too (a
function-level import hides a circle from Python's import machinery, not from this test). The
graph is read from the source with ``ast``; nothing is imported.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("embodiments", "envs", "policies", "cluster")
# Lowest first: a module may import its own layer and the layers before it.
LAYERS = {"embodiments": 0, "envs": 1, "policies": 2, "cluster": 3}


def modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> source file, for every ``.py`` file under ``PACKAGES``."""
    out: dict[str, Path] = {}
    for pkg in PACKAGES:
        for p in sorted((root / pkg).rglob("*.py")):
            parts = list(p.relative_to(root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = p
    return out


def import_graph(mods: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the project modules it imports (a name resolves to its longest known prefix:
    ``from policies import registry`` is ``policies.registry``, ``import envs.tasks.x as y`` is
    ``envs.tasks.x``)."""

    def resolve(name: str) -> str | None:
        while name and name not in mods:
            name = name.rpartition(".")[0]
        return name or None

    graph: dict[str, set[str]] = {m: set() for m in mods}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                    base = ".".join([*up, base] if base else up)
                targets = [f"{base}.{a.name}" for a in node.names]
            for t in targets:
                r = resolve(t)
                if r is not None and r != name:
                    graph[name].add(r)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle (``[a, b, ..., a]``) per back edge a depth-first search meets."""
    state: dict[str, int] = {}  # 1: on the stack, 2: done
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(u: str) -> None:
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                found.append([*stack[stack.index(v) :], v])
            elif v not in state:
                visit(v)
        stack.pop()
        state[u] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


def test_the_checker_sees_a_circle_through_a_function_level_import(tmp_path: Path) -> None:
    (tmp_path / "policies").mkdir()
    (tmp_path / "policies" / "__init__.py").write_text("")
    (tmp_path / "policies" / "a.py").write_text("from policies.b import g\n")
    (tmp_path / "policies" / "b.py").write_text("def g():\n    from policies import a\n")
    (tmp_path / "policies" / "c.py").write_text("from . import b\n")
    graph = import_graph(modules(tmp_path))
    assert graph["policies.c"] == {"policies.b"}
    assert cycles(graph) == [["policies.a", "policies.b", "policies.a"]]


def test_no_import_circle() -> None:
    found = cycles(import_graph(modules()))
    assert not found, "import circle(s): " + "; ".join(" -> ".join(c) for c in found)


def test_no_import_runs_up_a_layer() -> None:
    up = [
        f"{a} -> {b}"
        for a, targets in sorted(import_graph(modules()).items())
        for b in sorted(targets)
        if LAYERS[b.split(".")[0]] > LAYERS[a.split(".")[0]]
    ]
    assert not up, "upward import(s): " + "; ".join(up)
