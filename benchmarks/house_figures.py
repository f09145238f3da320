"""Figures of the house for issue #34, to compare before and after a refactor (run it on both commits):

- how often one `mtnav train` parses ``key=value`` items (every module's binding of ``parse_items`` counted) and
  validates its training config;
- the files and functions one option (``lr``) passes through from the command line to the optimizer: every mtnav
  function called with an argument that carries it (the items, a mapping with the key, a training config or
  one of its sections), until the optimizer is made;
- how many lines one batched update takes to read;
- how many files under ``src/`` an example input plug-in needed (``examples/*``: the files naming its sensors).

    python benchmarks/house_figures.py [DATA]      (default: the 4-scene test dataset, built in /tmp if missing)
"""

from __future__ import annotations

import json
import re
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

import mtnav
from mtnav.testing.datasets import build_test_dataset

# The modules one batched A2C/PPO update runs through, from the loop to the loss and the optimizer step.
UPDATE_PATH = ("train/batched.py", "train/algos/base.py", "train/algos/a2c.py",
               "train/algos/ppo.py", "train/losses.py", "train/storage.py", "train/reduce.py", "speed/path.py")
SRC = Path(mtnav.__file__).parent
CARRIERS = ("TrainConfig", "RunConfig", "Algorithm", "Sections")


def _train(data: Path, tmp: str) -> None:
    from mtnav.cli.main import main

    main(["train", "quick", f"data={data}", "num_envs=4", "rollout=5", "total_steps=40", "val_episodes=1",
          "val_envs=2", "progress=false", "threads=1", "compile=off", "lr=0.0005", "--run-dir",
          str(Path(tmp) / "run")])


def config_passes(data: Path) -> dict[str, int]:
    """Calls of ``parse_items`` (through any module's binding) and of ``TrainConfig.validate`` in one train."""
    import mtnav.config.options as options
    from mtnav.config import train as config

    counts = {"parse_items": 0, "validate": 0}
    parse, validate = options.parse_items, config.TrainConfig.validate

    def counted_parse(*a, **k):
        counts["parse_items"] += 1
        return parse(*a, **k)

    def counted_validate(self):
        counts["validate"] += 1
        return validate(self)

    import mtnav.cli.main  # noqa: F401 - import the command line's modules before rebinding
    import mtnav.train.run  # noqa: F401
    bound = [m for m in list(sys.modules.values()) if getattr(m, "__name__", "").startswith("mtnav")
             and getattr(m, "parse_items", None) is parse]
    for m in bound:
        m.parse_items = counted_parse
    config.TrainConfig.validate = counted_validate
    try:
        with tempfile.TemporaryDirectory() as tmp:
            _train(data, tmp)
    finally:
        for m in bound:
            m.parse_items = parse
        config.TrainConfig.validate = validate
    return counts


def _carries(value: object) -> bool:
    if type(value).__name__ in CARRIERS:
        return True
    if isinstance(value, Mapping):
        return "lr" in value or isinstance(value.get("train"), Mapping) and "lr" in value["train"]
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, str) for v in value):
        return any(v.startswith("lr=") for v in value)
    return False


def option_path(data: Path) -> dict[str, int]:
    """The mtnav functions (and their files) called with an argument that carries ``lr``, from the command line
    until the optimizer is made."""
    import torch

    stops: list[tuple[str, str]] = []
    made = {"optimizer": False}
    adam_init = torch.optim.Adam.__init__

    def marking(self, *a, **k):
        made["optimizer"] = True
        return adam_init(self, *a, **k)

    def profile(frame, event, arg):
        if event != "call" or made["optimizer"]:
            return
        path = frame.f_code.co_filename
        if not path.startswith(str(SRC)):
            return
        code = frame.f_code
        names = code.co_varnames[:code.co_argcount + code.co_kwonlyargcount]
        if any(_carries(frame.f_locals.get(n)) for n in names):
            stops.append((path[len(str(SRC)) + 1:], code.co_name))

    torch.optim.Adam.__init__ = marking
    sys.setprofile(profile)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            _train(data, tmp)
    finally:
        sys.setprofile(None)
        torch.optim.Adam.__init__ = adam_init
    return {"option_calls": len(stops), "option_functions": len(set(stops)),
            "option_files": len({f for f, _ in stops})}


def update_lines() -> dict[str, int]:
    return {name: len((SRC / name).read_text().splitlines()) for name in UPDATE_PATH if (SRC / name).is_file()}


def input_files() -> dict[str, int]:
    """Files under src/ that name an example plug-in's sensors (what adding that input took in mtnav itself)."""
    examples = Path(__file__).resolve().parents[1] / "examples"
    names = set()
    for path in examples.glob("*/src/**/*.py"):
        names |= set(re.findall(r'Sensor\(\s*"(\w+)"', path.read_text()))
    hits = {p for p in SRC.rglob("*.py") for n in names if re.search(rf'["\']{n}["\']', p.read_text())}
    # where an env key is written out by name in the code: the files a key of the env's own had to be added to
    core = {p.relative_to(SRC).as_posix() for p in SRC.rglob("*.py")
            if re.search(r'"last_action_success"', p.read_text()) and "thinking/" not in p.as_posix()}
    return {"example_sensors": len(names), "src_files_naming_them": len(hits), "files_writing_a_core_key": len(core)}


def main(data: str | None = None) -> None:
    root = Path(data) if data else Path(tempfile.gettempdir()) / "mtnav-digest-data"
    if not (root / "manifest.json").exists():
        build_test_dataset(root)
    passes = config_passes(root)
    path = option_path(root)
    lines = update_lines()
    inputs = input_files()
    print(f"one `mtnav train`: parse_items ran {passes['parse_items']} times, TrainConfig.validate "
          f"{passes['validate']} times")
    print(f"the option lr reached {path['option_functions']} functions in {path['option_files']} files "
          f"({path['option_calls']} calls) before the optimizer was made")
    print(f"one batched update reads {sum(lines.values())} lines over {len(lines)} modules: "
          + ", ".join(f"{k} {v}" for k, v in lines.items()))
    print(f"the example plug-ins add {inputs['example_sensors']} input(s); files under src/ naming them: "
          f"{inputs['src_files_naming_them']} (a key of the env's own is written out in "
          f"{inputs['files_writing_a_core_key']} files)")
    print(json.dumps({**passes, **path, "update_lines": sum(lines.values()), "update_modules": len(lines), **inputs}))


if __name__ == "__main__":
    main(*sys.argv[1:2])
