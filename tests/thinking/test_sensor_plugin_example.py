"""An input of its own from another package (examples/last_action_input): declared once, given by every env.

As in test_plugin_example.py, the example is installed into a temporary folder and every step runs in a
subprocess with that folder on the path, so no other test sees the plug-in. Nothing under ``src/`` names it.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow
THINKINGS = "thinkings=intuition,search,navigation,exploration,obstacle,momentum"
TINY = ["total_steps=2000", "num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false",
        "threads=1", "compile=off", "lstm_hidden=32", "fusion_channels=4"]


@pytest.fixture(scope="module")
def site(install_example):
    return install_example("last_action_input", "mtnav_last_action")


def test_the_sensor_is_the_one_hot_of_the_action_taken_in_both_envs(site, test_dataset, tmp_path):
    code = """
import numpy as np
from mtnav.config.model_presets import preset_config
from mtnav.env.task import ObjectNavEnv
from mtnav.env.vector import VectorObjectNavEnv
from mtnav.offline.reader import OfflineDataset
cfg = preset_config("mt", ["%s"])  # the thinking is found through its entry point, and names its sensor
print(cfg.sensors())
ds = OfflineDataset("%s")
env = VectorObjectNavEnv(ds, 4, sensors=cfg.sensors())
obs, _ = env.reset(seed=0)
bad = int(obs["last_action"].any())
rng = np.random.default_rng(0)
for _ in range(60):
    a = rng.integers(0, 6, 4)
    obs, _, terminated, truncated, _ = env.step(a)
    want = np.eye(6, dtype=np.float32)[a]
    want[terminated | truncated] = 0.0  # a new episode's first observation follows no action
    bad += int(not np.array_equal(obs["last_action"], want))
single = ObjectNavEnv(ds, sensors=cfg.sensors())
o, _ = single.reset(seed=0)
first = o["last_action"].tolist()
o, *_ = single.step(2)
print(bad, first, o["last_action"].tolist(), single.observation_space.contains(o))
""" % (THINKINGS, test_dataset)
    out = site.run(sys.executable, "-c", code, cwd=tmp_path).strip().split("\n")
    assert out[0] == "('last_action',)"
    assert out[1] == "0 [0.0, 0.0, 0.0, 0.0, 0.0, 0.0] [0.0, 0.0, 1.0, 0.0, 0.0, 0.0] True"


@pytest.mark.parametrize("workers", ["0", "1"])
def test_a_model_reading_the_new_input_trains_and_evaluates(site, test_dataset, tmp_path, workers):
    run = tmp_path / "run"
    site.run("mtnav", "train", "quick", THINKINGS, f"data={test_dataset}", *TINY, f"env_workers={workers}",
         "--run-dir", str(run), cwd=tmp_path)
    assert (run / "checkpoints" / "best.pt").is_file()
    out = tmp_path / "eval.json"
    site.run("mtnav", "eval", "--agent", str(run / "checkpoints" / "best.pt"), "--data", str(test_dataset),
         "--split", "val", "--episodes", "3", "--out", str(out), cwd=tmp_path)
    results = json.loads(out.read_text())
    assert results["evaluated"] > 0 and 0.0 <= results["summary"]["success"] <= 1.0
    summary = site.run("mtnav", "model", "summary", "mt", THINKINGS, "size=small", cwd=tmp_path)
    assert "thinking/momentum" in summary and "last_action (momentum)" in summary  # what it reads, and who
    assert json.loads(summary.strip().splitlines()[-1])["sensors"] == ["last_action"]


def test_no_file_under_src_names_the_plugin():
    names = ("last_action\"", "momentum", "mtnav_last_action")
    hits = [p for p in (ROOT / "src").rglob("*.py") if any(n in p.read_text() for n in names)]
    assert hits == []
