"""Aggregating per-episode metrics: ALL and L ≥ 5, broken down per target class, scene and room type.

Keys are :mod:`mtnav.contracts.metrics`'s: the field's (AllenAct/Habitat/SAVN) ``success``, ``spl``, ``ep_length``,
``reward``, the subset of long episodes under ``GreaterThan/5/<name>``, and ours, ``ssr``, ``nsnpl``, ``rep`` (the
appendix's formula), ``rep_path`` (revisits by moves only), ``cp`` and ``episode_time``. Results written before
``rep_path`` existed aggregate to ``None`` for it.
Every rate is a fraction in [0, 1]. A figure with no episode to average (no long episode, no episode that saw its
target for NSNPL) is ``None``, never 0, so it cannot pass for a measured value.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from mtnav.contracts import LONG_THRESHOLD, MEAN_KEYS
from mtnav.contracts.plugins import episode_metrics as plugin_metrics

BREAKDOWNS: tuple[str, ...] = ("target", "scene", "room_type")


def _mean(values: Sequence[float]) -> float | None:
    return float(sum(values) / len(values)) if values else None


def _undefined(value: float | None) -> bool:
    return value is None or math.isnan(float(value))


def group_summary(episodes: Sequence[dict]) -> dict:
    """Means over one group of per-episode metric dicts; NSNPL averages only the episodes that saw the target."""
    out: dict = {"count": len(episodes)}
    for key in (*MEAN_KEYS, *(m.name for m in plugin_metrics())):
        out[key] = _mean([float(e[key]) for e in episodes if key in e])
    seen = [float(e["nsnpl"]) for e in episodes if not _undefined(e["nsnpl"])]
    out["nsnpl"] = _mean(seen)
    out["nav_count"] = len(seen)
    return out


def summarize(episodes: Sequence[dict], threshold: int = LONG_THRESHOLD) -> dict:
    """ALL figures under plain names and the long-episode subset under ``GreaterThan/<threshold>/``."""
    out = group_summary(episodes)
    long = [e for e in episodes if e["best_length"] >= threshold]
    for key, value in group_summary(long).items():
        out[f"GreaterThan/{threshold}/{key}"] = value
    return out


def breakdown(episodes: Iterable[dict], by: str, threshold: int = LONG_THRESHOLD) -> dict[str, dict]:
    """One :func:`summarize` per value of ``by`` (``target``, ``scene`` or ``room_type``), keys sorted."""
    if by not in BREAKDOWNS:
        raise ValueError(f"unknown breakdown {by!r}: choose one of {', '.join(BREAKDOWNS)}")
    groups: dict[str, list[dict]] = {}
    for e in episodes:
        groups.setdefault(str(e[by]), []).append(e)
    return {name: summarize(groups[name], threshold) for name in sorted(groups)}


def aggregate(episodes: Sequence[dict], threshold: int = LONG_THRESHOLD) -> dict:
    """The summary and every breakdown of a list of per-episode metric dicts."""
    episodes = list(episodes)
    return {
        "summary": summarize(episodes, threshold),
        "breakdown": {by: breakdown(episodes, by, threshold) for by in BREAKDOWNS},
    }
