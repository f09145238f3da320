"""The live crawl's lattice arithmetic, without the simulator: cells from reachable positions, MoveAhead targets
under docs/architecture.md's rule, the reach from the start, the successor table and poses of the field's state
order, and the floor's extent. :mod:`mtnav.world.live` drives the simulator around these."""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence

import numpy as np

from mtnav.constants import (
    AGENT_RADIUS, GRID_SIZE, HORIZONS, LOOK_DOWN, LOOK_UP, MOVE_AHEAD, NUM_MOVES, ROTATE_LEFT, ROTATE_RIGHT,
    ROTATIONS,
)
from mtnav.world.scene import SceneObject

# Lattice step of MoveAhead at each heading (0 = +z, 90 = +x); the same table as offline.keys.move_delta.
HEADING_STEP: dict[int, tuple[int, int]] = {
    0: (0, 1), 45: (1, 1), 90: (1, 0), 135: (1, -1), 180: (0, -1), 225: (-1, -1), 270: (-1, 0), 315: (-1, 1),
}
_N_ROT, _N_HOR = len(ROTATIONS), len(HORIZONS)
_PER_CELL = _N_ROT * _N_HOR
CELL_FLOOR_MARGIN = AGENT_RADIUS + GRID_SIZE / 2  # floor extent beyond the outer cells when there is no Floor


def grid_move_targets(ij: np.ndarray, usable: np.ndarray | None = None) -> np.ndarray:
    """(n, 8) target cell of MoveAhead per lattice cell and heading under architecture.md's rule, -1 where it fails.

    ``usable`` (n,) bool marks the cells that count as reachable (default all); others are neither targets nor
    side cells.
    """
    ij = np.asarray(ij, dtype=np.int64).reshape(-1, 2)
    usable = np.ones(len(ij), dtype=bool) if usable is None else np.asarray(usable, dtype=bool)
    lookup = {c: k for k, c in enumerate(map(tuple, ij.tolist())) if usable[k]}
    out = np.full((len(ij), _N_ROT), -1, dtype=np.int64)
    for (i, j), k in lookup.items():
        for r, rot in enumerate(ROTATIONS):
            di, dj = HEADING_STEP[rot]
            t = lookup.get((i + di, j + dj), -1)
            if t >= 0 and di and dj and (i + di, j) not in lookup and (i, j + dj) not in lookup:
                t = -1
            out[k, r] = t
    return out


def _lattice(positions: Sequence[Mapping], grid_size: float) -> tuple[np.ndarray, np.ndarray]:
    """Unique lattice indices of the reachable positions sorted by (x, z), and each cell's agent y."""
    try:
        xyz = np.array([[float(p["x"]), float(p["y"]), float(p["z"])] for p in positions])
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"GetReachablePositions returned something other than {{x, y, z}} dicts ({e!r})") from None
    ij_all = np.rint(xyz[:, [0, 2]] / grid_size).astype(np.int64)
    ij, first = np.unique(ij_all, axis=0, return_index=True)
    return ij, xyz[first, 1]


def _start_cell(start_xz: tuple[float, float], ij: np.ndarray, good: np.ndarray, grid_size: float) -> int:
    """The good cell nearest the agent's position after reset."""
    d = np.linalg.norm(ij * grid_size - np.asarray(start_xz), axis=1)
    d[~good] = np.inf
    return int(np.argmin(d))


def _reach(start: int, targets: np.ndarray, good: np.ndarray) -> np.ndarray:
    """Cells reachable from ``start`` along MoveAhead edges (rotations and looks connect a cell's own states)."""
    reached = np.zeros(len(targets), dtype=bool)
    reached[start] = True
    queue = deque([start])
    while queue:
        c = queue.popleft()
        for t in targets[c]:
            if t >= 0 and good[t] and not reached[t]:
                reached[t] = True
                queue.append(int(t))
    return reached


def _successors(targets: np.ndarray) -> np.ndarray:
    """(n * 16, 5) successors of every state from the per-(cell, heading) MoveAhead targets."""
    n = len(targets)
    cell = np.repeat(np.arange(n), _PER_CELL)
    ri = np.tile(np.repeat(np.arange(_N_ROT), _N_HOR), n)
    hi = np.tile(np.arange(_N_HOR), n * _N_ROT)
    idx = lambda c, r, h: (c * _N_ROT + r) * _N_HOR + h  # noqa: E731
    succ = np.full((n * _PER_CELL, NUM_MOVES), -1, dtype=np.int64)
    t = targets[cell, ri]
    succ[:, MOVE_AHEAD] = np.where(t >= 0, idx(t, ri, hi), -1)
    succ[:, ROTATE_LEFT] = idx(cell, (ri - 1) % _N_ROT, hi)
    succ[:, ROTATE_RIGHT] = idx(cell, (ri + 1) % _N_ROT, hi)
    succ[:, LOOK_UP] = np.where(hi == 1, idx(cell, ri, 0), -1)
    succ[:, LOOK_DOWN] = np.where(hi == 0, idx(cell, ri, 1), -1)
    return succ


def _poses(cells_xz: np.ndarray) -> np.ndarray:
    """(n * 16, 4) float32 poses in the field's state order."""
    n = len(cells_xz)
    out = np.empty((n, _N_ROT, _N_HOR, 4), dtype=np.float64)
    out[..., 0] = cells_xz[:, 0, None, None]
    out[..., 1] = cells_xz[:, 1, None, None]
    out[..., 2] = np.asarray(ROTATIONS, dtype=np.float64)[None, :, None]
    out[..., 3] = np.asarray(HORIZONS, dtype=np.float64)[None, None, :]
    return out.reshape(-1, 4).astype(np.float32)


def _floor(objects: Sequence[SceneObject], cells_xz: np.ndarray) -> tuple[float, float, float, float]:
    """iTHOR's Floor object box; without one (RoboTHOR) the cells' extent widened half-way to the walls."""
    floors = [o for o in objects if o.object_type == "Floor"]
    if floors:
        lo = np.min([o.lo for o in floors], axis=0)
        hi = np.max([o.hi for o in floors], axis=0)
        return float(lo[0]), float(lo[2]), float(hi[0]), float(hi[2])
    lo, hi = cells_xz.min(axis=0) - CELL_FLOOR_MARGIN, cells_xz.max(axis=0) + CELL_FLOOR_MARGIN
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


__all__ = ["CELL_FLOOR_MARGIN", "HEADING_STEP", "grid_move_targets"]
