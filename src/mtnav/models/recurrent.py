"""A stacked LSTM stepped one time step at a time, with episode resets.

``nn.LSTM`` is the obvious choice, but for one time step on CPU it is several times slower than a stack of
``nn.LSTMCell`` (about 7 ms against 3 ms for 3136 -> 2 x 512 at batch 1 on 2 cores), and an RL policy runs one
step per environment step. The state is ``(h, c)``, each ``(layers, B, hidden)``, as ``nn.LSTM``'s.

A trainer that back-propagates through a rollout of one-step calls can attach an :class:`InputTape`: the first
layer's input projection ``x @ W_ih`` (3136 -> 4 x 512, most of the model's weights) then still runs step by step
forward, but its backward (``dW_ih``, ``dx``) runs once over all ``T * B`` rows of the rollout, which on CPU is
markedly faster than ``T`` small matmuls plus ``T`` accumulations of a 25 MB gradient. Outputs are unchanged (on
CPU bit for bit: the taped cell runs ATen's CPU cell operations in their order); gradients only sum in another order.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

State = tuple[torch.Tensor, torch.Tensor]


class InputTape:
    """Records a rollout's first-layer inputs and projections; :meth:`backward` differentiates them in one batch.

    While attached (``lstm.tape = InputTape(lstm.cells[0])``), each grad-enabled step computes ``x @ W_ih + b_ih``
    without autograd and hands the LSTM a leaf in its place; after ``loss.backward()`` has filled the leaves'
    gradients ``G_t``, :meth:`backward` adds ``G^T X`` and ``sum G`` to ``W_ih``/``b_ih`` and sends ``G W_ih``
    back into the inputs' own graphs (fusion, thinkings). Why: batched over time these matmuls run much faster.
    """

    def __init__(self, cell: nn.LSTMCell) -> None:
        self.cell = cell
        self.inputs: list[torch.Tensor] = []
        self.leaves: list[torch.Tensor] = []

    def project(self, x: torch.Tensor) -> torch.Tensor:
        """``x @ W_ih^T + b_ih`` as a fresh leaf (recorded only when gradients are on)."""
        cell = self.cell
        if not torch.is_grad_enabled():
            return F.linear(x, cell.weight_ih, cell.bias_ih)
        with torch.no_grad():
            leaf = F.linear(x, cell.weight_ih, cell.bias_ih)
        leaf.requires_grad_(True)
        self.inputs.append(x)
        self.leaves.append(leaf)
        return leaf

    def backward(self) -> None:
        """Accumulate ``W_ih``/``b_ih`` gradients and back-propagate into the inputs; then forget the rollout."""
        used = [(x, leaf.grad) for x, leaf in zip(self.inputs, self.leaves) if leaf.grad is not None]
        self.inputs, self.leaves = [], []
        if not used:
            return
        x = torch.cat([u[0] for u in used])
        g = torch.cat([u[1] for u in used])
        w, b = self.cell.weight_ih, self.cell.bias_ih
        low = g.dtype  # bfloat16 under autocast: the matmuls run in it, the gradients land in float32
        dw = (g.t() @ x.detach().to(low)).to(w.dtype)
        for param, grad in ((w, dw), (b, g.sum(0).to(b.dtype))):
            if param.grad is None:
                param.grad = grad
            else:
                param.grad.add_(grad)
        if x.requires_grad:
            torch.autograd.backward(x, (g @ w.detach().to(low)).to(x.dtype))


def _lstm_cell(gates_ih: torch.Tensor, h: torch.Tensor, c: torch.Tensor, cell: nn.LSTMCell) -> State:
    """``nn.LSTMCell`` given its input projection; the same operations in the same order as ATen's CPU cell."""
    gates = F.linear(h, cell.weight_hh, cell.bias_hh) + gates_ih
    i, f, g, o = gates.chunk(4, 1)
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(c), c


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
        self.tape: InputTape | None = None  # set by a trainer for one rollout (see InputTape)

    def initial_state(self, batch_size: int, device: torch.device | str | None = None) -> State:
        shape = (self.layers, batch_size, self.hidden_size)
        return torch.zeros(shape, device=device), torch.zeros(shape, device=device)

    def step(self, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """One time step: ``x`` ``(B, input_size)`` -> output ``(B, hidden)`` and the new state."""
        h_prev, c_prev = state
        hs, cs = [], []
        for i, cell in enumerate(self.cells):
            if i == 0 and self.tape is not None:
                h, c = _lstm_cell(self.tape.project(x), h_prev[i], c_prev[i], cell)
            else:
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
