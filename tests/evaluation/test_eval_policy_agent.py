"""A model checkpoint evaluated through ``mtnav eval --agent PATH`` (the checkpoint → agent bridge)."""

from __future__ import annotations

import pytest

import json
import subprocess
import sys

import numpy as np
import torch

from mtnav.evaluation.policy_agent import PolicyAgent
from mtnav.models.checkpoint import save_checkpoint
from mtnav.models.policy import build_policy
from mtnav.config.model_presets import preset_config


@pytest.mark.slow
def test_checkpoint_evaluates_through_the_cli(test_dataset, tmp_path):
    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "mt.pt", build_policy(preset_config("small")), {"name": "mt-small"})
    out = tmp_path / "results.json"
    r = subprocess.run([sys.executable, "-m", "mtnav.cli.main", "eval", "--agent", str(ckpt), "--data",
                        str(test_dataset), "--split", "val", "--episodes", "6", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    results = json.loads(out.read_text())
    assert len(results["episodes"]) == 6
    summary = results["summary"]
    assert 0.0 <= summary["success"] <= 1.0 and 0.0 <= summary["cp"] <= 1.0
    # A length is never shorter than the shortest path, and never longer than the evaluation limit.
    for e in results["episodes"]:
        assert 1 <= e["ep_length"] <= 100


def test_agent_clears_recurrent_state_of_new_episodes():
    from mtnav.models.observation import dummy_observation

    model = build_policy(preset_config("small"))
    agent = PolicyAgent(model, num_envs=2)
    obs = {k: v.numpy() for k, v in dummy_observation(2, seed=1).items()}
    first = agent.act(obs)
    assert first.shape == (2,) and set(agent.activations) == set(model.thinking_names)
    agent.act(obs)
    h_before = [h.clone() for h in agent.hidden]
    agent.reset(np.array([True, False]))
    agent.act(obs)
    # Row 0 restarted from a zero state: its new state equals that of a fresh agent's first step.
    fresh = PolicyAgent(model, num_envs=2)
    fresh.act(obs)
    assert torch.allclose(agent.hidden[0][:, 0], fresh.hidden[0][:, 0])
    assert not torch.allclose(agent.hidden[0][:, 1], fresh.hidden[0][:, 1])
    assert not torch.allclose(h_before[0][:, 0], agent.hidden[0][:, 0])


@pytest.mark.slow
def test_sampled_evaluation_draws_from_the_policy_and_is_seeded(test_dataset, tmp_path):
    """--sample: the same untrained policy, argmax against draws from its (near-uniform) distribution. The argmax
    agent repeats one action at a fixed observation; the sampled one takes several, the same ones for one seed."""
    from mtnav.evaluation.runner import evaluate

    torch.manual_seed(0)
    ckpt = save_checkpoint(tmp_path / "mt.pt", build_policy(preset_config("small")), {"name": "mt-small"})
    greedy = evaluate(test_dataset, str(ckpt), "val", episodes=3)
    a, b = (evaluate(test_dataset, str(ckpt), "val", episodes=3, sample=True, seed=5) for _ in range(2))
    other = evaluate(test_dataset, str(ckpt), "val", episodes=3, sample=True, seed=6)
    assert a["sampled"] and not greedy["sampled"]
    lengths = lambda r: [e["ep_length"] for e in r["episodes"]]  # noqa: E731
    assert lengths(a) == lengths(b) and lengths(a) != lengths(other)
    assert a["summary"] != greedy["summary"]
