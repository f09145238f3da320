"""The order a report's jobs run in: seed by seed, so a report cut short has every row at one seed fewer."""

from __future__ import annotations

from pathlib import Path

from mtnav.experiments import schedule
from mtnav.experiments.spec import load_budget

BUDGET = """
description: order test
seeds: [0, 1, 2]
seed_counts: {baseline: 2}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 10}
train:
  preset: quick
experiments: [random, baseline, mt]
"""


def test_jobs_run_seed_by_seed_and_within_a_seed_the_longest_first(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "order.yaml"
    path.write_text(BUDGET)
    budget = load_budget(str(path))
    state = {("mt", 0): "reuse", ("mt", 1): "resume", ("random", 0): "eval", ("random", 1): "eval",
             ("random", 2): "reuse"}  # every other job has to train
    monkeypatch.setattr(schedule, "preflight", lambda exp, budget, job, *a, **k: state.get(
        (job.experiment, job.seed), "train"))
    wanted, todo = schedule.plan_jobs(budget, tmp_path / "out", {"ithor": "fp"}, allow_train=True)
    assert len(wanted) == 8  # random and mt 3 seeds each, baseline 2
    assert [(j.experiment, j.seed, action) for j, action in todo] == [
        ("baseline", 0, "train"), ("random", 0, "eval"), ("mt", 0, "reuse"),  # reused, but Figure 6 to record
        ("baseline", 1, "train"), ("mt", 1, "resume"), ("random", 1, "eval"),
        ("mt", 2, "train")]
