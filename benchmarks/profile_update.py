"""Where one batched-trainer update's time goes (issue #12's profile): env step, policy step, update, the rest.

    python benchmarks/profile_update.py DATA [PRESET] [key=value ...]     e.g. data/ithor quick threads=1 compile=off
Under torchrun (`torchrun --nproc_per_node 2 benchmarks/profile_update.py DATA quick num_envs=16 threads=1`) each
rank trains its share and rank 0 prints the summed rate.
"""

from __future__ import annotations

import os
import sys
import time

import torch.distributed as dist

from mtnav.train.batched import BatchedTrainer
from mtnav.config.train_presets import train_config


def main(data: str, preset: str = "quick", *options: str, seconds: float = 10.0) -> None:
    if int(os.environ.get("WORLD_SIZE", "1")) > 1:
        dist.init_process_group("gloo")
    cfg = train_config(preset, [f"data={data}", "total_steps=1000000000", "progress=false", *options])
    tr = BatchedTrainer(cfg)
    for _ in range(2):  # warm-up (and compile)
        tr.collect()
        tr.update()
    spent = {"env": 0.0, "policy step": 0.0, "update": 0.0}

    def timed(name, fn):
        def run(*args, **kwargs):
            t = time.perf_counter()
            out = fn(*args, **kwargs)
            spent[name] += time.perf_counter() - t
            return out
        return run

    tr.env.step = timed("env", tr.env.step)
    tr.speed.step = timed("policy step", tr.speed.step)
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        tr.collect()
        timed("update", tr.update)()
        steps += cfg.rollout * cfg.num_envs * tr.world
    total = time.perf_counter() - t0
    if tr.rank == 0:
        print(f"{preset} ({'compiled' if tr.speed.compiled else 'eager'}, world {tr.world}): {steps / total:.0f} env steps/s, "
              f"{1000 * total / (steps / (cfg.rollout * cfg.num_envs * tr.world)):.1f} ms an update")
        for name, s in spent.items():
            print(f"  {name:12s} {100 * s / total:5.1f} %")
        print(f"  {'the rest':12s} {100 * (total - sum(spent.values())) / total:5.1f} %")
    if dist.is_initialized():
        dist.destroy_process_group()


if __name__ == "__main__":
    main(*sys.argv[1:])
