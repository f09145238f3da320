"""``mtnav bench env``: steps per second of the single and the vector env, observation included, and memory.

Targets (issue #3): one environment on one core ≥ 20,000 steps/s; a vector of 64 environments ≥ 10,000
steps/s in all; one process holding every scene of the dataset ≤ 3 GB resident. The figures also split a step
into the feature expansion (``SceneData.resnet`` + ``object_matrix`` of one state, the dataset's cost) and the
task's own work, so a miss says which layer to speed up. Actions are uniform over the six actions (Done
included), the worst case for per-episode work.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from mtnav.env.scenes import SceneProvider
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.errors import DataError
from mtnav.offline.reader import OfflineDataset

TARGETS = {"single_steps_per_s": 20_000, "vector64_steps_per_s": 10_000, "rss_all_scenes_mb": 3 * 1024}
BENCH_SCENES = ("FloorPlan1", "FloorPlan201", "FloorPlan301", "FloorPlan401")  # built when no data is given
VECTOR_ENVS = 64


def rss_mb() -> float:
    """Resident memory of this process now (Linux /proc), else its peak (getrusage)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _time_single(env: ObjectNavEnv, seconds: float, seed: int = 0) -> float:
    env.reset(seed=seed)
    steps, t0 = 0, time.perf_counter()
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, size=4096).tolist()
    while True:
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
        steps += len(actions)
        if time.perf_counter() - t0 >= seconds:
            return steps / (time.perf_counter() - t0)


def _time_vector(env: VectorObjectNavEnv, seconds: float, seed: int = 0) -> float:
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n, steps, t0 = env.num_envs, 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        env.step(rng.integers(0, 6, size=n))
        steps += n
    return steps / (time.perf_counter() - t0)


def _feature_us(provider: SceneProvider, names: list[str], rng: np.random.Generator, n: int = 300) -> float:
    """Microseconds to expand one state's ResNet map and object matrix (what every single-env step pays)."""
    scenes = [provider[name] for name in names[:8]]
    t0 = time.perf_counter()
    for k in range(n):
        scene = scenes[k % len(scenes)]
        s = int(rng.integers(scene.num_states))
        scene.data.resnet(s)
        scene.data.object_matrix(s)
    return (time.perf_counter() - t0) / n * 1e6


def bench_env(data_dir: str | Path, seconds: float = 3.0, num_envs: int = VECTOR_ENVS) -> dict[str, Any]:
    """Measure, print readable figures and return them (flat dict, JSON-ready)."""
    rng = np.random.default_rng(0)
    base = rss_mb()
    dataset = OfflineDataset(data_dir)
    provider = SceneProvider(dataset)
    names = provider.names
    if not names:
        raise DataError(f"{data_dir}: the dataset has no complete scene")
    t0 = time.perf_counter()
    for name in names:  # hold every scene, as a training process does
        provider[name]
    load_s = time.perf_counter() - t0
    rss_all = rss_mb()
    cold_us = _feature_us(provider, names, rng)  # first expansions (stores may cache what they expand)
    single = _time_single(ObjectNavEnv(provider, train_scenes=names), seconds)
    # the same walk again: features the stores expanded the first time
    single_warm = _time_single(ObjectNavEnv(provider, train_scenes=names), seconds)
    vector = _time_vector(VectorObjectNavEnv(provider, num_envs, train_scenes=names), seconds)
    # the maps as cells (what the batched trainer reads from compact data: 49 row indices, not 100 KB a map)
    cells_env = VectorObjectNavEnv(provider, num_envs, train_scenes=names, cells=None)
    vector_cells = _time_vector(cells_env, seconds) if cells_env.cells else None
    feature_us = _feature_us(provider, names, np.random.default_rng(0))  # the same states again: warm
    vector_key = "vector64_steps_per_s" if num_envs == VECTOR_ENVS else f"vector{num_envs}_steps_per_s"
    out = {
        "scenes": len(names), "load_s": round(load_s, 2), "cores": os.cpu_count(),
        "single_steps_per_s": round(single), "single_steps_per_s_warm": round(single_warm),
        vector_key: round(vector),
        **({f"{vector_key.split('_')[0]}_cells_steps_per_s": round(vector_cells)} if vector_cells else {}),
        "feature_us_per_state": round(feature_us, 1), "feature_us_per_state_cold": round(cold_us, 1),
        "task_us_per_step": round(max(1e6 / single_warm - feature_us, 0.0), 1),
        "rss_all_scenes_mb": round(rss_all), "rss_before_mb": round(base),
        "rss_after_runs_mb": round(rss_mb()),  # feature caches of the stores grow with the states visited
    }
    for key, target in TARGETS.items():
        if key in out:
            out[f"{key}_target"] = target
            out[f"{key}_ok"] = bool(out[key] <= target) if key.startswith("rss") else bool(out[key] >= target)
    print(f"env bench on {data_dir}: {len(names)} scenes loaded in {load_s:.1f} s")
    print(f"  single env     {single:10,.0f} steps/s   (target {TARGETS['single_steps_per_s']:,}); "
          f"{single_warm:,.0f} on the same walk again")
    print(f"  vector x{num_envs:<5} {vector:10,.0f} steps/s   (target {TARGETS['vector64_steps_per_s']:,} for 64)")
    if vector_cells:
        print(f"  the same, maps as cells {vector_cells:,.0f} steps/s (what the batched trainer steps)")
    print(f"  per step: features {feature_us:.1f} us (dataset layer; {cold_us:.1f} us on first expansion), "
          f"task {out['task_us_per_step']:.1f} us")
    print(f"  resident memory with every scene: {rss_all:,.0f} MB (target <= {TARGETS['rss_all_scenes_mb']:,}), "
          f"{out['rss_after_runs_mb']:,} MB after the runs")
    return out


def bench_env_cli(args: argparse.Namespace) -> dict[str, Any]:
    """``mtnav bench env [--data DIR] [--quick]``: builds a 4-scene dataset when DIR is missing or not given
    (the memory target is about the whole 120-scene dataset: build it with ``mtnav data build`` and pass it)."""
    seconds = 0.5 if getattr(args, "quick", False) else 3.0
    data = getattr(args, "data", None)
    if data is not None and Path(data).is_dir():
        return bench_env(data, seconds)
    from mtnav.offline.build import BuildOptions, build_dataset  # only when a dataset has to be made

    if data is None:
        with tempfile.TemporaryDirectory(prefix="mtnav-bench-") as tmp:
            build_dataset(tmp, BuildOptions(source="thor", scenes=list(BENCH_SCENES), seed=0))
            return bench_env(tmp, seconds)
    build_dataset(data, BuildOptions(source="thor", scenes=list(BENCH_SCENES), seed=0))
    return bench_env(data, seconds)
