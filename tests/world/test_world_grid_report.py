"""The recall figures of the README's grid tables, on the shared lower-bound grids (skipped where absent)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtnav.world.alfworld_grids import RealGrids
from mtnav.world.grid_cells import cell_set
from mtnav.world.grid_report import ithor_report, mean_path, on_wall, robothor_report

APARTMENTS = ("FloorPlan_Train1", "FloorPlan_Val2", "FloorPlan_Train7")


def test_on_wall_and_mean_path_count_what_they_say():
    known = {(0, j) for j in range(5)} | {(2, j) for j in range(5)}
    ours = known | {(1, 0), (1, 4), (3, 0)}
    assert on_wall(ours, known) == 2  # (1, 0) and (1, 4) sit between known cells; (3, 0) does not
    assert mean_path(ours, {(0, 2), (2, 2)}) == 6.0  # around through row 0 or row 4: 2 + 2 + 2 moves


@pytest.fixture(scope="module")
def robothor(shared_thor):
    grids = json.loads((shared_thor / "reachable" / "robothor.json").read_text())
    return {k: v for k, v in grids.items() if k.rsplit("_", 1)[0] in APARTMENTS}


def test_robothor_walls_keep_recall_and_clear_the_wall_lines(robothor):
    r = {kind: rows["apartment"] for kind, rows in robothor_report(robothor).items()}
    before, after, held = r["reconstructed"], r["walls"], r["walls, held out"]
    assert before["n_scenes"] == after["n_scenes"] == held["n_scenes"] == 15
    assert after["recall"] == 1.0  # each variant's own known cells are always in its grid
    assert held["recall"] >= before["recall"] > 0.9  # walls from the other variants lose nothing the rebuild had
    assert after["on_wall"] * 5 < before["on_wall"] and held["on_wall"] * 4 < before["on_wall"]
    assert after["mean_path"] > before["mean_path"] + 1.5  # paths go round the walls, through the doors
    assert after["precision"] > before["precision"]


def test_ithor_fitting_restores_what_a_fringe_less_layout_lacks(shared_thor):
    grids = json.loads((shared_thor / "reachable" / "ithor.json").read_text())
    names = ("FloorPlan1", "FloorPlan201", "FloorPlan301", "FloorPlan401")
    reference = {n: grids[n] for n in names}
    # A stand-in for alfworld's layouts: the known cells less every cell next to an unknown one.
    layouts = {}
    for n in names:
        s = cell_set(np.array(grids[n]))
        inner = [c for c in s if all((c[0] + a, c[1] + b) in s for a in (-1, 0, 1) for b in (-1, 0, 1))]
        layouts[n] = np.array(sorted(inner), dtype=np.float64) * 0.25
    r = ithor_report(reference, RealGrids(origin="test", cells=layouts))
    for room in ("kitchen", "living_room", "bedroom", "bathroom"):
        alf, real = r["alfworld"][room], r["real"][room]
        assert alf["precision"] == 1.0 and real["recall_alfworld"] > 0.8  # islands of the stand-in are dropped
        assert real["recall"] > alf["recall"] + 0.1  # the fringe comes back
        assert real["precision"] > 0.95  # and it is (nearly all) the fringe the stand-in lost, nothing beyond
