"""Fixed tables that turn compact perception (view codes, detections) into the field's feature arrays.

Image feature (``expand_resnet``): a (512, 7, 7) map like ResNet-18 layer 4. Each cell's 512-d vector is one
row of ``image_variants``, the ``N_IMAGE_VARIANTS`` noisy variants of every view code:
``image_variants[code * V + v] = class_table[code] * exp(image_noise * image_bank[variant_rows[code, v]]
- image_noise² / 2)`` (multiplicative noise of mean 1, so the features stay non-negative without a ReLU pass);
``class_table[s * 8 + b]`` is ``proto[s] * depth_gain[b] + depth_bias[b]`` with a sparse non-negative prototype
per surface class (half its entries 0, like post-ReLU activations) and a per-depth-bin gain and bias, so the
class and the distance of what a cell sees are both in the vector, entangled, and must be learned. The variant
``v`` of each of the 49 cells is ``variant_patterns[hash(salt, state id) % N_VARIANT_PATTERNS, cell]``, so two
states (or two cells) that see the same code rarely get the same noise, and expansion is a single gather with no
arithmetic on the features: no random numbers are drawn and nothing is multiplied per step (the env's hot path).

Detection appearance (256-d, DETR decoder-like): ``class_proto[label] + instance_table[instance % N_INSTANCE]
+ appearance_noise * appearance_bank[row]`` with ``row`` a hash of (salt, state id, label, instance); a false
positive (instance -1) gets ``FP_CLASS_WEIGHT * class_proto[label]`` plus a clutter row of the instance table, so
it looks like its class only weakly. The class and the instance are in the vector, noisily.

All tables come from one ``numpy.random.default_rng`` seeded by the dataset seed, and are stored in the dataset
(``feature_tables.h5``) so data stay readable even if this construction changes. The variant table itself is
derived from the stored ``class_table``, ``image_bank`` and ``variant_rows`` when the tables are loaded (42 MB
in memory, once per process), which keeps the file at a few MB.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from mtnav.constants import FRAME_SIZE, NUM_CLASSES
from mtnav.contracts import (
    APPEARANCE_DIM, BOX_COLUMNS, CONFIDENCE_COLUMN, DETECTION_ROW_DIM, DETR_BOX_COLS, DETR_DIM, DETR_LABEL_COL,
    DETR_SCORE_COL, GRID, IMAGE_CHANNELS,
)
from mtnav.fileio import atomic_path
from mtnav.perception.hashing import mix, mix_int, stable_seed
from mtnav.perception.noise import NoiseModel
from mtnav.perception.vocabulary import N_CODES, N_DEPTH_BINS, N_SURFACE_CLASSES, SURFACE_CLASSES

FORMAT_VERSION = 2  # 2: one gather from noisy variants per code (was: class row times a per-cell gain row)
N_CELLS = GRID * GRID
N_IMAGE_BANK = 2048
N_IMAGE_VARIANTS = 16  # noisy variants per view code: N_CODES * 16 rows of 2 KB = 42 MB
N_VARIANT_PATTERNS = 4096  # per-state choices of a variant for each of the 49 cells
N_APPEARANCE_BANK = 2048
N_INSTANCE = 1024
INSTANCE_SCALE = 0.5  # instance offsets are smaller than class differences: same-class objects look alike
FP_CLASS_WEIGHT = 0.5

_SHAPES: dict[str, tuple[tuple[int, ...], type]] = {
    "class_table": ((N_CODES, IMAGE_CHANNELS), np.float32),
    "image_bank": ((N_IMAGE_BANK, IMAGE_CHANNELS), np.float32),
    "variant_rows": ((N_CODES, N_IMAGE_VARIANTS), np.int32),
    "variant_patterns": ((N_VARIANT_PATTERNS, N_CELLS), np.uint8),
    "class_proto": ((NUM_CLASSES, APPEARANCE_DIM), np.float32),
    "instance_table": ((N_INSTANCE, APPEARANCE_DIM), np.float32),
    "appearance_bank": ((N_APPEARANCE_BANK, APPEARANCE_DIM), np.float32),
}


def scene_salt(scene: str) -> int:
    """A salt for a scene's state ids, so that state 5 of two scenes draws different noise."""
    return stable_seed("feature-salt", scene)


@dataclass(frozen=True, eq=False)
class FeatureTables:
    seed: int
    noise: NoiseModel
    class_table: np.ndarray  # (N_CODES, 512) float32 >= 0
    image_bank: np.ndarray  # (N_IMAGE_BANK, 512) float32 standard normal (scaled by image_noise when used)
    variant_rows: np.ndarray  # (N_CODES, N_IMAGE_VARIANTS) int32: the image_bank row of each variant of a code
    variant_patterns: np.ndarray  # (N_VARIANT_PATTERNS, 49) uint8: a variant per cell, one pattern per state
    class_proto: np.ndarray  # (22, 256) float32
    instance_table: np.ndarray  # (N_INSTANCE, 256) float32
    appearance_bank: np.ndarray  # (N_APPEARANCE_BANK, 256) float32 standard normal

    per_state_salt = True  # expand_resnet takes one salt per state: states of many scenes expand in one call

    @classmethod
    def create(cls, seed: int, noise: NoiseModel) -> "FeatureTables":
        rng = np.random.default_rng([int(seed), stable_seed("feature-tables", FORMAT_VERSION)])
        proto = np.maximum(rng.standard_normal((N_SURFACE_CLASSES, IMAGE_CHANNELS)), 0.0)
        gain = np.exp(0.4 * rng.standard_normal((N_DEPTH_BINS, IMAGE_CHANNELS)))
        bias = 0.2 * np.maximum(rng.standard_normal((N_DEPTH_BINS, IMAGE_CHANNELS)), 0.0)
        table = (proto[:, None, :] * gain[None] + bias[None]).reshape(N_CODES, IMAGE_CHANNELS)
        return cls(
            seed=int(seed), noise=noise,
            class_table=table.astype(np.float32),
            image_bank=rng.standard_normal((N_IMAGE_BANK, IMAGE_CHANNELS), dtype=np.float32),
            variant_rows=rng.integers(0, N_IMAGE_BANK, (N_CODES, N_IMAGE_VARIANTS)).astype(np.int32),
            variant_patterns=rng.integers(0, N_IMAGE_VARIANTS, (N_VARIANT_PATTERNS, N_CELLS)).astype(np.uint8),
            class_proto=rng.standard_normal((NUM_CLASSES, APPEARANCE_DIM), dtype=np.float32),
            instance_table=(INSTANCE_SCALE * rng.standard_normal((N_INSTANCE, APPEARANCE_DIM))).astype(np.float32),
            appearance_bank=rng.standard_normal((N_APPEARANCE_BANK, APPEARANCE_DIM), dtype=np.float32),
        )

    def __post_init__(self) -> None:
        # What expansion gathers / adds, derived once from the stored tables: each variant row is its code's
        # class row times a mean-1 log-normal gain, so a step's map is one gather and no multiply.
        sd = self.noise.image_noise
        variants = np.empty((N_CODES, N_IMAGE_VARIANTS, IMAGE_CHANNELS), dtype=np.float32)
        for v in range(N_IMAGE_VARIANTS):  # one variant at a time keeps the float temporaries small
            gain = np.exp(sd * self.image_bank[self.variant_rows[:, v]] - np.float32(sd * sd / 2))
            np.multiply(self.class_table, gain, out=variants[:, v])
        object.__setattr__(self, "_variants", variants.reshape(N_CODES * N_IMAGE_VARIANTS, IMAGE_CHANNELS))
        # A pattern as row offsets into the variant table, so a state's rows are ``codes * V + pattern``.
        object.__setattr__(self, "_patterns", self.variant_patterns.astype(np.intp))
        object.__setattr__(self, "_app_noise", (self.noise.appearance_noise * self.appearance_bank).astype(np.float32))

    # ---- image feature -------------------------------------------------------------------------------------

    @property
    def variant_table(self) -> np.ndarray:
        """(N_CODES * N_IMAGE_VARIANTS, 512) float32: every cell feature a map can hold (read-only view)."""
        view = self._variants.view()
        view.flags.writeable = False
        return view

    def cell_rows(self, view_codes: np.ndarray, state_ids: np.ndarray | tuple[int],
                  salt: int | np.ndarray = 0) -> np.ndarray:
        """(B, 49) rows of :attr:`variant_table` that make the maps of states with view codes (B, 49).

        A map is ``variant_table[rows]``, cell-major: the factored form in which the vector env can hand maps to a
        model that only applies linear maps to them (issue #12), and what :meth:`expand_resnet` gathers. Codes are
        not checked here (the hot path): a code past the vocabulary gives rows past the table's end.
        """
        codes = np.asarray(view_codes)
        if isinstance(salt, int) and type(state_ids) is tuple and len(state_ids) == 1:
            ids = state_ids  # the single env's step (CompactStore passes a 1-tuple): no index array to build
        else:
            ids = np.asarray(state_ids).reshape(-1)
        n = len(ids)
        if codes.shape != (n, N_CELLS):
            raise ValueError(f"expand_resnet: view_codes must be (B, 49) for B = {n} state ids, got {codes.shape}")
        if n == 1 and isinstance(salt, (int, np.integer)):  # Python integers beat numpy's per-call overhead
            pattern = self._patterns[mix_int(salt, ids[0]) % N_VARIANT_PATTERNS]
            return (codes[0] * np.intp(N_IMAGE_VARIANTS) + pattern)[None]
        salts = np.broadcast_to(np.asarray(salt, dtype=np.int64), ids.shape)
        which = (mix(salts, ids.astype(np.int64)) % np.uint64(N_VARIANT_PATTERNS)).astype(np.intp)
        return codes * np.intp(N_IMAGE_VARIANTS) + self._patterns[which]

    def expand_resnet(self, view_codes: np.ndarray, state_ids: np.ndarray | tuple[int],
                      salt: int | np.ndarray = 0) -> np.ndarray:
        """(B, 512, 7, 7) float32 image features of states with view codes (B, 49); ids pick the noise.

        ``salt`` is one scene's salt or one per state (B,), so states of many scenes expand in one call (the
        vector env's step). The result is a view in cell-major memory order (what the gather produces);
        ``np.ascontiguousarray`` it where a C-ordered copy is needed (that copy costs more than the gather).
        """
        rows = self.cell_rows(view_codes, state_ids, salt)
        n = len(rows)
        try:
            x = self._variants.take(rows, axis=0)  # (B, 49, 512)
        except IndexError:  # a code >= N_CODES lands past the table's end
            raise ValueError(f"expand_resnet: view code {int(np.max(view_codes))} outside the vocabulary "
                             f"(< {N_CODES})") from None
        return x.transpose(0, 2, 1).reshape(n, IMAGE_CHANNELS, GRID, GRID)

    # ---- detection appearance ------------------------------------------------------------------------------

    def appearance(self, labels: np.ndarray, instances: np.ndarray, state_ids: np.ndarray | int,
                   salt: int = 0) -> np.ndarray:
        """(N, 256) float32 appearance vectors of detections (labels 1..22; a state id per detection, or one)."""
        labels = np.asarray(labels).reshape(-1)
        inst = np.asarray(instances).reshape(-1)
        if len(labels) <= 16:  # a state's few detections: Python integers beat numpy's per-call overhead
            ids = np.broadcast_to(np.asarray(state_ids), labels.shape).tolist()
            return self._appearance_few(labels.tolist(), inst.tolist(), ids, salt)
        labels = labels.astype(np.int64)
        inst = inst.astype(np.int64)
        if labels.min() < 1 or labels.max() > NUM_CLASSES:
            raise ValueError(f"appearance: labels must be 1..{NUM_CLASSES}, got {labels.min()}..{labels.max()}")
        ids = np.broadcast_to(np.asarray(state_ids, dtype=np.int64), labels.shape)
        h = mix(np.int64(salt), ids, labels, inst)
        rows = (h % np.uint64(N_APPEARANCE_BANK)).astype(np.int64)
        slots = np.where(inst < 0, (h >> np.uint64(20)) % np.uint64(N_INSTANCE), inst % N_INSTANCE).astype(np.int64)
        out = self.class_proto[labels - 1]
        fp = inst < 0
        if fp.any():
            out[fp] *= FP_CLASS_WEIGHT
        out += self.instance_table[slots]
        out += self._app_noise[rows]
        return out

    def _appearance_few(self, labels: list[int], inst: list[int], ids: list[int], salt: int,
                        out: np.ndarray | None = None) -> np.ndarray:
        """``appearance`` for a handful of detections, the same numbers as the vectorised path, row by row.

        Writes into ``out`` (k, >= 256) when given (the caller's rows), so nothing is gathered twice.
        """
        if labels and (min(labels) < 1 or max(labels) > NUM_CLASSES):
            raise ValueError(f"appearance: labels must be 1..{NUM_CLASSES}, got {min(labels)}..{max(labels)}")
        if out is None:
            out = np.empty((len(labels), APPEARANCE_DIM), dtype=np.float32)
        for k, (lab, c, sid) in enumerate(zip(labels, inst, ids)):
            h = mix_int(salt, sid, lab, c)
            dst = out[k, :APPEARANCE_DIM]
            if c < 0:
                np.multiply(self.class_proto[lab - 1], FP_CLASS_WEIGHT, out=dst)
                dst += self.instance_table[(h >> 20) % N_INSTANCE]
            else:
                np.add(self.class_proto[lab - 1], self.instance_table[c % N_INSTANCE], out=dst)
            dst += self._app_noise[h % N_APPEARANCE_BANK]
        return out

    def expand_detr(self, labels: np.ndarray, scores: np.ndarray, boxes: np.ndarray, instances: np.ndarray,
                    state_id: int, salt: int = 0) -> np.ndarray:
        """(N, 264) float32 rows of one state in the field's DETR layout.

        Columns 0–255 appearance, 256 score, 257 label (1..22), 258–259 zero, 260–263 box x1, y1, x2, y2 (px).
        """
        labels = np.asarray(labels).reshape(-1)
        out = np.zeros((len(labels), DETR_DIM), dtype=np.float32)
        if len(labels) == 0:
            return out
        if len(labels) <= 16:
            self._appearance_few(labels.tolist(), np.asarray(instances).reshape(-1).tolist(),
                                 [int(state_id)] * len(labels), salt, out=out)
        else:
            out[:, :APPEARANCE_DIM] = self.appearance(labels, instances, state_id, salt)
        out[:, DETR_SCORE_COL] = np.asarray(scores).reshape(-1)
        out[:, DETR_LABEL_COL] = labels
        out[:, DETR_BOX_COLS] = np.asarray(boxes).reshape(-1, 4)
        return out

    def object_matrix(self, offsets: np.ndarray, labels: np.ndarray, scores: np.ndarray, boxes: np.ndarray,
                      instances: np.ndarray, state_ids: np.ndarray, salt: int = 0) -> np.ndarray:
        """(B, 22, 261) float32: per state and class, the best-scoring detection (appearance, box / 300, score).

        ``offsets`` (B + 1,) slice the detection arrays into the B states ``state_ids``; rows without a detection
        of their class are zero. Ties in score go to the earlier detection.
        """
        offsets = np.asarray(offsets).reshape(-1)
        ids = np.asarray(state_ids).reshape(-1)
        n_b = len(offsets) - 1
        if len(ids) != n_b:
            raise ValueError(f"object_matrix: {n_b} states in offsets but {len(ids)} state ids")
        out = np.zeros((n_b, NUM_CLASSES, DETECTION_ROW_DIM), dtype=np.float32)
        d0, d1 = int(offsets[0]), int(offsets[-1])
        if d1 == d0:
            return out
        labels = np.asarray(labels)[d0:d1]
        scores = np.asarray(scores)[d0:d1]
        if n_b == 1 and d1 - d0 <= 16:  # one state (the env's step): a dict beats a sort
            top: dict[int, int] = {}
            sc_list = scores.tolist()
            for k, lab in enumerate(labels.tolist()):
                if lab not in top or sc_list[k] > sc_list[top[lab]]:
                    top[lab] = k
            inst = np.asarray(instances)[d0:d1].tolist()
            box = np.asarray(boxes)[d0:d1] * np.float32(1.0 / FRAME_SIZE)
            sid = int(ids[0])
            for lab, k in top.items():
                row = out[0, lab - 1]
                self._appearance_few([lab], [inst[k]], [sid], salt, out=row[None])
                row[BOX_COLUMNS] = box[k]
                row[CONFIDENCE_COLUMN] = sc_list[k]
            return out
        else:
            state = np.repeat(np.arange(n_b), np.diff(offsets))
            order = np.lexsort((np.arange(len(scores)), -scores, labels, state))
            key = state[order] * (NUM_CLASSES + 1) + labels[order]
            first = np.ones(len(order), dtype=bool)
            first[1:] = key[1:] != key[:-1]
            best = order[first]
            b = state[best]
        lab = labels[best].astype(np.int64)
        inst = np.asarray(instances)[d0:d1][best]
        row = out[b, lab - 1]
        row[:, :APPEARANCE_DIM] = self.appearance(lab, inst, ids[b], salt)
        row[:, BOX_COLUMNS] = np.asarray(boxes)[d0:d1][best] * (1.0 / FRAME_SIZE)
        row[:, CONFIDENCE_COLUMN] = scores[best]
        out[b, lab - 1] = row
        return out

    # ---- verification --------------------------------------------------------------------------------------

    def differences_from_seed(self) -> list[str]:
        """What in these tables is not what ``create(seed, noise)`` makes, one line per table; [] when they are.

        The tables are a function of the stored seed and noise model, so a file whose values were damaged or
        replaced (NaN, random numbers) is found by rebuilding it. Integer tables must match exactly; float tables
        to within a few float32 ulps, since ``exp`` may round differently on another CPU.
        """
        fresh = FeatureTables.create(self.seed, self.noise)
        out = []
        for name, (_, dtype) in _SHAPES.items():
            mine, want = getattr(self, name), getattr(fresh, name)
            if np.issubdtype(dtype, np.floating):
                bad = ~np.isclose(mine, want, rtol=1e-5, atol=1e-6) | ~np.isfinite(mine)
            else:
                bad = mine != want
            n = int(np.count_nonzero(bad))
            if n:
                out.append(f"{name}: {n} of {mine.size} values differ from the tables rebuilt from seed {self.seed}")
        return out

    # ---- storage -------------------------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write all tables to one HDF5 file, atomically."""
        with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
            f.attrs["format_version"] = FORMAT_VERSION
            f.attrs["seed"] = self.seed
            f.attrs["noise"] = json.dumps(self.noise.to_dict())
            f.attrs["surface_classes"] = json.dumps(list(SURFACE_CLASSES))
            f.attrs["n_depth_bins"] = N_DEPTH_BINS
            for name in _SHAPES:
                f.create_dataset(name, data=getattr(self, name))

    @classmethod
    def load(cls, path: str | Path) -> "FeatureTables":
        """Read tables written by ``save``; a clear error names the file and the bad or missing key."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no feature tables file")
        try:
            f = h5py.File(path, "r")
        except OSError as e:
            raise ValueError(f"{path}: not a readable HDF5 file ({e})") from None
        with f:
            for key in ("format_version", "seed", "noise", "surface_classes", "n_depth_bins"):
                if key not in f.attrs:
                    raise ValueError(f"{path}: missing attribute {key!r}")
            if int(f.attrs["format_version"]) != FORMAT_VERSION:
                raise ValueError(f"{path}: feature tables format {int(f.attrs['format_version'])}, "
                                 f"this mtnav reads {FORMAT_VERSION}")
            vocab = json.loads(f.attrs["surface_classes"])
            if vocab != list(SURFACE_CLASSES[:len(vocab)]) or int(f.attrs["n_depth_bins"]) != N_DEPTH_BINS:
                raise ValueError(f"{path}: its surface vocabulary or depth bins differ from this mtnav's")
            noise = NoiseModel.from_dict(json.loads(f.attrs["noise"]), where=f"{path}: attribute 'noise'")
            seed = int(f.attrs["seed"])
            arrays = {}
            for name, (shape, dtype) in _SHAPES.items():
                if name not in f:
                    raise ValueError(f"{path}: missing dataset {name!r}")
                a = f[name][()]
                if a.shape != shape or a.dtype != dtype:
                    raise ValueError(f"{path}: dataset {name!r} is {a.dtype}{a.shape}, want {np.dtype(dtype)}{shape}")
                if a.dtype.kind == "f" and not np.isfinite(a).all():
                    raise ValueError(f"{path}: dataset {name!r} holds {int(np.count_nonzero(~np.isfinite(a)))} "
                                     "non-finite values (a damaged file)")
                arrays[name] = a
        return cls(seed=seed, noise=noise, **arrays)
