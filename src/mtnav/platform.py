"""The platform a number was measured on: CPU model and the flags its kernels pick, torch's build and threads.

One seed's val SR has moved by 20 points between two machines, so every run and report records this beside its
numbers (``platform.json`` in a run folder, ``info.platform`` in a report's JSON).
"""

from __future__ import annotations

import os
import platform as _platform
from typing import Any

# the CPU features that change which kernels torch runs (and so the floating-point results)
KERNEL_FLAGS = ("avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "avx512_fp16", "amx_bf16", "amx_tile", "neon")


def cpu_model_and_flags() -> tuple[str, list[str]]:
    """The CPU's model name and which of :data:`KERNEL_FLAGS` it has (from ``/proc/cpuinfo``; empty elsewhere)."""
    model, flags = _platform.processor() or _platform.machine(), set()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name":
                    model = value.strip()
                elif key in ("flags", "Features"):
                    flags = set(value.split())
                if model and flags:
                    break
    except OSError:
        pass
    return model, [f for f in KERNEL_FLAGS if f in flags]


def platform_info() -> dict[str, Any]:
    import torch

    model, flags = cpu_model_and_flags()
    return {
        "machine": _platform.machine(), "system": _platform.system(), "python": _platform.python_version(),
        "cpu": model, "cpu_flags": flags, "cpu_count": os.cpu_count(),
        "torch": torch.__version__, "torch_cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "torch_threads": torch.get_num_threads(),
        "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
    }
