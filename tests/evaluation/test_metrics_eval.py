"""The eval runner and ``mtnav eval`` on a toy dataset written in the field's layout (mtnav.testing.toy)."""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest
import torch

from mtnav.cli.main import main
from mtnav.constants import DONE
from mtnav.testing.toy import write_toy_dataset
from mtnav.evaluation import checkpoints
from mtnav.evaluation.runner import evaluate

SCENES = ("FloorPlan21", "FloorPlan221")  # a kitchen and a living room
# per scene, best lengths 5, 1, 6, 5 (see write_toy_dataset): 8 episodes, 6 of them L >= 5


@pytest.fixture(scope="module")
def toy_data(tmp_path_factory):
    return write_toy_dataset(tmp_path_factory.mktemp("toy"), SCENES)


def test_oracle_scores_perfectly(toy_data, tmp_path):
    out = tmp_path / "oracle.json"
    r = evaluate(toy_data, "oracle", "val", out=out, num_envs=3)
    s = r["summary"]
    assert s["count"] == 8 and s["GreaterThan/5/count"] == 6
    for key in ("success", "spl", "ssr", "nsnpl", "GreaterThan/5/success", "GreaterThan/5/spl"):
        assert s[key] == 1.0, key
    assert s["cp"] == 0.0 and s["rep"] == 0.0
    assert s["ep_length"] == pytest.approx((5 + 1 + 6 + 5) / 4)
    # R_B per scene: Bowl from the east (two turns -0.02, two moves 0, Done +5) = 4.98; Bowl in view: 5.0;
    # Sink (four turns and LookDown -0.05, Done) = 4.95; Bowl from the south (four turns, Done) = 4.96
    assert s["reward"] == pytest.approx((4.98 + 5 + 4.95 + 4.96) / 4)
    saved = json.loads(out.read_text())
    assert saved["format"] == "mtnav-eval" and saved["evaluated"] == 8 and saved["skipped"] == {}
    assert saved["summary"]["success"] == 1.0
    assert sorted(saved["breakdown"]["room_type"]) == ["kitchen", "living_room"]
    assert [e["episode_id"] for e in saved["episodes"]][:4] == ["kitchen/0", "kitchen/1", "kitchen/2", "kitchen/3"]


def test_random_agent_is_seeded_and_bounded(toy_data):
    a = evaluate(toy_data, "random", "val", seed=5, num_envs=4)
    b = evaluate(toy_data, "random", "val", seed=5, num_envs=4)
    assert [e["spl"] for e in a["episodes"]] == [e["spl"] for e in b["episodes"]]
    s = a["summary"]
    for key in ("success", "spl", "ssr", "rep", "cp"):
        assert 0.0 <= s[key] <= 1.0
    assert s["success"] <= s["ssr"]  # every success has seen its target
    assert s["nav_count"] == sum(e["ssr"] for e in a["episodes"])


def test_first_n_per_room_and_skips_are_counted(tmp_path, notices):
    root = write_toy_dataset(tmp_path / "d", SCENES, episodes=[
        ("FloorPlan21", "0.00|0.00|90|0", "Bowl"), ("FloorPlan21", "0.00|0.00|90|0", "Toaster"),
        ("FloorPlan23", "0.00|0.00|90|0", "Bowl"), ("FloorPlan221", "0.00|0.75|0|0", "Bowl"),
        ("FloorPlan221", "0.00|0.75|0|0", "Sink"),
    ])
    r = evaluate(root, "oracle", "val")
    assert "2 of 5 val episodes skipped" in notices.text()
    assert r["evaluated"] == 3 and r["listed"] == 5
    assert r["skipped"] == {"unknown_scene": 1, "goal_visible_from_nowhere": 1}
    assert any("FloorPlan23" in x for x in r["skip_examples"])
    notices.messages.clear()
    r = evaluate(root, "oracle", "val", episodes=1)  # the first entry of each room type is runnable: nothing to say
    assert notices.messages == []
    assert r["listed"] == 2 and r["evaluated"] == 2 and r["skipped"] == {}


def test_more_episodes_than_a_list_holds_is_said(toy_data, notices):
    """`--episodes 100000` ran the whole list without a word; now one notice names each list and its size. It is a
    log line (the command line prints it as one plain line on stderr), not a Python warning: no source path, and
    PYTHONWARNINGS=ignore does not silence it."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not a warning any more
        r = evaluate(toy_data, "oracle", "val", episodes=100000)
    assert notices.messages == ["100000 episodes asked per list, but kitchen_val_22.json holds 4, "
                                "living_room_val_22.json holds 4: each such list is run whole"]
    assert r["evaluated"] == 8
    notices.messages.clear()
    assert evaluate(toy_data, "oracle", "val", episodes=4)["evaluated"] == 8  # exactly what the lists hold
    assert notices.messages == []


def test_nothing_runnable_is_an_error(tmp_path):
    root = write_toy_dataset(tmp_path / "d", SCENES[:1], episodes=[("FloorPlan21", "0.00|0.00|90|0", "Toaster")])
    with pytest.raises(ValueError, match="none of the 1 val episodes"):
        evaluate(root, "random", "val")
    with pytest.raises(FileNotFoundError, match="no test episode lists"):
        evaluate(root, "random", "test")


class AlwaysDone:
    name = "always-done"

    def __init__(self, n: int) -> None:
        self.n = n

    def reset(self, mask: np.ndarray) -> None:
        pass

    def act(self, obs: dict) -> np.ndarray:
        return np.full(self.n, DONE)


def test_checkpoint_agents_through_the_registry(toy_data, tmp_path):
    missing = tmp_path / "nope.pt"
    with pytest.raises(FileNotFoundError, match="no such checkpoint"):
        evaluate(toy_data, str(missing), "val")
    junk = tmp_path / "junk.pt"
    junk.write_text("not a checkpoint")
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        evaluate(toy_data, str(junk), "val")
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "someone-else"}, foreign)
    with pytest.raises(ValueError, match="format 'someone-else' has no agent loader"):
        evaluate(toy_data, str(foreign), "val")
    checkpoints.register_checkpoint_format("test-always-done", lambda path, payload, ctx: AlwaysDone(ctx.num_envs))
    ours = tmp_path / "done.pt"
    torch.save({"format": "test-always-done"}, ours)
    r = evaluate(toy_data, str(ours), "val", num_envs=2)
    assert r["agent"] == "always-done"
    assert r["summary"]["success"] == pytest.approx(2 / 8)  # only the best-length-1 episodes succeed
    assert r["summary"]["ep_length"] == 1.0


def test_cli_writes_json_and_prints_table(toy_data, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["eval", "--agent", "oracle", "--data", str(toy_data), "--split", "val", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "ALL" in printed and "L>=5" in printed and "100.00" in printed
    data = json.loads(out.read_text())
    assert data["summary"]["GreaterThan/5/success"] == 1.0
    assert main(["eval", "--agent", "random", "--data", str(tmp_path / "none"), "--split", "val"]) == 2
    assert "no such dataset folder" in capsys.readouterr().err


def test_undefined_figures_are_null_in_json(toy_data, tmp_path):
    out = tmp_path / "d.json"
    evaluate(toy_data, str(_always_done_checkpoint(tmp_path)), "val", out=out)
    data = json.loads(out.read_text())
    assert data["summary"]["GreaterThan/5/nsnpl"] is None  # no long episode saw its target
    assert data["summary"]["GreaterThan/5/nav_count"] == 0
    assert all(e["nsnpl"] is None or not math.isnan(e["nsnpl"]) for e in data["episodes"])


def _always_done_checkpoint(tmp_path):
    checkpoints.register_checkpoint_format("test-always-done", lambda path, payload, ctx: AlwaysDone(ctx.num_envs))
    path = tmp_path / "done2.pt"
    torch.save({"format": "test-always-done"}, path)
    return path


def test_pickle_lists_and_unknown_classes(tmp_path):
    root = write_toy_dataset(tmp_path / "d", SCENES[:1])
    for js in (root / "test_val_split").glob("*.json"):
        js.unlink()  # only the field's pickles are left
    r = evaluate(root, "oracle", "val")
    assert r["evaluated"] == 4 and r["summary"]["success"] == 1.0
    bad = root / "test_val_split" / "kitchen_val_22.json"
    bad.write_text(json.dumps([{"scene": "FloorPlan21", "state": "0.00|0.00|90|0", "goal_object_type": "Spoon"}]))
    with pytest.raises(ValueError, match=r"kitchen_val_22.json.*\[0\].*'Spoon' is not one of the 22"):
        evaluate(root, "oracle", "val")


def test_disagreeing_twins_are_refused_and_far_starts_are_skipped_and_counted(tmp_path, notices):
    root = write_toy_dataset(tmp_path / "d", SCENES[:1])
    js = root / "test_val_split" / "kitchen_val_22.json"
    records = json.loads(js.read_text())
    changed = [dict(r) for r in records]
    changed[2]["state"] = changed[0]["state"]
    js.write_text(json.dumps(changed))
    with pytest.raises(ValueError, match=r"kitchen_val_22.json: differs from its twin kitchen_val_22.pkl in 1 "):
        evaluate(root, "oracle", "val")
    (root / "test_val_split" / "kitchen_val_22.pkl").unlink()
    changed = [dict(r) for r in records]
    changed[1]["state"] = "9.00|9.00|90|0"  # a start far from the scene is another episode: skipped, not moved
    js.write_text(json.dumps(changed))
    r = evaluate(root, "oracle", "val")
    assert "1 of 4 val episodes skipped" in notices.text()
    assert r["skipped"] == {"start_beyond_snap_limit": 1} and r["snapped"] == 0 and r["evaluated"] == 3
    assert "9.00|9.00|90|0" in r["skip_examples"][0]


def test_cli_refuses_a_negative_seed(toy_data, capsys):
    assert main(["eval", "--agent", "random", "--data", str(toy_data), "--split", "val", "--seed", "-1"]) == 2
    assert "--seed must be in 0 .. 2**31 - 1, got -1" in capsys.readouterr().err


def test_the_fields_released_lists_run_on_a_dataset_built_here(test_dataset, shared_thor, tmp_path, notices):
    """The field's val lists (made with ai2thor 2.0.2: other objectIds, starts off our grid) were refused on a
    dataset built here as a damaged list of ours. Given with --lists they run: goals resolve to our instances of
    their type, starts snap, and what cannot run is skipped and counted; our own lists are still held to our
    objects."""
    import shutil

    lists = shared_thor / "episodes"
    r = evaluate(test_dataset, "oracle", "val", lists=lists)
    assert r["lists"] == str(lists) and r["listed"] == 4000
    # the test dataset holds FloorPlan21 of the four rooms' val scenes: the field's other scenes are unknown here
    assert r["skipped"]["unknown_scene"] > 3000 and r["evaluated"] > 0
    assert {e["scene"] for e in r["episodes"]} == {"FloorPlan21"}
    assert r["regoaled"] > 0 and r["summary"]["success"] == 1.0  # the oracle reaches every resolved goal
    assert f"{lists}: 4000 val episodes listed; {r['regoaled']} goals resolved" in notices.text()
    # the same list copied over a dataset's own is damage of ours: refused, naming the file
    own = tmp_path / "d"
    shutil.copytree(test_dataset, own)
    (own / "test_val_split" / "kitchen_val_22.json").unlink()
    shutil.copy(lists / "kitchen_val_22.pkl", own / "test_val_split" / "kitchen_val_22.pkl")
    with pytest.raises(ValueError, match=r"kitchen_val_22.pkl.*objectIds not in the scene"):
        evaluate(own, "oracle", "val")
    with pytest.raises(FileNotFoundError, match="--lists .*: no test episode lists"):
        evaluate(test_dataset, "oracle", "test", lists=lists)
