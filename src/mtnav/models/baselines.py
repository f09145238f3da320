"""The Random baseline, behind the same interface as every model so a runner needs no special case.

Random (the paper's Tables 4 and 10) draws each of the six actions, Done included, with equal probability.
Its logits are all zero (a uniform softmax), its value is 0 and it has no recurrent state to speak of. The
other baselines are thinking models (presets ``baseline`` and ``doa`` in :mod:`mtnav.config.model_presets`).
"""

from __future__ import annotations

import torch
from torch import nn

from mtnav.constants import NUM_ACTIONS
from mtnav.config.model import ModelConfig
from mtnav.models.recurrent import State


class RandomPolicy(nn.Module):
    thinking_names: tuple[str, ...] = ()

    def __init__(self, cfg: ModelConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg or ModelConfig(agent="random", thinkings=(), mtc=False, rma="off")
        self.required_inputs: dict = {}

    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> State:
        empty = torch.zeros(1, batch_size, 1, device=device)
        return empty, empty.clone()

    def forward(
        self, obs: dict[str, torch.Tensor], hidden: State, masks: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, State, dict]:
        n = next(iter(obs.values())).shape[0] if obs else hidden[0].shape[1]
        device = hidden[0].device
        logits = torch.zeros(n, NUM_ACTIONS, device=device)
        return logits, torch.zeros(n, device=device), hidden, {"activations": {}, "thinking_outputs": {}}

    @staticmethod
    def act(batch_size: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """``(batch_size,)`` uniformly random actions in 0..5."""
        return torch.randint(NUM_ACTIONS, (batch_size,), generator=generator)
