"""The default scene source: the real object layouts of the 120 iTHOR and 75 RoboTHOR scenes.

The layouts come from the metadata file that the PyPI package ``procthor`` ships
(``procthor/databases/ai2thor-object-metadata.json``: AI2-THOR 5.0's ``metadata["objects"]`` of every scene), so
a user gets the real scenes without the simulator. The file is located, not imported: ``procthor.databases``
imports ``ai2thor`` at import time, which we do not want to require.

``load_thor_scene`` takes reachable cells from a user's ``{scene: [[x, z], ...]}`` file when given (the
simulator's own grid), else reconstructs them from the geometry (``reachability.reconstruct_reachable``), and
``Scene.reachable_source`` says which. Builds go through ``grid_sources.scene_with_grid``, which adds the real
iTHOR grids of the alfworld wheel and the RoboTHOR walls.
"""

from __future__ import annotations

import importlib.util
import json
from functools import lru_cache
from pathlib import Path

import numpy as np

from mtnav.constants import (
    AGENT_RADIUS, AGENT_Y_ITHOR, GRID_SIZE, ITHOR_SCENES, ROBOTHOR_TRAIN, ROBOTHOR_VAL, ROOM_OFFSET,
    ithor_room_type, room_type_of,
)
from mtnav.errors import BadFileError, MissingFileError, OptionError
from mtnav.world.reachability import reconstruct_reachable
from mtnav.world.reachable_file import load_reachable_json, reachable_cells
from mtnav.world.scene import Scene, SceneObject

METADATA_FILE = "ai2thor-object-metadata.json"
REINSTALL = "pip install procthor==0.0.1.dev2"
RECEPTACLES_FILE = "receptacles.json"
# The agent's y in RoboTHOR: the RoboTHOR challenge's episodes (allenai/robothor-challenge, README "Episode
# Structure") start the agent at y = 0.9009997248649597, the same body height as iTHOR's 0.9009995 up to float noise.
AGENT_Y_ROBOTHOR = 0.9009997
# RoboTHOR metadata has no Floor object. Reachable cells are agent centres at least AGENT_RADIUS from a wall and
# the next lattice cell outwards is not reachable, so the wall is between AGENT_RADIUS and AGENT_RADIUS + GRID_SIZE
# beyond the outermost cell: the extent is drawn half-way.
CELL_FLOOR_MARGIN = AGENT_RADIUS + GRID_SIZE / 2

# The metadata's top-level keys per room type; scene i of a list is floorplan offset + i + 1.
METADATA_KEY = {"kitchen": "kitchens", "living_room": "living_rooms", "bedroom": "bedrooms",
                "bathroom": "bathrooms"}
ROBOTHOR_KEY = "robothor"
ROBOTHOR_SCENES: tuple[str, ...] = ROBOTHOR_TRAIN + ROBOTHOR_VAL  # the metadata's order of its 75 apartments

__all__ = [
    "locate_metadata", "locate_receptacles", "metadata", "thor_scene_names", "load_thor_scene", "thor_objects",
    "load_reachable_json", "AGENT_Y_ROBOTHOR", "ROBOTHOR_SCENES",
]


def _procthor_databases() -> Path:
    """The ``procthor/databases`` folder, found without importing ``procthor.databases`` (which needs ai2thor)."""
    spec = importlib.util.find_spec("procthor")
    if spec is None or not spec.submodule_search_locations:
        raise ModuleNotFoundError(
            "the 'thor' scene source reads the AI2-THOR object layouts that the PyPI package 'procthor' ships; "
            f"install it with: {REINSTALL}"
        )
    for root in spec.submodule_search_locations:
        folder = Path(root) / "databases"
        if folder.is_dir():
            return folder
    raise MissingFileError(
        f"procthor is installed but has no 'databases' folder under {list(spec.submodule_search_locations)}"
    )


def locate_metadata() -> Path:
    """Path of ``procthor/databases/ai2thor-object-metadata.json`` (43 MB, the layouts of all 195 scenes)."""
    path = _procthor_databases() / METADATA_FILE
    if not path.is_file():
        raise MissingFileError(f"{path}: missing from the procthor package; reinstall it: {REINSTALL}")
    return path


def locate_receptacles() -> Path:
    """Path of ``procthor/databases/receptacles.json`` (object-in-receptacle frequencies, the placement prior)."""
    path = _procthor_databases() / RECEPTACLES_FILE
    if not path.is_file():
        raise MissingFileError(f"{path}: missing from the procthor package; reinstall it: {REINSTALL}")
    return path


@lru_cache(maxsize=1)
def metadata() -> dict[str, list[list[dict]]]:
    """The parsed metadata file, parsed once per process (about half a second) and shared; do not modify it."""
    path = locate_metadata()
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise BadFileError(f"{path}: not valid JSON ({e}); reinstall it: {REINSTALL}") from None
    want = list(METADATA_KEY.values()) + [ROBOTHOR_KEY]
    missing = [k for k in want if k not in data]
    if missing:
        raise BadFileError(f"{path}: missing the scene lists {missing} (has {sorted(data)})")
    return data


def thor_scene_names(which: str = "all") -> list[str]:
    """Names of the real scenes: ``ithor`` (120 floorplans), ``robothor`` (75 apartments) or ``all`` (both)."""
    if which == "ithor":
        return list(ITHOR_SCENES)
    if which == "robothor":
        return list(ROBOTHOR_SCENES)
    if which == "all":
        return list(ITHOR_SCENES) + list(ROBOTHOR_SCENES)
    raise OptionError(f"unknown scene set {which!r}: choose ithor, robothor or all")


def thor_objects(name: str) -> list[dict]:
    """The raw metadata object dicts of one scene (shared, do not modify)."""
    data = metadata()
    if name in ROBOTHOR_SCENES:
        return data[ROBOTHOR_KEY][ROBOTHOR_SCENES.index(name)]
    if name not in ITHOR_SCENES:
        raise OptionError(
            f"unknown AI2-THOR scene {name!r}: the thor source has FloorPlan1-30, 201-230, 301-330, 401-430 and "
            f"RoboTHOR's FloorPlan_Train1_1 ... FloorPlan_Train12_5, FloorPlan_Val1_1 ... FloorPlan_Val3_5"
        )
    room = ithor_room_type(name)
    return data[METADATA_KEY[room]][int(name[len("FloorPlan"):]) - ROOM_OFFSET[room] - 1]


def _floor_from_objects(objects: list[SceneObject]) -> tuple[float, float, float, float]:
    lo = np.min([o.lo for o in objects], axis=0)
    hi = np.max([o.hi for o in objects], axis=0)
    return float(lo[0]), float(lo[2]), float(hi[0]), float(hi[2])


def _floor_from_cells(cells: np.ndarray) -> tuple[float, float, float, float]:
    lo, hi = cells.min(axis=0) - CELL_FLOOR_MARGIN, cells.max(axis=0) + CELL_FLOOR_MARGIN
    return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])


def load_thor_scene(
    name: str, reachable: dict[str, list] | None = None, reachable_name: str = "reachable", rebuild: bool = True,
) -> Scene:
    """The real scene ``name``: objects from procthor's metadata, reachable cells from ``reachable`` or rebuilt.

    ``reachable`` is a ``{scene: [[x, z], ...]}`` mapping (``load_reachable_json``); cells are snapped to the 0.25 m
    grid and the source is recorded as ``file:<reachable_name>``. A scene absent from it, or ``reachable=None``,
    gets reconstructed cells (``reachable_source="reconstructed"``), or none with ``rebuild=False`` (for tools
    that only need the layout).
    Floor: iTHOR's ``Floor`` object box. RoboTHOR has no floor object: the extent of the given cells widened by
    ``CELL_FLOOR_MARGIN``, else the extent of the object layout (its furniture stands against the outer walls).
    """
    where = f"{locate_metadata().name}: scene {name}"
    objects = [SceneObject.from_ai2thor(d, f"{where}, object {i}") for i, d in enumerate(thor_objects(name))]
    cells = None
    if reachable is not None and name in reachable:
        cells = reachable_cells(reachable[name], f"{reachable_name}: scene {name!r}")
    is_robothor = name in ROBOTHOR_SCENES
    if is_robothor:
        floor = _floor_from_cells(cells) if cells is not None else _floor_from_objects(objects)
    else:
        floors = [o for o in objects if o.object_type == "Floor"]
        if not floors:
            raise ValueError(f"{where}: no Floor object, so no floor extent")
        f = floors[0]
        floor = (float(f.lo[0]), float(f.lo[2]), float(f.hi[0]), float(f.hi[2]))
    scene = Scene(
        name=name, room_type=room_type_of(name), floor=floor, objects=objects,
        agent_y=AGENT_Y_ROBOTHOR if is_robothor else AGENT_Y_ITHOR, source="thor",
    )
    if cells is not None:
        scene.reachable, scene.reachable_source = cells, f"file:{reachable_name}"
    elif rebuild:
        scene.reachable, scene.reachable_source = reconstruct_reachable(scene), "reconstructed"
    return scene
