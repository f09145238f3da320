"""The dense HDF5 files as other tools write them: mapped or read, compressed or float64, with gaps."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from mtnav.offline.dense import DenseFeatures, read_detr, read_resnet, write_detr, write_resnet
from mtnav.offline.errors import DatasetError, ProblemLog

KEYS = [f"{i * 0.25:.2f}|0.00|{r}|0" for i in range(4) for r in (0, 90)]


def _maps(seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).random((len(KEYS), 512, 7, 7), dtype=np.float32)


def test_mapped_and_read_give_the_same_maps(tmp_path):
    maps = _maps()
    write_resnet(tmp_path / "r.hdf5", KEYS, maps)
    for mmap in (True, False):
        flat, starts = read_resnet(tmp_path / "r.hdf5", KEYS[::-1], mmap=mmap)
        got = np.stack([flat[s:s + 25088].reshape(512, 7, 7) for s in starts])
        np.testing.assert_array_equal(got, maps[::-1])
    mapped, _ = read_resnet(tmp_path / "r.hdf5", KEYS)
    read, _ = read_resnet(tmp_path / "r.hdf5", KEYS, mmap=False)
    assert not mapped.flags.writeable and read.flags.writeable  # a read-only map of the file vs. a copy


def test_compressed_float64_files_of_other_tools_are_read(tmp_path):
    maps = _maps(1)
    with h5py.File(tmp_path / "r.hdf5", "w") as f:
        for i, k in enumerate(KEYS):
            f.create_dataset(k, data=maps[i:i + 1].astype(np.float64), compression="gzip")
    offsets = np.array([0, 2, 2, 5, 5, 5, 6, 6, 7])
    rows = np.random.default_rng(2).random((7, 264)).astype(np.float32)
    rows[:, 257] = [1, 3, 3, 22, 23, 5, 1]
    with h5py.File(tmp_path / "d.hdf5", "w") as f:
        for i, k in enumerate(KEYS):
            f.create_dataset(k, data=rows[offsets[i]:offsets[i + 1]], chunks=True, compression="gzip")
    dense = DenseFeatures(*read_resnet(tmp_path / "r.hdf5", KEYS), *read_detr(tmp_path / "d.hdf5", KEYS))
    np.testing.assert_allclose(dense.resnet(np.arange(len(KEYS))), maps, rtol=1e-7)
    for i in range(len(KEYS)):
        np.testing.assert_array_equal(dense.detr(i), rows[offsets[i]:offsets[i + 1]])
    om = dense.object_matrix(2)[0]  # state 2: labels 3, 22, 23 (no object)
    assert np.flatnonzero(om.any(axis=1)).tolist() == [2, 21]
    np.testing.assert_array_equal(om[2, :256], rows[2, :256])


def test_written_detr_round_trips(tmp_path):
    offsets = np.array([0, 1, 1, 3, 3, 3, 3, 3, 4])
    rows = np.random.default_rng(3).random((4, 264)).astype(np.float32)
    write_detr(tmp_path / "d.hdf5", KEYS, offsets, rows)
    got_off, got_rows = read_detr(tmp_path / "d.hdf5", KEYS)
    np.testing.assert_array_equal(got_off, offsets)
    np.testing.assert_array_equal(got_rows, rows)


def test_missing_and_misshapen_states_are_named(tmp_path):
    maps = _maps(4)
    write_resnet(tmp_path / "r.hdf5", KEYS, maps)
    with h5py.File(tmp_path / "r.hdf5", "a") as f:
        del f[KEYS[2]]
        del f[KEYS[5]]
        f.create_dataset(KEYS[5], data=np.zeros((2, 3)))
    with pytest.raises(DatasetError) as e:
        read_resnet(tmp_path / "r.hdf5", KEYS)
    assert e.value.key == KEYS[2] and e.value.path == str(tmp_path / "r.hdf5")
    log = ProblemLog()
    flat, starts = read_resnet(tmp_path / "r.hdf5", KEYS, log)
    assert [p.key for p in log.problems] == [KEYS[2], KEYS[5]]
    got = np.stack([flat[s:s + 25088].reshape(512, 7, 7) for s in starts])
    assert not got[2].any() and not got[5].any()
    keep = [i for i in range(len(KEYS)) if i not in (2, 5)]
    np.testing.assert_array_equal(got[keep], maps[keep])  # no state shifted into a gap
    with pytest.raises(DatasetError, match="missing file"):
        read_resnet(tmp_path / "none.hdf5", KEYS)
    (tmp_path / "bad.hdf5").write_bytes(b"nope")
    with pytest.raises(DatasetError, match="not a readable HDF5 file"):
        read_detr(tmp_path / "bad.hdf5", KEYS)


def test_out_of_range_states_are_refused(tmp_path):
    dense = DenseFeatures.from_arrays(_maps(5), np.zeros(len(KEYS) + 1, np.int64), np.zeros((0, 264), np.float32))
    with pytest.raises(IndexError):
        dense.resnet(len(KEYS))
    with pytest.raises(IndexError):
        dense.object_matrix(np.array([0, -1]))
