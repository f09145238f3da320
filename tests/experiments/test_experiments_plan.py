"""The compute plan of a report: hand-counted steps and hours for a budget with a finished and a partial run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mtnav.experiments.plan import machine_factor, plan, plan_text
from mtnav.experiments.runner import Job, length_config, run_dir, stopped_short
from mtnav.experiments.spec import ExperimentError, load_budget

BUDGET = """
description: plan test
seeds: [0, 1, 2]
seed_counts: {baseline: 2}
jobs: 2
datasets:
  ithor: {path: data/ithor, split: test, episodes: 10}
train:
  preset: quick
  options: {total_steps: 4000000, min_steps: 1500000, plateau_window: 1000000, val_interval: 250000}
experiment_options:
  baseline: {total_steps: 3000000}
experiments: [random, baseline, mt]
plan:
  steps: {default: 2000000, baseline: 1500000}
  rates: {default: 1000, baseline: 2500}
"""


def _budget(tmp_path: Path, text: str = BUDGET):
    path = tmp_path / "plan.yaml"
    path.write_text(text)
    return load_budget(str(path))


def _fake_run(folder: Path, steps: int | None = None, seconds: float = 0.0, checkpoint: int | None = None) -> None:
    (folder / "checkpoints").mkdir(parents=True)
    (folder / "config.yaml").write_text("{}\n")
    if steps is not None:  # finished: a summary and a best checkpoint
        (folder / "metrics").mkdir()
        (folder / "metrics" / "summary.json").write_text(json.dumps({"steps": steps, "seconds": seconds}))
        (folder / "checkpoints" / "best.pt").write_bytes(b"")
    if checkpoint is not None:
        (folder / "checkpoints" / f"ckpt-{checkpoint:012d}.pt").write_bytes(b"")


def test_the_plan_counts_what_is_left_at_the_measured_rate(tmp_path):
    budget, out = _budget(tmp_path), tmp_path / "out"
    _fake_run(run_dir(out, Job("mt", 0)), steps=1_750_000, seconds=875.0)  # finished: 2,000 steps/s measured
    _fake_run(run_dir(out, Job("mt", 1)), checkpoint=500_000)  # partial: the finished seed's 1.75M, less 500k
    rows = {(r.job.experiment, r.job.seed): r for r in plan(budget, out)}
    assert set(rows) == {("random", 0), ("random", 1), ("random", 2), ("baseline", 0), ("baseline", 1),
                         ("mt", 0), ("mt", 1), ("mt", 2)}
    assert rows["mt", 0].state == "done" and rows["mt", 0].seconds == 0
    assert rows["mt", 1].state == "partial" and rows["mt", 1].rate == 2000.0 and rows["mt", 1].rate_source == "measured"
    assert rows["mt", 1].expected_steps == 1_750_000  # where the finished seed stopped, not the budget's 2M
    assert rows["mt", 1].seconds == pytest.approx(1_250_000 / 2000)
    assert rows["mt", 2].worst_seconds == pytest.approx(4_000_000 / 2000)
    # this machine ran mt at twice the budget's 1,000/s, so the unmeasured baseline plans at 2 x 2,500
    assert rows["baseline", 0].rate == 5000 and rows["baseline", 0].rate_source == "budget x 2.00"
    assert rows["baseline", 0].max_steps == 3_000_000
    assert rows["baseline", 0].seconds == pytest.approx(1_500_000 / 5000)
    text = plan_text(budget, list(rows.values()), jobs=2)
    # left: mt 1.25M + 1.75M, baseline 2 x 1.5M = 6.0M steps; (625 + 875 + 2 x 300) s / 2 jobs = 0.29 h
    assert "5 trained runs (and 3 evaluated only): 1 done, 1 partial, 0 to extend, 3 to train" in text
    assert "expected: 6.0M env steps, about 0.3 h" in text
    # worst: mt 3.5M + 4M at 2,000/s, baseline 2 x 3M at 5,000/s: (1750 + 2000 + 1200) s / 2 = 0.69 h
    assert "worst case (every run to its maximum): 13.5M steps, 0.7 h" in text
    assert "the budget's x 2.00" in text


def test_unmeasured_rates_scale_by_the_median_of_this_machines_ratios(tmp_path):
    budget = _budget(tmp_path, BUDGET.replace("[random, baseline, mt]", "[random, baseline, it_st, doa, mt]"))
    out = tmp_path / "out"
    assert machine_factor(budget, out) is None  # nothing finished: the budget's rates as they are
    assert {r.rate_source for r in plan(budget, out) if r.state == "missing"} == {"budget"}
    _fake_run(run_dir(out, Job("baseline", 0)), steps=1_500_000, seconds=1200.0)  # 1,250/s: 0.5 x its 2,500
    _fake_run(run_dir(out, Job("it_st", 0)), steps=2_000_000, seconds=2500.0)  # 800/s: 0.8 x the default 1,000
    _fake_run(run_dir(out, Job("mt", 0)), steps=2_000_000, seconds=1000.0)  # 2,000/s: 2.0 x
    assert machine_factor(budget, out) == pytest.approx(0.8)  # the median of 0.5, 0.8, 2.0; the mean would be 1.1
    rows = {(r.job.experiment, r.job.seed): r for r in plan(budget, out)}
    assert rows["doa", 0].rate == pytest.approx(800.0) and rows["doa", 0].rate_source == "budget x 0.80"
    assert rows["it_st", 1].rate == pytest.approx(800.0) and rows["it_st", 1].rate_source == "measured"
    assert rows["mt", 1].rate == pytest.approx(2000.0)  # its own measurement, not the factor


def _metrics_lines(folder: Path, *records: dict) -> None:
    (folder / "metrics").mkdir(exist_ok=True)
    (folder / "metrics" / "train.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))


def test_an_unfinished_run_measures_this_machine_before_any_finishes(tmp_path):
    budget = _budget(tmp_path, BUDGET.replace("[random, baseline, mt]", "[random, baseline, it_st, mt]"))
    out = tmp_path / "out"
    mt0, mt1 = run_dir(out, Job("mt", 0)), run_dir(out, Job("mt", 1))
    _fake_run(mt0, checkpoint=500_000)
    _fake_run(mt1, checkpoint=500_000)
    # the last line is the current sitting's rate (an earlier line's 900/s does not count); a line being written
    # at the end is skipped
    _metrics_lines(mt0, {"step": 100_000, "fps": 900.0}, {"step": 600_000, "fps": 600.0})
    (mt0 / "metrics" / "train.jsonl").open("a").write('{"step": 6')
    _metrics_lines(mt1, {"step": 600_000, "fps": 400.0})
    rows = {(r.job.experiment, r.job.seed): r for r in plan(budget, out)}
    assert rows["mt", 2].rate == pytest.approx(500.0)  # the mean of 600 and 400
    assert rows["mt", 2].rate_source == "measured, unfinished"
    # mt runs at half the budget's default 1,000/s here, so the unmeasured rows plan at half theirs
    assert machine_factor(budget, out) == pytest.approx(0.5)
    assert rows["baseline", 0].rate == pytest.approx(1250.0) and rows["baseline", 0].rate_source == "budget x 0.50"
    # once a run of mt has finished, its rate wins over the unfinished ones'
    _fake_run(run_dir(out, Job("mt", 2)), steps=2_000_000, seconds=1000.0)
    rows = {(r.job.experiment, r.job.seed): r for r in plan(budget, out)}
    assert rows["mt", 0].rate == pytest.approx(2000.0) and rows["mt", 0].rate_source == "measured"


def _stopped(steps: int, reason: str, curve: list[tuple[int, float]] = ()) -> dict:
    return {"steps": steps, "seconds": steps / 2000, "stop": {"reason": reason, "val_curve": [list(p) for p in curve]}}


def test_a_finished_run_that_stopped_short_of_the_rule_is_extended(tmp_path):
    budget, out = _budget(tmp_path), tmp_path / "out"
    cfg = length_config(budget, "mt")  # 1M window, 2 points, not before 1.5M, at most 4M
    flat = [(250_000 * i, 45.0) for i in range(1, 7)]  # flat to 1.5M
    # an older rule stopped it at 1.25M (no minimum): the budget's does not stop there, it does at 1.5M
    assert stopped_short(_stopped(1_250_000, "plateau", flat[:5]), cfg)
    assert not stopped_short(_stopped(1_500_000, "plateau", flat), cfg)
    assert stopped_short(_stopped(1_000_000, "total_steps"), cfg)  # a smaller cap than the budget's 4M
    assert not stopped_short(_stopped(4_000_000, "total_steps"), cfg)
    rising = [(250_000 * i, 10.0 * i) for i in range(1, 9)]  # stopped by a 500k window that the budget doubles
    assert stopped_short(_stopped(2_000_000, "plateau", rising[:7] + [(2_000_000, 70.0)]), cfg)
    # in the plan: counted from where it stopped, expected at least the minimum length
    folder = run_dir(out, Job("mt", 0))
    _fake_run(folder, checkpoint=1_250_000)
    (folder / "metrics").mkdir()
    (folder / "metrics" / "summary.json").write_text(json.dumps(_stopped(1_250_000, "plateau", flat[:5])))
    (folder / "checkpoints" / "best.pt").write_bytes(b"")
    row = {(r.job.experiment, r.job.seed): r for r in plan(budget, out)}["mt", 0]
    assert row.state == "short" and row.done_steps == 1_250_000 and row.rate == 2000.0
    assert row.expected_steps == 2_000_000  # the budget's guess: a run that stopped short is no length to go by
    assert "1 to extend" in plan_text(budget, plan(budget, out), jobs=2)


def test_a_bad_plan_is_refused_by_key(tmp_path):
    with pytest.raises(ExperimentError, match="plan.rates"):
        _budget(tmp_path, BUDGET.replace("baseline: 2500", "baseline: -1"))
    with pytest.raises(ExperimentError, match="'plan.steps' names 'doa'"):
        _budget(tmp_path, BUDGET.replace("baseline: 1500000}", "doa: 1500000}"))
    with pytest.raises(ExperimentError, match="unknown key.*under 'plan'"):
        _budget(tmp_path, BUDGET.replace("  rates:", "  speed:"))


def test_the_shipped_plateau_budget_plans_38_runs_tables_2_and_4_at_two_seeds():
    budget = load_budget("plateau")
    rows = plan(budget, Path("/nonexistent"))
    trained = [r for r in rows if r.state != "eval-only"]
    assert len(trained) == 38 and all(r.state == "missing" for r in trained)
    third = {r.job.experiment for r in trained if r.job.seed == 2}
    assert not third & {"no_mtc", "no_rma", "rma_all", "mt_zs_18_4", "mt_zs_14_8", "mt_paper"}
    assert {"mt", "doa", "baseline", "it_st", "it_st_nt_et", "robothor_mt"} <= third
    assert {r.max_steps for r in trained if r.job.experiment != "mt_paper"} == {4_000_000}


def test_a_staged_budget_says_when_each_stage_is_done(tmp_path):
    budget, out = _budget(tmp_path, BUDGET + "stages: [[mt]]\n"), tmp_path / "out"
    _fake_run(run_dir(out, Job("mt", 0)), steps=1_750_000, seconds=875.0)  # 2,000/s, twice the budget's default
    _fake_run(run_dir(out, Job("mt", 1)), checkpoint=500_000)
    text = plan_text(budget, plan(budget, out), jobs=2)
    # mt: (1.25M + 1.75M) / 2,000 = 1,500 s over 2 jobs = 0.21 h; then the baseline's 2 x 1.5M / 5,000 = 600 s more
    assert "stage 1 (mt): 2 run(s), done after about 0.2 h" in text
    assert "stage 2 (the rest): 2 run(s), done after about 0.3 h" in text
    assert text.index("  mt ") < text.index("  baseline ")  # the experiments in the order they run
