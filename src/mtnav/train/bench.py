"""``mtnav bench train``: the batched trainer's and the A3C trainer's throughput, their ratio, memory, and the limit.

``--preset quick|paper`` picks the training preset (default ``paper``); both trainers train its model. Beside
each rate the bench prints the arithmetic bound: the FLOPs of one environment step's forward and backward pass
(counted by ``torch.utils.flop_counter`` on the preset's model) against the matmul rate this machine reaches
(a 1024³ matmul in the preset's precision, on the trainer's threads), so ``fraction_of_bound`` says how much of
the hardware the trainer uses.

Targets (issue #5), ``paper`` preset on the machine's cores (the batched trainer with its 32 environments and
``precision=auto``: bf16 matmuls where the CPU has AVX512-BF16/AMX or on a GPU; A3C in float32 as the paper ran it): the batched trainer >= 500 environment steps/s and
>= 15x the A3C trainer (as many workers as cores) in the same run; the batched trainer's resident memory with the
whole 120-scene dataset <= 4 GB. Both trainers run in memory (no run folder); throughput is counted after a
warm-up (the first update; the A3C workers' start-up), so it is the steady rate of training, losses included.
"""

from __future__ import annotations

import argparse
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import torch

from mtnav.errors import OptionError
from mtnav.train.common import default_threads

TARGETS = {"batched_steps_per_s": 500.0, "ratio": 15.0, "rss_mb": 4096.0}


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def step_flops(model_cfg: Any, batch: int = 64) -> tuple[float, float]:
    """FLOPs of one environment step: (forward, forward + backward) of the model at ``batch`` envs, per env."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from mtnav.models.observation import dummy_observation
    from mtnav.models.policy import build_policy

    model = build_policy(model_cfg).train()
    obs, hidden = dummy_observation(batch), model.initial_state(batch)
    with FlopCounterMode(display=False) as forward:
        model(obs, hidden, torch.ones(batch))
    with FlopCounterMode(display=False) as both:
        logits, value, _, _ = model(obs, hidden, torch.ones(batch))
        (logits.sum() + value.sum()).backward()
    return forward.get_total_flops() / batch, both.get_total_flops() / batch


def matmul_rate(bf16: bool = False, size: int = 1024, seconds: float = 1.0) -> float:
    """FLOP/s of a ``size``³ matmul on the current torch threads (bfloat16 or float32)."""
    import torch

    dtype = torch.bfloat16 if bf16 else torch.float32
    a, b = torch.randn(size, size, dtype=dtype), torch.randn(size, size, dtype=dtype)
    a @ b  # warm-up
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        a @ b
        n += 1
    return 2.0 * size**3 * n / (time.perf_counter() - t0)


def bench_batched(data: str, seconds: float, overrides: list[str], preset: str = "paper") -> dict[str, Any]:
    from mtnav.train.batched import BatchedTrainer
    from mtnav.train.config import train_config

    from mtnav.train.common import Validator

    cfg = train_config(preset, [f"data={data}", "total_steps=1000000000", "progress=false", *overrides])
    trainer = BatchedTrainer(cfg)
    validator = Validator(trainer.dataset, cfg)  # a training process also holds the val scenes
    try:
        rate = _steady_rate(trainer, seconds)
    finally:
        trainer.env.close()  # env worker processes, if any
    _, flops = step_flops(trainer.model_cfg)
    peak = matmul_rate(trainer.bf16)
    return {"batched_steps_per_s": round(rate, 1), "num_envs": cfg.num_envs, "rollout": cfg.rollout,
            "compiled": trainer.step.compiled, "threads_used": torch.get_num_threads(),
            "flops_per_step": round(flops), "matmul_gflops": round(peak / 1e9, 1),
            "bound_steps_per_s": round(peak / flops, 1), "fraction_of_bound": round(rate * flops / peak, 4),
            "precision": "bf16" if trainer.bf16 else "fp32",
            "scenes_loaded": len(trainer.scenes) + len(validator.env.bank.names), "threads": cfg.threads or default_threads()}


def _steady_rate(trainer: Any, seconds: float) -> float:
    """Env steps/s of whole updates after two warm-up updates (the first compiles, where the step is compiled;
    the second runs every graph once more, so no compile falls inside the measured window)."""
    per_update = trainer.cfg.rollout * trainer.cfg.num_envs
    for _ in range(2):
        trainer.collect()
        trainer.update()
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        trainer.collect()
        trainer.update()
        if trainer.governor is not None:
            trainer.governor.tick()
        steps += per_update
    return steps / (time.perf_counter() - t0)


def _spin(seconds: float) -> None:  # the hog: one un-niced busy Python process
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def bench_hog(data: str, seconds: float, overrides: list[str], preset: str) -> dict[str, Any]:
    """The batched trainer beside one busy process: threads chosen by the trainer, and fixed at all cores.

    A busy process on a 2-core machine takes half of it; the trainer should lose about that share, not stall.
    """
    import multiprocessing as mp

    from mtnav.train.batched import BatchedTrainer
    from mtnav.train.config import train_config

    out: dict[str, Any] = {}
    ctx = mp.get_context("spawn")
    for label, extra in (("hog_steps_per_s", []), ("hog_fixed_threads_steps_per_s", [f"threads={default_threads()}"])):
        hog = ctx.Process(target=_spin, args=(seconds * 4 + 120,), daemon=True)
        hog.start()
        try:
            time.sleep(1.0)  # the hog is busy before the trainer looks at the cores
            cfg = train_config(preset, [f"data={data}", "total_steps=1000000000", "progress=false", *overrides, *extra])
            trainer = BatchedTrainer(cfg)
            try:
                out[label] = round(_steady_rate(trainer, seconds), 1)
            finally:
                trainer.env.close()
            if label == "hog_steps_per_s":
                out["hog_threads_used"] = torch.get_num_threads()
        finally:
            hog.terminate()
            hog.join()
    return out


def bench_a3c(data: str, seconds: float, preset: str = "paper") -> dict[str, Any]:
    from mtnav.train.a3c import A3CTrainer
    from mtnav.train.config import train_config

    workers = default_threads()
    cfg = train_config(preset, [f"data={data}", "trainer=a3c", f"workers={workers}", "total_steps=1000000000",
                                "progress=false", "precision=fp32"])
    trainer = A3CTrainer(cfg)
    out = trainer.measure(seconds)
    return {"a3c_steps_per_s": round(out, 2), "a3c_workers": workers}


def bench_train(data: str | Path, seconds: float = 30.0, overrides: list[str] | None = None,
                preset: str = "paper", hog: bool = False) -> dict[str, Any]:
    """Both trainers on ``data``; ``overrides`` (key=value) change the batched trainer's config only."""
    overrides = list(overrides or [])
    b = bench_batched(str(data), seconds, overrides, preset)
    rss = _peak_rss_mb()
    if hog:
        b.update(bench_hog(str(data), seconds, overrides, preset))
        b["hog_slowdown"] = round(b["batched_steps_per_s"] / max(b["hog_steps_per_s"], 1e-9), 2)
        b["hog_fixed_threads_slowdown"] = round(b["batched_steps_per_s"] / max(b["hog_fixed_threads_steps_per_s"], 1e-9), 2)
    a = bench_a3c(str(data), seconds, preset)
    out = {**b, **a, "ratio": round(b["batched_steps_per_s"] / max(a["a3c_steps_per_s"], 1e-9), 1),
           "rss_mb": round(rss), "cores": default_threads(), "cpu_count": os.cpu_count(), "preset": preset,
           "a3c_fraction_of_bound": round(a["a3c_steps_per_s"] * b["flops_per_step"] / (b["matmul_gflops"] * 1e9), 4)}
    for key, target in TARGETS.items():
        out[f"{key}_target"] = target
        out[f"{key}_ok"] = bool(out[key] <= target) if key == "rss_mb" else bool(out[key] >= target)
    print(f"train bench on {data} ({b['scenes_loaded']} train + val scenes loaded), {preset} preset, "
          f"{out['cores']} cores")
    print(f"  model: {b['flops_per_step'] / 1e6:.2f} MFLOP per env step (forward + backward); a 1024^3 "
          f"{b['precision']} matmul runs at {b['matmul_gflops']:.1f} GFLOP/s: bound {b['bound_steps_per_s']:,.0f} "
          "env steps/s")
    print(f"  batched A2C  {b['batched_steps_per_s']:8.1f} env steps/s  ({100 * b['fraction_of_bound']:.1f} % of the "
          f"bound; target >= {TARGETS['batched_steps_per_s']:.0f}; {b['num_envs']} envs x {b['rollout']} steps, "
          f"{b['precision']} matmuls)")
    print(f"  A3C          {a['a3c_steps_per_s']:8.1f} env steps/s  ({100 * out['a3c_fraction_of_bound']:.2f} % of the "
          f"bound; {a['a3c_workers']} workers, fp32 as the paper's)")
    print(f"  ratio        {out['ratio']:8.1f}x            (target >= {TARGETS['ratio']:.0f}x)")
    print(f"  batched trainer peak resident memory {rss:,.0f} MB (target <= {TARGETS['rss_mb']:,.0f})")
    print(f"  batched step: {'compiled' if b['compiled'] else 'eager'}, {b['threads_used']} torch thread(s)")
    if hog:
        print(f"  beside a CPU hog: {b['hog_steps_per_s']:8.1f} env steps/s with the trainer's own thread choice "
              f"({b['hog_threads_used']}; {b['hog_slowdown']:.2f}x slower than idle), "
              f"{b['hog_fixed_threads_steps_per_s']:.1f} with threads={out['cores']} fixed "
              f"({b['hog_fixed_threads_slowdown']:.2f}x slower)")
    return out


def bench_train_cli(args: argparse.Namespace) -> dict[str, Any]:
    """``mtnav bench train [--data DIR] [--quick] [--preset quick|paper]``: without DIR, a 4-scene dataset is
    built in a temp folder (the memory target is about the 120-scene dataset: build it with ``mtnav data build``
    and pass it)."""
    seconds = 5.0 if getattr(args, "quick", False) else 30.0
    data = getattr(args, "data", None)
    options = list(getattr(args, "options", None) or [])
    preset = getattr(args, "preset", None) or "paper"
    hog = bool(getattr(args, "hog", False))
    if preset not in ("quick", "paper"):
        raise OptionError(f"--preset must be quick or paper, got {preset!r}")
    if data is not None and Path(data).is_dir():
        return bench_train(data, seconds, options, preset, hog)
    from mtnav.testing.datasets import build_test_dataset

    with tempfile.TemporaryDirectory(prefix="mtnav-bench-") as tmp:
        return bench_train(build_test_dataset(Path(tmp) / "ds"), seconds, options, preset, hog)
