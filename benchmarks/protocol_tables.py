"""Markdown tables of the protocol study (benchmarks/protocol_study.sh): val metrics per setting over seeds.

    python benchmarks/protocol_tables.py RUNS_DIR [--random FILE.json ...]

Each setting is the run folders ``NAME_s<seed>`` with an ``eval.json``; a cell is the mean over seeds ± half the
range (with two seeds, the distance from the mean to either seed), every figure ×100 as in the paper.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path

import numpy as np

KEYS = (("SR", "success"), ("SPL", "spl"), ("SSR", "ssr"), ("NSNPL", "nsnpl"), ("REP", "rep"),
        ("REP_path", "rep_path"), ("CP", "cp"))


def summary(path: Path) -> dict[str, float]:
    s = json.loads(path.read_text())["summary"]
    return {k: 100.0 * s[k] for _, k in KEYS if s.get(k) is not None}


def cell(values: list[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.1f}"
    return f"{np.mean(values):.1f} ± {(max(values) - min(values)) / 2:.1f}"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path)
    p.add_argument("--random", nargs="*", default=[], type=Path, help="results JSON of random agents")
    args = p.parse_args()
    groups: dict[str, dict[str, dict[str, float]]] = defaultdict(dict)
    for f in sorted(args.runs.glob("*_s[0-9]*/eval.json")):
        name, seed = f.parent.name.rsplit("_s", 1)
        groups[name][seed] = summary(f)
    print("| setting | seeds | " + " | ".join(h for h, _ in KEYS) + " | per seed SR |")
    print("|---|---|" + "---|" * len(KEYS) + "---|")
    for name, seeds in groups.items():
        cells = [cell([s[k] for s in seeds.values() if k in s]) for _, k in KEYS]
        per = ", ".join(f"{seeds[s]['success']:.1f}" for s in sorted(seeds))
        print(f"| {name} | {len(seeds)} | " + " | ".join(cells) + f" | {per} |")
    for f in args.random:
        s = summary(f)
        print(f"| random ({f.stem}) | - | " + " | ".join(f"{s[k]:.1f}" for _, k in KEYS) + " | |")


if __name__ == "__main__":
    main()
