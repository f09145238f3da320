"""An animation of a recorded episode: a synthetic view of each state beside the map with the path so far.

One frame per state (L + 1: the start, then after each action). The view is ``FrameRenderer``'s picture of the
state, ray cast from the scene's geometry and coloured by surface class — an illustration of where the agent
looks, not the features it was given (the frame says so). The caption names the action that led to the frame,
whether it collided, and the classes the agent was shown detections of at that state. The static map is drawn
once and only the path, the view cone and the texts change per frame, so a 100-step episode takes seconds.
GIF through imageio's Pillow plugin; MP4 only where an ffmpeg backend (``imageio-ffmpeg``) is installed.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from mtnav.constants import ACTIONS, DONE, FIELD_OF_VIEW, VISIBILITY_DISTANCE  # noqa: E402
from mtnav.errors import OptionError
from mtnav.fileio import atomic_path  # noqa: E402
from mtnav.viz.episode import RecordedEpisode  # noqa: E402
from mtnav.viz.topdown import draw_scene  # noqa: E402
from mtnav.world.scene import Scene  # noqa: E402

VIDEO_FORMATS = ("gif", "mp4")


def _cone(pose: np.ndarray) -> np.ndarray:
    x, z, heading, half = pose[0], pose[1], math.radians(pose[2]), math.radians(FIELD_OF_VIEW / 2)
    a = heading - half + 2 * half * np.arange(17) / 16
    return np.vstack([[x, z], np.c_[x + VISIBILITY_DISTANCE * np.sin(a), z + VISIBILITY_DISTANCE * np.cos(a)]])


def caption(ep: RecordedEpisode, t: int) -> str:
    """What frame ``t`` (a state index, 0..L) shows: the action into it and what the agent detected there."""
    if t == 0:
        head = f"step 0/{ep.length}: start"
    else:
        a = int(ep.actions[t - 1])
        head = f"step {t}/{ep.length}: {ACTIONS[a]}" + (" (collided)" if ep.collided[t - 1] else "")
    if t < ep.length:
        seen = ep.detected[t]
    elif int(ep.actions[-1]) == DONE or ep.collided[-1]:
        seen = ep.detected[-1]  # the state did not change with the last action
    else:
        return head + " | detections: (not observed: the episode ended)"
    shown = ", ".join(seen[:6]) + (f" +{len(seen) - 6}" if len(seen) > 6 else "")
    return f"{head} | detected: {shown or 'nothing'}"


def episode_frames(ep: RecordedEpisode, scene: Scene, view_size: int = 96, dpi: int = 60) -> list[np.ndarray]:
    """The L + 1 frames (H, W, 3) uint8 of the animation."""
    from mtnav.perception.frames import FrameRenderer

    poses = ep.poses
    renderer = FrameRenderer(scene)
    fig, (ax_view, ax_map) = plt.subplots(1, 2, figsize=(8.0, 4.0), dpi=dpi,
                                          gridspec_kw={"width_ratios": [1, 1.25]})
    try:
        view = ax_view.imshow(renderer.rgb(poses[0], view_size), interpolation="nearest")
        ax_view.set_xticks([])
        ax_view.set_yticks([])
        ax_view.set_title("view rendered from scene geometry\n(illustration, not the agent's features)", fontsize=8)
        draw_scene(ax_map, scene, highlight=ep.goal_ids(scene), label_targets=False)
        ax_map.tick_params(labelsize=6)
        ax_map.set_xlabel("")
        ax_map.set_ylabel("")
        ax_map.set_title(f"{ep.scene} · target {ep.target} · {'success' if ep.success else 'failure'}", fontsize=8)
        ax_map.scatter([poses[0, 0]], [poses[0, 1]], marker="o", s=40, c="limegreen", edgecolors="black", zorder=8)
        (path,) = ax_map.plot(poses[:1, 0], poses[:1, 1], "-", color="#1f4fff", lw=1.6, zorder=6)
        cone = Polygon(_cone(poses[0]), closed=True, facecolor=(1.0, 0.8, 0.0, 0.3), edgecolor="orange", zorder=5)
        ax_map.add_patch(cone)
        (here,) = ax_map.plot([poses[0, 0]], [poses[0, 1]], "o", color="black", ms=5, zorder=9)
        text = fig.text(0.5, 0.02, "", ha="center", fontsize=8)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
        frames = []
        for t in range(ep.length + 1):
            if t:
                view.set_data(renderer.rgb(poses[t], view_size))
            path.set_data(poses[:t + 1, 0], poses[:t + 1, 1])
            cone.set_xy(_cone(poses[t]))
            here.set_data([poses[t, 0]], [poses[t, 1]])
            text.set_text(caption(ep, t))
            fig.canvas.draw()
            frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    finally:
        plt.close(fig)
    return frames


def mp4_available() -> bool:
    """Whether imageio can write MP4 here (it needs the optional ``imageio-ffmpeg`` backend)."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        return False
    return True


def save_episode_video(path: str | Path, ep: RecordedEpisode, scene: Scene, fps: float = 4.0,
                       view_size: int = 96) -> Path:
    """Write the animation as a GIF or MP4 (by ``path``'s suffix), atomically; returns the path."""
    import imageio.v3 as iio

    path = Path(path)
    kind = path.suffix.lower().lstrip(".")
    if kind not in VIDEO_FORMATS:
        raise OptionError(f"{path}: a video is written as .gif or .mp4, not {path.suffix or 'no suffix'}")
    if kind == "mp4" and not mp4_available():
        raise OptionError(f"{path}: MP4 needs imageio's ffmpeg backend (pip install imageio-ffmpeg); write a .gif")
    if fps <= 0:
        raise OptionError(f"fps must be > 0, got {fps}")
    frames = episode_frames(ep, scene, view_size)
    with atomic_path(path) as tmp:
        if kind == "gif":
            iio.imwrite(tmp, np.stack(frames), extension=".gif", duration=1000.0 / fps, loop=0)
        else:
            iio.imwrite(tmp, np.stack(frames), extension=".mp4", fps=fps)
    return path
