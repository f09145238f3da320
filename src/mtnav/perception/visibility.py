"""AI2-THOR visibility from geometry: in the 90° frame, not hidden by boxes or walls, within 1.5 m.

Occlusion depends only on where the camera is, not where it looks, so it is computed once per camera position
(reachable cell) for every sample point of every object; each state then only applies its frustum. An object is
*in view* when some sample point is in the frame with a clear sight line (what a detector may report, at any
distance). Objects inside closed receptacles are never in view. Whether an object in view is *visible* (the
success map) depends on the range rule, ``visibility``:

- ``capsule`` (the default; the simulator's ``GetAllVisibleSimObjPhysics``): the object's box overlaps a capsule
  of radius ``VISIBILITY_DISTANCE`` around the agent's vertical axis (the agent's capsule collider, its top raised
  by that radius), and *any* of its sample points is in the frame with a clear ray, however far that point is;
- ``sphere`` (this project's earlier rule): some sample point in the frame with a clear ray lies within
  ``VISIBILITY_DISTANCE`` of the camera in 3-D.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mtnav.constants import AGENT_HEIGHT, AGENT_RADIUS, VISIBILITY_DISTANCE
from mtnav.perception.camera import CAMERA_OFFSET_Y, camera_basis, in_frustum, project
from mtnav.perception.geometry import SceneGeometry
from mtnav.perception.interior import WALL_MARGIN, azimuth_bin
from mtnav.perception.raycast import points_in_boxes, segment_blocked

VISIBILITY_RULES: tuple[str, ...] = ("capsule", "sphere")
_PAIR_BUDGET = 400_000  # (segment, box) pairs per numpy chunk: bounds temporaries at a few MB
_STATE_CHUNK = 256


def unique_cells(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cells (C, 2), index (S,)): the distinct (x, z) positions of poses and each pose's position index."""
    xz = np.round(np.asarray(poses, dtype=np.float64)[:, :2], 4)
    cells, index = np.unique(xz, axis=0, return_inverse=True)
    return cells, index.reshape(-1)


def camera_positions(geom: SceneGeometry, cells: np.ndarray) -> np.ndarray:
    """(C, 3) camera positions above cells."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    return np.stack([cells[:, 0], np.full(len(cells), geom.camera_y), cells[:, 1]], axis=-1)


def clear_sight(geom: SceneGeometry, cells: np.ndarray, isovist: np.ndarray,
                needed: np.ndarray | None = None) -> np.ndarray:
    """(C, P) bool: whether the sight line from the camera above each cell to each sample point is clear.

    Clear = no other solid box on the segment (exemptions in ``geom.exempt``; boxes holding the camera ignored),
    the top-down line stays within the interior up to ``WALL_MARGIN``, and the object is not shut away. Only the
    pairs in ``needed`` (C, P) are tested (default all); the others are reported not clear.
    """
    cams = camera_positions(geom, cells)
    pts = geom.points
    n_c, n_p, n_b = len(cams), len(pts), len(geom.box_lo)
    if needed is None:
        needed = np.ones((n_c, n_p), dtype=bool)
    needed = needed & ~geom.hidden[geom.point_owner][None, :]
    ci, pi = np.nonzero(needed)
    dx, dz = pts[pi, 0] - cams[ci, 0], pts[pi, 2] - cams[ci, 2]
    ok = np.hypot(dx, dz) <= isovist[ci, azimuth_bin(dx, dz)] + WALL_MARGIN
    if n_b:
        lo, hi = geom.box_lo.astype(np.float32), geom.box_hi.astype(np.float32)
        cam_in = points_in_boxes(cams.astype(np.float32), lo, hi)  # (C, B)
        chunk = max(1, _PAIR_BUDGET // n_b)
        for k0 in range(0, len(ci), chunk):
            c, p = ci[k0:k0 + chunk], pi[k0:k0 + chunk]
            blocked = segment_blocked(cams[c].astype(np.float32), pts[p].astype(np.float32), lo, hi)  # (n, B)
            blocked &= ~geom.exempt[p]
            blocked &= ~cam_in[c]
            ok[k0:k0 + chunk] &= ~blocked.any(axis=-1)
    out = np.zeros((n_c, n_p), dtype=bool)
    out[ci, pi] = ok
    return out


def capsule_span(geom: SceneGeometry) -> tuple[float, float]:
    """(bottom, top) y of the segment the simulator's visibility capsule is swept along: the centres of the agent
    collider's end spheres (height ``AGENT_HEIGHT``, radius ``AGENT_RADIUS``, centred on the body), the top one
    raised by ``VISIBILITY_DISTANCE``, as ``GetAllVisibleSimObjPhysics`` raises it."""
    body = geom.camera_y - CAMERA_OFFSET_Y
    half = AGENT_HEIGHT / 2 - AGENT_RADIUS
    return body - half, body + half + VISIBILITY_DISTANCE


def in_capsule(geom: SceneGeometry, cells: np.ndarray) -> np.ndarray:
    """(C, O) bool: whether each object's box comes within ``VISIBILITY_DISTANCE`` of the capsule's axis above
    each cell (the box-to-segment distance splits into its top-down and its vertical part)."""
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    lo, hi = geom.obj_lo, geom.obj_hi
    dx = np.maximum(np.maximum(lo[None, :, 0] - cells[:, None, 0], cells[:, None, 0] - hi[None, :, 0]), 0.0)
    dz = np.maximum(np.maximum(lo[None, :, 2] - cells[:, None, 1], cells[:, None, 1] - hi[None, :, 2]), 0.0)
    bottom, top = capsule_span(geom)
    dy = np.maximum(np.maximum(lo[:, 1] - top, bottom - hi[:, 1]), 0.0)[None, :]
    return dx * dx + dz * dz + dy * dy <= VISIBILITY_DISTANCE ** 2


def in_range(geom: SceneGeometry, cells: np.ndarray, rule: str = "capsule") -> np.ndarray:
    """(C, P) bool: the sample points whose sighting makes their object visible from each cell, by ``rule``."""
    if rule not in VISIBILITY_RULES:
        raise ValueError(f"visibility rule {rule!r}; choose one of {', '.join(VISIBILITY_RULES)}")
    if rule == "capsule":
        return in_capsule(geom, cells)[:, geom.point_owner]
    cams = camera_positions(geom, cells)
    return np.linalg.norm(geom.points[None] - cams[:, None], axis=-1) <= VISIBILITY_DISTANCE


def needed_pairs(geom: SceneGeometry, cells: np.ndarray, rule: str = "capsule") -> np.ndarray:
    """(C, P) bool: the (cell, point) pairs that can matter: in range for success, or of a target class."""
    return in_range(geom, cells, rule) | (geom.target[geom.point_owner] >= 0)[None, :]


@dataclass(frozen=True)
class StateSight:
    """Per state and object: visible (success map), in view (detectable), and the pixel box of its seen points.

    ``in_view``, ``seen_box`` and ``all_seen`` are filled for target-class objects only (what detections need).
    """

    visible: np.ndarray  # (S, O) bool
    in_view: np.ndarray  # (S, O) bool (target classes only; False for other types)
    seen_box: np.ndarray  # (S, O, 4) float32: x1, y1, x2, y2 of the clear in-frame sample points; NaN if none
    all_seen: np.ndarray  # (S, O) bool: every sample point of the (target) object is clear and in the frame


def state_sight(geom: SceneGeometry, poses: np.ndarray, cells: np.ndarray, cell_index: np.ndarray,
                clear: np.ndarray, rule: str = "capsule") -> StateSight:
    """Apply each state's frustum to the per-cell clear sight lines (states grouped by orientation); ``rule``
    decides which sightings make an object visible (see the module doc)."""
    poses = np.asarray(poses, dtype=np.float64)
    n_s, n_o = len(poses), geom.n_objects
    visible = np.zeros((n_s, n_o), dtype=bool)
    in_view = np.zeros((n_s, n_o), dtype=bool)
    all_seen = np.zeros((n_s, n_o), dtype=bool)
    seen_box = np.full((n_s, n_o, 4), np.nan, dtype=np.float32)
    if n_o == 0 or n_s == 0:
        return StateSight(visible, in_view, seen_box, all_seen)
    cams = camera_positions(geom, cells)
    rel = geom.points[None] - cams[:, None]  # (C, P, 3)
    near = in_range(geom, cells, rule)
    starts = geom.point_start[:-1]
    # Targets (detectable classes) need more than a yes/no: their own, smaller point set.
    t_obj = np.nonzero((geom.target >= 0) & ~geom.hidden)[0]
    t_pts = np.concatenate([np.arange(geom.point_start[o], geom.point_start[o + 1]) for o in t_obj] or [[]])
    t_pts = t_pts.astype(np.int64)
    t_starts = np.concatenate([[0], np.cumsum(np.diff(geom.point_start)[t_obj])[:-1]]).astype(np.int64)
    kinds, which = np.unique(np.round(poses[:, 2:4], 3), axis=0, return_inverse=True)
    which = which.reshape(-1)
    for k, (rot, hor) in enumerate(kinds):
        states_k = np.nonzero(which == k)[0]
        basis = camera_basis(rot, hor)
        for s0 in range(0, len(states_k), _STATE_CHUNK):
            states = states_k[s0:s0 + _STATE_CHUNK]
            ci = cell_index[states]
            cam = rel[ci] @ basis.T  # (s, P, 3) camera coordinates
            ok = in_frustum(cam) & clear[ci]
            visible[states] = np.logical_or.reduceat(ok & near[ci], starts, axis=1)
            if len(t_obj) == 0:
                continue
            okt = ok[:, t_pts]
            view_t = np.logical_or.reduceat(okt, t_starts, axis=1)
            in_view[states[:, None], t_obj[None, :]] = view_t
            all_seen[states[:, None], t_obj[None, :]] = np.logical_and.reduceat(okt, t_starts, axis=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                u, v = project(cam[:, t_pts])
            inf = np.inf
            box = np.stack([
                np.minimum.reduceat(np.where(okt, u, inf), t_starts, axis=1),
                np.minimum.reduceat(np.where(okt, v, inf), t_starts, axis=1),
                np.maximum.reduceat(np.where(okt, u, -inf), t_starts, axis=1),
                np.maximum.reduceat(np.where(okt, v, -inf), t_starts, axis=1),
            ], axis=-1)
            box[~view_t] = np.nan
            seen_box[states[:, None], t_obj[None, :]] = box
    return StateSight(visible, in_view, seen_box, all_seen)
