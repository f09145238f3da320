"""The package's shape: the layer contracts of pyproject.toml hold, and no module imports itself in a circle."""

from __future__ import annotations

from pathlib import Path

import grimp
import networkx as nx

ROOT = Path(__file__).resolve().parents[2]


def test_the_layer_contracts_hold():
    from importlinter.cli import lint_imports

    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0


def test_no_module_imports_itself_through_others():
    graph = grimp.build_graph("mtnav", cache_dir=None)  # function-level (lazy) imports count too
    edges = nx.DiGraph((m, i) for m in graph.modules for i in graph.find_modules_directly_imported_by(m))
    cycles = list(nx.simple_cycles(edges))
    assert not cycles, f"{len(cycles)} import cycle(s), e.g. {' -> '.join(min(cycles, key=len))}"
