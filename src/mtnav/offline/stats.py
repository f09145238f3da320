"""``mtnav data stats``: per room type, how big a dataset's world is and how far its goals lie, and how well an
episode list made elsewhere (the released val lists, ai2thor 2.0.2) fits it: starts on the grid as they are,
snapped to the nearest state, or skipped because no state sees the goal."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from mtnav.constants import CLASS_INDEX
from mtnav.offline.episodes import EPISODE_ROOMS, read_episodes, resolve_episodes
from mtnav.offline.reader import OfflineDataset


def world_stats(ds: OfflineDataset) -> dict[str, dict]:
    """Per room type: scenes, states, (state, class) pairs with the class visible, and the mean shortest path
    (nodes, Done included) from a state looking straight ahead to the nearest view of each class present in its
    scene (pairs that can reach it)."""
    acc: dict[str, dict] = defaultdict(lambda: {"scenes": 0, "states": 0, "visible": 0, "path_sum": 0.0, "pairs": 0})
    for name in ds.scenes:
        data = ds.open_scene(name, with_features=False)
        a = acc[ds.room_type(name) or "unknown"]
        a["scenes"] += 1
        a["states"] += data.num_states
        a["visible"] += int(data.class_visible.sum())
        level = data.poses[:, 3] == 0
        d = data.dist[data.present_classes()][:, level].astype(np.float64)
        ok = d >= 1
        a["path_sum"] += float(d[ok].sum())
        a["pairs"] += int(ok.sum())
    return {room: {"scenes": a["scenes"], "states": a["states"], "visible": a["visible"],
                   "mean_path": a["path_sum"] / a["pairs"] if a["pairs"] else float("nan")}
            for room, a in sorted(acc.items(), key=lambda kv: EPISODE_ROOMS.index(kv[0])
                                  if kv[0] in EPISODE_ROOMS else 99)}


def episode_fit(ds: OfflineDataset, folder: str | Path, split: str = "val", per_room: int | None = 250) -> dict:
    """Per room type of the lists ``{room}_{split}_22.pkl`` (or .json) in ``folder``, the first ``per_room``
    entries: listed, on the grid (start state present and the goal reachable), snapped, skipped, unknown scene,
    and the mean shortest path of the runnable ones."""
    folder = Path(folder)
    out = {}
    for room in EPISODE_ROOMS:
        path = next((p for p in (folder / f"{room}_{split}_22.json", folder / f"{room}_{split}_22.pkl")
                     if p.is_file()), None)
        if path is None:
            continue
        entries = read_episodes(path)[:per_room]
        known = [e for e in entries if e.scene in ds.scenes]
        on_grid = 0
        for e in known:
            data = ds.open_scene(e.scene, with_features=False)
            s = data.index.get(e.state, -1)
            on_grid += s >= 0 and data.dist[CLASS_INDEX[e.goal_object_type], s] >= 1
        res = resolve_episodes(known, lambda s: ds.open_scene(s, with_features=False), warn=False)
        lengths = [e.best_length for e in res.episodes]
        out[room] = {"listed": len(entries), "unknown_scene": len(entries) - len(known), "on_grid": int(on_grid),
                     "snapped": res.snapped, "skipped": len(res.skipped),
                     "mean_path": float(np.mean(lengths)) if lengths else float("nan")}
    return out


__all__ = ["world_stats", "episode_fit"]
