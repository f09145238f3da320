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

from typing import TYPE_CHECKING, ClassVar

import torch
from torch import nn

from mtnav.contracts import EXPLORATION, POSE_WIDTH
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, memory_inputs, register_thinking, tile
from mtnav.thinking.geometry import egocentric_xz, masked_mean, polar, relative_angles, valid_mask, zero_padding

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig

POLAR_POSE_FIELDS = 7


def polar_history(history: torch.Tensor, pose: torch.Tensor, frame: str = "translation") -> torch.Tensor:
    """``(B, D_e, 4)`` poses -> ``(B, D_e, 7)``: r, sin φ, cos φ, sin/cos Δrotation, sin/cos Δhorizon."""
    positions = polar(egocentric_xz(history[..., :2], pose, frame))
    return torch.cat((positions, relative_angles(history[..., 2:4], pose)), dim=-1)


def node_mlp(in_features: int, channels: int) -> nn.Sequential:
    """The two FC layers F_ET / F_OT shared in shape by the exploration and obstacle thinkings."""
    return nn.Sequential(nn.Linear(in_features, channels), nn.ReLU(), nn.Linear(channels, channels), nn.ReLU())


class NodeMeanEncoder(ThinkingEncoder):
    """``mean_l F(g(node_l))`` over the valid nodes of one memory, tiled over the grid: the encoding the exploration
    and the obstacle thinkings share (eqs. 6 and 7); a subclass names the memory and gives ``g`` (:meth:`features`)."""

    memory: ClassVar[str]  # the observation key of the memory's rows
    count: ClassVar[str]  # ... and of its count of valid rows

    def __init__(self, fields: int, channels: int, frame: str) -> None:
        super().__init__(channels)
        self.frame = frame
        self.nodes = node_mlp(fields, channels)

    def features(self, nodes: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:  # pragma: no cover - abstract
        """``g``: ``(B, N, width)`` memory rows -> ``(B, N, fields)`` egocentric features."""
        raise TypeError(f"{type(self).__name__} must implement features(nodes, pose)")

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        nodes = obs[self.memory]
        mask = valid_mask(obs[self.count], nodes.shape[1])
        features = zero_padding(self.features(nodes, obs["pose"]), mask)
        return tile(masked_mean(self.nodes(features), mask))


class ExplorationEncoder(NodeMeanEncoder):
    memory, count = "history", "history_count"

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(POLAR_POSE_FIELDS, cfg.exploration_channels, cfg.egocentric_frame)

    def features(self, nodes: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return polar_history(nodes, pose, self.frame)


@register_thinking
class Exploration(Thinking):
    spec = EXPLORATION

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return memory_inputs("history", "history_count", "D_e", POSE_WIDTH)

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return ExplorationEncoder(cfg)
