"""The field's dense feature files: ``resnet18_featuremap.hdf5`` (one (1, 512, 7, 7) dataset per state key) and
``detr_features_22cls.hdf5`` (one (N, 264) dataset per key).

Opening reads where every state's data lies once and then maps the file (h5py's default contiguous layout), or
reads every dataset once into one array (compressed or chunked files), so a step is an array lookup, never an
HDF5 read. The DETR rows are small and always read into memory, with each state's best detection per label.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import h5py
import numpy as np

from mtnav.contracts import APPEARANCE_DIM, DETR_BOX_COLS, DETR_DIM, DETR_LABEL_COL, DETR_SCORE_COL, RESNET_SHAPE
from mtnav.fileio import atomic_path
from mtnav.offline.errors import DatasetError, ProblemLog, report
from mtnav.offline.store import ObjectTable, as_states, best_per_label

RESNET_FILE = "resnet18_featuremap.hdf5"
DETR_FILE = "detr_features_22cls.hdf5"
RESNET_SIZE = int(np.prod(RESNET_SHAPE))  # 25,088 floats a state
_F32LE = h5py.h5t.IEEE_F32LE


def write_resnet(path: str | Path, keys: Sequence[str], features: np.ndarray) -> None:
    """One dataset per key, shape (1, 512, 7, 7) float32, as the field's files have it."""
    features = np.asarray(features, dtype=np.float32)
    if features.shape != (len(keys),) + RESNET_SHAPE:
        raise ValueError(f"resnet features have shape {features.shape}, want ({len(keys)}, 512, 7, 7)")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        for i, k in enumerate(keys):
            f.create_dataset(k, data=features[i:i + 1])


def write_detr(path: str | Path, keys: Sequence[str], offsets: np.ndarray, rows: np.ndarray) -> None:
    """One (N, 264) float32 dataset per key; state i's rows are ``rows[offsets[i]:offsets[i+1]]``."""
    rows = np.asarray(rows, dtype=np.float32).reshape(-1, DETR_DIM)
    offsets = np.asarray(offsets, dtype=np.int64)
    if len(offsets) != len(keys) + 1 or offsets[-1] != len(rows):
        raise ValueError(f"detr offsets must have {len(keys) + 1} entries ending at {len(rows)}")
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        for i, k in enumerate(keys):
            f.create_dataset(k, data=rows[offsets[i]:offsets[i + 1]])


def _open(path: Path) -> h5py.File:
    if not path.is_file():
        raise DatasetError(path, "", "missing file")
    try:
        return h5py.File(path, "r")
    except OSError as e:
        raise DatasetError(path, "", f"not a readable HDF5 file ({e})") from None


def _scan(path: Path, keys: Sequence[str], log: ProblemLog | None, shape_ok: Callable[[tuple], bool],
          want: str) -> tuple[list[tuple[int, ...] | None], list[int | None]]:
    """(shape, file offset) of every key's dataset: shape None where it is missing or wrong (reported), offset
    None where the data is not stored contiguously as little-endian float32 (then it is read through h5py).

    Low-level ids, dropped at once: h5py's ``f[key]`` and its file close cost ~100 µs a dataset, this ~30 µs."""
    if not path.is_file():
        raise DatasetError(path, "", "missing file")
    try:
        fid = h5py.h5f.open(str(path).encode(), h5py.h5f.ACC_RDONLY)
    except OSError as e:
        raise DatasetError(path, "", f"not a readable HDF5 file ({e})") from None
    shapes: list[tuple[int, ...] | None] = []
    offsets: list[int | None] = []
    try:
        for k in keys:
            try:
                d = h5py.h5d.open(fid, k.encode())
            except (KeyError, ValueError, TypeError):
                report(log, path, k, "no dataset for this state")
                shapes.append(None)
                offsets.append(None)
                continue
            shape = d.shape
            f32 = d.get_type() == _F32LE
            if not shape_ok(shape) or not (f32 or d.dtype.kind == "f"):
                report(log, path, k, f"dataset is {d.dtype} {shape}, want float32 {want}")
                shapes.append(None)
                offsets.append(None)
                continue
            shapes.append(shape)
            offsets.append((d.get_offset() if shape[0] else 0) if f32 else None)
            del d
    finally:
        fid.close()
    return shapes, offsets


def _sizes(shapes: list[tuple[int, ...] | None]) -> np.ndarray:
    return np.array([0 if s is None else math.prod(s) for s in shapes], dtype=np.int64)


def _mapped(path: Path, shapes: list, offsets: list) -> tuple[np.ndarray, np.ndarray] | None:
    """When every dataset is stored contiguously as little-endian float32 (h5py's default layout), a read-only
    memory map of the file as flat float32 and each dataset's start in it; else None. Mapping makes opening cost
    no copy of the 100 KB-a-state maps, and worker processes share the page cache."""
    if not shapes or any(s is None for s in shapes) or any(o is None or o % 4 for o in offsets):
        return None
    mm = np.memmap(path, dtype=np.uint8, mode="r")
    flat = np.frombuffer(mm, dtype="<f4", count=len(mm) // 4)
    starts = np.asarray(offsets, dtype=np.int64) // 4
    if np.any(starts + _sizes(shapes) > len(flat)):
        return None
    return flat, starts


def _read_into(path: Path, keys: Sequence[str], shapes: list, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All datasets read once, back to back (``sizes`` floats each), into one in-memory float32 array; a
    missing dataset (shape None) stays zeros."""
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    flat = np.zeros(int(sizes.sum()), dtype=np.float32)
    with _open(path) as f:
        for k, shape, st, n in zip(keys, shapes, starts.tolist(), sizes.tolist()):
            if shape is not None and n:
                flat[st:st + n] = np.asarray(f[k][()], dtype=np.float32).reshape(-1)
    return flat, starts


def read_resnet(path: str | Path, keys: Sequence[str], log: ProblemLog | None = None,
                mmap: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(flat float32, starts (S,) int64): state i's (512, 7, 7) map is ``flat[starts[i]:][:25088]``.

    ``flat`` maps the file where its layout allows (``mmap``), else it is one in-memory array into which each
    dataset was read once; a missing state reads as zeros when ``log`` collects the problem."""
    path = Path(path)
    shapes, offsets = _scan(path, keys, log, lambda s: s in ((1,) + RESNET_SHAPE, RESNET_SHAPE), "(1, 512, 7, 7)")
    mapped = _mapped(path, shapes, offsets) if mmap else None
    if mapped is not None:
        return mapped
    return _read_into(path, keys, shapes, np.full(len(keys), RESNET_SIZE, dtype=np.int64))


def check_maps(path: str | Path, keys: Sequence[str], flat: np.ndarray, starts: np.ndarray,
               log: ProblemLog | None = None) -> None:
    """No map of ``read_resnet``'s arrays holds NaN or inf. One state at a time, so a mapped file is never copied
    whole; it reads the file once (about 2.5 GB/s from the page cache), as the first epoch would."""
    for s, st in enumerate(starts.tolist()):
        if not np.isfinite(flat[st:st + RESNET_SIZE]).all():
            report(log, path, keys[s], "non-finite values (NaN or inf) in the feature map")


def read_detr(path: str | Path, keys: Sequence[str], log: ProblemLog | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(offsets (S+1,) int64, rows (D, 264) float32) in the order of ``keys``, read into memory."""
    path = Path(path)
    shapes, offsets = _scan(path, keys, log, lambda s: len(s) == 2 and s[1] == DETR_DIM, f"(N, {DETR_DIM})")
    counts = np.array([0 if s is None else s[0] for s in shapes], dtype=np.int64)
    row_offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
    mapped = _mapped(path, shapes, offsets)
    if mapped is None:
        flat, _ = _read_into(path, keys, shapes, counts * DETR_DIM)
        rows = flat.reshape(-1, DETR_DIM)
    else:
        src, starts = mapped
        rows = np.empty((int(row_offsets[-1]), DETR_DIM), dtype=np.float32)
        for i, (st, n) in enumerate(zip(starts.tolist(), counts.tolist())):
            if n:
                rows[row_offsets[i]:row_offsets[i + 1]] = src[st:st + n * DETR_DIM].reshape(n, DETR_DIM)
    return row_offsets, rows


def check_detr_rows(path: str | Path, keys: Sequence[str], offsets: np.ndarray, rows: np.ndarray,
                    log: ProblemLog | None = None) -> None:
    """Every row of ``read_detr``'s arrays is finite and labelled 1..23, reported once per state holding one."""
    label = rows[:, DETR_LABEL_COL]
    bad = ~np.isfinite(rows).all(axis=1) | (label != np.rint(label)) | (label < 1) | (label > 23)
    if not bad.any():
        return
    for s in np.unique(np.searchsorted(offsets, np.flatnonzero(bad), side="right") - 1).tolist():
        report(log, path, keys[s], "rows with a label outside 1..23 or non-finite values")


class DenseFeatures:
    """Features of a scene held as the field's dense arrays; implements ``FeatureStore``."""

    kind = "dense"

    def __init__(self, resnet_flat: np.ndarray, resnet_starts: np.ndarray, detr_offsets: np.ndarray,
                 detr_rows: np.ndarray) -> None:
        """State i's map is ``resnet_flat[resnet_starts[i]:][:25088]``; its DETR rows are
        ``detr_rows[detr_offsets[i]:detr_offsets[i+1]]``."""
        self._flat = np.asarray(resnet_flat).reshape(-1)
        self._starts = np.asarray(resnet_starts, dtype=np.int64)
        self.detr_offsets = np.asarray(detr_offsets, dtype=np.int64)
        self.detr_rows = np.asarray(detr_rows, dtype=np.float32).reshape(-1, DETR_DIM)
        if len(self.detr_offsets) != len(self._starts) + 1 or self.detr_offsets[-1] != len(self.detr_rows):
            raise ValueError("resnet and detr arrays cover different numbers of states")
        if len(self._starts) and self._starts.max() + RESNET_SIZE > len(self._flat):
            raise ValueError("resnet starts point past the end of the feature array")
        labels = np.rint(self.detr_rows[:, DETR_LABEL_COL]).astype(np.int64)
        scores = self.detr_rows[:, DETR_SCORE_COL]
        best = best_per_label(self.detr_offsets, labels, scores)
        self._objects = ObjectTable.from_detections(best, self.detr_rows[:, :APPEARANCE_DIM],
                                                    self.detr_rows[:, DETR_BOX_COLS], scores)

    @classmethod
    def from_arrays(cls, resnet: np.ndarray, detr_offsets: np.ndarray, detr_rows: np.ndarray) -> "DenseFeatures":
        """From (S, 512, 7, 7) maps and CSR DETR rows held in memory."""
        resnet = np.ascontiguousarray(resnet, dtype=np.float32).reshape((-1,) + RESNET_SHAPE)
        starts = np.arange(len(resnet), dtype=np.int64) * RESNET_SIZE
        return cls(resnet.reshape(-1), starts, detr_offsets, detr_rows)

    @classmethod
    def load(cls, scene_dir: str | Path, keys: Sequence[str], log: ProblemLog | None = None) -> "DenseFeatures":
        scene_dir = Path(scene_dir)
        """The scene's two files, read and their values checked (``mtnav data check`` reports the same)."""
        flat, starts = read_resnet(scene_dir / RESNET_FILE, keys, log)
        check_maps(scene_dir / RESNET_FILE, keys, flat, starts, log)
        offsets, rows = read_detr(scene_dir / DETR_FILE, keys, log)
        check_detr_rows(scene_dir / DETR_FILE, keys, offsets, rows, log)
        return cls(flat, starts, offsets, rows)

    def __len__(self) -> int:
        return len(self._starts)

    def resnet(self, states: int | np.ndarray) -> np.ndarray:
        idx = as_states(states, len(self))
        out = np.empty((len(idx),) + RESNET_SHAPE, dtype=np.float32)
        flat = out.reshape(len(idx), RESNET_SIZE)
        for j, st in enumerate(self._starts[idx].tolist()):
            flat[j] = self._flat[st:st + RESNET_SIZE]
        return out

    def detr(self, state: int) -> np.ndarray:
        s = int(as_states(state, len(self))[0])
        return self.detr_rows[self.detr_offsets[s]:self.detr_offsets[s + 1]].copy()

    def object_matrix(self, states: int | np.ndarray) -> np.ndarray:
        return self._objects.matrix(as_states(states, len(self)))


__all__ = ["RESNET_FILE", "DETR_FILE", "write_resnet", "write_detr", "read_resnet", "read_detr", "check_maps",
           "check_detr_rows", "DenseFeatures"]
