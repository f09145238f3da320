"""The restricted unpickler: it refuses code-running pickles and reads the released val pickles."""

from __future__ import annotations

import os
import pickle
import pickletools

import numpy as np
import pytest

from mtnav.constants import ROOM_TYPES, SAVN60_INDEX
from mtnav.offline.errors import DatasetError
from mtnav.offline.unpickler import RefusedGlobal, dumps_pickle, load_pickle, loads_restricted


class _System:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


class _Eval:
    def __reduce__(self):
        return (eval, ("1 + 1",))


def test_refuses_a_pickle_asking_for_os_system(tmp_path):
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps([{"scene": "FloorPlan1", "x": _System()}], protocol=3))
    with pytest.raises(RefusedGlobal) as e:
        load_pickle(path)
    assert e.value.path == str(path)
    assert e.value.key in ("posix.system", "nt.system", "os.system")
    assert isinstance(e.value, DatasetError) and "refused" in str(e.value)


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_refuses_builtins_at_every_protocol(protocol):
    with pytest.raises(RefusedGlobal, match=r"(__builtin__|builtins)\.eval"):
        loads_restricted(pickle.dumps(_Eval(), protocol=protocol), "x.pkl")


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_admits_numpy_arrays_scalars_and_dtypes(protocol):
    obj = [np.arange(6.0).reshape(3, 2), np.float32(2.5), np.dtype("int16"), {"a": [1, "b"]}]
    back = loads_restricted(pickle.dumps(obj, protocol=protocol))
    np.testing.assert_array_equal(back[0], obj[0])
    assert back[1] == np.float32(2.5) and back[2] == np.dtype("int16") and back[3] == {"a": [1, "b"]}


def test_a_corrupt_pickle_is_a_dataset_error(tmp_path):
    path = tmp_path / "cut.pkl"
    path.write_bytes(pickle.dumps(list(range(100)), protocol=3)[:-20])
    with pytest.raises(DatasetError, match="not a readable pickle"):
        load_pickle(path)


@pytest.mark.parametrize("room", ROOM_TYPES)
def test_reads_the_released_val_pickles(shared_thor, room):
    records = load_pickle(shared_thor / "episodes" / f"{room}_val_22.pkl")
    assert len(records) == 1000
    for r in records:
        emb = r["glove_embedding"]
        assert emb.shape == (60, 1) and emb.dtype == np.float64
        assert emb.sum() == 1 and emb[SAVN60_INDEX[r["goal_object_type"]], 0] == 1
    plain = pickle.loads((shared_thor / "episodes" / f"{room}_val_22.pkl").read_bytes())  # trusted test data
    assert [r["state"] for r in records] == [r["state"] for r in plain]


def test_writes_legacy_numpy_names_readable_by_both_readers():
    data = dumps_pickle([{"e": np.eye(3)[:, :1]}])
    globals_ = [arg for op, arg, _ in pickletools.genops(data) if op.name == "GLOBAL"]
    assert "numpy.core.multiarray _reconstruct" in globals_ and not any("_core" in g for g in globals_)
    assert data[:2] == b"\x80\x03"
    np.testing.assert_array_equal(loads_restricted(data)[0]["e"], np.eye(3)[:, :1])
    np.testing.assert_array_equal(pickle.loads(data)[0]["e"], np.eye(3)[:, :1])
