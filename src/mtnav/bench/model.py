"""``mtnav bench model``: forward latency at batch 1 and throughput at batch 64 on 2 CPU threads.

Targets for the ``paper`` preset: at most 5 ms a forward at batch 1, at least 3,000 steps/s at batch 64. Calls
are timed in rounds after a warm-up, in eval mode under ``torch.inference_mode``, with memories full (the worst
case); a figure is the median call of the quietest round (other processes on a shared 2-core machine inflate
some rounds), and the median of all rounds is reported beside it as ``*_all_rounds``. It also times batch 1
with empty memories: memories have fixed capacities, so the per-step cost must not depend on how long the
episode has run.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable, Iterable

import torch

from mtnav.constants import NUM_CLASSES
from mtnav.models.observation import dummy_observation
from mtnav.models.policy import build_policy
from mtnav.config.model_presets import preset_config
from mtnav.models.summary import count_parameters

TARGET_MS_B1 = 5.0
TARGET_STEPS_B64 = 3000.0
THREADS = 2


def _round_medians_ms(fn: Callable[[], object], rounds: int, repeats: int, warmup: int) -> list[float]:
    """The median time of ``repeats`` calls, for each of ``rounds`` rounds."""
    for _ in range(warmup):
        fn()
    medians = []
    for _ in range(rounds):
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            fn()
            times.append((time.perf_counter() - start) * 1000)
        medians.append(statistics.median(times))
    return medians


def bench_model(preset: str = "paper", overrides: Iterable[str] = (), *, quick: bool = False) -> dict:
    """Time a preset's forward; print readable figures and return them as a flat dict."""
    torch.set_num_threads(THREADS)
    cfg = preset_config(preset, overrides)
    embeddings = torch.randn(NUM_CLASSES, cfg.embedding_dim) if cfg.zero_shot else None
    model = build_policy(cfg, class_embeddings=embeddings).eval()
    rounds, repeats, warmup = (2, 10, 5) if quick else (8, 40, 20)

    def timed(batch: int, fill: float) -> list[float]:
        obs = dummy_observation(batch, fill=fill, target_embeddings=embeddings, sensors=cfg.sensors())
        hidden = model.initial_state(batch)
        masks = torch.ones(batch)
        with torch.inference_mode():
            return _round_medians_ms(lambda: model(obs, hidden, masks), rounds, repeats, warmup)

    b1, b1_empty, b64 = timed(1, 1.0), timed(1, 0.0), timed(64, 1.0)
    ms_b1, ms_b1_empty, ms_b64 = min(b1), min(b1_empty), min(b64)
    figures = {
        "preset": preset,
        "threads": THREADS,
        "parameters": count_parameters(model),
        "forward_ms_b1": round(ms_b1, 3),
        "forward_ms_b1_empty_memories": round(ms_b1_empty, 3),
        "forward_ms_b64": round(ms_b64, 3),
        "steps_per_s_b64": round(64 / ms_b64 * 1000, 1),
        "forward_ms_b1_all_rounds": round(statistics.median(b1), 3),
        "steps_per_s_b64_all_rounds": round(64 / statistics.median(b64) * 1000, 1),
        "target_ms_b1": TARGET_MS_B1,
        "target_steps_per_s_b64": TARGET_STEPS_B64,
    }
    figures["meets_targets"] = ms_b1 <= TARGET_MS_B1 and figures["steps_per_s_b64"] >= TARGET_STEPS_B64
    print(f"model bench: preset {preset}, {figures['parameters']:,} parameters, {THREADS} CPU threads")
    print(f"  batch 1 : {ms_b1:7.3f} ms a forward (target <= {TARGET_MS_B1} ms); empty memories {ms_b1_empty:.3f} ms")
    print(f"  batch 64: {ms_b64:7.3f} ms a forward = {figures['steps_per_s_b64']:,.0f} steps/s "
          f"(target >= {TARGET_STEPS_B64:,.0f})")
    print(f"  over all rounds: {figures['forward_ms_b1_all_rounds']:.3f} ms at batch 1, "
          f"{figures['steps_per_s_b64_all_rounds']:,.0f} steps/s at batch 64")
    return figures


def bench_model_cli(args: argparse.Namespace) -> dict:
    """Entry for ``mtnav bench model`` (the bench command prints the returned dict as its last JSON line)."""
    return bench_model(quick=bool(getattr(args, "quick", False)))
