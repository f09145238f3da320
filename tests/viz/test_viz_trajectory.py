"""Recording an episode in the eval runner, and drawing it: the Figure-6 PNG, the GIF and the ``mtnav viz`` CLI."""

from __future__ import annotations

import json

import imageio.v3 as iio
import numpy as np
import pytest

from mtnav.constants import ACTIONS
from mtnav.config.task import TaskConfig
from mtnav.config.task import RewardConfig
from mtnav.env.scenes import SceneProvider
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.evaluation.runner import load_eval_episodes, run_episodes
from mtnav.offline.keys import parse_key
from mtnav.offline.reader import OfflineDataset
from mtnav.viz.episode import RecordedEpisode, RecordingError, scene_map

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SCRIPT = [ACTIONS.index(a) for a in ("RotateRight", "RotateRight", "MoveAhead", "LookDown", "Done")]
SEARCH = [0.1, 0.5, 0.9, 0.3, 0.2]  # peak at step 2
NAVIGATION = [0.7, 0.1, 0.2, 0.3, 0.4]  # peak at step 0


class ScriptedAgent:
    """Plays SCRIPT and exposes made-up activations, as PolicyAgent does after each act."""

    name = "scripted"

    def __init__(self) -> None:
        self.t = 0
        self.activations: dict[str, np.ndarray] = {}

    def reset(self, mask: np.ndarray) -> None:
        """Nothing to clear: one scripted episode."""

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        self.activations = {"search": np.array([SEARCH[self.t]]), "navigation": np.array([NAVIGATION[self.t]])}
        a = SCRIPT[self.t]
        self.t += 1
        return np.array([a])


@pytest.fixture(scope="module")
def scripted(test_dataset):
    """The scripted episode run on the first val episode with recording, and its scene map."""
    ds = OfflineDataset(test_dataset)
    scenes = SceneProvider(ds)
    specs, _ = load_eval_episodes(ds, scenes, "val")
    cfg = TaskConfig(mode="eval", rewards=RewardConfig(meta_ability_episodes=0))
    env = VectorObjectNavEnv(scenes, 1, config=cfg, episodes=specs[:1])
    (metrics,) = run_episodes(env, ScriptedAgent(), record=True)
    ep = RecordedEpisode.from_dict(metrics)
    return metrics, ep, scene_map(ds.open_scene(ep.scene, with_features=False))


def test_recording_holds_every_step(scripted):
    metrics, ep, _ = scripted
    steps = metrics["steps"]
    assert steps["actions"] == SCRIPT and metrics["ep_length"] == len(SCRIPT)
    assert steps["activations"] == {"search": pytest.approx(SEARCH), "navigation": pytest.approx(NAVIGATION)}
    assert len(steps["keys"]) == len(SCRIPT) + 1
    assert sum(steps["collided"]) == metrics["collisions"]
    assert len(set(steps["keys"])) == metrics["distinct_states"]
    poses = [parse_key(k) for k in steps["keys"]]
    assert poses[1][2] == (poses[0][2] + 45) % 360 and poses[2][2] == (poses[0][2] + 90) % 360
    assert poses[4][3] == 30 and poses[5] == poses[4]  # LookDown tilts; Done stays
    assert all(isinstance(d, list) for d in steps["detected"]) and len(steps["detected"]) == len(SCRIPT)


def test_figure_png_has_one_line_per_thinking(scripted, tmp_path):
    from mtnav.viz.trajectory import episode_figure, save_episode_png

    _, ep, scene = scripted
    fig = episode_figure(ep, scene)
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if str(ln.get_gid()).startswith("activation:")]
    assert sorted(ln.get_gid() for ln in lines) == ["activation:navigation", "activation:search"]
    by_name = {ln.get_gid().split(":")[1]: ln.get_ydata() for ln in lines}
    np.testing.assert_allclose(by_name["search"], SEARCH)
    titles = [ax.get_title() for ax in fig.axes]
    assert "search thinking (peak at step 2)" in titles and "navigation thinking (peak at step 0)" in titles
    path = save_episode_png(tmp_path / "ep.png", ep, scene)
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and len(data) > 1000
    with pytest.raises(ValueError, match="obstacle"):
        episode_figure(ep, scene, thinkings=["obstacle"])


def test_gif_has_one_frame_per_state(scripted, tmp_path):
    from mtnav.viz.video import caption, save_episode_video

    _, ep, scene = scripted
    path = save_episode_video(tmp_path / "ep.gif", ep, scene)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == len(SCRIPT) + 1 and frames.ndim == 4
    assert not np.array_equal(frames[0], frames[1])  # the view turned
    assert caption(ep, 0).startswith("step 0/5: start")
    assert caption(ep, 3).startswith("step 3/5: MoveAhead")
    with pytest.raises(ValueError, match=r"\.gif or \.mp4"):
        save_episode_video(tmp_path / "ep.avi", ep, scene)


def test_unrecorded_episode_is_refused():
    with pytest.raises(RecordingError, match="kitchen/0 has no per-step data"):
        RecordedEpisode.from_dict({"episode_id": "kitchen/0", "ep_length": 3})


@pytest.mark.slow
def test_viz_cli_draws_a_checkpoint_episode(test_dataset, tmp_path, capsys):
    import torch

    from mtnav.cli.main import main
    from mtnav.models.checkpoint import save_checkpoint
    from mtnav.models.policy import build_policy
    from mtnav.config.model_presets import preset_config

    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "mt.pt", build_policy(preset_config("small")), {"name": "mt-small"})
    out = tmp_path / "viz"
    assert main(["viz", str(ckpt), "--data", str(test_dataset), "--episode", "kitchen/2", "--out", str(out)]) == 0
    png, gif = out / "kitchen_2.png", out / "kitchen_2.gif"
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    results = json.loads((out / "kitchen_2.json").read_text())
    (episode,) = results["episodes"]
    assert episode["episode_id"] == "kitchen/2" and results["recorded"] is True
    assert set(episode["steps"]["activations"]) == {"intuition", "search", "navigation", "exploration", "obstacle"}
    assert iio.imread(gif, index=None).shape[0] == episode["ep_length"] + 1

    capsys.readouterr()
    assert main(["viz", str(ckpt), "--data", str(test_dataset), "--episode", "kitchen/9999"]) == 2
    assert "--episode kitchen/9999: no runnable val episode" in capsys.readouterr().err
    assert main(["viz", str(tmp_path / "missing.pt"), "--data", str(test_dataset), "--episode", "kitchen/2"]) == 2
    assert "no such checkpoint file" in capsys.readouterr().err
    assert main(["viz", str(ckpt), "--episode", "kitchen/2"]) == 2
    assert "--data DIR and --episode ID are required" in capsys.readouterr().err
