"""The architecture as a test: the import graph of the package, built from the AST.

Every arrow points down (DESIGN.md "Layout"):

* packages: ``models`` <- ``estimator`` <- ``envs``; ``estimator`` reaches into ``models`` only for
  the Earth model, rotations, units, errors and the config translator;
* inside ``envs``: ``scenario`` <- ``run`` <- ``records``, ``replay``, ``gym``, ``tools`` <- ``cli``
  (nothing imports the CLI);
* no import cycle, counting imports inside functions as well as at module level.

The checker itself is tested on planted graphs, so that a broken checker cannot pass the package.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOPS = {"models": "alignlab.models", "estimator": "alignlab.estimator", "envs": "alignlab.envs"}
PACKAGE_RANK = {"alignlab.models": 0, "alignlab.estimator": 1, "alignlab.envs": 2}
#: layers inside envs (the package itself and compatibility shims at its top rank with the layer they re-export)
ENVS_RANK = {"scenario": 0, "run": 1, "records": 2, "replay": 2, "gym": 2, "tools": 2, "gym_env": 2, "cli": 3}
ESTIMATOR_MAY_USE = {"alignlab.models.earth", "alignlab.models.rotations", "alignlab.models.units",
                     "alignlab.models.errors", "alignlab.models.config", "alignlab.models.jit"}


def package_modules(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every module of the three source folders."""
    out = {}
    for folder, pkg in TOPS.items():
        for p in sorted((root / folder).rglob("*.py")):
            parts = [x for x in p.relative_to(root / folder).with_suffix("").parts if x != "__init__"]
            out[".".join([pkg, *parts])] = p
    return out


def _targets(name: str, path: Path, node: ast.Import | ast.ImportFrom, modules: Mapping[str, Path]) -> list[str]:
    if isinstance(node, ast.Import):
        cands = [a.name for a in node.names]
    else:
        base = node.module or ""
        if node.level:
            pkg = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
            pkg = pkg[: len(pkg) - node.level + 1]
            base = ".".join(pkg + ([base] if base else []))
        cands = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names]
    out = []
    for c in cands:
        while c and c not in modules:        # `import alignlab.models.earth.x` -> the module that exists
            c = c.rpartition(".")[0]
        if c and c != name:
            out.append(c)
    return out


def import_graph(modules: Mapping[str, Path]) -> dict[str, set[str]]:
    """Module -> the package modules it imports (module level and inside functions)."""
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                deps.update(_targets(name, path, node, modules))
        graph[name] = deps
    return graph


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def rank(module: str) -> tuple[int, int]:
    """(package rank, layer rank inside envs) of a module."""
    pkg = ".".join(module.split(".")[:2])
    layer = 0
    if pkg == "alignlab.envs":
        parts = module.split(".")
        layer = ENVS_RANK.get(parts[2], 1) if len(parts) > 2 else 0
    return PACKAGE_RANK[pkg], layer


def upward_imports(graph: Mapping[str, Iterable[str]]) -> list[str]:
    """Every import from a lower layer into a higher one, as 'a -> b'."""
    bad = []
    for a, deps in graph.items():
        for b in deps:
            if rank(b) > rank(a) and not (a == "alignlab.envs" or b == "alignlab.envs"):
                bad.append(f"{a} -> {b}")
            elif a.startswith("alignlab.estimator") and b.startswith("alignlab.models") and b not in ESTIMATOR_MAY_USE:
                bad.append(f"{a} -> {b} (the estimator uses only {sorted(ESTIMATOR_MAY_USE)})")
    return sorted(bad)


# --- the checker on planted graphs ---------------------------------------------------------------

def test_checker_finds_a_planted_cycle_and_an_upward_arrow():
    g = {"alignlab.envs.run.a": {"alignlab.envs.run.b"}, "alignlab.envs.run.b": {"alignlab.envs.run.c"},
         "alignlab.envs.run.c": {"alignlab.envs.run.a"}, "alignlab.models.x": {"alignlab.envs.cli.main"},
         "alignlab.envs.cli.main": set(), "alignlab.envs.tools.t": {"alignlab.envs.cli.main"},
         "alignlab.estimator.e": {"alignlab.models.vehicles"}, "alignlab.models.vehicles": set()}
    assert cycles(g) == [["alignlab.envs.run.a", "alignlab.envs.run.b", "alignlab.envs.run.c"]]
    assert upward_imports(g) == [
        "alignlab.envs.tools.t -> alignlab.envs.cli.main",
        "alignlab.estimator.e -> alignlab.models.vehicles (the estimator uses only "
        f"{sorted(ESTIMATOR_MAY_USE)})",
        "alignlab.models.x -> alignlab.envs.cli.main"]


def test_graph_sees_function_level_and_relative_imports(tmp_path):
    (tmp_path / "envs" / "run").mkdir(parents=True)
    (tmp_path / "models").mkdir()
    (tmp_path / "estimator").mkdir()
    (tmp_path / "envs" / "run" / "__init__.py").write_text("")
    (tmp_path / "envs" / "run" / "a.py").write_text("def f():\n    from . import b\n")
    (tmp_path / "envs" / "run" / "b.py").write_text("import alignlab.envs.run.a\n")
    g = import_graph(package_modules(tmp_path))
    assert g["alignlab.envs.run.a"] == {"alignlab.envs.run.b"}
    assert cycles(g) == [["alignlab.envs.run.a", "alignlab.envs.run.b"]]


# --- the package -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def graph():
    mods = package_modules()
    assert len(mods) > 40, "the source folders were not found"
    return import_graph(mods)


def test_no_import_cycle(graph):
    assert cycles(graph) == []


def test_every_arrow_points_down(graph):
    assert upward_imports(graph) == []


def test_nothing_imports_the_cli(graph):
    users = sorted(a for a, deps in graph.items() for b in deps
                   if b.startswith("alignlab.envs.cli") and not a.startswith("alignlab.envs.cli"))
    assert users == []
