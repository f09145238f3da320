"""A stand-in for AI2-THOR's ``Controller`` that answers from a ``Scene``, to test and demo the ``live`` source.

``mtnav.world.live.crawl_scene(StandInController(scene), name)`` runs the live crawler without the simulator, so
an extractor or a change to the crawler can be tried anywhere.

The Unity simulator cannot run everywhere (it downloads a build and needs a GPU or X server), so the crawler in
``mtnav.world.live`` is exercised against this class. It speaks the subset of the ai2thor 5.0 API the crawler
uses, with the same names and argument conventions: ``reset(scene=...)``, ``step(action=..., **args)`` returning an
event with ``.metadata`` (``objects``, ``agent``, ``lastActionSuccess``, ``actionReturn``, ``errorMessage``),
``.frame`` (H x W x 3 uint8 RGB) and ``.instance_detections2D``; ``initialization_parameters``, ``last_event``,
``stop()``.

Its world is deliberately simple and says so:

- Positions are the scene's reachable cells only: ``TeleportFull``/``Teleport`` succeed exactly on a reachable cell;
  ``MoveAhead`` must land on a lattice cell (pass ``moveMagnitude = gridSize * sqrt(2)`` at a diagonal heading) and
  succeeds when that cell is reachable and, at a diagonal, one of the two side cells is too (docs/architecture.md).
- An object is ``visible`` when its box centre is at most ``visibilityDistance`` from the camera, projects inside the
  frame of a pinhole camera with the configured field of view at the agent's heading and horizon, and its parent
  receptacle is not a closed openable one. There is no occlusion.
- The camera sits ``camera_height`` above the agent's y (0.675 m, ai2thor's documented ``cameraY``).
- Frames are synthetic: a sky/floor split at the horizon line, the sky's colour set by the heading, and each
  visible object's projected box filled with a colour of its type. ``instance_detections2D`` holds those boxes.
"""

from __future__ import annotations

import math
import zlib
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from mtnav.constants import FIELD_OF_VIEW, FRAME_SIZE, GRID_SIZE, ROTATION_STEP, VISIBILITY_DISTANCE
from mtnav.world.scene import Scene

CAMERA_HEIGHT = 0.675  # metres above the agent's position y
HORIZON_LIMITS = (-30.0, 60.0)  # ai2thor clamps the camera's pitch to this range
LOOK_STEP = 30.0
_ON_CELL = 1e-3  # metres: how close a position must be to a lattice cell centre to count as on it

DEFAULT_INIT = {
    "agentMode": "default", "gridSize": GRID_SIZE, "snapToGrid": False, "rotateStepDegrees": float(ROTATION_STEP),
    "visibilityDistance": VISIBILITY_DISTANCE, "fieldOfView": FIELD_OF_VIEW, "renderInstanceSegmentation": True,
}


@dataclass
class StandInEvent:
    """What ``step`` returns: the fields of ``ai2thor.server.Event`` the crawler reads."""

    metadata: dict
    frame: np.ndarray
    instance_detections2D: dict[str, np.ndarray] | None = None  # None unless renderInstanceSegmentation, as in ai2thor


def camera_basis(rotation: float, horizon: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, right, up) unit vectors of a camera at yaw ``rotation`` (0 = +z, 90 = +x), pitched down ``horizon``."""
    t, p = math.radians(rotation), math.radians(horizon)
    fwd = np.array([math.sin(t) * math.cos(p), -math.sin(p), math.cos(t) * math.cos(p)])
    right = np.array([math.cos(t), 0.0, -math.sin(t)])
    up = np.array([math.sin(t) * math.sin(p), math.cos(p), math.cos(t) * math.sin(p)])
    return fwd, right, up


def _xyz(v: Sequence[float]) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


class StandInController:
    """Answers the crawler's ai2thor calls from one or more ``Scene`` objects (see the module docstring)."""

    def __init__(self, scenes: Scene | Sequence[Scene], *, width: int = FRAME_SIZE, height: int = FRAME_SIZE,
                 camera_height: float = CAMERA_HEIGHT, start: tuple[float, float, float] | None = None,
                 **unity_initialization_parameters: Any) -> None:
        scenes = [scenes] if isinstance(scenes, Scene) else list(scenes)
        if not scenes:
            raise ValueError("StandInController needs at least one scene")
        self.scenes = {s.name: s for s in scenes}
        self.width, self.height = int(width), int(height)
        self.camera_height = camera_height
        self.start = start  # (x, z, rotation) at reset; default the first reachable cell facing +z
        self.initialization_parameters = {**DEFAULT_INIT, **unity_initialization_parameters}
        self.calls: Counter[str] = Counter()  # actions stepped, so tests can count the crawler's simulator calls
        self.last_event: StandInEvent | None = None
        self._scene: Scene | None = None
        self._pos = np.zeros(3)
        self._rot = 0.0
        self._hor = 0.0
        self.reset(scenes[0].name)

    # --- the ai2thor surface ---------------------------------------------------------------------------------

    def reset(self, scene: str | None = None, **init_params: Any) -> StandInEvent:
        name = scene if scene is not None else (self._scene.name if self._scene else next(iter(self.scenes)))
        if name not in self.scenes:
            raise ValueError(f"Scene {name!r} not contained in build; the stand-in has {sorted(self.scenes)}")
        self.initialization_parameters.update(init_params)
        self._scene = self.scenes[name]
        cells = self._cells()
        if self.start is not None:
            x, z, rot = self.start
        elif len(cells):
            (x, z), rot = cells[0], 0.0
        else:
            x, z, rot = 0.0, 0.0, 0.0
        self._pos = np.array([x, self._scene.agent_y, z], dtype=np.float64)
        self._rot, self._hor = float(rot) % 360, 0.0
        return self._event("Initialize", True)

    def step(self, action: str | dict | None = None, **kwargs: Any) -> StandInEvent:
        if isinstance(action, dict):
            kwargs = {**action, **kwargs}
            action = kwargs.pop("action", None)
        if not isinstance(action, str):
            raise ValueError(f"step needs an action name, got {action!r}")
        handler = getattr(self, f"_do_{action}", None)
        if handler is None:
            raise ValueError(f"Invalid action: {action}")
        self.calls[action] += 1
        return handler(**kwargs)

    def stop(self) -> None:
        self.last_event = None

    # --- actions ---------------------------------------------------------------------------------------------

    def _do_Pass(self) -> StandInEvent:
        return self._event("Pass", True)

    def _do_GetReachablePositions(self) -> StandInEvent:
        y = self._scene.agent_y
        ret = [{"x": float(x), "y": y, "z": float(z)} for x, z in self._cells()]
        return self._event("GetReachablePositions", True, action_return=ret)

    def _do_TeleportFull(self, position: dict | None = None, rotation: Any = None, horizon: float | None = None,
                         standing: bool | None = None, forceAction: bool = False) -> StandInEvent:
        missing = [n for n, v in (("position", position), ("rotation", rotation), ("horizon", horizon),
                                  ("standing", standing)) if v is None]
        if missing:
            raise ValueError(f"TeleportFull: missing required argument(s) {missing}")
        return self._teleport("TeleportFull", position, rotation, horizon, standing)

    def _do_Teleport(self, position: dict | None = None, rotation: Any = None, horizon: float | None = None,
                     standing: bool | None = None, forceAction: bool = False) -> StandInEvent:
        return self._teleport("Teleport", position, rotation, horizon, standing)

    def _do_MoveAhead(self, moveMagnitude: float | None = None) -> StandInEvent:
        grid = float(self.initialization_parameters["gridSize"])
        mag = grid if moveMagnitude is None else float(moveMagnitude)
        t = math.radians(self._rot)
        target = self._pos[[0, 2]] + mag * np.array([math.sin(t), math.cos(t)])
        ij = np.rint(target / grid)
        if np.abs(ij * grid - target).max() > _ON_CELL:
            raise ValueError(f"MoveAhead: the stand-in models lattice moves only; {mag:.4f} m at heading "
                             f"{self._rot:g} lands off the {grid} m lattice (use gridSize * sqrt(2) on diagonals)")
        here = np.rint(self._pos[[0, 2]] / grid)
        d = ij - here
        ok = self._reachable(ij)
        if ok and d[0] != 0 and d[1] != 0:
            ok = self._reachable(here + [d[0], 0]) or self._reachable(here + [0, d[1]])
        if ok:
            self._pos[[0, 2]] = ij * grid
            return self._event("MoveAhead", True)
        return self._event("MoveAhead", False, error="blocked: the cell ahead is not reachable")

    def _do_RotateLeft(self, degrees: float | None = None) -> StandInEvent:
        self._rot = (self._rot - self._degrees(degrees)) % 360
        return self._event("RotateLeft", True)

    def _do_RotateRight(self, degrees: float | None = None) -> StandInEvent:
        self._rot = (self._rot + self._degrees(degrees)) % 360
        return self._event("RotateRight", True)

    def _do_LookUp(self, degrees: float = LOOK_STEP) -> StandInEvent:
        return self._look("LookUp", self._hor - float(degrees))

    def _do_LookDown(self, degrees: float = LOOK_STEP) -> StandInEvent:
        return self._look("LookDown", self._hor + float(degrees))

    # --- helpers ---------------------------------------------------------------------------------------------

    def _cells(self) -> np.ndarray:
        r = self._scene.reachable
        return np.zeros((0, 2)) if r is None else np.asarray(r, dtype=np.float64).reshape(-1, 2)

    def _reachable(self, ij: np.ndarray) -> bool:
        grid = float(self.initialization_parameters["gridSize"])
        cells = self._cells()
        return bool(len(cells)) and bool(np.any(np.all(np.abs(cells - np.asarray(ij) * grid) < _ON_CELL, axis=1)))

    def _degrees(self, degrees: float | None) -> float:
        return float(self.initialization_parameters["rotateStepDegrees"] if degrees is None else degrees)

    def _look(self, name: str, horizon: float) -> StandInEvent:
        if not HORIZON_LIMITS[0] <= horizon <= HORIZON_LIMITS[1]:
            return self._event(name, False, error=f"horizon {horizon:g} outside {HORIZON_LIMITS}")
        self._hor = horizon
        return self._event(name, True)

    def _teleport(self, name: str, position: dict | None, rotation: Any, horizon: float | None,
                  standing: bool | None) -> StandInEvent:
        if standing is False:
            return self._event(name, False, error="the stand-in models a standing agent only")
        pos = self._pos.copy()
        if position is not None:
            pos = np.array([float(position["x"]), float(position.get("y", pos[1])), float(position["z"])])
        rot = self._rot if rotation is None else float(rotation["y"] if isinstance(rotation, dict) else rotation)
        hor = self._hor if horizon is None else float(horizon)
        grid = float(self.initialization_parameters["gridSize"])
        if not self._reachable(np.rint(pos[[0, 2]] / grid)) or \
                np.abs(np.rint(pos[[0, 2]] / grid) * grid - pos[[0, 2]]).max() > _ON_CELL:
            return self._event(name, False, error=f"position ({pos[0]:.3f}, {pos[2]:.3f}) is not a reachable cell")
        if not HORIZON_LIMITS[0] <= hor <= HORIZON_LIMITS[1]:
            return self._event(name, False, error=f"horizon {hor:g} outside {HORIZON_LIMITS}")
        self._pos, self._rot, self._hor = pos, rot % 360, hor
        return self._event(name, True)

    def _camera(self) -> np.ndarray:
        return self._pos + np.array([0.0, self.camera_height, 0.0])

    def _project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel (px, py) and depth along the optical axis of world points, (n, 3) -> three (n,) arrays."""
        fwd, right, up = camera_basis(self._rot, self._hor)
        d = np.asarray(points, dtype=np.float64).reshape(-1, 3) - self._camera()
        zc, xc, yc = d @ fwd, d @ right, d @ up
        fov = float(self.initialization_parameters["fieldOfView"])
        fx = (self.width / 2) / math.tan(math.radians(fov) / 2)
        fy = (self.height / 2) / math.tan(math.radians(fov) / 2)
        with np.errstate(divide="ignore", invalid="ignore"):
            px = self.width / 2 + fx * xc / zc
            py = self.height / 2 - fy * yc / zc
        return px, py, zc

    def _visible_boxes(self) -> dict[str, np.ndarray]:
        """objectId -> (x1, y1, x2, y2) pixel box of every object visible under the stand-in's rule."""
        objs = self._scene.objects
        if not objs:
            return {}
        by_id = self._scene.object_by_id()
        centers = np.array([o.center for o in objs], dtype=np.float64)
        dist = np.linalg.norm(centers - self._camera(), axis=1)
        px, py, zc = self._project(centers)
        in_frame = (zc > 0) & (np.abs(px - self.width / 2) <= self.width / 2) & \
            (np.abs(py - self.height / 2) <= self.height / 2)
        vis_dist = float(self.initialization_parameters["visibilityDistance"])
        out = {}
        for i, o in enumerate(objs):
            parent = by_id.get(o.parent) if o.parent else None
            enclosed = parent is not None and parent.openable and not parent.is_open
            if dist[i] <= vis_dist and in_frame[i] and not enclosed:
                out[o.object_id] = self._box(o.lo, o.hi)
        return out

    def _box(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        px, py, zc = self._project(corners)
        front = zc > 1e-3
        x1, x2 = np.clip([px[front].min(), px[front].max()], 0, self.width)
        y1, y2 = np.clip([py[front].min(), py[front].max()], 0, self.height)
        return np.array([x1, y1, x2, y2], dtype=np.float32)

    def _render(self, boxes: dict[str, np.ndarray]) -> np.ndarray:
        h, w = self.height, self.width
        fy = (h / 2) / math.tan(math.radians(float(self.initialization_parameters["fieldOfView"])) / 2)
        line = int(np.clip(round(h / 2 - fy * math.tan(math.radians(self._hor))), 0, h))
        frame = np.empty((h, w, 3), dtype=np.uint8)
        hue = self._rot / 360.0
        frame[:line] = (int(80 + 150 * hue), 160, int(230 - 150 * hue))
        frame[line:] = (120, 100, 80)
        types = {o.object_id: o.object_type for o in self._scene.objects}
        for oid, (x1, y1, x2, y2) in boxes.items():
            c = zlib.crc32(types[oid].encode())
            frame[int(y1):int(math.ceil(y2)), int(x1):int(math.ceil(x2))] = (c & 255, (c >> 8) & 255, (c >> 16) & 255)
        return frame

    def _event(self, action: str, success: bool, error: str = "", action_return: Any = None) -> StandInEvent:
        boxes = self._visible_boxes()
        objects = []
        for o in self._scene.objects:
            objects.append({
                "objectId": o.object_id, "objectType": o.object_type, "name": o.object_id.split("|")[0],
                "visible": o.object_id in boxes,
                "position": _xyz(o.center),
                "axisAlignedBoundingBox": {"center": _xyz(o.center), "size": _xyz(o.size)},
                "parentReceptacles": [o.parent] if o.parent else None,
                "receptacle": o.receptacle, "openable": o.openable, "isOpen": o.is_open,
                "pickupable": o.pickupable,
                "distance": float(np.linalg.norm(np.asarray(o.center) - self._camera())),
            })
        metadata = {
            "sceneName": self._scene.name, "lastAction": action, "lastActionSuccess": success,
            "errorMessage": error, "actionReturn": action_return, "objects": objects,
            "agent": {
                "position": _xyz(self._pos),
                "rotation": {"x": 0.0, "y": float(self._rot), "z": 0.0},
                "cameraHorizon": float(self._hor), "isStanding": True,
            },
        }
        seg = bool(self.initialization_parameters.get("renderInstanceSegmentation", False))
        self.last_event = StandInEvent(metadata, self._render(boxes), boxes if seg else None)
        return self.last_event


__all__ = ["StandInController", "StandInEvent", "camera_basis", "CAMERA_HEIGHT"]
