"""Reading and checking user-supplied reachable grids, ``{scene: [[x, z], ...]}``.

Such a file is how a user brings the simulator's exact grid (from ``GetReachablePositions``, AllenAct's episode
datasets, or the ``alfworld`` layouts) without running the simulator; a mistake in it would silently change
every shortest path, so entries are checked one by one and errors name the file, scene and index.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mtnav.constants import GRID_SIZE
from mtnav.errors import BadFileError
from mtnav.fileio import read_json
from mtnav.world.grid_cells import snap_cells

# A cell further than this from the 0.25 m lattice is not a grid cell of ours (another gridSize, or a typo).
LATTICE_TOLERANCE = 0.02


def load_reachable_json(path: str | Path) -> dict[str, list[list[float]]]:
    """Read a ``{scene: [[x, z], ...]}`` file, refusing anything of another shape with the scene and index."""
    path = Path(path)
    data = read_json(path, "reachable-positions file")
    if not isinstance(data, dict):
        raise BadFileError(f"{path}: want an object {{scene: [[x, z], ...]}}, got a {type(data).__name__}")
    for scene, cells in data.items():
        reachable_cells(cells, f"{path}: scene {scene!r}")
    return data


def reachable_cells(cells: object, where: str) -> np.ndarray:
    """The (n, 2) lattice positions of one scene's ``[[x, z], ...]`` list; ``where`` names it in errors."""
    if not isinstance(cells, (list, tuple)) or not cells:
        raise BadFileError(f"{where}: want a non-empty list of [x, z] cells, got {_short(cells)}")
    out = np.empty((len(cells), 2), dtype=np.float64)
    for i, cell in enumerate(cells):
        if not isinstance(cell, (list, tuple)) or len(cell) != 2:
            raise BadFileError(f"{where}: entry {i} is not an [x, z] pair: {_short(cell)}")
        for k, v in enumerate(cell):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BadFileError(f"{where}: entry {i} has a non-numeric or non-finite coordinate: {_short(cell)}")
            out[i, k] = v
        off = np.abs(out[i] / GRID_SIZE - np.round(out[i] / GRID_SIZE)).max() * GRID_SIZE
        if off > LATTICE_TOLERANCE:
            raise BadFileError(
                f"{where}: entry {i} {_short(cell)} is {off:.3f} m off the {GRID_SIZE} m grid "
                f"(cells must be multiples of {GRID_SIZE}, as GetReachablePositions(gridSize={GRID_SIZE}) gives)"
            )
    return snap_cells(out)


def _short(v: object) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."
