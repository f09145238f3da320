"""``mtnav bench NAME``: readable figures, and as the last line one JSON object of them.

Benchmarks measure speed and memory targets side by side in one run; they are never timed unit tests.
"""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Callable

from mtnav.errors import OptionError

# name -> (module, function); each function takes the parsed args and returns a flat dict of figures.
BENCHES: dict[str, tuple[str, str]] = {
    "data": ("mtnav.bench.data", "bench_data"),
    "env": ("mtnav.bench.env", "bench_env_cli"),
    "model": ("mtnav.bench.model", "bench_model_cli"),
    "rows": ("mtnav.bench.rows", "bench_rows_cli"),
    "train": ("mtnav.bench.train", "bench_train_cli"),
}


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="run a benchmark; prints figures and, last, one JSON line")
    p.add_argument("name", choices=sorted(BENCHES), help="which benchmark")
    p.add_argument("--data", default=None, help="dataset folder to benchmark on (built if missing)")
    p.add_argument("--quick", action="store_true", help="a shorter run, for smoke tests")
    p.add_argument("--preset", default=None, choices=("quick", "paper"),
                   help="train only: the training preset both trainers run (default paper)")
    p.add_argument("--hog", action="store_true",
                   help="train only: also measure the batched trainer beside a deliberate CPU hog (a busy machine)")
    p.add_argument("--procs", type=int, default=None, metavar="N",
                   help="train only: also measure the batched trainer as N one-thread ranks (mtnav train --procs N)")
    p.add_argument("--rows", default=None, metavar="A,B",
                   help="rows only: the experiments to time (default baseline,it_st,mt,doa)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="rows only: one-thread runs side by side, as a budget's jobs (default 2)")
    p.add_argument("--budget", default=None, help="rows only: the report budget whose options the rows train with "
                   "(default budget)")
    p.add_argument("--runs", default=None, metavar="OUT",
                   help="rows only: a report folder; each row starts from its runs/ROW/seed0 best checkpoint")
    p.add_argument("--embeddings", default=None, metavar="GLOVE|minilm",
                   help="rows only: the class embeddings of zero-shot rows (mt_zs_18_4, mt_zs_14_8), as `mtnav report`")
    p.add_argument("options", nargs="*", metavar="key=value",
                   help="train and rows: training options for the batched trainer, e.g. precision=fp32 num_envs=64")
    p.set_defaults(func=run)


def _resolve(name: str) -> Callable[[argparse.Namespace], dict]:
    module, func = BENCHES[name]
    return getattr(importlib.import_module(module), func)


def run(args: argparse.Namespace) -> int:
    if args.options and args.name not in ("train", "rows"):
        raise OptionError(f"only `mtnav bench train` and `rows` take key=value options, got {' '.join(args.options)}")
    if (args.rows or args.jobs or args.budget or args.runs) and args.name != "rows":
        raise OptionError("only `mtnav bench rows` takes --rows, --jobs, --budget and --runs")
    if (args.preset or args.hog or args.procs) and args.name != "train":
        raise OptionError("only `mtnav bench train` takes --preset, --hog and --procs")
    figures = _resolve(args.name)(args)
    print(json.dumps(figures, sort_keys=True))
    return 0
