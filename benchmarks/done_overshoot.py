"""How long a successful episode goes on after Done would already have succeeded (issue #32, "MT's paths").

For every success of a recorded evaluation (``mtnav eval ... --record --out EVAL.json``): the steps from the first
state where the target counts as found (the dataset's ``class_visible``: in view and within the success distance)
to the Done, and how many of them are MoveAheads. A policy that called Done at the first such state would lose
none of its SPL there.
    python benchmarks/done_overshoot.py DATA EVAL.json [...]
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from statistics import mean

from mtnav.constants import MOVE_AHEAD, TARGET_CLASSES
from mtnav.offline.reader import OfflineDataset


def overshoot(data: str, path: str) -> dict[str, float]:
    dataset = OfflineDataset(data)
    scenes: dict[str, tuple] = {}
    wins = [e for e in json.load(open(path))["episodes"] if e["success"] == 1.0]
    if wins and "steps" not in wins[0]:
        raise SystemExit(f"{path}: no recorded steps; evaluate with --record")
    after, moves = [], []
    for ep in wins:
        if ep["scene"] not in scenes:
            sd = dataset.open_scene(ep["scene"], with_features=False)
            scenes[ep["scene"]] = (sd, {k: i for i, k in enumerate(sd.keys)})
        sd, index = scenes[ep["scene"]]
        target = TARGET_CLASSES.index(ep["target"])
        keys, actions = ep["steps"]["keys"], ep["steps"]["actions"]
        done = len(actions) - 1  # the Done; keys[t] is the state action t was taken in
        first = next(t for t, k in enumerate(keys[:done + 1]) if sd.class_visible[index[k], target])
        after.append(done - first)
        moves.append(sum(a == MOVE_AHEAD for a in actions[first:done]))
    counts = Counter(after)
    return {"successes": len(wins), "steps_after": mean(after), "moves_after": mean(moves),
            "done_at_first": 100 * counts[0] / len(after), "common": counts.most_common(5)}


def main(data: str, paths: list[str]) -> None:
    print(f"{'eval':40s} successes | steps after Done would succeed | MoveAheads among them | Done at once %")
    for path in paths:
        o = overshoot(data, path)
        print(f"{path[-40:]:40s} {o['successes']:9d} | {o['steps_after']:30.2f} | {o['moves_after']:21.2f} | "
              f"{o['done_at_first']:13.1f}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
