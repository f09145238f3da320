"""Learning curves from run folders: validation metrics against environment steps, mean and spread over seeds.

Every trainer appends one JSON line per validation to ``<run>/metrics/val.jsonl`` (``step`` and the summary's
rates). A curve groups runs (the seeds of one setting) and, at each step that every one of them validated,
gives the mean and the min–max over seeds, so settings can be compared per environment step.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mtnav.viz.topdown import save_png  # noqa: E402


def read_val_log(folder: Path, metric: str = "success") -> dict[int, float]:
    """``{step: metric}`` of one run's validations (missing or broken lines are skipped; an absent log is empty)."""
    log = Path(folder) / "metrics" / "val.jsonl"
    out: dict[int, float] = {}
    if not log.is_file():
        return out
    for line in log.read_text().splitlines():
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict) and isinstance(rec.get(metric), (int, float)) and isinstance(rec.get("step"), int):
            out[rec["step"]] = float(rec[metric])
    return out


def curve(folders: Sequence[Path], metric: str = "success") -> dict[str, list]:
    """Mean and min/max over ``folders`` at each step present in *all* of them (fewer steps rather than a
    mean that changes its seeds midway). Steps of A3C runs differ by a few rollouts; they are matched on the
    validation's index instead when the step sets differ."""
    logs = [read_val_log(f, metric) for f in folders]
    logs = [log for log in logs if log]
    if not logs:
        return {"steps": [], "mean": [], "low": [], "high": [], "seeds": 0}
    common = sorted(set.intersection(*(set(log) for log in logs)))
    if common:
        rows = [[log[s] for s in common] for log in logs]
        steps = common
    else:  # asynchronous trainers: match the k-th validation of each run, at the mean of their steps
        n = min(len(log) for log in logs)
        ordered = [sorted(log.items())[:n] for log in logs]
        rows = [[v for _, v in o] for o in ordered]
        steps = [int(np.mean([o[k][0] for o in ordered])) for k in range(n)]
    values = np.array(rows) * 100.0
    return {"steps": steps, "mean": values.mean(0).tolist(), "low": values.min(0).tolist(),
            "high": values.max(0).tolist(), "seeds": len(logs)}


def learning_curves(path: str | Path, runs: Mapping[str, Sequence[Path]], metric: str = "success",
                    title: str | None = None) -> tuple[Path | None, dict[str, dict[str, list]]]:
    """One line per label (mean over its runs) with a band for the min–max over seeds; the PNG and the data."""
    png, data = curve_panels(path, runs, (metric,), title=title)
    return png, data[metric]


METRIC_NAMES = {"success": "SR", "spl": "SPL"}


def curve_panels(path: str | Path, runs: Mapping[str, Sequence[Path]], metrics: Sequence[str] = ("success", "spl"),
                 levels: Mapping[str, Mapping[str, float]] | None = None, title: str | None = None
                 ) -> tuple[Path | None, dict[str, dict[str, dict[str, list]]]]:
    """One panel per metric (mean over seeds, band: min-max), with a dashed line for each agent in ``levels``
    (``{label: {metric: fraction}}``: an agent that does not train, e.g. Random's evaluated rate); the PNG and
    ``{metric: {label: curve}}``."""
    data = {m: {label: curve(folders, m) for label, folders in runs.items()} for m in metrics}
    if not any(c["steps"] for per in data.values() for c in per.values()):
        return None, data
    fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.4), dpi=110, squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        for k, (label, c) in enumerate(sorted(data[metric].items())):
            color = f"C{k}"
            if c["steps"]:
                ax.plot(c["steps"], c["mean"], marker="o", ms=3, lw=1, color=color, label=f"{label} ({c['seeds']} seeds)")
                if c["seeds"] > 1:
                    ax.fill_between(c["steps"], c["low"], c["high"], color=color, alpha=0.15, lw=0)
        for label, values in sorted((levels or {}).items()):
            if metric in values:
                ax.axhline(100.0 * values[metric], color="grey", ls="--", lw=1, label=f"{label} (evaluated)")
        ax.set_xlabel("environment steps", fontsize=8)
        ax.set_ylabel(f"val {METRIC_NAMES.get(metric, metric)} (%)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_ylim(bottom=0)
    axes[0][0].legend(fontsize=6)
    fig.suptitle(title or "Validation during training (mean; band: min-max over seeds)", fontsize=9)
    fig.tight_layout()
    return save_png(fig, path), data


def curves_markdown(data: Mapping[str, Mapping[str, Mapping[str, list]]]) -> str:
    """A table per metric: one row per validation step, one column per label, ``mean (min–max)``."""
    blocks = []
    for metric, per in data.items():
        labels = [label for label, c in per.items() if c["steps"]]
        if not labels:
            continue
        steps = sorted({s for label in labels for s in per[label]["steps"]})
        rows = [f"| steps | {' | '.join(labels)} |", "|---:|" + "---:|" * len(labels)]
        for step in steps:
            cells = []
            for label in labels:
                c = per[label]
                if step in c["steps"]:
                    i = c["steps"].index(step)
                    spread = f" ({c['low'][i]:.1f}–{c['high'][i]:.1f})" if c["seeds"] > 1 else ""
                    cells.append(f"{c['mean'][i]:.1f}{spread}")
                else:
                    cells.append("")
            rows.append(f"| {step:,} | {' | '.join(cells)} |")
        blocks.append(f"val {METRIC_NAMES.get(metric, metric)} (%), mean over seeds (min–max):\n\n" + "\n".join(rows))
    return "\n\n".join(blocks)
