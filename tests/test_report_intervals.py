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
