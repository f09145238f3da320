"""A sixth thinking from another package (examples/turn_thinking): installed, discovered, trained, evaluated.

The example is installed into a temporary folder (``pip install --target``, offline) and every step runs in a
subprocess with that folder on the path, so this test's process and the other tests never see the plug-in.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow
THINKINGS = "thinkings=intuition,search,navigation,exploration,obstacle,turn"
TINY = ["total_steps=2000", "num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false",
        "threads=1", "compile=off", "lstm_hidden=32", "fusion_channels=4"]


@pytest.fixture(scope="module")
def site(install_example):
    return install_example("turn_thinking", "mtnav_turn")


def test_the_plugin_s_reward_is_paid_inside_the_window_only(site, tmp_path):
    # a rotation pays the term's weight on top of R_B, for a scalar step and a batch alike, and only while R_MA is on
    code = """
import numpy as np
from mtnav.constants import MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT
from mtnav.contracts import thinking_spec
from mtnav.env.rewards import total_reward
from mtnav.config.task import RewardConfig
spec = thinking_spec("turn")  # found through the entry point
plain, turn = RewardConfig(), RewardConfig(extra=(("turn", -0.005),))
args = lambda a: (a, 0, 0, 0, 0, 0, 0, 5, 5)
print(spec.reward_term, spec.metric)
print(total_reward(turn, 1, *args(ROTATE_LEFT)) - total_reward(plain, 1, *args(ROTATE_LEFT)))
print(total_reward(turn, 0, *args(ROTATE_RIGHT)) - total_reward(plain, 0, *args(ROTATE_RIGHT)))
batch = np.array([ROTATE_LEFT, MOVE_AHEAD, ROTATE_RIGHT])
print(np.round(total_reward(turn, 1, *args(batch)) - total_reward(plain, 1, *args(batch)), 6).tolist())
from mtnav.config.model_presets import preset_config
from mtnav.train.envs import reward_config
print(reward_config(preset_config("mt", ["%s", "turn_penalty=-0.004"])).extra)
""" % THINKINGS
    out = site.run(sys.executable, "-c", code, cwd=tmp_path).split("\n")
    assert out[0] == "turn turn_rate"
    assert float(out[1]) == pytest.approx(-0.005) and float(out[2]) == 0.0
    assert out[3] == "[-0.005, 0.0, -0.005]"
    assert out[4] == "(('turn', -0.004),)"  # a training env pays the term at the thinking's option


def test_a_model_with_the_sixth_thinking_trains_evaluates_and_is_summarised(site, test_dataset, tmp_path):
    run = tmp_path / "run"
    site.run("mtnav", "train", "quick", THINKINGS, "turn_penalty=-0.005", f"data={test_dataset}", *TINY,
         "--run-dir", str(run), cwd=tmp_path)
    saved = json.loads(json.dumps(__import__("yaml").safe_load((run / "config.yaml").read_text())))
    assert "turn" in json.dumps(saved) and (run / "checkpoints" / "best.pt").is_file()
    out = tmp_path / "eval.json"
    site.run("mtnav", "eval", "--agent", str(run / "checkpoints" / "best.pt"), "--data", str(test_dataset),
         "--split", "val", "--episodes", "3", "--record", "--out", str(out), cwd=tmp_path)
    results = json.loads(out.read_text())
    for e in results["episodes"]:  # the metric recomputed from the recorded actions
        actions = e["steps"]["actions"]
        assert e["turn_rate"] == pytest.approx(sum(a in (1, 2) for a in actions) / len(actions))
    rates = [e["turn_rate"] for e in results["episodes"]]
    assert results["summary"]["turn_rate"] == pytest.approx(sum(rates) / len(rates))
    summary = site.run("mtnav", "model", "summary", "mt", THINKINGS, "size=small", cwd=tmp_path)
    assert "thinking/turn" in summary and "turn" in json.loads(summary.strip().splitlines()[-1])["reward_terms"]


def test_without_the_package_its_checkpoint_is_refused_by_name(site, test_dataset, tmp_path):
    run = tmp_path / "run"
    # trained with the envs in a worker process, which finds the plug-in's reward term on its own
    site.run("mtnav", "train", "quick", THINKINGS, f"data={test_dataset}", *TINY, "env_workers=1",
         "--run-dir", str(run), cwd=tmp_path)
    rows = [json.loads(line) for line in (run / "metrics" / "train.jsonl").read_text().splitlines()]
    assert rows and "turn_rate" in rows[-1]  # the worker's episodes carry the plug-in's metric
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    done = subprocess.run(["mtnav", "eval", "--agent", str(run / "checkpoints" / "best.pt"), "--data",
                           str(test_dataset), "--split", "val", "--episodes", "1"], cwd=tmp_path, env=env,
                          capture_output=True, text=True)
    assert done.returncode != 0 and "turn_channels" in done.stderr and "Traceback" not in done.stderr
