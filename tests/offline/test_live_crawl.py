"""The live crawler against the stand-in controller, on a tiny scene whose answers are worked out by hand.

Scene (lattice origin x = -1.0, z = 0.5, step 0.25): cells c0 (-1.00, 0.50), c1 (-0.75, 0.50), c2 (-0.75, 0.75)
form an L; a fourth cell (-0.50, 1.00) touches c2 only diagonally with both side cells missing, so the agent
can never reach it (corner rule) and the crawl must drop it. The camera is 0.675 m above the agent's y.
"""

from __future__ import annotations

import sys

import numpy as np
import pytest

from mtnav.constants import LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.offline.graph import StateSpace, build_state_space, node_link
from mtnav.offline.keys import all_poses, move_delta, state_key
from mtnav.world.live import (
    HEADING_STEP, RECOMMENDED_CONTROLLER_KWARGS, crawl_scene, grid_move_targets, make_controller,
    objects_from_metadata,
)
from mtnav.world.scene import Scene, SceneObject
from mtnav.testing.standin_controller import CAMERA_HEIGHT, StandInController

AGENT_Y = 0.9009995
CAM = AGENT_Y + CAMERA_HEIGHT
C0, C1, C2, ISLAND = (-1.0, 0.5), (-0.75, 0.5), (-0.75, 0.75), (-0.5, 1.0)
TV = "Television|-00.80|+01.58|+01.75"
POT = "Pot|-01.00|+00.48|-00.50"
FRIDGE = "Fridge|-00.20|+00.90|+00.50"
BOWL = "Bowl|-00.20|+01.50|+00.50"
SINK = "Sink|-00.75|+01.58|+03.00"


def tiny_scene(fridge_open: bool = False) -> Scene:
    objects = [
        SceneObject(TV, "Television", (-0.80, CAM, 1.75), (0.8, 0.5, 0.1)),  # at camera height, ahead of c1/c2
        SceneObject(POT, "Pot", (-1.0, CAM - 1.1, -0.5), (0.2, 0.15, 0.2)),  # low, 1.487 m behind-below c0
        SceneObject(FRIDGE, "Fridge", (-0.2, 0.9, 0.5), (0.6, 1.8, 0.6), receptacle=True, openable=True,
                    is_open=fridge_open),
        SceneObject(BOWL, "Bowl", (-0.2, 1.5, 0.5), (0.15, 0.08, 0.15), parent=FRIDGE),  # inside the fridge
        SceneObject(SINK, "Sink", (-0.75, CAM, 3.0), (0.5, 0.3, 0.5)),  # 2.25 m from the nearest cell
    ]
    # Listed out of order: the crawl must sort the simulator's cells by (x, z).
    cells = np.array([C2, C0, ISLAND, C1])
    return Scene("FloorPlan1", "kitchen", (-2.0, -1.0, 1.0, 4.0), objects, reachable=cells, agent_y=AGENT_Y,
                 source="test")


def state(cell: int, rotation: int, horizon: int) -> int:
    return (cell * 8 + rotation // 45) * 2 + horizon // 30


def visible_states(crawl, object_id: str) -> set[tuple[int, int, int]]:
    k = crawl.object_ids.index(object_id)
    return {(s // 16, (s // 2) % 8 * 45, s % 2 * 30) for s in np.nonzero(crawl.visible[:, k])[0].tolist()}


@pytest.fixture(scope="module")
def crawl():
    return crawl_scene(StandInController(tiny_scene()), "FloorPlan1")


def test_cells_sorted_island_dropped_and_scene_filled(crawl):
    np.testing.assert_allclose(crawl.scene.reachable, [C0, C1, C2])
    np.testing.assert_allclose(crawl.dropped_cells, [ISLAND])
    assert any("(-0.50, 1.00)" in n and "not reachable" in n for n in crawl.notes)
    sc = crawl.scene
    assert (sc.source, sc.reachable_source, sc.room_type, sc.name) == ("live", "simulator", "kitchen", "FloorPlan1")
    assert sc.agent_y == pytest.approx(AGENT_Y)
    assert [o.object_id for o in sc.objects] == [TV, POT, FRIDGE, BOWL, SINK]
    bowl = sc.object_by_id()[BOWL]
    assert bowl.parent == FRIDGE and sc.object_by_id()[FRIDGE].openable
    # No Floor object: the extent is the cells' widened by agent radius + half a cell (0.325 m).
    assert sc.floor == pytest.approx((-1.325, 0.175, -0.425, 1.075))


def test_poses_are_the_field_state_order(crawl):
    assert crawl.poses.shape == (48, 4) and crawl.poses.dtype == np.float32
    np.testing.assert_array_equal(crawl.poses, all_poses(crawl.scene.reachable).astype(np.float32))
    assert state_key(*crawl.poses[state(2, 315, 30)]) == "-0.75|0.75|315|30"


def test_move_ahead_successors_by_hand(crawl):
    # Worked out on paper from the L of three cells (diagonals need a reachable side cell).
    expected = {(0, 45): 2, (0, 90): 1, (1, 0): 2, (1, 270): 0, (2, 180): 1, (2, 225): 0}
    assert crawl.succ.shape == (48, 5) and crawl.succ.dtype == np.int32
    for c in range(3):
        for rot in range(0, 360, 45):
            for hor in (0, 30):
                t = expected.get((c, rot))
                want = -1 if t is None else state(t, rot, hor)
                assert crawl.succ[state(c, rot, hor), MOVE_AHEAD] == want, (c, rot, hor)


def test_rotations_and_looks(crawl):
    s = state(1, 0, 0)
    assert crawl.succ[s, ROTATE_LEFT] == state(1, 315, 0)
    assert crawl.succ[s, ROTATE_RIGHT] == state(1, 45, 0)
    assert crawl.succ[s, LOOK_UP] == -1 and crawl.succ[s, LOOK_DOWN] == state(1, 0, 30)
    t = state(1, 0, 30)
    assert crawl.succ[t, LOOK_UP] == s and crawl.succ[t, LOOK_DOWN] == -1


def test_moveahead_graph_equals_grid_rule_and_offline_graph(crawl):
    # The stand-in's physics is architecture.md's rule, so the real-MoveAhead crawl, the grid-rule crawl and
    # offline.graph over the kept cells must all agree.
    ctl = StandInController(tiny_scene())
    grid = crawl_scene(ctl, "FloorPlan1", moves="grid")
    assert ctl.calls["MoveAhead"] == 0
    np.testing.assert_array_equal(grid.succ, crawl.succ)
    np.testing.assert_array_equal(build_state_space(crawl.scene.reachable).succ, crawl.succ)
    space = StateSpace([state_key(*p) for p in crawl.poses.tolist()], crawl.poses, crawl.succ)
    assert len(node_link(space)["links"]) == int((crawl.succ >= 0).sum())


def test_simulator_calls():
    ctl = StandInController(tiny_scene())
    crawl_scene(ctl, "FloorPlan1")
    # 4 cells x 16 poses teleported; one MoveAhead per cell and rotation (both horizons share it).
    assert ctl.calls == {"GetReachablePositions": 1, "TeleportFull": 64, "MoveAhead": 32}


def test_television_visibility_by_hand(crawl):
    # TV at camera height: visible when its bearing is within 45 deg of the heading (horizon 0) or within
    # atan(cos 30 deg) = 40.9 deg (horizon 30), and within 1.5 m. Bearings: c0 9.1, c1 -2.3, c2 -2.9 deg.
    assert visible_states(crawl, TV) == {
        (0, 0, 0), (0, 0, 30), (0, 45, 0), (0, 45, 30),
        (1, 0, 0), (1, 0, 30), (1, 315, 0),  # 315: 42.7 deg off axis, inside at horizon 0 only
        (2, 0, 0), (2, 0, 30), (2, 315, 0),
    }


def test_low_pot_needs_looking_down(crawl):
    # 1.1 m below the camera and 1.0 m behind c0: 47.7 deg down, 1.487 m away; from c1 it is 1.507 m (too far).
    assert visible_states(crawl, POT) == {(0, 135, 30), (0, 180, 30), (0, 225, 30)}


def test_closed_receptacle_hides_contents_and_distance_limit(crawl):
    assert visible_states(crawl, BOWL) == set()
    assert visible_states(crawl, SINK) == set()
    opened = crawl_scene(StandInController(tiny_scene(fridge_open=True)), "FloorPlan1")
    assert (1, 90, 0) in visible_states(opened, BOWL)  # 0.555 m straight ahead of c1 facing +x


def test_cell_whose_teleport_fails_is_dropped():
    class Blocked(StandInController):
        def _do_TeleportFull(self, position=None, **kw):
            if position is not None and np.allclose([position["x"], position["z"]], C1):
                return self._event("TeleportFull", False, error="collided")
            return super()._do_TeleportFull(position=position, **kw)

    crawl = crawl_scene(Blocked(tiny_scene()), "FloorPlan1")
    assert any("TeleportFull" in n and "collided" in n for n in crawl.notes)
    # The stand-in's floor under c1 still lets the body pass the corner, so the real MoveAhead joins c2 and c0.
    np.testing.assert_allclose(crawl.scene.reachable, [C0, C2])
    assert crawl.succ[state(1, 225, 0), MOVE_AHEAD] == state(0, 225, 0)
    assert crawl.succ[state(0, 45, 30), MOVE_AHEAD] == state(1, 45, 30)
    # The grid rule counts only kept cells as side cells: c0 -> c2 then cuts a corner, and c2 stands alone.
    grid = crawl_scene(Blocked(tiny_scene()), "FloorPlan1", moves="grid")
    np.testing.assert_allclose(grid.scene.reachable, [C2])
    assert (grid.succ[:, MOVE_AHEAD] == -1).all()


def test_start_cell_decides_what_is_reachable():
    # Starting on the island, the rest of the L is out of reach instead.
    crawl = crawl_scene(StandInController(tiny_scene(), start=(*ISLAND, 0.0)), "FloorPlan1")
    np.testing.assert_allclose(crawl.scene.reachable, [ISLAND])
    np.testing.assert_allclose(crawl.dropped_cells, [C0, C1, C2])


def test_controller_settings_are_checked():
    with pytest.raises(ValueError, match="visibilityDistance=1.0"):
        crawl_scene(StandInController(tiny_scene(), visibilityDistance=1.0), "FloorPlan1")
    with pytest.raises(ValueError, match="gridSize=0.5"):
        crawl_scene(StandInController(tiny_scene(), gridSize=0.5), "FloorPlan1")
    with pytest.raises(ValueError, match="moves must be one of"):
        crawl_scene(StandInController(tiny_scene()), "FloorPlan1", moves="teleport")


def test_room_type_from_name_or_argument():
    sc = tiny_scene()
    sc.name = "MyHouse"
    with pytest.raises(ValueError, match="room_type="):
        crawl_scene(StandInController(sc), "MyHouse")
    assert crawl_scene(StandInController(sc), "MyHouse", room_type="bedroom").scene.room_type == "bedroom"


def test_unknown_scene_is_refused():
    with pytest.raises(ValueError, match="FloorPlan2"):
        crawl_scene(StandInController(tiny_scene()), "FloorPlan2")


def test_heading_table_matches_offline_keys():
    for rot, (di, dj) in HEADING_STEP.items():
        assert move_delta(rot) == pytest.approx((di * 0.25, dj * 0.25))


def test_grid_move_targets_respects_usable_mask():
    ij = np.array([[0, 0], [1, 0], [1, 1]])
    t = grid_move_targets(ij)
    assert t[0, 1] == 2  # 45 deg from (0,0) to (1,1) past the side cell (1,0)
    t = grid_move_targets(ij, usable=np.array([True, False, True]))
    assert t[0, 1] == -1 and t[0, 2] == -1  # the side and the east cell are no longer usable


def test_objects_from_metadata_errors_name_the_entry():
    with pytest.raises(ValueError, match=r"objects\[1\]"):
        objects_from_metadata([
            {"objectId": "A|1", "objectType": "A",
             "axisAlignedBoundingBox": {"center": {"x": 0, "y": 0, "z": 0}, "size": {"x": 1, "y": 1, "z": 1}}},
            {"objectId": "B|1", "objectType": "B"},
        ])


def test_standin_refuses_incomplete_teleport_full():
    ctl = StandInController(tiny_scene())
    with pytest.raises(ValueError, match="standing"):
        ctl.step(action="TeleportFull", position={"x": -1.0, "y": AGENT_Y, "z": 0.5}, rotation={"y": 0}, horizon=0)


def test_make_controller_without_ai2thor_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ai2thor", None)
    monkeypatch.setitem(sys.modules, "ai2thor.controller", None)
    with pytest.raises(ModuleNotFoundError, match=r"mtnav\[live\]"):
        make_controller()
    assert RECOMMENDED_CONTROLLER_KWARGS["snapToGrid"] is False
    assert RECOMMENDED_CONTROLLER_KWARGS["visibilityDistance"] == 1.5


def test_extractor_without_extract_method_is_refused():
    with pytest.raises(TypeError, match="extract\\(frames, events\\)"):
        crawl_scene(StandInController(tiny_scene()), "FloorPlan1", extractor=lambda frames: frames)
