"""Worker processes end with the process that started them, even when it is killed with SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])}


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                if int((p / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(p.name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _descendants(pid: int) -> set[int]:
    out, todo = set(), [pid]
    while todo:
        for c in _children(todo.pop()):
            out.add(c)
            todo.append(c)
    return out


def _kill_and_watch(parent: subprocess.Popen, pids: set[int], seconds: float = 20.0) -> list[int]:
    """SIGKILL the parent; the pids still alive after ``seconds`` (then killed here, by pid)."""
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.time() + seconds
    while time.time() < deadline and any(_alive(p) for p in pids):
        time.sleep(0.2)
    left = [p for p in pids if _alive(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


def _wait_for(cond, seconds: float = 60.0) -> None:
    deadline = time.time() + seconds
    while time.time() < deadline and not cond():
        time.sleep(0.2)
    assert cond(), "timed out"


pytestmark = [pytest.mark.slow, pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")]


@pytest.mark.parametrize("pdeathsig", [True, False], ids=["prctl", "watchdog"])
def test_a_worker_dies_with_its_killed_parent(pdeathsig):
    child = textwrap.dedent(f"""
        import os, sys, time
        import mtnav.processes as p
        if not {pdeathsig}:
            p._set_pdeathsig = lambda: False  # the portable fallback alone
        p.die_with_parent(int(sys.argv[1]))
        print("ready", flush=True)
        time.sleep(120)
    """)
    parent = textwrap.dedent("""
        import os, subprocess, sys, time
        c = subprocess.Popen([sys.executable, "-c", sys.argv[1], str(os.getpid())], stdout=subprocess.PIPE, text=True)
        assert c.stdout.readline().strip() == "ready"
        print(c.pid, flush=True)
        time.sleep(120)
    """)
    p = subprocess.Popen([sys.executable, "-c", parent, child], stdout=subprocess.PIPE, text=True, env=ENV)
    pid = int(p.stdout.readline())
    assert _alive(pid)
    assert _kill_and_watch(p, {pid}, seconds=10) == []


def test_killing_a_parallel_build_leaves_no_workers(tmp_path):
    out = tmp_path / "d"
    p = subprocess.Popen([sys.executable, "-m", "mtnav.cli.main", "data", "build", "--out", str(out), "--scenes",
                          "kitchen", "--workers", "2", "--episodes-per-scene", "0"], env=ENV,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for(lambda: len(_descendants(p.pid)) >= 3 and any(out.glob("FloorPlan*/*")))  # fork server + 2 workers
    pids = _descendants(p.pid)
    assert _kill_and_watch(p, pids) == []


def test_killing_an_a3c_trainer_leaves_no_workers(test_dataset):
    script = textwrap.dedent("""
        import sys, time
        from mtnav.train.a3c import A3CTrainer
        from mtnav.config.train_presets import train_config
        cfg = train_config("quick", [f"data={sys.argv[1]}", "trainer=a3c", "workers=1", "total_steps=10000000",
                                     "progress=false", "lstm_hidden=32", "fusion_channels=4"])
        t = A3CTrainer(cfg)
        stop, reports, procs = t._start()
        print(" ".join(str(w.pid) for w in procs), flush=True)
        while t.steps < 1:  # the worker is past its imports and training
            time.sleep(0.1)
        print("stepping", flush=True)
        time.sleep(120)
    """)
    p = subprocess.Popen([sys.executable, "-c", script, str(test_dataset)], stdout=subprocess.PIPE, text=True,
                         env=ENV)
    workers = {int(w) for w in p.stdout.readline().split()}
    assert len(workers) == 1 and p.stdout.readline().strip() == "stepping"
    assert _kill_and_watch(p, workers) == []


def test_killing_mtnav_train_procs_leaves_no_launcher_and_no_ranks(test_dataset, tmp_path):
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "mtnav.cli.main", "train", "quick", f"data={test_dataset}",
                          "num_envs=2", "rollout=5", "total_steps=100000000", "val_interval=0", "progress=false",
                          "lstm_hidden=32", "fusion_channels=4", "compile=off", "--procs", "2", "--run-dir", str(run)],
                         env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = run / "metrics" / "train.jsonl"
    # the launcher (torchrun's agent) and its 2 ranks, past their imports and training: rank 0 has logged an update
    _wait_for(lambda: len(_descendants(p.pid)) >= 3 and log.is_file() and log.stat().st_size > 0, seconds=120)
    pids = _descendants(p.pid)
    assert _kill_and_watch(p, pids, seconds=10) == []
