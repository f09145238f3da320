"""FeatureTables: shapes, determinism, the DETR row layout, the object matrix, and the HDF5 file."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from mtnav.perception.features import FP_CLASS_WEIGHT, N_INSTANCE, FeatureTables, scene_salt
from mtnav.perception.noise import NoiseModel
from mtnav.perception.vocabulary import N_CODES, N_DEPTH_BINS, surface_class


@pytest.fixture(scope="module")
def tables() -> FeatureTables:
    return FeatureTables.create(7, NoiseModel())


@pytest.fixture(scope="module")
def quiet() -> FeatureTables:
    return FeatureTables.create(7, NoiseModel(image_noise=0.0, appearance_noise=0.0))


CODES = np.random.default_rng(0).integers(0, N_CODES, (6, 49)).astype(np.uint16)


def test_resnet_shape_dtype_and_one_equals_the_batch_row(tables):
    x = tables.expand_resnet(CODES, np.arange(6))
    assert x.shape == (6, 512, 7, 7) and x.dtype == np.float32 and (x >= 0).all()
    for k in (0, 4):
        np.testing.assert_array_equal(tables.expand_resnet(CODES[k:k + 1], [k])[0], x[k])
    # cell (row 2, col 5) is view cell 2 * 7 + 5 of the codes
    quiet = FeatureTables.create(7, NoiseModel(image_noise=0.0))
    np.testing.assert_array_equal(quiet.expand_resnet(CODES, np.arange(6))[3, :, 2, 5],
                                  quiet.class_table[CODES[3, 19]])


def test_resnet_noise_is_per_state_and_per_seed(tables):
    same = np.tile(CODES[:1], (2, 1))
    a, b = tables.expand_resnet(same, [10, 11])
    assert not np.allclose(a, b)  # other state: other noise
    np.testing.assert_array_equal(tables.expand_resnet(same[:1], [10])[0], a)
    assert not np.allclose(tables.expand_resnet(same[:1], [10], salt=scene_salt("FloorPlan2"))[0], a)
    other = FeatureTables.create(8, NoiseModel())
    assert not np.allclose(other.class_table, tables.class_table)
    np.testing.assert_array_equal(FeatureTables.create(7, NoiseModel()).class_table, tables.class_table)


def test_resnet_is_one_gather_of_noisy_variants_of_the_class_row(tables):
    from mtnav.perception.features import N_IMAGE_VARIANTS, N_VARIANT_PATTERNS
    from mtnav.perception.hashing import mix_int

    x = tables.expand_resnet(CODES[2:3], [9], salt=5)[0]
    pattern = tables.variant_patterns[mix_int(5, 9) % N_VARIANT_PATTERNS]
    for cell in (0, 19, 48):
        code = int(CODES[2, cell])
        sd = tables.noise.image_noise
        gain = np.exp(sd * tables.image_bank[tables.variant_rows[code, pattern[cell]]] - sd * sd / 2)
        np.testing.assert_allclose(x[:, cell // 7, cell % 7], tables.class_table[code] * gain, rtol=1e-5)
    # the cells of one state take several variants, and the noise is a gain of mean 1 over the variants
    assert len(set(pattern.tolist())) > N_IMAGE_VARIANTS // 2
    code = int(CODES[0, 0])
    rows = tables.class_table[code] > 0
    variants = np.stack([tables.expand_resnet(np.full((1, 49), code, np.uint16), [s])[0].reshape(512, 49)
                         for s in range(40)], axis=0)
    ratio = variants[:, rows, :] / tables.class_table[code][rows][None, :, None]
    assert abs(ratio.mean() - 1) < 0.05 and ratio.std() > 0.5 * tables.noise.image_noise
    # the map is the gather's cell-major view: no C-ordered copy was made
    assert not x.flags.c_contiguous and x.base is not None


def test_resnet_takes_a_salt_per_state_equal_to_per_scene_calls(tables):
    salts = np.array([scene_salt("FloorPlan1"), scene_salt("FloorPlan2")] * 3)
    ids = np.array([4, 4, 7, 8, 100, 3])
    batch = tables.expand_resnet(CODES, ids, salt=salts)
    for k in range(6):
        np.testing.assert_array_equal(batch[k], tables.expand_resnet(CODES[k:k + 1], ids[k:k + 1],
                                                                     salt=int(salts[k]))[0])
        np.testing.assert_array_equal(batch[k], tables.expand_resnet(CODES[k:k + 1], (int(ids[k]),),
                                                                     salt=int(salts[k]))[0])


def test_resnet_separates_classes_and_depths_more_than_noise(tables):
    fridge_near = surface_class("Fridge") * N_DEPTH_BINS + 1
    fridge_far = surface_class("Fridge") * N_DEPTH_BINS + 5
    sofa_near = surface_class("Sofa") * N_DEPTH_BINS + 1
    codes = np.array([[fridge_near] * 49, [fridge_near] * 49, [fridge_far] * 49, [sofa_near] * 49], dtype=np.uint16)
    x = tables.expand_resnet(codes, [1, 2, 3, 4]).reshape(4, 512, 49).mean(-1)
    same = np.linalg.norm(x[0] - x[1])
    assert np.linalg.norm(x[0] - x[2]) > 3 * same and np.linalg.norm(x[0] - x[3]) > 3 * same


def test_resnet_refuses_bad_input(tables):
    with pytest.raises(ValueError, match="view_codes must be"):
        tables.expand_resnet(np.zeros((2, 48), np.uint16), [0, 1])
    with pytest.raises(ValueError, match="outside the vocabulary"):
        tables.expand_resnet(np.full((1, 49), N_CODES, np.uint16), [0])


def test_detr_layout(tables, quiet):
    labels = np.array([3, 9, 9], np.uint8)
    scores = np.array([0.9, 0.5, 0.3], np.float32)
    boxes = np.array([[1, 2, 30, 40], [5, 6, 70, 80], [0, 0, 300, 300]], np.float32)
    inst = np.array([4, 7, -1], np.int32)
    rows = tables.expand_detr(labels, scores, boxes, inst, state_id=11)
    assert rows.shape == (3, 264) and rows.dtype == np.float32
    np.testing.assert_array_equal(rows[:, 256], scores)
    np.testing.assert_array_equal(rows[:, 257], labels)
    np.testing.assert_array_equal(rows[:, 258:260], 0)
    np.testing.assert_array_equal(rows[:, 260:264], boxes)
    # without noise the appearance is the class prototype plus the instance offset
    q = quiet.expand_detr(labels, scores, boxes, inst, state_id=11)
    np.testing.assert_allclose(q[0, :256], quiet.class_proto[2] + quiet.instance_table[4], rtol=1e-6)
    np.testing.assert_allclose(q[1, :256], quiet.class_proto[8] + quiet.instance_table[7], rtol=1e-6)
    fp_offset = q[2, :256] - FP_CLASS_WEIGHT * quiet.class_proto[8]  # a clutter row of the instance table
    assert np.isclose(np.abs(quiet.instance_table - fp_offset).max(axis=1), 0, atol=1e-5).any()
    assert tables.expand_detr([], [], np.zeros((0, 4)), [], 0).shape == (0, 264)


def test_appearance_carries_class_and_instance_noisily(tables):
    rng = np.random.default_rng(1)
    n = 400
    labels = rng.integers(1, 23, n)
    inst = rng.integers(0, 60, n)
    app = tables.appearance(labels, inst, np.arange(n))
    # noisy: never the bare prototype + offset
    clean = tables.class_proto[labels - 1] + tables.instance_table[inst % N_INSTANCE]
    assert np.linalg.norm(app - clean, axis=1).min() > 5.0
    # the class is recoverable (nearest prototype) ...
    d = np.linalg.norm(app[:, None, :] - tables.class_proto[None], axis=-1)
    assert (d.argmin(1) == labels - 1).mean() > 0.95
    # ... and two sightings of one instance are closer than two instances of one class
    a = tables.appearance(np.full(200, 5), np.full(200, 3), np.arange(200))
    b = tables.appearance(np.full(200, 5), np.full(200, 4), np.arange(200, 400))
    within = np.linalg.norm(a[:100] - a[100:], axis=1).mean()
    across = np.linalg.norm(a - b, axis=1).mean()
    assert within < across
    # the vectorised path (many) and the row-by-row path (few) give the same numbers
    np.testing.assert_array_equal(tables.appearance(labels[:5], inst[:5], 9), tables.appearance(
        np.r_[labels[:5], labels], np.r_[inst[:5], inst], 9)[:5])


def test_object_matrix_keeps_the_best_of_each_class(tables):
    labels = np.array([3, 3, 9, 1, 9], np.uint8)
    scores = np.array([0.4, 0.8, 0.6, 0.7, 0.2], np.float32)
    boxes = np.arange(20, dtype=np.float32).reshape(5, 4) * 10
    inst = np.array([0, 1, 2, -1, 3], np.int32)
    offsets = np.array([0, 3, 3, 5])  # state 0: three detections; state 1: none; state 2: two
    ids = np.array([21, 22, 23])
    m = tables.object_matrix(offsets, labels, scores, boxes, inst, ids)
    assert m.shape == (3, 22, 261) and m.dtype == np.float32
    assert np.count_nonzero(np.abs(m).sum(-1)) == 4  # rows: (0, Bowl), (0, Fridge), (2, AlarmClock), (2, Fridge)
    np.testing.assert_allclose(m[0, 2, 256:261], [*(boxes[1] / 300), 0.8], rtol=1e-6)  # best Bowl: the 0.8 one
    np.testing.assert_allclose(m[2, 8, 256:261], [*(boxes[4] / 300), 0.2], rtol=1e-6)
    np.testing.assert_array_equal(m[1], 0)
    np.testing.assert_array_equal(m[0, 2, :256], tables.expand_detr(labels[1:2], scores[1:2], boxes[1:2],
                                                                    inst[1:2], 21)[0, :256])
    # one state alone (the env's fast path) gives the batch's row
    np.testing.assert_array_equal(tables.object_matrix(offsets[2:] - 3, labels[3:], scores[3:], boxes[3:], inst[3:],
                                                       ids[2:])[0], m[2])


def test_save_load_round_trip(tmp_path, tables):
    path = tmp_path / "feature_tables.h5"
    tables.save(path)
    back = FeatureTables.load(path)
    assert back.seed == 7 and back.noise == tables.noise
    np.testing.assert_array_equal(back.expand_resnet(CODES, np.arange(6)), tables.expand_resnet(CODES, np.arange(6)))
    np.testing.assert_array_equal(back.appearance([1, 2], [0, -1], 3), tables.appearance([1, 2], [0, -1], 3))
    assert [p.name for p in tmp_path.iterdir()] == ["feature_tables.h5"]  # no temporary file left behind


def test_load_names_the_file_and_the_problem(tmp_path, tables):
    path = tmp_path / "t.h5"
    with pytest.raises(FileNotFoundError, match="t.h5"):
        FeatureTables.load(path)
    tables.save(path)
    with h5py.File(path, "a") as f:
        del f["instance_table"]
    with pytest.raises(ValueError, match=r"t\.h5: missing dataset 'instance_table'"):
        FeatureTables.load(path)
    tables.save(path)
    with h5py.File(path, "a") as f:
        f.attrs["format_version"] = 99
    with pytest.raises(ValueError, match="t.h5: feature tables format 99"):
        FeatureTables.load(path)
    path.write_text("not hdf5")
    with pytest.raises(ValueError, match="not a readable HDF5 file"):
        FeatureTables.load(path)
