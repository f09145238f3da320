"""The field's goal instances against our world's: which objects each success map sees from somewhere.

The MT/DOA/HOZ val pickles name in ``task_data`` every instance of the goal type that the simulator (ai2thor
2.0.2) saw from some state of the scene. For each room type this prints how many of the (scene, objectId) pairs
they name exist in our scene, how many of those our success map sees from somewhere, and how many instances of
the same (scene, goal type) pairs our world sees that they never name.

    python benchmarks/goal_visibility.py EPISODES_DIR DATA [DATA ...]   # e.g. ../shared/data/thor/episodes data/ithor

objectIds encode positions, and objects moved between ai2thor 2.0.2 and 5.0, so only ids present in both count;
the JSON of every dataset's rows is the last line.
"""

from __future__ import annotations

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from mtnav.offline.episodes import read_episodes
from mtnav.offline.reader import OfflineDataset

ROOMS = ("kitchen", "living_room", "bedroom", "bathroom")


def field_goals(episodes_dir: Path) -> dict[str, dict[tuple[str, str], set[str]]]:
    """room -> (scene, goal type) -> the objectIds the field's val episodes name."""
    out: dict[str, dict[tuple[str, str], set[str]]] = {}
    for room in ROOMS:
        named: dict[tuple[str, str], set[str]] = defaultdict(set)
        for e in read_episodes(episodes_dir / f"{room}_val_22.pkl"):
            named[(e.scene, e.goal_object_type)].update(e.task_data)
        out[room] = named
    return out


def compare(named: dict[tuple[str, str], set[str]], data: OfflineDataset) -> dict[str, int]:
    rows = dict(named_pairs=0, in_our_scene=0, we_see=0, we_see_unnamed=0, scenes_missing=0)
    cache: dict[str, tuple[list[str], np.ndarray] | None] = {}
    for (scene, goal), ids in sorted(named.items()):
        if scene not in cache:
            cache[scene] = None
            if scene in data.scenes:
                sd = data.open_scene(scene)
                cache[scene] = (list(sd.object_ids), np.asarray(sd.object_visible, bool).any(axis=0))
        rows["named_pairs"] += len(ids)
        if cache[scene] is None:
            rows["scenes_missing"] += 1
            continue
        object_ids, seen = cache[scene]
        ours = {o for o, v in zip(object_ids, seen) if v and o.split("|")[0] == goal}
        present = ids & set(object_ids)
        rows["in_our_scene"] += len(present)
        rows["we_see"] += len(present & ours)
        rows["we_see_unnamed"] += len(ours - ids)
    return rows


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[-5], file=sys.stderr)
        return 2
    goals = field_goals(Path(argv[0]))
    result = {}
    for data_dir in argv[1:]:
        data = OfflineDataset(Path(data_dir))
        result[data_dir] = {room: compare(goals[room], data) for room in ROOMS}
        print(f"\n{data_dir}")
        print(f"{'room':<12} {'named':>6} {'in ours':>8} {'we see':>7} {'share':>6} {'we see, unnamed':>16}")
        for room, r in result[data_dir].items():
            share = 100 * r["we_see"] / max(r["in_our_scene"], 1)
            print(f"{room:<12} {r['named_pairs']:>6} {r['in_our_scene']:>8} {r['we_see']:>7} {share:>5.1f}% "
                  f"{r['we_see_unnamed']:>16}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
