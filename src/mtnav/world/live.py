"""The ``live`` scene source: crawl a scene with the real AI2-THOR simulator (the optional ``ai2thor`` extra).

``crawl_scene(controller, name)`` visits every state of the field's state space with the simulator and returns
what the offline writer needs: the ``Scene`` (objects from the metadata, the simulator's own reachable grid), the
poses, the MoveAhead successors, the visibility matrix and, given an extractor, the dense ResNet-18 and DETR
features of the rendered frames.

How it crawls (ai2thor 5.0 API only):

1. ``reset(scene=name)``; the reset event's ``metadata["objects"]`` become the scene's objects (nothing is moved
   during the crawl, so they stay valid).
2. ``step(action="GetReachablePositions")`` gives the cells; they are snapped to the grid and sorted by (x, z),
   and state ``(cell * 8 + rotation_index) * 2 + horizon_index`` is the field's state order (offline/keys.py).
3. For each cell, rotation (0..315 step 45) and horizon (0, 30): ``TeleportFull(position, rotation=dict(x=0, y=rot,
   z=0), horizon, standing=True)`` (5.0 requires all four). The pose it reports is checked; ``obj["visible"]`` of
   every object is that state's visibility row (so the controller must have ``visibilityDistance=1.5``, the field's
   success distance) and ``event.frame`` goes to the extractor. A cell where a teleport fails is dropped whole.
4. MoveAhead successors, by ``moves``:
   - ``"moveahead"`` (default, the faithful one): at each (cell, rotation) the real ``MoveAhead`` is stepped, with
     ``moveMagnitude`` = grid at a cardinal heading and grid * sqrt(2) at a diagonal one so that it aims at the
     diagonal cell; it succeeds when the simulator says so and the agent lands within grid / 5 of the expected
     neighbour, which must be a reachable cell. Unity's capsule sweep decides corner cutting. The camera's pitch
     does not move the body, so the result is shared by both horizons (one MoveAhead per cell and rotation).
   - ``"grid"``: no simulator call; derived from the reachable set with docs/architecture.md's rule (the target
     cell reachable, and at a diagonal one of the two side cells too), which equals ``offline.graph``'s.
   For reference, SAVN's ``ExhaustiveBFSController`` (which made the field's graphs) accepted an edge when a
   ``Teleport`` to the neighbour's position succeeded: the grid rule without the corner check.
   Rotations never fail; LookUp at horizon 0 and LookDown at 30 fail (the field's two horizons).
5. A breadth-first search from the agent's start cell over those edges keeps the cells the agent can reach (the
   field's graphs hold only states reached from the start); the others are dropped and listed in ``notes``.

Recommended controller (``make_controller`` applies it): ``gridSize=0.25, snapToGrid=False, rotateStepDegrees=45,
visibilityDistance=1.5, fieldOfView=90, width=300, height=300``, and ``platform=CloudRendering`` to render without
an X server. ``snapToGrid`` must be False: ai2thor refuses it with a 45-degree rotation step, and every pose is
teleported to exactly anyway. Use ``renderInstanceSegmentation=True`` for ``GroundTruthDetector``'s boxes.

This module has been tested only against ``mtnav.testing.standin_controller.StandInController``; it has not been run
against the Unity simulator in this project's development environment.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mtnav.constants import (
    FIELD_OF_VIEW, FRAME_SIZE, GRID_SIZE, HORIZONS, ROTATIONS, VISIBILITY_DISTANCE, room_type_of,
)
from mtnav.world.live_grid import (  # noqa: F401  (HEADING_STEP, grid_move_targets: re-exported)
    _N_HOR, _N_ROT, _PER_CELL, HEADING_STEP, _floor, _lattice, _poses, _reach, _start_cell, _successors,
    grid_move_targets,
)
from mtnav.world.scene import Scene, SceneObject

MOVES = ("moveahead", "grid")
RECOMMENDED_CONTROLLER_KWARGS: dict[str, Any] = {
    "agentMode": "default", "gridSize": GRID_SIZE, "snapToGrid": False, "rotateStepDegrees": 45,
    "visibilityDistance": VISIBILITY_DISTANCE, "fieldOfView": FIELD_OF_VIEW, "width": FRAME_SIZE,
    "height": FRAME_SIZE,
}
_ANGLE_TOL = 1.0  # degrees between a requested and a reported rotation or horizon


class FrameExtractor(Protocol):
    """What ``crawl_scene`` calls once per cell with its 16 frames (and events), e.g. ``LiveFeatureExtractor``.

    It returns ``(resnet, detr)``: a (B, 512, 7, 7) float32 array or None, and a list of B (N, 264) arrays or None.
    """

    def extract(self, frames: np.ndarray, events: Sequence[Any]) -> tuple[np.ndarray | None,
                                                                       list[np.ndarray] | None]: ...


@dataclass
class LiveCrawl:
    """Everything a crawl learnt about a scene; state ``i`` is row ``i`` of every per-state array."""

    scene: Scene
    poses: np.ndarray  # (S, 4) float32: x, z, rotation, horizon
    succ: np.ndarray  # (S, 5) int32 over mtnav.constants.ACTIONS[:5]; -1 = the move fails
    visible: np.ndarray  # (S, O) bool over scene.objects: AI2-THOR's visible flag (1.5 m)
    moves: str = "moveahead"
    resnet: np.ndarray | None = None  # (S, 512, 7, 7) float32
    detr: list[np.ndarray] | None = None  # S arrays of (N, 264) float32
    dropped_cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))  # (k, 2) x, z not kept
    notes: list[str] = field(default_factory=list)

    @property
    def object_ids(self) -> list[str]:
        return [o.object_id for o in self.scene.objects]


def make_controller(headless: bool = True, **kwargs: Any) -> Any:
    """An ``ai2thor.controller.Controller`` with the recommended settings, ``kwargs`` overriding them.

    ``headless`` renders with ``CloudRendering`` (no X server) unless ``platform`` is given. The first use
    downloads the Unity build, so it needs internet.
    """
    try:
        from ai2thor.controller import Controller
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "the 'live' scene source needs the optional ai2thor extra: pip install 'mtnav[live]' (ai2thor then "
            "downloads its Unity build on first use, which needs internet)") from None
    params = {**RECOMMENDED_CONTROLLER_KWARGS, **kwargs}
    if headless and "platform" not in params:
        from ai2thor.platform import CloudRendering
        params["platform"] = CloudRendering
    return Controller(**params)


def check_controller_settings(controller: Any, grid_size: float = GRID_SIZE) -> None:
    """Refuse a controller whose settings would make data that does not mean what the field's means."""
    params = getattr(controller, "initialization_parameters", None)
    if not isinstance(params, Mapping):
        return  # nothing to check against; the crawl still checks every pose it teleports to
    problems = []
    vd = params.get("visibilityDistance")
    if vd is not None and not math.isclose(float(vd), VISIBILITY_DISTANCE):
        problems.append(f"visibilityDistance={vd} (the field's success map uses {VISIBILITY_DISTANCE})")
    gs = params.get("gridSize")
    if gs is not None and not math.isclose(float(gs), grid_size):
        problems.append(f"gridSize={gs} but the crawl's grid_size is {grid_size}")
    fov = params.get("fieldOfView")
    if fov is not None and not math.isclose(float(fov), FIELD_OF_VIEW):
        problems.append(f"fieldOfView={fov} (the field's frames are {FIELD_OF_VIEW:g} degrees)")
    if params.get("snapToGrid"):
        problems.append("snapToGrid=True (ai2thor refuses it with 45-degree rotations; use snapToGrid=False)")
    if problems:
        raise ValueError("controller settings: " + "; ".join(problems)
                         + ". Create it with mtnav.world.live.make_controller() or fix these options")


def objects_from_metadata(objects: Sequence[Mapping], where: str = "metadata") -> list[SceneObject]:
    """``SceneObject``s of ai2thor's ``metadata["objects"]``: axis-aligned box, first parent receptacle, states."""
    return [SceneObject.from_ai2thor(d, f"{where}: objects[{i}]") for i, d in enumerate(objects)]




def crawl_scene(controller: Any, scene_name: str, extractor: FrameExtractor | None = None,
                grid_size: float = GRID_SIZE, *, moves: str = "moveahead", room_type: str | None = None,
                progress: bool = False) -> LiveCrawl:
    """Crawl ``scene_name`` with an ai2thor controller (or a stand-in) into a ``LiveCrawl`` (see the module doc).

    ``room_type`` defaults to the one the scene's name implies (``FloorPlan212`` -> living_room); pass it for
    other scenes. ``progress`` shows a bar over the cells. Dense features are held in memory until returned:
    about 100 KB of ResNet-18 map per state, so 160 MB for a median iTHOR scene (~100 cells, 1,600 states).
    """
    if moves not in MOVES:
        raise ValueError(f"moves must be one of {MOVES}, got {moves!r}")
    if extractor is not None and not callable(getattr(extractor, "extract", None)):
        raise TypeError(f"extractor must have an extract(frames, events) method (e.g. mtnav.perception.extractors."
                        f"LiveFeatureExtractor), got {type(extractor).__name__}")
    if room_type is None:
        try:
            room_type = room_type_of(scene_name)
        except ValueError:
            raise ValueError(f"cannot tell the room type of scene {scene_name!r} from its name; pass room_type="
                             ) from None
    check_controller_settings(controller, grid_size)
    where = f"live crawl of {scene_name}"

    event = controller.reset(scene=scene_name)
    if not event.metadata.get("lastActionSuccess", True):
        raise RuntimeError(f"{where}: reset failed: {event.metadata.get('errorMessage', '')}")
    objects = objects_from_metadata(event.metadata["objects"], f"{where}: reset metadata")
    obj_index = {o.object_id: i for i, o in enumerate(objects)}
    start_xz = _xz(event.metadata["agent"]["position"])

    ev = controller.step(action="GetReachablePositions")
    positions = ev.metadata.get("actionReturn")
    if not ev.metadata.get("lastActionSuccess", False) or not positions:
        raise RuntimeError(f"{where}: GetReachablePositions gave no positions: {ev.metadata.get('errorMessage', '')}")
    ij, ys = _lattice(positions, grid_size)
    n = len(ij)
    lookup = {c: k for k, c in enumerate(map(tuple, ij.tolist()))}

    visible = np.zeros((n * _PER_CELL, len(objects)), dtype=bool)
    targets = np.full((n, _N_ROT), -1, dtype=np.int64)
    good = np.ones(n, dtype=bool)
    resnet: np.ndarray | None = None
    detr: list[np.ndarray] | None = None
    notes: list[str] = []
    unknown_ids: set[str] = set()
    off_target = 0
    checked_frame = extractor is None

    cells: Any = range(n)
    if progress:
        from tqdm import tqdm
        cells = tqdm(cells, desc=scene_name, unit="cell")
    for c in cells:
        x, z = (float(v) for v in ij[c] * grid_size)
        frames, events = [], []
        for r, rot in enumerate(ROTATIONS):
            for h, hor in enumerate(HORIZONS):
                ev = controller.step(action="TeleportFull", position={"x": x, "y": float(ys[c]), "z": z},
                                     rotation={"x": 0, "y": rot, "z": 0}, horizon=hor, standing=True)
                if not _at_pose(ev.metadata, x, z, rot, hor, grid_size):
                    good[c] = False
                    msg = ev.metadata.get("errorMessage") or "the agent is not at the requested pose"
                    notes.append(f"cell ({x:.2f}, {z:.2f}) dropped: TeleportFull to rotation {rot}, horizon {hor} "
                                 f"failed ({msg})")
                    break
                s = (c * _N_ROT + r) * _N_HOR + h
                for o in ev.metadata["objects"]:
                    if o.get("visible"):
                        k = obj_index.get(o["objectId"])
                        if k is None:
                            unknown_ids.add(o["objectId"])
                        else:
                            visible[s, k] = True
                if extractor is not None:
                    if not checked_frame:
                        _check_frame(ev.frame, where)
                        checked_frame = True
                    frames.append(ev.frame)
                    events.append(ev)
            if not good[c]:
                break
            if moves == "moveahead":
                t, landed_off = _move_ahead(controller, ij[c], rot, grid_size, lookup)
                targets[c, r] = t
                off_target += landed_off
        if good[c] and extractor is not None:
            res, det = extractor.extract(np.stack(frames), events)
            for what, got in (("ResNet maps", res), ("DETR arrays", det)):
                if got is not None and len(got) != _PER_CELL:
                    raise ValueError(f"{where}: the extractor returned {len(got)} {what} for {_PER_CELL} frames")
            if res is not None:
                if resnet is None:
                    resnet = np.zeros((n * _PER_CELL, *np.shape(res)[1:]), dtype=np.float32)
                resnet[c * _PER_CELL:(c + 1) * _PER_CELL] = res
            if det is not None:
                if detr is None:
                    detr = [np.zeros((0, 264), dtype=np.float32)] * (n * _PER_CELL)
                detr[c * _PER_CELL:(c + 1) * _PER_CELL] = [np.asarray(d, dtype=np.float32) for d in det]
    if off_target:
        notes.append(f"{off_target} MoveAhead(s) succeeded but landed away from the neighbouring cell; "
                     "counted as failed")
    if unknown_ids:
        notes.append(f"{len(unknown_ids)} visible objectId(s) not in the reset metadata were ignored: "
                     f"{sorted(unknown_ids)[:5]}")
    if moves == "grid":
        targets = grid_move_targets(ij, good)

    # Only cells whose every pose teleported, and that the agent can reach from its start, are kept.
    targets = np.where((targets >= 0) & good[np.maximum(targets, 0)], targets, -1)
    if not good.any():
        raise RuntimeError(f"{where}: TeleportFull failed at every reachable position: {notes[:3]}")
    start = _start_cell(start_xz, ij, good, grid_size)
    reached = _reach(start, targets, good)
    for c in np.nonzero(good & ~reached)[0]:
        notes.append(f"cell ({ij[c][0] * grid_size:.2f}, {ij[c][1] * grid_size:.2f}) dropped: not reachable from "
                     "the start with MoveAhead")
    keep = np.nonzero(reached)[0]
    succ_full = _successors(targets)
    old_states = (keep[:, None] * _PER_CELL + np.arange(_PER_CELL)).ravel()
    state_map = np.full(n * _PER_CELL, -1, dtype=np.int64)
    state_map[old_states] = np.arange(len(old_states))
    sub = succ_full[old_states]
    succ = np.where(sub >= 0, state_map[np.maximum(sub, 0)], -1).astype(np.int32)

    kept_xz = ij[keep].astype(np.float64) * grid_size
    scene = Scene(
        name=scene_name, room_type=room_type, floor=_floor(objects, kept_xz), objects=objects,
        reachable=kept_xz, reachable_source="simulator", agent_y=float(np.median(ys[keep])), source="live",
    )
    return LiveCrawl(
        scene=scene, poses=_poses(kept_xz), succ=succ, visible=visible[old_states], moves=moves,
        resnet=None if resnet is None else resnet[old_states],
        detr=None if detr is None else [detr[s] for s in old_states],
        dropped_cells=ij[np.setdiff1d(np.arange(n), keep)].astype(np.float64) * grid_size, notes=notes,
    )


def _xz(p: Mapping) -> tuple[float, float]:
    return float(p["x"]), float(p["z"])




def _at_pose(meta: Mapping, x: float, z: float, rot: float, hor: float, grid_size: float) -> bool:
    """Whether an event reports success and the agent at the requested pose (ai2thor's rounding allowed)."""
    if not meta.get("lastActionSuccess", False):
        return False
    agent = meta["agent"]
    px, pz = _xz(agent["position"])
    drot = (float(agent["rotation"]["y"]) - rot + 180.0) % 360.0 - 180.0
    return (abs(px - x) < grid_size / 5 and abs(pz - z) < grid_size / 5 and abs(drot) < _ANGLE_TOL
            and abs(float(agent["cameraHorizon"]) - hor) < _ANGLE_TOL)


def _move_ahead(controller: Any, cell: np.ndarray, rot: int, grid_size: float,
                lookup: Mapping[tuple[int, int], int]) -> tuple[int, int]:
    """(target cell or -1, 1 if the simulator moved the agent somewhere other than the neighbouring cell)."""
    di, dj = HEADING_STEP[rot]
    magnitude = grid_size * (math.sqrt(2.0) if di and dj else 1.0)
    ev = controller.step(action="MoveAhead", moveMagnitude=magnitude)
    if not ev.metadata.get("lastActionSuccess", False):
        return -1, 0
    px, pz = _xz(ev.metadata["agent"]["position"])
    ti, tj = int(cell[0]) + di, int(cell[1]) + dj
    if abs(px - ti * grid_size) >= grid_size / 5 or abs(pz - tj * grid_size) >= grid_size / 5:
        return -1, 1
    return lookup.get((ti, tj), -1), 0


def _check_frame(frame: Any, where: str) -> None:
    shape = np.shape(frame)
    if shape != (FRAME_SIZE, FRAME_SIZE, 3):
        raise ValueError(f"{where}: frames are {shape}, the field's features are of {FRAME_SIZE}x{FRAME_SIZE} RGB "
                         f"frames; create the controller with width={FRAME_SIZE}, height={FRAME_SIZE}")

__all__ = ["crawl_scene", "make_controller", "check_controller_settings", "objects_from_metadata",
           "grid_move_targets", "LiveCrawl", "FrameExtractor", "MOVES", "RECOMMENDED_CONTROLLER_KWARGS",
           "HEADING_STEP"]
