"""The batched trainer's one seam to its speed machinery: :class:`SpeedPath`.

A training loop asks four things of its policy: one step of a rollout, the bootstrap value after it, a replay of
stored observations, and the backward of a loss. ``SpeedPath`` answers them and hides what makes them fast here:

- the policy step eager or ``torch.compile``-d (:mod:`mtnav.speed.compile`);
- bf16 autocast where the hardware runs it fast, over one region per rollout (:mod:`mtnav.speed.hardware`);
- the LSTM's input tape, which defers a kept rollout graph's LSTM weight gradients to one matmul each
  (:mod:`mtnav.speed.lstm_tape`);
- the maps as cells of a table, gathered step by step and differentiated once a rollout (:mod:`mtnav.speed.cell_tape`).

``plain=True`` (the training option ``speed=plain``) answers the same four calls with none of it: eager, float32,
dense maps, autograd step by step. Both give the same update to float rounding (``tests/speed/``), so the plain
path is the one to read, and the one to trust when a speed trick is in doubt.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from torch import nn

from mtnav.models.recurrent import State
from mtnav.speed.cell_tape import CellTape
from mtnav.speed.compile import CompileClock, PolicyStep, compile_clock, wants_compile
from mtnav.speed.hardware import default_threads, set_threads, use_bf16
from mtnav.speed.lstm_tape import InputTape
from mtnav.thinking.cells import CELLS

def wants_cells(policy: nn.Module, image_cells: str, plain: bool) -> bool | None:
    """The vector env's ``cells`` for the option ``image_cells``: never on the plain path or for a model that does
    not read the image; None: where the data allows it."""
    if plain or "image" not in getattr(policy, "required_inputs", {}) or image_cells == "off":
        return False
    return True if image_cells == "on" else None


class SpeedPath:
    """``policy``'s rollout step, bootstrap value, replay and backward, fast or (``plain``) plain.

    ``keep_graph``: the rollout's forward passes are the ones the loss differentiates (A2C), so they run with
    gradients and may defer theirs to :meth:`backward`; else (PPO) they run without, and :meth:`replay` forms the
    graph. ``image_table``: the env's cell table when it gives maps as cells. ``compile_mode``, ``total_steps`` and
    ``dropout`` (the model has some) decide the compile (:func:`~mtnav.speed.compile.wants_compile`).
    """

    def __init__(self, policy: nn.Module, device: torch.device, *, keep_graph: bool, plain: bool = False,
                 precision: str = "fp32", compile_mode: str = "off", total_steps: int = 0, dropout: bool = False,
                 image_table: np.ndarray | None = None) -> None:
        if plain and image_table is not None:
            raise ValueError("the plain path reads dense maps: build its env with cells=False")
        self.policy, self.device, self.keep_graph, self.plain = policy, device, keep_graph, plain
        self.bf16 = not plain and use_bf16(precision, device)
        self.cells = image_table is not None
        # in bf16 under bf16 autocast: cast once, not by every rollout's projection
        self.image_table = (torch.from_numpy(np.array(image_table)).to(device, torch.bfloat16 if self.bf16 else
                                                                        torch.float32) if self.cells else None)
        self.keys = [CELLS if k == "image" and self.cells else k for k in policy.required_inputs]
        self._step = PolicyStep(policy, not plain and wants_compile(compile_mode, total_steps, device, self.bf16,
                                                                   dropout=dropout))
        self._lstm = getattr(policy, "lstm", None)
        self._cell_tape: CellTape | None = None
        self._deferred: list[InputTape | CellTape] = []  # the last kept rollout's, for backward()

    @property
    def compiled(self) -> bool:
        """Whether the policy step runs compiled (false once a compile has failed)."""
        return self._step.compiled

    def autocast(self) -> Any:
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.bf16)

    @contextmanager
    def rollout(self) -> Iterator[None]:
        """The region of one rollout's :meth:`observe`, :meth:`step` and :meth:`value` calls: gradients where the
        graph is kept, one autocast region (each weight cast to bf16 once), the tapes attached."""
        taped = not self.plain and self.keep_graph and self._lstm is not None and not self._step.compiled
        lstm_tape = InputTape(self._lstm.cells[0]) if taped else None  # a compiled step differentiates it whole
        if self._lstm is not None:
            self._lstm.tape = lstm_tape
        try:
            with torch.set_grad_enabled(self.keep_graph), self.autocast():
                self._cell_tape = self._new_cell_tape(defer=self.keep_graph)
                yield
        finally:
            if self._lstm is not None:
                self._lstm.tape = None  # only the rollout's own forward passes are taped
        if self.keep_graph:  # the LSTM's input projection feeds the encoders: its tape goes first
            self._deferred = [t for t in (lstm_tape, self._cell_tape) if t is not None]
        self._cell_tape = None

    def observe(self, obs: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        """A rollout step's observation as the policy reads it (with the cells' rows where maps are cells)."""
        tape = self._cell_tape
        return obs if tape is None else {**obs, **tape.observe(obs[CELLS])}

    def step(self, obs: dict[str, torch.Tensor], hidden: State, mask: torch.Tensor
             ) -> tuple[torch.Tensor, torch.Tensor, State]:
        """(logits, value, hidden) of one rollout step, logits and value in float32."""
        logits, value, hidden = self._step(self.observe(obs), hidden, mask)
        return logits.float(), value.float(), hidden

    def value(self, obs: dict[str, torch.Tensor], hidden: State, mask: torch.Tensor) -> torch.Tensor:
        """The bootstrap value after the rollout (in its region: the weights' bf16 casts are reused), without
        gradients (nothing is taped or kept)."""
        with torch.no_grad():
            return self.step(obs, hidden, mask)[1]

    def replay(self, net: nn.Module, obs: dict[str, torch.Tensor], hidden: State, masks: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor]:
        """(logits, values) of stored observations ``(T * B, ...)`` replayed through ``net`` from ``hidden``."""
        with self.autocast():
            tape = self._new_cell_tape(defer=False)
            if tape is not None:
                obs = {**obs, **tape.observe(obs[CELLS])}
            logits, values, _, _ = net(obs, hidden, masks)
        return logits.float(), values.float()

    def backward(self, loss: torch.Tensor) -> None:
        """``loss.backward()``, then what the kept rollout deferred; the gradients land in ``.grad`` as autograd's
        would."""
        loss.backward()
        deferred, self._deferred = self._deferred, []
        for tape in deferred:
            tape.backward()

    def _new_cell_tape(self, defer: bool) -> CellTape | None:
        """The thinkings' cell inputs by the current weights (None without cells): made under the rollout's or the
        replay's grad mode and autocast, after each optimizer step anew."""
        return CellTape(self.policy.cell_inputs(self.image_table), defer) if self.cells else None


# What the rest of mtnav may use of the speed machinery: this module is the seam (an import contract).
__all__ = ["CellTape", "CompileClock", "SpeedPath", "compile_clock", "default_threads", "set_threads", "wants_cells"]
