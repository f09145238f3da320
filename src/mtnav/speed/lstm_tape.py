"""The LSTM's input tape: a rollout's LSTM weight gradients, deferred and formed in one matmul each.

``nn.LSTM`` would be the obvious recurrence, but an RL policy runs one step per environment step, and the trainer
back-propagates through a rollout of such one-step calls. Attached for one rollout (``lstm.tape =
InputTape(lstm.cells[0])``), the tape runs the stacked LSTM's steps itself (:meth:`InputTape.step`): the first
layer's input projection ``x @ W_ih`` (3136 -> 4 x 512, most of the model's weights) still runs step by step
forward, but its backward (``dW_ih``, ``dx``) runs once over all ``T * B`` rows of the rollout, which on CPU is
markedly faster than ``T`` small matmuls plus ``T`` accumulations of a 25 MB gradient. Outputs are unchanged (on
CPU bit for bit: the taped cell runs ATen's CPU cell operations in their order); gradients only sum in another
order.

The tape defers the other LSTM weights' gradients too (every layer's ``W_hh``, the upper layers' ``W_ih``): their
projections run through :class:`_DeferredWeightLinear`, whose backward returns only the input's gradient (the
recurrence needs it at once) and keeps ``(x, dy)``; :meth:`InputTape.backward` then forms ``dW = dY^T X`` in one
matmul over the rollout. Step by step, autograd would run ``T`` small weight-gradient matmuls per weight and
accumulate ``T`` copies of each 2048 x 512 gradient: about a fifth of the paper-size model's update.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mtnav.models.recurrent import StackedLSTM, State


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
        # deferred weights: parameter -> (its bias, the rollout's (x, dy) pairs); the low-precision weight copies
        self.deferred: dict[nn.Parameter, tuple[torch.Tensor, list[tuple[torch.Tensor, torch.Tensor]]]] = {}
        self._low: dict[nn.Parameter, torch.Tensor] = {}

    def linear(self, x: torch.Tensor, weight: nn.Parameter, bias: torch.Tensor) -> torch.Tensor:
        """``x @ weight^T + bias`` whose weight and bias gradients wait for :meth:`backward` (autograd gives
        ``x`` its gradient as usual). Under autocast the weight is cast once per rollout, as autocast caches it."""
        if not torch.is_grad_enabled():
            return self._untaped(x, weight, bias)
        low = self._lowered(weight, x)
        pairs = self.deferred.setdefault(weight, (bias, []))[1]
        return _DeferredWeightLinear.apply(x, low, bias.detach().to(low.dtype), pairs)

    def _lowered(self, weight: nn.Parameter, x: torch.Tensor) -> torch.Tensor:
        """The weight in the compute dtype (bf16 under autocast), cast once per rollout and reused by the backward.
        It is a leaf that asks for a gradient (and never gets one), so a deferred linear's backward runs even for
        a step whose input needs none (the rollout's first hidden state), and that step's dy is kept."""
        low = self._low.get(weight)
        if low is None:
            device = x.device.type
            dtype = torch.get_autocast_dtype(device) if torch.is_autocast_enabled(device) else weight.dtype
            low = self._low[weight] = weight.detach().to(dtype).requires_grad_(True)
        return low

    def _untaped(self, x: torch.Tensor, weight: nn.Parameter, bias: torch.Tensor) -> torch.Tensor:
        """A step without gradients (the rollout's last value): nothing recorded, and the rollout's weight copy
        reused where there is one, instead of autocast casting the weight again (7 ms for the paper's W_ih)."""
        low = self._low.get(weight)
        if low is None:
            return F.linear(x, weight, bias)
        return F.linear(x.to(low.dtype), low.detach(), bias.to(low.dtype))

    def project(self, x: torch.Tensor) -> torch.Tensor:
        """``x @ W_ih^T + b_ih`` as a fresh leaf (recorded only when gradients are on)."""
        cell = self.cell
        if not torch.is_grad_enabled():
            return self._untaped(x, cell.weight_ih, cell.bias_ih)
        low = self._lowered(cell.weight_ih, x)
        with torch.no_grad():
            leaf = F.linear(x.to(low.dtype), low, cell.bias_ih.to(low.dtype))
        leaf.requires_grad_(True)
        self.inputs.append(x)
        self.leaves.append(leaf)
        return leaf

    def step(self, lstm: StackedLSTM, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
        """One time step of ``lstm`` (which calls this while the tape is attached), its projections taped."""
        return _taped_step(self, lstm, x, state)

    def backward(self) -> None:
        """Accumulate ``W_ih``/``b_ih`` gradients and back-propagate into the inputs, then the deferred weights'
        gradients; then forget the rollout."""
        used = [(x, leaf.grad) for x, leaf in zip(self.inputs, self.leaves) if leaf.grad is not None]
        self.inputs, self.leaves = [], []
        deferred, lowered, self.deferred, self._low = self.deferred, self._low, {}, {}
        for weight, (bias, pairs) in deferred.items():
            if not pairs:
                continue
            x = torch.cat([p[0] for p in pairs])
            g = torch.cat([p[1] for p in pairs])
            _accumulate(weight, (g.t() @ x.to(g.dtype)).to(weight.dtype))
            _accumulate(bias, g.sum(0, dtype=torch.float32).to(bias.dtype))
        if not used:
            return
        x = torch.cat([u[0] for u in used])
        g = torch.cat([u[1] for u in used])
        w, b = self.cell.weight_ih, self.cell.bias_ih
        low = g.dtype  # bfloat16 under autocast: the matmuls run in it, the gradients land in float32
        _accumulate(w, (g.t() @ x.detach().to(low)).to(w.dtype))
        _accumulate(b, g.sum(0).to(b.dtype))
        if x.requires_grad:
            # the forward's cast, reused (project() made it: a leaf recorded here came from there)
            torch.autograd.backward(x, (g @ lowered[w].detach()).to(x.dtype))


def _accumulate(param: torch.Tensor, grad: torch.Tensor) -> None:
    if param.grad is None:
        param.grad = grad
    else:
        param.grad.add_(grad)


class _DeferredWeightLinear(torch.autograd.Function):
    """``y = x W^T + b`` (``W``, ``b`` already in the compute dtype; no gradient reaches them) whose backward
    returns the gradient of ``x`` only and appends ``(x, dy)`` to ``pairs`` for :meth:`InputTape.backward`."""

    @staticmethod
    def forward(ctx, x, weight, bias, pairs):  # type: ignore[override]
        xl = x.detach().to(weight.dtype)
        ctx.save_for_backward(weight)
        ctx.pairs, ctx.xl, ctx.x_dtype = pairs, xl, x.dtype
        return F.linear(xl, weight, bias)

    @staticmethod
    def backward(ctx, dy):  # type: ignore[override]
        (weight,) = ctx.saved_tensors
        dy = dy.to(weight.dtype)
        ctx.pairs.append((ctx.xl, dy))
        dx = (dy @ weight).to(ctx.x_dtype) if ctx.needs_input_grad[0] else None
        return dx, None, None, None  # the weight's and bias's gradients come from InputTape.backward


def _lstm_cell(gates_ih: torch.Tensor, h: torch.Tensor, c: torch.Tensor, cell: nn.LSTMCell,
               tape: InputTape | None = None) -> State:
    """``nn.LSTMCell`` given its input projection; the same operations in the same order as ATen's CPU cell."""
    project = tape.linear if tape is not None else F.linear
    hidden = project(h, cell.weight_hh, cell.bias_hh)
    gates = hidden + gates_ih
    i, f, g, o = gates.chunk(4, 1)
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
    return torch.sigmoid(o) * torch.tanh(c), c


def _taped_step(tape: InputTape, lstm: StackedLSTM, x: torch.Tensor, state: State) -> tuple[torch.Tensor, State]:
    h_prev, c_prev = state
    hs, cs = [], []
    for i, cell in enumerate(lstm.cells):
        gates_ih = tape.project(x) if i == 0 else tape.linear(x, cell.weight_ih, cell.bias_ih)
        h, c = _lstm_cell(gates_ih, h_prev[i], c_prev[i], cell, tape)
        hs.append(h)
        cs.append(c)
        x = h
    return x, (torch.stack(hs), torch.stack(cs))
