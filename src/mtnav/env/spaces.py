"""The agent's observation space, exactly the table of docs/architecture.md, and the action space.

Nothing privileged is here: no object position, distance or shortest path. Those go to ``info`` only.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from mtnav.constants import HORIZONS, NUM_ACTIONS, NUM_CLASSES, ROTATIONS
from mtnav.contracts import CELL_WIDTH, GRID, OBJECTS_SHAPE, POSE_WIDTH, RESNET_SHAPE, TOMG_WIDTH, Sensor, added_sensors
from mtnav.config.task import MemoryConfig

_BIG = float(np.finfo(np.float32).max)  # features and positions are unbounded; finite bounds keep checkers quiet


def _box(shape: tuple[int, ...]) -> spaces.Box:
    return spaces.Box(low=-_BIG, high=_BIG, shape=shape, dtype=np.float32)


def _pose_box(rows: int | None, leading: int = 0) -> spaces.Box:
    """Boxes of rows ending in (x, z, rotation, horizon); ``leading`` unbounded columns come first (TOMG)."""
    low = np.array([-_BIG] * leading + [-_BIG, -_BIG, min(ROTATIONS), min(HORIZONS)], np.float32)
    high = np.array([_BIG] * leading + [_BIG, _BIG, max(ROTATIONS), max(HORIZONS)], np.float32)
    if rows is not None:  # padding rows are zeros, inside these bounds
        low, high = np.tile(low, (rows, 1)), np.tile(high, (rows, 1))
    return spaces.Box(low=low, high=high, dtype=np.float32)


def sensor_box(sensor: Sensor) -> spaces.Box:
    """An added sensor's space: its shape and dtype, its bounds (made finite as the env's own boxes are)."""
    low, high = max(sensor.low, -_BIG), min(sensor.high, _BIG)
    if sensor.dtype == "int64":
        info = np.iinfo(np.int64)
        low, high = max(sensor.low, info.min), min(sensor.high, info.max)
        return spaces.Box(low=int(low), high=int(high), shape=tuple(sensor.shape), dtype=np.int64)
    return spaces.Box(low=low, high=high, shape=tuple(sensor.shape), dtype=np.float32)


def observation_space(memory: MemoryConfig, embedding_dim: int | None = None,
                      cell_rows: int | None = None, sensors: tuple[str, ...] = ()) -> spaces.Dict:
    """One environment's observation space; ``embedding_dim`` adds ``target_embedding`` (MT-ZS); ``cell_rows``
    gives the map as ``image_cells``, its 49 cells' rows of a table of that many rows (the vector env's
    ``cells=True``), instead of ``image``; ``sensors`` adds the boxes of those added sensors
    (:mod:`mtnav.contracts.sensors`)."""
    image = (spaces.Box(0, cell_rows - 1, shape=(GRID * GRID,), dtype=np.int64) if cell_rows is not None
             else _box(RESNET_SHAPE))
    items: dict[str, spaces.Space] = {
        "image_cells" if cell_rows is not None else "image": image,
        "objects": _box(OBJECTS_SHAPE),
        "target": spaces.Discrete(NUM_CLASSES),
        "pose": _pose_box(None),
        "last_action_success": spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32),
        "tomg": _pose_box(memory.tomg_capacity, leading=TOMG_WIDTH - POSE_WIDTH),
        "tomg_count": spaces.Discrete(memory.tomg_capacity + 1),
        "history": _pose_box(memory.history_rows),
        "history_count": spaces.Discrete(memory.history_rows + 1),
        "obstacles": _box((memory.obstacle_capacity, CELL_WIDTH)),
        "obstacle_count": spaces.Discrete(memory.obstacle_capacity + 1),
    }
    if embedding_dim is not None:
        items["target_embedding"] = _box((int(embedding_dim),))
    items.update({s.name: sensor_box(s) for s in added_sensors(sensors)})
    return spaces.Dict(items)


def action_space() -> spaces.Discrete:
    """The six actions of the field: MoveAhead, RotateLeft, RotateRight, LookUp, LookDown, Done."""
    return spaces.Discrete(NUM_ACTIONS)
