"""DistributedDataParallel under torchrun with 2 gloo processes on CPU: replicas stay identical."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

SCRIPT = """
import json, os, sys
from mtnav.config.train_presets import train_config
from mtnav.train.run import train
cfg = train_config("quick", [f"data={sys.argv[1]}", "num_envs=4", "rollout=10", "total_steps=240", "threads=1",
                             "val_episodes=2", "val_envs=2", "progress=false", "lstm_hidden=32", "fusion_channels=4"])
r = train(cfg, sys.argv[2])
with open(os.path.join(sys.argv[3], f"rank{os.environ['RANK']}.json"), "w") as f:
    json.dump({"digest": r["param_digest"], "steps": r["steps"], "episodes": r["episodes"],
               "checkpoint": r["checkpoint"]}, f)
"""


def test_two_gloo_ranks_keep_identical_replicas(test_dataset, tmp_path):
    script = tmp_path / "ddp.py"
    script.write_text(SCRIPT)
    # --standalone: the agent's store listens on a port the OS gives it, where a port found free beforehand could be
    # taken (under pytest-xdist, by another test's ranks) before the agent binds it
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2", str(script),
           str(test_dataset), str(tmp_path / "run"), str(tmp_path)]
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0, r1 = (json.loads((tmp_path / f"rank{k}.json").read_text()) for k in (0, 1))
    assert r0["digest"] == r1["digest"]
    assert r0["steps"] == r1["steps"] == 240  # 2 ranks x 4 envs x 10 steps per update, counted globally
    assert r0["episodes"] == r1["episodes"] > 0
    assert r0["checkpoint"] and Path(r0["checkpoint"]).is_file() and r1["checkpoint"] is None  # rank 0 writes


def test_procs_starts_its_own_ranks(test_dataset, tmp_path, capsys):
    """``mtnav train --procs 2`` relaunches itself under torchrun: one run folder, updates of 2 ranks' envs."""
    from mtnav.cli.main import main

    run = tmp_path / "run"
    tiny = [f"data={test_dataset}", "num_envs=4", "rollout=10", "total_steps=240", "val_episodes=2", "val_envs=2",
            "progress=false", "lstm_hidden=32", "fusion_channels=4"]
    assert main(["train", "quick", *tiny, "--procs", "2", "--run-dir", str(run)]) == 0
    summary = json.loads((run / "metrics" / "summary.json").read_text())
    assert summary["steps"] == 240 and (run / "checkpoints" / "best.pt").is_file()
    first = json.loads((run / "metrics" / "train.jsonl").read_text().splitlines()[0])
    assert first["step"] == 2 * 4 * 10  # one update: 10 steps of 4 envs on each of the 2 ranks
    capsys.readouterr()
    assert main(["train", "quick", *tiny, "trainer=a3c", "--procs", "2"]) != 0
    assert "--procs is for the batched trainers" in capsys.readouterr().err
