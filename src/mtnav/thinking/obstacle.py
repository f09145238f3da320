"""Obstacle thinking: remember what blocked a move, escape deadlocks (paper, eq. 7: OT_o = mean_l F_OT(g(OT_i<l>))).

Input: ``obstacles`` ``(B, D_o, 2)``, the cells one step ahead of every failed MoveAhead (x, z relative to the
episode start; unique, FIFO, rows ``[0:obstacle_count]`` valid), and the current ``pose``. The same encoding as
the exploration thinking over the unreachable nodes: egocentric, polar (distance, sin/cos bearing — 3 values, a
cell has no angles of its own), two FC layers with ReLU, mean over valid nodes, tiled over the 7x7 grid. An
agent that has collided with nothing gets 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from mtnav.contracts import CELL_WIDTH, OBSTACLE, POSE_WIDTH
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, register_thinking, tile
from mtnav.thinking.exploration import node_mlp
from mtnav.thinking.geometry import egocentric_xz, masked_mean, polar, valid_mask, zero_padding

if TYPE_CHECKING:
    from mtnav.models.config import ModelConfig

POLAR_CELL_FIELDS = 3


class ObstacleEncoder(ThinkingEncoder):
    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(cfg.obstacle_channels)
        self.frame = cfg.egocentric_frame
        self.nodes = node_mlp(POLAR_CELL_FIELDS, cfg.obstacle_channels)

    def forward(self, obs: dict[str, torch.Tensor]) -> torch.Tensor:
        cells = obs["obstacles"]
        mask = valid_mask(obs["obstacle_count"], cells.shape[1])
        features = zero_padding(polar(egocentric_xz(cells, obs["pose"], self.frame)), mask)
        return tile(masked_mean(self.nodes(features), mask))


@register_thinking
class Obstacle(Thinking):
    spec = OBSTACLE

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return (
            InputSpec("obstacles", ("D_o", CELL_WIDTH)),
            InputSpec("obstacle_count", (), "int64"),
            InputSpec("pose", (POSE_WIDTH,)),
        )

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return ObstacleEncoder(cfg)
