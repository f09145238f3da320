"""The real (ai2thor 2.1) grid of an iTHOR scene made to fit its AI2-THOR 5.0 objects.

Two things separate alfworld's layouts from the grid the agent has with procthor's 5.0 objects:

- **The fringe alfworld dropped.** Its layouts keep a reachable point only where the agent could also turn and
  tilt its head there, so the cells next to walls and furniture are missing. Measured on the 120 scenes, 92 % of
  the known reachable cells it lacks (4,099: the shared lower-bound grids, ai2thor 2.x and 5.0, and the released
  val episodes' starts, ai2thor 2.0.2) touch one of its cells, diagonals included. So the 8-neighbours of the real
  cells come back where the 5.0 geometry leaves the agent's radius free (``restore_clearance`` from every blocking
  footprint, walls as ``reachability.walkable_extent`` bounds them); a second ring would add more unknown cells
  than known ones.
- **Objects that moved.** A real cell whose centre lies inside the footprint (less ``covered_inset``) of a
  blocking 5.0 object is dropped, when that object is small enough (``covered_max_side``) that its box cannot be
  the loose box of an L-shaped counter, sofa or desk: inside those the real grid proves the floor free. Cells
  merely near a 5.0 box are kept: the real grid knows the mesh, the box overstates it.

- **Targets out of reach.** alfworld's check drops whole one-cell corridors (between a bed and a wall, say), and
  with them every cell from which a side table's alarm clock could be seen. For each object of a target class
  farther than ``reach_targets`` (horizontally, from its box) from every cell, the shortest path of free cells
  (as for the fringe) from the grid to a cell within that distance is added: 7 cells in 3 of the 120 scenes, 6 of
  them known reachable.

The largest 4-connected set of real and restored cells is kept (the simulator floods its grid from the agent)
before the paths to targets are added. The figures behind the defaults are in the README ("Reachable grids").
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from mtnav.constants import AGENT_RADIUS, CLASS_INDEX
from mtnav.world.grid_cells import NEIGHBOURS_4, cell_set, components_4, from_lattice
from mtnav.world.reachability import DEFAULT_RULES, ObstacleRules, blocks, floor_height, free_cells
from mtnav.world.scene import Scene

NEIGHBOURS_8: tuple[tuple[int, int], ...] = tuple((a, b) for a in (-1, 0, 1) for b in (-1, 0, 1) if (a, b) != (0, 0))


@dataclass(frozen=True)
class DriftRules:
    """How real cells are fitted to the 5.0 objects (defaults: the measured choice)."""

    restore_ring: bool = True  # add back the one-cell fringe alfworld's turn-in-place check removed
    restore_clearance: float = AGENT_RADIUS  # metres a restored cell keeps from every blocking footprint
    covered_max_side: float = 1.0  # metres: objects up to this long on both sides drop the real cells they cover
    covered_inset: float = 0.05  # metres inside the footprint a cell centre must lie to count as covered
    reach_targets: float | None = 1.0  # metres: a path of free cells leads to within this of every target object
    obstacles: ObstacleRules = DEFAULT_RULES  # which objects block (reachability's rules)


DEFAULT_DRIFT = DriftRules()


@dataclass(frozen=True)
class DriftReport:
    """What fitting did to one scene's real cells (counts of cells)."""

    real: int
    covered: int  # real cells dropped: inside a small 5.0 object
    restored: int  # fringe cells added
    reached: int  # cells added on paths to target objects out of reach
    disconnected: int  # cells dropped outside the largest 4-connected set (real or restored)
    cells: int  # the result

    def to_json(self) -> dict:
        return {"real_cells": self.real, "covered": self.covered, "restored": self.restored,
                "reached": self.reached, "disconnected": self.disconnected, "cells": self.cells}


def covered_cells(scene: Scene, cells: np.ndarray, rules: DriftRules = DEFAULT_DRIFT) -> np.ndarray:
    """(n,) bool: which cells lie inside the footprint of a small blocking object of the scene."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    out = np.zeros(len(cells), dtype=bool)
    fy = floor_height(scene)
    m = rules.covered_inset
    for o in scene.objects:
        if not blocks(o, fy, rules.obstacles) or max(o.size[0], o.size[2]) > rules.covered_max_side:
            continue
        out |= ((cells[:, 0] > o.lo[0] + m) & (cells[:, 0] < o.hi[0] - m)
                & (cells[:, 1] > o.lo[2] + m) & (cells[:, 1] < o.hi[2] - m))
    return out


def fit_real_grid(scene: Scene, real: np.ndarray, rules: DriftRules = DEFAULT_DRIFT) -> tuple[np.ndarray, DriftReport]:
    """The scene's cells from its real grid ``real`` (n, 2) and its objects: see the module docstring."""
    real = np.asarray(real, dtype=np.float64).reshape(-1, 2)
    covered = covered_cells(scene, real, rules)
    kept = cell_set(real[~covered])
    free_rules = replace(rules.obstacles, radius=rules.restore_clearance,
                         open_clearance=max(rules.restore_clearance, rules.obstacles.open_clearance))
    free = cell_set(free_cells(scene, free_rules)) if kept else set()
    restored: set[tuple[int, int]] = set()
    if rules.restore_ring:
        ring = {(i + di, j + dj) for i, j in kept for di, dj in NEIGHBOURS_8} - kept
        restored = ring & free
    union = kept | restored
    comps = components_4(from_lattice(np.array(sorted(union)))) if union else []
    grid = cell_set(comps[0]) if comps else set()
    reached: set[tuple[int, int]] = set()
    if rules.reach_targets is not None and grid:
        reached = paths_to_targets(scene, grid, free, rules.reach_targets)
    cells = from_lattice(np.array(sorted(grid | reached), dtype=np.int64).reshape(-1, 2))
    report = DriftReport(real=len(cell_set(real)), covered=int(covered.sum()), restored=len(restored),
                         reached=len(reached), disconnected=len(union) - len(grid), cells=len(cells))
    return cells, report


def _box_distance(lo: np.ndarray, hi: np.ndarray, xz: np.ndarray) -> np.ndarray:
    """(n,) horizontal distance from points (n, 2) to an object's footprint."""
    dx = np.maximum(np.maximum(lo[0] - xz[:, 0], 0.0), xz[:, 0] - hi[0])
    dz = np.maximum(np.maximum(lo[2] - xz[:, 1], 0.0), xz[:, 1] - hi[2])
    return np.hypot(dx, dz)


def paths_to_targets(scene: Scene, grid: set[tuple[int, int]], free: set[tuple[int, int]],
                     reach: float) -> set[tuple[int, int]]:
    """Cells of ``free`` on the shortest 4-connected paths from ``grid`` to within ``reach`` of each target-class
    object that no cell of the grid is that close to (objects no free path leads to are left alone)."""
    added: set[tuple[int, int]] = set()
    for o in scene.objects:
        if o.object_type not in CLASS_INDEX:
            continue
        have = grid | added
        pts = from_lattice(np.array(sorted(have)))
        if (_box_distance(o.lo, o.hi, pts) <= reach + 1e-9).any():
            continue
        prev: dict[tuple[int, int], tuple[int, int] | None] = {c: None for c in have}
        queue = deque(sorted(have))
        hit = None
        while queue and hit is None:
            i, j = queue.popleft()
            for di, dj in NEIGHBOURS_4:
                nb = (i + di, j + dj)
                if nb in free and nb not in prev:
                    prev[nb] = (i, j)
                    if _box_distance(o.lo, o.hi, from_lattice(np.array([nb])))[0] <= reach + 1e-9:
                        hit = nb
                        break
                    queue.append(nb)
        while hit is not None and hit not in have:
            added.add(hit)
            hit = prev[hit]
    return added


__all__ = ["DriftRules", "DEFAULT_DRIFT", "DriftReport", "covered_cells", "fit_real_grid", "paths_to_targets"]
