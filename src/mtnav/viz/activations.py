"""Which thinking leads in which phase, over many recorded episodes (the paper's appendix F, as numbers).

A step ``t`` (the action taken from state ``t``) is in the **search** phase while the target has not been seen
(``t < first_seen``, or the episode never sees it) and in the **navigate** phase from ``first_seen`` on — the
phases NSNPL uses. Per phase the table gives:

- ``mean``: each thinking's mean activation over all steps of the phase, pooled across episodes (a long episode
  weighs more, as it has more decisions);
- ``dominant``: the fraction of the phase's steps at which each thinking is the most active. The thinkings'
  raw scales differ by orders of magnitude (an untrained intuition map sits far above the rest), so a raw argmax
  would name one thinking everywhere; by default each thinking's series is standardised within its episode
  (z-score; a constant series is 0 throughout) and the dominant one is the highest above its own usual level.
  ``scale="raw"`` compares raw values instead. A step where no thinking is strictly highest (e.g. every step of
  a one-step episode, where all standardised values are 0) leads nobody: ``tied`` counts those, so each phase's
  ``dominant`` shares plus ``tied`` make 1.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mtnav.errors import OptionError
from mtnav.viz.topdown import save_png
from mtnav.viz.episode import RecordedEpisode, RecordingError, thinking_cmap

PHASES = ("search", "navigate")
SCALES = ("zscore", "raw")


def _standardise(values: np.ndarray, scale: str) -> np.ndarray:
    if scale == "raw":
        return values
    sd = float(values.std())
    return np.zeros_like(values) if sd < 1e-12 else (values - values.mean()) / sd


def phase_summary(episodes: Iterable[RecordedEpisode | dict[str, Any]], thinkings: Sequence[str] | None = None,
                  scale: str = "zscore", where: str = "results") -> dict[str, Any]:
    """The per-phase table (see the module docstring) of recorded episodes (``RecordedEpisode`` or results dicts)."""
    if scale not in SCALES:
        raise OptionError(f"scale must be one of {', '.join(SCALES)}, got {scale!r}")
    eps = [e if isinstance(e, RecordedEpisode) else RecordedEpisode.from_dict(e, where) for e in episodes]
    with_acts = [e for e in eps if e.activations]
    if not with_acts:
        raise RecordingError(f"{where}: none of its {len(eps)} episode(s) has recorded activations "
                             "(evaluate a model checkpoint with record=True)")
    names = list(thinkings) if thinkings is not None else list(with_acts[0].activations)
    if not names:
        raise OptionError("choose at least one thinking")
    for e in with_acts:
        missing = [n for n in names if n not in e.activations]
        if missing:
            raise RecordingError(f"{where}: episode {e.episode_id} has no activations for {missing[0]!r}")
    sums = {p: np.zeros(len(names)) for p in PHASES}
    wins = {p: np.zeros(len(names), np.int64) for p in PHASES}
    counts = dict.fromkeys(PHASES, 0)
    ties = dict.fromkeys(PHASES, 0)
    for e in with_acts:
        raw = np.stack([e.activations[n] for n in names])  # (K, L)
        z = np.stack([_standardise(r, scale) for r in raw])
        lead = np.argmax(z, axis=0)
        top2 = np.sort(z, axis=0)[-2:] if len(names) > 1 else None
        unique = np.ones(e.length, bool) if top2 is None else top2[1] - top2[0] > 1e-9
        nav = np.arange(e.length) >= e.first_seen if e.first_seen >= 0 else np.zeros(e.length, bool)
        for phase, sel in (("search", ~nav), ("navigate", nav)):
            counts[phase] += int(sel.sum())
            sums[phase] += raw[:, sel].sum(axis=1)
            wins[phase] += np.bincount(lead[sel & unique], minlength=len(names))
            ties[phase] += int((sel & ~unique).sum())
    table: dict[str, Any] = {"episodes": len(with_acts), "skipped_without_activations": len(eps) - len(with_acts),
                             "thinkings": names, "scale": scale, "steps": counts,
                             "mean": {}, "dominant": {}, "tied": {}}
    for phase in PHASES:
        n = counts[phase]
        table["mean"][phase] = {k: (float(sums[phase][i] / n) if n else None) for i, k in enumerate(names)}
        table["dominant"][phase] = {k: (float(wins[phase][i] / n) if n else None) for i, k in enumerate(names)}
        table["tied"][phase] = float(ties[phase] / n) if n else None
    return table


def format_summary(table: dict[str, Any]) -> str:
    """The table as text: one row per thinking, mean activation and dominance share per phase."""

    def cell(value: float | None, percent: bool = False) -> str:
        text = "-" if value is None else (f"{100 * value:.1f} %" if percent else f"{value:.4g}")
        return f"{text:>16}"

    head = f"{'thinking':<14}" + "".join(f"{'mean ' + p:>16}" for p in PHASES) + "".join(
        f"{'leads ' + p:>16}" for p in PHASES)
    lines = [f"{table['episodes']} episode(s); steps: " + ", ".join(f"{p} {table['steps'][p]}" for p in PHASES)
             + f"; dominance by {table['scale']}", head, "-" * len(head)]
    for k in table["thinkings"]:
        lines.append(f"{k:<14}" + "".join(cell(table["mean"][p][k]) for p in PHASES)
                     + "".join(cell(table["dominant"][p][k], True) for p in PHASES))
    lines.append(f"{'(tied)':<14}{'':>32}" + "".join(cell(table["tied"][p], True) for p in PHASES))
    return "\n".join(lines)


def save_summary_png(path: str | Path, table: dict[str, Any]) -> Path:
    """A two-panel bar chart of the table (mean activation, share of steps led), per phase; atomic write."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = table["thinkings"]
    x = np.arange(len(PHASES))
    width = 0.8 / len(names)
    fig, axes = plt.subplots(1, 2, figsize=(8.5, 3.4), dpi=100)
    try:
        for panel, key, label in ((axes[0], "mean", "mean activation (XT_c)"),
                                  (axes[1], "dominant", "share of steps it leads")):
            for i, k in enumerate(names):
                vals = [table[key][p][k] or 0.0 for p in PHASES]
                panel.bar(x + (i - (len(names) - 1) / 2) * width, vals, width,
                          color=plt.get_cmap(thinking_cmap(k, i))(0.7), label=k, gid=f"{key}:{k}")
            panel.set_xticks(x, [f"{p}\n({table['steps'][p]} steps)" for p in PHASES], fontsize=8)
            panel.set_title(label, fontsize=9)
            panel.tick_params(labelsize=7)
        axes[1].set_ylim(0, 1)
        axes[1].legend(fontsize=7, frameon=False, loc="upper left", bbox_to_anchor=(1.0, 1.0))
        fig.suptitle(f"thinking activity by phase over {table['episodes']} episode(s)", fontsize=9)
        fig.tight_layout()
    except BaseException:
        plt.close(fig)
        raise
    return save_png(fig, path)
