"""How many cores this process should use: its CPU affinity minus what other processes keep busy.

torch's thread pool assumes the cores it is given are free. On a shared machine a second busy process makes every
parallel region wait for the thread that lost its core, and a 2-thread run slows far more than its share (we
measured a 3.3x slower evaluation with one other training beside it). So the trainers and the evaluation ask
:func:`free_cores` how many cores are idle — from ``/proc/stat`` over a short window, minus this process's own
use, with niced work (which yields to us) counted as idle — and :class:`ThreadGovernor` re-asks every few seconds
during a long run. Off Linux (no ``/proc``) every core counts as free.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

PROC_STAT = Path("/proc/stat")
PROC_SELF = Path("/proc/self/stat")


def affinity_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def cpu_ticks() -> tuple[int, int] | None:
    """(ticks all cores spent busy, not counting niced work; ticks this process spent) or None without /proc."""
    try:
        fields = PROC_STAT.read_text().splitlines()[0].split()
        own = PROC_SELF.read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    user, _nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields[1:9])
    return user + system + irq + softirq + steal, int(own[11]) + int(own[12])  # utime, stime


def others_busy(before: tuple[int, int], after: tuple[int, int], seconds: float) -> float:
    """Cores that other (un-niced) processes kept busy between two :func:`cpu_ticks` readings."""
    ticks_per_s = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    busy = (after[0] - before[0]) - (after[1] - before[1])
    return max(0.0, busy / ticks_per_s / max(seconds, 1e-6))


def threads_for(cores: int, busy_elsewhere: float) -> int:
    """The thread count for ``cores`` when other processes keep ``busy_elsewhere`` of them busy (at least 1)."""
    return max(1, min(cores, int(cores - busy_elsewhere + 0.5)))


def free_cores(window_s: float = 0.25, cores: int | None = None) -> int:
    """Idle cores now (sampled over ``window_s``), at least 1; all cores where ``/proc`` is not there."""
    cores = cores or affinity_cores()
    before = cpu_ticks()
    if before is None:
        return cores
    time.sleep(window_s)
    after = cpu_ticks()
    return threads_for(cores, others_busy(before, after, window_s)) if after else cores


class ThreadGovernor:
    """Every ``interval_s`` seconds, sets torch's threads to the cores that other processes leave free.

    ``set_threads`` is ``torch.set_num_threads`` (injected so that this module stays torch-free); call
    :meth:`tick` between updates. ``max_threads`` caps it (the cores of this rank).
    """

    def __init__(self, set_threads: Callable[[int], None], max_threads: int, interval_s: float = 10.0,
                 read: Callable[[], tuple[int, int] | None] = cpu_ticks,
                 clock: Callable[[], float] = time.monotonic, start: int | None = None) -> None:
        self.set_threads, self.max_threads, self.interval_s = set_threads, max(1, max_threads), interval_s
        self.read, self.clock = read, clock
        self.threads = min(self.max_threads, start or self.max_threads)  # what the caller set to begin with
        self._last, self._t = read(), clock()

    def tick(self) -> int:
        """Re-decide if the interval has passed; returns the thread count in force."""
        now = self.clock()
        if self._last is None or now - self._t < self.interval_s:
            return self.threads
        current = self.read()
        if current is None:
            return self.threads
        target = threads_for(self.max_threads, others_busy(self._last, current, now - self._t))
        self._last, self._t = current, now
        if target != self.threads:
            self.set_threads(target)
            self.threads = target
        return self.threads
