"""How many cores this process should use: its CPU affinity minus what other processes keep busy.

torch's thread pool assumes the cores it is given are free. On a shared machine a second busy process makes every
parallel region wait for the thread that lost its core, and a 2-thread run slows far more than its share (we
measured a 3.3x slower evaluation with one other training beside it). So the trainers and the evaluation ask
:func:`free_cores` how many cores are idle — from ``/proc/stat`` over a short window, minus this process's own
use, with niced work (which yields to us) counted as idle — and :class:`ThreadGovernor` re-asks every few seconds
during a long run. Off Linux (no ``/proc``) every core counts as free.

"This process's own use" includes the compilers it runs: ``torch.compile``'s Inductor compiles its C++ kernels in
a sidecar process (``torch/_inductor/compile_worker``) with a pool of workers that run ``g++``. Counted as another
user, a cold compile (a minute of both cores) made the governor drop to one thread right after it, and a new
thread count makes Dynamo recompile every graph: a fresh machine's bench measured a second compile (issue #25).
"""

from __future__ import annotations

import os
import re
import time
from collections.abc import Callable
from pathlib import Path

PROC = Path("/proc")
# the compile sidecar's entry point, in its command line: torch/_inductor/compile_worker/__main__.py
COMPILE_WORKER = "_inductor/compile_worker"
# a C/C++ compiler driver run by this process (its cc1plus, as and ld are its children): g++, c++-12, clang++ ...
COMPILER = re.compile(r"^(?:.+-)?(?:cc|c\+\+|gcc|g\+\+|clang|clang\+\+)(?:-[0-9.]+)?$")


def affinity_cores() -> int:
    """Cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def cpu_ticks(proc: Path = PROC, pid: int | None = None) -> tuple[int, int] | None:
    """(ticks all cores spent busy, not counting niced work; ticks this process spent, with the children it reaped
    and the compilers it runs: :func:`own_ticks`) or None without /proc."""
    try:
        fields = (proc / "stat").read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    table = process_table(proc)
    pid = os.getpid() if pid is None else pid
    if pid not in table:
        return None
    user, _nice, system, _idle, _iowait, irq, softirq, steal = (int(v) for v in fields[1:9])
    return user + system + irq + softirq + steal, own_ticks(pid, table, proc)


def process_table(proc: Path = PROC) -> dict[int, tuple[int, str, int]]:
    """pid -> (parent pid, command name, ticks it spent with those of the children it reaped) of every process."""
    table: dict[int, tuple[int, str, int]] = {}
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            text = (entry / "stat").read_text()
            comm = text[text.index("(") + 1:text.rindex(")")]
            f = text.rsplit(")", 1)[1].split()
            table[int(entry.name)] = (int(f[1]), comm, int(f[11]) + int(f[12]) + int(f[13]) + int(f[14]))
        except (OSError, ValueError, IndexError):  # gone meanwhile, or not readable
            continue
    return table


def _is_compiler(pid: int, comm: str, proc: Path) -> bool:
    """A compiler driver, or torch Inductor's compile sidecar (read from its command line)."""
    if COMPILER.match(comm):
        return True
    try:
        return COMPILE_WORKER.encode() in (proc / str(pid) / "cmdline").read_bytes()
    except OSError:
        return False


def own_ticks(pid: int, table: dict[int, tuple[int, str, int]], proc: Path = PROC) -> int:
    """Ticks of ``pid`` (with its reaped children) plus those of every compiler below it and all their children.

    Other children (a data worker, a deliberate hog) stay other users: they run beside this process's threads.
    """
    children: dict[int, list[int]] = {}
    for child, (parent, _, _) in table.items():
        children.setdefault(parent, []).append(child)
    total, todo = table[pid][2], [(c, False) for c in children.get(pid, [])]
    while todo:
        p, compiling = todo.pop()
        compiling = compiling or _is_compiler(p, table[p][1], proc)
        if compiling:
            total += table[p][2]
        todo.extend((c, compiling) for c in children.get(p, []))
    return total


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
