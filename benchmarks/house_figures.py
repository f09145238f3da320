"""Figures of the house for issue #34, to compare before and after a refactor: how often one `mtnav train` parses
and validates its configuration, and how many lines one batched update takes to read.

    python benchmarks/house_figures.py [DATA]      (default: the 4-scene test dataset, built in /tmp if missing)
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

import mtnav
from mtnav.testing.datasets import build_test_dataset

# The modules one batched A2C/PPO update runs through, from the loop to the loss and the optimizer step.
UPDATE_PATH = ("train/batched.py", "train/algos/base.py", "train/algos/a2c.py", "train/algos/ppo.py",
               "train/losses.py", "train/storage.py", "train/reduce.py", "speed/path.py")


def config_passes(data: Path) -> dict[str, int]:
    """Calls of the options parser and of TrainConfig.validate during one tiny `mtnav train` (in this process)."""
    import mtnav.config.options as options
    from mtnav.cli.main import main
    from mtnav.config import train as config

    counts = {"parse_items": 0, "validate": 0}
    parse, validate = options.parse_items, config.TrainConfig.validate

    def counted_parse(*a, **k):
        counts["parse_items"] += 1
        return parse(*a, **k)

    def counted_validate(self):
        counts["validate"] += 1
        return validate(self)

    options.parse_items = counted_parse
    config.parse_items = counted_parse
    config.TrainConfig.validate = counted_validate
    try:
        with tempfile.TemporaryDirectory() as tmp:
            main(["train", "quick", f"data={data}", "num_envs=4", "rollout=5", "total_steps=40", "val_episodes=1",
                  "val_envs=2", "progress=false", "threads=1", "compile=off", "--run-dir", str(Path(tmp) / "run")])
    finally:
        options.parse_items, config.parse_items, config.TrainConfig.validate = parse, parse, validate
    return counts


def update_lines() -> dict[str, int]:
    root = Path(mtnav.__file__).parent
    return {name: len((root / name).read_text().splitlines()) for name in UPDATE_PATH if (root / name).is_file()}


def main(data: str | None = None) -> None:
    root = Path(data) if data else Path(tempfile.gettempdir()) / "mtnav-digest-data"
    if not (root / "manifest.json").exists():
        build_test_dataset(root)
    passes = config_passes(root)
    lines = update_lines()
    print(f"one `mtnav train`: the options parser ran {passes['parse_items']} times, TrainConfig.validate "
          f"{passes['validate']} times")
    print(f"one batched update reads {sum(lines.values())} lines over {len(lines)} modules: "
          + ", ".join(f"{k} {v}" for k, v in lines.items()))
    print(json.dumps({**passes, "update_lines": sum(lines.values()), "update_modules": len(lines)}))


if __name__ == "__main__":
    main(*sys.argv[1:2])
