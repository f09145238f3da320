"""The report's tables, figures and files from synthetic evaluations (no training), and the checks before any job.

Each experiment of the ``smoke`` preset gets made-up per-episode results at each seed, aggregated by the metrics
module as ``mtnav eval`` does; the tables are then recomputed from the episodes and compared cell by cell, and the
report is written from those results as ``mtnav report`` writes it (complete, then partial). The end-to-end run of
the pipeline is tests/report/test_report.py.
"""

from __future__ import annotations

import json
import math
import zlib

import numpy as np
import pytest

from mtnav.contracts import ROOM_GOALS, unseen_classes
from mtnav.env.aggregate import aggregate, summarize
from mtnav.evaluation.results import write_results
from mtnav.experiments.runner import (Job, MissingRunError, eval_path, length_config, preflight, run_dir,
                                     train_config_for)
from mtnav.experiments.schedule import BudgetRun
from mtnav.experiments.spec import ExperimentError, load_budget, load_experiment
from mtnav.report import paper
from mtnav.report.build import _jsonable_table, render, run_records, runs_markdown, write_report
from mtnav.report.markdown import table_markdown
from mtnav.report.tables import all_tables
from mtnav.config.train import write_config

EXPECTED_TABLES = ["table1", "table2", "table3", "table9", "table5", "table7", "table8", "table10", "table11",
                   "table12"]
BUDGET = load_budget("smoke")


def synthetic_results(experiment: str, seed: int, episodes: int = 48) -> dict:
    """Made-up results of one (experiment, seed) in ``mtnav eval``'s layout: episodes, summary and breakdowns."""
    rng = np.random.default_rng(zlib.crc32(f"{experiment}/{seed}".encode()))
    rooms = ["apartment"] if experiment.startswith("robothor_") else list(ROOM_GOALS)
    eps = []
    for i in range(episodes):
        room = rooms[i % len(rooms)]
        goals = ROOM_GOALS.get(room, ROOM_GOALS["living_room"])
        best = int(rng.integers(1, 12))
        length = best + int(rng.integers(0, 40))
        success = bool(rng.random() < 0.5)
        seen = success or bool(rng.random() < 0.5)
        eps.append({
            "episode_id": f"{room}/{i}", "scene": f"{room}_scene{i % 3}", "room_type": room,
            "target": goals[int(rng.integers(len(goals)))], "success": float(success),
            "spl": best / length if success else 0.0, "ep_length": length, "reward": float(rng.normal()),
            "episode_time": float(rng.uniform(0.1, 2.0)), "ssr": float(seen),
            "nsnpl": float(rng.uniform(0, 1)) if seen else None, "rep": float(rng.uniform(0, 0.5)),
            "rep_path": float(rng.uniform(0, 0.5)), "cp": float(rng.uniform(0, 0.5)), "best_length": best,
        })
    split = "val" if experiment.startswith("robothor_") else "test"  # the splits the paper reports
    return {"format": "mtnav-eval", "agent": experiment, "split": split, "evaluated": episodes, "episodes": eps,
            **aggregate(eps)}


@pytest.fixture(scope="module")
def evals() -> dict[str, list[dict]]:
    return {e: [synthetic_results(e, s) for s in BUDGET.seeds_of(e)] for e in BUDGET.experiments}


@pytest.fixture(scope="module")
def tables(evals) -> dict[str, dict]:
    return {t.key: _jsonable_table(t) for t in all_tables(evals, {})}


def _mean_std(values):
    m = sum(values) / len(values)
    return m, math.sqrt(sum((v - m) ** 2 for v in values) / (len(values) - 1))


def _check(cell, values):
    mean, std = _mean_std(values)
    assert cell["values"] == pytest.approx(values)
    assert cell["mean"] == pytest.approx(mean)
    assert cell["std"] == pytest.approx(std)


def test_every_table_with_its_rows_and_columns(tables) -> None:
    assert list(tables) == EXPECTED_TABLES
    t1 = tables["table1"]
    assert t1["lead"] == ["Method", "IT", "ST", "NT", "ET", "OT"]
    assert t1["columns"] == ["SR", "SPL", "SR L≥5", "SPL L≥5"]
    ours = [r for r in t1["rows"] if r["source"] == "ours"]
    assert [r["label"] for r in ours] == ["IT", "IT+ST", "IT+ST+NT", "IT+ST+NT+ET", "IT+ST+NT+ET+OT"]
    assert [r["lead"].count("✓") for r in ours] == [1, 2, 3, 4, 5]
    t7 = tables["table7"]
    assert len(t7["columns"]) == 13 and t7["columns"][-1] == "Time (s)"
    assert [r["label"] for r in t7["rows"] if r["source"] == "ours"] == ["Random", "Baseline", "DOA", "MT"]
    t9 = tables["table9"]
    assert [(r["label"], r["lead"]) for r in t9["rows"] if r["source"] == "ours"] == [
        ("Random", ["18/4"]), ("MT-ZS", ["18/4"]), ("Random", ["14/8"]), ("MT-ZS", ["14/8"])]
    assert len(t9["columns"]) == 10
    assert {r["lead"][0] for r in tables["table12"]["rows"]} == {"kitchen", "living_room", "bedroom", "bathroom"}


def test_values_match_the_metrics_module(evals, tables) -> None:
    # Table 7, MT row: each seed's summary recomputed from its episodes
    mt = evals["mt"]
    row = next(r for r in tables["table7"]["rows"] if r["label"] == "MT")
    for j, key in enumerate(("success", "spl", "ssr")):
        _check(row["cells"][j], [100 * summarize(r["episodes"])[key] for r in mt])
    _check(row["cells"][12], [summarize(r["episodes"])["episode_time"] for r in mt])
    # Table 8 (RoboTHOR), DOA CP over L >= 5
    row = next(r for r in tables["table8"]["rows"] if r["label"] == "DOA")
    _check(row["cells"][11], [100 * summarize(r["episodes"])["GreaterThan/5/cp"] for r in evals["robothor_doa"]])
    # Table 11, one target: its episodes only
    target = mt[0]["episodes"][0]["target"]
    row = next(r for r in tables["table11"]["rows"] if r["label"] == target and r["source"] == "ours")
    per_seed = [summarize([e for e in r["episodes"] if e["target"] == target]) for r in mt]
    _check(row["cells"][0], [100 * s["success"] for s in per_seed])
    _check(row["cells"][12], [s["ep_length"] for s in per_seed])
    # Tables 4/9: MT-ZS 14/8 on its unseen classes
    unseen = set(unseen_classes("14/8"))
    row = [r for r in tables["table9"]["rows"] if r["label"] == "MT-ZS" and r["lead"] == ["14/8"]][0]
    subsets = [[e for e in r["episodes"] if e["target"] in unseen] for r in evals["mt_zs_14_8"]]
    assert all(subsets)
    _check(row["cells"][4], [summarize(s)["ep_length"] for s in subsets])
    # Table 12: MT - DOA is the difference of the means
    t12 = tables["table12"]
    room = t12["rows"][0]["lead"][0]
    rows = {r["label"]: r for r in t12["rows"] if r["lead"][:1] == [room]}
    assert rows["MT − DOA"]["cells"][0] == pytest.approx(rows["MT"]["cells"][0]["mean"] - rows["DOA"]["cells"][0]["mean"])


def test_paper_numbers_beside_ours_are_the_papers(evals, tables) -> None:
    t7 = tables["table7"]["rows"]
    paper_mt = t7[[r["label"] for r in t7].index("MT") + 1]
    assert paper_mt["source"] == "paper" and paper_mt["cells"][0] == 83.14 and paper_mt["cells"][12] == 0.352
    assert paper.TABLE8["MT"]["success"] == 42.17 and paper.TABLE11["Kettle"]["nsnpl"] == 68.72
    assert paper.TABLE12[("bedroom", "DOA")]["cp"] == 17.91
    text = "\n".join(table_markdown(t) for t in all_tables(evals, {}))
    assert "| *paper* |" in text and "*83.14*" in text


def test_a_missing_seed_is_listed_and_left_out_of_the_mean(evals) -> None:
    partial = {**evals, "mt": evals["mt"][:1]}
    table = next(t for t in all_tables(partial, {"mt": ["seed 1"]}) if t.key == "table7")
    row = next(r for r in table.rows if r.label == "MT")
    assert row.missing == ["seed 1"] and row.cells[0].std is None and len(row.cells[0].values) == 1


def _write_evals(out, evals) -> None:
    for exp, runs in evals.items():
        for seed, results in zip(BUDGET.seeds_of(exp), runs):
            write_results(eval_path(out, Job(exp, seed)), results)


@pytest.mark.slow
def test_the_report_files_complete_then_partial(evals, tmp_path) -> None:
    """Written from the evaluations on disk: every table and the figures drawn from them; a partial report (one
    experiment asked for) goes beside the complete one and never replaces it."""
    out = tmp_path / "smoke"
    _write_evals(out, evals)
    result = write_report(BudgetRun(BUDGET, out, data={}, fingerprints={}, embeddings="minilm"))
    assert result.complete, (result.failures, result.missing)
    assert result.markdown == out / "report.md" and not (out / "report.partial.md").exists()
    report = json.loads((out / "report.json").read_text())
    assert [t["key"] for t in report["tables"]] == EXPECTED_TABLES
    text = result.markdown.read_text()
    for title in ("Table 1 ", "Table 2 ", "Table 3 ", "Tables 4 and 9", "Table 5 ", "Table 7 ", "Table 8 ",
                  "Table 10 ", "Table 11 ", "Table 12 "):
        assert f"### {title}" in text
    assert "How these numbers differ from the paper's" in text and "not rendered" in text
    for name in ("ablation.png", "per_target_sr.png", "per_target_cp.png"):
        assert (out / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
        assert f"![{name[:-4]}](figures/{name})" in text
    before = result.markdown.read_bytes()
    (eval_path(out, Job("doa", 1))).unlink()
    partial = write_report(BudgetRun(BUDGET, out, data={}, fingerprints={}, embeddings="minilm", only=["mt"]))
    assert not partial.complete and partial.markdown == out / "report.partial.md"
    assert partial.missing == ["doa seed 1"] and "**PARTIAL REPORT**" in partial.markdown.read_text()
    assert f"compute plan of report '{BUDGET.name}'" in partial.markdown.read_text()  # and what is left to train
    assert (out / "report.md").read_bytes() == before


@pytest.mark.slow
def test_left_out_zero_shot_is_said(evals, tmp_path) -> None:
    kept = {e: r for e, r in evals.items() if not e.startswith("mt_zs")}
    _write_evals(tmp_path, kept)
    run = BudgetRun(BUDGET, tmp_path, data={}, fingerprints={}, embeddings=None, left_out=["mt_zs_18_4", "mt_zs_14_8"])
    result = write_report(run)
    assert result.complete and "**Not run:** mt_zs_18_4, mt_zs_14_8" in result.markdown.read_text()
    assert "table9" not in [t["key"] for t in json.loads((tmp_path / "report.json").read_text())["tables"]]


def test_render_names_the_budget_and_the_missing(evals, tmp_path) -> None:
    info = {"date": "2024-01-01 00:00", "seconds": 60.0, "hardware": "test", "fingerprints": {"ithor": "abc"},
            "phases": None, "embeddings": None, "left_out": []}
    text = render(BUDGET, tmp_path, all_tables(evals, {}), [], ["mt seed 1", "mt seed 2", "doa seed 1"],
                  ["doa seed 0: boom"], info)
    assert text.startswith("# mtnav report `smoke`") and "- failed: doa seed 0: boom" in text
    assert "- mt: seeds 1, 2\n- doa: seed 1\n" in text  # the missing, by experiment
    assert "fingerprint abc" in text and "seeds: 0, 1" in text
    text = render(BUDGET, tmp_path, all_tables(evals, {}), [], [], [], info, short=["doa seed 0"])
    assert "**Runs still to be extended**" in text and "shorter run: doa seed 0." in text


def test_a_run_that_stopped_short_of_the_budget_s_rule_is_flagged(tmp_path) -> None:
    total = length_config(BUDGET, "mt").total_steps
    for seed, steps in ((0, total // 2), (1, total)):  # cut at half its length by an older cap; run to the end
        folder = run_dir(tmp_path, Job("mt", seed)) / "metrics"
        folder.mkdir(parents=True)
        (folder / "summary.json").write_text(json.dumps({"steps": steps, "seconds": 6.0, "stop": {
            "reason": "total_steps", "val_curve": []}, "best_val": {"step": 10, "success": 0.5, "count": 1000}}))
    rows = {r["seed"]: r for r in run_records(BUDGET, tmp_path) if r["experiment"] == "mt"}
    assert rows[0]["short"] and not rows[1]["short"]
    assert "total_steps (short of the budget's rule: to be extended)" in runs_markdown([rows[0]])
    assert "| 1,000 episodes |" in runs_markdown([rows[1]])  # how many val episodes the run chose its checkpoint on


# ------------------------------------------------------------------------------------- checks before any job
def _fake_run(out, experiment: str, seed: int, *, as_experiment: str | None = None, fingerprint: str = "fp",
              embeddings: str = "minilm") -> None:
    """A run folder of ``as_experiment``'s config (default: the experiment's own) where ``experiment``'s belongs."""
    source = load_experiment(as_experiment or experiment)
    folder = run_dir(out, Job(experiment, seed))
    folder.mkdir(parents=True)
    write_config(folder / "config.yaml", train_config_for(source, BUDGET, seed, out, embeddings=embeddings))
    (folder / "experiment.json").write_text(json.dumps({"experiment": source.name, "dataset_fingerprint": fingerprint}))


def _preflight(out, experiment: str, seed: int = 0, allow_train: bool = True, fingerprint: str = "fp") -> str:
    return preflight(load_experiment(experiment), BUDGET, Job(experiment, seed), out, fingerprint, allow_train,
                     "minilm")


def test_no_train_refuses_missing_runs(tmp_path) -> None:
    with pytest.raises(MissingRunError, match=r"baseline seed 0: no finished run at .*runs/baseline/seed0"):
        _preflight(tmp_path, "baseline", allow_train=False)
    assert _preflight(tmp_path, "baseline") == "train"
    assert _preflight(tmp_path, "random") == "eval"  # nothing to train


@pytest.mark.slow
def test_mismatched_runs_are_refused(tmp_path) -> None:
    _fake_run(tmp_path, "doa", 0, as_experiment="mt")  # a run of another experiment where DOA's should be
    with pytest.raises(ExperimentError, match=r"runs/doa/seed0: this run was trained with another model .*thinkings"):
        _preflight(tmp_path, "doa")
    _fake_run(tmp_path, "mt_zs_18_4", 0, as_experiment="mt_zs_14_8")  # the other zero-shot split
    with pytest.raises(ExperimentError, match="zs_split='14/8'"):
        _preflight(tmp_path, "mt_zs_18_4")
    _fake_run(tmp_path, "mt", 0, fingerprint="0123456789abcdef")  # another dataset
    with pytest.raises(ExperimentError, match="trained on another dataset"):
        _preflight(tmp_path, "mt")
    assert _preflight(tmp_path, "mt", fingerprint="0123456789abcdef") == "resume"  # its own: continue it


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
    base = ("seeds: [0]\ndatasets: {ithor: {path: d, split: test}}\ntrain: {preset: quick, options: "
            "{total_steps: 1000}}\nexperiments: [baseline, mt]\nfigure_experiment: mt\n")
    budget.write_text(base + "experiment_options: {doa: {total_steps: 5}}\n")
    with pytest.raises(ExperimentError, match="'experiment_options' names 'doa', which is not one of"):
        load_budget(str(budget))
    budget.write_text(base + "experiment_options: {mt: 5}\n")
    with pytest.raises(ExperimentError, match="'experiment_options' gives 'mt' 5; want a mapping"):
        load_budget(str(budget))


def test_experiment_options_lengthen_one_row_only(tmp_path) -> None:
    """A budget's ``experiment_options`` apply to that experiment's runs, after the budget's own options."""
    from mtnav.experiments.runner import train_config_for

    budget = tmp_path / "b.yaml"
    budget.write_text("seeds: [0]\ndatasets: {ithor: {path: d, split: test}}\ntrain: {preset: quick, options: "
                      "{total_steps: 1000}, model_options: {rma_episodes: 7}}\nexperiments: [baseline, mt]\n"
                      "figure_experiment: mt\nexperiment_options: {mt: {total_steps: 3000, rma_episodes: 9}}\n")
    b = load_budget(str(budget))
    mt = train_config_for(load_experiment("mt"), b, 0, tmp_path)
    base = train_config_for(load_experiment("baseline"), b, 0, tmp_path)
    assert (mt.total_steps, base.total_steps) == (3000, 1000)
    assert mt.model_config().rma_episodes == 9 and base.model_config().rma_episodes == 7


def test_every_cell_carries_the_interval_of_its_episodes(evals, tables) -> None:
    """Each cell's 95 % interval is the two-level bootstrap of exactly the episodes its figure averages."""
    from mtnav.report.intervals import interval
    from mtnav.report.tables import CELL_REPLICATES

    mt = evals["mt"]
    row = next(r for r in tables["table7"]["rows"] if r["label"] == "MT")
    want = interval([[100 * e["success"] for e in r["episodes"]] for r in mt], n=CELL_REPLICATES)
    assert row["cells"][0]["interval"] == pytest.approx([want.low, want.high])
    assert want.low <= row["cells"][0]["mean"] <= want.high
    long = [[100 * e["cp"] for e in r["episodes"] if e["best_length"] >= 5] for r in evals["robothor_doa"]]
    row = next(r for r in tables["table8"]["rows"] if r["label"] == "DOA")
    want = interval(long, n=CELL_REPLICATES)
    assert row["cells"][11]["interval"] == pytest.approx([want.low, want.high])
    target = mt[0]["episodes"][0]["target"]
    row = next(r for r in tables["table11"]["rows"] if r["label"] == target and r["source"] == "ours")
    want = interval([[e["ep_length"] for e in r["episodes"] if e["target"] == target] for r in mt], n=CELL_REPLICATES)
    assert row["cells"][12]["interval"] == pytest.approx([want.low, want.high])
    assert "[" in table_markdown(all_tables(evals, {})[0])  # rendered beside mean ± std


def test_tables_are_titled_with_the_split_the_evaluations_ran_on(evals) -> None:
    import copy

    on_val = copy.deepcopy(evals)
    for e, runs in on_val.items():
        for r in runs:
            if not e.startswith("robothor_"):
                r["split"] = "val"
    tables = all_tables(on_val, {})
    t7 = next(t for t in tables if t.key == "table7")
    assert t7.title == "Table 7 — comparison on iTHOR val" and "paper's rows are its iTHOR test" in t7.notes[-1]
    assert all("iTHOR test" not in t.title for t in tables)
    assert any("RoboTHOR val" in t.title for t in tables)  # RoboTHOR was evaluated on val, as the paper: it stays
    assert not any("Evaluated on" in n for t in all_tables(evals, {}) for n in t.notes)  # the paper's splits


@pytest.mark.slow
@pytest.mark.parametrize("where", ["figure", "markdown"])
def test_a_full_disk_stops_the_report_and_keeps_the_last_one(evals, tmp_path, monkeypatch, where) -> None:
    """A figure or the Markdown that does not fit is one DiskFullError naming the file (not a failure listed in a
    report that cannot be written either); the report written before is byte-identical, no temporary file left."""
    import errno
    import os
    from pathlib import Path

    import matplotlib.figure

    from mtnav.errors import DiskFullError
    from mtnav.fileio import TEMP_RE

    out = tmp_path / "smoke"
    _write_evals(out, evals)
    write_report(BudgetRun(BUDGET, out, data={}, fingerprints={}, embeddings="minilm"))
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def half_then_full(target, data: bytes) -> None:
        with open(target, "wb") as f:
            f.write(data[: len(data) // 2])
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    if where == "figure":
        monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                            lambda self, fname, *a, **k: half_then_full(fname, b"\x89PNG" + bytes(4096)))
        name = out / "figures" / "ablation.png"
    else:
        monkeypatch.setattr(Path, "write_bytes", lambda self, data: half_then_full(self, bytes(data)))
        name = out / "report.md"
    with pytest.raises(DiskFullError, match=rf"^{name}: cannot write, the disk is full"):
        write_report(BudgetRun(BUDGET, out, data={}, fingerprints={}, embeddings="minilm"))
    monkeypatch.undo()
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    assert not [p for p in out.rglob("*") if TEMP_RE.match(p.name)]


def test_a_full_disk_stops_the_jobs_left(tmp_path, monkeypatch) -> None:
    """Every job after a full disk would meet it too: the first one stops the report (the others not started)."""
    from mtnav.errors import DiskFullError
    from mtnav.experiments import schedule

    started = []

    def run_job(experiment, seed, *args):
        started.append(experiment)
        raise DiskFullError(f"{tmp_path}/runs/{experiment}: cannot write, the disk is full", str(tmp_path))

    monkeypatch.setattr(schedule, "run_job", run_job)
    todo = [(Job("mt", 0), "train"), (Job("doa", 0), "train")]
    with pytest.raises(DiskFullError, match="runs/mt: cannot write"):
        schedule.run_jobs(BUDGET, tmp_path, todo, jobs=1, allow_train=True)
    assert started == ["mt"]
