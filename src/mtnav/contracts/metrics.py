"""The metric names every layer shares: the env's per-episode figures, the aggregates, the tables' columns.

Rates are fractions in [0, 1] (tables show them ×100). The field's names are ``success``, ``spl``, ``ep_length``,
``reward``; ours are the four meta-ability metrics of the paper (``ssr``, ``nsnpl``, ``rep``, ``cp``),
``rep_path`` (REP over moves only, reported beside the appendix's ``rep``) and ``episode_time``. The long-episode
subset ("L ≥ 5") carries the same names under ``LONG_PREFIX``.
"""

from __future__ import annotations

from collections.abc import Iterable

from mtnav.constants import ACTIONS

LONG_THRESHOLD = 5  # "L ≥ 5": episodes whose shortest path (nodes, Done included) is at least 5
LONG_PREFIX = f"GreaterThan/{LONG_THRESHOLD}/"

META_METRICS: tuple[str, ...] = ("ssr", "nsnpl", "rep", "cp")  # one per meta-ability (Table 5)
PAPER_METRICS: tuple[str, ...] = ("success", "spl", *META_METRICS)  # the six columns of the paper's tables
# The share of an episode's actions that were each action (``share/MoveAhead`` ...): what a learning curve needs
# to tell a run that turns in place from one that walks.
ACTION_SHARES: tuple[str, ...] = tuple(f"share/{a}" for a in ACTIONS)

RATES: tuple[str, ...] = ("success", "spl", "ssr", "nsnpl", "rep", "rep_path", "cp")  # fractions, shown ×100
EPISODE_FLOATS: tuple[str, ...] = (*RATES, "reward", "episode_time")  # the vector env's per-episode arrays
# Averaged over every episode of a group; NSNPL only over the episodes that saw their target.
# ``bump_loop``: the episode holds 20 or more colliding MoveAheads in a row (mtnav.env.metrics.BUMP_LOOP).
MEAN_KEYS: tuple[str, ...] = (*(k for k in RATES if k != "nsnpl"), "ep_length", "reward", "episode_time",
                              *ACTION_SHARES, "bump_loop")

LABELS: dict[str, str] = {"success": "SR", "spl": "SPL", "ssr": "SSR", "nsnpl": "NSNPL", "rep": "REP",
                          "rep_path": "REP_path", "cp": "CP"}


def columns(keys: Iterable[str]) -> tuple[tuple[str, str], ...]:
    """``(label, key)`` pairs of table columns, e.g. ``(("SR", "success"), ...)``."""
    return tuple((LABELS[k], k) for k in keys)


__all__ = ["ACTION_SHARES", "EPISODE_FLOATS", "LABELS", "LONG_PREFIX", "LONG_THRESHOLD", "MEAN_KEYS", "META_METRICS", "PAPER_METRICS",
           "RATES", "columns"]
