"""Perception on real iTHOR layouts (procthor's metadata) with the shared reachable grids: sensible figures."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.constants import TARGET_CLASSES
from mtnav.offline.keys import all_poses
from mtnav.perception import FeatureTables, NoiseModel, perceive, rgb_frame
from mtnav.perception.vocabulary import FLOOR, N_DEPTH_BINS, WALL

thor = pytest.importorskip("mtnav.world.thor")


@pytest.fixture(scope="module")
def kitchen(shared_thor):
    grids = thor.load_reachable_json(shared_thor / "reachable" / "ithor.json")
    scene = thor.load_thor_scene("FloorPlan1", grids)
    poses = all_poses(scene.reachable)
    return scene, poses, perceive(scene, poses, NoiseModel(), seed=0)


def test_real_kitchen_is_seen_sensibly(kitchen):
    scene, poses, p = kitchen
    n_s, n_o = len(poses), len(scene.objects)
    assert p.visible.shape == (n_s, n_o) and p.view_codes.shape == (n_s, 49)
    assert p.det_offsets.shape == (n_s + 1,) and p.det_offsets[-1] == len(p.det_label)
    types = np.array([o.object_type for o in scene.objects])
    target = np.isin(types, TARGET_CLASSES)
    # most objects, and nearly all targets, are visible from somewhere; a state sees a few objects
    assert p.visible.any(0).mean() > 0.7
    assert p.visible[:, target].any(0).mean() > 0.85
    assert 1.0 < p.visible.sum(1).mean() < 8.0
    assert 0.3 < p.visible[:, target].any(1).mean() < 0.9
    # what is shut in a closed fridge / drawer / cabinet is never seen nor detected
    by_id = {o.object_id: o for o in scene.objects}
    shut = np.array([o.parent in by_id and by_id[o.parent].openable and not by_id[o.parent].is_open
                     for o in scene.objects])
    assert shut.any() and not p.visible[:, shut].any()
    assert not np.isin(p.det_instance, np.nonzero(shut)[0]).any()
    # looking down sees the floor more than looking ahead
    floor = (p.view_codes // N_DEPTH_BINS) == FLOOR
    assert floor[poses[:, 3] == 30].mean() > floor[poses[:, 3] == 0].mean() + 0.1
    assert ((p.view_codes // N_DEPTH_BINS) == WALL).any()
    # every detection is a target class in the frame, and true ones are objects of their label's class
    assert ((p.det_box >= 0) & (p.det_box <= 300)).all()
    true = p.det_instance >= 0
    assert (types[p.det_instance[true]] == np.array(TARGET_CLASSES)[p.det_label[true] - 1]).all()
    assert 0.0 < (p.det_score > 0.4).mean() < 1.0


def test_real_kitchen_features_and_frame(kitchen):
    scene, poses, p = kitchen
    tables = FeatureTables.create(0, NoiseModel())
    img = tables.expand_resnet(p.view_codes[:32], np.arange(32))
    assert img.shape == (32, 512, 7, 7) and np.isfinite(img).all()
    s = int(np.argmax(np.diff(p.det_offsets)))  # the state with the most detections
    a, b = p.det_offsets[s], p.det_offsets[s + 1]
    m = tables.object_matrix(p.det_offsets[s:s + 2] - a, p.det_label[a:b], p.det_score[a:b], p.det_box[a:b],
                             p.det_instance[a:b], [s])
    assert np.count_nonzero(m[0, :, -1]) == len(set(p.det_label[a:b].tolist()))
    frame = rgb_frame(scene, poses[s], size=32)
    assert frame.shape == (32, 32, 3) and frame.dtype == np.uint8 and frame.std() > 5
