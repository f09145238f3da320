"""`mtnav report smoke`: every table and figure from a tiny real run, its numbers checked against the metrics module.

One smoke report is made per test session (real training of every experiment for a few hundred steps on a
12 + 3 scene dataset built from the real layouts, real evaluation); the tests then recompute its cells from the
per-episode results with ``mtnav.env.aggregate`` and compare, and check the bad-input paths.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from contextlib import contextmanager

import numpy as np
import pytest

from mtnav.constants import TARGET_CLASSES
from mtnav.env.aggregate import summarize
from mtnav.experiments.runner import MissingRunError
from mtnav.experiments.spec import ExperimentError, load_budget, load_experiment
from mtnav.models.zeroshot import unseen_classes
from mtnav.report import paper
from mtnav.report.build import make_report

EXPECTED_TABLES = ["table1", "table2", "table3", "table9", "table5", "table7", "table8", "table10", "table11",
                   "table12"]


@contextmanager
def report_log():
    """The lines the report logs (``mtnav.*`` loggers) while the block runs."""
    lines: list[str] = []
    handler = logging.Handler(logging.INFO)
    handler.emit = lambda record: lines.append(record.getMessage())
    logger = logging.getLogger("mtnav")
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield lines
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


@pytest.fixture(scope="session")
def glove(tmp_path_factory):
    """A GloVe text file with a 300-d vector for each class name (random, seeded): enough to build MT-ZS."""
    path = tmp_path_factory.mktemp("glove") / "classes.300d.txt"
    rng = np.random.default_rng(0)
    path.write_text("".join(f"{c} " + " ".join(f"{v:.4f}" for v in rng.normal(size=300)) + "\n"
                            for c in TARGET_CLASSES))
    return path


@pytest.fixture(scope="session")
def smoke(tmp_path_factory, glove):
    out = tmp_path_factory.mktemp("report") / "smoke"
    with report_log() as logs:
        result = make_report("smoke", out, embeddings=str(glove))
    return out, result, logs


def _report(out):
    return json.loads((out / "report.json").read_text())


def _evals(out, exp):
    budget = load_budget("smoke")
    return [json.loads((out / "evals" / exp / f"seed{s}.json").read_text()) for s in budget.seeds]


def _table(out, key):
    return next(t for t in _report(out)["tables"] if t["key"] == key)


def _mean_std(values):
    m = sum(values) / len(values)
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))


def _check(cell, values):
    mean, std = _mean_std(values)
    assert cell["values"] == pytest.approx(values)
    assert cell["mean"] == pytest.approx(mean)
    assert cell["std"] == pytest.approx(std)


def test_smoke_report_is_complete_with_every_table(smoke) -> None:
    out, result, _ = smoke
    assert result.complete, (result.failures, result.missing)
    assert result.markdown == out / "report.md" and result.markdown.is_file()
    assert not (out / "report.partial.md").exists()
    assert [t["key"] for t in _report(out)["tables"]] == EXPECTED_TABLES
    text = result.markdown.read_text()
    for title in ("Table 1 ", "Table 2 ", "Table 3 ", "Tables 4 and 9", "Table 5 ", "Table 7 ", "Table 8 ",
                  "Table 10 ", "Table 11 ", "Table 12 "):
        assert f"### {title}" in text
    assert "How these numbers differ from the paper's" in text and "not rendered" in text


def test_table_rows_and_columns(smoke) -> None:
    out, _, _ = smoke
    t1 = _table(out, "table1")
    assert t1["lead"] == ["Method", "IT", "ST", "NT", "ET", "OT"]
    assert t1["columns"] == ["SR", "SPL", "SR L≥5", "SPL L≥5"]
    ours = [r for r in t1["rows"] if r["source"] == "ours"]
    assert [r["label"] for r in ours] == ["IT", "IT+ST", "IT+ST+NT", "IT+ST+NT+ET", "IT+ST+NT+ET+OT"]
    assert [r["lead"].count("✓") for r in ours] == [1, 2, 3, 4, 5]
    t7 = _table(out, "table7")
    assert len(t7["columns"]) == 13 and t7["columns"][-1] == "Time (s)"
    assert [r["label"] for r in t7["rows"] if r["source"] == "ours"] == ["Random", "Baseline", "DOA", "MT"]
    t9 = _table(out, "table9")
    assert [(r["label"], r["lead"]) for r in t9["rows"] if r["source"] == "ours"] == [
        ("Random", ["18/4"]), ("MT-ZS", ["18/4"]), ("Random", ["14/8"]), ("MT-ZS", ["14/8"])]
    assert len(t9["columns"]) == 10
    t12 = _table(out, "table12")
    assert {r["lead"][0] for r in t12["rows"]} == {"kitchen", "living_room", "bedroom", "bathroom"}


def test_values_match_the_metrics_module(smoke) -> None:
    out, _, _ = smoke
    # Table 7, MT row: each seed's summary recomputed from its episodes
    mt = _evals(out, "mt")
    row = next(r for r in _table(out, "table7")["rows"] if r["label"] == "MT")
    for j, key in enumerate(("success", "spl", "ssr")):
        _check(row["cells"][j], [100 * summarize(r["episodes"])[key] for r in mt])
    _check(row["cells"][12], [summarize(r["episodes"])["episode_time"] for r in mt])
    # Table 8 (RoboTHOR), DOA CP over L >= 5
    doa_r = _evals(out, "robothor_doa")
    row = next(r for r in _table(out, "table8")["rows"] if r["label"] == "DOA")
    long = [summarize(r["episodes"])["GreaterThan/5/cp"] for r in doa_r]
    if all(v is not None for v in long):
        _check(row["cells"][11], [100 * v for v in long])
    # Table 11, one target: its episodes only
    target = mt[0]["episodes"][0]["target"]
    row = next(r for r in _table(out, "table11")["rows"] if r["label"] == target and r["source"] == "ours")
    per_seed = [summarize([e for e in r["episodes"] if e["target"] == target]) for r in mt]
    _check(row["cells"][0], [100 * s["success"] for s in per_seed])
    _check(row["cells"][12], [s["ep_length"] for s in per_seed])
    # Tables 4/9: MT-ZS 14/8 on its unseen classes
    unseen = set(unseen_classes("14/8"))
    zs = _evals(out, "mt_zs_14_8")
    row = [r for r in _table(out, "table9")["rows"] if r["label"] == "MT-ZS" and r["lead"] == ["14/8"]][0]
    subsets = [[e for e in r["episodes"] if e["target"] in unseen] for r in zs]
    if all(subsets):
        _check(row["cells"][4], [summarize(s)["ep_length"] for s in subsets])
    # Table 12: MT - DOA is the difference of the means
    t12 = _table(out, "table12")
    room = t12["rows"][0]["lead"][0]
    rows = {r["label"]: r for r in t12["rows"] if r["lead"][:1] == [room]}
    assert rows["MT − DOA"]["cells"][0] == pytest.approx(rows["MT"]["cells"][0]["mean"] - rows["DOA"]["cells"][0]["mean"])


def test_paper_numbers_beside_ours_are_the_papers(smoke) -> None:
    out, result, _ = smoke
    t7 = _table(out, "table7")["rows"]
    paper_mt = t7[[r["label"] for r in t7].index("MT") + 1]
    assert paper_mt["source"] == "paper" and paper_mt["cells"][0] == 83.14 and paper_mt["cells"][12] == 0.352
    assert paper.TABLE8["MT"]["success"] == 42.17 and paper.TABLE11["Kettle"]["nsnpl"] == 68.72
    assert paper.TABLE12[("bedroom", "DOA")]["cp"] == 17.91
    text = result.markdown.read_text()
    assert "| *paper* |" in text and "*83.14*" in text


def test_figures_are_valid_images(smoke) -> None:
    out, _, _ = smoke
    figs = out / "figures"
    for name in ("ablation.png", "per_target_sr.png", "per_target_cp.png", "figure6_trajectory.png",
                 "thinking_phases.png"):
        assert (figs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (figs / "figure6_episode.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert "![figure6_trajectory](figures/figure6_trajectory.png)" in (out / "report.md").read_text()


def test_second_report_reuses_everything_and_partial_never_overwrites(smoke, glove) -> None:
    out, _, _ = smoke
    before = (out / "report.md").read_bytes()
    with report_log() as logs:
        again = make_report("smoke", out, embeddings=str(glove))
    assert again.complete and again.jobs == []  # nothing retrained or re-evaluated
    assert any("0 to run" in line for line in logs)
    before = (out / "report.md").read_bytes()
    partial = make_report("smoke", out, embeddings=str(glove), only=["mt"])
    assert not partial.complete and partial.markdown == out / "report.partial.md"
    assert (out / "report.md").read_bytes() == before


def test_no_train_refuses_missing_runs(tmp_path) -> None:
    with pytest.raises(MissingRunError, match=r"baseline seed 0: no finished run at .*runs/baseline/seed0"):
        make_report("smoke", tmp_path / "r", allow_train=False, only=["baseline"])


def test_mismatched_runs_are_refused(smoke, tmp_path, glove) -> None:
    out, _, _ = smoke
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    # a run of another experiment where DOA's should be
    shutil.rmtree(copy / "runs" / "doa" / "seed0")
    shutil.copytree(copy / "runs" / "mt" / "seed0", copy / "runs" / "doa" / "seed0")
    with pytest.raises(ExperimentError, match=r"runs/doa/seed0: this run was trained with another model .*thinkings"):
        make_report("smoke", copy, embeddings=str(glove), only=["doa"])
    # the other zero-shot split
    shutil.rmtree(copy / "runs" / "mt_zs_18_4" / "seed0")
    shutil.copytree(copy / "runs" / "mt_zs_14_8" / "seed0", copy / "runs" / "mt_zs_18_4" / "seed0")
    with pytest.raises(ExperimentError, match="zs_split='14/8'"):
        make_report("smoke", copy, embeddings=str(glove), only=["mt_zs_18_4"])
    # another dataset
    marker = copy / "runs" / "mt" / "seed0" / "experiment.json"
    info = json.loads(marker.read_text())
    marker.write_text(json.dumps({**info, "dataset_fingerprint": "0123456789abcdef"}))
    with pytest.raises(ExperimentError, match="trained on another dataset"):
        make_report("smoke", copy, embeddings=str(glove), only=["mt"])


def test_experiment_and_budget_files_are_checked(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("dataset: ithor\nmodel: mt\nlearning_rate: 3\n")
    with pytest.raises(ExperimentError, match=r"bad.yaml: unknown key\(s\) learning_rate"):
        load_experiment(str(bad))
    bad.write_text("dataset: ithor\nmodel: mt\nmodel_overrides: {zs_split: 9/13}\n")
    with pytest.raises(ExperimentError, match="zs_split"):
        load_experiment(str(bad))
    with pytest.raises(ExperimentError, match="unknown experiment 'nope'"):
        load_experiment("nope")
    budget = tmp_path / "b.yaml"
    budget.write_text("seeds: [0]\ndatasets: {ithor: {path: d, split: test}}\ntrain: {preset: quick}\n"
                      "experiments: [robothor_mt]\nfigure_experiment: robothor_mt\n")
    with pytest.raises(ExperimentError, match="runs on dataset 'robothor', which 'datasets' does not define"):
        load_budget(str(budget))
    budget.write_text("seeds: []\ndatasets: {}\ntrain: {preset: quick}\nexperiments: []\n")
    with pytest.raises(ExperimentError, match="'seeds' must be a non-empty list"):
        load_budget(str(budget))


def test_zero_shot_without_embeddings_is_left_out_and_said(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr("mtnav.experiments.schedule.default_embeddings", lambda: None)
    with report_log() as logs:
        result = make_report("smoke", tmp_path / "r", only=["random"])
    assert any("leaving out mt_zs_18_4, mt_zs_14_8" in line for line in logs)
    assert "**Not run:** mt_zs_18_4, mt_zs_14_8" in result.markdown.read_text()


def test_experiment_train_under_torchrun_lands_where_the_report_finds_it(tmp_path, glove) -> None:
    """Two gloo ranks train one experiment with DDP; rank 0 evaluates; the report then reuses the run."""
    import os
    import socket
    import subprocess
    import sys

    from mtnav.experiments.schedule import prepare_datasets

    out = tmp_path / "r"
    prepare_datasets(load_budget("smoke"), out)
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node", "2", "--master_addr", "127.0.0.1",
           "--master_port", str(port), "-m", "mtnav.cli.main", "experiment", "train", "baseline", "--budget", "smoke",
           "--seed", "0", "--out", str(out)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert (out / "runs" / "baseline" / "seed0" / "checkpoints" / "best.pt").is_file()
    results = json.loads((out / "evals" / "baseline" / "seed0.json").read_text())
    assert results["experiment"]["name"] == "baseline" and results["evaluated"] > 0
    # seed 0 passes the reuse checks; seed 1 was never trained
    with pytest.raises(MissingRunError, match="baseline seed 1: no finished run"):
        make_report("smoke", out, allow_train=False, only=["baseline"])
