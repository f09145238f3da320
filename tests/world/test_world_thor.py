"""The thor scene source: procthor's metadata, the shared reachable grids, and user grid files."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest

from mtnav.constants import AGENT_Y_ITHOR
from mtnav.world import thor
from mtnav.world.grid_cells import cell_set
from mtnav.world.reachable_file import load_reachable_json
from mtnav.world.scene import Scene


@pytest.fixture(scope="session")
def ithor_grids(shared_thor) -> dict:
    return load_reachable_json(shared_thor / "reachable" / "ithor.json")


def test_metadata_is_located_inside_procthor():
    path = thor.locate_metadata()
    assert path.name == "ai2thor-object-metadata.json"
    assert path.parent.name == "databases" and path.parent.parent.name == "procthor"
    assert path.stat().st_size > 40_000_000


def test_missing_procthor_says_how_to_install(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "procthor" else real(name, *a))
    with pytest.raises(ModuleNotFoundError, match="pip install procthor"):
        thor.locate_metadata()


def test_scene_names_follow_the_metadata_order():
    ithor, robothor = thor.thor_scene_names("ithor"), thor.thor_scene_names("robothor")
    assert len(ithor) == 120 and len(robothor) == 75
    assert thor.thor_scene_names("all") == ithor + robothor
    assert ithor[:2] == ["FloorPlan1", "FloorPlan2"] and ithor[-1] == "FloorPlan430"
    assert robothor[0] == "FloorPlan_Train1_1" and robothor[5] == "FloorPlan_Train2_1"
    assert robothor[-1] == "FloorPlan_Val3_5"
    with pytest.raises(ValueError, match="ithor, robothor or all"):
        thor.thor_scene_names("habitat")


def test_floorplan1_objects_match_the_metadata():
    scene = thor.load_thor_scene("FloorPlan1", rebuild=False)
    assert scene.room_type == "kitchen" and scene.source == "thor" and scene.agent_y == AGENT_Y_ITHOR
    assert len(scene.objects) == 77
    fridge = scene.object_by_id()["Fridge|-02.10|+00.00|+01.07"]
    # axisAlignedBoundingBox of that Fridge in procthor 0.0.1.dev2's ai2thor-object-metadata.json
    np.testing.assert_allclose(fridge.center, (-2.014937, 0.975099, 1.077829), atol=1e-5)
    np.testing.assert_allclose(fridge.size, (0.724208, 1.966815, 1.013001), atol=1e-5)
    assert fridge.parent == "Floor|+00.00|+00.00|+00.00"
    assert fridge.openable and fridge.receptacle and not fridge.is_open and not fridge.pickupable
    # the Floor's box is the floor extent: centre (0.015, -0.2), size (4.83, 5.4)
    np.testing.assert_allclose(scene.floor, (0.015 - 2.415, -0.2 - 2.7, 0.015 + 2.415, -0.2 + 2.7), atol=1e-5)
    egg = scene.object_by_id()["Egg|-02.04|+00.81|+01.24"]
    assert egg.parent == fridge.object_id and egg.pickupable


def test_unknown_scene_is_refused_by_name():
    with pytest.raises(ValueError, match="FloorPlan31"):
        thor.load_thor_scene("FloorPlan31")


def test_shared_cells_round_trip_through_scene_json(ithor_grids):
    scene = thor.load_thor_scene("FloorPlan201", reachable=ithor_grids, reachable_name="ithor.json")
    assert scene.reachable_source == "file:ithor.json"
    assert cell_set(scene.reachable) == cell_set(np.array(ithor_grids["FloorPlan201"]))
    back = Scene.from_json(json.loads(json.dumps(scene.to_json())))
    np.testing.assert_array_equal(back.reachable, scene.reachable)
    assert back.objects == scene.objects and back.floor == scene.floor
    assert back.reachable_source == "file:ithor.json" and back.room_type == "living_room"


def test_scene_missing_from_the_file_is_reconstructed(ithor_grids):
    scene = thor.load_thor_scene("FloorPlan_Train1_1", reachable=ithor_grids)
    assert scene.reachable_source == "reconstructed" and len(scene.reachable) > 100


def test_robothor_floor_and_agent_height():
    cells = {"FloorPlan_Train1_1": [[1.25, -4.5], [9.5, -1.25], [5.0, -3.0]]}
    scene = thor.load_thor_scene("FloorPlan_Train1_1", reachable=cells)
    assert scene.room_type == "apartment" and scene.agent_y == pytest.approx(0.9009997)
    m = thor.CELL_FLOOR_MARGIN
    assert scene.floor == pytest.approx((1.25 - m, -4.5 - m, 9.5 + m, -1.25 + m))
    # without cells: the extent of the object layout, recomputed here from the raw boxes
    raw = thor.thor_objects("FloorPlan_Train1_1")
    lo = [min(d["axisAlignedBoundingBox"]["center"][k] - d["axisAlignedBoundingBox"]["size"][k] / 2 for d in raw)
          for k in ("x", "z")]
    hi = [max(d["axisAlignedBoundingBox"]["center"][k] + d["axisAlignedBoundingBox"]["size"][k] / 2 for d in raw)
          for k in ("x", "z")]
    bare = thor.load_thor_scene("FloorPlan_Train1_1", rebuild=False)
    assert bare.floor == pytest.approx((lo[0], lo[1], hi[0], hi[1]))
    assert bare.reachable is None and not any(o.object_type == "Floor" for o in bare.objects)


def test_given_cells_are_snapped_and_deduplicated():
    cells = {"FloorPlan1": [[0.2500001, 1.0], [0.25, 0.9999999], [-0.5, 1.25]]}
    scene = thor.load_thor_scene("FloorPlan1", reachable=cells)
    assert scene.reachable.tolist() == [[-0.5, 1.25], [0.25, 1.0]]


@pytest.mark.parametrize("body, message", [
    ({"FloorPlan1": [[0.25, 0.5], [0.1]]}, r"scene 'FloorPlan1'.*entry 1 is not an \[x, z\] pair"),
    ({"FloorPlan2": [[0.25, 0.5], [0.25, "a"]]}, r"scene 'FloorPlan2'.*entry 1 has a non-numeric"),
    ({"FloorPlan3": [[0.25, 0.5], [0.25, 0.5], [0.1, 0.5]]}, r"scene 'FloorPlan3'.*entry 2 .* off the 0.25 m grid"),
    ({"FloorPlan4": []}, r"scene 'FloorPlan4'.*non-empty list"),
    ([[0.25, 0.5]], r"want an object"),
])
def test_malformed_reachable_file_is_refused(tmp_path, body, message):
    path = tmp_path / "grid.json"
    path.write_text(json.dumps(body))
    with pytest.raises(ValueError, match=message):
        load_reachable_json(path)


def test_reachable_file_errors_name_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.json"):
        load_reachable_json(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json: not valid JSON"):
        load_reachable_json(bad)
