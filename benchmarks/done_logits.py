"""The signs of a trained policy's logits around the Done gate, on val episodes.

The release's gate multiplies the Done logit by 0.58 x c (c: the target's detection confidence), so where the
target is not detected Done's logit is exactly 0 and a greedy agent calls Done whenever every other logit is
below 0. This prints, for steps with the target undetected and detected: the share of steps whose best non-Done
logit is negative (Done would win at 0), the mean best non-Done logit, the mean Done logit after the gate, and
which action holds the best non-Done logit.

    python benchmarks/done_logits.py DATA CHECKPOINT [CHECKPOINT ...] [--episodes N]   # N a room type, default 50
"""

from __future__ import annotations

import argparse
import json
from collections import Counter

import numpy as np
import torch

from mtnav.constants import ACTIONS, DONE
from mtnav.contracts import CONFIDENCE_COLUMN, TARGET_INDICATOR_COLUMN
from mtnav.evaluation.runner import evaluate


def logit_signs(data: str, checkpoint: str, episodes: int) -> dict[str, object]:
    from mtnav.models import policy as policy_module

    rows: list[tuple[float, np.ndarray]] = []
    forward = policy_module.ThinkingPolicy.forward

    def recording(self, obs, hidden, masks=None):
        out = forward(self, obs, hidden, masks)
        conf = (obs["objects"][..., CONFIDENCE_COLUMN] * obs["objects"][..., TARGET_INDICATOR_COLUMN]).amax(-1)
        for c, l in zip(conf.tolist(), out[0].detach().float().numpy()):
            rows.append((c, l))
        return out

    policy_module.ThinkingPolicy.forward = recording
    try:
        evaluate(data, checkpoint, "val", episodes=episodes, seed=0)
    finally:
        policy_module.ThinkingPolicy.forward = forward
    out: dict[str, object] = {}
    for name, pick in (("undetected", lambda c: c <= 0), ("detected", lambda c: c > 0)):
        sel = [l for c, l in rows if pick(c)]
        if not sel:
            continue
        logits = np.stack(sel)
        others = np.delete(logits, DONE, axis=1)
        best = others.max(axis=1)
        argbest = Counter(ACTIONS[i if i < DONE else i + 1] for i in others.argmax(axis=1))
        out[name] = {"steps": len(sel), "best_other_negative_pct": float(100 * np.mean(best < 0)),
                     "best_other_mean": float(best.mean()), "done_mean": float(logits[:, DONE].mean()),
                     "done_chosen_pct": float(100 * np.mean(logits.argmax(axis=1) == DONE)),
                     "best_other_action": {k: round(100 * v / len(sel), 1) for k, v in argbest.most_common()}}
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    p.add_argument("data")
    p.add_argument("checkpoints", nargs="+")
    p.add_argument("--episodes", type=int, default=50)
    args = p.parse_args()
    torch.set_num_threads(1)
    result = {c: logit_signs(args.data, c, args.episodes) for c in args.checkpoints}
    for c, r in result.items():
        print(c)
        for name, v in r.items():
            print(f"  target {name:10s}: {v['steps']:6d} steps, best other logit < 0 in {v['best_other_negative_pct']:5.1f} %,"
                  f" mean {v['best_other_mean']:6.2f}; Done logit mean {v['done_mean']:6.2f}, chosen {v['done_chosen_pct']:4.1f} %;"
                  f" best other: {v['best_other_action']}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
