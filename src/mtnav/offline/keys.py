"""State keys of the field's offline format: ``"{x:.2f}|{z:.2f}|{rotation:d}|{horizon:d}"``.

Keys are for files only; everything in memory is a state index into arrays.
"""

from __future__ import annotations

import numpy as np

from mtnav.constants import GRID_SIZE, HORIZON_STEP, HORIZONS, ROTATION_STEP, ROTATIONS


def state_key(x: float, z: float, rotation: int, horizon: int) -> str:
    """The field's key of a state; ``-0.00`` is written ``0.00`` as AI2-THOR positions round to it."""
    x = round(float(x), 2) + 0.0
    z = round(float(z), 2) + 0.0
    return f"{x:.2f}|{z:.2f}|{int(rotation) % 360:d}|{int(horizon):d}"


def parse_key(key: str) -> tuple[float, float, int, int]:
    """(x, z, rotation, horizon) of a state key; a clear error for anything else."""
    parts = key.split("|")
    if len(parts) != 4:
        raise ValueError(f"not a state key (want 'x|z|rotation|horizon'): {key!r}")
    try:
        x, z = float(parts[0]), float(parts[1])
        rot, hor = int(round(float(parts[2]))), int(round(float(parts[3])))
    except (ValueError, OverflowError):  # OverflowError: round(inf)
        raise ValueError(f"not a state key (want 'x|z|rotation|horizon'): {key!r}") from None
    if not (np.isfinite(x) and np.isfinite(z)):
        raise ValueError(f"not a state key (non-finite position): {key!r}")
    return x, z, rot % 360, hor


def cell_key(x: float, z: float) -> tuple[int, int]:
    """Integer grid coordinates of a position (multiples of the 0.25 m grid)."""
    return int(round(x / GRID_SIZE)), int(round(z / GRID_SIZE))


def all_poses(cells: np.ndarray) -> np.ndarray:
    """Every (x, z, rotation, horizon) of the field's state space over reachable cells, as an (S, 4) array.

    Order: cell-major, then rotation, then horizon, so state index = (cell * 8 + rotation_index) * 2 + horizon_index.
    """
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    rot = np.asarray(ROTATIONS, dtype=np.float64)
    hor = np.asarray(HORIZONS, dtype=np.float64)
    n = len(cells)
    out = np.empty((n, len(rot), len(hor), 4))
    out[..., 0] = cells[:, 0, None, None]
    out[..., 1] = cells[:, 1, None, None]
    out[..., 2] = rot[None, :, None]
    out[..., 3] = hor[None, None, :]
    return out.reshape(-1, 4)


def move_delta(rotation: int) -> tuple[float, float]:
    """(dx, dz) of MoveAhead at a heading: 0 = +z, 90 = +x; a diagonal changes both x and z by one grid step."""
    r = int(rotation) % 360
    dx = {0: 0, 45: 1, 90: 1, 135: 1, 180: 0, 225: -1, 270: -1, 315: -1}[r]
    dz = {0: 1, 45: 1, 90: 0, 135: -1, 180: -1, 225: -1, 270: 0, 315: 1}[r]
    return dx * GRID_SIZE, dz * GRID_SIZE


__all__ = ["state_key", "parse_key", "cell_key", "all_poses", "move_delta", "ROTATION_STEP", "HORIZON_STEP"]
