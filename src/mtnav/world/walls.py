"""Interior walls of a RoboTHOR apartment, rebuilt from the cells known to be free in its variants.

RoboTHOR's metadata has neither walls nor floor, so a reconstruction from object boxes alone joins the rooms of an
apartment through its walls. Each apartment comes in five variants (``FloorPlan_Train3_1`` ... ``_5``) that share
their walls and differ in furniture, so the union of the cells known to be free in any variant (a lower bound of
the grids: the cells of episodes, or a user's grid file) covers almost all of the floor that is not wall. A wall
shows in that union as a *thin line of never-free cells with free cells on both sides*:

1. **Sandwiches.** A lattice cell that no variant knows as free, in a gap of 1 to ``max_thickness`` cells along
   one axis between two known-free cells (the wall and the agent's radius on both faces block one or two rows).
2. **Lines.** Along each lattice row (walls parallel to x) and column (parallel to z), runs of at least
   ``min_run`` consecutive sandwiched cells are wall; shorter ones are floor nobody happened to stand on.
3. **Bridges.** Two wall runs on one line are one wall when the cells between them (at most ``max_bridge``) hold
   no known-free cell: the wall continues behind furniture. A doorway is a known-free cell on the line.
4. **Ends.** Each wall runs on through up to ``extend`` further cells that are not known free (to a corner).
5. **Doors kept.** Known-free cells of one variant that are mutually reachable without walls must stay so:
   a bridge or extension that would cut them apart is dropped, then, if need be, whole runs.

A wall is returned as a thin ``Wall`` box along its cells' centres, ``WALL_HALF`` thick on each side, ending
``WALL_HALF`` past its end cells: with the agent's radius every wall cell is blocked, and the cells beside it
(0.25 m away) and beyond its ends stay free, so known-free cells are never walled in. The boxes occlude sight as
the procedural apartments' walls do.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mtnav.constants import GRID_SIZE
from mtnav.world.grid_cells import to_lattice
from mtnav.world.scene import SceneObject

WALL_TYPE = "Wall"
WALL_HALF = 0.04  # metres: half the thickness of a rebuilt wall, and how far it runs past its end cells
WALL_HEIGHT = 2.5  # metres: RoboTHOR walls reach above the camera; occlusion needs no more


@dataclass(frozen=True)
class WallRules:
    """The knobs of the wall rebuild (defaults measured on the 15 RoboTHOR apartments, see the README)."""

    max_thickness: int = 2  # cells: the widest never-free gap between known-free cells that a wall explains
    min_run: int = 4  # cells: the shortest line of sandwiched cells that counts as wall
    max_bridge: int = 8  # cells: the widest gap without a known-free cell that joins two runs on a line
    extend: int = 2  # cells a wall runs on past its last sandwiched cell, through cells not known free


DEFAULT_WALL_RULES = WallRules()


@dataclass(frozen=True)
class WallRun:
    """A wall along a lattice line: ``axis`` 0 = parallel to x at row ``line`` (z = line × grid), 1 = parallel to z
    at column ``line``; it covers lattice indices ``lo .. hi`` (inclusive) along the line."""

    axis: int
    line: int
    lo: int
    hi: int
    core: bool = True  # from sandwiched cells alone (False: a bridge or an extension)

    def cells(self) -> np.ndarray:
        """(n, 2) lattice indices of the cells the wall covers."""
        along = np.arange(self.lo, self.hi + 1)
        fixed = np.full_like(along, self.line)
        return np.stack([along, fixed] if self.axis == 0 else [fixed, along], axis=1)

    def rect(self) -> tuple[float, float, float, float]:
        """The wall's footprint (x0, z0, x1, z1) in metres."""
        a0, a1 = self.lo * GRID_SIZE - WALL_HALF, self.hi * GRID_SIZE + WALL_HALF
        c = self.line * GRID_SIZE
        return (a0, c - WALL_HALF, a1, c + WALL_HALF) if self.axis == 0 else (c - WALL_HALF, a0, c + WALL_HALF, a1)


def wall_objects(runs: list[WallRun]) -> list[SceneObject]:
    """``Wall`` objects (floor to ``WALL_HEIGHT``) for the runs, with AI2-THOR-style objectIds ``Wall|x|y|z``
    (y is 0.00, or 0.01, 0.02, ... to keep two walls with the same centre apart)."""

    def fmt(v: float) -> str:
        return f"{round(float(v), 2) + 0.0:+06.2f}"

    out, seen = [], set()
    for run in runs:
        x0, z0, x1, z1 = run.rect()
        cx, cz = (x0 + x1) / 2, (z0 + z1) / 2
        k = 0
        while (oid := f"{WALL_TYPE}|{fmt(cx)}|{fmt(k / 100)}|{fmt(cz)}") in seen:
            k += 1
        seen.add(oid)
        out.append(SceneObject(object_id=oid, object_type=WALL_TYPE, center=(cx, WALL_HEIGHT / 2, cz),
                               size=(x1 - x0, WALL_HEIGHT, z1 - z0)))
    return out


class _Lattice:
    """A boolean mask over the bounding box of some lattice cells, padded, for array arithmetic."""

    def __init__(self, ij: np.ndarray, pad: int) -> None:
        self.origin = ij.min(axis=0) - pad
        self.shape = tuple(int(v) for v in ij.max(axis=0) - self.origin + 1 + pad)

    def mask(self, ij: np.ndarray) -> np.ndarray:
        out = np.zeros(self.shape, dtype=bool)
        if len(ij):
            k = ij - self.origin
            ok = (k >= 0).all(axis=1) & (k[:, 0] < self.shape[0]) & (k[:, 1] < self.shape[1])
            out[k[ok, 0], k[ok, 1]] = True
        return out


def sandwiched(known: np.ndarray, axis: int, max_thickness: int) -> np.ndarray:
    """Cells not known free inside a gap of 1..max_thickness cells between known-free cells along ``axis``
    (axis 1: a gap in z, i.e. a wall parallel to x; axis 0: a gap in x)."""
    k = known if axis == 1 else known.T
    out = np.zeros_like(k)
    n = k.shape[1]
    for g in range(1, max_thickness + 1):
        if n < g + 2:
            break
        gap = k[:, : n - g - 1] & k[:, g + 1:]
        for t in range(g):
            gap &= ~k[:, 1 + t: n - g + t]
        for t in range(g):
            out[:, 1 + t: n - g + t] |= gap
    return out if axis == 1 else out.T


def _runs(row: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) inclusive of the runs of True in a 1-D bool array."""
    padded = np.concatenate([[False], row, [False]])
    d = np.diff(padded.astype(np.int8))
    return list(zip(np.flatnonzero(d == 1).tolist(), (np.flatnonzero(d == -1) - 1).tolist()))


def wall_runs(known_ij: np.ndarray, rules: WallRules = DEFAULT_WALL_RULES) -> list[WallRun]:
    """The wall runs that the known-free lattice cells ``known_ij`` (n, 2) imply, before the door check."""
    if len(known_ij) == 0:
        return []
    lat = _Lattice(known_ij, pad=rules.max_thickness + rules.extend + 1)
    known = lat.mask(known_ij)
    runs: list[WallRun] = []
    for wall_axis in (0, 1):  # 0: walls parallel to x (gaps in z), 1: parallel to z (gaps in x)
        cand = sandwiched(known, 1 if wall_axis == 0 else 0, rules.max_thickness)
        lines = cand.T if wall_axis == 0 else cand  # rows of `lines` run along the wall
        free = known.T if wall_axis == 0 else known
        offset_along = lat.origin[0] if wall_axis == 0 else lat.origin[1]
        offset_line = lat.origin[1] if wall_axis == 0 else lat.origin[0]
        for li in range(lines.shape[0]):
            core = [r for r in _runs(lines[li]) if r[1] - r[0] + 1 >= rules.min_run]
            if not core:
                continue
            pieces: list[tuple[int, int, bool]] = list(zip(*zip(*core), [True] * len(core)))
            for (_, b), (a2, _) in zip(core, core[1:]):
                if a2 - b - 1 <= rules.max_bridge and not free[li, b + 1:a2].any():
                    pieces.append((b + 1, a2 - 1, False))
            pieces.sort()
            ends: list[tuple[int, int, bool]] = []
            covered = np.zeros(lines.shape[1], dtype=bool)
            for a, b, _ in pieces:
                covered[a:b + 1] = True
            for a, b in _runs(covered):
                for step, start in ((-1, a), (1, b)):
                    k, n_ext = start, 0
                    while (n_ext < rules.extend and 0 <= k + step < len(covered) and not covered[k + step]
                           and not free[li, k + step]):
                        k += step
                        n_ext += 1
                    if n_ext:
                        ends.append((min(start + step, k), max(start + step, k), False))
            for a, b, is_core in pieces + ends:
                runs.append(WallRun(wall_axis, li + offset_line, a + offset_along, b + offset_along, is_core))
    return runs


def _n_components(cells: set[tuple[int, int]], known: np.ndarray) -> int:
    """How many 4-connected components of ``cells`` the lattice cells ``known`` fall into."""
    if len(known) < 2:
        return min(len(known), 1)
    ij = np.array(sorted(cells), dtype=np.int64).reshape(-1, 2)
    lat = _Lattice(ij, pad=1)
    labels, _ = ndimage.label(lat.mask(ij))
    k = known - lat.origin
    return len(np.unique(labels[k[:, 0], k[:, 1]]))


def keep_doors(runs: list[WallRun], known: Mapping[str, np.ndarray],
               candidates: Mapping[str, np.ndarray]) -> list[WallRun]:
    """The runs less those that cut a variant's known-free cells apart (a doorway nobody was seen in).

    ``known[v]`` are variant v's known-free lattice cells, ``candidates[v]`` its free cells without walls (the
    known ones included). Removal is greedy: bridges and extensions first, then core runs, shortest first; a run
    goes when that lowers the number of pieces the known cells fall into.
    """
    cand = {v: {tuple(c) for c in candidates[v].tolist()} for v in known}
    base = {v: _n_components(cand[v], known[v]) for v in known}

    def pieces(current: list[WallRun]) -> int:
        blocked = {tuple(c) for r in current for c in r.cells().tolist()}
        return sum(max(0, _n_components(cand[v] - blocked, known[v]) - base[v]) for v in known)

    kept = list(runs)
    excess = pieces(kept)
    for run in sorted(runs, key=lambda r: (r.core, r.hi - r.lo)):
        if excess == 0:
            break
        trial = [r for r in kept if r is not run]
        e = pieces(trial)
        if e < excess:
            kept, excess = trial, e
    return kept


def lattice_of(cells: np.ndarray) -> np.ndarray:
    """(n, 2) unique lattice indices of (x, z) positions."""
    return np.unique(to_lattice(cells), axis=0) if len(cells) else np.zeros((0, 2), dtype=np.int64)


__all__ = ["WALL_TYPE", "WALL_HALF", "WALL_HEIGHT", "WallRules", "DEFAULT_WALL_RULES", "WallRun", "wall_objects",
           "sandwiched", "wall_runs", "keep_doors", "lattice_of"]
