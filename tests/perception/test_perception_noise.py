"""The noise model as a manifest entry, the view vocabulary, and the stable hashes behind all randomness."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mtnav.perception.hashing import mix, mix_int, normal, pose_keys, stable_seed, uniform
from mtnav.perception.noise import NoiseModel
from mtnav.perception.vocabulary import (
    CEILING, FLOOR, N_CODES, N_DEPTH_BINS, OTHER, SURFACE_CLASSES, WALL, depth_bin, surface_class, view_code,
)


def test_noise_model_round_trips_through_json():
    m = NoiseModel(miss_base=0.1, image_noise=0.5, false_positive_rate=0.2)
    d = json.loads(json.dumps(m.to_dict()))
    assert NoiseModel.from_dict(d) == m
    assert set(d) == {f for f in NoiseModel.__dataclass_fields__}


def test_noise_model_refuses_unknown_and_missing_keys():
    d = NoiseModel().to_dict()
    with pytest.raises(ValueError, match=r"manifest\.json: unknown noise parameter\(s\) \['miss_rate'\]"):
        NoiseModel.from_dict({**d, "miss_rate": 0.1}, where="manifest.json")
    del d["score_noise"]
    with pytest.raises(ValueError, match="missing noise parameter.*score_noise"):
        NoiseModel.from_dict(d)
    assert NoiseModel.from_dict({"score_noise": 0.2}, partial=True) == NoiseModel(score_noise=0.2)


def test_noise_model_refuses_bad_values_naming_them():
    with pytest.raises(ValueError, match="miss_base must be a finite number >= 0"):
        NoiseModel(miss_base=-0.1)
    with pytest.raises(ValueError, match="false_positive_rate is a probability"):
        NoiseModel(false_positive_rate=1.5)
    with pytest.raises(ValueError, match="x.json: image_noise must be a number"):
        NoiseModel.from_dict({**NoiseModel().to_dict(), "image_noise": "big"}, where="x.json")
    with pytest.raises(ValueError, match="score_min"):
        NoiseModel(score_min=0.9, score_max=0.8)


def test_difficulty_grows_with_distance_and_shrinks_with_size():
    m = NoiseModel(distance_ref=3.0, area_ref=900.0)
    assert m.difficulty(3.0, 900.0) == pytest.approx(1.0 + 0.5)
    assert m.difficulty(6.0, 900.0) > m.difficulty(3.0, 900.0) > m.difficulty(3.0, 8100.0)


def test_vocabulary_codes_and_depth_bins():
    assert SURFACE_CLASSES[:4] == ("void", "floor", "wall", "ceiling")
    assert surface_class("Floor") == FLOOR and surface_class("NoSuchAsset") == OTHER
    assert surface_class("Fridge") == SURFACE_CLASSES.index("Fridge")
    assert depth_bin(np.array([0.0, 0.74, 0.75, 1.49, 1.5, 5.25, 30.0])).tolist() == [0, 0, 1, 1, 2, 7, 7]
    codes = view_code(np.array([WALL, CEILING]), np.array([1.6, 0.1]))
    assert codes.dtype == np.uint16 and codes.tolist() == [WALL * N_DEPTH_BINS + 2, CEILING * N_DEPTH_BINS]
    s, b = codes // N_DEPTH_BINS, codes % N_DEPTH_BINS  # the code's two parts
    assert s.tolist() == [WALL, CEILING] and b.tolist() == [2, 0]
    assert N_CODES == 160 * 8 and len(SURFACE_CLASSES) < 160


def test_hashes_are_stable_and_well_spread():
    # fixed values: a change here would silently change every dataset built before it
    assert stable_seed(0, "FloorPlan1") == 9205595818771933561 == stable_seed("0", "FloorPlan1")
    assert mix_int(5, -3) == 16562776166905251278
    assert stable_seed(0, "FloorPlan1") != stable_seed(1, "FloorPlan1")
    assert int(mix(np.int64(5), np.array([-3]))[0]) == mix_int(5, -3)
    u = uniform(7, np.arange(200_000))
    assert 0.0 <= u.min() and u.max() < 1.0 and abs(u.mean() - 0.5) < 0.005
    n = normal(7, np.arange(200_000))
    assert abs(n.mean()) < 0.01 and abs(n.std() - 1.0) < 0.01
    k = pose_keys(np.array([[0.25, -1.0, 90, 30], [0.25, -1.0, 450, 30], [0.25, -1.0, 90, 0]]))
    assert k[0] == k[1] != k[2]  # 450° is 90°
