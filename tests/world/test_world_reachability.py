"""Reachable cells rebuilt from geometry: exact on hand-made rooms, measured on the real grids."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.world.grid_cells import components_4, is_connected_4, snap_cells
from mtnav.world.grid_report import reconstruction_report
from mtnav.world.reachability import compare_cells, reconstruct_reachable
from mtnav.world.reachable_file import load_reachable_json
from mtnav.world.scene import Scene, SceneObject
from mtnav.world.thor import load_thor_scene

FRIDGE = "Fridge|+01.10|+00.00|+00.89"


def box(object_type: str, x0: float, x1: float, z0: float, z1: float, y0: float, y1: float,
        parent: str | None = None) -> SceneObject:
    return SceneObject(
        object_id=f"{object_type}|{(x0 + x1) / 2:+06.2f}|{y0:+06.2f}|{(z0 + z1) / 2:+06.2f}",
        object_type=object_type, center=((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2),
        size=(x1 - x0, y1 - y0, z1 - z0), parent=parent,
    )


def two_metre_room(walls_known: bool = True) -> Scene:
    objects = [
        box("Fridge", 0.8, 1.4, 0.72, 1.06, 0.0, 1.8),  # solid: 0.2 m clearance
        box("Apple", 0.2, 0.28, 0.2, 0.3, 0.0, 0.1, parent=FRIDGE),  # rests on a receptacle: ignored
        box("Painting", 1.9, 2.0, 0.3, 0.9, 1.0, 1.6),  # wall-mounted: ignored
        box("Cloth", 0.2, 0.6, 1.6, 1.9, 0.0, 0.02),  # lower than min_top: stepped over
        box("Cabinet", 0.2, 0.7, 1.2, 1.4, 1.6, 2.2),  # bottom above max_bottom: passed under
        box("Chair", 1.62, 1.9, 1.62, 1.9, 0.0, 0.9),  # open furniture: 0.1 m clearance
    ]
    return Scene(name="hand", room_type="kitchen", floor=(0.0, 0.0, 2.0, 2.0), objects=objects,
                 rooms=[(0.0, 0.0, 2.0, 2.0)] if walls_known else [])


def lattice(xs, zs) -> set[tuple[float, float]]:
    return {(x, z) for x in xs for z in zs}


# Worked out by hand: lattice points 0.25 .. 1.75 (at least 0.2 m inside the 2 m floor) on both axes, less
# - the Fridge (x 0.8-1.4, z 0.72-1.06) and every point closer than 0.2 m to it: x 0.75-1.5 at z 0.75 and 1.0;
#   at z = 1.25 (0.19 m off its edge) x 0.75 (corner distance 0.197), 1.0 and 1.25, but not x 1.5 (0.215);
# - the Chair (x, z 1.62-1.9) at its 0.1 m clearance: only (1.75, 1.75) -- (1.5, 1.75) is 0.12 m off.
ALL = lattice((0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75), (0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75))
BLOCKED = lattice((0.75, 1.0, 1.25, 1.5), (0.75, 1.0)) | {(0.75, 1.25), (1.0, 1.25), (1.25, 1.25), (1.75, 1.75)}
EXPECTED = ALL - BLOCKED


def as_set(cells: np.ndarray) -> set[tuple[float, float]]:
    return {(float(x), float(z)) for x, z in cells}


def test_hand_made_room_gives_exactly_the_worked_out_cells():
    cells = reconstruct_reachable(two_metre_room())
    assert len(EXPECTED) == 37
    assert as_set(cells) == EXPECTED


def test_unknown_walls_cut_the_floor_to_the_layout():
    # Objects span x 0.2-2.0, z 0.2-1.9; widened by 0.1 m that cuts the floor to x 0.1-2.0, z 0.1-2.0, so the
    # first row and column (0.25, now 0.15 m from the cut) go.
    cells = reconstruct_reachable(two_metre_room(walls_known=False))
    assert as_set(cells) == {c for c in EXPECTED if c[0] >= 0.5 and c[1] >= 0.5}


def test_the_largest_4_connected_component_is_kept():
    divider = box("Dresser", 0.9, 1.1, 0.0, 1.0, 0.0, 1.0)  # blocks x 0.75-1.25 across the whole room
    room = Scene(name="split", room_type="bedroom", floor=(0.0, 0.0, 2.25, 1.0), objects=[divider],
                 rooms=[(0.0, 0.0, 2.25, 1.0)])
    cells = reconstruct_reachable(room)
    assert as_set(cells) == lattice((1.5, 1.75, 2.0), (0.25, 0.5, 0.75))  # 9 right of it beat 6 left


def test_components_and_snapping():
    cells = np.array([[0, 0], [0.25, 0], [0.25, 0.25], [1.0, 1.0], [1.0, 1.25], [0.5, 0.5]])
    comps = components_4(cells)
    assert [len(c) for c in comps] == [3, 2, 1]
    assert as_set(comps[0]) == {(0.0, 0.0), (0.25, 0.0), (0.25, 0.25)}
    assert not is_connected_4(cells) and is_connected_4(comps[0])
    assert snap_cells(np.array([[0.2500004, 0.0], [0.25, -0.0000003]])).tolist() == [[0.25, 0.0]]


def test_compare_cells_counts_lattice_cells():
    pred = np.array([[0, 0], [0.25, 0], [0.5, 0]])
    truth = np.array([[0.25, 0], [0.5, 0.0000001], [0.75, 0], [1.0, 0]])
    m = compare_cells(pred, truth)
    assert m == {"precision": 2 / 3, "recall": 0.5, "n_pred": 3, "n_truth": 4}


@pytest.fixture(scope="session")
def shared_grids(shared_thor) -> dict[str, dict]:
    return {k: load_reachable_json(shared_thor / "reachable" / f"{k}.json") for k in ("ithor", "robothor")}


# Measured with the default rules (per-scene recall against the shared lower-bound grids): FloorPlan1 0.947,
# FloorPlan201 0.935, FloorPlan301 0.916, FloorPlan401 0.934, FloorPlan_Train1_1 0.945.
@pytest.mark.parametrize("name, source, min_recall", [
    ("FloorPlan1", "ithor", 0.93), ("FloorPlan201", "ithor", 0.92), ("FloorPlan301", "ithor", 0.90),
    ("FloorPlan_Train1_1", "robothor", 0.93),
])
def test_reconstruction_recall_on_real_scenes(shared_grids, name, source, min_recall):
    scene = load_thor_scene(name)
    assert scene.reachable_source == "reconstructed" and is_connected_4(scene.reachable)
    m = compare_cells(scene.reachable, np.array(shared_grids[source][name]))
    assert m["recall"] >= min_recall
    assert m["n_pred"] < 2 * m["n_truth"]  # not bought by flooding the floor


def test_reconstruction_report_pools_cells_per_room_type(shared_grids):
    names = ("FloorPlan1", "FloorPlan2", "FloorPlan401")
    subset = {n: shared_grids["ithor"][n] for n in names}
    subset["FloorPlan_test-challenge1_1"] = [[0.0, 0.0]]  # not in the metadata: skipped
    report = reconstruction_report(subset)
    assert sorted(report) == ["bathroom", "kitchen"]
    per = {n: compare_cells(load_thor_scene(n).reachable, np.array(subset[n])) for n in names}
    k = report["kitchen"]
    assert k["n_scenes"] == 2 and k["n_truth"] == per["FloorPlan1"]["n_truth"] + per["FloorPlan2"]["n_truth"]
    hits = sum(round(per[n]["recall"] * per[n]["n_truth"]) for n in ("FloorPlan1", "FloorPlan2"))
    assert k["recall"] == pytest.approx(hits / k["n_truth"])
    assert report["bathroom"]["recall"] == pytest.approx(per["FloorPlan401"]["recall"])
