"""The run bookkeeping both trainers share, so that a batched run and an A3C run are recorded alike.

A :class:`RunBook` keeps the last episodes' statistics, writes the log lines (TensorBoard, ``metrics/*.jsonl``, the
progress bar), validates on **val** and keeps the best checkpoint, writes the periodic checkpoints, resumes from the
newest intact one and writes the final summary. The trainer owns the model, the optimiser and the counters and
hands them in; what it adds to a checkpoint beyond the common part (RNG and env state for the batched trainer) is
its own.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import torch
from torch import nn

from mtnav.errors import CheckpointError
from mtnav.train.common import EpisodeStats, RunLogger, Validator, better, write_summary
from mtnav.train.config import TrainConfig
from mtnav.train.state import load_latest_train_state, save_best, save_train_state

Extra = Callable[[], dict[str, Any]]  # the checkpoint's "extra" payload, made when a checkpoint is written


class RunBook:
    """One run's records; ``main`` is False on the ranks of a distributed run that neither log nor write."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None, main: bool = True) -> None:
        self.cfg, self.run_dir, self.main = cfg, run_dir, main
        self.stats = EpisodeStats()
        self.best: dict[str, Any] | None = None  # the best validation so far, with its step
        self.last_ckpt: Path | None = None
        self.validator: Validator | None = None
        self.logger: RunLogger | None = None

    @property
    def writes(self) -> bool:
        """Whether this process writes the run folder."""
        return self.main and self.run_dir is not None

    def open(self, dataset: Any, steps: int, resume: bool) -> None:
        """Start validation and logging at ``steps`` (after :meth:`resume` has set the counters)."""
        self.validator = Validator(dataset, self.cfg, self.cfg.seed) if self.writes else None
        self.logger = RunLogger(self.run_dir, self.cfg, steps, enabled=self.main, resume=resume)

    def finished(self, steps: int, episodes: int) -> bool:
        """The run has reached ``total_steps`` or ``total_episodes`` (whichever is set)."""
        cfg = self.cfg
        return (cfg.total_steps > 0 and steps >= cfg.total_steps) or (
            cfg.total_episodes > 0 and episodes >= cfg.total_episodes)

    def log(self, steps: int, episodes: int, fps: float, losses: Mapping[str, float] | None = None,
            misc: Mapping[str, float] | None = None) -> None:
        """One log line: the episode window's means, the losses, fps and ``misc`` (TensorBoard, JSONL, the bar)."""
        means = self.stats.means()
        losses = dict(losses or {})
        self.logger.scalars(steps, means, "train-metrics")
        if losses:
            self.logger.scalars(steps, losses, "train-losses")
        self.logger.scalars(steps, {"fps": fps, "episodes": episodes, **(misc or {})}, "train-misc")
        self.logger.line("train", {"step": steps, "episodes": episodes, "fps": fps, **means, **losses})
        self.logger.progress(steps, fps, episodes, means.get("success"))

    def validate(self, steps: int, model: nn.Module, extra: Extra) -> dict[str, Any] | None:
        """Validate ``model`` (None where this process does not validate); a new best is saved as ``best.pt``."""
        if self.validator is None:
            return None
        summary = self.validator(model)
        self.logger.scalars(steps, {k: v for k, v in summary.items() if isinstance(v, float)}, "valid-metrics")
        self.logger.line("val", {"step": steps, **summary})
        if better(summary, self.best):
            self.best = {"step": steps, **summary}
            save_best(self.run_dir / "checkpoints", model, extra())
        return summary

    def checkpoint(self, steps: int, model: nn.Module, extra: Extra) -> None:
        if self.writes:
            self.last_ckpt = save_train_state(self.run_dir / "checkpoints", steps, model, extra(), self.cfg.keep_last)

    def extra(self, optimizer: torch.optim.Optimizer, counters: dict[str, int], **more: Any) -> dict[str, Any]:
        """The part of a checkpoint's ``extra`` every trainer writes, plus the trainer's own ``more``."""
        return {"name": self.cfg.run_name, "train_config": self.cfg.to_dict(), "optimizer": optimizer.state_dict(),
                "counters": counters, "best": self.best, **more}

    def resume(self, restore: Callable[[dict[str, Any]], None]) -> dict[str, Any] | None:
        """Load the newest intact checkpoint and ``restore(payload)`` the weights and optimiser from it; returns
        its ``extra`` (None: no checkpoint yet, the run starts from scratch). A checkpoint that does not fit the
        run's model and optimiser is an error naming it."""
        if self.run_dir is None:
            raise ValueError("resume needs a run folder")
        found = load_latest_train_state(self.run_dir / "checkpoints")
        if found is None:
            return None
        path, payload = found
        try:
            restore(payload)
        except (RuntimeError, ValueError, KeyError) as e:
            raise CheckpointError(f"{path}: does not fit this run's model and optimizer: {e}") from None
        extra = payload["extra"]
        self.best, self.last_ckpt = extra.get("best"), path
        return extra

    def finish(self, record: dict[str, Any]) -> dict[str, Any]:
        """The run's result (``record`` plus the best validation and the last checkpoint), written as its summary."""
        from mtnav.platform import platform_info

        out = {**record, "best_val": self.best, "checkpoint": str(self.last_ckpt) if self.last_ckpt else None,
               "platform": platform_info()}
        if self.writes:
            write_summary(self.run_dir, out)
        return out

    def close(self) -> None:
        if self.logger is not None:
            self.logger.close()
