"""Each metric on hand-made trajectories whose values are worked out by hand below."""

from __future__ import annotations

import json
import math

import pytest

from mtnav.constants import DONE, LOOK_DOWN, LOOK_UP, MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.env.aggregate import aggregate, breakdown, summarize
from mtnav.env.metrics import NEVER, EpisodeRecord, episode_metrics

M, L, R, D = MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, DONE


def rec(**kw) -> EpisodeRecord:
    base = dict(scene="FloorPlan21", room_type="kitchen", target="Bowl")
    base.update(kw)
    return EpisodeRecord(**base)


# A: the shortest path, target first seen after one action.
A = dict(actions=[M, R, D], states=[10, 11, 12, 12], collided=[0, 0, 0], success=True, best_length=3,
         first_seen=1, nav_best_length=2, episode_id="A")
# B: a collision, a return to the start state, a success in 5 actions where 2 would do.
B = dict(actions=[M, L, R, M, D], states=[5, 5, 6, 5, 7, 7], collided=[1, 0, 0, 0, 0], success=True,
         best_length=2, first_seen=4, nav_best_length=1, episode_id="B")
# C: eight left turns come back to the start; never sees the target; truncated.
C = dict(actions=[L] * 8, states=[0, 1, 2, 3, 4, 5, 6, 7, 0], collided=[0] * 8, success=False, best_length=6,
         target="Sink", scene="FloorPlan23", episode_id="C")
# D: sees the target at once, Done too early.
D_ = dict(actions=[M, M, D], states=[1, 2, 3, 3], collided=[0, 0, 0], success=False, best_length=5, first_seen=1,
          nav_best_length=3, target="Sink", room_type="bathroom", scene="FloorPlan421", episode_id="D")


def test_shortest_path_episode_scores_perfectly():
    m = episode_metrics(rec(**A))
    assert m["success"] == 1.0 and m["spl"] == 1.0
    assert m["ssr"] == 1.0 and m["nsnpl"] == 1.0  # L_nav = 3 - 1 = 2 = L*nav
    assert m["rep"] == 0.0 and m["rep_path"] == 0.0 and m["cp"] == 0.0  # L = 3 actions, RS = 3 states
    assert m["ep_length"] == 3 and m["nav_length"] == 2


def test_collision_and_revisit_are_counted_apart():
    m = episode_metrics(rec(**B))
    assert m["spl"] == pytest.approx(2 / 5)
    assert m["nsnpl"] == 1.0  # seen at index 4, one action (Done) left, L*nav = 1
    # path nodes = start + RotateLeft + RotateRight + MoveAhead = 4; distinct {5, 6, 7} = 3 → one revisit
    assert m["revisits"] == 1 and m["distinct_states"] == 3
    # appendix: (L - RS) / L = (5 - 3) / 5, the collision and the return both count; moves only: one revisit
    assert m["rep"] == pytest.approx(2 / 5)
    assert m["rep_path"] == pytest.approx(1 / 5)
    assert m["cp"] == pytest.approx(1 / 5)  # the failed MoveAhead is a collision with an obstacle
    assert m["collisions"] == 1 and m["failed_actions"] == 1


def test_episode_that_never_sees_target():
    m = episode_metrics(rec(**C))
    assert m["success"] == 0.0 and m["spl"] == 0.0 and m["ssr"] == 0.0
    assert math.isnan(m["nsnpl"]) and m["nav_length"] == -1 and m["nav_best_length"] == -1
    assert m["rep"] == 0.0  # L = 8 actions, RS = 8 distinct states
    assert m["rep_path"] == pytest.approx(1 / 8)  # 9 path nodes, 8 distinct states
    assert m["cp"] == 0.0


# E: LookUp at the top horizon fails (state unchanged), then a MoveAhead into a wall, then a LookDown and Done.
E = dict(actions=[LOOK_UP, M, LOOK_DOWN, D], states=[3, 3, 3, 4, 4], collided=[1, 1, 0, 0], success=False,
         best_length=4, episode_id="E")


def test_cp_counts_failed_moves_only_by_default():
    m = episode_metrics(rec(**E))
    assert m["collisions"] == 1 and m["cp"] == pytest.approx(1 / 4)  # the MoveAhead, not the LookUp
    assert m["failed_actions"] == 2
    old = episode_metrics(rec(**E), collisions="any")  # this project's earlier rule
    assert old["collisions"] == 2 and old["cp"] == pytest.approx(2 / 4)
    # appendix REP: L = 4, RS = {3, 4} = 2 -> 2 / 4; moves only: path 3 -> 4, no revisit
    assert m["rep"] == pytest.approx(2 / 4) and m["rep_path"] == 0.0
    with pytest.raises(ValueError, match="collisions must be"):
        episode_metrics(rec(**E), collisions="walls")


def test_failed_episode_after_seeing_scores_zero_nsnpl():
    m = episode_metrics(rec(**D_))
    assert m["ssr"] == 1.0 and m["nsnpl"] == 0.0 and m["nav_length"] == 2


def test_spl_caps_at_one_when_shorter_than_best():
    # a success in fewer actions than the recorded best can only come from a bad table: SPL never exceeds 1
    m = episode_metrics(rec(actions=[D], states=[4, 4], collided=[0], success=True, best_length=2,
                            first_seen=0, nav_best_length=2))
    assert m["spl"] == 1.0 and m["nsnpl"] == 1.0


def test_aggregate_all_and_long_subset():
    eps = [episode_metrics(rec(**x)) for x in (A, B, C, D_)]
    s = summarize(eps)
    assert s["count"] == 4
    assert s["success"] == pytest.approx(0.5)
    assert s["spl"] == pytest.approx((1 + 0.4 + 0 + 0) / 4)
    assert s["ssr"] == pytest.approx(0.75)
    assert s["nsnpl"] == pytest.approx((1 + 1 + 0) / 3) and s["nav_count"] == 3  # C never saw: not averaged
    assert s["rep"] == pytest.approx((0 + 0.4 + 0 + 0) / 4)
    assert s["rep_path"] == pytest.approx((0 + 0.2 + 0.125 + 0) / 4)
    assert s["cp"] == pytest.approx(0.2 / 4)
    assert s["ep_length"] == pytest.approx((3 + 5 + 8 + 3) / 4)
    # best lengths 3, 2, 6, 5 → C and D are the L ≥ 5 subset
    assert s["GreaterThan/5/count"] == 2
    assert s["GreaterThan/5/success"] == 0.0
    assert s["GreaterThan/5/ssr"] == 0.5
    assert s["GreaterThan/5/nsnpl"] == 0.0 and s["GreaterThan/5/nav_count"] == 1
    assert s["GreaterThan/5/rep"] == 0.0
    assert s["GreaterThan/5/rep_path"] == pytest.approx(0.125 / 2)


def test_empty_group_gives_none_not_zero():
    s = summarize([episode_metrics(rec(**A))])
    assert s["GreaterThan/5/count"] == 0
    assert s["GreaterThan/5/success"] is None and s["GreaterThan/5/nsnpl"] is None
    s = summarize([episode_metrics(rec(**C))])
    assert s["nsnpl"] is None and s["nav_count"] == 0


def test_breakdowns_per_target_scene_room():
    eps = [episode_metrics(rec(**x)) for x in (A, B, C, D_)]
    by_target = breakdown(eps, "target")
    assert sorted(by_target) == ["Bowl", "Sink"]
    assert by_target["Bowl"]["success"] == 1.0 and by_target["Sink"]["success"] == 0.0
    assert by_target["Sink"]["ssr"] == 0.5
    out = aggregate(eps)
    assert out["breakdown"]["room_type"]["bathroom"]["count"] == 1
    assert out["breakdown"]["scene"]["FloorPlan21"]["spl"] == pytest.approx(0.7)
    json.dumps(out)  # plain JSON types only
    with pytest.raises(ValueError, match="unknown breakdown 'floor'"):
        breakdown(eps, "floor")


@pytest.mark.parametrize("bad, message", [
    (dict(states=[10, 11, 12]), "states must have"),
    (dict(collided=[0, 0]), "collided must have"),
    (dict(actions=[M, R, 7]), "actions must be in"),
    (dict(collided=[0, 0, 1]), "a Done cannot collide"),
    (dict(collided=[1, 0, 0]), "must leave the state unchanged"),
    (dict(states=[10, 10, 12, 12]), "must change the state"),
    (dict(best_length=0), "best_length must be >= 1"),
    (dict(actions=[M, R, LOOK_DOWN], states=[10, 11, 12, 13]), "ends with Done"),
    (dict(first_seen=NEVER, nav_best_length=NEVER), "has seen its target"),
    (dict(first_seen=4), "first_seen must be in"),
    (dict(nav_best_length=0), "nav_best_length must be >= 1"),
])
def test_inconsistent_records_are_rejected(bad, message):
    with pytest.raises(ValueError, match=message):
        rec(**{**A, **bad})


def test_action_shares_count_each_action_over_the_episode():
    """Five actions: two MoveAheads, one RotateLeft, one LookDown, the Done: shares 2/5, 1/5, 0, 0, 1/5, 1/5; the
    aggregate averages them over episodes as it does SR (the learning curves' turning-or-walking figure)."""
    import numpy as np

    r = rec(actions=np.array([MOVE_AHEAD, ROTATE_LEFT, MOVE_AHEAD, LOOK_DOWN, DONE]), states=np.array([0, 1, 2, 3, 4, 4]),
            collided=np.zeros(5, dtype=bool), success=True, best_length=4, first_seen=2, nav_best_length=2)
    m = episode_metrics(r)
    assert [m[f"share/{a}"] for a in ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done")] == \
        [0.4, 0.2, 0.0, 0.0, 0.2, 0.2]
    only_done = episode_metrics(rec(actions=np.array([DONE]), states=np.array([0, 0]), collided=np.zeros(1, bool),
                                    success=False, best_length=3))
    s = summarize([m, only_done])
    assert s["share/MoveAhead"] == pytest.approx(0.2) and s["share/Done"] == pytest.approx(0.6)


def test_a_bump_loop_is_twenty_colliding_moveaheads_in_a_row():
    """19 bumps, a turn, 20 bumps: the longest streak is 20, a bump loop; 19 alone is not one."""
    import numpy as np

    from mtnav.env.metrics import bump_streak

    def bumps(pattern):
        actions = np.array([M if p == "b" else L for p in pattern] + [D])
        states, s = [0], 0
        for p in pattern:
            s = s if p == "b" else s + 1
            states.append(s)
        states.append(s)
        return rec(actions=actions, states=np.array(states), collided=np.array([p == "b" for p in pattern] + [0],
                   bool), success=False, best_length=4)

    r = bumps("b" * 19 + "t" + "b" * 20)
    assert bump_streak(r) == 20 and episode_metrics(r)["bump_loop"] == 1.0
    assert episode_metrics(bumps("b" * 19 + "t"))["bump_loop"] == 0.0
