"""Shortest paths: BFS distances checked against searches by networkx from the other side, optimal actions."""

from __future__ import annotations

import time

import networkx as nx
import numpy as np
import pytest

from mtnav.constants import DONE, NUM_MOVES
from mtnav.offline.graph import build_state_space
from mtnav.offline.paths import actions_consistent, class_distances, optimal_actions


def random_graph(rng: np.random.Generator, n: int, p_fail: float = 0.4) -> np.ndarray:
    succ = rng.integers(0, n, (n, NUM_MOVES)).astype(np.int32)
    succ[rng.random((n, NUM_MOVES)) < p_fail] = -1
    return succ


def forward_distance(succ: np.ndarray, visible: np.ndarray) -> np.ndarray:
    """Nodes on the shortest path from each state, by a forward networkx search to every goal (the other side)."""
    g = nx.DiGraph()
    g.add_nodes_from(range(len(succ)))
    g.add_edges_from((s, int(t)) for s in range(len(succ)) for t in succ[s] if t >= 0 and t != s)
    out = np.full((visible.shape[1], len(succ)), -1)
    for s in range(len(succ)):
        lengths = nx.single_source_shortest_path_length(g, s)
        for c in range(visible.shape[1]):
            reach = [d for t, d in lengths.items() if visible[t, c]]
            if reach:
                out[c, s] = min(reach) + 1
    return out


@pytest.mark.parametrize("seed", range(4))
def test_distances_match_a_search_from_the_other_side(seed):
    rng = np.random.default_rng(seed)
    n = 60
    succ = random_graph(rng, n)
    visible = rng.random((n, 4)) < np.array([0.0, 0.02, 0.1, 0.3])  # class 0 absent
    dist = class_distances(succ, visible)
    assert dist.dtype == np.int16 and dist.shape == (4, n)
    np.testing.assert_array_equal(dist, forward_distance(succ, visible))
    assert (dist[0] == -1).all()
    assert (dist[visible.T] == 1).all()


def test_distances_on_a_state_graph_match_reverse_networkx_bfs():
    holes = {(2, 1), (2, 2), (4, 3)}
    cells = np.array([(x * 0.25, z * 0.25) for x in range(6) for z in range(5) if (x, z) not in holes])
    space = build_state_space(cells)
    rng = np.random.default_rng(7)
    visible = np.zeros((len(space), 3), dtype=bool)
    visible[rng.choice(len(space), 5, replace=False), 0] = True
    visible[0, 1] = True
    dist = class_distances(space.succ, visible)
    g = nx.DiGraph()
    src, dst, _ = space.edges()
    g.add_edges_from(zip(dst.tolist(), src.tolist()))  # reversed graph
    for c in range(2):
        lengths = nx.multi_source_dijkstra_path_length(g, set(np.flatnonzero(visible[:, c]).tolist()))
        want = np.full(len(space), -1)
        for s, d in lengths.items():
            want[s] = d + 1
        np.testing.assert_array_equal(dist[c], want)
    # every state of a connected grid reaches the goals
    assert (dist[0] >= 1).all()


@pytest.mark.parametrize("seed", range(3))
def test_optimal_actions_shorten_the_path_by_one(seed):
    rng = np.random.default_rng(100 + seed)
    n = 200
    succ = random_graph(rng, n, 0.3)
    visible = rng.random((n, 5)) < 0.05
    dist = class_distances(succ, visible)
    opt = optimal_actions(succ, dist, visible)
    assert opt.dtype == np.int8
    for c in range(5):
        for s in range(n):
            a = opt[c, s]
            if dist[c, s] < 0:
                assert a == -1
            elif visible[s, c]:
                assert a == DONE
            else:
                assert 0 <= a < NUM_MOVES and dist[c, succ[s, a]] == dist[c, s] - 1
                # the lowest-index such move
                assert all(succ[s, b] < 0 or dist[c, succ[s, b]] != dist[c, s] - 1 for b in range(a))
    assert actions_consistent(succ, dist, visible, opt).all()
    wrong = opt.copy()
    c, s = np.argwhere(dist > 1)[0]
    wrong[c, s] = DONE
    assert not actions_consistent(succ, dist, visible, wrong)[c, s]


def test_fast_enough_for_a_large_scene():
    cells = np.array([(x * 0.25, z * 0.25) for x in range(14) for z in range(14)])  # 3,136 states
    space = build_state_space(cells)
    rng = np.random.default_rng(1)
    visible = rng.random((len(space), 22)) < 0.01
    class_distances(space.succ, visible)
    t = time.perf_counter()
    dist = class_distances(space.succ, visible)
    optimal_actions(space.succ, dist, visible)
    elapsed = time.perf_counter() - t
    assert elapsed < 0.5, f"BFS for 22 classes over {len(space)} states took {elapsed:.3f} s"
