"""The hardware side of speed: bfloat16 where it is fast, and the torch threads a process may use.

``precision`` (training option): ``fp32``; ``bf16`` runs the forward passes under ``torch.autocast`` in bfloat16
(matmuls about 2.4x faster on CPUs with AVX512-BF16 or AMX, and on GPUs) while weights, gradients, Adam, losses and
the LSTM cell state stay float32; ``auto`` picks bf16 where the hardware runs it fast. Threads: the option, or the
cores other processes leave free, re-decided every few seconds by :class:`~mtnav.cores.ThreadGovernor` (a second
busy process then costs about its share of the cores instead of stalling every parallel region).
"""

from __future__ import annotations

import os

import torch

from mtnav.cores import ThreadGovernor, free_cores


def bf16_is_fast(device: torch.device) -> bool:
    """Whether bfloat16 matmuls beat float32 here: a GPU that supports them, or a CPU with AVX512-BF16 / AMX."""
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((line for line in f if line.startswith("flags")), "")
    except OSError:
        return False
    return " avx512_bf16" in flags or " amx_bf16" in flags


def use_bf16(precision: str, device: torch.device) -> bool:
    """The training option ``precision`` (fp32, bf16, auto) resolved on ``device``."""
    return precision == "bf16" or (precision == "auto" and bf16_is_fast(device))


def default_threads(world: int = 1) -> int:
    """Cores this process may use, shared among the local ranks."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:
        cores = os.cpu_count() or 1
    return max(1, cores // max(world, 1))


def set_threads(threads: int, world: int = 1) -> ThreadGovernor | None:
    """Set torch's threads: ``threads`` when given (a run then reruns exactly), else the free share of the cores,
    with the governor that re-decides it (the caller ticks it once an update)."""
    if threads:
        torch.set_num_threads(threads)
        return None
    cores = default_threads(world)
    start = free_cores(cores=cores)
    torch.set_num_threads(start)
    return ThreadGovernor(torch.set_num_threads, cores, start=start)
