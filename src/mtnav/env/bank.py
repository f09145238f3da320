"""Many scenes' arrays concatenated into one global state space, so a batch of episodes in different scenes
steps with a handful of numpy gathers and no Python loop over environments.

Global state ``g`` of scene ``k`` is ``offsets[k] + local``; ``succ`` holds global indices (−1 stays −1).
Compact scenes on one table set (the mtnav default) pool their object rows (:meth:`ObjectTable.pool`), so a
batch's object matrices are one gather and its ResNet maps one expansion; other stores go per scene in the batch.

Compact scenes can also give their maps factored (``cells=True``): each map as the (49,) rows of
:attr:`SceneBank.cell_table` its cells hold, the table holding only the cell features these scenes use, plus one
all-zero row (:attr:`SceneBank.blank_cell`) for a blank map. A map is then ``cell_table[cells]``, cell-major, and a
model that applies only linear maps to it reads 49 integers a step instead of 100 KB (issue #12).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mtnav.constants import NUM_CLASSES
from mtnav.env.scenes import SceneProvider, TaskScene
from mtnav.offline.compact import shared_tables
from mtnav.offline.store import ObjectTable
from mtnav.perception.features import N_CELLS, N_IMAGE_VARIANTS
from mtnav.perception.vocabulary import N_CODES
from mtnav.contracts import DETECTION_ROW_DIM, RESNET_SHAPE


class SceneBank:
    """The concatenated arrays of ``names`` (loaded from ``provider``)."""

    def __init__(self, provider: SceneProvider, names: Sequence[str]) -> None:
        if not names:
            raise ValueError("a scene bank needs at least one scene")
        self.names = list(dict.fromkeys(names))
        self.scenes: list[TaskScene] = [provider[n] for n in self.names]
        self.position = {n: i for i, n in enumerate(self.names)}
        sizes = np.array([s.num_states for s in self.scenes], np.int64)
        self.offsets = np.concatenate([[0], np.cumsum(sizes)])
        self.max_states = int(sizes.max())
        self.poses = np.concatenate([s.poses for s in self.scenes])
        self.succ = np.concatenate([np.where(s.succ >= 0, s.succ.astype(np.int64) + off, -1)
                                    for s, off in zip(self.scenes, self.offsets[:-1])])
        self.class_visible = np.concatenate([s.class_visible for s in self.scenes])
        self.dist = np.concatenate([s.dist for s in self.scenes], axis=1)
        self.scene_of = np.repeat(np.arange(len(self.scenes), dtype=np.int64), sizes)
        # Compact scenes sharing one table set: the maps of a whole batch expand in one gather (per-state salt).
        stores = [getattr(s.data, "features", None) for s in self.scenes]
        self._tables = shared_tables(stores)
        if self._tables is not None:
            self._salt = np.array([st.salt for st in stores], np.int64)
            # a batch's object matrices and view codes in one gather each, with no loop over its scenes
            self._all_codes = np.concatenate([st.view_codes for st in stores])
            self._object_rows, self._object_index = ObjectTable.pool([st.object_table for st in stores])
        self._cell_table: np.ndarray | None = None
        self._cell_of_row: np.ndarray | None = None

    @property
    def gives_cells(self) -> bool:
        """Whether :meth:`features` can give maps as cells (every scene compact, on one shared table set)."""
        return self._tables is not None

    def _build_cells(self) -> None:
        """The cell table (the variant rows of the view codes these scenes use, then a zero row) and the map from a
        variant row to its position there (-1: a row no scene uses)."""
        if self._tables is None:
            raise ValueError("maps as cells need compact scenes that share one table set (the mtnav default store); "
                             "these scenes' maps are stored dense")
        used = np.unique(self._all_codes.reshape(-1).astype(np.intp))
        if len(used) and used[-1] >= N_CODES:
            bad = self.names[int(self.scene_of[np.argmax(self._all_codes.max(axis=1) >= N_CODES)])]
            raise ValueError(f"scene {bad}: view code {int(used[-1])} outside the vocabulary (< {N_CODES})")
        rows = (used[:, None] * N_IMAGE_VARIANTS + np.arange(N_IMAGE_VARIANTS)).reshape(-1)
        variants = self._tables.variant_table
        table = np.zeros((len(rows) + 1, variants.shape[1]), np.float32)
        table[:-1] = variants[rows]
        where = np.full(len(variants), -1, np.int64)
        where[rows] = np.arange(len(rows))
        table.flags.writeable = False
        self._cell_table, self._cell_of_row = table, where

    @property
    def cell_table(self) -> np.ndarray:
        """(R, 512) float32, read-only: the cell features of these scenes' maps; the last row is zeros."""
        if self._cell_table is None:
            self._build_cells()
        return self._cell_table

    @property
    def blank_cell(self) -> int:
        """The all-zero row of :attr:`cell_table` (the cells of a blank map)."""
        return len(self.cell_table) - 1

    def __len__(self) -> int:
        return len(self.scenes)

    def global_state(self, scene: int, local: int) -> int:
        return int(self.offsets[scene] + local)

    def features(self, states: np.ndarray, objects: np.ndarray | None = None, cells: bool = False
                 ) -> tuple[np.ndarray, np.ndarray]:
        """ResNet maps (B, 512, 7, 7) — or with ``cells`` their (B, 49) int64 rows of :attr:`cell_table` — and
        object matrices (B, 22, 261) of global ``states``.

        Compact scenes that share their tables give a whole batch in two gathers and one call: the object
        matrices from the pooled rows, the view codes, and the maps expanded from those codes (a salt per state).
        Other scenes give theirs per scene present in the batch (one ``object_matrix`` and one ``resnet`` call
        each). The maps keep the memory order the
        store gives (a compact store's are cell-major views: copying them into a C-ordered batch would be a
        transpose, the most expensive step of all). ``objects`` is filled in place when given (rows in the order
        of ``states``).
        """
        states = np.asarray(states, np.int64)
        b = len(states)
        if objects is None:
            objects = np.empty((b, NUM_CLASSES, DETECTION_ROW_DIM), np.float32)
        if cells and self._cell_of_row is None:
            self._build_cells()
        if b == 0:
            return (np.empty((0, N_CELLS), np.int64) if cells else np.empty((0,) + RESNET_SHAPE, np.float32)), objects
        scene = self.scene_of[states]
        local = states - self.offsets[scene]
        if self._tables is not None:
            np.take(self._object_rows, self._object_index[states], axis=0, out=objects)
            codes = self._all_codes[states]
            if cells:
                return self._cell_of_row[self._tables.cell_rows(codes, local, salt=self._salt[scene])], objects
            return self._tables.expand_resnet(codes, local, salt=self._salt[scene]), objects
        image = None  # other stores: per scene present in the batch
        order = np.argsort(scene, kind="stable")
        cut = (np.flatnonzero(np.diff(scene[order])) + 1).tolist()
        for a, e in zip([0, *cut], [*cut, b]):
            k = int(scene[order[a]])
            data = self.scenes[k].data
            if e - a == 1:  # the common case when envs are spread over many scenes: plain row copies
                i = int(order[a])
                rows: int | np.ndarray = i
                at: int | np.ndarray = int(local[i])
                objects[i] = data.object_matrix(at)[0]
            else:
                rows = order[a:e]
                at = local[rows]
                objects[rows] = data.object_matrix(at)
            maps = data.resnet(at)
            image = image if image is not None else empty_maps_like(maps, b)
            image[rows] = maps[0] if e - a == 1 else maps
        return image, objects


def empty_maps_like(maps: np.ndarray, n: int) -> np.ndarray:
    """An uninitialised (n, 512, 7, 7) float32 batch in the memory order of ``maps`` (C or cell-major)."""
    if maps.flags.c_contiguous:
        return np.empty((n,) + RESNET_SHAPE, np.float32)
    c, h, w = RESNET_SHAPE
    return np.empty((n, h, w, c), np.float32).transpose(0, 3, 1, 2)
