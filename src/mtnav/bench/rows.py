"""``mtnav bench rows``: the report's own layout, timed: each row's small model trained as ``jobs`` one-thread runs
side by side, the rate summed over them and split into env, policy step, update and the rest.

A report trains its runs as independent one-thread jobs (``jobs: 2`` in a budget), so the figure that decides what a
budget costs is the machine's summed rate in that layout, for each row's model; a one-process bench with every core
(``mtnav bench train``) measures another layout. A trained policy ends its episodes sooner than a fresh one (MT's
episodes fall from about 100 steps to 15-25), so the env resets more often and the rate differs: ``--runs OUT``
starts each row from the best checkpoint of a report folder's ``runs/ROW/seed0`` (the budget study's), which is where
a 30M run spends nearly all of its time. Validation is left out (at the budget study's 1,000 val episodes every 1M
steps it took 2-10 s a million steps).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import queue
import time
from pathlib import Path
from typing import Any

from mtnav.errors import OptionError

DEFAULT_ROWS = ("baseline", "it_st", "mt", "doa")
WARMUP_UPDATES = 20


def _trainer_config(row: str, budget_name: str, data: str | None, options: list[str],
                    embeddings: str | None = None) -> Any:
    """The row's training config under the budget, on one thread, never ending, writing nothing.

    ``embeddings`` (a GloVe file or ``minilm``) is what a zero-shot row needs, as ``mtnav report --embeddings``."""
    from mtnav.experiments.runner import train_config_for
    from mtnav.experiments.spec import load_budget, load_experiment
    from mtnav.config.train import with_items

    budget, exp = load_budget(budget_name), load_experiment(row)
    cfg = train_config_for(exp, budget, 0, Path("."), threads=1, embeddings=embeddings)
    items = ["total_steps=1000000000", "val_interval=0", "ckpt_interval=0", *options]
    return with_items(cfg, [f"data={data}", *items] if data else items)


def _job(row: str, budget: str, data: str | None, options: list[str], checkpoint: str | None, seconds: float,
         start: Any, results: Any, owner: int, embeddings: str | None = None) -> None:
    """One side-by-side job (a spawned process): warm up, wait for the others, then time a window."""
    import torch

    from mtnav.processes import die_with_parent
    from mtnav.train.batched import BatchedTrainer

    die_with_parent(owner)
    cfg = _trainer_config(row, budget, data, options, embeddings)
    trainer = BatchedTrainer(cfg)
    if checkpoint:
        payload = torch.load(checkpoint, map_location="cpu", weights_only=True)
        trainer.policy.load_state_dict(payload["state_dict"])
    for _ in range(WARMUP_UPDATES):
        trainer.collect()
        trainer.update()
    spent = {"env": 0.0, "policy_step": 0.0, "update": 0.0}

    def timed(name: str, fn: Any) -> Any:
        def run(*args: Any, **kwargs: Any) -> Any:
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t
        return run

    trainer.env.step = timed("env", trainer.env.step)
    trainer.speed.step = timed("policy_step", trainer.speed.step)
    update = timed("update", trainer.update)
    start.wait()  # every job times the same stretch of wall-clock time
    steps, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        trainer.collect()
        update()
        steps += cfg.rollout * cfg.num_envs
    total = time.perf_counter() - t0
    trainer.env.close()
    shares = {k: v / total for k, v in spent.items()}
    shares["rest"] = max(0.0, 1.0 - sum(shares.values()))
    results.put({"rate": steps / total, "shares": shares})


def bench_row(row: str, budget: str, data: str | None, options: list[str], checkpoint: str | None, jobs: int,
              seconds: float, embeddings: str | None = None) -> dict[str, Any]:
    """``jobs`` one-thread runs of ``row`` side by side: their summed rate, each job's, and the mean shares."""
    ctx = mp.get_context("spawn")
    start, results = ctx.Barrier(jobs), ctx.Queue()
    procs = [ctx.Process(target=_job, args=(row, budget, data, options, checkpoint, seconds, start, results,
                                            os.getpid(), embeddings)) for _ in range(jobs)]
    for p in procs:
        p.start()
    got: list[dict[str, Any]] = []
    try:
        while len(got) < jobs:  # a job that dies (its error is on stderr) never reports: stop, do not wait
            try:
                got.append(results.get(timeout=1.0))
            except queue.Empty:
                bad = [p.exitcode for p in procs if p.exitcode not in (None, 0)]
                if bad:
                    raise RuntimeError(f"bench rows: a job of {row!r} exited with code {bad[0]} (its error is "
                                       "above)") from None
    finally:
        for p in procs:
            if len(got) < jobs:
                p.terminate()  # the others wait at the barrier for the one that died
            p.join()
    rates = [g["rate"] for g in got]
    shares = {k: sum(g["shares"][k] for g in got) / len(got) for k in got[0]["shares"]}
    return {"steps_per_s": round(sum(rates), 1), "per_job": [round(r, 1) for r in rates],
            "trained": checkpoint is not None, **{f"share_{k}": round(v, 4) for k, v in shares.items()}}


def _checkpoint_of(runs: Path | None, row: str) -> str | None:
    if runs is None:
        return None
    path = runs / "runs" / row / "seed0" / "checkpoints" / "best.pt"
    if not path.is_file():
        raise OptionError(f"--runs {runs}: no {path.relative_to(runs)} (a report folder whose row {row!r} trained "
                          "seed 0)")
    return str(path)


def bench_rows_cli(args: argparse.Namespace) -> dict[str, Any]:
    rows = tuple(r for r in (getattr(args, "rows", None) or ",".join(DEFAULT_ROWS)).split(",") if r)
    jobs = int(getattr(args, "jobs", None) or 2)
    budget = getattr(args, "budget", None) or "budget"
    runs = Path(args.runs) if getattr(args, "runs", None) else None
    seconds = 5.0 if getattr(args, "quick", False) else 30.0
    if jobs < 1:
        raise OptionError(f"--jobs must be >= 1, got {jobs}")
    data = getattr(args, "data", None)
    options = list(getattr(args, "options", None) or [])
    embeddings = getattr(args, "embeddings", None)
    out: dict[str, Any] = {"jobs": jobs, "budget": budget, "seconds": seconds, "cpu_count": os.cpu_count()}
    print(f"bench rows: each row's model as {jobs} one-thread run(s) side by side ({budget} budget), "
          f"{seconds:.0f} s windows, {'trained policies from ' + str(runs) if runs else 'fresh policies'}")
    for row in rows:
        figures = bench_row(row, budget, data, options, _checkpoint_of(runs, row), jobs, seconds, embeddings)
        out.update({f"{row}_{k}": v for k, v in figures.items()})
        split = ", ".join(f"{k[6:]} {100 * v:.0f} %" for k, v in figures.items() if k.startswith("share_"))
        print(f"  {row:10s} {figures['steps_per_s']:9,.0f} env steps/s summed "
              f"({' + '.join(f'{r:,.0f}' for r in figures['per_job'])}); {split}")
    return out
