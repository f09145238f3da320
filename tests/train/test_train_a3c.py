"""The A3C trainer: Hogwild workers update the shared model; a crashed or killed worker stops the run cleanly."""

from __future__ import annotations

import os
import shutil
import signal
import time

import pytest
import torch

from mtnav.train.a3c import A3CTrainer
from mtnav.train.common import TrainingError
from mtnav.config.train_presets import train_config

pytestmark = pytest.mark.slow

TINY = ["trainer=a3c", "workers=2", "a3c_rollout=20", "progress=false", "lstm_hidden=32", "fusion_channels=4"]


def test_workers_update_the_shared_model(test_dataset):
    t = A3CTrainer(train_config("quick", [f"data={test_dataset}", "total_steps=300", *TINY]))
    before = torch.cat([p.detach().flatten() for p in t.model.parameters()]).clone()
    out = t.train()
    after = torch.cat([p.detach().flatten() for p in t.model.parameters()])
    assert out["steps"] >= 300 and out["episodes"] > 0
    assert torch.isfinite(after).all() and not torch.equal(before, after)
    assert t.adam_state[0]["step"].item() > 0  # the shared Adam moments were used


def test_a_worker_error_is_reported(test_dataset, tmp_path):
    data = shutil.copytree(test_dataset, tmp_path / "data")
    t = A3CTrainer(train_config("quick", [f"data={data}", "total_steps=100000", *TINY, "workers=1"]))
    shutil.rmtree(data)  # the workers open the dataset themselves: they fail
    start = time.perf_counter()
    with pytest.raises(TrainingError, match="A3C worker [01] crashed"):
        t.train()
    assert time.perf_counter() - start < 60


def test_a_killed_worker_stops_the_run(test_dataset):
    t = A3CTrainer(train_config("quick", [f"data={test_dataset}", "total_steps=100000", *TINY]))
    stop, reports, procs = t._start()
    try:
        os.kill(procs[1].pid, signal.SIGKILL)
        procs[1].join(timeout=20)
        with pytest.raises(TrainingError, match="worker 1 .*exited with code -9"):
            t._drain(reports, procs)
    finally:
        t._stop(stop, procs)
    assert not any(p.is_alive() for p in procs)
