"""The weights a seeded tiny training ends with, as one digest per trainer: run before and after a refactor of the
trainer, the two lines must be equal (issue #34's check that the house's second pass changes no result).

    python benchmarks/weights_digest.py [DATA]      (default: the 4-scene test dataset, built in /tmp if missing)
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from mtnav.testing.datasets import build_test_dataset
from mtnav.config.train_presets import train_config
from mtnav.train.run import train

TINY = ["num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1", "lstm_hidden=32",
        "fusion_channels=4", "compile=off", "ppo_minibatches=2", "total_steps=400"]


def main(data: str | None = None) -> None:
    root = Path(data) if data else Path(tempfile.gettempdir()) / "mtnav-digest-data"
    if not (root / "manifest.json").exists():
        build_test_dataset(root)
    for trainer in ("a2c", "ppo"):
        result = train(train_config("quick", [f"data={root}", *TINY, f"trainer={trainer}"]), write=False)
        print(trainer, result["param_digest"])


if __name__ == "__main__":
    main(*sys.argv[1:2])
