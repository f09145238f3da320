"""``train(cfg, run_dir, resume)``: set up the run folder (and torch.distributed under torchrun), pick the trainer.

Under ``torchrun`` (``WORLD_SIZE`` > 1 in the environment) the process group is joined with gloo on CPU and NCCL on
GPU; each rank takes ``cuda:LOCAL_RANK``. Rank 0 writes ``config.yaml``; rank 0 decides the run folder and broadcasts it
(with the config, so a resumed run's saved config reaches every rank).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from mtnav.errors import AlreadyExistsError, NotAFolderError
from mtnav.train.common import latest_run_dir, new_run_dir
from mtnav.train.config import TrainConfig, TrainConfigError, read_config, write_config

# Keys a resumed run may change (how long it runs and how it reports); all else must match the run's config. The
# stopping rule's keys are among them, so a finished run can be extended under a longer rule.
RESUMABLE_CHANGES = ("total_steps", "total_episodes", "min_steps", "plateau_window", "plateau_delta", "val_interval",
                     "val_episodes", "ckpt_interval", "keep_last", "log_interval", "progress", "device", "threads",
                     "data", "workers", "image_cells")


def resolve_run(cfg: TrainConfig, run_dir: str | Path | None, resume: bool, changed: dict[str, Any] | None = None,
                root: str | Path = "runs") -> tuple[TrainConfig, Path]:
    """The run's config and folder: a new folder, or the resumed one with its own config (plus allowed changes).

    A resumed run takes its saved config, ``data`` included, so ``--resume`` needs no options repeated.
    """
    if run_dir is not None and Path(run_dir).exists() and not Path(run_dir).is_dir():
        raise NotAFolderError(f"--run-dir {run_dir}: is a file, not a run folder")
    if not resume:
        path = Path(run_dir) if run_dir is not None else new_run_dir(cfg, root)
        if (path / "config.yaml").exists():
            raise AlreadyExistsError(f"--run-dir {path}: already holds a run; add --resume to continue it, or give "
                                  "another --run-dir")
        return cfg, path
    path = Path(run_dir) if run_dir is not None else latest_run_dir(cfg, root)
    saved = read_config(path / "config.yaml")
    changes = dict(changed or {})
    refused = sorted(k for k in changes if k not in RESUMABLE_CHANGES and changes[k] != getattr(saved, k))
    if refused:
        raise TrainConfigError(f"--resume: option(s) {', '.join(refused)} differ from the run's config "
                               f"({path / 'config.yaml'}); only {', '.join(RESUMABLE_CHANGES)} may change")
    return saved.replace(**{k: v for k, v in changes.items() if k in RESUMABLE_CHANGES}), path


def _init_distributed(cfg: TrainConfig) -> bool:
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1 or dist.is_initialized():
        return False
    use_cuda = cfg.device == "cuda" or (cfg.device == "auto" and torch.cuda.is_available())
    if use_cuda:
        torch.cuda.set_device(int(os.environ.get("LOCAL_RANK", "0")))
    dist.init_process_group(backend="nccl" if use_cuda else "gloo")
    return True


def _resolve_on_rank0(cfg: TrainConfig, run_dir: str | Path | None, resume: bool,
                      changed: dict[str, Any] | None) -> tuple[TrainConfig, Path]:
    """Rank 0 decides the config and folder (and writes config.yaml); the other ranks receive them."""
    rank0 = not dist.is_initialized() or dist.get_rank() == 0
    box: list[Any] = [None, None, None]
    if rank0:
        try:
            cfg, folder = resolve_run(cfg, run_dir, resume, changed)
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
    return TrainConfig.from_dict(box[0]), Path(box[1])


def check_run_options(cfg: TrainConfig) -> None:
    """What the config cannot know by itself: the dataset exists and the device is there."""
    from mtnav.train.common import pick_device
    from mtnav.train.envs import open_dataset

    open_dataset(cfg.data)
    pick_device(cfg.device)


def train(cfg: TrainConfig, run_dir: str | Path | None = None, resume: bool = False,
          changed: dict[str, Any] | None = None, write: bool = True) -> dict[str, Any]:
    """Train ``cfg``; ``write=False`` keeps everything in memory (no run folder)."""
    if not resume:  # a missing dataset or device is refused before any run folder is made (a resumed run's
        check_run_options(cfg)  # own config, with its data=, is checked once it is read)
    started_dist = _init_distributed(cfg)
    try:
        folder: Path | None = None
        if write:
            cfg, folder = _resolve_on_rank0(cfg, run_dir, resume, changed)
        if cfg.trainer == "a3c":
            if dist.is_initialized():
                raise TrainConfigError("trainer=a3c runs its own worker processes: launch it without torchrun")
            from mtnav.train.a3c import A3CTrainer

            result = A3CTrainer(cfg, folder, resume=resume).train()
        else:
            from mtnav.train.batched import BatchedTrainer

            result = BatchedTrainer(cfg, folder, resume=resume).train()
        result["run_dir"] = str(folder) if folder else None
        return result
    finally:
        if started_dist:
            dist.destroy_process_group()
