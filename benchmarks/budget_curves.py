"""The release's-budget study's curves (issue #32): every row's validation to 30M env steps, as figures and tables.

    python benchmarks/budget_curves.py REPORT OUT      (e.g. BUDGET_DIR docs/results/budget)

Reads each run of ``mtnav report budget --out REPORT`` (``REPORT/runs/<row>/seed0/metrics/{val,train}.jsonl``:
validations on all 1,000 val episodes every 1M steps) and writes OUT/curves.json (every validation: step, training
episodes by then, SR, L>=5 SR, SPL, CP, bump loops and the share of each action), OUT/curves.png (against steps)
and OUT/curves_episodes.png (against training episodes), and prints a table. Where each row stops rising is the
first validation within 3 points (about two standard errors of a 1,000-episode SR) of the best val SR the row
reached; the budget rule (mtnav.config.stopping.BUDGET_RULE) is tested on these curves.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROWS = ("baseline", "it_st", "doa", "mt")
LABELS = {"baseline": "Baseline", "it_st": "IT+ST", "doa": "DOA", "mt": "MT"}
KEYS = {"sr": "success", "sr_long": "GreaterThan/5/success", "spl": "spl", "cp": "cp", "bump_loop": "bump_loop",
        **{f"share_{a}": f"share/{a}" for a in ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown",
                                                 "Done")}}


def _lines(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue  # a line cut by a kill: the trainer trims it on resume
    return out


def read_row(folder: Path) -> list[dict]:
    """The row's validations, each with the training episodes by its step (from the training log)."""
    train = [(int(r["step"]), int(r["episodes"])) for r in _lines(folder / "metrics" / "train.jsonl")
             if "episodes" in r]
    points = []
    for v in _lines(folder / "metrics" / "val.jsonl"):
        step = int(v["step"])
        before = [e for s, e in train if s <= step]
        point = {"step": step, "episodes": before[-1] if before else None}
        for name, key in KEYS.items():
            value = v.get(key)
            point[name] = None if value is None else round(100 * float(value), 2)
        points.append(point)
    return points


def stops_rising(points: list[dict], delta: float = 3.0) -> int | None:
    """The first validation within ``delta`` points of the best val SR the row reached: where it stops rising
    (provisional while the row trains)."""
    if not points:
        return None
    best = max(p["sr"] for p in points)
    return next(p["step"] for p in points if p["sr"] >= best - delta)


def plot(curves: dict[str, list[dict]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for x, name in (("step", "curves.png"), ("episodes", "curves_episodes.png")):
        fig, axes = plt.subplots(2, 3, figsize=(15, 8))
        panels = (("sr", "val SR (%)"), ("sr_long", "val SR, L>=5 (%)"), ("spl", "val SPL (%)"), ("cp", "CP (%)"),
                  ("share_MoveAhead", "MoveAhead share (%)"), ("bump_loop", "episodes with a bump loop (%)"))
        for ax, (key, title) in zip(axes.flat, panels):
            for row, points in curves.items():
                xs = [p[x] / 1e6 for p in points if p[x] is not None and p.get(key) is not None]
                ys = [p[key] for p in points if p[x] is not None and p.get(key) is not None]
                if xs:
                    ax.plot(xs, ys, marker=".", label=LABELS.get(row, row))
            ax.set_title(title)
            ax.set_xlabel("env steps (M)" if x == "step" else "training episodes (M)")
            ax.grid(alpha=0.3)
        axes.flat[0].legend()
        fig.suptitle("The release's budget: the small model, quick schedule, seed 0; val on all 1,000 val episodes "
                     "(perception from scene geometry, not rendered images)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / name, dpi=90)
        plt.close(fig)


def test_summaries(root: Path) -> dict[str, dict]:
    """Each tested row's iTHOR test evaluation (the report's own, ``evals/ROW/seed0.json``): its summary and its
    figures by room type."""
    out = {}
    for row in ROWS:
        path = root / "evals" / row / "seed0.json"
        if not path.is_file():
            continue
        ev = json.loads(path.read_text())
        out[row] = {"by_room_type": ev["breakdown"]["room_type"], "checkpoint": "best-on-val",
                    "evaluated": ev["evaluated"], "report_key": ev["report_key"], "split": ev["split"],
                    "summary": ev["summary"]}
    return out


def main(report: str, out: str) -> None:
    root, dest = Path(report), Path(out)
    dest.mkdir(parents=True, exist_ok=True)
    curves = {row: read_row(root / "runs" / row / "seed0") for row in ROWS}
    curves = {row: points for row, points in curves.items() if points}
    (dest / "curves.json").write_text(json.dumps(curves, indent=1) + "\n")
    plot(curves, dest)
    (dest / "test.json").write_text(json.dumps(test_summaries(root), indent=1, sort_keys=True) + "\n")
    print("| row | validated to | best val SR (step) | L>=5 SR there | SPL there | CP there | MoveAhead there | "
          "bump loops there | within 3 points of its best from |")
    print("|---|---|---|---|---|---|---|---|---|")
    for row, points in curves.items():
        best = max(points, key=lambda p: (p["sr"], p["spl"]))
        print(f"| {LABELS[row]} | {points[-1]['step'] / 1e6:.1f}M | {best['sr']:.1f} ({best['step'] / 1e6:.1f}M) | "
              f"{best['sr_long']:.1f} | {best['spl']:.1f} | {best['cp']:.1f} | {best['share_MoveAhead']:.1f} | "
              f"{best['bump_loop'] if best['bump_loop'] is not None else '-'} | "
              f"{stops_rising(points) / 1e6:.1f}M |")


if __name__ == "__main__":
    main(*sys.argv[1:3])
