"""95 % intervals for figures measured over seeds and episodes, and the verdict on a claimed ordering.

A cell of a report is a mean over seeds of a mean over episodes. Both vary: another seed trains another agent,
other episodes test it differently. The interval here is a two-level (hierarchical) bootstrap: each replicate
draws the seeds with replacement and, within each drawn seed, its episodes with replacement, and takes the mean
over the drawn seeds of their episode means; the interval is the replicates' 2.5 and 97.5 percentiles. With one
seed it reduces to the ordinary bootstrap over episodes (and says nothing about seed-to-seed spread, which the
report states beside it).

With the episodes' scenes given, scenes are a third level (:func:`scene_replicates`): the test lists hold a few
scenes a room type (5 in iTHOR), and another set of scenes would test the agents differently too. Each replicate
then first draws, within each room type, as many scenes as it has, with replacement; the draw is shared by every
seed of the replicate (all seeds are tested on the same scenes), and the seeds are drawn as before. The episodes
are not resampled again within a scene: a scene's mean already carries its episodes' noise, and resampling both
would count it twice (on scenes that do not differ, the interval would come out about 1.5x too wide). The cell
is the mean over the drawn seeds of each seed's episode mean over the drawn scenes.

A claim "A > B" is judged on the bootstrap distribution of mean(A) − mean(B), A and B resampled independently
(with scenes, one scene draw for both: they were tested on the same scenes, so a hard scene is hard for both):
reproduced when its whole interval is above 0, not reproduced when the whole interval is at or below 0,
inconclusive otherwise.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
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


Scenes = Sequence[Sequence[str]]  # each seed's episodes' scenes, parallel to its values


def draw_scenes(names: Sequence[str], stratum: Mapping[str, str], n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, len(names))`` counts: how often each replicate drew each scene, drawing within each stratum (room
    type) as many scenes as it has, with replacement."""
    counts = np.zeros((n, len(names)))
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        groups.setdefault(stratum.get(name, ""), []).append(i)
    for members in groups.values():
        picks = np.asarray(members)[rng.integers(0, len(members), size=(n, len(members)))]
        np.add.at(counts, (np.arange(n)[:, None], picks), 1.0)
    return counts


def scene_replicates(per_seed: Sequence[Sequence[float]], scenes: Scenes, names: Sequence[str], counts: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
    """Replicates over seeds and the shared scene draw ``counts`` over ``names`` of the mean over seeds of the
    episode mean (episodes weighted as drawn with their scene)."""
    n, k = counts.shape[0], len(per_seed)
    index = {name: i for i, name in enumerate(names)}
    seed_means = np.empty((k, n))  # [seed, replicate]: the seed's episode mean over the replicate's scenes
    for j, (values, where) in enumerate(zip(per_seed, scenes)):
        where = np.asarray([index[s] for s in where])
        sums = np.bincount(where, weights=np.asarray(values, float), minlength=len(names))
        sizes = np.bincount(where, minlength=len(names)).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            seed_means[j] = (counts @ sums) / (counts @ sizes)  # nan where the draw holds none of its scenes
    picks = rng.integers(0, k, size=(n, k))
    return np.nanmean(seed_means[picks, np.arange(n)[:, None]], axis=1)


def _clean_scenes(per_seed: Sequence[Sequence[float]], scenes: Scenes) -> tuple[list[np.ndarray], list[list[str]]]:
    if len(per_seed) != len(scenes) or any(len(v) != len(s) for v, s in zip(per_seed, scenes)):
        raise ValueError("scenes must give one scene for every value of every seed")
    vals, where = [], []
    for v, s in zip(per_seed, scenes):
        keep = [i for i, x in enumerate(v) if x is not None and np.isfinite(x)]
        if keep:
            vals.append(np.asarray([v[i] for i in keep], float))
            where.append([s[i] for i in keep])
    if not vals:
        raise ValueError("no finite value to take an interval of")
    return vals, where


def _levels(per_seed: Sequence[Sequence[float]], scenes: Scenes | None, stratum: Mapping[str, str] | None,
            n: int, rng: np.random.Generator, counts: tuple[list[str], np.ndarray] | None = None) -> np.ndarray:
    """Replicates with scenes as a level when ``scenes`` is given, else the two-level ones."""
    if scenes is None:
        return replicates(per_seed, n, rng)
    vals, where = _clean_scenes(per_seed, scenes)
    if counts is None:
        names = sorted({s for w in where for s in w})
        counts = (names, draw_scenes(names, stratum or {}, n, rng))
    return scene_replicates(vals, where, counts[0], counts[1], rng)


def interval(per_seed: Sequence[Sequence[float]], n: int = DEFAULT_REPLICATES, level: float = 0.95,
             rng: np.random.Generator | None = None, scenes: Scenes | None = None,
             stratum: Mapping[str, str] | None = None) -> Interval:
    """The mean over seeds of the episode means, with its bootstrap interval (scenes a level when given, drawn
    within the strata ``stratum`` maps them to)."""
    seeds = _clean(per_seed)
    reps = _levels(per_seed, scenes, stratum, n, rng or np.random.default_rng(0)) if scenes else replicates(seeds, n, rng)
    tail = (1.0 - level) / 2.0
    return Interval(float(np.mean([s.mean() for s in seeds])), float(np.quantile(reps, tail)),
                    float(np.quantile(reps, 1.0 - tail)), len(seeds), int(sum(len(s) for s in seeds)))


def difference(a: Sequence[Sequence[float]], b: Sequence[Sequence[float]], n: int = DEFAULT_REPLICATES,
               level: float = 0.95, rng: np.random.Generator | None = None, scenes_a: Scenes | None = None,
               scenes_b: Scenes | None = None, stratum: Mapping[str, str] | None = None) -> Interval:
    """mean(a) − mean(b) with the interval of the independent bootstrap of both; with both sides' scenes, the
    scenes are a level, drawn once for both sides."""
    rng = rng or np.random.default_rng(0)
    sa, sb = _clean(a), _clean(b)
    if scenes_a is not None and scenes_b is not None:
        names = sorted({s for w in (*scenes_a, *scenes_b) for s in w})
        shared = (names, draw_scenes(names, stratum or {}, n, rng))
        reps = _levels(a, scenes_a, stratum, n, rng, shared) - _levels(b, scenes_b, stratum, n, rng, shared)
    else:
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
