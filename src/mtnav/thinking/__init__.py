"""The five meta-ability thinkings of the MAD paradigm, side by side, and the protocol they share.

Adding a sixth thinking, with options of its own, is one module and one registration::

    import torch
    from torch import nn
    from mtnav.thinking import InputSpec, Option, Thinking, ThinkingEncoder, register_thinking, tile

    class CollisionEncoder(ThinkingEncoder):
        def __init__(self, channels: int) -> None:
            super().__init__(channels)
            self.fc = nn.Linear(1, channels)

        def forward(self, obs):
            return tile(torch.relu(self.fc(obs["last_action_success"])))

    @register_thinking
    class Collision(Thinking):
        name = "collision"
        options = (Option("collision_channels", 8, "width of its encoder"),)
        def inputs(self, cfg):
            return (InputSpec("last_action_success", (1,)),)
        def build_encoder(self, cfg):
            return CollisionEncoder(cfg.collision_channels)

    # then: preset_config("mt", ["thinkings=intuition,search,collision", "collision_channels=16"])
"""

import importlib

from mtnav.contracts import GRID, PAPER_THINKINGS, Option
from mtnav.thinking.base import (
    InputSpec,
    Thinking,
    ThinkingEncoder,
    get_thinking,
    register_thinking,
    registered_thinkings,
    tile,
)
from mtnav.thinking.collaboration import MultipleThinkingCollaboration
from mtnav.contracts import load_plugins

# Every thinking, the paper's five included, comes from the entry-point group mtnav.thinkings (pyproject.toml),
# imported once the names above exist. A source tree run without installing has no entry points: its own five
# are then imported by name, as their entry points would.
load_plugins()
for _name in PAPER_THINKINGS:
    if _name not in registered_thinkings():
        importlib.import_module(f"mtnav.thinking.{_name}")

__all__ = [
    "GRID", "PAPER_THINKINGS", "InputSpec", "MultipleThinkingCollaboration", "Option", "Thinking", "ThinkingEncoder",
    "get_thinking", "register_thinking", "registered_thinkings", "tile",
]
