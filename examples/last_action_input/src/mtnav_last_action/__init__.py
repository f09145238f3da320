"""The last-action input and the momentum thinking that reads it.

``last_action`` is an *added sensor* (``mtnav.contracts.sensors``): the env does not give it, so the package
declares it once, as a function of the step, and lists it on the thinking. Every env a model with the thinking
trains, validates or is evaluated in (in-process, in worker processes, the single env) then gives it, and its
observation space has its box. Registered on import (mtnav imports it through the ``mtnav.thinkings`` entry point).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from mtnav.constants import NUM_ACTIONS
from mtnav.contracts import NO_ACTION, Option, Sensor, StepView
from mtnav.thinking import InputSpec, Thinking, ThinkingEncoder, register_thinking, tile

_ONE_HOT = np.vstack((np.eye(NUM_ACTIONS, dtype=np.float32), np.zeros((1, NUM_ACTIONS), np.float32)))


def last_action(step: StepView) -> np.ndarray:
    """The action that led here, one-hot over the six actions; all zeros at an episode's first observation."""
    return _ONE_HOT[np.where(step.action == NO_ACTION, NUM_ACTIONS, step.action)]


LAST_ACTION = Sensor("last_action", (NUM_ACTIONS,), last_action, low=0.0, high=1.0,
                     help="the previous action, one-hot (zeros at an episode's start)")


class MomentumEncoder(ThinkingEncoder):
    """[last action one-hot, it succeeded] -> two FC layers -> tiled over the grid."""

    def __init__(self, channels: int) -> None:
        super().__init__(channels)
        self.fc = nn.Sequential(nn.Linear(NUM_ACTIONS + 1, channels), nn.ReLU(), nn.Linear(channels, channels),
                                nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        return tile(self.fc(torch.cat((obs["last_action"], obs["last_action_success"]), dim=1)))


@register_thinking
class Momentum(Thinking):
    name = "momentum"
    summary = "the last action (one-hot) and whether it succeeded, two FC"
    options = (Option("momentum_channels", 8, "width of the momentum thinking's encoder"),)
    sensors = (LAST_ACTION,)

    def inputs(self, cfg) -> tuple[InputSpec, ...]:
        return (InputSpec.of(LAST_ACTION), InputSpec("last_action_success", (1,)))

    def build_encoder(self, cfg) -> ThinkingEncoder:
        return MomentumEncoder(cfg.momentum_channels)
