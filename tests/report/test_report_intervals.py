"""Bootstrap intervals on cases whose answer is known, and the verdict rule."""

from __future__ import annotations

import numpy as np
import pytest

from mtnav.report.intervals import difference, interval, verdict


def test_one_seed_of_bernoulli_episodes_matches_the_normal_interval():
    rng = np.random.default_rng(1)
    episodes = (rng.random(4000) < 0.3).astype(float)
    got = interval([episodes], n=1500, rng=np.random.default_rng(2))
    p = episodes.mean()
    half = 1.96 * np.sqrt(p * (1 - p) / len(episodes))  # the textbook interval of a proportion
    assert got.mean == pytest.approx(p)
    assert got.low == pytest.approx(p - half, abs=0.004) and got.high == pytest.approx(p + half, abs=0.004)
    assert got.seeds == 1 and got.episodes == 4000


def test_constant_values_give_a_point_and_seed_spread_widens_the_interval():
    assert interval([[0.5] * 50, [0.5] * 50]).as_dict() == {"mean": 0.5, "low": 0.5, "high": 0.5, "seeds": 2,
                                                          "episodes": 100}
    # two seeds whose episodes agree within each seed but not across: the interval spans the seeds' means
    spread = interval([[0.2] * 100, [0.6] * 100], n=4000)
    assert spread.mean == pytest.approx(0.4) and spread.low == pytest.approx(0.2) and spread.high == pytest.approx(0.6)


def test_difference_and_verdicts():
    better, worse = [[1.0] * 30 + [0.0] * 10] * 2, [[1.0] * 10 + [0.0] * 30] * 2
    d = difference(better, worse)
    assert d.mean == pytest.approx(0.5) and d.low > 0 and verdict(d) is True
    assert verdict(difference(worse, better)) is False
    same = [[1.0, 0.0] * 20]
    assert verdict(difference(same, same)) is None
    with pytest.raises(ValueError, match="no finite value"):
        interval([[float("nan")]])


def test_scenes_as_a_level_widen_the_interval_only_when_scenes_differ():
    rng = np.random.default_rng(3)
    names = [f"s{i}" for i in range(5)]
    scenes = [[n for n in names for _ in range(200)]]
    # scenes that differ wholly (two always succeed, three never): the scene draw dominates, as a 5-scene list
    # has a mean of 2/5 with the spread of 5 draws of a 0/1 scene, sd sqrt(0.24 / 5) = 0.22
    split = [[1.0] * 400 + [0.0] * 600]
    flat = interval(split, n=3000)
    level = interval(split, n=3000, scenes=scenes)
    assert flat.high - flat.low < 0.07  # 1,000 episodes alone: the binomial interval, about +-0.03
    assert level.mean == pytest.approx(0.4) and level.low <= 0.05 and level.high >= 0.75
    # scenes alike (every episode iid): the scene level adds little (20 scenes, so the scenes' own spread is
    # estimated well enough to compare)
    many = [[f"s{i}" for i in range(20) for _ in range(50)]]
    alike = [list((rng.random(1000) < 0.4).astype(float))]
    a, b = interval(alike, n=3000), interval(alike, n=3000, scenes=many)
    assert (b.high - b.low) == pytest.approx(a.high - a.low, rel=0.25)


def test_scenes_are_drawn_within_their_room_type():
    # one scene a room type, constant values: every draw keeps one kitchen and one bathroom, so the mean is exact
    values, scenes = [[1.0] * 50 + [0.0] * 50], [["k1"] * 50 + ["b1"] * 50]
    kept = interval(values, scenes=scenes, stratum={"k1": "kitchen", "b1": "bathroom"})
    assert (kept.low, kept.high) == (0.5, 0.5)
    mixed = interval(values, scenes=scenes)  # one stratum: both may be drawn twice
    assert mixed.low == 0.0 and mixed.high == 1.0


def test_a_difference_shares_its_scene_draw():
    # A beats B by 0.1 in every scene, the scenes themselves differ a lot: shared draws cancel the scene effect
    scenes = [["s1"] * 40 + ["s2"] * 40 + ["s3"] * 40]
    a = [[1.0] * 40 + [0.5] * 40 + [0.2] * 40]
    b = [[0.9] * 40 + [0.4] * 40 + [0.1] * 40]
    d = difference(a, b, scenes_a=scenes, scenes_b=scenes)
    assert d.mean == pytest.approx(0.1) and d.low == pytest.approx(0.1) and d.high == pytest.approx(0.1)
    assert verdict(d) is True
    with pytest.raises(ValueError, match="one scene for every value"):
        interval(a, scenes=[["s1"]])
