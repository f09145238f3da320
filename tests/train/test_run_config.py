"""The run's one nested configuration: ``train``, ``task.{rewards,memory}``, ``model.options.<thinking>``, set by
path or unique name, shown by ``mtnav config show``, saved in config.yaml, and read back from older runs."""

from __future__ import annotations

import dataclasses

import pytest
import yaml

from mtnav.config.task import TaskConfig
from mtnav.config.train import (
    TrainConfig, TrainConfigError, from_run_tree, read_config, run_tree, with_items, write_config,
)
from mtnav.config.train_presets import train_config


def test_every_section_is_set_by_path_or_by_name():
    cfg = train_config("quick", ["train.lr=3e-4", "collisions=any", "task.rewards.success=10", "tomg_capacity=9",
                                 "model.options.search.search_heads=2", "lstm_hidden=64", "total_steps=1e6"])
    assert cfg.lr == 3e-4 and cfg.total_steps == 1_000_000
    assert cfg.task.collisions == "any" and cfg.task.rewards.success == 10.0 and cfg.task.memory.tomg_capacity == 9
    model = cfg.model_config()
    assert model.search_heads == 2 and model.lstm_hidden == 64 and model.size == "small"
    # the trainer's task keeps the run's values and decides only what it pays and when
    from mtnav.train.envs import train_task

    task = train_task(cfg, model)
    assert task.mode == "train" and task.rewards.success == 10.0 and task.collisions == "any"
    assert task.rewards.meta_ability_episodes is None  # a steps-capped run's window stays open until it closes


def test_the_tree_shows_every_option_once_with_the_preset_resolved():
    values, kinds = run_tree(train_config("quick"))
    assert list(values) == ["train", "task", "model"] and values["model"]["preset"] == "small"
    assert values["model"]["lstm_hidden"] == 128  # the small size, resolved
    assert set(values["model"]["options"]) >= {"intuition", "search", "navigation", "exploration", "obstacle"}
    assert set(values["task"]) >= {"rewards", "memory", "collisions"} and "mode" not in values["task"]
    assert "meta_ability_episodes" not in values["task"]["rewards"]  # the model's rma decides it
    assert kinds["train"]["total_steps"] is int and kinds["task"]["rewards"]["success"] is float


def test_config_show_prints_yaml_that_rebuilds_the_config(capsys, tmp_path):
    from mtnav.cli.main import main

    assert main(["config", "show", "quick", "model=doa", "seed=4", "task.memory.history_capacity=50"]) == 0
    shown = yaml.safe_load(capsys.readouterr().out)
    cfg = from_run_tree(shown)
    assert cfg == train_config("quick", ["model=doa", "seed=4", "history_capacity=50"])
    assert cfg.model == "doa" and cfg.model_overrides == {} and shown["model"]["thinkings"] == ["intuition", "search"]
    # a run folder shows its own config, with items on top
    write_config(tmp_path / "config.yaml", cfg)
    assert main(["config", "show", str(tmp_path), "lr=1e-3"]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["train"]["lr"] == 1e-3
    assert main(["config", "show", "quick", "lrr=1"]) == 2
    assert "unknown option 'lrr'; did you mean lr?" in capsys.readouterr().err


def test_config_yaml_is_the_nested_tree_and_older_flat_ones_still_read(tmp_path):
    cfg = train_config("quick", ["collisions=any", "tomg_threshold=0.5", "search_reward=detected", "lstm_hidden=64"])
    write_config(tmp_path / "config.yaml", cfg)
    doc = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert doc["task"]["memory"]["tomg_threshold"] == 0.5 and doc["model"]["lstm_hidden"] == 64
    assert read_config(tmp_path / "config.yaml") == cfg
    # written before the task was nested: the task options flat in `train`, the model there for reading only
    legacy = {**{k: v for k, v in cfg.to_dict().items() if k != "task"}, "collisions": "any",
              "tomg_threshold": 0.5, "search_reward": "detected"}
    (tmp_path / "old.yaml").write_text(yaml.safe_dump({"train": legacy, "model": {"ignored": 1}}))
    # ... and from before `memory.obstacle_repeats`: that run kept each obstacle once
    once = cfg.replace(task=dataclasses.replace(cfg.task, memory=dataclasses.replace(cfg.task.memory,
                                                                                     obstacle_repeats=False)))
    assert read_config(tmp_path / "old.yaml") == once
    assert TrainConfig.from_dict(cfg.to_dict()) == cfg


def test_a_task_option_of_the_wrong_type_or_rule_is_named():
    with pytest.raises(TrainConfigError, match="'task.rewards.success'.*could not be converted to Float"):
        train_config("quick", ["success=lots"])
    with pytest.raises(ValueError, match="task option 'collisions' must be one of"):
        train_config("quick", ["collisions=walls"])


def test_a_resumed_run_compares_what_the_items_set(tmp_path):
    from mtnav.config.train import item_fields
    from mtnav.train.run import resolve_run

    cfg = train_config("quick", ["seed=3"])
    write_config(tmp_path / "config.yaml", cfg)
    same = item_fields(cfg, ["total_steps=99"])
    assert resolve_run(cfg, tmp_path, True, same)[0] == cfg  # what the items set, as the run has it
    other = train_config("quick", ["seed=3", "collisions=any"])
    with pytest.raises(TrainConfigError, match="task"):
        resolve_run(other, tmp_path, True, item_fields(other, ["collisions=any"]))
    longer = with_items(cfg, ["total_steps=5e6"])
    assert resolve_run(longer, tmp_path, True, item_fields(longer, ["total_steps=5e6"]))[0].total_steps == 5_000_000


def test_eval_task_reuses_the_task_section():
    from mtnav.evaluation.runner import eval_task_config

    task = eval_task_config("random", ["rewards.success=3", "max_steps_eval=50", "collisions=any"])
    assert task == dataclasses.replace(
        TaskConfig(mode="eval", max_steps_eval=50, collisions="any"),
        rewards=dataclasses.replace(TaskConfig().rewards, success=3.0, meta_ability_episodes=0))
    with pytest.raises(ValueError, match="unknown --task option 'lr'"):
        eval_task_config("random", ["lr=1"])
