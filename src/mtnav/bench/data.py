"""``mtnav bench data``: build times, disk size, scene opening and per-state observation cost.

Figures (issue targets in brackets): the default 120-scene iTHOR build [≤ 10 min on 2 cores, ≤ 2 GB], the 75
RoboTHOR scenes [≤ 15 min], the 4-scene test dataset [≤ 10 s], opening a scene [≤ 0.5 s] and one state's full
observation, i.e. expanded image features plus the object matrix [≤ 50 µs]. ``--quick`` skips the two full builds.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from mtnav.offline.build import BuildOptions, build_dataset
from mtnav.testing.datasets import build_test_dataset
from mtnav.offline.reader import OfflineDataset


def _dir_size(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


def _timed_build(root: Path, scenes: list[str]) -> tuple[float, int, int]:
    t = time.perf_counter()
    report = build_dataset(root, BuildOptions(scenes=scenes), progress=False)
    return time.perf_counter() - t, _dir_size(root), report.states


def _open_and_observe(root: Path, scene: str, repeats: int = 5) -> tuple[float, float, float]:
    """Median open time (fresh reader, so nothing cached), and µs per state for the first and later visits."""
    opens = []
    for _ in range(repeats):
        t = time.perf_counter()
        data = OfflineDataset(root).open_scene(scene)
        opens.append(time.perf_counter() - t)
    rng = np.random.default_rng(0)
    states = rng.integers(0, data.num_states, size=2000)
    t = time.perf_counter()
    for s in states:
        data.resnet(int(s))
        data.object_matrix(int(s))
    first = (time.perf_counter() - t) / len(states) * 1e6
    t = time.perf_counter()
    for s in states:
        data.resnet(int(s))
        data.object_matrix(int(s))
    again = (time.perf_counter() - t) / len(states) * 1e6
    return statistics.median(opens), first, again


def bench_data(args: argparse.Namespace) -> dict:
    figures: dict = {"machine": f"{platform.machine()} {os.cpu_count()} cores", "python": platform.python_version()}
    with tempfile.TemporaryDirectory(prefix="mtnav-bench-") as tmp:
        tmp_path = Path(tmp)
        t = time.perf_counter()
        test_root = build_test_dataset(tmp_path / "test4")
        figures["test4_build_s"] = round(time.perf_counter() - t, 2)
        print(f"4-scene test dataset: built in {figures['test4_build_s']} s (target ≤ 10 s)")
        if not args.quick:
            for name, scenes, target in (("ithor", ["ithor"], "≤ 600 s, ≤ 2 GB"), ("robothor", ["robothor"], "≤ 900 s")):
                secs, size, states = _timed_build(tmp_path / name, scenes)
                figures[f"{name}_build_s"] = round(secs, 1)
                figures[f"{name}_disk_mb"] = round(size / 2**20, 1)
                figures[f"{name}_states"] = states
                print(f"{name}: {states} states built in {secs:.1f} s, {size / 2**20:.1f} MB on disk ({target})")
            root, scene = tmp_path / "ithor", "FloorPlan203"  # the largest iTHOR scene
        else:
            root, scene = test_root, "FloorPlan1"
        opened, first, again = _open_and_observe(root, scene)
        figures.update(open_scene_s=round(opened, 4), observe_first_us=round(first, 1), observe_us=round(again, 1),
                       open_scene=scene)
        print(f"open {scene}: {opened * 1e3:.1f} ms (≤ 500 ms); one state's observation: {first:.1f} µs on the "
              f"first visit, {again:.1f} µs after (≤ 50 µs)")
    return figures
