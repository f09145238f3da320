"""A claim's verdict in two parts, on seeds as the unit: its direction and its size.

An agent's test score varies far more from one training seed to the next than from one test episode to the next
(our MT: 76-86 % SR over three seeds, a binomial SE of 1.3 points on 1,000 episodes). So the unit of a comparison is
the seed. Two rows are compared on the seeds both trained, paired by seed: ``d_s = score_A(s) - score_B(s)``, and the
interval is Student's t on those differences, ``mean(d) +- t(0.975, k - 1) * sd(d) / sqrt(k)``. Each score is the
seed's mean over its test episodes, so the episodes' noise is inside ``sd(d)`` too. (The runs of two rows share
nothing but the seed number, so pairing only matches units; it does not assume a correlation.)

Why not the percentile bootstrap that the report used before: over 3 seeds it can draw only 10 distinct means, its
interval is about the range of the 3 values, and :func:`coverage` measures what that costs: on synthetic rows with a
known difference it covers it in about 75 % of trials at 3 seeds where it claims 95 % (the t-interval: 95 %).

- **Direction** (``reproduced`` / ``contradicted`` / ``inconclusive``): the interval excludes 0 on the paper's side /
  on the other side / contains 0.
- **Size** (``consistent`` / ``ours larger`` / ``ours smaller``): the paper's own difference lies inside our interval,
  or above or below it (``-`` where the paper prints no figure).
- **Detectable**: the smallest true difference that ``k`` seeds of this spread would find with 80 % power in a
  two-sided 5 % test, ``(t(0.975, k-1) + t(0.80, k-1)) * sd(d) / sqrt(k)``; and how many seeds the paper's
  difference would need. So "inconclusive" says whether more seeds could decide it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import stats

LEVEL = 0.95
POWER = 0.80
MAX_SEEDS = 50  # "needs more than 50 seeds": beyond what a comparison here can train


@dataclass(frozen=True)
class Paired:
    """The paired difference of two rows over the seeds both have."""

    mean: float
    low: float | None  # None with one seed (no spread to estimate)
    high: float | None
    seeds: tuple[int, ...]
    sd: float | None
    detectable: float | None  # the smallest difference these seeds detect (80 % power, 5 % two-sided)

    @property
    def k(self) -> int:
        return len(self.seeds)


def paired(a: Mapping[int, float], b: Mapping[int, float], level: float = LEVEL) -> Paired | None:
    """``a - b`` paired by seed (None where the rows share no seed)."""
    seeds = tuple(sorted(set(a) & set(b)))
    if not seeds:
        return None
    d = np.asarray([a[s] - b[s] for s in seeds], float)
    mean = float(d.mean())
    if len(d) < 2:
        return Paired(mean, None, None, seeds, None, None)
    sd = float(d.std(ddof=1))
    se = sd / math.sqrt(len(d))
    half = float(stats.t.ppf(0.5 + level / 2, len(d) - 1)) * se
    return Paired(mean, mean - half, mean + half, seeds, sd, detectable(sd, len(d), level))


def detectable(sd: float, k: int, level: float = LEVEL, power: float = POWER) -> float:
    """The smallest true difference ``k`` seeds with paired spread ``sd`` detect (power ``power``, two-sided)."""
    return float((stats.t.ppf(0.5 + level / 2, k - 1) + stats.t.ppf(power, k - 1)) * sd / math.sqrt(k))


def seeds_needed(sd: float | None, delta: float | None, level: float = LEVEL, power: float = POWER) -> int | None:
    """How many paired seeds detect a true difference ``delta`` at this spread (None: unknown; MAX_SEEDS + 1: more
    than MAX_SEEDS)."""
    if sd is None or delta is None or delta == 0:
        return None
    if sd == 0:
        return 2
    for k in range(2, MAX_SEEDS + 1):
        if detectable(sd, k, level, power) <= abs(delta):
            return k
    return MAX_SEEDS + 1


def direction(p: Paired | None) -> str:
    """The claimed direction (``p`` is oriented so that a positive difference is the paper's side)."""
    if p is None:
        return "missing"
    if p.low is None:
        return "inconclusive"  # one seed: no interval
    if p.low > 0:
        return "reproduced"
    if p.high < 0:
        return "contradicted"
    return "inconclusive"


def size(p: Paired | None, paper: float | None) -> str:
    """Whether the paper's difference (same orientation) lies in our interval."""
    if p is None or paper is None or p.low is None:
        return "-"
    if paper < p.low:
        return "ours larger"
    if paper > p.high:
        return "ours smaller"
    return "consistent"


def coverage(k: int, trials: int = 4000, level: float = LEVEL, seed: int = 0) -> dict[str, float]:
    """How often each interval covers a known difference on synthetic rows of ``k`` seeds.

    Each row's seed scores are drawn as ours are: a mixture in which a seed either learns (mean 75, sd 5) or sits on
    a plateau 35 points lower (probability 1/3, as 5 of our 9 peer seeds did at 3-4M steps), plus the test episodes'
    binomial noise (1,000 episodes). Row A is row B shifted by 8 points. Returns the share of trials whose interval
    held the true difference, for the paired t-interval and for the percentile bootstrap over seeds (2,000
    resamples), the report's method before."""
    rng = np.random.default_rng(seed)

    def row(shift: float) -> np.ndarray:
        learns = rng.random((trials, k)) >= 1 / 3
        true = np.where(learns, 75.0, 40.0) + rng.normal(0, 5, (trials, k)) + shift
        p = np.clip(true / 100, 0, 1)
        return 100 * rng.binomial(1000, p) / 1000

    a, b = row(8.0), row(0.0)
    expected = 8.0  # E[A] - E[B]: the mixture is the same for both rows
    d = a - b
    half = stats.t.ppf(0.5 + level / 2, k - 1) * d.std(axis=1, ddof=1) / math.sqrt(k)
    t_cover = float(np.mean(np.abs(d.mean(axis=1) - expected) <= half))
    picks = rng.integers(0, k, size=(trials, 2000, k))
    boot = np.take_along_axis(d[:, None, :].repeat(2000, 1), picks, axis=2).mean(-1)
    tail = (1 - level) / 2
    low, high = np.quantile(boot, tail, axis=1), np.quantile(boot, 1 - tail, axis=1)
    b_cover = float(np.mean((low <= expected) & (expected <= high)))
    return {"seeds": k, "t_interval": round(t_cover, 3), "bootstrap": round(b_cover, 3), "trials": trials}


__all__ = ["LEVEL", "Paired", "coverage", "detectable", "direction", "paired", "seeds_needed", "size"]
