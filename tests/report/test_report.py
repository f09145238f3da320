"""`mtnav report` end to end on a tiny real run: build, train, evaluate, record, write; then reuse and refuse.

One report of tests/data/report_tiny.yaml (MT and MT-ZS trained for a few hundred steps on the 4-scene test
dataset, Random evaluated, MT's recorded episode drawn as Figure 6) is made per session; the tests check it
against the metrics module and run it again. The tables' and the report files' logic on every table is tested
on synthetic evaluations in tests/report/test_report_tables.py.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch

from mtnav.contracts import unseen_classes
from mtnav.env.aggregate import summarize
from mtnav.experiments.runner import MissingRunError
from mtnav.experiments.schedule import run_budget
from mtnav.report.build import make_report, write_report

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parents[1] / "data"
TINY = str(DATA / "report_tiny.yaml")
DDP = str(DATA / "report_ddp.yaml")


def report_log():
    """The lines the library logs (``mtnav.*`` loggers) while the block runs."""
    from mtnav.testing.logs import captured_log

    return captured_log()


@pytest.fixture(scope="session")
def tiny(tmp_path_factory, glove):
    out = tmp_path_factory.mktemp("report") / "tiny"
    with report_log() as logs:
        result = make_report(TINY, out, embeddings=str(glove))
    return out, result, logs


def test_the_report_pipeline_end_to_end(tiny) -> None:
    out, result, logs = tiny
    assert result.complete, (result.failures, result.missing)
    assert result.markdown == out / "report.md" and not (out / "report.partial.md").exists()
    assert any("3 (experiment, seed) jobs, 3 to run" in line for line in logs)
    assert {(j["experiment"], j["action"]) for j in result.jobs} == {("random", "eval"), ("mt", "train"),
                                                                     ("mt_zs_18_4", "train")}
    for exp in ("mt", "mt_zs_18_4"):
        assert (out / "runs" / exp / "seed0" / "checkpoints" / "best.pt").is_file()
    # the tables read the evaluations on disk: Table 11's MT row of one target, recomputed from its episodes
    mt = json.loads((out / "evals" / "mt" / "seed0.json").read_text())
    assert mt["evaluated"] == len(mt["episodes"]) > 0
    report = json.loads((out / "report.json").read_text())
    assert [t["key"] for t in report["tables"]] == ["table11"]
    # the embeddings by file name: the report is read on other machines (the run's config keeps the path)
    assert report["info"]["embeddings"] == "classes.300d.txt" and "`classes.300d.txt`" in (out / "report.md").read_text()
    target = mt["episodes"][0]["target"]
    row = next(r for r in report["tables"][0]["rows"] if r["label"] == target and r["source"] == "ours")
    assert row["cells"][0]["values"] == pytest.approx([100 * summarize(
        [e for e in mt["episodes"] if e["target"] == target])["success"]])
    # the claims: every one listed; those of the experiments run here judged, the rest marked missing
    claims = {c["claim"]: c for c in report["claims"]}
    assert all({"claim", "direction", "size", "ours", "interval", "paper", "sanity"} <= set(c) for c in claims.values())
    zs = claims["MT-ZS (18/4) > Random in SR (iTHOR, unseen classes of 18/4)"]
    mt = json.loads((out / "evals" / "mt_zs_18_4" / "seed0.json").read_text())
    unseen = [e for e in mt["episodes"] if e["target"] in unseen_classes("18/4")]
    assert zs["verdict"] == ("no episodes" if not unseen else zs["verdict"]) and zs["sanity"]
    assert zs["direction"] in ("reproduced", "contradicted", "inconclusive", "no episodes")
    assert claims["MT > DOA in SR (iTHOR)"]["verdict"] == "missing"
    assert report["info"]["platform"]["torch"] == torch.__version__
    assert "## The paper's claims, checked" in (out / "report.md").read_text()
    # the runs' own training time, summed from their summaries (what a report that reuses its runs cost)
    seconds = sum(json.loads((out / "runs" / e / "seed0" / "metrics" / "summary.json").read_text())["seconds"]
                  for e in ("mt", "mt_zs_18_4"))
    assert report["info"]["train_minutes"] == pytest.approx(seconds / 60) and seconds > 0
    # where each run stopped and why: these runs have no plateau rule, so each trained to its cap
    runs = {r["experiment"]: r for r in report["runs"]}
    assert set(runs) == {"mt", "mt_zs_18_4"}
    for exp, r in runs.items():
        summary = json.loads((out / "runs" / exp / "seed0" / "metrics" / "summary.json").read_text())
        assert r["steps"] == summary["steps"] and r["reason"] == "total_steps"
    assert "## The runs: where each stopped and why" in (out / "report.md").read_text()


def test_figure_6_from_the_recorded_episode(tiny) -> None:
    out, _, _ = tiny
    figs = out / "figures"
    for name in ("figure6_trajectory.png", "thinking_phases.png"):
        assert (figs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    assert (figs / "figure6_episode.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    assert "![figure6_trajectory](figures/figure6_trajectory.png)" in (out / "report.md").read_text()
    assert "Which thinking leads in which phase" in (out / "report.md").read_text()


def test_second_report_reuses_everything_and_partial_never_overwrites(tiny, glove) -> None:
    out, _, _ = tiny
    with report_log() as logs:
        again = make_report(TINY, out, embeddings=str(glove))
    assert again.complete and again.jobs == []  # nothing retrained or re-evaluated
    assert any("0 to run" in line for line in logs)
    before = (out / "report.md").read_bytes()
    partial = make_report(TINY, out, embeddings=str(glove), only=["mt"])
    assert not partial.complete and partial.markdown == out / "report.partial.md"
    assert (out / "report.md").read_bytes() == before


def test_a_partial_report_uses_the_finished_runs_and_trains_nothing(tiny, glove, tmp_path) -> None:
    import shutil

    out, _, _ = tiny
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "runs" / "mt_zs_18_4" / "seed0" / "metrics" / "summary.json").unlink()  # as if still training
    shutil.rmtree(copy / "evals" / "mt_zs_18_4")
    (copy / "report.md").unlink()
    with report_log() as logs:
        result = make_report(TINY, copy, embeddings=str(glove), partial=True)
    assert not result.complete and result.markdown == copy / "report.partial.md"
    assert result.missing == ["mt_zs_18_4 seed 0"] and result.jobs == []  # nothing trained, resumed or evaluated
    assert not any("FAILED" in line for line in logs)
    claims = {c["claim"]: c for c in json.loads((copy / "report.partial.json").read_text())["claims"]}
    assert claims["MT-ZS (18/4) > Random in SR (iTHOR, unseen classes of 18/4)"]["verdict"] == "missing"
    assert not (copy / "runs" / "mt_zs_18_4" / "seed0" / "metrics" / "summary.json").exists()


def test_zero_shot_without_embeddings_is_left_out_and_said(tiny, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr("mtnav.experiments.schedule.default_embeddings", lambda: None)
    copy = tmp_path / "copy"
    shutil.copytree(tiny[0], copy)
    with report_log() as logs:
        run = run_budget(TINY, copy, only=["random"])
    assert any("leaving out mt_zs_18_4" in line for line in logs) and run.done == []  # Random's evaluation reused
    assert "**Not run:** mt_zs_18_4" in write_report(run).markdown.read_text()


def test_experiment_train_lands_where_the_report_finds_it(tmp_path, monkeypatch, capsys) -> None:
    """``mtnav experiment train`` writes the run and its evaluation where the report reuses them; under torchrun
    (DDP training itself: tests/train/test_train_distributed.py) only rank 0 evaluates, and no rank builds data."""
    from mtnav.cli.main import main
    from mtnav.experiments.runner import run_job

    out = tmp_path / "r"
    monkeypatch.setenv("WORLD_SIZE", "2")
    assert main(["experiment", "train", "baseline", "--budget", DDP, "--seed", "0", "--out", str(out)]) == 2
    assert "is missing: build it before torchrun" in capsys.readouterr().err and not out.exists()
    monkeypatch.delenv("WORLD_SIZE")
    assert main(["experiment", "train", "baseline", "--budget", DDP, "--seed", "0", "--out", str(out)]) == 0
    assert (out / "runs" / "baseline" / "seed0" / "checkpoints" / "best.pt").is_file()
    results = json.loads((out / "evals" / "baseline" / "seed0.json").read_text())
    assert results["experiment"]["name"] == "baseline" and results["evaluated"] > 0
    # seed 0 passes the reuse checks; seed 1 was never trained
    with pytest.raises(MissingRunError, match="baseline seed 1: no finished run"):
        make_report(DDP, out, allow_train=False, only=["baseline"])
    monkeypatch.setenv("RANK", "1")  # another rank trains its share and leaves the files to rank 0
    monkeypatch.setattr("mtnav.train.run.train", lambda *a, **k: {"steps": 320, "seconds": 1.0})  # DDP: elsewhere
    done = run_job("baseline", 1, DDP, str(out))
    assert done["action"] == "train" and done["train_steps"] == 320 and "eval" not in done
    assert not (out / "evals" / "baseline" / "seed1.json").exists()
    assert not (out / "runs" / "baseline" / "seed1" / "experiment.json").exists()
