"""The layers of docs/architecture.md hold: no module imports from a layer below its own (lazy
imports inside functions included), refinement never reaches the training stack, and no two
modules import each other in a cycle."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import networkx as nx
import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "src" / "hoic"


def _layers() -> dict[str, int]:
    """Package (or top-level module) → layer, from the table in docs/architecture.md."""
    text = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    table = text.split("<!-- layers")[1].split("<!-- /layers -->")[0]
    layers = {}
    for line in table.splitlines():
        row = re.match(r"\|\s*(\d+)\s*\|([^|]*)\|", line)
        if row:
            layers.update(dict.fromkeys(re.findall(r"`(\w+)`", row.group(2)), int(row.group(1))))
    return layers


def _modules() -> dict[str, Path]:
    """Every module of the package by its dotted name (a package by its ``__init__``)."""
    modules = {}
    for path in SOURCE.rglob("*.py"):
        parts = path.relative_to(SOURCE.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


MODULES = _modules()
LAYERS = _layers()


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, top_level_only: bool) -> set[str]:
    """The hoic modules a module imports (`from A import b` counts as A.b where that is a
    module, else as A), at run time: `if TYPE_CHECKING:` blocks are left out."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()

    def visit(nodes: list[ast.stmt]) -> None:
        for node in nodes:
            if isinstance(node, ast.If) and _is_type_checking(node):
                continue
            if isinstance(node, ast.Import):
                found.update(a.name for a in node.names if a.name.split(".")[0] == "hoic")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "hoic":
                for alias in node.names:
                    child = f"{node.module}.{alias.name}"
                    found.add(child if child in MODULES else node.module)
            if top_level_only:
                if isinstance(node, ast.If | ast.Try | ast.With):
                    visit([n for n in ast.iter_child_nodes(node) if isinstance(n, ast.stmt)])
            else:
                visit([n for n in ast.iter_child_nodes(node) if isinstance(n, ast.stmt)])

    visit(tree.body)
    return found


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "hoic"


def test_every_package_has_a_layer() -> None:
    packages = {_package(m) for m in MODULES} - {"hoic"}
    assert packages <= set(LAYERS), sorted(packages - set(LAYERS))


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_import_runs_down_a_layer(module: str) -> None:
    own = LAYERS.get(_package(module), 0)
    below = sorted(
        f"{imported} (layer {LAYERS[_package(imported)]})"
        for imported in _imports(MODULES[module], top_level_only=False)
        if LAYERS.get(_package(imported), 0) > own
    )
    assert not below, f"{module} (layer {own}) imports {', '.join(below)}"


def _graph(top_level_only: bool) -> nx.DiGraph:
    graph = nx.DiGraph()
    for module, path in MODULES.items():
        graph.add_node(module)
        graph.add_edges_from(
            (module, imported) for imported in _imports(path, top_level_only) if imported in MODULES
        )
    return graph


def test_refinement_and_policies_never_reach_the_training_stack() -> None:
    graph = _graph(top_level_only=False)
    for start in ("hoic.refine", "hoic.policy", "hoic.evaluate.runner"):
        reached = nx.descendants(graph, start)
        training = sorted(m for m in reached if _package(m) == "train")
        assert not training, f"{start} reaches {training}"


def test_no_import_cycles() -> None:
    graph = _graph(top_level_only=True)
    cycles = [c for c in nx.simple_cycles(graph) if len(c) > 1]
    assert not cycles, " ; ".join(" → ".join(c) for c in cycles[:5])
