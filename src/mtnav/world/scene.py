"""The one scene description every source produces and every later stage consumes.

A scene is what the simulator knows and the agent never sees directly: reachable cells, objects with their
axis-aligned boxes and receptacles, the room type and the floor extent. Perception turns it into what the agent
sees; the offline writer turns both into the field's files.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from mtnav.fileio import atomic_write_text, read_json

SCENE_FILE = "scene.json"
SCENE_FORMAT_VERSION = 1


@dataclass(frozen=True)
class SceneObject:
    """One object of a scene, as AI2-THOR's ``metadata["objects"]`` describes it (axis-aligned box only)."""

    object_id: str  # "Type|+00.62|+00.85|+01.40"
    object_type: str
    center: tuple[float, float, float]  # axis-aligned box centre (x, y, z), metres
    size: tuple[float, float, float]  # axis-aligned box size (x, y, z), metres
    parent: str | None = None  # objectId of the receptacle it rests in/on, if any
    receptacle: bool = False
    openable: bool = False
    is_open: bool = False
    pickupable: bool = False

    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self.center) - np.asarray(self.size) / 2

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.center) + np.asarray(self.size) / 2

    def to_json(self) -> dict:
        return {
            "objectId": self.object_id, "objectType": self.object_type,
            "center": list(self.center), "size": list(self.size), "parent": self.parent,
            "receptacle": self.receptacle, "openable": self.openable, "isOpen": self.is_open,
            "pickupable": self.pickupable,
        }

    @classmethod
    def from_ai2thor(cls, d: dict, where: str = "metadata") -> "SceneObject":
        """From one entry of AI2-THOR's ``metadata["objects"]``: axis-aligned box, first parent receptacle, states."""
        try:
            box = d["axisAlignedBoundingBox"]
            c, s = box["center"], box["size"]
            parents = d.get("parentReceptacles") or []
            return cls(
                object_id=str(d["objectId"]), object_type=str(d["objectType"]),
                center=(float(c["x"]), float(c["y"]), float(c["z"])),
                size=(float(s["x"]), float(s["y"]), float(s["z"])),
                parent=str(parents[0]) if parents else None,
                receptacle=bool(d.get("receptacle", False)), openable=bool(d.get("openable", False)),
                is_open=bool(d.get("isOpen", False)), pickupable=bool(d.get("pickupable", False)),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as e:
            raise ValueError(f"{where}: malformed object ({e!r}): {str(d)[:160]}") from None

    @classmethod
    def from_json(cls, d: dict, where: str = "") -> "SceneObject":
        try:
            return cls(
                object_id=str(d["objectId"]), object_type=str(d["objectType"]),
                center=tuple(float(v) for v in d["center"]), size=tuple(float(v) for v in d["size"]),
                parent=d.get("parent"), receptacle=bool(d.get("receptacle", False)),
                openable=bool(d.get("openable", False)), is_open=bool(d.get("isOpen", False)),
                pickupable=bool(d.get("pickupable", False)),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise ValueError(f"{where}: malformed object entry ({e!r}): {d!r:.200}") from None


@dataclass
class Scene:
    """A scene: its name, room type, floor extent, objects and reachable 0.25 m grid cells.

    ``floor`` is (x_min, z_min, x_max, z_max) of the walkable floor; for multi-room scenes ``rooms`` lists one such
    rectangle per room (empty for single-room iTHOR scenes, whose only room is ``floor``).
    ``reachable`` is an (n, 2) float array of (x, z) cell centres, or None until it is known.
    ``reachable_source`` says where the cells came from (``file:<name>``, ``reconstructed``, ``generated``,
    ``simulator``), so results can say it too.
    """

    name: str
    room_type: str
    floor: tuple[float, float, float, float]
    objects: list[SceneObject]
    reachable: np.ndarray | None = None
    reachable_source: str = ""
    rooms: list[tuple[float, float, float, float]] = field(default_factory=list)
    agent_y: float = 0.9009995
    source: str = ""  # thor | procedural | live

    def object_by_id(self) -> dict[str, SceneObject]:
        return {o.object_id: o for o in self.objects}

    def to_json(self) -> dict:
        return {
            "format_version": SCENE_FORMAT_VERSION, "name": self.name, "room_type": self.room_type,
            "source": self.source, "floor": list(self.floor), "rooms": [list(r) for r in self.rooms],
            "agent_y": self.agent_y, "reachable_source": self.reachable_source,
            "reachable": [] if self.reachable is None else np.round(self.reachable, 4).tolist(),
            "objects": [o.to_json() for o in self.objects],
        }

    @classmethod
    def from_json(cls, d: dict, where: str = "scene") -> "Scene":
        if not isinstance(d, dict):
            raise ValueError(f"{where}: a scene file holds a JSON object, got a {type(d).__name__}")
        try:
            reach = np.asarray(d.get("reachable", []), dtype=np.float64).reshape(-1, 2)
            return cls(
                name=str(d["name"]), room_type=str(d["room_type"]), source=str(d.get("source", "")),
                floor=tuple(float(v) for v in d["floor"]),
                rooms=[tuple(float(v) for v in r) for r in d.get("rooms", [])],
                agent_y=float(d.get("agent_y", 0.9009995)), reachable_source=str(d.get("reachable_source", "")),
                reachable=reach if len(reach) else None,
                objects=[SceneObject.from_json(o, f"{where}: objects[{i}]") for i, o in enumerate(d["objects"])],
            )
        except KeyError as e:
            raise ValueError(f"{where}: missing key {e.args[0]!r}") from None
        except (TypeError, ValueError) as e:
            if str(e).startswith(where):
                raise
            raise ValueError(f"{where}: malformed scene ({e})") from None

    def save(self, path: str | Path) -> None:
        atomic_write_text(path, json.dumps(self.to_json()))

    @classmethod
    def load(cls, path: str | Path) -> "Scene":
        path = Path(path)
        return cls.from_json(read_json(path, "scene file"), str(path))

