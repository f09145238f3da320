"""Where the policy step's time goes, module by module (issue #12): each thinking, MTC + fusion, the LSTM and heads.

    python benchmarks/profile_modules.py DATA [PRESET] [BATCH ...] [--compile] [--bf16]   e.g. data/ithor quick 32 640

For every module: milliseconds of a forward without autograd and of a forward + backward, eager and (``--compile``)
``torch.compile``-d, and the time per sample, on one thread, on real observations (the training env's, after
ten random steps: memories as full as they are early in an episode, at the training episodes' capacities). If a module's time per sample stays flat from batch 32 to 640, the
module is bound by its arithmetic or memory traffic, not by kernel dispatch — the distinction that decides which
levers can pay (batching the rollout pays only against dispatch).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import torch

from mtnav.models.policy import build_policy
from mtnav.config.train_presets import train_config
from mtnav.train.envs import make_train_env, observation_tensors, open_dataset, train_scenes


def real_observation(cfg, batch: int, keys) -> dict[str, torch.Tensor]:
    """A batch of the training env's observations after ten random steps (copies: the env reuses its buffers)."""
    import numpy as np

    model_cfg = cfg.model_config()
    dataset = open_dataset(cfg.data)
    env = make_train_env(dataset, cfg, model_cfg, batch, train_scenes(dataset, 0, 1))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, *_ = env.step(rng.integers(0, 5, size=batch))  # no Done: the episodes go on
    return {k: v.clone() for k, v in observation_tensors(obs, torch.device("cpu"), keys).items()}


def timed(fn: Callable[[], object], seconds: float = 1.0) -> float:
    """Milliseconds per call of ``fn`` (after three warm-up calls), the best of three one-second rounds."""
    for _ in range(3):
        fn()
    best = float("inf")
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while n < 3 or time.perf_counter() - t0 < seconds / 3:
            fn()
            n += 1
        best = min(best, (time.perf_counter() - t0) / n)
    return 1000.0 * best


def parts(model: torch.nn.Module, obs: dict[str, torch.Tensor], hidden, mask) -> dict[str, Callable]:
    """``name -> fn(obs) -> tensor`` for each part of the step (the later parts reuse the earlier outputs)."""
    out: dict[str, Callable] = {name: (lambda enc: (lambda: enc(obs)))(enc) for name, enc in model.encoders.items()}
    with torch.no_grad():
        raw = [enc(obs) for enc in model.encoders.values()]
    def mtc_fuse():
        xs = model.collaboration(raw) if model.collaboration is not None else raw
        return model.fuse(dict(zip(model.thinking_names, xs)))
    out["mtc + fusion"] = mtc_fuse
    with torch.no_grad():
        features = mtc_fuse()
    out["lstm + heads"] = lambda: model.actor(model.lstm(features.view(1, -1, features.shape[-1]), hidden,
                                                          mask.view(1, -1))[0])
    out["whole step"] = lambda: model(obs, hidden, mask)[0]
    return out


def backward_of(fn: Callable) -> Callable:
    def run():
        y = fn()
        y = y[0] if isinstance(y, tuple) else y
        y.float().sum().backward()
    return run


def main(argv: list[str]) -> None:
    compile_too = "--compile" in argv
    bf16 = "--bf16" in argv  # under CPU autocast to bfloat16, as the paper preset trains
    args = [a for a in argv if a not in ("--compile", "--bf16")]
    data = args[0] if args else "data/ithor"
    preset = args[1] if len(args) > 1 else "quick"
    batches = [int(b) for b in args[2:]] or [32, 640]
    torch.set_num_threads(1)
    cfg = train_config(preset, [f"data={data}"])
    model = build_policy(cfg.model_config()).train()
    rows: dict[str, dict[str, float]] = {}
    for b in batches:
        obs = real_observation(cfg, b, list(model.required_inputs))
        hidden, mask = model.initial_state(b), torch.ones(b)
        for name, fn in parts(model, obs, hidden, mask).items():
            # one autocast region around all calls, as the trainer's rollout: each weight is cast to bf16 once
            with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                with torch.no_grad():
                    rows.setdefault(name, {})[f"fwd {b}"] = timed(fn)
                rows[name][f"f+b {b}"] = timed(backward_of(fn))
            if compile_too and b == batches[0]:
                torch._dynamo.reset()
                cfn = torch.compile(fn, dynamic=False)
                rows[name][f"f+b {b} compiled"] = timed(backward_of(cfn))
    cols = list(next(iter(rows.values())))
    mode = " (bf16 autocast)" if bf16 else ""
    print(f"{preset} model{mode}, 1 thread, ms per call (best of 3); µs per sample in brackets")
    print(f"{'part':14s}" + "".join(f"{c:>22s}" for c in cols))
    for name, r in rows.items():
        cells = []
        for c in cols:
            b = int(c.split()[1])
            cells.append(f"{r[c]:8.2f} [{1000 * r[c] / b:7.1f}]")
        print(f"{name:14s}" + "".join(f"{x:>22s}" for x in cells))


if __name__ == "__main__":
    main(sys.argv[1:])
