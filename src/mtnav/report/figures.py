"""The report's plots: per-target comparisons (the paper's Figures 4 and 7), the ablation, learning curves, and
the Figure-6 trajectory of one recorded episode with the phase summary over all recorded ones."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mtnav.report import paper  # noqa: E402
from mtnav.report.tables import Cell, Table  # noqa: E402
from mtnav.viz import curves as viz_curves  # noqa: E402
from mtnav.viz.topdown import save_png  # noqa: E402

OURS = {"doa": "#4C72B0", "mt": "#DD8452"}


def _column(table: Table, name: str, source: str = "ours") -> tuple[list[str], list[Cell | float | None]]:
    j = table.columns.index(name)
    rows = [r for r in table.rows if r.source == source]
    return [r.label for r in rows], [r.cells[j] for r in rows]


def per_target_figure(path: Path, doa: dict[str, Cell], mt: dict[str, Cell], title: str,
                      paper_key: str | None = None) -> Path:
    """Bars of one figure per target class, DOA beside MT (ours, with seed std), the paper's (``paper_key`` of
    Tables 10/11) as markers."""
    targets = sorted(set(doa) | set(mt))
    x = np.arange(len(targets))
    fig, ax = plt.subplots(figsize=(max(6.0, 0.45 * len(targets) + 2), 3.4), dpi=110)
    for k, (name, cells) in enumerate((("DOA", doa), ("MT", mt))):
        means = [cells[t].mean if t in cells and cells[t].mean is not None else np.nan for t in targets]
        errs = [cells[t].std if t in cells and cells[t].std is not None else 0.0 for t in targets]
        ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=errs, capsize=2, color=OURS[name.lower()],
               label=f"{name} (ours)")
        if paper_key:
            ref = paper.TABLE10 if name == "DOA" else paper.TABLE11
            vals = [ref.get(t, {}).get(paper_key, np.nan) for t in targets]
            ax.scatter(x + (k - 0.5) * 0.38, vals, marker="_", s=120, color="black", zorder=5,
                       label="paper" if k == 0 else None)
    ax.set_xticks(x, targets, rotation=60, ha="right", fontsize=7)
    ax.set_ylabel(title, fontsize=8)
    ax.set_title(f"{title} per target class (iTHOR test)", fontsize=9)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    return save_png(fig, path)


def ablation_figure(path: Path, table: Table) -> Path:
    """Table 1 as bars: SR and SPL of each thinking prefix (ours ± std), the paper's as markers."""
    labels, sr = _column(table, "SR")
    _, spl = _column(table, "SPL")
    _, psr = _column(table, "SR", "paper")
    _, pspl = _column(table, "SPL", "paper")
    x = np.arange(len(labels))
    fig, ax = plt.subplots(figsize=(6.4, 3.2), dpi=110)
    for k, (name, cells, ref) in enumerate((("SR", sr, psr), ("SPL", spl, pspl))):
        means = [c.mean if isinstance(c, Cell) and c.mean is not None else np.nan for c in cells]
        errs = [c.std if isinstance(c, Cell) and c.std is not None else 0.0 for c in cells]
        ax.bar(x + (k - 0.5) * 0.38, means, 0.38, yerr=errs, capsize=3, label=f"{name} (ours)")
        ax.scatter(x + (k - 0.5) * 0.38, [v if v is not None else np.nan for v in ref], marker="_", s=160,
                   color="black", zorder=5, label="paper" if k == 0 else None)
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_ylabel("%", fontsize=8)
    ax.set_title("Thinking ablation (Table 1), iTHOR test", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return save_png(fig, path)


def learning_curves(path: Path, runs: dict[str, list[Path]], levels: dict[str, dict[str, float]] | None = None
                    ) -> tuple[Path | None, dict[str, Any]]:
    """Validation SR and SPL against training steps for each experiment (mean over seeds, band: min-max), with
    the evaluated level of the agents that do not train; the PNG and the curves' numbers."""
    return viz_curves.curve_panels(path, runs, levels=levels, title="Validation during training (mean over "
                                   "seeds; band: min-max)")


def pick_episode(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """The Figure-6 episode: the longest successful one that saw its target after a search (else the longest)."""
    def score(e: dict[str, Any]) -> tuple:
        steps = e.get("steps", {})
        conf = steps.get("target_conf", [])
        first = next((i for i, c in enumerate(conf) if c > 0.4), -1)
        return (bool(e.get("success")), first > 0, min(int(e["ep_length"]), 60))
    return max(episodes, key=score)


def episode_figures(folder: Path, recorded: dict[str, Any], phases: dict[str, Any], data: Path) -> list[Path]:
    """Figure 6 (PNG and GIF) for one recorded episode, and the chart of the per-phase summary ``phases`` of all
    recorded episodes (:func:`mtnav.viz.activations.phase_summary`)."""
    from mtnav.offline.reader import OfflineDataset
    from mtnav.viz.activations import save_summary_png
    from mtnav.viz.episode import RecordedEpisode, scene_map
    from mtnav.viz.trajectory import save_episode_png
    from mtnav.viz.video import save_episode_video

    chosen = pick_episode(recorded["episodes"])
    ep = RecordedEpisode.from_dict(chosen, f"episode {chosen['episode_id']}")
    scene = scene_map(OfflineDataset(data).open_scene(ep.scene, with_features=False))
    written = [save_episode_png(folder / "figure6_trajectory.png", ep, scene),
               save_episode_video(folder / "figure6_episode.gif", ep, scene, fps=4.0)]
    written.append(save_summary_png(folder / "thinking_phases.png", phases))
    return written
