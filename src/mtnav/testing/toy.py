"""A tiny hand-made scene whose every number can be worked out on paper: for tests, examples and docs.

Layout: a corridor of four cells along +z at x = 0 (z = 0, 0.25, 0.5, 0.75), so 4 × 8 rotations × 2 horizons
= 64 states, state index ``(cell * 8 + rotation / 45) * 2 + horizon / 30``.

- A Bowl at the north end: *visible* (the success map) from cells z ≥ 0.5 facing north (rotation 0), both
  horizons; *detected* with confidence 0.8 from every cell facing north (seen from afar), 0.3 facing 45 or 315.
- A Sink at the south end: visible and detected (0.9) from the first cell facing south (rotation 180), horizon 30.
- Every other class is absent.

Features are deterministic and cheap: the ResNet map of state s is filled with ``s / 100``; a detected class's
row has appearance ``(class + 1) / 100``, box/300 ``(0.1, 0.2, 0.3, 0.4)`` and its confidence.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from mtnav.constants import CLASS_INDEX, NUM_CLASSES, room_type_of
from mtnav.offline.episodes import Episode, write_episodes
from mtnav.offline.graph import build_state_space
from mtnav.offline.scene_data import SceneData
from mtnav.offline.writer import DenseArrays, write_scene
from mtnav.contracts import (
    APPEARANCE_DIM, BOX_COLUMNS, CONFIDENCE_COLUMN, DETECTION_ROW_DIM, DETR_BOX_COLS, DETR_DIM, DETR_LABEL_COL,
    DETR_SCORE_COL, RESNET_SHAPE,
)
from mtnav.offline.store import as_states

CORRIDOR = np.array([[0.0, 0.0], [0.0, 0.25], [0.0, 0.5], [0.0, 0.75]])
TOY_OBJECTS = ("Bowl|+00.00|+00.90|+01.00", "Sink|+00.00|+00.80|-00.50")
BOWL, SINK = CLASS_INDEX["Bowl"], CLASS_INDEX["Sink"]
TOY_BOX = (0.1, 0.2, 0.3, 0.4)


def toy_state(cell: int, rotation: int, horizon: int) -> int:
    """Index of a toy state."""
    return (cell * 8 + rotation // 45) * 2 + horizon // 30


class ToyFeatures:
    """A ``FeatureStore`` computed from a (S, 22) confidence table."""

    def __init__(self, confidence: np.ndarray) -> None:
        self.confidence = np.asarray(confidence, np.float32)

    def __len__(self) -> int:
        return len(self.confidence)

    def resnet(self, states: int | np.ndarray) -> np.ndarray:
        idx = as_states(states, len(self))
        return np.broadcast_to((idx / 100).astype(np.float32)[:, None, None, None],
                               (len(idx),) + RESNET_SHAPE).copy()

    def detr(self, state: int) -> np.ndarray:
        s = int(as_states(state, len(self))[0])
        cls = np.flatnonzero(self.confidence[s] > 0)
        rows = np.zeros((len(cls), DETR_DIM), np.float32)
        rows[:, :APPEARANCE_DIM] = ((cls + 1) / 100)[:, None]
        rows[:, DETR_SCORE_COL] = self.confidence[s, cls]
        rows[:, DETR_LABEL_COL] = cls + 1
        rows[:, DETR_BOX_COLS] = np.array(TOY_BOX, np.float32) * 300
        return rows

    def object_matrix(self, states: int | np.ndarray) -> np.ndarray:
        idx = as_states(states, len(self))
        conf = self.confidence[idx]
        out = np.zeros((len(idx), NUM_CLASSES, DETECTION_ROW_DIM), np.float32)
        hit = conf > 0
        out[..., :APPEARANCE_DIM] = np.where(hit, (np.arange(NUM_CLASSES) + 1) / 100, 0)[..., None]
        out[..., BOX_COLUMNS] = np.where(hit[..., None], np.array(TOY_BOX, np.float32), 0)
        out[..., CONFIDENCE_COLUMN] = conf
        return out


def toy_scene(name: str = "FloorPlan1") -> SceneData:
    """The corridor scene under any scene name (the name sets the room type, e.g. FloorPlan201 = living room)."""
    space = build_state_space(CORRIDOR)
    poses = space.poses
    z, rot, hor = poses[:, 1], np.rint(poses[:, 2]).astype(int), np.rint(poses[:, 3]).astype(int)
    visible = np.zeros((len(poses), len(TOY_OBJECTS)), bool)
    visible[:, 0] = (rot == 0) & (z >= 0.5 - 1e-6)
    visible[:, 1] = (z < 1e-6) & (rot == 180) & (hor == 30)
    conf = np.zeros((len(poses), NUM_CLASSES), np.float32)
    conf[rot == 0, BOWL] = 0.8
    conf[(rot == 45) | (rot == 315), BOWL] = 0.3
    conf[visible[:, 1], SINK] = 0.9
    return SceneData(name=name, keys=space.keys, poses=poses, succ=space.succ, object_ids=list(TOY_OBJECTS),
                     object_visible=visible, features=ToyFeatures(conf))


def write_toy_dataset(root: str | Path, scenes: Sequence[str] = ("FloorPlan21", "FloorPlan221"),
                      split: str = "val", episodes: Sequence[tuple[str, str, str]] | None = None) -> Path:
    """Write toy scenes as a dense dataset in the field's layout, with one episode list per room type.

    ``episodes``: (scene, start key, goal type) entries. By default each scene gets four, with best lengths (nodes)
    worked out by hand: the Bowl from the first cell facing east (turn, turn, move, move, Done = 5) and from the
    last cell facing north (Done = 1), the Sink from the first cell facing north (four turns, LookDown, Done = 6),
    the Bowl from the third cell facing south (four turns, Done = 5).
    """
    root = Path(root)
    for name in scenes:
        data = toy_scene(name)
        store = data.features
        n = data.num_states
        rows = [store.detr(s) for s in range(n)]
        offsets = np.concatenate([[0], np.cumsum([len(r) for r in rows])]).astype(np.int64)
        dense = DenseArrays(store.resnet(np.arange(n)), offsets, np.concatenate(rows))
        write_scene(root / name, data, dense=dense)
    if episodes is None:
        episodes = [(s, key, goal) for s in scenes for key, goal in (
            ("0.00|0.00|90|0", "Bowl"), ("0.00|0.75|0|0", "Bowl"), ("0.00|0.00|0|0", "Sink"),
            ("0.00|0.50|180|0", "Bowl"))]
    by_room: dict[str, list[Episode]] = {}
    for scene, key, goal in episodes:
        by_room.setdefault(room_type_of(scene), []).append(Episode(scene, key, goal, ()))
    for room, eps in by_room.items():
        write_episodes(root, room, split, eps)
    return root
