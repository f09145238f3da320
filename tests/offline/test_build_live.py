"""``--source live`` end to end against the stand-in controller (the Unity simulator is not available here)."""

from __future__ import annotations

import numpy as np

from mtnav.offline.build import BuildOptions
from mtnav.offline.build_live import build_live
from mtnav.offline.check import check_dataset
from mtnav.offline.reader import OfflineDataset
from mtnav.perception.extractors import GroundTruthDetector, LiveFeatureExtractor
from mtnav.perception.resnet18 import ResNet18, ResNet18Extractor
from mtnav.testing.standin_controller import StandInController

import pytest
from test_live_crawl import tiny_scene  # a 3-cell kitchen whose visibility the live tests work out by hand

pytestmark = pytest.mark.data


def test_live_build_writes_the_fields_dense_layout(tmp_path):
    scene = tiny_scene()
    ctl = StandInController(scene, renderInstanceSegmentation=True)
    extractor = LiveFeatureExtractor(resnet=ResNet18Extractor(ResNet18()), detr=GroundTruthDetector(seed=1))
    opts = BuildOptions(source="live", scenes=[scene.name], episodes_per_scene=0)
    report = build_live(tmp_path, opts, [scene.name], progress=False, controller=ctl, extractor=extractor)
    assert report.built == [scene.name] and report.states == 48  # 3 reachable cells x 8 rotations x 2 horizons
    folder = tmp_path / scene.name
    assert (folder / "resnet18_featuremap.hdf5").is_file() and (folder / "detr_features_22cls.hdf5").is_file()
    assert not (folder / "features.h5").exists()
    assert [p for p in check_dataset(tmp_path) if p.severity == "error"] == []
    data = OfflineDataset(tmp_path).open_scene(scene.name)
    assert data.resnet(np.arange(3)).shape == (3, 512, 7, 7)
    # Every DETR row the ground-truth detector wrote is an object the simulator flagged visible in that state.
    assert sum(len(data.detr(s)) for s in range(data.num_states)) > 0
    for s in range(data.num_states):
        rows = data.detr(s)
        seen = {data.object_class[i] for i in np.flatnonzero(data.object_visible[s])}
        assert {int(r[257]) - 1 for r in rows} <= seen
