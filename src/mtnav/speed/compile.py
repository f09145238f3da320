"""The one seam for the batched trainer's speed tricks: the policy step it calls, eager or compiled.

Why: on a CPU the ``small`` model's step is about a thousand small kernels, and their dispatch — not arithmetic —
is most of a training update (profiled in issue #12: ~9 ms a step at 32 environments against ~1 ms of FLOPs).
``torch.compile`` (Inductor's C++ backend) fuses them into a few dozen, forward and backward alike, and the kept
rollout graph stays as it is. The trainer calls ``step(obs, hidden, mask) -> (logits, value, hidden)`` and does
not know which one it got.

``compile`` (training option): ``off``; ``on``; ``auto`` — on for runs long enough to pay the compile back
(:data:`AUTO_MIN_STEPS`; the first compile here takes about 50 s, later ones about 5 s from Inductor's cache), except
bf16 autocast or dropout on a CPU, where it does not pay (:func:`wants_compile`). Dropout
draws through eager's random stream (``fallback_random``), so a compiled run is seeded like an eager one. If the
compile fails (no C++ compiler, an unsupported op), the step logs why and runs eager: slower, never wrong.

:func:`compile_clock` times the compiles themselves (torch's compile-start/end callbacks), so that the bench can warm
up until they are over and leave them out of its window, and a run can say what its compile cost. A compiled graph
is specialised to ``torch.get_num_threads()``: a new thread count (the governor's, :mod:`mtnav.cores`) compiles
every graph again, once per count.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import torch
from torch import nn

from mtnav.models.recurrent import State

log = logging.getLogger(__name__)

AUTO_MIN_STEPS = 200_000  # auto compiles a run of at least this many env steps (or any episode-capped run)

Step = Callable[[dict[str, torch.Tensor], State, torch.Tensor], tuple[torch.Tensor, torch.Tensor, State]]


class CompileClock:
    """Wall seconds this process spent in ``torch.compile`` (Dynamo frames and lazily compiled backward graphs), and
    how many compiles ended; nested compiles count once (torch calls back on the outermost only)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self.count = 0
        self._started: float | None = None
        self._lock = threading.Lock()

    def start(self, _args: Any = None) -> None:
        with self._lock:
            self._started = time.perf_counter()

    def end(self, _args: Any = None) -> None:
        with self._lock:
            if self._started is not None:
                self.seconds += time.perf_counter() - self._started
                self.count += 1
                self._started = None


_CLOCK: CompileClock | None = None


def compile_clock() -> CompileClock:
    """This process's :class:`CompileClock`, hooked into torch's compile callbacks (again after a
    ``torch._dynamo.reset()``, which drops them). Dynamo is not imported for it (1-2 s): until something imports it,
    nothing compiles, and :class:`PolicyStep` asks again once it has. Where this torch has no callbacks the clock
    never moves."""
    global _CLOCK
    if _CLOCK is None:
        _CLOCK = CompileClock()
    dynamo = sys.modules.get("torch._dynamo")
    handler = getattr(dynamo, "callback_handler", None)
    if dynamo is not None and handler is None:
        log.debug("this torch has no compile callbacks: compile times are not measured")
    elif handler is not None and _CLOCK.start not in handler.start_callbacks:
        handler.register_start_callback(_CLOCK.start)
        handler.register_end_callback(_CLOCK.end)
    return _CLOCK


def wants_compile(mode: str, total_steps: int, device: torch.device, bf16: bool = False,
                  dropout: bool = False) -> bool:
    """Whether the ``compile`` option asks for a compiled step on ``device`` for a run of ``total_steps``.

    ``auto`` leaves bf16 autocast on a CPU eager: measured side by side (``mtnav bench train``, 2 cores), the
    compiled ``paper`` model in bf16 ran 1,017 env steps/s against eager's 1,235, while the ``small`` model in fp32
    ran 4,040 against 2,790. It also leaves a model with dropout on a CPU eager: its masks are drawn through eager's
    random stream (``fallback_random``), which splits the compiled graph, and the ``small`` model with the paper's
    dropout 0.3 ran 4,025 env steps/s compiled against eager's 4,811 (without dropout 4,767 against 3,768; issue
    #25, a fresh clone, warm cache).
    """
    if mode == "on":
        return True
    if mode == "off":
        return False
    long_run = total_steps == 0 or total_steps >= AUTO_MIN_STEPS  # 0: capped by episodes, i.e. the long presets
    if device.type == "cpu":
        return long_run and not bf16 and not dropout
    return long_run and device.type == "cuda"


class PolicyStep:
    """``step(obs, hidden, mask) -> (logits, value, hidden)`` of ``policy``; compiled when ``compiled`` is true.

    ``compiled`` reports what runs after the first call (false once a compile has failed).
    """

    def __init__(self, policy: nn.Module, compiled: bool) -> None:
        self.policy = policy
        self.compiled = compiled
        self._fn: Any = self._eager
        if compiled:
            import torch._inductor.config as inductor

            inductor.fallback_random = True  # dropout masks from torch's own generator, as eager draws them
            # Dynamo caches compiled code per code object, and every PolicyStep shares ``_eager``'s: without a reset a
            # process that trains one model after another (a report's job worker) would pile up guards until the
            # recompile limit turns compiling off. A process compiles one policy at a time.
            torch._dynamo.reset()
            compile_clock()  # the reset dropped the clock's callbacks
            self._fn = torch.compile(self._eager, dynamic=False, fullgraph=True)

    def _eager(self, obs: dict[str, torch.Tensor], hidden: State, mask: torch.Tensor
               ) -> tuple[torch.Tensor, torch.Tensor, State]:
        logits, value, hidden, _ = self.policy(obs, hidden, mask)
        return logits, value, hidden

    def __call__(self, obs: dict[str, torch.Tensor], hidden: State, mask: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor, State]:
        if self._fn is self._eager:
            return self._eager(obs, hidden, mask)
        try:
            return self._fn(obs, hidden, mask)
        except (KeyError, ValueError):
            raise  # the model's own input errors, not the compiler's
        except Exception as e:  # noqa: BLE001 - any compiler failure: fall back, say why
            log.warning("torch.compile of the policy step failed (%s: %s); training eager", type(e).__name__,
                        str(e).splitlines()[0] if str(e) else "")
            self._fn, self.compiled = self._eager, False
            return self._eager(obs, hidden, mask)
