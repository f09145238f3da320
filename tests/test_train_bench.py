"""The train bench's env share, model-only ceiling and multi-rank rate, on the tiny test dataset."""

from __future__ import annotations

import time

from mtnav.train.batched import BatchedTrainer
from mtnav.train.bench import _steady, bench_procs
from mtnav.train.config import train_config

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
    rate, share = _steady(trainer, 0.5)
    elapsed = time.perf_counter() - t0
    assert trainer.env.step is slow_step  # the bench's timer is gone, what was there is back
    # the 2 warm-up updates are outside the window, every later step paid PAUSE inside it
    measured = calls[0] - 2 * trainer.cfg.rollout
    assert measured > 0 and measured % trainer.cfg.rollout == 0
    window = measured * trainer.cfg.num_envs / rate  # seconds of the measured window
    assert window < elapsed
    assert measured * PAUSE / window <= share < 1.0
    trainer.env.close()


def test_two_ranks_train_and_report_their_summed_rate(test_dataset):
    rate, env_share = bench_procs(str(test_dataset), 0.5, TINY[:-1], "quick", 2)
    assert rate > 0 and 0.0 < env_share < 1.0
