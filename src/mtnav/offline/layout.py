"""The field's per-scene JSON files (peers.md §1): grid.json, visible_object_map_1.5.json, optimal_action.json,
and the optional metadata.json, read into state-indexed arrays and written from them.

Readers take the scene's key → state ``index`` and refuse keys that are not in the graph, naming file and key.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from mtnav.constants import AGENT_Y_ITHOR, CLASS_INDEX, NUM_ACTIONS, NUM_CLASSES, TARGET_CLASSES
from mtnav.offline.errors import DatasetError, ProblemLog, report
from mtnav.offline.jsonfile import dump_json as _dump
from mtnav.offline.jsonfile import load_json

GRID_FILE = "grid.json"
VISIBLE_MAP_FILE = "visible_object_map_1.5.json"
OPTIMAL_ACTION_FILE = "optimal_action.json"
METADATA_FILE = "metadata.json"


def object_type(object_id: str) -> str:
    """An objectId's type: the part before the first ``|``."""
    return object_id.split("|", 1)[0]


def object_classes(object_ids: list[str]) -> np.ndarray:
    """(O,) int16 target-class index of each object, −1 for types that are not among the 22 targets."""
    return np.array([CLASS_INDEX.get(object_type(o), -1) for o in object_ids], dtype=np.int16)


def class_visibility(object_class: np.ndarray, object_visible: np.ndarray) -> np.ndarray:
    """(S, 22) bool: a class is visible from a state when any of its instances is."""
    object_visible = np.asarray(object_visible, dtype=bool)
    out = np.zeros((object_visible.shape[0], NUM_CLASSES), dtype=bool)
    for c in range(NUM_CLASSES):
        cols = np.flatnonzero(np.asarray(object_class) == c)
        if len(cols):
            out[:, c] = object_visible[:, cols].any(axis=1)
    return out


# ---- grid.json -------------------------------------------------------------------------------------------------

def write_grid(path: str | Path, cells: np.ndarray, y: float = AGENT_Y_ITHOR) -> None:
    cells = np.asarray(cells, dtype=np.float64).reshape(-1, 2)
    _dump(path, [{"x": round(float(x), 4), "y": float(y), "z": round(float(z), 4)} for x, z in cells])


def read_grid(path: str | Path, log: ProblemLog | None = None) -> tuple[np.ndarray, float]:
    """(cells (n, 2) float64 of x, z; the agent y of the first entry) of grid.json."""
    data = load_json(path)
    if not isinstance(data, list):
        raise DatasetError(path, "", "grid.json must be a list of {x, y, z} positions")
    cells, y = [], AGENT_Y_ITHOR
    for i, p in enumerate(data):
        try:
            x, z = float(p["x"]), float(p["z"])
            if i == 0 and "y" in p:
                y = float(p["y"])
        except (KeyError, TypeError, ValueError):
            report(log, path, f"[{i}]", f"not an {{x, y, z}} position: {p!r:.80}")
            continue
        if not math.isfinite(x + z + (y if i == 0 else 0.0)):  # JSON's NaN and Infinity parse as floats
            report(log, path, f"[{i}]", f"not a finite position: {p!r:.80}")
            continue
        cells.append((x, z))
    return np.asarray(cells, dtype=np.float64).reshape(-1, 2), y


# ---- visible_object_map_1.5.json ---------------------------------------------------------------------------------

def write_visible_map(path: str | Path, object_ids: list[str], keys: list[str], object_visible: np.ndarray) -> None:
    """objectId → the keys of the states that see it, in state order."""
    vis = np.asarray(object_visible, dtype=bool)
    if vis.shape != (len(keys), len(object_ids)):
        raise ValueError(f"visibility has shape {vis.shape}, want ({len(keys)}, {len(object_ids)})")
    _dump(path, {o: [keys[s] for s in np.flatnonzero(vis[:, j]).tolist()] for j, o in enumerate(object_ids)})


def _visibility_arrays(pairs: dict[str, list[int]], n_states: int) -> tuple[list[str], np.ndarray]:
    object_ids = list(pairs)
    vis = np.zeros((n_states, len(object_ids)), dtype=bool)
    for j, o in enumerate(object_ids):
        vis[pairs[o], j] = True
    return object_ids, vis


def read_visible_map(path: str | Path, index: dict[str, int],
                     log: ProblemLog | None = None) -> tuple[list[str], np.ndarray]:
    """(object ids, (S, O) bool) of a visibility map; keys outside the graph are refused."""
    data = load_json(path)
    if not isinstance(data, dict):
        raise DatasetError(path, "", "the visibility map must be an object: objectId -> list of state keys")
    pairs: dict[str, list[int]] = {}
    for oid, keys in data.items():
        if not isinstance(keys, list):
            report(log, path, oid, "value must be a list of state keys")
            continue
        states = []
        for k in keys:
            if k in index:
                states.append(index[k])
            else:
                report(log, path, f"{oid} / {k}", "state key is not in the graph")
        pairs[oid] = states
    return _visibility_arrays(pairs, len(index))


def read_metadata_visibility(path: str | Path, index: dict[str, int],
                             log: ProblemLog | None = None) -> tuple[list[str], np.ndarray]:
    """Visibility from metadata.json (state key → AI2-THOR event metadata, or its objects list): an object is
    visible from a state when its metadata says ``"visible": true`` (AI2-THOR applies the 1.5 m distance)."""
    data = load_json(path)
    if not isinstance(data, dict):
        raise DatasetError(path, "", "metadata.json must be an object: state key -> event metadata")
    pairs: dict[str, list[int]] = {}
    for key, meta in data.items():
        if key not in index:
            report(log, path, key, "state key is not in the graph")
            continue
        objects = meta.get("objects") if isinstance(meta, dict) else meta
        if not isinstance(objects, list):
            report(log, path, key, "no 'objects' list in this state's metadata")
            continue
        for o in objects:
            if isinstance(o, dict) and o.get("visible") and isinstance(o.get("objectId"), str):
                pairs.setdefault(o["objectId"], []).append(index[key])
    return _visibility_arrays(pairs, len(index))


# ---- optimal_action.json -----------------------------------------------------------------------------------------

def write_optimal_actions(path: str | Path, keys: list[str], optimal: np.ndarray) -> None:
    """state key → {class → action} for the classes present in the scene (reachable from some state)."""
    optimal = np.asarray(optimal)
    present = [c for c in range(optimal.shape[0]) if (optimal[c] >= 0).any()]
    cols = optimal[present].T.tolist()
    names = [TARGET_CLASSES[c] for c in present]
    _dump(path, {k: {n: a for n, a in zip(names, row) if a >= 0} for k, row in zip(keys, cols)})


def read_optimal_actions(path: str | Path, index: dict[str, int], log: ProblemLog | None = None) -> np.ndarray:
    """(22, S) int8 of optimal_action.json, −1 where a state has no entry for a class."""
    data = load_json(path)
    if not isinstance(data, dict):
        raise DatasetError(path, "", "optimal_action.json must be an object: state key -> {class: action}")
    sound = _sound_optimal_actions(data, index)
    if sound is not None:
        return sound
    out = np.full((NUM_CLASSES, len(index)), -1, dtype=np.int8)
    for key, per_class in data.items():
        if key not in index:
            report(log, path, key, "state key is not in the graph")
            continue
        if not isinstance(per_class, dict):
            report(log, path, key, "value must be an object: class -> action index")
            continue
        for name, a in per_class.items():
            if name not in CLASS_INDEX:
                report(log, path, f"{key} / {name}", "not one of the 22 target classes")
            elif not isinstance(a, int) or isinstance(a, bool) or not 0 <= a < NUM_ACTIONS:
                report(log, path, f"{key} / {name}", f"action must be an integer 0..{NUM_ACTIONS - 1}, got {a!r}")
            else:
                out[CLASS_INDEX[name], index[key]] = a
    return out


def _sound_optimal_actions(data: dict, index: dict[str, int]) -> np.ndarray | None:
    """The (22, S) array when every entry of ``data`` is sound, else None (the checked loop then names each bad
    entry). Whole-list passes, which halve the reading time (23 ms against 42 for a 2,656-state scene, 13 of them
    parsing the JSON): the reader that eval and train open scenes with reads this file for every scene
    (offline/verify.py)."""
    try:
        states = [index[k] for k in data]
    except KeyError:
        return None
    rows = list(data.values())
    if not all(type(r) is dict for r in rows):
        return None
    actions = [a for r in rows for a in r.values()]
    if not all(type(a) is int for a in actions):  # JSON integers; bool is not one
        return None
    classes = np.array([CLASS_INDEX.get(n, -1) for r in rows for n in r], dtype=np.int64)
    acts = np.array(actions, dtype=np.int64)
    if len(acts) and (classes.min() < 0 or acts.min() < 0 or acts.max() >= NUM_ACTIONS):
        return None
    out = np.full((NUM_CLASSES, len(index)), -1, dtype=np.int8)
    out[classes, np.repeat(np.array(states, dtype=np.int64), [len(r) for r in rows])] = acts
    return out


__all__ = ["GRID_FILE", "VISIBLE_MAP_FILE", "OPTIMAL_ACTION_FILE", "METADATA_FILE", "object_type",
           "object_classes", "class_visibility", "write_grid", "read_grid", "write_visible_map",
           "read_visible_map", "read_metadata_visibility", "write_optimal_actions", "read_optimal_actions"]
