# SPDX-FileCopyrightText: 2026 deepc_ros developers
# SPDX-License-Identifier: BSD-3-Clause
"""Structure of the installed package: layers, no import cycle, rclpy only in nodes, no harness.

The import graph is read from the source with ``ast`` (nothing is imported), so the tests see
every ``import`` / ``from ... import`` of a deepc_ros module, function-level ones included, and
leave out ``if TYPE_CHECKING:`` blocks (they never run). Edge rules:

- ``import a.b.c`` is an edge to ``a.b.c``; ``from a.b import c`` is an edge to ``a.b.c`` when that
  is a module of the package, otherwise to ``a.b`` (``c`` is a name defined in ``a.b``).
- Relative imports are resolved against the importing module's package.
- A ``"module:attribute"`` string (a builder of the method table, imported on first use) is an
  edge to that module, as a function-level import: it runs whenever the builder does.
- The implicit import of a parent package (``a.b`` runs ``a/__init__.py`` first) is not an edge of
  the cycle graph: Python initialises the parent before the child, so it never closes a cycle by
  itself. It does count for rclpy (test (b)): whatever a parent ``__init__`` imports at module level
  runs on ``import a.b``.
"""
from __future__ import annotations

import ast
import importlib.util
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, Optional, Set, Tuple

import pytest

PACKAGE = "deepc_ros"
BUILDER_RE = re.compile(rf"^({PACKAGE}(?:\.[A-Za-z_][A-Za-z0-9_]*)+):[A-Za-z_][A-Za-z0-9_]*$")
NODES = f"{PACKAGE}.nodes"
TESTS_DIR = Path(__file__).resolve().parent


def _package_dir() -> Path:
    spec = importlib.util.find_spec(PACKAGE)
    assert spec is not None and spec.submodule_search_locations, f"{PACKAGE} is not installed"
    return Path(list(spec.submodule_search_locations)[0])


def _module_files() -> Dict[str, Path]:
    """Module name -> source file of every module of the installed package."""
    root = _package_dir()
    out: Dict[str, Path] = {}
    for path in sorted(root.rglob("*.py")):
        rel = path.relative_to(root.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _module_files()


@dataclass
class Imports:
    """The deepc_ros modules one module imports (all levels; module level only), and its others."""

    internal_all: Set[str] = field(default_factory=set)
    internal_top: Set[str] = field(default_factory=set)
    external_all: Set[str] = field(default_factory=set)
    external_top: Set[str] = field(default_factory=set)
    builders: Set[str] = field(default_factory=set)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _walk(body: List[ast.stmt], top: bool) -> Iterator[Tuple[ast.stmt, bool]]:
    """(import statement, at module level?) for every import outside ``if TYPE_CHECKING:``."""
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node, top
        elif isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _walk(node.orelse, top)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            yield from _walk(node.body, False)
        elif isinstance(node, ast.ClassDef):
            yield from _walk(node.body, top)  # a class body runs at import
        else:
            for name in ("body", "orelse", "finalbody", "handlers", "cases"):
                sub = getattr(node, name, None)
                if isinstance(sub, list):
                    yield from _walk([s for s in sub if isinstance(s, ast.AST)], top)


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".") if is_pkg else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)] if node.level > 1 else base
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str) -> Imports:
    tree = ast.parse(MODULES[module].read_text(), str(MODULES[module]))
    out = Imports()
    for node, top in _walk(tree.body, True):
        targets: List[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        else:
            base = _resolve(module, node)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                targets.append(sub if sub in MODULES else base)
        for target in targets:
            if target == PACKAGE or target.startswith(PACKAGE + "."):
                # ``import deepc_ros.x.y`` of a name that is not a module (e.g. a typo) still points
                # at its deepest existing module.
                while target not in MODULES and "." in target:
                    target = target.rsplit(".", 1)[0]
                out.internal_all.add(target)
                if top:
                    out.internal_top.add(target)
            else:
                root = target.split(".")[0]
                out.external_all.add(root)
                if top:
                    out.external_top.add(root)
    for node in ast.walk(tree):  # builder strings: imported when the builder first runs
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            m = BUILDER_RE.match(node.value)
            if m:
                target = m.group(1)
                while target not in MODULES and "." in target:
                    target = target.rsplit(".", 1)[0]
                out.internal_all.add(target)
                out.builders.add(target)
    out.internal_all.discard(module)
    out.internal_top.discard(module)
    return out


IMPORTS: Dict[str, Imports] = {m: _imports(m) for m in MODULES}


def _find_cycle(graph: Dict[str, Set[str]]) -> Optional[List[str]]:
    """One cycle of ``graph`` as [a, b, ..., a], or None (iterative DFS with colours)."""
    colour: Dict[str, int] = {}
    for start in sorted(graph):
        if colour.get(start):
            continue
        stack: List[Tuple[str, Iterator[str]]] = [(start, iter(sorted(graph[start])))]
        path = [start]
        colour[start] = 1
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                colour[node] = 2
                stack.pop()
                path.pop()
            elif colour.get(child) == 1:
                return path[path.index(child):] + [child]
            elif not colour.get(child):
                colour[child] = 1
                path.append(child)
                stack.append((child, iter(sorted(graph.get(child, ())))))
    return None


def test_module_discovery_sees_the_package():
    # The other tests pass vacuously on an empty graph; make sure the walk found the real package.
    assert f"{PACKAGE}.control.controller" in MODULES
    assert f"{PACKAGE}.config" in IMPORTS[f"{PACKAGE}.control.controller"].internal_all


def test_cycle_finder_reports_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _find_cycle(graph) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_no_import_cycle():
    graph = {m: set(imp.internal_all) for m, imp in IMPORTS.items()}
    cycles = []
    # Report every independent cycle: remove one edge of each found cycle and look again.
    while (cycle := _find_cycle(graph)) is not None:
        cycles.append(" -> ".join(cycle))
        graph[cycle[0]].discard(cycle[1])
    assert not cycles, "import cycles (function-level imports included):\n  " + "\n  ".join(cycles)


#: The layers, bottom to top. A module imports (at any level, builder strings included) only
#: modules of its own layer or below: the base settings and helpers; the functional core;
#: what the nodes, bag tools and benchmarks agree on (rclpy-free); the applications; the ROS 2
#: nodes and the command line.
LAYERS: Tuple[Tuple[str, Tuple[str, ...]], ...] = (
    ("base", (f"{PACKAGE}.config", f"{PACKAGE}.metrics", f"{PACKAGE}.errors",
              f"{PACKAGE}.jsonio", f"{PACKAGE}._lazy")),
    ("core", (f"{PACKAGE}.control", f"{PACKAGE}.sim")),
    ("ros", (f"{PACKAGE}.ros",)),
    ("applications", (f"{PACKAGE}.bags", f"{PACKAGE}.studies")),
    ("top", (f"{PACKAGE}.nodes", f"{PACKAGE}.cli", PACKAGE)),
)


def _layer(module: str) -> int:
    """Index in LAYERS of a module (its longest matching prefix)."""
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, index = len(prefix), i
    assert index is not None, f"{module} is in no layer: add it to LAYERS"
    return index


def test_every_module_has_a_layer():
    for module in MODULES:
        _layer(module)


def test_builder_strings_count_as_imports():
    # The method table names its builders as strings: they are edges of the graph.
    table = IMPORTS[f"{PACKAGE}.control.methods"]
    assert f"{PACKAGE}.control.builders" in table.builders
    assert f"{PACKAGE}.control.builders" in table.internal_all
    assert BUILDER_RE.match("deepc_ros.control.lifted:LiftedOP")
    assert not BUILDER_RE.match("deepc_ros.control.lifted LiftedOP")


def test_layers_import_only_downwards():
    bad = []
    for module in sorted(MODULES):
        mine = _layer(module)
        for target in sorted(IMPORTS[module].internal_all):
            if target == PACKAGE:
                continue  # the package itself runs first anyway (and exports lazily)
            if _layer(target) > mine:
                how = "names a builder in" if target in IMPORTS[module].builders else "imports"
                bad.append(f"{module} ({LAYERS[mine][0]}) {how} {target} "
                           f"({LAYERS[_layer(target)][0]})")
    assert not bad, "imports against the layer order:\n  " + "\n  ".join(bad)


def test_core_imports_no_ros_helper_bag_study_or_node():
    for module in (m for m in MODULES if _layer(m) <= 1):
        for target in IMPORTS[module].internal_all:
            assert _layer(target) <= 1 or target == PACKAGE, f"{module} imports {target}"


def _parents(module: str) -> List[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _loaded_at_import(module: str) -> Set[str]:
    """The deepc_ros modules that ``import module`` runs: parents, then module-level ones, deep."""
    seen: Set[str] = set()
    todo = [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(_parents(m))
        todo.extend(IMPORTS[m].internal_top)
    return seen


def _is_node_module(module: str) -> bool:
    return module == NODES or module.startswith(NODES + ".")


def test_rclpy_only_in_nodes():
    bad = []
    for module in sorted(MODULES):
        if _is_node_module(module):
            continue
        if "rclpy" in IMPORTS[module].external_all:
            bad.append(f"{module} imports rclpy")
            continue
        via = sorted(m for m in _loaded_at_import(module) if "rclpy" in IMPORTS[m].external_top)
        if via:
            bad.append(f"{module} loads rclpy at import through {', '.join(via)}")
    assert not bad, "\n".join(bad)


def test_nodes_package_import_does_not_load_rclpy():
    # ``import deepc_ros.nodes.<tool>`` must not pay for rclpy through the package __init__.
    via = sorted(m for m in _loaded_at_import(NODES) if "rclpy" in IMPORTS[m].external_top)
    assert not via, f"import {NODES} loads rclpy through {', '.join(via)}"


def test_packages_do_not_load_matplotlib_at_import():
    # Plots are optional: the subpackage __init__ files re-export lazily.
    for pkg in (m for m, p in MODULES.items() if p.name == "__init__.py"):
        via = sorted(m for m in _loaded_at_import(pkg) if "matplotlib" in IMPORTS[m].external_top)
        assert not via, f"import {pkg} loads matplotlib through {', '.join(via)}"


def test_no_test_harness_in_the_installed_package():
    # Helpers of the test suite (tests/*.py that are not test files) and anything named like a test
    # or soak harness belong in tests/, never in the installed package.
    helpers = {p.stem for p in TESTS_DIR.glob("*.py")
               if not p.stem.startswith("test_")} - {"__init__"}
    assert "soak" in helpers  # the soak harness lives in tests/
    bad = []
    for module in sorted(MODULES):
        leaf = module.rsplit(".", 1)[-1]
        if any(word in leaf.lower() for word in ("test", "soak", "conftest")) or leaf in helpers:
            bad.append(f"{module} ({MODULES[module]})")
    assert not bad, "test harness modules in the installed package: " + ", ".join(bad)


@pytest.mark.parametrize("module", sorted(m for m, p in MODULES.items() if p.name == "__init__.py"))
def test_subpackage_init_is_documented(module):
    tree = ast.parse(MODULES[module].read_text())
    doc = ast.get_docstring(tree)
    assert doc, f"{module}: no module docstring"
    if module != PACKAGE:
        names = {n.id for node in ast.walk(tree) if isinstance(node, ast.Assign)
                 for n in node.targets if isinstance(n, ast.Name)}
        assert "__all__" in names, f"{module}: no __all__"
