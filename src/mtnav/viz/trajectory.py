"""The paper's Figure 6 for one recorded episode: each thinking's activation over the steps, above the path.

Layout (the paper's): one column per thinking. On top, the line chart of that thinking's per-step mean ``XT_c``
with a blue star at its peak step and a dashed line where the target is first seen (start of "navigate to");
below, the top-down map with the trajectory, one arrow per step whose colour depth is that thinking's activation
at the step, normalised to the episode's own range per thinking (the thinkings' scales differ, and the paper's
figure shows depth within a thinking, not across), and the same blue star at the peak step's position. A move
that succeeds is an arrow from cell to cell; a turn, look or Done a short arrow along the heading after it; a
collision a red cross. Start: green circle; end: black square; the goal's instances: red outlines. An episode
recorded without activations (random, oracle) gets one map with plain arrows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from mtnav.viz.episode import RecordedEpisode, RecordingError, thinking_cmap  # noqa: E402
from mtnav.viz.topdown import draw_scene, save_png  # noqa: E402
from mtnav.world.scene import Scene  # noqa: E402

PEAK_COLOUR = "#1f4fff"  # the paper's blue pentagram
TURN_ARROW = 0.14  # metres: the arrow drawn for a step that does not move


def normalised(values: np.ndarray) -> np.ndarray:
    """Values scaled to [0, 1] over the episode; a constant series is 0.5 throughout."""
    lo, hi = float(np.min(values)), float(np.max(values))
    if not math.isfinite(hi - lo) or hi - lo < 1e-12:
        return np.full(len(values), 0.5)
    return (values - lo) / (hi - lo)


def step_arrows(ep: RecordedEpisode) -> tuple[np.ndarray, np.ndarray]:
    """(L, 2) arrow tails and (L, 2) vectors in metres, one per action (see the module docstring)."""
    poses = ep.poses
    tails = poses[:-1, :2].copy()
    vec = poses[1:, :2] - poses[:-1, :2]
    still = np.linalg.norm(vec, axis=1) < 1e-6
    heading = np.radians(poses[1:, 2])  # 0 = +z, 90 = +x
    vec[still, 0] = TURN_ARROW * np.sin(heading[still])
    vec[still, 1] = TURN_ARROW * np.cos(heading[still])
    return tails, vec


def _draw_path(ax: plt.Axes, ep: RecordedEpisode, colours: Sequence | np.ndarray, peak: int | None) -> None:
    tails, vec = step_arrows(ep)
    ax.quiver(tails[:, 0], tails[:, 1], vec[:, 0], vec[:, 1], color=colours, angles="xy", scale_units="xy",
              scale=1.0, width=0.012, headwidth=3.5, headlength=4, zorder=6)
    poses = ep.poses
    hit = np.flatnonzero(ep.collided)
    if len(hit):
        ax.scatter(poses[hit, 0], poses[hit, 1], marker="x", c="red", s=22, lw=1.2, zorder=7)
    ax.scatter([poses[0, 0]], [poses[0, 1]], marker="o", s=50, c="limegreen", edgecolors="black", zorder=8)
    ax.scatter([poses[-1, 0]], [poses[-1, 1]], marker="s", s=40, c="black", zorder=8)
    if peak is not None:
        ax.scatter([tails[peak, 0]], [tails[peak, 1]], marker="*", s=160, c=PEAK_COLOUR, edgecolors="white",
                   lw=0.6, zorder=9)


def _crop(ax: plt.Axes, ep: RecordedEpisode, scene: Scene, margin: float = 1.0) -> None:
    """Zoom to the path (plus a margin) inside the floor: the paper's maps show the part of the room used."""
    p = ep.poses[:, :2]
    x0, z0, x1, z1 = scene.floor
    ax.set_xlim(max(x0 - 0.25, p[:, 0].min() - margin), min(x1 + 0.25, p[:, 0].max() + margin))
    ax.set_ylim(max(z0 - 0.25, p[:, 1].min() - margin), min(z1 + 0.25, p[:, 1].max() + margin))


def episode_figure(ep: RecordedEpisode, scene: Scene, thinkings: Sequence[str] | None = None,
                   crop: bool = True) -> Figure:
    """The Figure-6 drawing of ``ep`` on ``scene`` (``thinkings``: which columns; default all recorded)."""
    names = list(ep.activations) if thinkings is None else list(thinkings)
    unknown = [n for n in names if n not in ep.activations]
    if unknown:
        raise RecordingError(f"episode {ep.episode_id}: no recorded activations for thinking {unknown[0]!r} "
                         f"(recorded: {', '.join(ep.activations) or 'none'})")
    cols = max(1, len(names))
    fig, axes = plt.subplots(2, cols, figsize=(3.3 * cols, 6.2), dpi=100, squeeze=False,
                             gridspec_kw={"height_ratios": [1, 2.2]})
    goal = ep.goal_ids(scene)
    steps = np.arange(ep.length)
    outcome = "success" if ep.success else "failure"
    spl = "-" if math.isnan(ep.spl) else f"{100 * ep.spl:.1f}"
    seen = "never seen" if ep.first_seen < 0 else f"first seen at step {ep.first_seen}"
    fig.suptitle(f"{ep.scene} · episode {ep.episode_id} · target {ep.target} · {outcome} · SPL {spl} · "
                 f"{ep.length} steps · {seen}", fontsize=9)
    if not names:
        axes[0, 0].axis("off")
        axes[0, 0].text(0.5, 0.5, "no activations recorded (this agent exposes none)", ha="center", va="center",
                        fontsize=8, transform=axes[0, 0].transAxes)
        draw_scene(axes[1, 0], scene, highlight=goal, label_targets=False)
        _draw_path(axes[1, 0], ep, ["#333333"] * ep.length, None)
        if crop:
            _crop(axes[1, 0], ep, scene)
    for j, name in enumerate(names):
        values = ep.activations[name]
        cmap = plt.get_cmap(thinking_cmap(name, j))
        peak = int(np.argmax(values))
        top, bottom = axes[0, j], axes[1, j]
        top.plot(steps, values, color=cmap(0.8), lw=1.4, gid=f"activation:{name}")
        top.scatter([peak], [values[peak]], marker="*", s=130, c=PEAK_COLOUR, zorder=5)
        if ep.first_seen >= 0:
            top.axvline(ep.first_seen, color="0.4", ls="--", lw=0.8)
        top.set_title(f"{name} thinking (peak at step {peak})", fontsize=8)
        top.set_xlabel("step", fontsize=7)
        top.set_ylabel("mean XT_c", fontsize=7)
        top.tick_params(labelsize=6)
        top.set_xlim(-0.5, max(ep.length - 0.5, 0.5))
        draw_scene(bottom, scene, highlight=goal, label_targets=False)
        _draw_path(bottom, ep, cmap(0.2 + 0.8 * normalised(values)), peak)
        if crop:
            _crop(bottom, ep, scene)
        bottom.tick_params(labelsize=6)
        bottom.set_xlabel("x (m)", fontsize=7)
        bottom.set_ylabel("z (m)" if j == 0 else "", fontsize=7)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    return fig


def save_episode_png(path: str | Path, ep: RecordedEpisode, scene: Scene, thinkings: Sequence[str] | None = None,
                     crop: bool = True) -> Path:
    """Write the Figure-6 drawing of ``ep`` as a PNG (atomically) and return its path."""
    return save_png(episode_figure(ep, scene, thinkings, crop), path)


__all__ = ["episode_figure", "save_episode_png", "step_arrows", "normalised"]
