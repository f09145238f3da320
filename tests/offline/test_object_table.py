"""The object table's pooling: many scenes' rows in one array, each state's matrix unchanged (hand-built tables)."""

import numpy as np

from mtnav.contracts import DETECTION_ROW_DIM
from mtnav.offline.store import ObjectTable


def _table(best: list[list[int]], first: float) -> ObjectTable:
    best_a = np.asarray(best)
    k = int((best_a >= 0).sum())
    rows = first + np.arange(k * DETECTION_ROW_DIM, dtype=np.float32).reshape(k, DETECTION_ROW_DIM)
    return ObjectTable(best_a, rows)


def test_pooled_rows_give_each_state_its_own_matrix():
    # 22 labels a state; scene A: 2 states (labels 0 and 3 seen in the first, none in the second), B: 1 state
    a_best = [[0] + [-1] * 21, [-1] * 22]
    a_best[0][3] = 1
    a, b = _table(a_best, 0.0), _table([[-1] * 5 + [0] + [-1] * 16], 1e6)
    before = [a.matrix(np.arange(2)), b.matrix(np.arange(1))]
    rows, index = ObjectTable.pool([a, b])
    assert index.shape == (3, 22) and index.dtype == np.int32
    pooled = rows.take(index, axis=0)
    np.testing.assert_array_equal(pooled[:2], before[0])
    np.testing.assert_array_equal(pooled[2:], before[1])
    assert pooled[0, 3, 0] == DETECTION_ROW_DIM and not pooled[1].any() and pooled[2, 5, 0] == 1e6
    # the tables now view the pooled array and still answer as before
    assert a._rows.base is rows and b._rows.base is rows
    np.testing.assert_array_equal(a.matrix(np.arange(2)), before[0])
    assert not rows.flags.writeable
