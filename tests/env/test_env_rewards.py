"""The reward terms, one transition at a time, with values worked out by hand; scalars and arrays agree."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.constants import DONE, MOVE_AHEAD, ROTATE_LEFT
from mtnav.env.rewards import base_reward, meta_ability_terms, total_reward
from mtnav.config.task import RewardConfig

CFG = RewardConfig()


def test_base_reward_cases():
    assert base_reward(CFG, ROTATE_LEFT, False, False) == pytest.approx(-0.01)
    assert base_reward(CFG, MOVE_AHEAD, False, False) == pytest.approx(0.0)  # −0.01 + 0.01
    assert base_reward(CFG, MOVE_AHEAD, True, False) == pytest.approx(0.0)  # the paper: "outputs MoveAhead"
    assert base_reward(CFG, DONE, False, True) == pytest.approx(5.0)  # replaces the step penalty
    assert base_reward(CFG, DONE, False, False) == pytest.approx(-0.01)
    bump_unpaid = RewardConfig(move_ahead_on_collision=False)  # the earlier rule: no bonus for bumping
    assert base_reward(bump_unpaid, MOVE_AHEAD, True, False) == pytest.approx(-0.01)


def test_meta_ability_terms_cases():
    # args: hit, revisit, detected, visible, located, dist_before, dist_after
    # detected and visible, already located, distance 4 → 3 nodes: search and navigation paid
    assert meta_ability_terms(CFG, False, False, True, True, True, 4, 3) == pytest.approx((0.01, 0.01, 0.0, 0.0))
    # a false positive (detected, not visible) pays no R_s; the earlier rule paid it
    assert meta_ability_terms(CFG, False, False, True, False, True, 4, 3) == pytest.approx((0.0, 0.01, 0.0, 0.0))
    detected_rule = RewardConfig(search_reward="detected")
    assert meta_ability_terms(detected_rule, False, False, True, False, False, 4, 3)[0] == pytest.approx(0.01)
    # visible but not detected: not identified
    assert meta_ability_terms(CFG, False, False, False, True, True, 4, 4)[0] == 0
    # not yet located: getting closer pays nothing
    assert meta_ability_terms(CFG, False, False, False, False, False, 4, 3) == pytest.approx((0, 0, 0, 0))
    # located, moving away or into an unreachable state pays nothing
    assert meta_ability_terms(CFG, False, False, False, False, True, 3, 4)[1] == 0
    assert meta_ability_terms(CFG, False, False, False, False, True, 3, -1)[1] == 0
    # a revisit and a collision
    assert meta_ability_terms(CFG, False, True, False, False, False, 3, 3) == pytest.approx((0, 0, -0.01, 0))
    assert meta_ability_terms(CFG, True, False, False, False, False, 3, 3) == pytest.approx((0, 0, 0, -0.01))


def test_total_with_and_without_schedule():
    args = dict(action=MOVE_AHEAD, hit=True, success=False, revisit=False, detected=True, visible=True,
                located=True, dist_before=3, dist_after=3)
    # R_B = 0 (MoveAhead output, bonus paid) ; R_MA = +0.01 (search) − 0.01 (obstacle) = 0
    assert total_reward(CFG, True, **args) == pytest.approx(0.0)
    assert total_reward(CFG, False, **args) == pytest.approx(0.0)
    args.update(hit=False, dist_after=2)
    # R_B = 0 ; R_MA = search + navigation = 0.02
    assert total_reward(CFG, True, **args) == pytest.approx(0.02)
    assert total_reward(CFG, False, **args) == pytest.approx(0.0)


def test_array_inputs_match_scalar_inputs():
    rng = np.random.default_rng(1)
    n = 200
    a = dict(action=rng.integers(0, 6, n), hit=rng.random(n) < 0.3, success=rng.random(n) < 0.1,
             revisit=rng.random(n) < 0.3, detected=rng.random(n) < 0.5, visible=rng.random(n) < 0.5,
             located=rng.random(n) < 0.5,
             dist_before=rng.integers(-1, 8, n), dist_after=rng.integers(-1, 8, n))
    meta = rng.random(n) < 0.5
    batch = total_reward(CFG, meta, **a)
    for i in range(n):
        scalar = total_reward(CFG, bool(meta[i]), **{k: v[i].item() for k, v in a.items()})
        assert batch[i] == pytest.approx(scalar)


def test_schedule_counts_training_episodes():
    cfg = RewardConfig(meta_ability_episodes=2)
    assert [cfg.meta_ability_active(k) for k in range(4)] == [True, True, False, False]
    assert RewardConfig(meta_ability_episodes=None).meta_ability_active(10**9)
    assert not RewardConfig(meta_ability_episodes=0).meta_ability_active(0)
    with pytest.raises(ValueError, match="meta_ability_episodes"):
        RewardConfig(meta_ability_episodes=-1)


def test_from_dict_names_unknown_keys():
    assert RewardConfig.from_dict({"search": 0.0}).search == 0.0
    with pytest.raises(ValueError, match="unknown reward option.*serch"):
        RewardConfig.from_dict({"serch": 0.0})
