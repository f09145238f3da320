"""``mtnav train --procs N``: the ranks under ``torch.distributed.run``, tied to the ``mtnav train`` that asked.

Why: torchrun's agent and its ranks outlived a parent killed with -9 (or by the OOM killer): on 2 cores they went
on training all 400k steps into the run folder after the parent was gone (issue #25). So the agent runs in a
launcher process (``python -m mtnav.train.launch OWNER_PID TORCHRUN_ARGS...``) that dies with ``mtnav train``,
and every rank a torchrun agent starts dies with that agent (:func:`tie_rank_to_launcher`), both through
:func:`mtnav.processes.die_with_parent`. The ranks' own children (env workers, Inductor's compile sidecar) already
end with their rank.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Sequence

from mtnav.processes import die_with_parent

LAUNCHER_PID = "MTNAV_LAUNCHER_PID"  # set by the launcher for its ranks: the process they must die with


def rank_command(procs: int, preset: str, overrides: Sequence[str], run_dir: str | None, resume: bool,
                 owner: int) -> list[str]:
    """The launcher's command line: torchrun on this machine with ``procs`` ranks of ``mtnav train``."""
    cmd = [sys.executable, "-m", "mtnav.train.launch", str(owner), "--standalone", f"--nproc_per_node={procs}",
           "-m", "mtnav.cli.main", "train", preset, *overrides]
    cmd += ["--run-dir", str(run_dir)] if run_dir else []
    cmd += ["--resume"] if resume else []
    return cmd


def launch_ranks(procs: int, preset: str, overrides: Sequence[str], run_dir: str | None = None,
                 resume: bool = False) -> int:
    """Run ``mtnav train`` as ``procs`` one-thread ranks (unless ``threads=`` is given) and wait; their exit code."""
    overrides = list(overrides)
    if not any(o.startswith("threads=") for o in overrides):
        overrides.append("threads=1")
    cmd = rank_command(procs, preset, overrides, run_dir, resume, os.getpid())
    return subprocess.run(cmd, env={**os.environ, "OMP_NUM_THREADS": "1"}, check=False).returncode


def tie_rank_to_launcher() -> None:
    """In a rank that a torchrun agent started: exit when the agent does (its launcher's pid where it left it)."""
    if "TORCHELASTIC_RUN_ID" not in os.environ:  # not started by torchrun's agent
        return
    owner = os.environ.get(LAUNCHER_PID, "")
    die_with_parent(int(owner) if owner.isdigit() else None)


def main(argv: Sequence[str] | None = None) -> None:
    """The launcher: die with ``argv[0]`` (the pid of ``mtnav train``), then be torchrun with the rest."""
    argv = list(sys.argv[1:] if argv is None else argv)
    die_with_parent(int(argv[0]))
    os.environ[LAUNCHER_PID] = str(os.getpid())  # the ranks inherit it: the agent runs in this process
    from torch.distributed.run import main as torchrun

    torchrun(argv[1:])


if __name__ == "__main__":
    main()
