"""The package's shape: the layer contracts of pyproject.toml hold, and no module imports itself in a circle."""

from __future__ import annotations

from pathlib import Path

import grimp
import networkx as nx

ROOT = Path(__file__).resolve().parents[2]


def test_the_layer_contracts_hold():
    import logging

    from importlinter.cli import lint_imports

    # import-linter configures logging with disable_existing_loggers: every mtnav logger made so far would go
    # silent for the rest of the test process (and the tests that read its notices fail by test order)
    enabled = [lg for lg in logging.root.manager.loggerDict.values()
               if isinstance(lg, logging.Logger) and not lg.disabled]
    try:
        assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True) == 0
    finally:
        for lg in enabled:
            lg.disabled = False


def test_no_module_imports_itself_through_others():
    graph = grimp.build_graph("mtnav", cache_dir=None)  # function-level (lazy) imports count too
    edges = nx.DiGraph((m, i) for m in graph.modules for i in graph.find_modules_directly_imported_by(m))
    cycles = list(nx.simple_cycles(edges))
    assert not cycles, f"{len(cycles)} import cycle(s), e.g. {' -> '.join(min(cycles, key=len))}"


def test_the_speed_seam_is_an_import_contract():
    """Outside mtnav.speed, code imports the speed machinery through mtnav.speed.path alone (issue #34)."""
    import tomllib

    contracts = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]["contracts"]
    seam = next(c for c in contracts if c["name"].startswith("speed seam"))
    assert set(seam["forbidden_modules"]) == {f"mtnav.speed.{m}" for m in ("compile", "hardware", "lstm_tape",
                                                                           "cell_tape")}
    packages = {p.name for p in (ROOT / "src" / "mtnav").iterdir() if (p / "__init__.py").is_file()}
    assert {f"mtnav.{p}" for p in packages - {"speed"}} <= set(seam["source_modules"])


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for p in (ROOT / "src").rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, f"modules over 400 lines: {long}"
