"""Exploration thinking: cover the scene, do not revisit (paper, eq. 6: ET_o = mean_l F_ET(g(ET_i<l>))).

Input: the pose history ``history`` ``(B, D_e, 4)`` (x, z, rotation, horizon at every step, the current one
included; FIFO, rows ``[0:history_count]`` valid) and the current ``pose``. Each node is re-centred on the
current pose and its position turned to polar coordinates ``g``: distance (so nearer states can matter more)
and bearing (so the direction with less exploration can be told), bearing as sin/cos; with sin/cos of
Δrotation and Δhorizon, 7 values a node. ``F_ET`` is two FC layers with ReLU, averaged over the valid nodes
(global average pooling), tiled over the 7x7 grid. No dropout: the paper adds it to the three larger thinkings
only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import nn

from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, register_thinking, tile
from mtnav.thinking.geometry import egocentric_xz, masked_mean, polar, relative_angles, valid_mask, zero_padding

if TYPE_CHECKING:
    from mtnav.models.config import ModelConfig

HISTORY_FIELDS = 4
POLAR_POSE_FIELDS = 7


def polar_history(history: torch.Tensor, pose: torch.Tensor, frame: str = "translation") -> torch.Tensor:
    """``(B, D_e, 4)`` poses -> ``(B, D_e, 7)``: r, sin φ, cos φ, sin/cos Δrotation, sin/cos Δhorizon."""
    positions = polar(egocentric_xz(history[..., :2], pose, frame))
    return torch.cat((positions, relative_angles(history[..., 2:4], pose)), dim=-1)


def node_mlp(in_features: int, channels: int) -> nn.Sequential:
    """The two FC layers F_ET / F_OT shared in shape by the exploration and obstacle thinkings."""
    return nn.Sequential(nn.Linear(in_features, channels), nn.ReLU(), nn.Linear(channels, channels), nn.ReLU())


class ExplorationEncoder(ThinkingEncoder):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg.exploration_channels)
        self.frame = cfg.egocentric_frame
        self.nodes = node_mlp(POLAR_POSE_FIELDS, cfg.exploration_channels)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        history = obs["history"]
        mask = valid_mask(obs["history_count"], history.shape[1])
        features = zero_padding(polar_history(history, obs["pose"], self.frame), mask)
        return tile(masked_mean(self.nodes(features), mask))


@register_thinking
class Exploration(Thinking):
    name = "exploration"
    reward_term = "exploration"
    metric = "rep"
    summary = "egocentric polar pose history, two FC, mean over nodes"

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return (
            InputSpec("history", ("D_e", HISTORY_FIELDS)),
            InputSpec("history_count", (), "int64"),
            InputSpec("pose", (4,)),
        )

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return ExplorationEncoder(cfg)
