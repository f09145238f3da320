"""The compact feature store ``features.h5``: what each state sees (its 7×7 semantic view and its detections),
from which the dense ResNet and DETR features are expanded by the dataset's ``FeatureTables`` when read.

A state costs ~100 bytes of view codes plus ~25 bytes a detection before compression, against 100 KB of
ResNet map in the dense layout, so a full 120-scene dataset stays small. Expansion is deterministic (the tables
are seeded and stored with the dataset), so the same state always gives the same features.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import h5py
import numpy as np

from mtnav.constants import NUM_CLASSES
from mtnav.contracts import APPEARANCE_DIM, DETR_DIM, RESNET_SHAPE
from mtnav.fileio import atomic_hdf5
from mtnav.offline.errors import DatasetError, ProblemLog, report
from mtnav.offline.store import ObjectTable, as_states, best_per_label
from mtnav.perception.vocabulary import N_CODES

COMPACT_FILE = "features.h5"
COMPACT_FORMAT = "mtnav-compact"
COMPACT_VERSION = 1
VIEW_CELLS = 49
_ARRAYS = ("view_codes", "det_offsets", "det_label", "det_score", "det_box", "det_instance")


class FeatureExpander(Protocol):
    """The part of ``mtnav.perception.features.FeatureTables`` the compact store needs. ``salt`` (the scene's,
    ``scene_salt``) keeps state 5 of two scenes from drawing the same noise. A table may also offer the batched
    ``object_matrix(offsets, labels, scores, boxes, instances, state_ids, salt)``; it is used when present, and
    set ``per_state_salt = True`` when ``expand_resnet`` also takes one salt per state (see ``shared_tables``)."""

    def expand_resnet(self, view_codes: np.ndarray, state_ids: np.ndarray, salt: int = 0) -> np.ndarray: ...

    def expand_detr(self, labels: np.ndarray, scores: np.ndarray, boxes: np.ndarray, instances: np.ndarray,
                    state_id: int, salt: int = 0) -> np.ndarray: ...


@dataclass
class CompactFeatures:
    """The arrays of ``features.h5``, state-indexed like the scene's graph (CSR detections)."""

    view_codes: np.ndarray  # (S, 49) uint16
    det_offsets: np.ndarray  # (S+1,) int64
    det_label: np.ndarray  # (D,) uint8, 1..22
    det_score: np.ndarray  # (D,) float32
    det_box: np.ndarray  # (D, 4) float32, pixels of the 300x300 frame
    det_instance: np.ndarray  # (D,) int32, index into object_ids, -1 for a false positive
    object_ids: list[str] = field(default_factory=list)
    object_types: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.view_codes = _exact(self.view_codes, np.uint16, "view_codes").reshape(-1, VIEW_CELLS)
        self.det_offsets = _exact(self.det_offsets, np.int64, "det_offsets").reshape(-1)
        self.det_label = _exact(self.det_label, np.uint8, "det_label").reshape(-1)
        self.det_score = np.asarray(self.det_score, dtype=np.float32).reshape(-1)
        self.det_box = np.asarray(self.det_box, dtype=np.float32).reshape(-1, 4)
        self.det_instance = _exact(self.det_instance, np.int32, "det_instance").reshape(-1)
        self.object_ids = [str(o) for o in self.object_ids]
        self.object_types = [str(t) for t in self.object_types] or [o.split("|", 1)[0] for o in self.object_ids]

    def __len__(self) -> int:
        return len(self.view_codes)

    def problems(self) -> list[tuple[str, str]]:
        """(array name, what is wrong) for every inconsistency; empty when the arrays make a valid store."""
        out: list[tuple[str, str]] = []
        s, d = len(self.view_codes), len(self.det_label)
        off = self.det_offsets
        if len(off) != s + 1 or (len(off) and (off[0] != 0 or off[-1] != d)) or np.any(np.diff(off) < 0):
            out.append(("det_offsets", f"must rise from 0 to {d} over {s + 1} entries"))
        for name in ("det_score", "det_box", "det_instance"):
            if len(getattr(self, name)) != d:
                out.append((name, f"has {len(getattr(self, name))} rows, det_label has {d}"))
        if d and (self.det_label.min() < 1 or self.det_label.max() > NUM_CLASSES):
            out.append(("det_label", f"labels must be 1..{NUM_CLASSES}"))
        if d and not (np.all(np.isfinite(self.det_score)) and np.all(np.isfinite(self.det_box))):
            out.append(("det_score", "scores and boxes must be finite"))
        if d and (self.det_instance.min() < -1 or self.det_instance.max() >= len(self.object_ids)):
            out.append(("det_instance", f"instances must be -1..{len(self.object_ids) - 1}"))
        if len(self.object_types) != len(self.object_ids):
            out.append(("object_types", "one type per object id"))
        return out

    def take(self, states: np.ndarray) -> "CompactFeatures":
        """The store restricted to (and reordered as) ``states``."""
        states = np.asarray(states, dtype=np.int64)
        counts = np.diff(self.det_offsets)[states]
        rows = (np.concatenate([np.arange(self.det_offsets[s], self.det_offsets[s + 1]) for s in states])
                if len(states) else np.zeros(0, np.int64)).astype(np.int64)
        return CompactFeatures(
            self.view_codes[states], np.concatenate([[0], np.cumsum(counts)]), self.det_label[rows],
            self.det_score[rows], self.det_box[rows], self.det_instance[rows], self.object_ids, self.object_types)


def _exact(values: object, dtype: type, name: str) -> np.ndarray:
    """``values`` as ``dtype``, refusing any value the cast would change (a label of 300 must not wrap to 44)."""
    a = np.asarray(values)
    out = a.astype(dtype, copy=False)
    if a.size and a.dtype != out.dtype and not np.array_equal(out, a):
        raise ValueError(f"compact store: {name} has values that do not fit {np.dtype(dtype)}")
    return out


def _strings(values: list[str]) -> np.ndarray:
    width = max((len(v.encode()) for v in values), default=1)
    return np.array([v.encode() for v in values], dtype=f"S{max(width, 1)}")


def write_compact(path: str | Path, keys: list[str], features: CompactFeatures) -> None:
    """Write ``features.h5`` (gzip + shuffle), built in memory, under a temporary name, then rename it into place."""
    if len(keys) != len(features):
        raise ValueError(f"{len(keys)} keys for a store of {len(features)} states")
    bad = features.problems()
    if bad:
        raise ValueError(f"compact store is inconsistent: {bad[0][0]} {bad[0][1]}")
    with atomic_hdf5(path) as f:  # built in memory: a full disk is then one clean error, never a short file
        f.attrs["format"] = COMPACT_FORMAT
        f.attrs["version"] = COMPACT_VERSION
        f.create_dataset("keys", data=_strings(keys))
        f.create_dataset("object_ids", data=_strings(features.object_ids), shape=(len(features.object_ids),))
        f.create_dataset("object_types", data=_strings(features.object_types), shape=(len(features.object_types),))
        for name in _ARRAYS:
            a = getattr(features, name)
            opts = {"compression": "gzip", "compression_opts": 4, "shuffle": True} if a.size else {}
            f.create_dataset(name, data=a, **opts)


def read_compact(path: str | Path, keys: list[str] | None = None, log: ProblemLog | None = None) -> CompactFeatures:
    """Read ``features.h5``; with ``keys`` (the graph's), reorder to them and refuse any key the store lacks."""
    path = Path(path)
    try:
        f = h5py.File(path, "r")
    except FileNotFoundError:
        raise DatasetError(path, "", "missing file") from None
    except OSError as e:
        raise DatasetError(path, "", f"not a readable HDF5 file ({e})") from None
    with f:
        if f.attrs.get("format") != COMPACT_FORMAT:
            raise DatasetError(path, "format",
                               f"not an mtnav compact store (format attribute {f.attrs.get('format')!r})")
        version = int(f.attrs.get("version", -1))
        if version > COMPACT_VERSION:
            raise DatasetError(path, "version", f"store version {version} is newer than this mtnav reads "
                               f"({COMPACT_VERSION}); update mtnav")
        missing = [n for n in ("keys",) + _ARRAYS if n not in f]
        if missing:
            raise DatasetError(path, missing[0], "dataset missing from the compact store")
        try:
            file_keys = [k.decode() for k in f["keys"][()]]
            arrays = {n: f[n][()] for n in _ARRAYS}
            ids = [o.decode() for o in f["object_ids"][()]] if "object_ids" in f else []
            types = [t.decode() for t in f["object_types"][()]] if "object_types" in f else []
        except (OSError, AttributeError, UnicodeDecodeError) as e:  # a damaged dataset or strings not bytes
            raise DatasetError(path, "", f"cannot read the compact store ({e})") from None
    try:
        store = CompactFeatures(**arrays, object_ids=ids, object_types=types)
    except ValueError as e:  # wrong shapes or values that do not fit the store's types
        raise DatasetError(path, "", str(e)) from None
    if len(file_keys) != len(store):
        raise DatasetError(path, "keys", f"{len(file_keys)} keys for {len(store)} rows of view_codes")
    for name, message in store.problems():
        raise DatasetError(path, name, message)
    if keys is not None and keys != file_keys:
        store = _reordered(path, store, file_keys, keys, log)
    _check_view_codes(path, store, file_keys if keys is None else keys, log)
    return store


def _reordered(path: Path, store: CompactFeatures, file_keys: list[str], keys: list[str],
               log: ProblemLog | None) -> CompactFeatures:
    """The store in the order of the graph's ``keys``; a key the store lacks is reported (its row: state 0's)."""
    where = {k: i for i, k in enumerate(file_keys)}
    perm = []
    for k in keys:
        if k in where:
            perm.append(where[k])
        else:
            report(log, path, k, "state of the graph missing from the compact store")
            perm.append(0)
    return store.take(np.asarray(perm, dtype=np.int64))


def _check_view_codes(path: Path, store: CompactFeatures, keys: list[str], log: ProblemLog | None) -> None:
    """Every view code indexes the vocabulary: an expansion would fail on the first state that holds one that
    does not (one max over the codes, so the readers that eval and train use run it at every open)."""
    if not len(store) or int(store.view_codes.max()) < N_CODES:
        return
    for s in np.flatnonzero((store.view_codes >= N_CODES).any(axis=1)).tolist():
        report(log, path, keys[s], f"view code outside the vocabulary (< {N_CODES})")


def shared_tables(stores: Sequence[object]) -> FeatureExpander | None:
    """The one table set of ``stores`` when every store is a :class:`CompactStore` that expands on read with it,
    and it takes a salt per state (``per_state_salt``): then the maps of states of all these scenes expand in
    one ``expand_resnet`` call (``view_codes`` gathered from each store, ``salt`` one per state), which equals
    the stores' own ``resnet``. Else None (dense stores, cached maps, tables of other kinds)."""
    tables = None
    for store in stores:
        if not isinstance(store, CompactStore) or not store.expands_on_read:
            return None
        if tables is None:
            tables = store.tables
        elif store.tables is not tables:
            return None
    return tables if getattr(tables, "per_state_salt", False) else None


class CompactStore:
    """Features expanded from a ``CompactFeatures`` by the dataset's tables; implements ``FeatureStore``.

    Expanding a ResNet map is one gather of 49 precomputed rows that returns the map in cell-major (channels-last)
    memory order, a few µs a state, so by default nothing is cached; ``keep_resnet`` keeps each map once expanded, C-ordered (memory grows
    with the states visited, up to the dense size; copying into C order costs more than the gather). The object matrix's rows (one per state and detected
    label, ~1 KB each) are all expanded at construction, so a step's observation is two array lookups.
    ``detr`` expands on each call. All three use the same expansion, so they agree with each other and with
    a dense store written from this one (``writer.dense_from_store``).
    """

    kind = "compact"

    def __init__(self, features: CompactFeatures, tables: FeatureExpander, salt: int = 0,
                 keep_resnet: bool = False) -> None:
        self.features = features
        self.tables = tables
        self.salt = int(salt)
        n = len(features)
        best = best_per_label(features.det_offsets, features.det_label, features.det_score)
        det = best[best >= 0]  # the best detection of each (state, label), state-major
        # Appearance from the tables; box / 300 and score from the stored detections, computed as the dense
        # store computes them, so both stores give bit-identical matrices.
        self._objects = ObjectTable(best, ObjectTable.rows_of(self._appearance(best), features.det_box[det],
                                                              features.det_score[det]))
        self._resnet = np.empty((n,) + RESNET_SHAPE, dtype=np.float32) if keep_resnet else None  # pages on touch
        self._have = np.zeros(n, dtype=bool)

    def _appearance(self, best: np.ndarray, batch: int = 512) -> np.ndarray:
        """(K, 256) appearance of every (state, label)'s best detection, in state-major order.

        The batched ``object_matrix`` of the tables is handed only those detections (one per state and label),
        so its own choice among ties cannot differ from ours; a detection's appearance depends on its state,
        label and instance only, as in ``expand_detr``."""
        f = self.features
        parts = [np.zeros((0, APPEARANCE_DIM), np.float32)]
        batched = callable(getattr(self.tables, "object_matrix", None))
        for a in range(0, len(f), batch):
            idx = np.arange(a, min(a + batch, len(f)))
            hit = best[idx] >= 0
            if not hit.any():
                continue
            det = best[idx][hit]
            if batched:
                offsets = np.concatenate([[0], np.cumsum(hit.sum(axis=1))])
                m = self.tables.object_matrix(offsets, f.det_label[det], f.det_score[det], f.det_box[det],
                                              f.det_instance[det], idx, salt=self.salt)
                parts.append(np.asarray(m, dtype=np.float32)[hit][:, :APPEARANCE_DIM])
                continue
            for j, s in enumerate(idx.tolist()):
                if hit[j].any():
                    parts.append(self.detr(s)[best[s][hit[j]] - int(f.det_offsets[s]), :APPEARANCE_DIM])
        return np.concatenate(parts)

    def __len__(self) -> int:
        return len(self.features)

    @property
    def view_codes(self) -> np.ndarray:
        """(S, 49) uint16: what ``resnet`` expands (with ``tables`` and ``salt``), for batches across scenes."""
        return self.features.view_codes

    @property
    def expands_on_read(self) -> bool:
        """True when ``resnet`` is a plain expansion (no cache of expanded maps to keep in step)."""
        return self._resnet is None

    def resnet(self, states: int | np.ndarray) -> np.ndarray:
        if self._resnet is None and isinstance(states, (int, np.integer)):  # the single env's step, kept lean
            s = int(states)
            if not 0 <= s < len(self.features.view_codes):
                raise IndexError(f"state index out of range 0..{len(self) - 1}: {s}")
            return self.tables.expand_resnet(self.features.view_codes[s:s + 1], (s,), salt=self.salt)
        idx = as_states(states, len(self))
        if self._resnet is None:
            return self.tables.expand_resnet(self.features.view_codes[idx], idx, salt=self.salt)
        todo = np.unique(idx[~self._have[idx]])
        if len(todo):
            self._resnet[todo] = self.tables.expand_resnet(self.features.view_codes[todo], todo, salt=self.salt)
            self._have[todo] = True
        return self._resnet[idx]

    def detr(self, state: int) -> np.ndarray:
        s = int(as_states(state, len(self))[0])
        f = self.features
        a, b = f.det_offsets[s], f.det_offsets[s + 1]
        rows = self.tables.expand_detr(f.det_label[a:b], f.det_score[a:b], f.det_box[a:b], f.det_instance[a:b], s,
                                       salt=self.salt)
        rows = np.asarray(rows, dtype=np.float32)
        if rows.shape != (b - a, DETR_DIM):
            raise ValueError(f"FeatureTables.expand_detr gave {rows.shape}, want ({b - a}, {DETR_DIM})")
        return rows

    @property
    def object_table(self) -> ObjectTable:
        """The object rows of every state (a scene bank pools the tables of its scenes: :meth:`ObjectTable.pool`)."""
        return self._objects

    def object_matrix(self, states: int | np.ndarray) -> np.ndarray:
        if isinstance(states, (int, np.integer)) and 0 <= states < len(self.features.view_codes):
            return self._objects.matrix(int(states))[None]  # one row gather, no index array (the env's step)
        return self._objects.matrix(as_states(states, len(self)))


__all__ = ["COMPACT_FILE", "COMPACT_VERSION", "FeatureExpander", "CompactFeatures", "write_compact",
           "read_compact", "CompactStore", "shared_tables"]
