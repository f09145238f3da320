"""The one feature interface of a scene, whichever store holds the features (compact or dense).

The object matrix is derived the same way from either store: for each of the 22 labels the best-scoring
detection of the state (ties: the first in file order), as 256 appearance + box/300 + confidence.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from mtnav.constants import FRAME_SIZE, NUM_CLASSES
from mtnav.contracts import APPEARANCE_DIM, BOX_COLUMNS, CONFIDENCE_COLUMN, DETECTION_ROW_DIM


class FeatureStore(Protocol):
    """What ``SceneData`` asks of a store; ``states`` is an int or a 1-d array of state indices."""

    def __len__(self) -> int: ...  # the number of states

    def resnet(self, states: int | np.ndarray) -> np.ndarray: ...  # (B, 512, 7, 7) float32

    def detr(self, state: int) -> np.ndarray: ...  # (N, 264) float32

    def object_matrix(self, states: int | np.ndarray) -> np.ndarray: ...  # (B, 22, 261) float32


def as_states(states: int | np.ndarray, n_states: int) -> np.ndarray:
    """States as a 1-d int64 array, refusing indices outside 0..S-1 (a clear error instead of a wrong row)."""
    if isinstance(states, (int, np.integer)):  # the per-step case, kept cheap
        if not 0 <= states < n_states:
            raise IndexError(f"state index out of range 0..{n_states - 1}: {states}")
        return np.array([states], dtype=np.int64)
    idx = np.atleast_1d(np.asarray(states, dtype=np.int64))
    if idx.ndim != 1:
        raise ValueError(f"states must be an int or a 1-d array, got shape {idx.shape}")
    if len(idx) and (idx.min() < 0 or idx.max() >= n_states):
        raise IndexError(f"state index out of range 0..{n_states - 1}: {idx[(idx < 0) | (idx >= n_states)][0]}")
    return idx


def best_per_label(offsets: np.ndarray, labels: np.ndarray, scores: np.ndarray) -> np.ndarray:
    """(S, 22) int64: the row of the best-scoring detection of each label 1..22 in each state, −1 where none."""
    offsets = np.asarray(offsets, dtype=np.int64)
    n_states = len(offsets) - 1
    labels = np.asarray(labels).astype(np.int64)
    state_of = np.repeat(np.arange(n_states), np.diff(offsets))
    rows = np.flatnonzero((labels >= 1) & (labels <= NUM_CLASSES))
    out = np.full((n_states, NUM_CLASSES), -1, dtype=np.int64)
    if len(rows) == 0:
        return out
    order = rows[np.lexsort((rows, -np.asarray(scores, dtype=np.float64)[rows], labels[rows], state_of[rows]))]
    group = state_of[order] * NUM_CLASSES + labels[order] - 1
    first = np.ones(len(order), dtype=bool)
    first[1:] = group[1:] != group[:-1]
    out.reshape(-1)[group[first]] = order[first]
    return out


class ObjectTable:
    """The object matrices of all states, kept as their non-zero rows only (one per state and detected label,
    ~1 KB each, against 23 KB a state dense), so ``matrix(states)`` is one gather."""

    def __init__(self, best: np.ndarray, rows: np.ndarray) -> None:
        """``best (S, 22)``: ≥ 0 where the state detects the label; ``rows (K, 261)``: those rows, state-major."""
        hit = np.asarray(best) >= 0
        if len(rows) != int(hit.sum()):
            raise ValueError(f"{len(rows)} object rows for {int(hit.sum())} detected labels")
        self._row = np.full(hit.shape, len(rows), dtype=np.int64)  # the last row of _rows is the zero row
        self._row[hit] = np.arange(len(rows))
        self._rows = np.zeros((len(rows) + 1, DETECTION_ROW_DIM), dtype=np.float32)
        self._rows[:-1] = rows

    @staticmethod
    def rows_of(appearance: np.ndarray, boxes: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """(K, 261) rows of K detections: 256 appearance, box / 300, confidence (the one formula both stores
        use, so their matrices agree to the bit)."""
        out = np.empty((len(appearance), DETECTION_ROW_DIM), dtype=np.float32)
        out[:, :APPEARANCE_DIM] = appearance
        out[:, BOX_COLUMNS] = np.asarray(boxes, dtype=np.float32) / np.float32(FRAME_SIZE)
        out[:, CONFIDENCE_COLUMN] = scores
        return out

    @classmethod
    def from_detections(cls, best: np.ndarray, appearance: np.ndarray, boxes: np.ndarray,
                        scores: np.ndarray) -> "ObjectTable":
        """From per-detection arrays (D rows) and ``best (S, 22)`` detection indices."""
        det = best[best >= 0]
        return cls(best, cls.rows_of(appearance[det], boxes[det], scores[det]))

    def matrix(self, states: np.ndarray | int) -> np.ndarray:
        """(B, 22, 261) matrices of ``states`` (checked indices); (22, 261) for one int state."""
        return self._rows.take(self._row[states], axis=0)

    @staticmethod
    def pool(tables: Sequence["ObjectTable"]) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, index)``: the rows of all ``tables`` in one array, which each table then views (nothing is held
        twice), and ``index (S, 22)`` int32, the rows of the tables' states one after another, so the matrices of
        states of many tables are one gather: ``rows.take(index[states], axis=0)``."""
        rows = np.concatenate([t._rows for t in tables])
        if len(rows) >= 2**31:
            raise ValueError(f"{len(rows)} object rows do not fit an int32 index")
        index, start = [], 0
        for t in tables:
            index.append((t._row + start).astype(np.int32))
            t._rows = rows[start:start + len(t._rows)]  # the same values, now a view of the pooled array
            start += len(t._rows)
        rows.flags.writeable = False
        return rows, np.concatenate(index)


__all__ = ["FeatureStore", "as_states", "best_per_label", "ObjectTable"]
