"""The compute plan of a report: how many environment steps its pending runs still need, and how long that takes.

Printed before anything trains (and alone by ``mtnav report PRESET --plan``), so a report of several hours is
sized before it starts. A run's length under the plateau rule is not known in advance: the plan takes the
length where the experiment's finished runs stopped, else the budget's guess (``plan.steps``, from the
learning-curve study), and also states the worst case, every run to its maximum. The rate of a run is measured where it can be: finished runs of the same experiment under
``OUT`` (their ``steps / seconds``), else its unfinished ones (the env steps/s of their current sitting, from the
last line of ``metrics/train.jsonl``: a first iTHOR run, hours from its end, already says this machine's speed),
else the budget's ``plan.rates`` (env steps/s of one job beside the others,
measured on the machine the budget was written for) scaled to this machine: by the median, over the experiments
measured here (finished or unfinished), of their measured rate over the budget's (a budget's rates are one machine's, and a
2-core machine 25 % slower makes a 20 h plan 27 h). A finished run counts nothing; a partial one counts what is
left after its last checkpoint, and so does a finished run that stopped short of the budget's rule (``short``: it
is extended). No run is expected to stop before the rule's ``min_steps``.
"""

from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mtnav.experiments.runner import Job, length_config, read_summary, run_dir, run_state, stopped_short
from mtnav.experiments.spec import Budget, load_experiment

DEFAULT_RATE = 1500.0  # env steps/s of one job, when neither the budget nor a finished run says


@dataclass(frozen=True)
class PlannedRun:
    job: Job
    state: str  # missing | partial | short (finished, to be extended) | done | eval-only
    done_steps: int  # steps already trained (the newest checkpoint's, or the finished run's)
    expected_steps: int  # the plan's guess of the run's whole length
    max_steps: int
    rate: float  # env steps/s of this job
    rate_source: str  # "measured" (finished runs of this experiment), "measured, unfinished", "budget", "budget x F"

    @property
    def seconds(self) -> float:
        return max(self.expected_steps - self.done_steps, 0) / self.rate if self.state not in ("done", "eval-only") else 0.0

    @property
    def worst_seconds(self) -> float:
        return max(self.max_steps - self.done_steps, 0) / self.rate if self.state not in ("done", "eval-only") else 0.0


def _checkpoint_step(folder: Path) -> int:
    from mtnav.train.state import checkpoint_files

    files = checkpoint_files(folder / "checkpoints") if (folder / "checkpoints").is_dir() else []
    return max((s for s, _ in files), default=0)


def finished(budget: Budget, out: Path, experiment: str, cfg: Any = None) -> tuple[list[int], float | None]:
    """Where the finished runs of ``experiment`` under ``out`` stopped (the plan's length for its other seeds;
    those that stopped short of ``cfg``'s rule do not count), and their mean env steps/s (None: none finished)."""
    found = [s for s in (read_summary(run_dir(out, Job(experiment, seed))) for seed in budget.seeds_of(experiment))
             if s and s.get("steps")]
    rates = [float(s["steps"]) / float(s["seconds"]) for s in found if s.get("seconds")]
    lengths = [int(s["steps"]) for s in found if cfg is None or not stopped_short(s, cfg)]
    return lengths, (sum(rates) / len(rates) if rates else None)


def _last_line(path: Path, tail_bytes: int = 8192) -> dict[str, Any] | None:
    """The last complete JSON line of a metrics file that grows while a run trains (read from its end)."""
    try:
        with path.open("rb") as f:
            f.seek(max(f.seek(0, 2) - tail_bytes, 0))
            lines = f.read().splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        try:
            record = json.loads(line)
        except ValueError:  # the line being written, or the cut head of the tail
            continue
        if isinstance(record, dict):
            return record
    return None


def unfinished_rate(budget: Budget, out: Path, experiment: str) -> float | None:
    """The mean env steps/s of the unfinished runs of ``experiment`` under ``out``, each its current sitting's
    (``fps`` of its last metrics line: steps this sitting over its wall time, validations included); None: none
    has logged yet."""
    rates = []
    for seed in budget.seeds_of(experiment):
        folder = run_dir(out, Job(experiment, seed))
        if run_state(folder) == "partial":
            record = _last_line(folder / "metrics" / "train.jsonl") or {}
            fps = record.get("fps")
            if isinstance(fps, (int, float)) and fps > 0:
                rates.append(float(fps))
    return sum(rates) / len(rates) if rates else None


def measured_rate(budget: Budget, out: Path, experiment: str, done: float | None) -> tuple[float | None, str]:
    """This machine's env steps/s for one job of ``experiment``: ``done`` (its finished runs' rate, from
    :func:`finished`) where there is one, else its unfinished runs'."""
    if done:
        return done, "measured"
    return unfinished_rate(budget, out, experiment), "measured, unfinished"


def budget_rate(budget: Budget, experiment: str) -> float:
    """The budget's env steps/s for one job of ``experiment`` (its machine's, not necessarily this one's)."""
    return float(budget.plan_rates.get(experiment, budget.plan_rates.get("default", DEFAULT_RATE)))


def machine_factor(budget: Budget, out: Path) -> float | None:
    """How fast this machine runs the budget's jobs against the budget's own rates: the median, over every
    experiment of ``budget`` measured under ``out`` (:func:`measured_rate`), of measured / budget rate (None: none
    measured). The median, so that one experiment measured under a loaded machine does not set the whole plan."""
    ratios = []
    for name in budget.experiments:
        if load_experiment(name).trains:
            measured = measured_rate(budget, out, name, finished(budget, out, name)[1])[0]
            if measured:
                ratios.append(measured / budget_rate(budget, name))
    return statistics.median(ratios) if ratios else None


def plan(budget: Budget, out: Path, only: list[str] | None = None, left_out: list[str] | None = None
         ) -> list[PlannedRun]:
    """Every (experiment, seed) of ``budget`` with what it still needs; an experiment not measured here is
    planned at the budget's rate times :func:`machine_factor`."""
    rows = []
    factor = machine_factor(budget, out)
    for name in budget.experiments:
        if (only and name not in only) or (left_out and name in left_out):
            continue
        exp = load_experiment(name)
        cfg = length_config(budget, name) if exp.trains else None
        max_steps = cfg.total_steps if cfg else 0
        lengths, done_rate = finished(budget, out, name, cfg)
        measured, measured_source = measured_rate(budget, out, name, done_rate) if exp.trains else (None, "")
        expected = (round(sum(lengths) / len(lengths)) if lengths else
                    int(budget.plan_steps.get(name, budget.plan_steps.get("default", max_steps))))
        expected = max(expected, cfg.min_steps) if cfg else expected
        expected = min(expected, max_steps) if max_steps else expected
        rate = measured or budget_rate(budget, name) * (factor or 1.0)
        source = measured_source if measured else f"budget x {factor:.2f}" if factor else "budget"
        for seed in budget.seeds_of(name):
            job = Job(name, seed)
            if not exp.trains:
                rows.append(PlannedRun(job, "eval-only", 0, 0, 0, rate, "budget"))
                continue
            folder = run_dir(out, job)
            state = run_state(folder)
            done = 0
            if state == "done":
                summary = read_summary(folder) or {}
                done = int(summary.get("steps", max_steps))
                state = "short" if stopped_short(summary, cfg) else "done"
            elif state == "partial":
                done = _checkpoint_step(folder)
            rows.append(PlannedRun(job, state, done, max(expected, done), max_steps, rate, source))
    return rows


def plan_text(budget: Budget, rows: list[PlannedRun], jobs: int) -> str:
    """The plan as a few readable lines: the runs left, their steps, and the hours at ``jobs`` side by side."""
    pending = [r for r in rows if r.state in ("missing", "partial", "short")]
    steps = sum(max(r.expected_steps - r.done_steps, 0) for r in pending)
    worst = sum(max(r.max_steps - r.done_steps, 0) for r in pending)
    hours, worst_hours = (sum(r.seconds for r in pending) / 3600 / jobs,
                          sum(r.worst_seconds for r in pending) / 3600 / jobs)
    trained = [r for r in rows if r.state != "eval-only"]
    lines = [f"compute plan of report {budget.name!r}: {len(trained)} trained runs (and {len(rows) - len(trained)} "
             f"evaluated only): {sum(r.state == 'done' for r in rows)} done, "
             f"{sum(r.state == 'partial' for r in rows)} partial, {sum(r.state == 'short' for r in rows)} to extend, "
             f"{sum(r.state == 'missing' for r in rows)} to train, "
             f"{jobs} side by side",
             f"  expected: {steps / 1e6:.1f}M env steps, about {hours:.1f} h; worst case (every run to its maximum): "
             f"{worst / 1e6:.1f}M steps, {worst_hours:.1f} h (evaluations not counted)"]
    scaled = next((r.rate_source for r in pending if r.rate_source.startswith("budget x")), None)
    if scaled:
        lines.append(f"  rates not measured here yet: the budget's {scaled.removeprefix('budget ')} (this machine: the "
                     "median of measured / budget rate over the experiments measured here)")
    if budget.stages:  # when each stage's claims can be judged, at the expected lengths
        total = 0.0
        for i in range(len(budget.stages) + 1):
            rs = [r for r in pending if budget.stage_of(r.job.experiment) == i]
            if rs:
                total += sum(r.seconds for r in rs) / 3600 / jobs
                names = ", ".join(budget.stages[i]) if i < len(budget.stages) else "the rest"
                lines.append(f"  stage {i + 1} ({names}): {len(rs)} run(s), done after about {total:.1f} h")
    by_exp: dict[str, list[PlannedRun]] = {}
    for r in pending:
        by_exp.setdefault(r.job.experiment, []).append(r)
    for name, rs in sorted(by_exp.items(), key=lambda kv: budget.stage_of(kv[0])):  # in the order they run
        left = sum(max(r.expected_steps - r.done_steps, 0) for r in rs)
        lines.append(f"  {name:<18} {len(rs)} run(s), {left / 1e6:.2f}M steps left at {rs[0].rate:,.0f} steps/s "
                     f"({rs[0].rate_source}), max {rs[0].max_steps / 1e6:.2f}M each")
    return "\n".join(lines)


__all__ = ["PlannedRun", "budget_rate", "finished", "machine_factor", "measured_rate", "plan", "plan_text",
           "unfinished_rate"]
