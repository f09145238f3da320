"""What a trainer does between updates, as named hooks: the thread governor, the R_MA window, logging, validation
and checkpoints.

Both trainers (the batched A2C/PPO loop and A3C's monitor) call :func:`run_hooks` after each update (A3C: each
poll of its workers) with a :class:`Tick`, and expose the few methods the hooks need (:class:`Trainer`). A
researcher adds a hook by appending to ``trainer.hooks`` (for example one that writes the policy's entropy to a
file every 1M steps); the order below is the order they run in, and a run is reproducible only if every rank runs
the same hooks.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol


@dataclass(frozen=True)
class Tick:
    """One update's progress: environment steps before and after it, its losses, and the run's rate so far."""

    before: int
    steps: int
    losses: dict[str, float] = field(default_factory=dict)
    fps: float = 0.0

    def crossed(self, interval: int) -> bool:
        """Whether this update passed a multiple of ``interval`` steps (0: never)."""
        return bool(interval) and self.before // interval != self.steps // interval


class Trainer(Protocol):
    """The interface both trainers implement: ``train()``, and what the hooks call between updates."""

    hooks: list[Hook]
    updates: int

    def train(self) -> dict[str, Any]: ...

    def finished(self) -> bool: ...  # the run's cap or its plateau rule is reached (every rank agrees)

    def validate(self) -> dict[str, Any] | None: ...

    def checkpoint(self) -> None: ...

    def log(self, tick: Tick) -> None: ...


class Hook:
    """Something done after an update; ``name`` says what in logs and in ``trainer.hooks``."""

    name: ClassVar[str] = "hook"

    def after_update(self, trainer: Trainer, tick: Tick) -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement after_update(trainer, tick)")

    def __repr__(self) -> str:
        return f"<hook {self.name}>"


class ThreadGovernor(Hook):
    """Re-decide the torch threads as the machine's free cores change (``threads=0``; see mtnav.speed)."""

    name = "threads"

    def __init__(self, governor: Any) -> None:
        self.governor = governor

    def after_update(self, trainer: Trainer, tick: Tick) -> None:
        self.governor.tick()


class RmaWindowHook(Hook):
    """Close an R_MA window left to the run's length at its step: the episodes started so far were its last."""

    name = "rma_window"

    def after_update(self, trainer: Any, tick: Tick) -> None:
        if trainer.rma.closes_at(tick.steps):
            trainer.close_rma(trainer.rma.closed(trainer.started))


class LogHook(Hook):
    """A metrics line (TensorBoard, ``metrics/train.jsonl``, the progress bar) every ``every_updates`` updates,
    or at most every ``every_seconds`` of wall time (A3C, whose updates happen in its workers)."""

    name = "log"

    def __init__(self, every_updates: int = 0, every_seconds: float = 0.0) -> None:
        self.every_updates, self.every_seconds, self._last = int(every_updates), float(every_seconds), 0.0

    def after_update(self, trainer: Trainer, tick: Tick) -> None:
        if self.every_updates:
            due = trainer.updates % self.every_updates == 0
        else:
            now = time.perf_counter()
            due = now - self._last > self.every_seconds
            if due:
                self._last = now
        if due:
            trainer.log(tick)


class IntervalHook(Hook):
    """Act every ``interval`` steps (0: only at the end, which the trainer does itself), unless the run is over."""

    def __init__(self, interval: int) -> None:
        self.interval = int(interval)

    def after_update(self, trainer: Trainer, tick: Tick) -> None:
        if tick.crossed(self.interval) and not trainer.finished():
            self.act(trainer)

    def act(self, trainer: Trainer) -> None:  # pragma: no cover - abstract
        raise TypeError(f"{type(self).__name__} must implement act(trainer)")


class ValidationHook(IntervalHook):
    """Validate every ``val_interval`` steps."""

    name = "validation"

    def act(self, trainer: Trainer) -> None:
        trainer.validate()


class CheckpointHook(IntervalHook):
    """Write a checkpoint every ``ckpt_interval`` steps."""

    name = "checkpoint"

    def act(self, trainer: Trainer) -> None:
        trainer.checkpoint()


def standard_hooks(cfg: Any, governor: Any = None, rma: bool = True, log_seconds: float = 0.0) -> list[Hook]:
    """The hooks of a run of ``cfg``: the governor (when threads are left to it), the R_MA window, the log
    (every ``log_interval`` updates, or every ``log_seconds``), validation and checkpoints at their intervals."""
    hooks: list[Hook] = [] if governor is None else [ThreadGovernor(governor)]
    if rma:
        hooks.append(RmaWindowHook())
    hooks.append(LogHook(every_seconds=log_seconds) if log_seconds else LogHook(every_updates=cfg.log_interval))
    return [*hooks, ValidationHook(cfg.val_interval), CheckpointHook(cfg.ckpt_interval)]


def run_hooks(trainer: Trainer, tick: Tick) -> None:
    """Every hook of ``trainer``, in order."""
    for hook in trainer.hooks:
        hook.after_update(trainer, tick)
