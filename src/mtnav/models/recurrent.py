"""A stacked LSTM stepped one time step at a time, with episode resets.

``nn.LSTM`` is the obvious choice, but for one time step on CPU it is several times slower than a stack of
``nn.LSTMCell`` (about 7 ms against 3 ms for 3136 -> 2 x 512 at batch 1 on 2 cores), and an RL policy runs one
step per environment step. The state is ``(h, c)``, each ``(layers, B, hidden)``, as ``nn.LSTM``'s.

A trainer may attach a *tape* for one rollout (``lstm.tape``): the steps then run through the tape's own
``step``, which gives the same outputs and defers the weight gradients (:mod:`mtnav.speed.lstm_tape`); the LSTM
knows nothing else of it.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

State = tuple[torch.Tensor, torch.Tensor]


class StackedLSTM(nn.Module):
    def __init__(self, input_size: int, hidden_size: int, layers: int) -> None:
        super().__init__()
        self.hidden_size = hidden_size
        self.layers = layers
        self.cells = nn.ModuleList(
            nn.LSTMCell(input_size if i == 0 else hidden_size, hidden_size) for i in range(layers)
        )
        for cell in self.cells:  # zero biases, as the family's A3C models start
            nn.init.zeros_(cell.bias_ih)
            nn.init.zeros_(cell.bias_hh)
        self.tape: Any = None  # set by a trainer for one rollout: it then runs the steps (mtnav.speed.lstm_tape)

    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> State:
        shape = (self.layers, batch_size, self.hidden_size)
        return torch.zeros(shape, device=device), torch.zeros(shape, device=device)

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """One time step: ``x`` ``(B, input_size)`` -> output ``(B, hidden)`` and the new state."""
        if self.tape is not None:
            return self.tape.step(self, x, state)
        h_prev, c_prev = state
        hs, cs = [], []
        for i, cell in enumerate(self.cells):
            h, c = cell(x, (h_prev[i], c_prev[i]))
            hs.append(h)
            cs.append(c)
            x = h
        return x, (torch.stack(hs), torch.stack(cs))

    def forward(self, x: torch.Tensor, state: State, masks: torch.Tensor) -> tuple[torch.Tensor, State]:
        """``x`` ``(T, B, input_size)``, ``masks`` ``(T, B)`` (0 resets the state before that step) -> ``(T, B, H)``."""
        outputs = []
        for t in range(x.shape[0]):
            keep = masks[t].to(x.dtype)[None, :, None]
            state = (state[0] * keep, state[1] * keep)
            out, state = self.step(x[t], state)
            outputs.append(out)
        return torch.stack(outputs), state
