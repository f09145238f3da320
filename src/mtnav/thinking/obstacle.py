"""Obstacle thinking: remember what blocked a move, escape deadlocks (paper, eq. 7: OT_o = mean_l F_OT(g(OT_i<l>))).

Input: ``obstacles`` ``(B, D_o, 2)``, the cells one step ahead of every failed MoveAhead (x, z relative to the
episode start; one row per bump, a wall hit again included, as the release's obstacle graph appends them, so the
mean weighs a wall by how often it blocked; FIFO, rows ``[0:obstacle_count]`` valid; ``memory.obstacle_repeats=
false`` keeps each cell once), and the current ``pose``. The same encoding as
the exploration thinking over the unreachable nodes: egocentric, polar (distance, sin/cos bearing — 3 values, a
cell has no angles of its own), two FC layers with ReLU, mean over valid nodes, tiled over the 7x7 grid. An
agent that has collided with nothing gets 0.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch

from mtnav.contracts import CELL_WIDTH, OBSTACLE
from mtnav.thinking.base import InputSpec, Thinking, ThinkingEncoder, memory_inputs, register_thinking
from mtnav.thinking.exploration import NodeMeanEncoder
from mtnav.thinking.geometry import egocentric_xz, polar

if TYPE_CHECKING:
    from mtnav.config.model import ModelConfig

POLAR_CELL_FIELDS = 3


class ObstacleEncoder(NodeMeanEncoder):
    memory, count = "obstacles", "obstacle_count"

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__(POLAR_CELL_FIELDS, cfg.obstacle_channels, cfg.egocentric_frame)

    def features(self, nodes: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        return polar(egocentric_xz(nodes, pose, self.frame))


@register_thinking
class Obstacle(Thinking):
    spec = OBSTACLE

    def inputs(self, cfg: ModelConfig) -> tuple[InputSpec, ...]:
        return memory_inputs("obstacles", "obstacle_count", "D_o", CELL_WIDTH)

    def build_encoder(self, cfg: ModelConfig) -> ThinkingEncoder:
        return ObstacleEncoder(cfg)
