"""Evaluation task options: the metric rules are the paper's unless asked, the memory size follows the agent."""

from __future__ import annotations

import pytest

from mtnav.cli.main import main
from mtnav.evaluation.runner import eval_task_config, evaluate
from mtnav.config.train_presets import train_config
from mtnav.train.run import train


def test_collision_rule_changes_cp_only(test_dataset):
    paper = evaluate(test_dataset, "random", "val", episodes=3, num_envs=4)
    old = evaluate(test_dataset, "random", "val", episodes=3, num_envs=4, task={"collisions": "any"})
    pairs = list(zip(paper["episodes"], old["episodes"]))
    assert all((a["ep_length"], a["distinct_states"]) == (b["ep_length"], b["distinct_states"])
               for a, b in pairs)  # the same random walk
    assert all(a["failed_actions"] == b["failed_actions"] == b["collisions"] >= a["collisions"] for a, b in pairs)
    assert sum(b["collisions"] - a["collisions"] for a, b in pairs) > 0  # a random agent fails some LookUp/Down
    assert paper["summary"]["success"] == old["summary"]["success"]
    assert paper["summary"]["cp"] < old["summary"]["cp"]


def test_history_capacity_follows_the_checkpoint_unless_given(test_dataset, tmp_path):
    cfg = train_config("quick", [f"data={test_dataset}", "total_steps=80", "num_envs=4", "rollout=20",
                                 "val_episodes=1", "val_envs=2", "progress=false", "threads=1",
                                 "history_capacity=50"])
    result = train(cfg, tmp_path / "run")
    ckpt = result["checkpoint"]
    assert eval_task_config(ckpt).resolved_memory.history_capacity == 50
    assert eval_task_config(ckpt, {"history_capacity": 0}).resolved_memory.history_capacity == 201
    assert eval_task_config("random").resolved_memory.history_capacity == 201
    with pytest.raises(ValueError, match="unknown --task option .walls.; did you mean goals"):
        eval_task_config("random", {"walls": 1})


def test_cli_task_option_is_checked(test_dataset, capsys):
    assert main(["eval", "--agent", "random", "--data", str(test_dataset), "--split", "val", "--episodes", "1",
                 "--task", "colisions=any"]) != 0
    assert "unknown --task option 'colisions'; did you mean collisions?" in capsys.readouterr().err


def test_the_memories_come_from_the_checkpoint_and_the_metric_rules_do_not(test_dataset, tmp_path):
    """obstacle_capacity, tomg_threshold and history_capacity are part of the agent: evaluation keeps a checkpoint's
    unless told otherwise; seen_threshold decides SSR/NSNPL, so it is the evaluation's own (the default 0.4)."""
    from mtnav.evaluation.runner import eval_task_config
    from mtnav.config.train_presets import train_config
    from mtnav.train.run import train

    items = [f"data={test_dataset}", "total_steps=80", "num_envs=8", "rollout=10", "val_episodes=1", "val_envs=2",
             "progress=false", "threads=1", "compile=off", "lstm_hidden=32", "fusion_channels=4",
             "obstacle_capacity=8", "tomg_threshold=0.6", "history_capacity=50", "seen_threshold=0.5"]
    cfg = train_config("quick", items)
    task = cfg.task_config()
    assert (task.memory.obstacle_capacity, task.memory.tomg_threshold, task.seen_threshold) == (8, 0.6, 0.5)
    ckpt = train(cfg, tmp_path / "run")["checkpoint"]
    ev = eval_task_config(ckpt)
    assert (ev.memory.obstacle_capacity, ev.memory.tomg_threshold, ev.memory.history_capacity) == (8, 0.6, 50)
    assert ev.seen_threshold == 0.4
    told = eval_task_config(ckpt, {"obstacle_capacity": 4, "seen_threshold": 0.5})
    assert told.memory.obstacle_capacity == 4 and told.memory.tomg_threshold == 0.6 and told.seen_threshold == 0.5
