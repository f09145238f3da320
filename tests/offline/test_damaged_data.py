"""One rule for damaged data: what ``mtnav data check`` reports as an error, eval and train refuse before they
start, with the same message (issue 25). Each test damages a copy of the smoke dataset as the probes did."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest

from mtnav.cli.main import main
from mtnav.evaluation.runner import evaluate
from mtnav.offline.check import check_dataset
from mtnav.offline.episodes import Episode, episode_path, read_episodes, write_episodes
from mtnav.offline.errors import DatasetError, ProblemLog
from mtnav.offline.unpickler import dump_pickle, load_pickle

pytestmark = pytest.mark.data

VAL = "FloorPlan21"  # the val scene: eval on val opens it, and so does a training's validation


def _truncate(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])


def _bad_view_code(root: Path) -> None:
    with h5py.File(root / VAL / "features.h5", "a") as f:
        f["view_codes"][3, 3] = 60000


def _nan_in_grid(root: Path) -> None:
    grid = json.loads((root / VAL / "grid.json").read_text())
    grid.append({"x": float("nan"), "y": grid[0]["y"], "z": 1.0})  # every graph cell is still listed
    (root / VAL / "grid.json").write_text(json.dumps(grid))


def _other_seed(root: Path) -> None:
    manifest = json.loads((root / "manifest.json").read_text())
    manifest["seed"] += 5
    (root / "manifest.json").write_text(json.dumps(manifest))


DAMAGES = {
    "view code outside the vocabulary": _bad_view_code,
    "truncated grid.json": lambda root: _truncate(root / VAL / "grid.json"),
    "NaN in grid.json": _nan_in_grid,
    "truncated optimal_action.json": lambda root: _truncate(root / VAL / "optimal_action.json"),
    "truncated scene.json": lambda root: _truncate(root / VAL / "scene.json"),
    "manifest seed differs from the tables'": _other_seed,
}


@pytest.fixture
def copy(test_dataset, tmp_path) -> Path:
    return Path(shutil.copytree(test_dataset, tmp_path / "data"))


def _errors(root: Path) -> list[str]:
    return [str(p).removeprefix("error: ") for p in check_dataset(root) if p.severity == "error"]


def _train(root: Path, run_dir: Path, capsys) -> tuple[int, str]:
    capsys.readouterr()
    code = main(["train", "quick", f"data={root}", "total_steps=640", "compile=off", "--run-dir", str(run_dir)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_eval_and_train_refuse_what_check_reports(copy, tmp_path, capsys, damage):
    DAMAGES[damage](copy)
    errors = _errors(copy)
    assert errors and all(e.startswith(str(copy / VAL)) or "feature_tables.h5" in e for e in errors), errors
    with pytest.raises(DatasetError) as refused:
        evaluate(copy, "random", "val", episodes=2)
    assert str(refused.value) == errors[0]  # check's first error, word for word
    code, err = _train(copy, tmp_path / "run", capsys)
    assert code == 2 and f"mtnav train: error: {errors[0]}" in err
    assert not list((tmp_path / "run").glob("checkpoints/*.pt"))


def test_a_sound_copy_is_clean_and_evaluates(copy):
    assert _errors(copy) == []
    assert evaluate(copy, "random", "val", episodes=2)["evaluated"] == 2


def _rewrite_val_list(root: Path, change) -> None:
    """Rewrite the kitchen val list (pickle and JSON twin alike) through ``change(records)``."""
    for ext in ("pkl", "json"):
        path = episode_path(root, "kitchen", "val", ext)
        records = load_pickle(path) if ext == "pkl" else json.loads(path.read_text())
        records = change(records)
        if ext == "pkl":
            dump_pickle(path, records)
        else:
            path.write_text(json.dumps(records))


def _three_long_embedding(records: list[dict]) -> list[dict]:
    records[0]["glove_embedding"] = [0.0, 1.0, 0.0] if isinstance(records[0]["glove_embedding"], list) \
        else np.zeros((3, 1))
    return records


def _ghost_task_data(records: list[dict]) -> list[dict]:
    records[0]["task_data"] = ["Ghost|+01.00|+00.00|+02.00"]
    return records


EPISODE_DAMAGES = {
    "a doubled list": lambda records: records + records,
    "a glove_embedding 3 long": _three_long_embedding,
    "task_data naming no object of the scene": _ghost_task_data,
}


@pytest.mark.parametrize("damage", list(EPISODE_DAMAGES))
def test_damaged_episode_lists_are_errors_that_eval_and_train_refuse(copy, tmp_path, capsys, damage):
    _rewrite_val_list(copy, EPISODE_DAMAGES[damage])
    errors = _errors(copy)
    js = str(episode_path(copy, "kitchen", "val", "json"))
    assert {e.split(" [")[0] for e in errors} == {js, js.removesuffix(".json") + ".pkl"}, errors
    with pytest.raises(DatasetError) as refused:
        evaluate(copy, "random", "val", episodes=2)
    assert str(refused.value) in errors and str(refused.value).startswith(js)
    code, err = _train(copy, tmp_path / "run", capsys)
    assert code == 2 and f"mtnav train: error: {refused.value}" in err


def test_a_doubled_list_is_named_by_its_copied_stretch(copy):
    _rewrite_val_list(copy, lambda records: records + records)
    n = len(read_episodes(episode_path(copy, "kitchen", "val", "json"))) // 2
    assert any(f"episodes [{n}..{2 * n - 1}] repeat [0..{n - 1}]" in e for e in _errors(copy))


def test_an_episode_drawn_twice_by_chance_is_no_error(copy):
    """Lists are drawn with replacement: the field's released val lists repeat 1-5 % of their episodes."""
    path = episode_path(copy, "kitchen", "val", "json")
    eps = read_episodes(path)
    eps[7] = replace(eps[2])
    write_episodes(copy, "kitchen", "val", eps)
    assert _errors(copy) == []
    assert evaluate(copy, "random", "val")["evaluated"] == len(eps)


def test_task_data_of_downloaded_lists_is_resolved_by_type_with_a_warning():
    """Downloaded lists were made with an older simulator: their ids may differ from ours, and resolve goes by the
    goal's type, so there it is a warning (and nothing to refuse); in a dataset built here it is an error."""
    from mtnav.offline.verify import check_task_data

    episode = Episode("FloorPlan1", "0.00|0.00|0|0", "Fridge", ("Fridge|old",))
    for ours, severity in ((False, "warning"), (True, "error")):
        log = ProblemLog()
        check_task_data(Path("list.json"), "[0]", episode, ["Fridge|new"], ours, log)
        assert [(p.severity, p.key) for p in log.problems] == [(severity, "[0]")]
    check_task_data(Path("list.json"), "[0]", episode, ["Fridge|new"], False, None)  # nothing to refuse
    with pytest.raises(DatasetError, match="Fridge|old"):
        check_task_data(Path("list.json"), "[0]", episode, ["Fridge|new"], True, None)
