"""The drift rule that fits a real (ai2thor 2.1) grid to 5.0 objects, on a hand-made scene whose answer is
computed here independently: covered cells, the restored fringe, paths to targets out of reach."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from mtnav.world.grid_cells import cell_set, is_connected_4
from mtnav.world.grid_drift import DriftRules, covered_cells, fit_real_grid
from mtnav.world.scene import Scene, SceneObject

FLOOR = (-2.0, -2.0, 2.0, 2.0)


def box(oid: str, kind: str, x0: float, z0: float, x1: float, z1: float, top: float, parent: str | None = None,
        bottom: float = 0.0) -> SceneObject:
    return SceneObject(oid, kind, ((x0 + x1) / 2, (bottom + top) / 2, (z0 + z1) / 2), (x1 - x0, top - bottom, z1 - z0),
                       parent=parent)


CHAIR = box("Chair|1", "Chair", -1.2, 0.8, -0.8, 1.2, 0.9)  # moved onto real cells: small, drops them
SOFA = box("Sofa|1", "Sofa", -1.8, -1.25, -0.2, -0.75, 0.8)  # a long box over real cells: they stay
TABLE = box("SideTable|1", "SideTable", 1.3, 1.3, 1.7, 1.7, 0.6)
CLOCK = box("AlarmClock|1", "AlarmClock", 1.45, 1.45, 1.55, 1.55, 0.7, parent="SideTable|1", bottom=0.6)


def scene() -> Scene:
    return Scene(name="Hand", room_type="bedroom", floor=FLOOR, rooms=[FLOOR], objects=[CHAIR, SOFA, TABLE, CLOCK])


def lattice() -> list[tuple[float, float]]:
    """Points 0.2 m or more inside the floor (the agent's radius from the walls)."""
    vals = [v * 0.25 for v in range(-7, 8)]  # -1.75 .. 1.75
    return list(itertools.product(vals, vals))


def distance(p: tuple[float, float], o: SceneObject) -> float:
    dx = max(o.lo[0] - p[0], 0.0, p[0] - o.hi[0])
    dz = max(o.lo[2] - p[1], 0.0, p[1] - o.hi[2])
    return math.hypot(dx, dz)


def free_at_radius(p: tuple[float, float]) -> bool:
    return all(distance(p, o) >= 0.2 - 1e-9 for o in (CHAIR, SOFA, TABLE))


def key(p: tuple[float, float]) -> tuple[int, int]:
    return round(p[0] / 0.25), round(p[1] / 0.25)


def real_cells() -> np.ndarray:
    """The 'real' grid: every lattice point with x <= 0, the ones under the chair and the sofa included."""
    return np.array([p for p in lattice() if p[0] <= 0])


def test_only_small_objects_drop_the_real_cells_they_cover():
    real = real_cells()
    covered = covered_cells(scene(), real)
    under_chair = {key(p) for p in map(tuple, real) if -1.15 < p[0] < -0.85 and 0.85 < p[1] < 1.15}
    assert under_chair == {(-4, 4)}  # (-1.0, 1.0) only
    assert {key(p) for p in map(tuple, real[covered])} == under_chair
    # Inside the sofa's footprint less the 0.05 m inset: x from -1.5 to -0.5 on the z = -1.0 row.
    under_sofa = [p for p in map(tuple, real) if -1.75 < p[0] < -0.25 and -1.2 < p[1] < -0.8]
    assert len(under_sofa) == 5 and not covered_cells(scene(), np.array(under_sofa)).any()
    # A wider rule drops those under the sofa too.
    assert covered_cells(scene(), np.array(under_sofa), DriftRules(covered_max_side=2.0)).all()


def test_the_fringe_comes_back_where_the_agent_fits_and_targets_get_a_path():
    real = real_cells()
    cells, report = fit_real_grid(scene(), real)
    got = cell_set(cells)
    kept = {key(p) for p in map(tuple, real)} - {(-4, 4)}
    by_key = {key(p): p for p in lattice()}
    ring = {(i + a, j + b) for i, j in kept for a in (-1, 0, 1) for b in (-1, 0, 1)} - kept
    restored = {k for k in ring if k in by_key and free_at_radius(by_key[k])}
    # The ring is the x = 0.25 column (all free there) and nothing under the chair.
    assert restored == {(1, j) for j in range(-7, 8)}
    assert report.covered == 1 and report.restored == len(restored) == 15 and report.real == len(real)
    # The clock's table is more than 1 m from the x <= 0.25 cells: exactly one free cell is added next to them.
    before = kept | restored
    assert min(distance(by_key[k], TABLE) for k in before) > 1.0
    extra = got - before
    assert report.reached == len(extra) == 1
    (added,) = extra
    assert distance(by_key[added], TABLE) <= 1.0 and free_at_radius(by_key[added])
    assert any((added[0] + a, added[1] + b) in before for a, b in ((1, 0), (-1, 0), (0, 1), (0, -1)))
    assert got == before | extra and report.cells == len(got) and is_connected_4(cells)


def test_the_rule_can_be_switched_off_piece_by_piece():
    real = real_cells()
    plain, report = fit_real_grid(scene(), real, DriftRules(restore_ring=False, reach_targets=None))
    assert cell_set(plain) == {key(p) for p in map(tuple, real)} - {(-4, 4)}
    assert report.restored == report.reached == 0
    tight, _ = fit_real_grid(scene(), real, DriftRules(restore_clearance=0.45, reach_targets=None))
    # 0.45 m from every footprint and wall: fewer cells of the x = 0.25 column come back.
    want = {(1, j) for j in range(-7, 8)
            if all(distance((0.25, j * 0.25), o) >= 0.45 - 1e-9 for o in (CHAIR, SOFA, TABLE)) and abs(j * 0.25) <= 1.55}
    assert {k for k in cell_set(tight) if k[0] == 1} == want and 0 < len(want) < 15


@pytest.mark.parametrize("restore", [True, False])
def test_the_result_is_one_connected_set_even_when_the_real_grid_is_not(restore):
    two = np.concatenate([real_cells(), [[1.75, -1.75]]])  # an island the fringe does not reach
    cells, report = fit_real_grid(scene(), two, DriftRules(restore_ring=restore, reach_targets=None))
    assert is_connected_4(cells) and (7, -7) not in cell_set(cells) and report.disconnected >= 1
