"""How long a successful episode goes on after Done would already have succeeded (issue #32, "MT's paths").

For every success of a recorded evaluation (``mtnav eval ... --record --out EVAL.json``): the steps from the first
state where the target counts as found (the dataset's ``class_visible``: in view and within the success distance)
to the Done, and how many of them are MoveAheads. A policy that called Done at the first such state would lose
none of its SPL there. Then the cue it has: the target's detection confidence (recorded per step) at that first
state and at the Done, and over every visited state, how often Done would succeed where the confidence is at least
0.6 or 0.8.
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
    episodes = json.load(open(path))["episodes"]
    if episodes and "steps" not in episodes[0]:
        raise SystemExit(f"{path}: no recorded steps; evaluate with --record")
    wins = [e for e in episodes if e["success"] == 1.0]
    after, moves, conf_first, conf_done = [], [], [], []
    visited: dict[bool, list[float]] = {True: [], False: []}  # success-able or not -> the target's confidence
    for ep in episodes:
        if ep["scene"] not in scenes:
            sd = dataset.open_scene(ep["scene"], with_features=False)
            scenes[ep["scene"]] = (sd, {k: i for i, k in enumerate(sd.keys)})
        sd, index = scenes[ep["scene"]]
        target = TARGET_CLASSES.index(ep["target"])
        keys, actions, conf = ep["steps"]["keys"], ep["steps"]["actions"], ep["steps"]["target_conf"]
        for k, c in zip(keys, conf):  # conf[t]: the target's detection in the state action t was taken in
            visited[bool(sd.class_visible[index[k], target])].append(c)
        if ep["success"] != 1.0:
            continue
        done = len(actions) - 1  # the Done; keys[t] is the state action t was taken in
        first = next(t for t, k in enumerate(keys[:done + 1]) if sd.class_visible[index[k], target])
        after.append(done - first)
        conf_first.append(conf[first])
        conf_done.append(conf[done])
        moves.append(sum(a == MOVE_AHEAD for a in actions[first:done]))
    counts = Counter(after)

    def precision(threshold: float) -> float:  # % of visited states at >= threshold where Done would succeed
        yes, no = (sum(c >= threshold for c in visited[v]) for v in (True, False))
        return 100 * yes / max(yes + no, 1)

    return {"successes": len(wins), "steps_after": mean(after), "moves_after": mean(moves),
            "done_at_first": 100 * counts[0] / len(after), "common": counts.most_common(5),
            "conf_first": mean(conf_first), "conf_done": mean(conf_done),
            "missed": 100 * sum(c <= 0 for c in visited[True]) / max(len(visited[True]), 1),
            "precision_06": precision(0.6), "precision_08": precision(0.8)}


def main(data: str, paths: list[str]) -> None:
    print(f"{'eval':32s} wins | steps after | MoveAheads | at once % | conf first / at Done | undetected % | "
          "Done succeeds at conf>=0.6 / 0.8 %")
    for path in paths:
        o = overshoot(data, path)
        print(f"{path[-32:]:32s} {o['successes']:4d} | {o['steps_after']:11.2f} | {o['moves_after']:10.2f} | "
              f"{o['done_at_first']:9.1f} | {o['conf_first']:9.2f} / {o['conf_done']:.2f} | {o['missed']:12.1f} | "
              f"{o['precision_06']:.1f} / {o['precision_08']:.1f}")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
