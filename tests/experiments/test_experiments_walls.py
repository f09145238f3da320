"""RoboTHOR's interior walls in a report (``--free-cells``): where the data goes, what trains on it, what the report
says. Without walls a RoboTHOR agent walks and sees through them, so a reader must be told which world it was."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mtnav.experiments import schedule
from mtnav.experiments.runner import train_config_for
from mtnav.experiments.spec import WALLS_SUFFIX, ExperimentError, load_budget, load_experiment
from mtnav.report.build import dataset_grids
from mtnav.testing.logs import captured_log

APARTMENT = [f"FloorPlan_Val1_{i}" for i in range(1, 6)]  # the five variants share their walls

BUDGET = f"""
description: walls test
seeds: [0]
datasets:
  ithor: {{path: "{{out}}/ithor", scenes: [FloorPlan1], split: test, episodes: 5}}
  robothor: {{path: "{{out}}/robothor", scenes: {json.dumps(APARTMENT)}, split: test, episodes: 5}}
train:
  preset: quick
experiments: [baseline, robothor_baseline]
figure_experiment: baseline
"""


@pytest.fixture()
def budget_file(tmp_path: Path) -> Path:
    path = tmp_path / "walls.yaml"
    path.write_text(BUDGET)
    return path


def test_free_cells_move_only_the_robothor_dataset_to_its_walls_twin(budget_file: Path, tmp_path: Path) -> None:
    plain = load_budget(str(budget_file))
    assert plain.with_free_cells(None) is plain and plain.free_cells is None
    walled = plain.with_free_cells("cells.json")
    assert walled.free_cells == "cells.json"
    assert walled.datasets["ithor"] == plain.datasets["ithor"]  # iTHOR has its walls: its runs stay valid
    assert walled.datasets["robothor"].path == plain.datasets["robothor"].path + WALLS_SUFFIX
    assert walled.datasets["robothor"].free_cells == "cells.json"
    out = tmp_path / "out"
    cfg = train_config_for(load_experiment("robothor_baseline"), walled, 0, out)
    assert Path(cfg.data) == out / ("robothor" + WALLS_SUFFIX)  # the run trains on the walled world


def test_a_report_builds_robothor_with_walls_and_says_which_world_it_used(budget_file: Path, tmp_path: Path,
                                                                          shared_thor: Path) -> None:
    free = shared_thor / "reachable" / "robothor.json"
    out = tmp_path / "out"
    walled = load_budget(str(budget_file)).with_free_cells(free)
    with captured_log() as said:
        folders = schedule.prepare_datasets(walled, out)
    assert folders["robothor"] == out / ("robothor" + WALLS_SUFFIX)
    text = dataset_grids(folders["robothor"])
    assert text == "grids: 5 reconstructed+walls:robothor.json"  # every variant walled, none flagged
    assert not any("without interior walls" in line for line in said)
    with captured_log() as said:
        folders = schedule.prepare_datasets(load_budget(str(budget_file)), out)  # the wall-less one, beside it
    assert any(line.startswith("dataset robothor: RoboTHOR without interior walls") for line in said), said
    assert folders["robothor"] == out / "robothor" and (out / ("robothor" + WALLS_SUFFIX)).is_dir()
    assert "5 RoboTHOR scenes without interior walls" in dataset_grids(folders["robothor"])
    assert "without interior walls" not in dataset_grids(folders["ithor"])  # iTHOR's cells are the real ones


def test_a_missing_free_cells_file_is_refused_by_name(budget_file: Path, tmp_path: Path) -> None:
    with pytest.raises(ExperimentError, match="--free-cells .*nope.json: no such file"):
        schedule.run_budget(str(budget_file), tmp_path / "out", free_cells=tmp_path / "nope.json")
