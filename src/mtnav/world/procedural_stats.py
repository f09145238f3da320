"""What the real layouts say about rooms: sizes, furniture, wall items and small objects, per room type.

Procedural scenes are drawn from these numbers rather than from hand-written tables, so that they look like the
120 iTHOR rooms (kitchens, living rooms, bedrooms, bathrooms) and the 75 RoboTHOR apartments. Everything is
computed once per process from procthor's metadata file (``thor.metadata``) and procthor's ``receptacles.json``.

Each object type has one kind, the kind most of its real instances have:

- ``floor``: stands on the floor (parent none or the Floor, box bottom within ``FLOOR_GAP``), e.g. Fridge, Bed.
- ``wall``: hangs on a wall (``reachability.WALL_MOUNTED_TYPES``: Window, Painting, LightSwitch, ...).
- ``fixture``: built into counters (``FIXTURE_TYPES``: CounterTop, Cabinet, Drawer, Sink, StoveBurner, ...);
  the generator builds counter runs from the counter, sink and burner numbers instead.
- ``small``: everything else (on or in a receptacle), placed with the receptacle priors.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from mtnav.constants import ROBOTHOR_ROOM, ROOM_TYPES, room_type_of
from mtnav.errors import BadFileError
from mtnav.world.reachability import WALL_MOUNTED_TYPES, walkable_extent
from mtnav.world.scene import SceneObject
from mtnav.world.thor import load_thor_scene, locate_receptacles, thor_scene_names

FLOOR_GAP = 0.15  # metres: a box starting this close to the floor stands on it
AGAINST_WALL = 0.35  # metres: a floor box this close to a side of the room stands against that wall
FIXTURE_TYPES = frozenset({
    "Floor", "CounterTop", "Cabinet", "Drawer", "Shelf", "Sink", "SinkBasin", "Faucet", "StoveBurner", "StoveKnob",
    "BathtubBasin",
})
# receptacles.json says "Sink" for what the metadata calls the SinkBasin (the receptacle part of a sink).
PRIOR_RECEPTACLE_NAME = {"SinkBasin": "Sink"}


@dataclass(frozen=True)
class TypeStats:
    """One object type in one room type: how many per scene, how big, how high, where."""

    counts: tuple[int, ...]  # per real scene of the room type, zeros included
    sizes: np.ndarray  # (k, 3): floor and wall kinds (along the wall, height, depth from it); small (x, y, z)
    bottoms: np.ndarray  # (k,) box bottom above the floor
    against_wall: float  # floor kind: the fraction of instances standing against a wall


@dataclass(frozen=True)
class RoomStats:
    """The statistics of one room type (``apartment``: the RoboTHOR apartments as wholes)."""

    room_type: str
    extents: np.ndarray  # (n, 2) width (x) and depth (z) of the rooms' walkable extents
    floor: dict[str, TypeStats]
    wall: dict[str, TypeStats]
    small: dict[str, TypeStats]
    counter_runs: tuple[int, ...]  # CounterTop objects per scene
    counter_lengths: np.ndarray  # long side of each CounterTop box
    sinks: tuple[int, ...]  # per scene
    burners: tuple[int, ...]  # per scene
    sink_sizes: np.ndarray  # (k, 3) x, y, z


@dataclass(frozen=True)
class LayoutStats:
    """All room types plus what holds across them: flags, counter geometry, placement priors."""

    rooms: dict[str, RoomStats]
    kinds: dict[str, str]  # object type -> floor | wall | fixture | small
    flags: dict[str, tuple[bool, bool, bool]]  # type -> (receptacle, openable, pickupable), majority vote
    counter_depth: float  # median short side of the straight counters
    counter_top: float  # median counter top height above the floor
    surface: dict[str, float]  # receptacle type -> median (child bottom - receptacle bottom) / receptacle height
    prior: dict[str, dict[str, int]]  # receptacle type -> object type -> count (receptacles.json, then observed)
    prior_source: dict[str, str]  # object type -> "receptacles.json" | "metadata"


def _floor_y(objs: list[SceneObject]) -> float:
    floors = [o for o in objs if o.object_type == "Floor"]
    return float(floors[0].hi[1]) if floors else 0.0


def kind_of(obj: SceneObject, floor_y: float) -> str:
    """The kind of one real object (``floor``, ``wall``, ``fixture`` or ``small``; see the module docstring)."""
    if obj.object_type in FIXTURE_TYPES:
        return "fixture"
    if obj.object_type in WALL_MOUNTED_TYPES:
        return "wall"
    on_floor = obj.parent is None or obj.parent.startswith("Floor|")
    if on_floor and obj.lo[1] - floor_y <= FLOOR_GAP:
        return "floor"
    return "small"


def _wall_frame(obj: SceneObject, extent: tuple[float, float, float, float]) -> tuple[float, float, bool]:
    """(along, depth, against): the box's sizes along and across its nearest wall, and whether it touches it."""
    x0, z0, x1, z1 = extent
    dist_x = min(obj.lo[0] - x0, x1 - obj.hi[0])  # to the west/east walls (whose axis is z)
    dist_z = min(obj.lo[2] - z0, z1 - obj.hi[2])
    sx, sz = float(obj.size[0]), float(obj.size[2])
    if dist_x <= dist_z:
        return sz, sx, dist_x <= AGAINST_WALL
    return sx, sz, dist_z <= AGAINST_WALL


def _type_stats(rows: dict[str, list[tuple]], counts: dict[str, list[int]]) -> dict[str, TypeStats]:
    out = {}
    for t, items in rows.items():
        sizes = np.array([r[0] for r in items], dtype=np.float64).reshape(-1, 3)
        bottoms = np.array([r[1] for r in items], dtype=np.float64)
        against = float(np.mean([r[2] for r in items]))
        out[t] = TypeStats(counts=tuple(counts[t]), sizes=sizes, bottoms=bottoms, against_wall=against)
    return out


@dataclass(frozen=True)
class _Real:
    """One real scene as the statistics need it."""

    name: str
    objects: list[SceneObject]
    floor_y: float
    extent: tuple[float, float, float, float]


def _real_scenes() -> list[_Real]:
    out = []
    for name in thor_scene_names("all"):
        scene = load_thor_scene(name, rebuild=False)
        out.append(_Real(name, scene.objects, _floor_y(scene.objects), walkable_extent(scene)))
    return out


def type_kinds(reals: list[_Real]) -> dict[str, str]:
    """Each type's kind: the most common kind of its instances (ties go to the alphabetically first kind)."""
    votes: dict[str, Counter] = defaultdict(Counter)
    for r in reals:
        for o in r.objects:
            votes[o.object_type][kind_of(o, r.floor_y)] += 1
    return {t: sorted(c.items(), key=lambda kv: (-kv[1], kv[0]))[0][0] for t, c in votes.items()}


def _room_stats(room_type: str, reals: list[_Real], kinds: dict[str, str]) -> RoomStats:
    rows: dict[str, dict[str, list[tuple]]] = {"floor": defaultdict(list), "wall": defaultdict(list),
                                               "small": defaultdict(list)}
    per_scene: list[Counter] = []
    extents, runs, lengths, sinks, burners, sink_sizes = [], [], [], [], [], []
    for r in reals:
        x0, z0, x1, z1 = r.extent
        extents.append((x1 - x0, z1 - z0))
        types = Counter(o.object_type for o in r.objects)
        per_scene.append(types)
        for o in r.objects:
            kind = kinds[o.object_type]
            if kind == "fixture":
                continue
            bottom = float(o.lo[1] - r.floor_y)
            if kind == "small":
                rows[kind][o.object_type].append((tuple(o.size), bottom, False))
            else:
                along, depth, at_wall = _wall_frame(o, r.extent)
                rows[kind][o.object_type].append(((along, float(o.size[1]), depth), bottom, at_wall))
        runs.append(types["CounterTop"])
        sinks.append(types["Sink"])
        burners.append(types["StoveBurner"])
        lengths += [max(o.size[0], o.size[2]) for o in r.objects if o.object_type == "CounterTop"]
        sink_sizes += [o.size for o in r.objects if o.object_type == "Sink"]
    stats = {k: _type_stats(rows[k], {t: [c[t] for c in per_scene] for t in rows[k]}) for k in rows}
    return RoomStats(
        room_type=room_type, extents=np.array(extents), floor=stats["floor"], wall=stats["wall"],
        small=stats["small"], counter_runs=tuple(runs), counter_lengths=np.array(lengths),
        sinks=tuple(sinks), burners=tuple(burners), sink_sizes=np.array(sink_sizes).reshape(-1, 3),
    )


def _load_prior() -> dict[str, dict[str, int]]:
    path = locate_receptacles()
    try:
        raw = json.loads(path.read_text())
        return {rec: {obj: int(v["count"]) for obj, v in objs.items()} for rec, objs in raw.items()}
    except (json.JSONDecodeError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise BadFileError(f"{path}: want {{receptacleType: {{objectType: {{count, p}}}}}} ({e!r})") from None


@lru_cache(maxsize=1)
def layout_stats() -> LayoutStats:
    """The statistics of all real layouts (computed once per process, about a second with the metadata parse)."""
    reals = _real_scenes()
    kinds = type_kinds(reals)
    by_room: dict[str, list[_Real]] = defaultdict(list)
    for r in reals:
        by_room[room_type_of(r.name)].append(r)
    rooms = {rt: _room_stats(rt, by_room[rt], kinds) for rt in (*ROOM_TYPES, ROBOTHOR_ROOM)}

    votes: dict[str, list[tuple[bool, bool, bool]]] = defaultdict(list)
    observed: dict[str, Counter] = defaultdict(Counter)
    surface_rows: dict[str, list[float]] = defaultdict(list)
    depths, tops = [], []
    for r in reals:
        by_id = {o.object_id: o for o in r.objects}
        for o in r.objects:
            votes[o.object_type].append((o.receptacle, o.openable, o.pickupable))
            parent = by_id.get(o.parent) if o.parent else None
            if parent is not None and parent.object_type != "Floor":
                observed[PRIOR_RECEPTACLE_NAME.get(parent.object_type, parent.object_type)][o.object_type] += 1
                if parent.size[1] > 0:
                    surface_rows[parent.object_type].append((o.lo[1] - parent.lo[1]) / parent.size[1])
            if o.object_type == "CounterTop" and min(o.size[0], o.size[2]) > 0:
                long, short = max(o.size[0], o.size[2]), min(o.size[0], o.size[2])
                if long >= 2 * short:
                    depths.append(short)
                tops.append(o.hi[1] - r.floor_y)
    flags = {t: tuple(bool(np.mean([v[i] for v in vs]) >= 0.5) for i in range(3)) for t, vs in votes.items()}
    surface = {t: float(np.clip(np.median(v), -0.5, 1.0)) for t, v in surface_rows.items()}

    prior = _load_prior()
    in_prior = {obj for objs in prior.values() for obj in objs}
    source = {t: "receptacles.json" for t in in_prior}
    merged: dict[str, dict[str, int]] = {rec: dict(objs) for rec, objs in prior.items()}
    for rec, objs in observed.items():
        for obj, count in objs.items():
            if obj not in in_prior and kinds[obj] == "small":  # never in procthor's prior (Television...): observed
                merged.setdefault(rec, {})[obj] = count
                source[obj] = "metadata"
    return LayoutStats(
        rooms=rooms, kinds=kinds, flags=flags, counter_depth=float(np.median(depths)),
        counter_top=float(np.median(tops)), surface=surface, prior=merged, prior_source=source,
    )
