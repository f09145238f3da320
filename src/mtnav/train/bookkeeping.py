"""The run bookkeeping both trainers share, so that a batched run and an A3C run are recorded alike.

A :class:`RunBook` keeps the last episodes' statistics (in every checkpoint, so a resumed run logs the curves the
uninterrupted one would), writes the log lines (TensorBoard, ``metrics/*.jsonl``, the progress bar), validates on
**val** and keeps the best checkpoint, writes the periodic checkpoints, resumes from the newest intact one and
writes the final summary. The trainer owns the model, the optimiser and the counters and hands them in; what it
adds to a checkpoint beyond the common part (RNG and env state for the batched trainer) is its own. A full disk met
while recording is a one-line error that names the checkpoint still intact.
"""

from __future__ import annotations

import contextlib
import functools
import json
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import torch
from torch import nn

from mtnav.errors import CheckpointError, DiskFullError, MtnavError
from mtnav.fileio import disk_full_error
from mtnav.train.common import EpisodeStats, RunLogger, Validator, better, write_summary
from mtnav.config.train import TrainConfig
from mtnav.train.state import load_latest_train_state, save_best, save_train_state
from mtnav.config.stopping import stop_reason

Extra = Callable[[], dict[str, Any]]  # the checkpoint's "extra" payload, made when a checkpoint is written
F = TypeVar("F", bound=Callable[..., Any])


def _says_what_is_kept(method: F) -> F:
    """A full disk met while recording the run is reported with the checkpoint that is still intact (every write
    is atomic), so the user knows where ``--resume`` goes on from."""
    @functools.wraps(method)
    def recording(self: RunBook, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except DiskFullError as e:
            raise disk_full_error(e.path or self.run_dir, then=self.what_is_kept()) from e
    return recording  # type: ignore[return-value]


class RunBook:
    """One run's records; ``main`` is False on the ranks of a distributed run that neither log nor write."""

    def __init__(self, cfg: TrainConfig, run_dir: Path | None, main: bool = True) -> None:
        self.cfg, self.run_dir, self.main = cfg, run_dir, main
        self.stats = EpisodeStats()
        self.best: dict[str, Any] | None = None  # the best validation so far, with its step
        self.curve: list[tuple[int, float]] = []  # (step, val SR %) of every validation: the plateau rule reads it
        self.last_val: dict[str, Any] | None = None  # the newest validation, which a second call at its step reuses
        self.stopped: str | None = None  # why the run stopped (plateau, total_steps, total_episodes)
        self.last_ckpt: Path | None = None
        self.validator: Validator | None = None
        self.logger: RunLogger | None = None
        self.seconds_before = 0.0  # training time of the earlier sittings of a resumed run (its checkpoint's)
        self.opened = time.perf_counter()

    def what_is_kept(self) -> str:
        """What a run stopped by a full disk still has, and how to go on."""
        if self.last_ckpt is None:
            return "no checkpoint was written yet: free some space and run again"
        return (f"the last good checkpoint, {self.last_ckpt}, is intact: free some space and continue the run with "
                "--resume")

    @property
    def writes(self) -> bool:
        """Whether this process writes the run folder."""
        return self.main and self.run_dir is not None

    @_says_what_is_kept
    def open(self, dataset: Any, steps: int, resume: bool) -> None:
        """Start validation and logging at ``steps`` (after :meth:`resume` has set the counters)."""
        self.validator = Validator(dataset, self.cfg, self.cfg.seed) if self.writes else None
        self.logger = RunLogger(self.run_dir, self.cfg, steps, enabled=self.main, resume=resume)
        self.opened = time.perf_counter()

    def finished(self, steps: int, episodes: int) -> bool:
        """The run has reached ``total_steps`` or ``total_episodes`` (whichever is set), or its val curve has
        flattened under the plateau rule; :attr:`stopped` says which."""
        cfg = self.cfg
        self.stopped = stop_reason(cfg.plateau_rule(), self.curve, steps, cfg.total_steps, episodes,
                                   cfg.total_episodes)
        return self.stopped is not None

    @_says_what_is_kept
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

    @_says_what_is_kept
    def validate(self, steps: int, model: nn.Module, extra: Extra) -> dict[str, Any] | None:
        """Validate ``model`` (None where this process does not validate); a new best is saved as ``best.pt``."""
        if self.validator is None:
            return None
        if self.last_val is not None and self.last_val["step"] == steps:  # the plateau stop's final validation
            return {k: v for k, v in self.last_val.items() if k != "step"}
        summary = self.validator(model)
        self.curve.append((steps, 100.0 * float(summary.get("success") or 0.0)))
        self.last_val = {"step": steps, **summary}
        self.logger.scalars(steps, {k: v for k, v in summary.items() if isinstance(v, float)}, "valid-metrics")
        self.logger.line("val", {"step": steps, **summary})
        if better(summary, self.best):
            self.best = {"step": steps, **summary}
            save_best(self.run_dir / "checkpoints", model, extra())
        return summary

    @_says_what_is_kept
    def checkpoint(self, steps: int, model: nn.Module, extra: Extra) -> None:
        if self.writes:
            self.last_ckpt = save_train_state(self.run_dir / "checkpoints", steps, model, extra(), self.cfg.keep_last)

    def extra(self, optimizer: torch.optim.Optimizer, counters: dict[str, int], **more: Any) -> dict[str, Any]:
        """The part of a checkpoint's ``extra`` every trainer writes, plus the trainer's own ``more``."""
        return {"name": self.cfg.run_name, "train_config": self.cfg.to_dict(), "optimizer": optimizer.state_dict(),
                "counters": counters, "best": self.best, "episode_stats": self.stats.state_dict(),
                "val_curve": [list(p) for p in self.curve],
                "train_seconds": self.seconds_before + time.perf_counter() - self.opened, **more}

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
        self.curve = [(int(s), float(sr)) for s, sr in extra.get("val_curve", [])]  # none before the rule existed
        self.seconds_before = float(extra.get("train_seconds", self._summary_seconds(extra["counters"]["steps"])))
        if isinstance(extra.get("episode_stats"), dict):  # a checkpoint from before it was kept: an empty window
            self.stats.load_state_dict(extra["episode_stats"])
        return extra

    def _summary_seconds(self, steps: int) -> float:
        """The training time a finished run's summary gives, where it ended at ``steps`` (a checkpoint written before
        checkpoints kept the time; 0 for a partial run of that age, whose time is not known)."""
        try:
            summary = json.loads((self.run_dir / "metrics" / "summary.json").read_text())
            return float(summary["seconds"]) if int(summary["steps"]) == steps else 0.0
        except (OSError, ValueError, KeyError, TypeError):
            return 0.0

    @_says_what_is_kept
    def finish(self, record: dict[str, Any]) -> dict[str, Any]:
        """The run's result (``record`` plus the best validation and the last checkpoint), written as its summary.

        ``seconds`` is the training time of every sitting of the run (a resumed run's earlier ones from its
        checkpoint), ``sitting_seconds`` this one's."""
        from mtnav.platform import platform_info

        rule = self.cfg.plateau_rule()
        seconds = {"seconds": self.seconds_before + record["seconds"], "sitting_seconds": record["seconds"]}
        out = {**record, **seconds, "best_val": self.best,
               "checkpoint": str(self.last_ckpt) if self.last_ckpt else None,
               "stop": {"step": record.get("steps"), "reason": self.stopped, "rule": rule.describe(),
                        "val_curve": [list(p) for p in self.curve]},
               "platform": platform_info()}
        if self.writes:
            write_summary(self.run_dir, out)
        return out

    @_says_what_is_kept
    def close(self, failed: bool = False) -> None:
        """Close the logs, once. ``failed``: the run is stopping on an error, which an error in closing (the same
        full disk) must not replace."""
        logger, self.logger = self.logger, None
        if logger is None:
            return
        if not failed:
            logger.close()
            return
        with contextlib.suppress(OSError, MtnavError):
            logger.close()
