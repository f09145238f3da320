"""95 % intervals for figures measured over seeds and episodes, and the verdict on a claimed ordering.

A cell of a report is a mean over seeds of a mean over episodes. Both vary: another seed trains another agent,
other episodes test it differently. The interval here is a two-level (hierarchical) bootstrap: each replicate
draws the seeds with replacement and, within each drawn seed, its episodes with replacement, and takes the mean
over the drawn seeds of their episode means; the interval is the replicates' 2.5 and 97.5 percentiles. With one
seed it reduces to the ordinary bootstrap over episodes (and says nothing about seed-to-seed spread, which the
report states beside it).

A claim "A > B" is judged on the bootstrap distribution of mean(A) − mean(B), A and B resampled independently:
reproduced when its whole interval is above 0, not reproduced when the whole interval is at or below 0,
inconclusive otherwise.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_REPLICATES = 2000


@dataclass(frozen=True)
class Interval:
    mean: float
    low: float
    high: float
    seeds: int
    episodes: int

    def as_dict(self) -> dict[str, float | int]:
        return {"mean": self.mean, "low": self.low, "high": self.high, "seeds": self.seeds,
                "episodes": self.episodes}


def _clean(per_seed: Sequence[Sequence[float]]) -> list[np.ndarray]:
    out = [np.asarray([v for v in seed if v is not None and np.isfinite(v)], float) for seed in per_seed]
    out = [s for s in out if len(s)]
    if not out:
        raise ValueError("no finite value to take an interval of")
    return out


def replicates(per_seed: Sequence[Sequence[float]], n: int = DEFAULT_REPLICATES,
               rng: np.random.Generator | None = None) -> np.ndarray:
    """``n`` two-level bootstrap replicates of the mean over seeds of the mean over episodes.

    Vectorised: for every seed, ``n x k`` episode resamples are drawn at once (one per replicate and draw slot, so a
    seed drawn twice in one replicate gets two independent resamples), then each replicate averages the slots'
    means of the seeds it drew.
    """
    rng = rng or np.random.default_rng(0)
    seeds = _clean(per_seed)
    k = len(seeds)
    picks = rng.integers(0, k, size=(n, k))
    slot_means = np.empty((k, n, k))  # [seed, replicate, slot]: a resample mean of that seed's episodes
    for j, values in enumerate(seeds):
        slot_means[j] = values[rng.integers(0, len(values), size=(n, k, len(values)))].mean(-1)
    chosen = slot_means[picks, np.arange(n)[:, None], np.arange(k)[None, :]]  # (n, k)
    return chosen.mean(1)


def interval(per_seed: Sequence[Sequence[float]], n: int = DEFAULT_REPLICATES, level: float = 0.95,
             rng: np.random.Generator | None = None) -> Interval:
    """The mean over seeds of the episode means, with its two-level bootstrap interval."""
    seeds = _clean(per_seed)
    reps = replicates(seeds, n, rng)
    tail = (1.0 - level) / 2.0
    return Interval(float(np.mean([s.mean() for s in seeds])), float(np.quantile(reps, tail)),
                    float(np.quantile(reps, 1.0 - tail)), len(seeds), int(sum(len(s) for s in seeds)))


def difference(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]], n: int = DEFAULT_REPLICATES,
               level: float = 0.95, rng: np.random.Generator | None = None) -> Interval:
    """mean(a) − mean(b) with the interval of the independent bootstrap of both."""
    rng = rng or np.random.default_rng(0)
    sa, sb = _clean(a), _clean(b)
    reps = replicates(sa, n, rng) - replicates(sb, n, rng)
    tail = (1.0 - level) / 2.0
    mean = float(np.mean([s.mean() for s in sa]) - np.mean([s.mean() for s in sb]))
    return Interval(mean, float(np.quantile(reps, tail)), float(np.quantile(reps, 1.0 - tail)),
                    min(len(sa), len(sb)), int(sum(map(len, sa)) + sum(map(len, sb))))


def verdict(diff: Interval) -> bool | None:
    """True: the claimed "first > second" holds (interval above 0); False: it is contradicted; None: open."""
    if diff.low > 0:
        return True
    if diff.high <= 0:
        return False
    return None
