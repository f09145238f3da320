"""Episode lists: drawing as the peers drew, both file forms, and resolving released lists onto our graphs."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from mtnav.constants import CLASS_INDEX, SAVN60_INDEX, TARGET_CLASSES
from mtnav.offline.episodes import (
    SNAP_LIMIT_M, Episode, draw_episodes, episode_path, nearest_state, read_episodes, resolve_episodes,
    twin_differences, write_episodes,
)
from mtnav.offline.errors import DatasetError
from mtnav.offline.keys import parse_key
from offline_support import OBJECTS_3X3, small_scene


def test_drawn_episodes_follow_the_protocol():
    scene = small_scene()
    eps = draw_episodes(scene, 300, np.random.default_rng(5))
    assert len(eps) == 300
    present = {TARGET_CLASSES[c] for c in scene.present_classes()}
    rotations = set()
    for e in eps:
        x, z, rot, hor = parse_key(e.state)
        assert hor == 0 and e.state in scene.index and e.goal_object_type in present
        rotations.add(rot)
        c = CLASS_INDEX[e.goal_object_type]
        assert e.best_length == scene.dist[c, scene.index[e.state]] >= 1
        assert list(e.task_data) == [o for o in scene.object_ids if o.split("|")[0] == e.goal_object_type]
    assert len(rotations) == 8
    # the detached cell only reaches the second Pot: its starts never get a Fridge goal
    assert not any(e.state.startswith("2.00|2.00|") and e.goal_object_type == "Fridge" for e in eps)
    assert draw_episodes(scene, 300, np.random.default_rng(5)) == eps
    assert draw_episodes(scene, 300, np.random.default_rng(6)) != eps
    longer = draw_episodes(scene, 100, np.random.default_rng(1), min_length=3)
    assert all(e.best_length >= 3 for e in longer)


def test_both_forms_hold_the_same_episodes(tmp_path):
    scene = small_scene()
    eps = draw_episodes(scene, 10, np.random.default_rng(0))
    pkl, js = write_episodes(tmp_path, "kitchen", "test", eps)
    assert pkl == tmp_path / "test_val_split" / "kitchen_test_22.pkl" and js == pkl.with_suffix(".json")
    from_json = read_episodes(js)
    assert from_json == eps
    assert read_episodes(pkl) == [Episode(e.scene, e.state, e.goal_object_type, e.task_data) for e in eps]
    raw = pickle.loads(pkl.read_bytes())  # written by us, so trusted here
    assert list(raw[0]) == ["scene", "glove_embedding", "goal_object_type", "task_data", "state"]
    assert raw[0]["glove_embedding"].shape == (60, 1)
    assert raw[0]["glove_embedding"][SAVN60_INDEX[eps[0].goal_object_type], 0] == 1
    assert json.loads(js.read_text())[0]["glove_embedding"] == raw[0]["glove_embedding"].ravel().tolist()
    assert episode_path(tmp_path, "apartment", "val", "json").name == "apartment_val_22.json"
    with pytest.raises(ValueError, match="unknown room type"):
        episode_path(tmp_path, "garage", "val")


@pytest.mark.parametrize("record, message", [
    ({"scene": "FloorPlan1", "state": "0|0", "goal_object_type": "Fridge", "task_data": []}, "not a state key"),
    ({"scene": "FloorPlan1", "state": "0.00|0.00|0|0", "goal_object_type": "Unicorn"}, "not one of the 22"),
    ({"state": "0.00|0.00|0|0", "goal_object_type": "Fridge"}, "'scene' missing"),
    ({"scene": "FloorPlan1", "state": "nan|nan|0|0", "goal_object_type": "Fridge"}, "non-finite position"),
    ({"scene": "FloorPlan1", "state": "inf|0.00|0|0", "goal_object_type": "Fridge"}, "non-finite position"),
])
def test_bad_records_name_file_and_index(tmp_path, record, message):
    path = tmp_path / "x.json"
    path.write_text(json.dumps([{"scene": "FloorPlan1", "state": "0.00|0.00|0|0", "goal_object_type": "Fridge"},
                                record]))
    with pytest.raises(DatasetError, match=message) as e:
        read_episodes(path)
    assert e.value.key == "[1]" and e.value.path == str(path)


def test_resolve_snaps_to_the_nearest_state_that_reaches_the_goal():
    scene = small_scene()
    eps = [
        Episode("FloorPlan1", "0.25|0.25|90|0", "Fridge", ("Fridge|+00.90|+00.00|+00.25",)),  # in the graph
        Episode("FloorPlan1", "0.60|0.30|90|0", "Fridge", ("Fridge|+01.00|+00.00|+00.25",)),  # off-grid, old id
        Episode("FloorPlan1", "1.90|2.20|270|30", "Pot", ()),  # near the detached cell, which sees a Pot
        Episode("FloorPlan1", "0.00|0.00|0|0", "Toaster", ()),  # no Toaster in the scene
    ]
    with pytest.warns(UserWarning, match="1 episodes skipped"):
        res = resolve_episodes(eps, lambda name: scene)
    assert res.snapped == 2 and res.regoaled == 2 and res.skipped == [(3, "FloorPlan1: no state sees a Toaster")]
    assert res.episodes[0].state == "0.25|0.25|90|0"
    # nearest reachable cell to (0.60, 0.30) by an independent scan of the cells
    cells = {k.rsplit("|", 2)[0] for k in scene.keys}
    best = min(cells, key=lambda c: (np.hypot(float(c.split("|")[0]) - 0.6, float(c.split("|")[1]) - 0.3), c))
    assert res.episodes[1].state == f"{best}|90|0"
    assert res.episodes[1].task_data == ("Fridge|+00.90|+00.00|+00.25",)
    assert res.episodes[2].state == "2.00|2.00|270|30"
    pot = CLASS_INDEX["Pot"]
    assert res.episodes[2].best_length == scene.dist[pot, scene.index["2.00|2.00|270|30"]]
    assert nearest_state(scene, "0.00|0.00|0|0", CLASS_INDEX["Toaster"]) == -1


def test_starts_beyond_the_snap_limit_are_skipped_not_moved():
    scene = small_scene()
    fridge = CLASS_INDEX["Fridge"]
    assert SNAP_LIMIT_M == 1.0
    near, far = "0.50|1.20|0|0", "0.50|1.80|0|0"  # 0.70 m and 1.30 m from the nearest cell (0.50, 0.50)
    assert scene.keys[nearest_state(scene, near, fridge)].startswith("0.50|0.50|0|")
    assert nearest_state(scene, far, fridge) == -1
    assert nearest_state(scene, far, fridge, max_distance=None) >= 0
    eps = [Episode("FloorPlan1", s, "Fridge", ()) for s in (near, far, "9.00|9.00|0|0")]
    with pytest.warns(UserWarning, match="2 episodes skipped"):
        res = resolve_episodes(eps, lambda name: scene)
    assert [e.state.split("|")[:2] for e in res.episodes] == [["0.50", "0.50"]] and res.snapped == 1
    assert [i for i, _ in res.skipped] == [1, 2] and res.too_far == {1, 2}
    assert "1.30 m from the nearest state" in res.skipped[0][1]


def test_task_data_names_only_instances_some_state_sees():
    """An instance no state sees has a shortest path of 0 in the field's evaluation (SPL 0 for a success)."""
    hidden = ("Fridge|+09.00|+00.00|+09.00", 9.0, 9.0)  # far outside the 1.5 m of every state
    scene = small_scene(objects=OBJECTS_3X3 + [hidden])
    eps = draw_episodes(scene, 200, np.random.default_rng(0))
    fridges = [e for e in eps if e.goal_object_type == "Fridge"]
    assert fridges and all(e.task_data == ("Fridge|+00.90|+00.00|+00.25",) for e in fridges)
    res = resolve_episodes([Episode("FloorPlan1", fridges[0].state, "Fridge", (hidden[0],))], lambda n: scene)
    assert res.episodes[0].task_data == ("Fridge|+00.90|+00.00|+00.25",) and res.regoaled == 1


def test_twin_differences_count_every_disagreement():
    eps = draw_episodes(small_scene(), 6, np.random.default_rng(0))
    other = list(eps)
    other[2] = Episode(eps[2].scene, eps[2].state, eps[2].goal_object_type, ("Other|1|2|3",), eps[2].best_length)
    assert twin_differences(eps, eps) == []
    assert twin_differences(eps, [Episode(e.scene, e.state, e.goal_object_type, e.task_data) for e in eps]) == []
    assert twin_differences(eps, other) == [2]
    assert twin_differences(eps, other[:4]) == [2, 4, 5]


def test_goals_are_drawn_per_visible_instance_as_the_release_does():
    """izilu/MT episodes/basic_episode.py picks an object of a target type among the scene's visible objects, so a
    class is drawn in proportion to its instances: two Pots against one Fridge is 2/3 against 1/3."""
    scene = small_scene()
    eps = [e for e in draw_episodes(scene, 3000, np.random.default_rng(0)) if not e.state.startswith("2.00|2.00|")]
    pots = sum(e.goal_object_type == "Pot" for e in eps) / len(eps)
    assert abs(pots - 2 / 3) < 0.03  # binomial sd 0.009 at n ~ 2,600; a uniform class draw gives 1/2


def test_draw_goal_weights_instances_or_classes():
    from mtnav.env.episodes import draw_goal

    reachable = np.zeros(22, bool)
    reachable[[3, 7]] = True
    instances = np.zeros(22, int)
    instances[[3, 7, 9]] = [3, 1, 5]  # class 9 has instances but is not reachable from this start
    rng = np.random.default_rng(1)
    by_instance = [draw_goal(rng, reachable, instances, "instance") for _ in range(4000)]
    by_class = [draw_goal(rng, reachable, instances, "class") for _ in range(4000)]
    assert set(by_instance) == set(by_class) == {3, 7}
    assert abs(by_instance.count(3) / 4000 - 0.75) < 0.03 and abs(by_class.count(3) / 4000 - 0.5) < 0.03
