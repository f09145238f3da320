"""Where the steps of successful episodes go (issue #13, "why SPL lags SR"), from `mtnav eval` JSON files.

For each evaluation: among successes, the mean episode length L against the shortest L* (both counted in nodes,
the final Done included, as the field counts them), split at the first step the target was seen: steps before it,
and steps after it against the shortest path from there (L_Nav vs L*_Nav); plus collisions and revisits.
    python benchmarks/spl_analysis.py RUN/eval.json [...]
"""

from __future__ import annotations

import json
import sys
from statistics import mean


def analyse(path: str) -> dict[str, float]:
    episodes = json.load(open(path))["episodes"]
    wins = [e for e in episodes if e["success"] == 1.0]
    seen = [e for e in wins if e["first_seen"] >= 0 and e["nav_length"] >= 0]
    return {
        "sr": 100 * len(wins) / len(episodes), "spl": 100 * mean(e["spl"] for e in episodes),
        "L": mean(e["ep_length"] for e in wins), "L_best": mean(e["best_length"] for e in wins),
        "before_seen": mean(e["first_seen"] for e in seen),
        "L_nav": mean(e["nav_length"] for e in seen), "L_nav_best": mean(e["nav_best_length"] for e in seen),
        "seen_at_start": 100 * mean(e["first_seen"] == 0 for e in seen),
        "collisions": mean(e["collisions"] for e in wins), "revisits": mean(e["revisits"] for e in wins),
    }


def main(paths: list[str]) -> None:
    print("eval                                   SR    SPL   |  L   L*  | before seen | L_nav L*_nav | seen@0 % | bumps revisits")
    rows = []
    for p in paths:
        r = analyse(p)
        rows.append(r)
        print(f"{p[-38:]:38s} {r['sr']:5.1f} {r['spl']:5.1f}  | {r['L']:4.1f} {r['L_best']:4.1f} | {r['before_seen']:11.1f} | "
              f"{r['L_nav']:5.1f} {r['L_nav_best']:6.1f} | {r['seen_at_start']:8.1f} | {r['collisions']:5.1f} {r['revisits']:8.1f}")
    if len(rows) > 1:
        m = {k: mean(r[k] for r in rows) for k in rows[0]}
        print(f"{'mean':38s} {m['sr']:5.1f} {m['spl']:5.1f}  | {m['L']:4.1f} {m['L_best']:4.1f} | {m['before_seen']:11.1f} | "
              f"{m['L_nav']:5.1f} {m['L_nav_best']:6.1f} | {m['seen_at_start']:8.1f} | {m['collisions']:5.1f} {m['revisits']:8.1f}")


if __name__ == "__main__":
    main(sys.argv[1:])
