"""The state space rule, graph.json in both node-link spellings, and refusal of edges no action explains."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest

from mtnav.constants import LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.offline.errors import DatasetError, ProblemLog
from mtnav.offline.graph import build_state_space, node_link, read_graph, write_graph
from mtnav.offline.keys import state_key


def test_successors_follow_the_rule():
    # An L of cells: (0,0) (0.25,0) (0,0.25); the diagonal (0.25,0.25) is missing.
    space = build_state_space(np.array([[0, 0], [0.25, 0], [0, 0.25], [0.5, 0.25]]))
    ix = space.index
    s = ix["0.00|0.00|0|0"]
    assert space.keys[space.succ[s, MOVE_AHEAD]] == "0.00|0.25|0|0"
    assert space.keys[space.succ[s, ROTATE_LEFT]] == "0.00|0.00|315|0"
    assert space.keys[space.succ[s, ROTATE_RIGHT]] == "0.00|0.00|45|0"
    assert space.succ[s, LOOK_UP] == -1
    assert space.keys[space.succ[s, LOOK_DOWN]] == "0.00|0.00|0|30"
    assert space.keys[space.succ[ix["0.00|0.00|0|30"], LOOK_UP]] == "0.00|0.00|0|0"
    # heading 90 = +x, 180 = -z (no cell there)
    assert space.keys[space.succ[ix["0.00|0.00|90|0"], MOVE_AHEAD]] == "0.25|0.00|90|0"
    assert space.succ[ix["0.00|0.00|180|0"], MOVE_AHEAD] == -1
    # diagonal from (0.25,0) at 45 goes to (0.5,0.25): side cells (0.5,0) missing, (0.25,0.25) missing -> blocked
    assert space.succ[ix["0.25|0.00|45|0"], MOVE_AHEAD] == -1
    # diagonal from (0.25,0) at 315 goes to (0,0.25): side (0,0) is reachable -> allowed
    assert space.keys[space.succ[ix["0.25|0.00|315|0"], MOVE_AHEAD]] == "0.00|0.25|315|0"
    # index order: (cell * 8 + rotation_index) * 2 + horizon_index
    assert space.keys[(1 * 8 + 3) * 2 + 1] == state_key(0.25, 0.0, 135, 30)
    assert len(space) == 4 * 16


def test_duplicate_cells_are_dropped():
    space = build_state_space(np.array([[0, 0], [0, 0], [0.25, 0]]))
    assert len(space) == 32


def test_graph_json_round_trip_and_networkx_reads_it(tmp_path):
    space = build_state_space(np.array([[x, z] for x in (0, .25, .5) for z in (0, .25)]))
    path = tmp_path / "graph.json"
    write_graph(path, space)
    data = json.loads(path.read_text())
    assert "links" in data and data["directed"] is True
    g = nx.node_link_graph(data, edges="links")
    assert g.number_of_edges() == int((space.succ >= 0).sum())
    back = read_graph(path)
    assert back.keys == space.keys
    np.testing.assert_array_equal(back.succ, space.succ)
    np.testing.assert_allclose(back.poses, space.poses)


def test_reads_the_newer_edges_spelling_in_any_node_order(tmp_path):
    space = build_state_space(np.array([[0, 0], [0.25, 0], [0.25, 0.25]]))
    g = nx.DiGraph()
    keys = space.keys[::-1]
    g.add_nodes_from(keys)
    src, dst, _ = space.edges()
    g.add_edges_from((space.keys[s], space.keys[t]) for s, t in zip(src, dst))
    path = tmp_path / "graph.json"
    path.write_text(json.dumps(nx.node_link_data(g, edges="edges")))
    back = read_graph(path)
    assert back.keys == keys
    for i, k in enumerate(back.keys):
        j = space.index[k]
        for a in range(5):
            t = space.succ[j, a]
            assert back.succ[i, a] == (-1 if t < 0 else back.index[space.keys[t]])


def test_refuses_an_edge_no_action_explains(tmp_path):
    data = node_link(build_state_space(np.array([[0, 0], [0.25, 0], [0.5, 0]])))
    data["links"].append({"source": "0.00|0.00|90|0", "target": "0.50|0.00|90|0"})  # a jump of two cells
    data["links"].append({"source": "0.00|0.00|0|0", "target": "0.00|0.00|180|0"})  # a half turn
    path = tmp_path / "graph.json"
    path.write_text(json.dumps(data))
    with pytest.raises(DatasetError) as e:
        read_graph(path)
    assert e.value.key == "0.00|0.00|90|0 -> 0.50|0.00|90|0" and str(path) in str(e.value)
    log = ProblemLog()
    read_graph(path, log)
    assert [p.key for p in log.problems] == ["0.00|0.00|90|0 -> 0.50|0.00|90|0", "0.00|0.00|0|0 -> 0.00|0.00|180|0"]


@pytest.mark.parametrize("text, key", [
    ("{not json", ""),
    ('{"directed": false, "nodes": [], "links": []}', "directed"),
    ('{"directed": true, "nodes": [{"id": "1.0|2.0"}], "links": []}', "1.0|2.0"),
    ('{"directed": true, "nodes": [{"id": "0.00|0.00|0|0"}], "links": [{"source": "0.00|0.00|0|0", '
     '"target": "9.00|0.00|0|0"}]}', "0.00|0.00|0|0 -> 9.00|0.00|0|0"),
])
def test_malformed_graphs_name_file_and_key(tmp_path, text, key):
    path = tmp_path / "graph.json"
    path.write_text(text)
    with pytest.raises(DatasetError) as e:
        read_graph(path)
    assert e.value.path == str(path) and e.value.key == key


def test_missing_graph_names_the_file(tmp_path):
    with pytest.raises(DatasetError, match="missing file"):
        read_graph(tmp_path / "graph.json")
