"""``perceive``: everything the agent would have seen in each state of a scene, computed from geometry."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtnav.perception.detections import detect
from mtnav.perception.geometry import build_geometry
from mtnav.perception.hashing import pose_keys, stable_seed
from mtnav.perception.noise import NoiseModel
from mtnav.perception.view import view_codes
from mtnav.perception.visibility import clear_sight, needed_pairs, state_sight, unique_cells
from mtnav.world.scene import Scene


@dataclass(frozen=True, eq=False)
class Perception:
    """Perception of S states of a scene with O objects (docs/architecture.md, "Perception output")."""

    visible: np.ndarray  # (S, O) bool: the success map (in view, unoccluded, in range, not shut away)
    view_codes: np.ndarray  # (S, 49) uint16: surface_class * N_DEPTH_BINS + depth_bin per 7×7 cell
    det_offsets: np.ndarray  # (S + 1,) int64: CSR offsets into the detection arrays
    det_label: np.ndarray  # (D,) uint8: 1..22
    det_score: np.ndarray  # (D,) float32 in (0, 1]
    det_box: np.ndarray  # (D, 4) float32: x1, y1, x2, y2 in pixels of the 300×300 frame
    det_instance: np.ndarray  # (D,) int32: index into scene.objects, -1 for a false positive


def perceive(scene: Scene, poses: np.ndarray, noise: NoiseModel, seed: int, visibility: str = "capsule") -> Perception:
    """Perceive the states ``poses`` (S, 4: x, z, rotation, horizon) of ``scene``; ``visibility`` is the range rule
    of the success map (:mod:`mtnav.perception.visibility`).

    Deterministic: the same (scene, pose, noise, seed) always gives the same result, and a state's result does not
    depend on the other poses computed with it as long as their cells are in ``scene.reachable`` (the poses' cells
    count as reachable too, for carving boxes and for the interior, so poses off the grid would change those).
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] != 4:
        raise ValueError(f"perceive({scene.name!r}): poses must be (S, 4) x, z, rotation, horizon; got {poses.shape}")
    if not np.isfinite(poses).all():
        raise ValueError(f"perceive({scene.name!r}): poses contain NaN or infinite values")
    if len(poses) == 0:
        raise ValueError(f"perceive({scene.name!r}): no poses to perceive")
    geom = build_geometry(scene, poses[:, :2])
    cells, cell_index = unique_cells(poses)
    isovist = geom.interior.isovist(cells)
    clear = clear_sight(geom, cells, isovist, needed_pairs(geom, cells, visibility))
    sight = state_sight(geom, poses, cells, cell_index, clear, visibility)
    codes = view_codes(geom, poses, cells, cell_index, isovist)
    dets = detect(geom, poses, cells, cell_index, sight, noise, stable_seed("detections", int(seed), scene.name),
                  pose_keys(poses))
    return Perception(visible=sight.visible, view_codes=codes, det_offsets=dets.offsets, det_label=dets.label,
                      det_score=dets.score, det_box=dets.box, det_instance=dets.instance)
