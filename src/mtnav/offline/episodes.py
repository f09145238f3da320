"""Evaluation episode lists: the field's ``test_val_split/{room}_{split}_22.pkl`` and a plain JSON twin.

A record is ``{scene, state, goal_object_type, task_data, glove_embedding}``; the embedding is SAVN's 60x1
one-hot, kept only for the peers' readers (ours use the goal type). Pickles are read through the restricted
unpickler. Released lists were made with an older simulator, so ``resolve_episodes`` snaps their starts to the
nearest state of our graphs (within ``SNAP_LIMIT_M``; a start farther from every state is skipped, never moved
across the room) and resolves goals by type, counting what it changed. ``task_data`` names the instances of the
goal that some state sees (an instance seen from nowhere has no shortest path to it).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from mtnav.constants import CLASS_INDEX, ROBOTHOR_ROOM, ROOM_TYPES, SAVN60_INDEX, TARGET_CLASSES
from mtnav.errors import DataError
from mtnav.offline.errors import DatasetError
from mtnav.offline.jsonfile import dump_json, load_json
from mtnav.offline.keys import parse_key
from mtnav.offline.unpickler import dump_pickle, load_pickle

EPISODE_DIR = "test_val_split"
EPISODE_SPLITS = ("val", "test")
EPISODE_ROOMS = ROOM_TYPES + (ROBOTHOR_ROOM,)
EPISODES_PER_SCENE = 200
SAVN60_SIZE = 60
# How far (metres, in x-z) a start that is not a state of the graph may be moved to the nearest state: a few grid
# cells, what separates an older simulator's grid from ours; a start farther off is not this episode any more.
SNAP_LIMIT_M = 1.0


@dataclass(frozen=True)
class Episode:
    """One evaluation episode: where it starts and what to find (``best_length`` in nodes, when known)."""

    scene: str
    state: str
    goal_object_type: str
    task_data: tuple[str, ...]
    best_length: int | None = None


class EpisodeScene(Protocol):
    """What drawing and resolving need of a scene (``SceneData`` provides it)."""

    name: str
    keys: list[str]
    index: dict[str, int]
    poses: np.ndarray
    object_ids: list[str]
    object_class: np.ndarray
    object_visible: np.ndarray | None  # (S, O) bool; None when only per-class visibility is known
    dist: np.ndarray


def episode_path(root: str | Path, room: str, split: str, ext: str = "pkl") -> Path:
    """``<root>/test_val_split/{room}_{split}_22.{ext}``."""
    if room not in EPISODE_ROOMS:
        raise ValueError(f"unknown room type {room!r}: choose one of {', '.join(EPISODE_ROOMS)}")
    if split not in EPISODE_SPLITS:
        raise ValueError(f"episode lists exist for val and test, not {split!r}")
    return Path(root) / EPISODE_DIR / f"{room}_{split}_22.{ext}"


def savn60_embedding(goal: str) -> np.ndarray:
    """The (60, 1) float64 one-hot the released pickles carry as ``glove_embedding``."""
    out = np.zeros((SAVN60_SIZE, 1), dtype=np.float64)
    out[SAVN60_INDEX[goal], 0] = 1.0
    return out


def episodes_from_records(records: object, path: str | Path) -> list[Episode]:
    """Validate the records of an episode file; the first bad one is an error naming the file and its index."""
    if not isinstance(records, list):
        raise DatasetError(path, "", "an episode file must hold a list of episode records")
    out = []
    for i, r in enumerate(records):
        key = f"[{i}]"
        if not isinstance(r, dict):
            raise DatasetError(path, key, f"episode record must be a dict, got {type(r).__name__}")
        for name in ("scene", "state", "goal_object_type"):
            if not isinstance(r.get(name), str):
                raise DatasetError(path, key, f"{name!r} missing or not a string")
        try:
            parse_key(r["state"])
        except ValueError as e:
            raise DatasetError(path, key, str(e)) from None
        if r["goal_object_type"] not in CLASS_INDEX:
            raise DatasetError(path, key, f"goal {r['goal_object_type']!r} is not one of the 22 target classes")
        task = r.get("task_data", [])
        if not isinstance(task, (list, tuple)) or not all(isinstance(t, str) for t in task):
            raise DatasetError(path, key, "'task_data' must be a list of objectIds")
        best = r.get("best_length")
        if best is not None and (not isinstance(best, int) or isinstance(best, bool)):
            raise DatasetError(path, key, f"'best_length' must be an integer, got {best!r}")
        out.append(Episode(r["scene"], r["state"], r["goal_object_type"], tuple(task), best))
    return out


def read_episodes(path: str | Path) -> list[Episode]:
    """Read a ``.pkl`` (restricted unpickler) or ``.json`` episode list."""
    path = Path(path)
    if path.suffix == ".pkl":
        return episodes_from_records(load_pickle(path), path)
    if path.suffix == ".json":
        return episodes_from_records(load_json(path), path)
    raise DatasetError(path, "", "episode lists are .pkl or .json files")


def _record(e: Episode) -> dict:
    # The released files' key order; best_length is ours and goes to the JSON form only.
    return {"scene": e.scene, "glove_embedding": savn60_embedding(e.goal_object_type),
            "goal_object_type": e.goal_object_type, "task_data": list(e.task_data), "state": e.state}


def write_episodes(root: str | Path, room: str, split: str, episodes: Sequence[Episode]) -> tuple[Path, Path]:
    """Write the pickle (exactly the field's records) and its JSON twin; returns both paths."""
    pkl, js = episode_path(root, room, split, "pkl"), episode_path(root, room, split, "json")
    dump_pickle(pkl, [_record(e) for e in episodes])
    records = []
    for e in episodes:
        r = _record(e)
        r["glove_embedding"] = r["glove_embedding"].reshape(-1).tolist()
        if e.best_length is not None:
            r["best_length"] = int(e.best_length)
        records.append(r)
    dump_json(js, records)
    return pkl, js


def instances_of(scene: EpisodeScene, class_index: int) -> tuple[str, ...]:
    """objectIds of the scene's instances of a target class that some state sees, in the scene's object order.

    An instance no state sees (inside a closed receptacle, behind others) is left out: the field's evaluation
    takes the shortest path to each instance in ``task_data``, and one to an instance seen from nowhere is 0,
    which scores SPL 0 for a success. Scenes without per-object visibility give every instance of the class.
    """
    visible = getattr(scene, "object_visible", None)
    seen = np.asarray(visible).any(axis=0).tolist() if visible is not None else [True] * len(scene.object_ids)
    return tuple(o for o, c, v in zip(scene.object_ids, np.asarray(scene.object_class).tolist(), seen)
                 if c == class_index and v)


def draw_episodes(scene: EpisodeScene, n: int = EPISODES_PER_SCENE, rng: np.random.Generator | None = None,
                  min_length: int = 1) -> list[Episode]:
    """Draw as the peers drew: a start state on the grid at horizon 0 and any rotation, then a goal among the
    target classes present in the scene and reachable from that start (best length ≥ ``min_length`` nodes),
    picked per instance seen from some state, as the peers' episode code picks an object of a target type."""
    rng = np.random.default_rng() if rng is None else rng
    dist = np.asarray(scene.dist)
    starts = np.flatnonzero(np.asarray(scene.poses)[:, 3] == 0)
    ok = dist[:, starts] >= max(min_length, 1)  # (C, starts)
    starts, ok = starts[ok.any(axis=0)], ok[:, ok.any(axis=0)]
    if n and not len(starts):
        raise DataError(f"scene {scene.name}: no start state reaches any target class (min length {min_length})")
    goals = [instances_of(scene, c) for c in range(len(TARGET_CLASSES))]
    weight = np.array([max(len(g), 1) for g in goals], dtype=np.float64)  # reachable means seen from somewhere
    out = []
    for j in rng.integers(0, len(starts), size=n).tolist():
        s = int(starts[j])
        candidates = np.flatnonzero(ok[:, j])
        c = int(rng.choice(candidates, p=weight[candidates] / weight[candidates].sum()))
        out.append(Episode(scene.name, scene.keys[s], TARGET_CLASSES[c], goals[c], int(dist[c, s])))
    return out


@dataclass
class Resolution:
    """Episodes made valid for our scenes, and what it took."""

    episodes: list[Episode]
    snapped: int = 0  # starts not in the graph, moved to the nearest state that reaches the goal
    regoaled: int = 0  # task_data replaced by the scene's instances of the goal type
    skipped: list[tuple[int, str]] = field(default_factory=list)  # (input index, reason)
    too_far: set[int] = field(default_factory=set)  # input indices of those skipped for a start beyond the limit


def nearest_state(scene: EpisodeScene, key: str, goal_class: int, max_distance: float | None = SNAP_LIMIT_M) -> int:
    """The state nearest in x, z to a key's position, with its rotation and horizon (the nearest present), among
    those that reach the goal class; −1 when none does or the nearest is more than ``max_distance`` metres away
    (None: no limit)."""
    x, z, rot, hor = parse_key(key)
    poses = np.asarray(scene.poses, dtype=np.float64)
    cand = np.flatnonzero(np.asarray(scene.dist)[goal_class] >= 1)
    if not len(cand):
        return -1
    p = poses[cand]
    drot = np.abs((p[:, 2] - rot + 180) % 360 - 180)
    dhor = np.abs(p[:, 3] - hor)
    dpos = np.round(np.hypot(p[:, 0] - x, p[:, 1] - z), 3)  # mm, so equal distances tie exactly
    # Position first, then the closest rotation, then horizon, then the lowest state index.
    best = int(np.lexsort((cand, dhor, drot, dpos))[0])
    if max_distance is not None and not dpos[best] <= max_distance:
        return -1
    return int(cand[best])


def snap_distance(scene: EpisodeScene, key: str, state: int) -> float:
    """Metres in x-z between a key's position and a state's."""
    x, z, _, _ = parse_key(key)
    px, pz = np.asarray(scene.poses, dtype=np.float64)[state, :2]
    return float(np.hypot(px - x, pz - z))


def unsnappable(scene: EpisodeScene, key: str, goal_class: int) -> str:
    """Why ``nearest_state`` found no state for a start: the goal is seen from nowhere, or every state that
    reaches it is beyond the snap limit."""
    s = nearest_state(scene, key, goal_class, max_distance=None)
    if s < 0:
        return f"no state sees a {TARGET_CLASSES[goal_class]}"
    return (f"start {key} is {snap_distance(scene, key, s):.2f} m from the nearest state that reaches the goal "
            f"({scene.keys[s]}); starts are snapped within {SNAP_LIMIT_M:g} m")


def twin_differences(a: Sequence[Episode], b: Sequence[Episode]) -> list[int]:
    """Indices where two episode lists (a pickle and its JSON twin) disagree on scene, start, goal or task_data;
    the indices past the shorter list count as differences. ``best_length`` is the JSON's own and is ignored."""
    key = lambda e: (e.scene, e.state, e.goal_object_type, tuple(e.task_data))  # noqa: E731
    diff = [i for i, (x, y) in enumerate(zip(a, b)) if key(x) != key(y)]
    return diff + list(range(min(len(a), len(b)), max(len(a), len(b))))


def resolve_episodes(episodes: Iterable[Episode], open_scene: Callable[[str], EpisodeScene],
                     warn: bool = True) -> Resolution:
    """Snap starts missing from a scene's graph and resolve goals by type; episodes whose goal class no state of
    the scene can see, or whose start lies beyond ``SNAP_LIMIT_M`` of every state that reaches the goal, are
    skipped (counted, with one warning). ``best_length`` is filled in from ``dist``."""
    res = Resolution([])
    opened: dict[str, EpisodeScene] = {}  # lists interleave scenes; open each once
    for i, e in enumerate(episodes):
        if e.scene not in opened:
            opened[e.scene] = open_scene(e.scene)
        scene = opened[e.scene]
        c = CLASS_INDEX[e.goal_object_type]
        ids = instances_of(scene, c)
        s = scene.index.get(e.state, -1)
        if s < 0 or scene.dist[c, s] < 1:
            s = nearest_state(scene, e.state, c)
            if s < 0:
                res.skipped.append((i, f"{e.scene}: {unsnappable(scene, e.state, c)}"))
                if nearest_state(scene, e.state, c, max_distance=None) >= 0:
                    res.too_far.add(i)
                continue
            res.snapped += 1
        if tuple(e.task_data) != ids:
            res.regoaled += 1
        res.episodes.append(replace(e, state=scene.keys[s], task_data=ids, best_length=int(scene.dist[c, s])))
    if warn and res.skipped:
        warnings.warn(f"{len(res.skipped)} episodes skipped (first: {res.skipped[0][1]})", stacklevel=2)
    return res


__all__ = ["EPISODE_DIR", "EPISODE_SPLITS", "EPISODE_ROOMS", "EPISODES_PER_SCENE", "SNAP_LIMIT_M", "Episode",
           "EpisodeScene", "episode_path", "savn60_embedding", "episodes_from_records", "read_episodes",
           "write_episodes", "instances_of", "draw_episodes", "Resolution", "nearest_state", "snap_distance",
           "unsnappable", "twin_differences", "resolve_episodes"]
