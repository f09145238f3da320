"""What an update reads: the rollout just collected, and the learner that replays it and steps the optimizer."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch

from mtnav.train.losses import LossParts
from mtnav.train.storage import RolloutStorage


@dataclass
class Rollout:
    """The storage of one rollout; ``graph``: the (logits, values) of its own forward passes, kept with autograd
    (A2C in one process), else None and the update replays the stored observations."""

    storage: RolloutStorage
    graph: tuple[list[torch.Tensor], list[torch.Tensor]] | None = None


@dataclass(frozen=True)
class Learner:
    """``replay(idx)``: (logits, values) of the stored observations of environments ``idx`` (None: all), through
    the trainer's network; ``step(parts)``: one optimizer step on ``parts.total``, returning the gradient norm
    (it also refuses a non-finite loss, on every rank alike); ``cfg``: the run's training config."""

    replay: Callable[[torch.Tensor | None], tuple[torch.Tensor, torch.Tensor]]
    step: Callable[[LossParts], float]
    cfg: Any
