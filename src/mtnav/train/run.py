"""``train(cfg, run_dir, resume)``: set up the run folder (and torch.distributed under torchrun), pick the trainer.

Under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) the process group is joined with gloo on CPU and NCCL on
GPU; each rank takes ``cuda:LOCAL_RANK``. Rank 0 writes ``config.yaml``; rank 0 decides the run folder and broadcasts it
(with the config, so a resumed run's saved config reaches every rank).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from mtnav.errors import AlreadyExistsError, MissingFileError, NotAFolderError
from mtnav.fileio import run_lock
from mtnav.config.options import flat
from mtnav.train.common import latest_run_dir, new_run_dir
from mtnav.config.train import (
    TrainConfig, TrainConfigError, check_rollout_memory, read_config, run_tree, write_config,
)

log = logging.getLogger(__name__)

# Keys a resumed run may change (how long it runs and how it reports); all else must match the run's config. The
# stopping rule's keys are among them, so a finished run can be extended under a longer rule.
RESUMABLE_CHANGES = ("total_steps", "total_episodes", "min_steps", "plateau_window", "plateau_delta", "val_interval",
                     "val_episodes", "ckpt_interval", "keep_last", "log_interval", "progress", "device", "threads",
                     "data", "workers", "image_cells")


def run_folder(cfg: TrainConfig, run_dir: str | Path | None, resume: bool, root: str | Path = "runs") -> Path:
    """The folder a run writes: ``--run-dir``, a new ``runs/<name>/<time>``, or (resuming) the newest run."""
    if run_dir is not None and Path(run_dir).exists() and not Path(run_dir).is_dir():
        raise NotAFolderError(f"--run-dir {run_dir}: is a file, not a run folder")
    if not resume:
        return Path(run_dir) if run_dir is not None else new_run_dir(cfg, root)
    path = Path(run_dir) if run_dir is not None else latest_run_dir(cfg, root)
    if not path.is_dir():
        raise MissingFileError(f"--resume: {path}: no such run folder")
    return path


def resolve_run(cfg: TrainConfig, run_dir: str | Path | None, resume: bool, changed: dict[str, Any] | None = None,
                root: str | Path = "runs") -> tuple[TrainConfig, Path]:
    """The run's config and folder: a new folder, or the resumed one with its own config (plus allowed changes).

    A resumed run takes its saved config, ``data`` included, so ``--resume`` needs no options repeated. The run's
    config is the one its newest checkpoint stores (:func:`resumed_config`): ``config.yaml`` is only its copy.
    """
    path = run_folder(cfg, run_dir, resume, root)
    if not resume:
        if (path / "config.yaml").exists():
            raise AlreadyExistsError(f"--run-dir {path}: already holds a run; add --resume to continue it, or give "
                                     "another --run-dir")
        return cfg, path
    saved = resumed_config(path)
    changes = dict(changed or {})
    refused = sorted(k for k in changes if k not in RESUMABLE_CHANGES and changes[k] != getattr(saved, k))
    if refused:
        raise TrainConfigError(f"--resume: option(s) {', '.join(refused)} differ from the run's config "
                               f"({path / 'config.yaml'}); only {', '.join(RESUMABLE_CHANGES)} may change")
    return saved.replace(**{k: v for k, v in changes.items() if k in RESUMABLE_CHANGES}), path


def resumed_config(path: Path) -> TrainConfig:
    """The config a resumed run goes on with: its newest checkpoint's, where it has one.

    ``config.yaml`` is a copy for people to read, and a damaged or edited copy must not retrain the run under other
    rules. Where it disagrees with the checkpoint on anything a resume may not change (or does not read at all),
    the checkpoint wins: a warning names the keys, the file is set aside as ``config.yaml.broken`` and rewritten
    from the checkpoint. What a resume may change (its length, validation, threads, ...) is taken from the file
    where the file gives it, since a resume that changed it may have been stopped before its next checkpoint.
    Without a checkpoint the file is all there is (the run starts from its first step anyway).
    """
    from mtnav.train.state import load_latest_train_state

    yaml_path = path / "config.yaml"
    found = load_latest_train_state(path / "checkpoints")
    stored = (found[1].get("extra") or {}).get("train_config") if found else None
    if stored is None:
        return read_config(yaml_path)
    try:
        truth = TrainConfig.from_dict(stored)
    except TrainConfigError as e:
        raise TrainConfigError(f"{found[0]}: its run config does not read ({e})") from None
    try:
        saved, given = read_config(yaml_path), train_keys(yaml_path)
    except (TrainConfigError, MissingFileError) as e:
        saved, given, why = None, set(), str(e)
    if saved is not None:
        diffs = [k for k in config_differences(saved, truth) if k.removeprefix("train.") not in RESUMABLE_CHANGES]
        if not diffs:
            return truth.replace(**{k: getattr(saved, k) for k in RESUMABLE_CHANGES if k in given})
        why = f"it differs from the checkpoint in {', '.join(diffs[:8])}{' ...' if len(diffs) > 8 else ''}"
    if yaml_path.exists():
        broken = yaml_path.with_name(yaml_path.name + ".broken")
        os.replace(yaml_path, broken)
        log.warning("%s: %s; the run goes on with its checkpoint's config (%s), config.yaml is rewritten from it "
                    "and the old file kept as %s", yaml_path, why, found[0].name, broken.name)
    return truth


def train_keys(yaml_path: Path) -> set[str]:
    """The keys of a ``config.yaml``'s ``train`` section (what the file itself gives)."""
    import yaml

    data = yaml.safe_load(yaml_path.read_text())
    return set(data.get("train") or {}) if isinstance(data, dict) else set()


def config_differences(a: TrainConfig, b: TrainConfig) -> list[str]:
    """The dotted paths (``train.lr``, ``task.collisions``, ``model.options.search.dim``) where two runs differ."""
    fa, fb = flat(run_tree(a)[0]), flat(run_tree(b)[0])
    return [k for k in dict.fromkeys([*fa, *fb]) if fa.get(k) != fb.get(k)]


# Each trainer= by its class (imported when used); both implement mtnav.train.hooks.Trainer.
TRAINER_CLASSES = {"a2c": "mtnav.train.batched:BatchedTrainer", "ppo": "mtnav.train.batched:BatchedTrainer",
                   "a3c": "mtnav.train.a3c:A3CTrainer"}


def trainer_class(name: str) -> type:
    """The class that trains ``trainer=name``: ``cls(cfg, run_dir, resume=...).train()``."""
    module, _, attr = TRAINER_CLASSES[name].partition(":")
    return getattr(importlib.import_module(module), attr)


def _init_distributed(cfg: TrainConfig) -> bool:
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1 or dist.is_initialized():
        return False
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    if use_cuda:
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    return True


def _resolve_on_rank0(cfg: TrainConfig, run_dir: str | Path | None, resume: bool,
                      changed: dict[str, Any] | None, stack: contextlib.ExitStack) -> tuple[TrainConfig, Path]:
    """Rank 0 decides the config and folder, takes the folder's one-writer lock (held in ``stack``) and writes
    config.yaml; the other ranks receive them (a single process keeps its config object: no dict round trip)."""
    rank0 = not dist.is_initialized() or dist.get_rank() == 0
    box: list[Any] = [None, None, None]
    if rank0:
        try:
            path = run_folder(cfg, run_dir, resume)
            stack.enter_context(run_lock(path, "mtnav train"))
            cfg, folder = resolve_run(cfg, path, resume, changed)
            if resume:  # the run's own config, read just now; before its config.yaml is rewritten
                check_run_options(cfg)
            for sub in ("checkpoints", "tb", "metrics"):
                (folder / sub).mkdir(parents=True, exist_ok=True)
            write_config(folder / "config.yaml", cfg)
            box = [cfg.to_dict(), str(folder), None]
        except Exception as e:  # noqa: BLE001 — every rank must learn of it, or the others hang
            box = [None, None, e]
    if dist.is_initialized():
        dist.broadcast_object_list(box, src=0)
    if box[2] is not None:
        raise box[2]
    if rank0:  # the object itself; only the other ranks rebuild it from what rank 0 sent
        return cfg, Path(box[1])
    return TrainConfig.from_dict(box[0]), Path(box[1])


def check_run_options(cfg: TrainConfig) -> None:
    """What the config cannot know by itself: the dataset exists, the device is there, the rollout fits in memory."""
    from mtnav.train.common import pick_device
    from mtnav.train.envs import open_dataset

    check_rollout_memory(cfg.num_envs, cfg.rollout, cfg.trainer)
    open_dataset(cfg.data)
    pick_device(cfg.device)


def train(cfg: TrainConfig, run_dir: str | Path | None = None, resume: bool = False,
          changed: dict[str, Any] | None = None, write: bool = True) -> dict[str, Any]:
    """Train ``cfg``; ``write=False`` keeps everything in memory (no run folder)."""
    if not resume:  # a missing dataset or device is refused before any run folder is made (a resumed run's
        check_run_options(cfg)  # own config, with its data=, is checked once it is read)
    started_dist = _init_distributed(cfg)
    try:
        return _train(cfg, run_dir, resume, changed, write)
    finally:
        if started_dist:
            dist.destroy_process_group()


def _train(cfg: TrainConfig, run_dir: str | Path | None, resume: bool, changed: dict[str, Any] | None,
           write: bool) -> dict[str, Any]:
    with contextlib.ExitStack() as stack:  # the run folder's lock, held to the end of the run
        folder: Path | None = None
        if write:
            cfg, folder = _resolve_on_rank0(cfg, run_dir, resume, changed, stack)
        if cfg.trainer == "a3c" and dist.is_initialized():
            raise TrainConfigError("trainer=a3c runs its own worker processes: launch it without torchrun")
        result = trainer_class(cfg.trainer)(cfg, folder, resume=resume).train()
        result["run_dir"] = str(folder) if folder else None
        return result
