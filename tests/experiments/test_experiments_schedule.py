"""The order a report's jobs run in (stage by stage, seed by seed), and which finished runs it extends under a longer rule."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from mtnav.experiments import schedule
from mtnav.experiments.runner import Job, preflight, run_dir, train_config_for
from mtnav.experiments.spec import ExperimentError, load_budget, load_experiment
from mtnav.config.train import write_config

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



def test_stages_run_one_after_the_other_each_seed_by_seed(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "staged.yaml"
    path.write_text(BUDGET + "stages: [[mt]]\n")  # mt's three seeds before anything else; the rest as one stage
    budget = load_budget(str(path))
    state = {("mt", 0): "reuse", ("mt", 1): "resume", ("random", 0): "eval", ("random", 1): "eval",
             ("random", 2): "reuse"}
    monkeypatch.setattr(schedule, "preflight", lambda exp, budget, job, *a, **k: state.get(
        (job.experiment, job.seed), "train"))
    _, todo = schedule.plan_jobs(budget, tmp_path / "out", {"ithor": "fp"}, allow_train=True)
    assert [(j.experiment, j.seed, action) for j, action in todo] == [
        ("mt", 0, "reuse"), ("mt", 1, "resume"), ("mt", 2, "train"),
        ("baseline", 0, "train"), ("random", 0, "eval"), ("baseline", 1, "train"), ("random", 1, "eval")]


def test_bad_stages_are_refused_by_key(tmp_path: Path) -> None:
    path = tmp_path / "staged.yaml"
    for stages, message in (("[[mt], [doa]]", "'stages' names 'doa', which is not one of 'experiments'"),
                            ("[[mt], [baseline, mt]]", "'stages' names 'mt' in more than one place"),
                            ("[mt]", "key 'stages' must be a list of non-empty lists"),
                            ("[[]]", "key 'stages' must be a list of non-empty lists")):
        path.write_text(BUDGET + f"stages: {stages}\n")
        with pytest.raises(ExperimentError, match=re.escape(message)):
            load_budget(str(path))


RULED = """
description: extend test
seeds: [0]
datasets:
  ithor: {path: data/ithor, split: test, episodes: 10}
train:
  preset: quick
  options: {total_steps: 4000000, min_steps: 3000000, plateau_window: 1000000, val_interval: 250000}
experiments: [mt]
"""


def test_a_finished_run_that_the_budget_s_rule_would_not_have_stopped_is_extended(tmp_path: Path) -> None:
    path = tmp_path / "ruled.yaml"
    path.write_text(RULED)
    budget, out, job = load_budget(str(path)), tmp_path / "out", Job("mt", 0)
    exp = load_experiment("mt")
    cfg = train_config_for(exp, budget, 0, out)
    folder = run_dir(out, job)
    (folder / "metrics").mkdir(parents=True)
    (folder / "checkpoints").mkdir()
    write_config(folder / "config.yaml", cfg.replace(min_steps=1_500_000))  # trained under an older, shorter rule
    (folder / "experiment.json").write_text(json.dumps({"dataset_fingerprint": "fp"}))
    (folder / "checkpoints" / "best.pt").write_bytes(b"")
    flat = [[250_000 * i, 45.0] for i in range(1, 7)]
    summary = {"steps": 1_500_000, "seconds": 750.0, "stop": {"reason": "plateau", "val_curve": flat}}
    (folder / "metrics" / "summary.json").write_text(json.dumps(summary))
    assert preflight(exp, budget, job, out, "fp", allow_train=True) == "extend"
    assert preflight(exp, budget, job, out, "fp", allow_train=False) == "eval"  # --no-train: used as it is
    # once the budget's rule would stop it too (flat from 250k to 3M), it is finished
    summary.update(steps=3_000_000, stop={"reason": "plateau", "val_curve": [[250_000 * i, 45.0] for i in range(1, 13)]})
    (folder / "metrics" / "summary.json").write_text(json.dumps(summary))
    assert preflight(exp, budget, job, out, "fp", allow_train=True) == "eval"
