"""Every command the README shows is run here, in the README's order, on the 4-scene data, so none can rot.

Each command runs as written, in a fresh folder whose ``data/ithor`` is a copy of the 4-scene test dataset, with
only the changes that make it small (:data:`SHRINK`): fewer steps and episodes, the 4 scenes instead of 120, the
tiny report preset instead of a 30-minute one. A README command without a rule here fails the test, so a new
command in the README is a new check.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
from pathlib import Path

import numpy as np

import pytest
from mtnav.constants import TARGET_CLASSES

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
SCENES = ["--scenes", "FloorPlan1", "FloorPlan402", "FloorPlan21", "FloorPlan424"]
TINY_TRAIN = ["total_steps=640", "num_envs=8", "rollout=8", "val_episodes=2", "val_envs=4", "progress=false",
              "threads=1", "compile=off", "lstm_hidden=32", "fusion_channels=4"]
TINY_REPORT = str(ROOT / "tests" / "data" / "report_tiny.yaml")  # the report presets' stand-in
NOT_RUN = ("pip install", "python -m pytest")  # the set-up CI runs, and this suite itself
# a README command's first words -> (what its words are replaced by, what is added): the least that makes it small
SHRINK: dict[str, tuple[dict[str, str], list[str]]] = {
    "mtnav quickstart": ({}, [*SCENES, "--train-steps", "640", "--episodes", "2"]),
    "mtnav data build": ({}, SCENES),
    "mtnav train": ({}, TINY_TRAIN),
    "mtnav eval": ({"250": "2"}, []),
    "mtnav viz summary": ({}, []),
    "mtnav report plateau --plan": ({}, []),
    "mtnav report release --plan": ({}, []),
    "mtnav report plateau --embeddings": ({"plateau": TINY_REPORT, "GLOVE.hdf5": "glove.300d.txt"},
                                          ["--out", "reports/tiny"]),
    "mtnav report standard": ({"standard": TINY_REPORT, "GLOVE.hdf5": "glove.300d.txt"}, ["--out", "reports/tiny"]),
    "mtnav experiment list": ({}, []),
    "mtnav config show": ({}, []),
}


def readme_commands() -> list[str]:
    """The commands of the README's ``bash`` blocks, comments removed, in order."""
    text = (ROOT / "README.md").read_text()
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split(" #", 1)[0].strip()
            if line and not line.startswith("#"):
                commands.extend(part.strip() for part in line.split("&&"))
    return commands


def _rule(command: str) -> tuple[dict[str, str], list[str]] | None:
    for prefix, rule in sorted(SHRINK.items(), key=lambda kv: -len(kv[0])):
        if command.startswith(prefix):
            return rule
    return None


def test_every_readme_command_has_a_rule_here():
    commands = readme_commands()
    assert any(c.startswith("mtnav train") for c in commands) and any(c.startswith("mtnav eval") for c in commands)
    missing = [c for c in commands if not c.startswith(NOT_RUN) and _rule(c) is None]
    assert not missing, f"README commands this test does not run: {missing}; add a rule to SHRINK"


def test_the_readme_commands_run(test_dataset, tmp_path):
    shutil.copytree(test_dataset, tmp_path / "data" / "ithor")
    rng = np.random.default_rng(0)  # a GloVe text file for the zero-shot rows: a 300-d vector per class name
    (tmp_path / "glove.300d.txt").write_text("".join(
        f"{c} " + " ".join(f"{v:.4f}" for v in rng.normal(size=300)) + "\n" for c in TARGET_CLASSES))
    env = {**os.environ, "MTNAV_NO_DOWNLOAD": "1"}
    for command in readme_commands():
        if command.startswith(NOT_RUN):
            continue
        words, extra = _rule(command)
        argv = [words.get(w, w) for w in shlex.split(command)] + extra
        done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{command}\n{done.stderr[-3000:]}"
    # what the commands promise to leave behind
    assert (tmp_path / "runs" / "mt" / "checkpoints" / "best.pt").is_file()
    assert (tmp_path / "runs" / "doa" / "config.yaml").is_file() and (tmp_path / "val.json").is_file()
    assert (tmp_path / "reports" / "tiny" / "report.md").is_file()
