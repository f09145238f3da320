"""``mtnav bench train``: the batched trainer's and the A3C trainer's throughput, their ratio, memory, and the limit.

``--preset quick|paper`` picks the training preset (default ``paper``); both trainers train its model. Beside
each rate the bench prints the arithmetic bound: the FLOPs of one environment step's forward and backward pass
(counted by ``torch.utils.flop_counter`` on the preset's model) against the matmul rate this machine reaches
(a 1024³ matmul in the preset's precision, on the trainer's threads), so ``fraction_of_bound`` says how much of
the hardware the trainer uses. It also times the env's share of the window: ``model_only_steps_per_s`` is the
rate an environment that cost nothing would leave, the ceiling of the model's step as implemented. ``--procs N``
measures the batched trainer as N one-thread ranks too (the layout of ``mtnav train --procs N``), with its own
env share.

Targets (issue #5), ``paper`` preset on the machine's cores (the batched trainer with its 32 environments and
``precision=auto``: bf16 matmuls where the CPU has AVX512-BF16/AMX or on a GPU; A3C in float32 as the paper ran it): the batched trainer >= 500 environment steps/s and
>= 15x the A3C trainer (as many workers as cores) in the same run; the batched trainer's resident memory with the
whole 120-scene dataset <= 4 GB. Both trainers run in memory (no run folder); throughput is counted after a
warm-up (the batched trainer: updates until one compiles nothing, so a cold Inductor cache's minute of
``torch.compile`` is not in the window; the A3C workers' start-up), so it is the steady rate of training, losses
included. The compile time is printed and reported apart (``compile_s``); a compile inside the window (the thread
governor picking a new thread count recompiles every graph) is left out of the rate (``compile_in_window_s``).
"""

from __future__ import annotations

import argparse
import datetime
import os
import resource
import tempfile
import time
from pathlib import Path
from typing import Any, NamedTuple

import torch

from mtnav.errors import OptionError
from mtnav.speed.path import default_threads

TARGETS = {"batched_steps_per_s": 500.0, "ratio": 15.0, "rss_mb": 4096.0}
WARMUP_MAX_UPDATES = 20  # a step that still compiles after this many updates is measured as it is


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def step_flops(model_cfg: Any, batch: int = 64) -> tuple[float, float]:
    """FLOPs of one environment step: (forward, forward + backward) of the model at ``batch`` envs, per env."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    from mtnav.models.observation import dummy_observation
    from mtnav.models.policy import build_policy

    model = build_policy(model_cfg).train()
    obs, hidden = dummy_observation(batch, sensors=model_cfg.sensors()), model.initial_state(batch)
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


def _bench_config(preset: str, data: str, options: list[str]) -> Any:
    """The training config a bench trains: ``preset`` on ``data``, never ending, silent, then ``options``."""
    from mtnav.config.train_presets import train_config

    return train_config(preset, [f"data={data}", "total_steps=1000000000", "progress=false", *options])


def bench_batched(data: str, seconds: float, overrides: list[str], preset: str = "paper") -> dict[str, Any]:
    from mtnav.train.batched import BatchedTrainer

    from mtnav.train.common import Validator

    cfg = _bench_config(preset, data, overrides)
    trainer = BatchedTrainer(cfg)
    validator = Validator(trainer.dataset, cfg)  # a training process also holds the val scenes
    try:
        steady = _steady(trainer, seconds)
    finally:
        trainer.env.close()  # env worker processes, if any
    rate, env_share = steady.rate, steady.env_share
    _, flops = step_flops(trainer.model_cfg)
    peak = matmul_rate(trainer.bf16)
    return {"batched_steps_per_s": round(rate, 1), "num_envs": cfg.num_envs, "rollout": cfg.rollout,
            "compiled": trainer.speed.compiled, "threads_used": torch.get_num_threads(),
            "compile_s": round(steady.compile_s, 1), "compile_in_window_s": round(steady.window_compile_s, 1),
            "warmup_updates": steady.warmup_updates,
            "flops_per_step": round(flops), "matmul_gflops": round(peak / 1e9, 1),
            "bound_steps_per_s": round(peak / flops, 1), "fraction_of_bound": round(rate * flops / peak, 4),
            "env_share": round(env_share, 4), "model_only_steps_per_s": round(rate / max(1.0 - env_share, 1e-9), 1),
            "precision": "bf16" if trainer.bf16 else "fp32",
            "scenes_loaded": len(trainer.scenes) + len(validator.env.bank.names), "threads": cfg.threads or default_threads()}


class Steady(NamedTuple):
    """What :func:`_steady` measured: the rate, the env's share of the window, and the compiles kept out of it."""

    rate: float  # env steps/s over the window, its compiles left out
    env_share: float  # share of the window spent in ``env.step``
    compile_s: float  # seconds spent compiling, warm-up and window (0 for an eager step)
    window_compile_s: float  # the part of it inside the window (a new thread count recompiles), left out of the rate
    warmup_updates: int


def _across_ranks(done: bool, compiled_s: float) -> tuple[bool, float]:
    """(any rank is done, the most any rank compiled): ranks step in lockstep (every update all-reduces their
    gradients), so they must stop at the same update or one waits forever for the others' next all-reduce."""
    from mtnav.train.reduce import max_over_ranks

    most_done, most_compiled = max_over_ranks([float(done), compiled_s])
    return most_done > 0, most_compiled


def _warm_up(trainer: Any, clock: Any) -> int:
    """Whole updates until one compiles nothing, on every rank (at least two: the second runs every graph once
    more); returns how many. The governor re-decides meanwhile, so a thread count it picks is compiled here too."""
    for n in range(1, WARMUP_MAX_UPDATES + 1):
        count = clock.count
        trainer.collect()
        trainer.update()
        if trainer.governor is not None:
            trainer.governor.tick()
        compiled, _ = _across_ranks(clock.count != count, 0.0)
        if n >= 2 and not compiled:
            return n
    return WARMUP_MAX_UPDATES


def _steady(trainer: Any, seconds: float) -> Steady:
    """The steady rate of whole updates, after a warm-up that lasts until ``torch.compile`` is done (a cold Inductor
    cache: a minute or more on 2 cores), with any compile inside the window (a new thread count) timed apart.

    The env's share says what an environment that cost nothing would leave: ``rate / (1 - share)`` is the
    ceiling of the model's step (policy, backward, optimizer) in this process. Ranks agree on the update that
    ends the window.
    """
    from mtnav.speed.path import compile_clock

    clock = compile_clock()
    compiled0 = clock.seconds
    per_update = trainer.cfg.rollout * trainer.cfg.num_envs
    warmup = _warm_up(trainer, clock)
    env = trainer.env
    env_step, own, in_env = env.step, "step" in vars(env), [0.0]

    def timed_step(actions: Any) -> Any:
        t = time.perf_counter()
        try:
            return env_step(actions)
        finally:
            in_env[0] += time.perf_counter() - t

    env.step = timed_step
    try:
        steps, t0, window0 = 0, time.perf_counter(), clock.seconds
        while True:
            trainer.collect()
            trainer.update()
            if trainer.governor is not None:
                trainer.governor.tick()
            steps += per_update
            compiling = clock.seconds - window0
            done, in_window = _across_ranks(time.perf_counter() - t0 - compiling >= seconds, compiling)
            if done:
                break
        total = max(time.perf_counter() - t0 - in_window, 1e-9)
    finally:
        if own:
            env.step = env_step
        else:
            del env.step  # the instance attribute: the class's method again
    return Steady(steps / total, min(in_env[0] / total, 1.0), clock.seconds - compiled0, in_window, warmup)


def _spin(seconds: float, owner: int | None = None) -> None:  # the hog: one un-niced busy Python process
    from mtnav.processes import die_with_parent

    die_with_parent(owner)  # a bench killed with -9 leaves no hog spinning
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def bench_hog(data: str, seconds: float, overrides: list[str], preset: str) -> dict[str, Any]:
    """The batched trainer beside one busy process: threads chosen by the trainer, and fixed at all cores.

    A busy process on a 2-core machine takes half of it; the trainer should lose about that share, not stall.
    """
    import multiprocessing as mp

    from mtnav.train.batched import BatchedTrainer

    out: dict[str, Any] = {}
    ctx = mp.get_context("spawn")
    for label, extra in (("hog_steps_per_s", []), ("hog_fixed_threads_steps_per_s", [f"threads={default_threads()}"])):
        hog = ctx.Process(target=_spin, args=(seconds * 4 + 120, os.getpid()), daemon=True)
        hog.start()
        try:
            time.sleep(1.0)  # the hog is busy before the trainer looks at the cores
            cfg = _bench_config(preset, data, [*overrides, *extra])
            trainer = BatchedTrainer(cfg)
            try:
                out[label] = round(_steady(trainer, seconds).rate, 1)
            finally:
                trainer.env.close()
            if label == "hog_steps_per_s":
                out["hog_threads_used"] = torch.get_num_threads()
        finally:
            hog.terminate()
            hog.join()
    return out


def _rank_rate(rank: int, world: int, rendezvous: str, data: str, seconds: float, overrides: list[str], preset: str,
               results: Any, owner: int | None = None) -> None:
    """One rank of :func:`bench_procs` (a spawned process): its steady rate times the ranks, its env share and its
    compile seconds, to ``results``. ``rendezvous`` is the process group's ``init_method``."""
    import torch.distributed as dist

    from mtnav.processes import die_with_parent
    from mtnav.train.batched import BatchedTrainer

    die_with_parent(owner)  # a bench killed with -9 leaves no rank training
    # a rank that fails to start leaves the other waiting in a collective: give up after a few minutes
    dist.init_process_group("gloo", init_method=rendezvous, rank=rank, world_size=world,
                            timeout=datetime.timedelta(seconds=300))
    try:
        cfg = _bench_config(preset, data, ["threads=1", *overrides])
        trainer = BatchedTrainer(cfg)
        try:
            steady = _steady(trainer, seconds)
        finally:
            trainer.env.close()
        if rank == 0:  # the ranks step in lockstep: every update all-reduces their gradients
            results.put((steady.rate * world, steady.env_share, steady.compile_s))
    finally:
        dist.destroy_process_group()


def bench_procs(data: str, seconds: float, overrides: list[str], preset: str, procs: int
                ) -> tuple[float, float, float]:
    """(env steps/s, rank 0's env share, its compile seconds) of the batched trainer as ``procs`` ranks of one thread
    each, the layout of ``mtnav train --procs N`` (gloo on this machine; an update averages the ranks' gradients).

    The ranks meet through a file in a folder of their own, not a port: a port found free and then closed can be
    taken by anything else on the machine (another test's ranks, under pytest-xdist) before rank 0 listens on it.
    """
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    results = ctx.Queue()
    with tempfile.TemporaryDirectory(prefix="mtnav-ranks-") as tmp:
        rendezvous = (Path(tmp) / "rendezvous").as_uri()
        ranks = [ctx.Process(target=_rank_rate, args=(r, procs, rendezvous, data, seconds, overrides, preset,
                                                      results, os.getpid()))
                 for r in range(procs)]
        for r in ranks:
            r.start()
        for r in ranks:
            r.join()
    bad = [r.exitcode for r in ranks if r.exitcode != 0]
    if bad:
        raise RuntimeError(f"bench train --procs {procs}: a rank exited with code {bad[0]} (its error is above)")
    rate, env_share, compile_s = results.get(timeout=5)
    return round(float(rate), 1), round(float(env_share), 4), round(float(compile_s), 1)


def bench_a3c(data: str, seconds: float, preset: str = "paper") -> dict[str, Any]:
    from mtnav.train.a3c import A3CTrainer

    workers = default_threads()
    cfg = _bench_config(preset, data, ["trainer=a3c", f"workers={workers}", "precision=fp32"])
    trainer = A3CTrainer(cfg)
    out = trainer.measure(seconds)
    return {"a3c_steps_per_s": round(out, 2), "a3c_workers": workers}


def bench_train(data: str | Path, seconds: float = 30.0, overrides: list[str] | None = None,
                preset: str = "paper", hog: bool = False, procs: int = 1) -> dict[str, Any]:
    """Both trainers on ``data``; ``overrides`` (key=value) change the batched trainer's config only; ``procs`` > 1
    also measures the batched trainer as that many one-thread ranks."""
    overrides = list(overrides or [])
    b = bench_batched(str(data), seconds, overrides, preset)
    rss = _peak_rss_mb()
    if procs > 1:
        b["procs"] = procs
        b["procs_steps_per_s"], b["procs_env_share"], b["procs_compile_s"] = bench_procs(
            str(data), seconds, overrides, preset, procs)
        b["procs_model_only_steps_per_s"] = round(b["procs_steps_per_s"] / max(1.0 - b["procs_env_share"], 1e-9), 1)
        b["procs_speedup"] = round(b["procs_steps_per_s"] / max(b["batched_steps_per_s"], 1e-9), 2)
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
    print(f"  without the env {b['model_only_steps_per_s']:8.1f} env steps/s  (the env took "
          f"{100 * b['env_share']:.1f} % of the window: what this model step allows in one process)")
    if procs > 1:
        print(f"  as {procs} ranks  {out['procs_steps_per_s']:8.1f} env steps/s  (`mtnav train --procs {procs}`: one "
              f"thread each, {b['num_envs']} envs a rank; {out['procs_speedup']:.2f}x one process)")
        print(f"  ... without the env {b['procs_model_only_steps_per_s']:8.1f} env steps/s  (the env took "
              f"{100 * b['procs_env_share']:.1f} % of rank 0's window)")
    print(f"  A3C          {a['a3c_steps_per_s']:8.1f} env steps/s  ({100 * out['a3c_fraction_of_bound']:.2f} % of the "
          f"bound; {a['a3c_workers']} workers, fp32 as the paper's)")
    print(f"  ratio        {out['ratio']:8.1f}x            (target >= {TARGETS['ratio']:.0f}x)")
    print(f"  batched trainer peak resident memory {rss:,.0f} MB (target <= {TARGETS['rss_mb']:,.0f})")
    print(f"  batched step: {'compiled' if b['compiled'] else 'eager'}, {b['threads_used']} torch thread(s)")
    print(f"  {_compile_line(b)}")
    if hog:
        print(f"  beside a CPU hog: {b['hog_steps_per_s']:8.1f} env steps/s with the trainer's own thread choice "
              f"({b['hog_threads_used']}; {b['hog_slowdown']:.2f}x slower than idle), "
              f"{b['hog_fixed_threads_steps_per_s']:.1f} with threads={out['cores']} fixed "
              f"({b['hog_fixed_threads_slowdown']:.2f}x slower)")
    return out


def _compile_line(b: dict[str, Any]) -> str:
    """The readable line of the batched step's compile time (kept out of the measured rates)."""
    if not b["compile_s"]:
        return "compile: none (an eager step)"
    inside = (f"; {b['compile_in_window_s']:.1f} s of it inside the window (a new thread count), left out of the "
              "rate" if b["compile_in_window_s"] else "")
    ranks = f"; as {b['procs']} ranks {b['procs_compile_s']:.1f} s" if b.get("procs") else ""
    return (f"compile: {b['compile_s']:.1f} s of torch.compile before the steady window ({b['warmup_updates']} "
            f"warm-up updates){inside}{ranks}; Inductor's cache makes the next run's shorter")


def bench_train_cli(args: argparse.Namespace) -> dict[str, Any]:
    """``mtnav bench train [--data DIR] [--quick] [--preset quick|paper]``: without DIR, a 4-scene dataset is
    built in a temp folder (the memory target is about the 120-scene dataset: build it with ``mtnav data build``
    and pass it)."""
    seconds = 5.0 if getattr(args, "quick", False) else 30.0
    data = getattr(args, "data", None)
    options = list(getattr(args, "options", None) or [])
    preset = getattr(args, "preset", None) or "paper"
    hog = bool(getattr(args, "hog", False))
    procs = int(getattr(args, "procs", None) or 1)
    if preset not in ("quick", "paper"):
        raise OptionError(f"--preset must be quick or paper, got {preset!r}")
    if procs < 1:
        raise OptionError(f"--procs must be >= 1, got {procs}")
    if data is not None and Path(data).is_dir():
        return bench_train(data, seconds, options, preset, hog, procs)
    from mtnav.testing.datasets import build_test_dataset

    with tempfile.TemporaryDirectory(prefix="mtnav-bench-") as tmp:
        return bench_train(build_test_dataset(Path(tmp) / "ds"), seconds, options, preset, hog, procs)
