"""The before/after table of the task's rules (issue #22) from `mtnav eval --record` files.

    python benchmarks/task_rules_table.py DATA_BEFORE BEFORE_DIR DATA_AFTER AFTER_DIR

Each DIR holds ``{mt,doa,baseline}_s{0,1}_val.json`` (as benchmarks/task_rules.sh writes them). Prints, per model
and condition, mean ± half the range over the seeds of SR, SPL, SSR, REP, CP, episode length and the Done
analysis of benchmarks/done_analysis.py, then one JSON line of every seed's figures.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from done_analysis import analyse

from mtnav.offline.reader import OfflineDataset

MODELS = ("mt", "doa", "baseline")
SHOWN = (("SR", "sr"), ("SPL", "spl"), ("SSR", "ssr"), ("REP", "rep"), ("CP", "cp"), ("len", "ep_length"),
         ("beyond L* / dwell", None), ("loops of fails", None), ("Done at first visible", None),
         ("undetected %", "undetected_share_of_visible_steps"), ("MoveAhead % (failures)", None))


def seed_row(data: OfflineDataset, path: Path) -> dict[str, float]:
    summary = json.loads(path.read_text())["summary"]
    row = {k: 100 * summary[k] for k in ("success", "spl", "ssr", "rep", "cp")}
    row = {"sr": row["success"], **{k: row[k] for k in ("spl", "ssr", "rep", "cp")}, "ep_length": summary["ep_length"]}
    done = analyse(data, str(path))
    return {**row, **{k: v for k, v in done.items() if k not in ("sr", "spl")}}


def spread(values: list[float]) -> str:
    mean = sum(values) / len(values)
    return f"{mean:.1f} ± {(max(values) - min(values)) / 2:.1f}"


def main(argv: list[str]) -> int:
    if len(argv) != 4:
        print(__doc__.strip().splitlines()[2], file=sys.stderr)
        return 2
    rows: dict[str, dict[str, list[dict[str, float]]]] = {}
    for label, data_dir, run_dir in (("before", argv[0], argv[1]), ("after", argv[2], argv[3])):
        data = OfflineDataset(data_dir)
        for model in MODELS:
            paths = sorted(Path(run_dir).glob(f"{model}_s*_val.json"))
            if paths:
                rows.setdefault(model, {})[label] = [seed_row(data, p) for p in paths]
    print("| model | rules | " + " | ".join(name for name, _ in SHOWN) + " |")
    print("|---|---|" + "---|" * len(SHOWN))
    for model, by_label in rows.items():
        for label, seeds in by_label.items():
            cells = []
            for name, key in SHOWN:
                if key is not None:
                    cells.append(spread([s[key] for s in seeds]))
                elif name.startswith("beyond"):
                    cells.append(f"{spread([s['excess_before_visible'] for s in seeds])} / "
                                 f"{spread([s['dwell'] for s in seeds])}")
                elif name.startswith("MoveAhead"):
                    cells.append(f"{spread([s['move_ahead_share'] for s in seeds])} "
                                 f"({spread([s['move_ahead_share_failures'] for s in seeds])})")
                elif name.startswith("loops"):
                    cells.append(", ".join(f"{s['bump_loops']} of {s['failures']}" for s in seeds))
                else:
                    cells.append(f"{spread([s['oracle_stop_sr'] for s in seeds])} / "
                                 f"{spread([s['oracle_stop_spl'] for s in seeds])}")
            print(f"| {model} | {label} ({len(seeds)} seeds) | " + " | ".join(cells) + " |")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
