"""Small hand-made scenes for the offline tests (no tests here; imported by the test_offline_* files).

Visibility uses a rule of its own (within 1.5 m and inside the 90° horizontal field of view), independent of
the perception layer, so that the offline format is tested on its own.
"""

from __future__ import annotations

import numpy as np

from mtnav.constants import CLASS_INDEX
from mtnav.offline.compact import CompactFeatures
from mtnav.offline.graph import build_state_space
from mtnav.offline.scene_data import SceneData
from mtnav.perception.features import FeatureTables
from mtnav.perception.noise import NoiseModel
from mtnav.perception.vocabulary import N_CODES

# A 3x3 block of cells with the centre-right one missing, and one detached cell (reachable only from itself).
CELLS_3X3 = np.array([(x, z) for x in (0.0, 0.25, 0.5) for z in (0.0, 0.25, 0.5) if (x, z) != (0.5, 0.25)]
                     + [(2.0, 2.0)])
OBJECTS_3X3 = [  # (objectId, x, z)
    ("Fridge|+00.90|+00.00|+00.25", 0.90, 0.25),
    ("Mug|+00.25|+00.90|+00.90", 0.25, 0.90),  # not a target class
    ("Pot|-00.40|+00.90|+00.00", -0.40, 0.00),
    ("Pot|+02.00|+00.90|+02.60", 2.00, 2.60),  # only the detached cell sees it
]


def visible_rule(poses: np.ndarray, objects: list[tuple[str, float, float]]) -> np.ndarray:
    """(S, O) bool: the object is within 1.5 m and within 45° of the heading (0° = +z, 90° = +x)."""
    pos = np.array([(x, z) for _, x, z in objects], dtype=np.float64).reshape(-1, 2)
    d = pos[None] - poses[:, None, :2].astype(np.float64)
    dist = np.hypot(d[..., 0], d[..., 1])
    bearing = np.degrees(np.arctan2(d[..., 0], d[..., 1]))
    off = np.abs((bearing - poses[:, None, 2] + 180) % 360 - 180)
    return (dist <= 1.5) & (off <= 45.0)


def small_scene(name: str = "FloorPlan1", cells: np.ndarray = CELLS_3X3,
                objects: list[tuple[str, float, float]] = OBJECTS_3X3) -> SceneData:
    space = build_state_space(cells)
    vis = visible_rule(space.poses, objects)
    return SceneData.from_space(name, space, [o for o, _, _ in objects], vis)


def compact_for(scene: SceneData, seed: int = 0) -> CompactFeatures:
    """Random view codes, one detection per visible target instance and a false positive in every 3rd state."""
    rng = np.random.default_rng(seed)
    n = scene.num_states
    labels, scores, boxes, inst, counts = [], [], [], [], []
    for s in range(n):
        k = 0
        for j in np.flatnonzero(scene.object_visible[s]).tolist():
            if scene.object_class[j] >= 0:
                labels.append(int(scene.object_class[j]) + 1)
                inst.append(j)
                k += 1
        if s % 3 == 0:
            labels.append(int(rng.integers(1, 23)))
            inst.append(-1)
            k += 1
        counts.append(k)
    d = len(labels)
    scores = rng.uniform(0.05, 1.0, d).astype(np.float32)
    lo = rng.uniform(0, 200, (d, 2))
    boxes = np.concatenate([lo, lo + rng.uniform(5, 100, (d, 2))], axis=1).astype(np.float32)
    return CompactFeatures(
        view_codes=rng.integers(0, N_CODES, (n, 49)), det_offsets=np.concatenate([[0], np.cumsum(counts)]),
        det_label=labels, det_score=scores, det_box=boxes, det_instance=inst, object_ids=scene.object_ids)


def tables(seed: int = 3) -> FeatureTables:
    return FeatureTables.create(seed, NoiseModel())


def fridge() -> int:
    return CLASS_INDEX["Fridge"]
