"""Visibility, occlusion, detections and the 7×7 view on small hand-built scenes with hand-worked numbers.

The camera stands at (0, 0) at y = 1.576 (the default agent's camera height over the iTHOR body y).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtnav.constants import CLASS_INDEX
from mtnav.perception.camera import CAMERA_Y_ITHOR
from mtnav.perception.noise import NoiseModel
from mtnav.perception.perceive import perceive
from mtnav.perception.vocabulary import CEILING, FLOOR, N_DEPTH_BINS, WALL, surface_class
from mtnav.world.scene import Scene, SceneObject

H = CAMERA_Y_ITHOR
EXACT = NoiseModel(miss_base=0.0, miss_slope=0.0, score_noise=0.0, box_jitter=0.0, box_jitter_px=0.0,
                   false_positive_rate=0.0)


def obj(object_id: str, center, size, **kw) -> SceneObject:
    return SceneObject(object_id=object_id, object_type=object_id.split("|")[0], center=tuple(center),
                       size=tuple(size), **kw)


def scene(objects: list[SceneObject], x=(-1.5, 1.5), z=(-1.5, 3.0)) -> Scene:
    """A room whose reachable cells are a 0.25 m grid minus the cells an object stands on (agent radius 0.2)."""
    xs = np.arange(x[0], x[1] + 1e-9, 0.25)
    zs = np.arange(z[0], z[1] + 1e-9, 0.25)
    cells = np.array([(a, b) for a in xs for b in zs])
    free = np.ones(len(cells), dtype=bool)
    for o in objects:
        if o.lo[1] > 1.8:
            continue
        free &= ~((cells[:, 0] > o.lo[0] - 0.2) & (cells[:, 0] < o.hi[0] + 0.2)
                  & (cells[:, 1] > o.lo[2] - 0.2) & (cells[:, 1] < o.hi[2] + 0.2))
    assert free[np.all(np.isclose(cells, 0.0), axis=1)].all(), "the test camera cell must stay reachable"
    return Scene(name="Hand", room_type="kitchen", floor=(-5.0, -5.0, 5.0, 5.0), objects=objects,
                 reachable=cells[free], source="procedural")


def seen(objects, poses, noise=EXACT, seed=0, **kw):
    return perceive(scene(objects, **kw), np.asarray(poses, dtype=float), noise, seed)


def detections_of(p, state: int) -> list[tuple[int, int]]:
    a, b = p.det_offsets[state], p.det_offsets[state + 1]
    return sorted(zip(p.det_instance[a:b].tolist(), p.det_label[a:b].tolist()))


# A 10 cm apple at 1 m ahead and 0.376 m below the camera: 20.6° below the axis, 1.068 m away.
APPLE = obj("Apple|ahead", (0.0, 1.2, 1.0), (0.1, 0.1, 0.1))


def test_ahead_visible_behind_and_beside_not():
    p = seen([APPLE], [[0, 0, 0, 0], [0, 0, 180, 0], [0, 0, 90, 0], [0, 0, 30, 0], [0, 0, 60, 0]])
    # ahead: visible; behind (180): no; 90° to the side: no; turned 30° away it is 30° off-axis (in the 45°
    # half-frame), turned 60° away it is out.
    assert p.visible[:, 0].tolist() == [True, False, False, True, False]


def test_field_of_view_edge():
    # at 1 m ahead, 0.7 m to the side is 35° (in), 1.2 m is 50.2° (out)
    inside = obj("Apple|in", (0.7, 1.2, 1.0), (0.1, 0.1, 0.1))
    outside = obj("Mug|out", (-1.2, 1.2, 1.0), (0.1, 0.1, 0.1))
    p = seen([inside, outside], [[0, 0, 0, 0]])
    assert p.visible[0].tolist() == [True, False]


def test_beyond_success_distance_detectable_not_visible():
    far = obj("Bowl|far", (0.0, 1.2, 2.5), (0.1, 0.1, 0.1))  # 2.53 m away
    p = seen([far], [[0, 0, 0, 0]])
    assert not p.visible[0, 0]
    assert detections_of(p, 0) == [(0, CLASS_INDEX["Bowl"] + 1)]


def test_hidden_behind_a_box():
    far = obj("Bowl|far", (0.0, 1.2, 2.5), (0.1, 0.1, 0.1))
    screen = obj("Cabinet|screen", (0.0, 1.25, 1.45), (1.0, 2.5, 0.1))
    p = seen([far, screen], [[0, 0, 0, 0]])
    assert not p.visible[0, 0]
    assert detections_of(p, 0) == []  # not even detectable


def test_inside_a_closed_fridge_not_visible_open_visible():
    def fridge(is_open: bool):
        return [obj("Fridge|f", (0.0, 0.9, 1.3), (0.8, 1.8, 0.7), openable=True, is_open=is_open, receptacle=True),
                obj("Apple|in", (0.0, 1.2, 1.2), (0.1, 0.1, 0.1), parent="Fridge|f", pickupable=True)]
    closed = seen(fridge(False), [[0, 0, 0, 0]])
    opened = seen(fridge(True), [[0, 0, 0, 0]])
    assert closed.visible[0].tolist() == [True, False]  # the fridge itself is seen, its contents are not
    assert opened.visible[0].tolist() == [True, True]  # its box holds the apple, so it does not hide it
    assert [i for i, _ in detections_of(closed, 0)] == [0]


def test_on_a_shelf_inside_the_shelving_units_box():
    unit = obj("ShelvingUnit|s", (0.0, 0.9, 1.2), (0.8, 1.8, 0.4), receptacle=True)
    apple = obj("Apple|shelf", (0.0, 1.0, 1.1), (0.1, 0.1, 0.1))  # no parent given: containment alone
    p = seen([unit, apple], [[0, 0, 0, 0]])
    assert p.visible[0].tolist() == [True, True]


def test_own_receptacle_never_hides_an_object():
    # A bin (receptacle) whose box the sight line to the object crosses: camera (0, 1.576, 0) to (0, 0.5, 0.85)
    # enters y = 0.9 at z = 0.676 / 1.076 * 0.85 = 0.534, inside the bin's z range 0.4..0.8. The object (at
    # z 0.82..0.88) is outside the bin's box, so only the receptacle relation can exempt it.
    # 51.7° below the horizon (hor 30: 21.7° below the axis) and 1.371 m away.
    def layout(parent):
        return [obj("GarbageCan|bin", (0.0, 0.45, 0.6), (1.0, 0.9, 0.4), receptacle=True),
                obj("CellPhone|p", (0.0, 0.5, 0.85), (0.06, 0.06, 0.06), parent=parent)]
    assert seen(layout("GarbageCan|bin"), [[0, 0, 0, 30]]).visible[0].tolist() == [True, True]
    assert seen(layout(None), [[0, 0, 0, 30]]).visible[0].tolist() == [True, False]


def test_looking_down_sees_a_low_object_that_looking_ahead_misses():
    # Box centre 0.3 m high, 0.7 m ahead: atan((1.576 - 0.3) / 0.7) = 61.3° below the horizon, outside the 45°
    # half-frame at horizon 0 and 31.3° below the axis at horizon 30; distance sqrt(0.7² + 1.276²) = 1.455 m.
    angle = math.degrees(math.atan((H - 0.3) / 0.7))
    assert 45 < angle < 75 and math.hypot(0.7, H - 0.3) < 1.5
    low = obj("GarbageCan|low", (0.0, 0.3, 0.7), (0.1, 0.1, 0.1))
    p = seen([low], [[0, 0, 0, 0], [0, 0, 0, 30]])
    assert p.visible[:, 0].tolist() == [False, True]


def test_walls_hide_what_is_outside_the_room():
    # Reachable cells only at x <= 0: the room ends about 0.25 m beyond them. A bowl 1.2 m away at x = 1.2
    # (1.26 m from the camera, straight ahead when facing +x) is outside it; when the room reaches it, it is seen.
    bowl = obj("Bowl|b", (1.2, 1.2, 0.0), (0.1, 0.1, 0.1))
    p = seen([bowl], [[0, 0, 90, 0]], x=(-1.5, 0.0))
    assert not p.visible[0, 0] and detections_of(p, 0) == []
    assert p.view_codes[0, 24] == WALL * N_DEPTH_BINS + 0  # the centre ray meets the wall within 0.75 m
    q = seen([bowl], [[0, 0, 90, 0]], x=(-1.5, 3.0))
    assert q.visible[0, 0] and detections_of(q, 0) == [(0, CLASS_INDEX["Bowl"] + 1)]


def test_detection_box_score_and_label_by_hand():
    # A 0.2 m cube centred on the optical axis 1.1 m ahead: its near face (z = 1.0) spans 150 ± 150 * 0.1 / 1.0.
    cube = obj("Microwave|m", (0.0, H, 1.1), (0.2, 0.2, 0.2))
    p = seen([cube], [[0, 0, 0, 0]])
    assert p.det_offsets.tolist() == [0, 1]
    np.testing.assert_allclose(p.det_box[0], [135, 135, 165, 165], atol=1e-3)
    # difficulty h = 1.1 / 3 + 900 / (900 + 900); score = 0.95 - 0.25 h
    h = 1.1 / 3 + 0.5
    assert p.det_score[0] == pytest.approx(0.95 - 0.25 * h, abs=1e-6)
    assert p.det_label[0] == CLASS_INDEX["Microwave"] + 1 and p.det_instance[0] == 0
    assert p.det_box.dtype == np.float32 and p.det_label.dtype == np.uint8 and p.det_instance.dtype == np.int32


def test_scores_fall_with_distance():
    near = obj("Bowl|near", (-0.3, 1.2, 1.0), (0.15, 0.15, 0.15))
    far = obj("Pot|far", (0.3, 1.2, 2.6), (0.15, 0.15, 0.15))
    p = seen([near, far], [[0, 0, 0, 0]])
    by_inst = dict(zip(p.det_instance.tolist(), p.det_score.tolist()))
    assert by_inst[0] > by_inst[1] + 0.1


def test_misses_and_false_positives_follow_the_noise_model():
    objects = [APPLE]
    poses = [[0, 0, r, h] for r in (0, 45, 315) for h in (0, 30)]
    always_miss = NoiseModel(miss_base=1.0, miss_max=1.0, false_positive_rate=0.0)
    assert len(seen(objects, poses, always_miss).det_label) == 0
    every_fp = NoiseModel(miss_base=1.0, miss_max=1.0, false_positive_rate=1.0)
    p = seen(objects, poses, every_fp)
    assert np.diff(p.det_offsets).tolist() == [1] * len(poses)
    assert (p.det_instance == -1).all() and ((p.det_label >= 1) & (p.det_label <= 22)).all()
    assert ((p.det_box >= 0) & (p.det_box <= 300)).all()
    assert (p.det_box[:, 2] > p.det_box[:, 0]).all() and (p.det_box[:, 3] > p.det_box[:, 1]).all()
    assert ((p.det_score > 0) & (p.det_score <= 0.5)).all()


def test_deterministic_per_seed_and_independent_of_the_other_states():
    objects = [APPLE, obj("Bowl|b", (0.4, 1.0, 1.6), (0.2, 0.1, 0.2)), obj("Pot|p", (-0.5, 1.1, 2.2), (0.3, 0.2, 0.3))]
    poses = np.array([[x, z, r, h] for x in (0.0, -0.5) for z in (0.0, -0.5) for r in (0, 45, 315) for h in (0, 30)])
    noisy = NoiseModel(false_positive_rate=0.3)
    a = seen(objects, poses, noisy, seed=1)
    b = seen(objects, poses, noisy, seed=1)
    c = seen(objects, poses, noisy, seed=2)
    for f in ("visible", "view_codes", "det_offsets", "det_label", "det_score", "det_box", "det_instance"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert len(a.det_score) > 5
    assert len(a.det_score) != len(c.det_score) or not np.array_equal(a.det_score, c.det_score)
    np.testing.assert_array_equal(a.visible, c.visible)  # the seed moves noise, not geometry
    # A state perceived alone gets exactly the detections it got among the others.
    k = 7
    alone = perceive(scene(objects), poses[k:k + 1], noisy, 1)
    lo, hi = a.det_offsets[k], a.det_offsets[k + 1]
    np.testing.assert_array_equal(alone.det_score, a.det_score[lo:hi])
    np.testing.assert_array_equal(alone.det_box, a.det_box[lo:hi])


def test_view_codes_by_hand():
    # A cabinet front 2 m ahead across the whole view; the ceiling is at 2.6 m, the floor at 0.
    front = obj("Cabinet|wall", (0.0, 1.25, 2.1), (4.0, 2.5, 0.2))
    p = seen([front], [[0, 0, 0, 0], [0, 0, 180, 0]], z=(-1.5, 1.75))
    codes = p.view_codes
    assert codes.shape == (2, 49) and codes.dtype == np.uint16
    # centre cell (row 3, col 3): the cabinet at 2.0 m -> depth bin 2 (1.5..2.25)
    assert codes[0, 24] == surface_class("Cabinet") * N_DEPTH_BINS + 2
    # bottom-centre cell (row 6): ray slope (150 - 278.57) / 150 = -0.857 meets the floor 1.576 / 0.857 = 1.84 m
    # ahead (before the cabinet), at sqrt(1.84² + 1.576²) = 2.42 m -> bin 3
    slope = (150 - 6.5 * 300 / 7) / 150
    run = H / -slope
    assert run < 2.0
    assert codes[0, 45] == FLOOR * N_DEPTH_BINS + int(math.hypot(run, H) // 0.75)
    # top-centre cell (row 0): meets the ceiling (2.6 - 1.576) / 0.857 = 1.19 m ahead, 1.57 m away -> bin 2
    run_up = (2.6 - H) / -slope
    assert codes[0, 3] == CEILING * N_DEPTH_BINS + int(math.hypot(run_up, 2.6 - H) // 0.75)
    # facing -z: the room ends about 0.25 m beyond the last cells at z = -1.5 -> a wall at ~1.75 m, bin 2
    assert codes[1, 24] == WALL * N_DEPTH_BINS + 2


def test_bad_poses_are_refused_with_the_scene_named():
    with pytest.raises(ValueError, match="Hand.*poses must be"):
        perceive(scene([APPLE]), np.zeros((3, 3)), EXACT, 0)
    with pytest.raises(ValueError, match="NaN"):
        perceive(scene([APPLE]), np.array([[0, 0, np.nan, 0]]), EXACT, 0)


def test_the_simulator_s_capsule_counts_an_object_whose_box_is_near_the_agent_s_axis():
    """An apple 1.45 m ahead on a 0.9 m table: 1.60 m from the camera in 3-D (beyond the earlier sphere) but its
    box (z 1.40-1.50) is 1.40 m from the agent's vertical axis, inside GetAllVisibleSimObjPhysics' capsule."""
    near = obj("Apple|near", (0.0, 0.9, 1.45), (0.1, 0.1, 0.1))
    far = obj("Apple|far", (0.5, 0.9, 1.65), (0.1, 0.1, 0.1))  # 1.64 m from the axis: out by either rule
    s = scene([near, far])
    pose = np.array([[0, 0, 0, 0]], dtype=float)
    capsule = perceive(s, pose, EXACT, 0)
    sphere = perceive(s, pose, EXACT, 0, visibility="sphere")
    assert capsule.visible[0].tolist() == [True, False]
    assert sphere.visible[0].tolist() == [False, False]
    with pytest.raises(ValueError, match="visibility rule 'cube'; choose one of capsule, sphere"):
        perceive(s, pose, EXACT, 0, visibility="cube")


def test_capsule_reach_by_hand():
    """Box-to-axis distance = sqrt(top-down gap² + vertical gap²), the axis running from 0.201 m (the collider's
    lower sphere centre, body 0.901 - 0.7) to 3.101 m (its upper one, 1.601, raised by 1.5)."""
    from types import SimpleNamespace

    from mtnav.perception.visibility import capsule_span, in_capsule

    boxes = [  # (lo, hi)
        ((1.4, 0.0, -0.1), (1.6, 0.5, 0.1)),  # 1.4 m away beside the body: in
        ((1.6, 0.0, -0.1), (1.8, 0.5, 0.1)),  # 1.6 m: out
        ((1.2, -1.0, -0.1), (1.3, -0.5, 0.1)),  # 1.2 m away, 0.701 m below the axis: 1.39 m, in
        ((1.2, -1.5, -0.1), (1.3, -1.0, 0.1)),  # 1.2 m away, 1.201 m below: 1.70 m, out
        ((-0.1, 3.5, -0.1), (0.1, 4.0, 0.1)),  # straight above, 0.399 m over the axis' top: in
        ((1.0, 0.0, 1.0), (1.2, 0.5, 1.2)),  # diagonal: sqrt(2) = 1.41 m: in
    ]
    geom = SimpleNamespace(obj_lo=np.array([b[0] for b in boxes]), obj_hi=np.array([b[1] for b in boxes]),
                           camera_y=H)
    bottom, top = capsule_span(geom)
    assert bottom == pytest.approx(0.201, abs=1e-3) and top == pytest.approx(3.101, abs=1e-3)
    assert in_capsule(geom, np.array([[0.0, 0.0]]))[0].tolist() == [True, False, True, False, True, True]
