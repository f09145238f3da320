"""The turn thinking: how the agent has been turning, with a reward against spinning and a metric of it.

Registered on import (mtnav imports it through the ``mtnav.thinkings`` entry point).
"""

from __future__ import annotations

import torch
from torch import nn

from mtnav.constants import ROTATE_LEFT, ROTATE_RIGHT
from mtnav.contracts import EpisodeMetric, Option, RewardTerm, Transition
from mtnav.thinking import InputSpec, Thinking, ThinkingEncoder, register_thinking, tile


def rotates(t: Transition):
    """1 for a RotateLeft or RotateRight (arithmetic only: scalars in the single env, arrays in the vector env)."""
    return (t.action == ROTATE_LEFT) | (t.action == ROTATE_RIGHT)


def turn_rate(record) -> float:
    """The share of the episode's actions that are rotations."""
    actions = record.actions
    return float(((actions == ROTATE_LEFT) | (actions == ROTATE_RIGHT)).mean())


class TurnEncoder(ThinkingEncoder):
    """[last move succeeded, sin heading, cos heading] -> two FC layers -> tiled over the grid."""

    def __init__(self, channels: int) -> None:
        super().__init__(channels)
        self.fc = nn.Sequential(nn.Linear(3, channels), nn.ReLU(), nn.Linear(channels, channels), nn.ReLU())

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        heading = torch.deg2rad(obs["pose"][:, 2:3])
        x = torch.cat((obs["last_action_success"], torch.sin(heading), torch.cos(heading)), dim=1)
        return tile(self.fc(x))


@register_thinking
class Turn(Thinking):
    name = "turn"
    summary = "last move's success and the heading, two FC; a reward per rotation"
    options = (
        Option("turn_channels", 8, "width of the turn thinking's encoder"),
        Option("turn_penalty", -0.002, "what a rotation pays inside the R_MA window", low=-1.0, high=1.0),
    )
    reward = RewardTerm("turn", -0.002, rotates, "a rotation", weight_option="turn_penalty")
    episode_metric = EpisodeMetric("turn_rate", turn_rate, "TR", "share of actions that rotate")

    def inputs(self, cfg) -> tuple[InputSpec, ...]:
        return (InputSpec("last_action_success", (1,)), InputSpec("pose", (4,)))

    def build_encoder(self, cfg) -> ThinkingEncoder:
        return TurnEncoder(cfg.turn_channels)
