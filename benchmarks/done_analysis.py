"""Where SR and SPL go around the Done decision, from recorded evaluations (`mtnav eval --record`).

For successes: L - L* split into the steps beyond L* before the agent first stands in a goal-visible state (a
state from which a goal instance is visible: where Done would succeed) and the dwell there before Done. For
failures: how many are bump loops (>= 20 collided steps in a row), how many passed a goal-visible state. Then
the SR/SPL had Done been called at the first goal-visible state, and what the detector gave the agent there:
the share of goal-visible steps with no target detection, where the release's Done gate (0.58 x c) makes the
Done logit exactly 0; and the share of MoveAheads among the actions (of all episodes, of the failures).

    python benchmarks/done_analysis.py DATA EVAL.json [EVAL.json ...]

Counts follow the field: L and L* in nodes, the final Done included. The JSON of every file's row is the last line.
"""

from __future__ import annotations

import json
import sys
from statistics import mean, median

import numpy as np

from mtnav.constants import CLASS_INDEX, MOVE_AHEAD
from mtnav.offline.reader import OfflineDataset

BUMP_LOOP = 20


def _longest_run(flags: list[bool]) -> int:
    best = run = 0
    for f in flags:
        run = run + 1 if f else 0
        best = max(best, run)
    return best


def analyse(data: OfflineDataset, path: str) -> dict[str, float]:
    episodes = json.load(open(path))["episodes"]
    scenes: dict[str, object] = {}
    wins_before, wins_dwell, oracle_spl, conf_at_first, undetected = [], [], [], [], []
    fails = loops = fails_passed = oracle_wins = 0
    ahead_all, ahead_fail = [], []
    for e in episodes:
        if "steps" not in e:
            raise SystemExit(f"{path}: episode {e.get('episode_id')} has no steps: evaluate with --record")
        if e["scene"] not in scenes:
            scenes[e["scene"]] = data.open_scene(e["scene"])
        sd = scenes[e["scene"]]
        target = CLASS_INDEX[e["target"]] if isinstance(e["target"], str) else int(e["target"])
        visible = np.asarray(sd.class_visible, bool)[[sd.index[k] for k in e["steps"]["keys"]], target]
        acting = visible[:-1]  # the states the agent acted in (the last key is where its last action led)
        conf = np.asarray(e["steps"]["target_conf"])
        if acting.any():
            undetected.append(float(np.mean(conf[acting] <= 0)))
        first = int(np.argmax(acting)) if acting.any() else -1
        L, best = e["ep_length"], e["best_length"]
        ahead = float(np.mean(np.asarray(e["steps"]["actions"]) == MOVE_AHEAD))
        ahead_all.append(ahead)
        if e["success"] != 1.0:
            ahead_fail.append(ahead)
        if first >= 0:
            oracle_wins += 1
            oracle_spl.append(best / max(best, first + 1))
            conf_at_first.append(float(conf[first]))
        if e["success"] == 1.0:
            wins_before.append(first + 1 - best)
            wins_dwell.append(L - (first + 1))
        else:
            fails += 1
            loops += _longest_run(e["steps"]["collided"]) >= BUMP_LOOP
            fails_passed += first >= 0
    n = len(episodes)
    return {
        "episodes": n, "sr": 100 * len(wins_before) / n,
        "spl": 100 * mean(e["spl"] for e in episodes), "L": mean(e["ep_length"] for e in episodes if e["success"]),
        "L_best": mean(e["best_length"] for e in episodes if e["success"]),
        "excess_before_visible": mean(wins_before), "dwell": mean(wins_dwell),
        "failures": fails, "bump_loops": loops, "failures_passed_visible": fails_passed,
        "oracle_stop_sr": 100 * oracle_wins / n, "oracle_stop_spl": 100 * sum(oracle_spl) / n,
        "target_conf_at_first_visible_median": median(conf_at_first) if conf_at_first else 0.0,
        "undetected_share_of_visible_steps": 100 * mean(undetected) if undetected else 0.0,
        "move_ahead_share": 100 * mean(ahead_all), "move_ahead_share_failures": 100 * mean(ahead_fail or [0.0]),
    }


def main(argv: list[str]) -> int:
    if len(argv) < 2:
        print(__doc__.strip().splitlines()[-3], file=sys.stderr)
        return 2
    data = OfflineDataset(argv[0])
    rows = {p: analyse(data, p) for p in argv[1:]}
    print(f"{'eval':40s}   SR   SPL | beyond L* before visible / dwell | fails loops passed | "
          "Done at first visible SR/SPL | conf there | undetected %")
    for p, r in rows.items():
        print(f"{p[-40:]:40s} {r['sr']:5.1f} {r['spl']:5.1f} | {r['excess_before_visible']:14.1f} / "
              f"{r['dwell']:4.1f}      | {r['failures']:5d} {r['bump_loops']:5d} {r['failures_passed_visible']:6d} | "
              f"{r['oracle_stop_sr']:13.1f} / {r['oracle_stop_spl']:4.1f}  | {r['target_conf_at_first_visible_median']:10.2f} | "
              f"{r['undetected_share_of_visible_steps']:6.1f}")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
