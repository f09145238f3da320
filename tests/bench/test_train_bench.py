"""The train bench's env share, model-only ceiling, compile warm-up and multi-rank rate, on the tiny test dataset."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import mtnav.speed.compile as compiled
from mtnav.train.batched import BatchedTrainer
from mtnav.bench.train import _steady, bench_procs
import pytest
from mtnav.config.train_presets import train_config

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}

TINY = ["num_envs=4", "rollout=5", "val_episodes=2", "val_envs=4", "progress=false", "threads=1", "compile=off",
        "lstm_hidden=32", "fusion_channels=4", "total_steps=1000000000"]
PAUSE = 0.01  # seconds added to every env step


def test_the_env_share_counts_the_time_in_env_step_and_the_step_is_restored(test_dataset):
    trainer = BatchedTrainer(train_config("quick", [f"data={test_dataset}", *TINY]))
    real_step, calls = trainer.env.step, [0]

    def slow_step(actions):  # a known cost on top of the env's own
        calls[0] += 1
        time.sleep(PAUSE)
        return real_step(actions)

    trainer.env.step = slow_step
    t0 = time.perf_counter()
    steady = _steady(trainer, 0.5)
    rate, share = steady.rate, steady.env_share
    elapsed = time.perf_counter() - t0
    assert steady.compile_s == 0.0 and steady.warmup_updates == 2  # an eager step: nothing to wait for
    assert trainer.env.step is slow_step  # the bench's timer is gone, what was there is back
    # the 2 warm-up updates are outside the window, every later step paid PAUSE inside it
    measured = calls[0] - 2 * trainer.cfg.rollout
    assert measured > 0 and measured % trainer.cfg.rollout == 0
    window = measured * trainer.cfg.num_envs / rate  # seconds of the measured window
    assert window < elapsed
    assert measured * PAUSE / window <= share < 1.0
    trainer.env.close()


def test_two_ranks_train_and_report_their_summed_rate(test_dataset):
    rate, env_share, compile_s = bench_procs(str(test_dataset), 0.5, TINY[:-1], "quick", 2)
    assert rate > 0 and 0.0 < env_share < 1.0 and compile_s == 0.0


class _CompilingTrainer:
    """A stand-in trainer whose updates take ``UPDATE_S`` and whose listed updates compile for a while first."""

    UPDATE_S = 0.01

    def __init__(self, clock: compiled.CompileClock, compiles: dict[int, float]) -> None:
        self.cfg = SimpleNamespace(rollout=1, num_envs=10)
        self.env = SimpleNamespace(step=lambda actions: None)
        self.governor = None
        self.clock, self.compiles, self.updates = clock, compiles, 0

    def collect(self) -> None:
        self.env.step(None)

    def update(self) -> None:
        self.updates += 1
        if self.updates in self.compiles:
            self.clock.start()
            time.sleep(self.compiles[self.updates])
            self.clock.end()
        time.sleep(self.UPDATE_S)


def test_the_bench_warms_up_until_compiling_is_over_and_leaves_a_later_compile_out_of_its_rate(monkeypatch):
    clock = compiled.CompileClock()
    import mtnav.speed.path as seam

    monkeypatch.setattr(seam, "compile_clock", lambda: clock)  # a clock the stand-in drives, torch's untouched
    # updates 1-3 compile (the step, then the backward, then a new thread count); the 7th recompiles in the window
    trainer = _CompilingTrainer(clock, {1: 0.05, 2: 0.05, 3: 0.05, 7: 0.6})
    t0 = time.perf_counter()
    steady = _steady(trainer, 0.2)
    elapsed = time.perf_counter() - t0
    assert steady.warmup_updates == 4  # the first update that compiled nothing ends the warm-up
    assert trainer.updates > 7  # the window went on past the recompile ...
    assert steady.window_compile_s >= 0.6 and steady.compile_s >= 0.75
    window = (trainer.updates - steady.warmup_updates) * 10 / steady.rate  # ... and its rate does not hold it
    assert 0.2 <= window < elapsed - 0.75


RANK = textwrap.dedent("""
    import datetime, sys, time, types
    import torch.distributed as dist
    import mtnav.bench.train as bench
    from mtnav.train.batched import BatchedTrainer
    from mtnav.config.train_presets import train_config

    rank, uri, data = int(sys.argv[1]), sys.argv[2], sys.argv[3]
    if rank == 1:  # a clock at half speed: on its own this rank would ask for twice the updates of rank 0
        bench.time = types.SimpleNamespace(perf_counter=lambda: time.perf_counter() / 2)
    dist.init_process_group("gloo", init_method=uri, rank=rank, world_size=2, timeout=datetime.timedelta(seconds=30))
    trainer = BatchedTrainer(train_config("quick", [f"data={data}", *sys.argv[4:]]))
    updates, update = [0], trainer.update

    def counted():
        updates[0] += 1
        return update()

    trainer.update = counted
    bench._steady(trainer, 1.0)
    trainer.env.close()
    print("updates", updates[0], flush=True)
    dist.destroy_process_group()
""")


def test_ranks_whose_clocks_disagree_end_the_window_at_the_same_update(test_dataset, tmp_path):
    # A loaded machine (pytest-xdist on 2 cores) delays one rank more than the other, so each rank's own clock
    # ends its window at another update: the rank that goes on waits for an all-reduce nobody else will join.
    uri = (tmp_path / "rendezvous").as_uri()
    ranks = [subprocess.Popen([sys.executable, "-c", RANK, str(r), uri, str(test_dataset), *TINY], env=ENV,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for r in range(2)]
    try:
        outs = [p.communicate(timeout=200) for p in ranks]
    finally:
        for p in ranks:
            p.kill()
    assert [p.returncode for p in ranks] == [0, 0], [err[-2000:] for _, err in outs]
    counts = {out.split()[-1] for out, _ in outs}
    assert len(counts) == 1, outs
