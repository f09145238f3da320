"""The training envs alone, in this process against K env worker processes: milliseconds a step of 32 envs.

    python benchmarks/env_workers.py [DATA] [NUM_ENVS] [K ...]     e.g. data/ithor 32 1 2

Random non-Done actions, 300 steps after 20 of warm-up, the quick preset's task. What a worker adds: its pipe
round trip, the copy of the observations into shared memory and out again, and the merge of ``info``.
"""

from __future__ import annotations

import functools
import sys
import time

import numpy as np

from mtnav.env.workers import WorkerVectorEnv
from mtnav.config.train_presets import train_config
from mtnav.train.envs import _worker_env, open_dataset, train_scenes


def ms_per_step(env, num_envs: int, steps: int = 300) -> float:
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.integers(0, 5, num_envs))
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.integers(0, 5, num_envs))
    return 1000 * (time.perf_counter() - t0) / steps


def main(data: str = "data/ithor", num_envs: str = "32", *workers: str) -> None:
    n = int(num_envs)
    cfg = train_config("quick", [f"data={data}"])
    factory = functools.partial(_worker_env, cfg, cfg.model_config(), tuple(train_scenes(open_dataset(data))))
    print(f"{n} envs, in this process: {ms_per_step(factory(n), n):.2f} ms a step")
    for k in [int(w) for w in workers] or [1, 2]:
        env = WorkerVectorEnv(factory, n, k)
        try:
            print(f"{n} envs, {k} env worker(s): {ms_per_step(env, n):.2f} ms a step")
        finally:
            env.close()


if __name__ == "__main__":
    main(*sys.argv[1:])
