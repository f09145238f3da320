"""The real (ai2thor 2.1) grid of an iTHOR scene made to fit its AI2-THOR 5.0 objects.

Two things separate alfworld's layouts from the grid the agent has with procthor's 5.0 objects:

- **The fringe alfworld dropped.** Its layouts keep a reachable point only where the agent could also turn and
  tilt its head there, so the cells next to walls and furniture are missing. Measured on the 120 scenes, 96 % of
  the known reachable cells it lacks (the shared lower-bound grids, ai2thor 2.x and 5.0, and the released val
  episodes' starts, ai2thor 2.0.2) touch one of its cells, diagonals included. So the 8-neighbours of the real
  cells come back where the 5.0 geometry leaves the agent's radius free (``restore_clearance`` from every blocking
  footprint, walls as ``reachability.walkable_extent`` bounds them); a second ring would add more unknown cells
  than known ones.
- **Objects that moved.** A real cell whose centre lies inside the footprint (less ``covered_inset``) of a
  blocking 5.0 object is dropped, when that object is small enough (``covered_max_side``) that its box cannot be
  the loose box of an L-shaped counter, sofa or desk: inside those the real grid proves the floor free. Cells
  merely near a 5.0 box are kept: the real grid knows the mesh, the box overstates it.

Then the largest 4-connected set is kept (the simulator floods its grid from the agent). The figures behind the
defaults are in the README ("Reachable grids").
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from mtnav.constants import AGENT_RADIUS
from mtnav.world.grid_cells import cell_set, components_4, from_lattice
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
    obstacles: ObstacleRules = DEFAULT_RULES  # which objects block (reachability's rules)


DEFAULT_DRIFT = DriftRules()


@dataclass(frozen=True)
class DriftReport:
    """What fitting did to one scene's real cells (counts of cells)."""

    real: int
    covered: int  # real cells dropped: inside a small 5.0 object
    restored: int  # fringe cells added
    disconnected: int  # cells dropped outside the largest 4-connected set (real or restored)
    cells: int  # the result

    def to_json(self) -> dict:
        return {"real_cells": self.real, "covered": self.covered, "restored": self.restored,
                "disconnected": self.disconnected, "cells": self.cells}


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
    restored: set[tuple[int, int]] = set()
    if rules.restore_ring and kept:
        free_rules = replace(rules.obstacles, radius=rules.restore_clearance,
                             open_clearance=max(rules.restore_clearance, rules.obstacles.open_clearance))
        free = cell_set(free_cells(scene, free_rules))
        ring = {(i + di, j + dj) for i, j in kept for di, dj in NEIGHBOURS_8} - kept
        restored = ring & free
    union = kept | restored
    comps = components_4(from_lattice(np.array(sorted(union)))) if union else []
    cells = comps[0] if comps else np.zeros((0, 2))
    report = DriftReport(real=len(cell_set(real)), covered=int(covered.sum()), restored=len(restored),
                         disconnected=len(union) - len(cells), cells=len(cells))
    return cells, report


__all__ = ["DriftRules", "DEFAULT_DRIFT", "DriftReport", "covered_cells", "fit_real_grid"]
