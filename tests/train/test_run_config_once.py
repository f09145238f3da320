"""RunConfig: one parse and one validation from the command line; sections that check their own options."""

from __future__ import annotations

import dataclasses

import pytest

from mtnav.config.run import RunConfig, run_config
from mtnav.config.sections import Algorithm, Checkpoints, Speed, TrainConfigError, Validation
from mtnav.config.train import TrainConfig, from_run_tree, run_tree, with_items
from mtnav.config.train_presets import train_config


def test_the_command_line_is_validated_once_and_says_what_it_set(monkeypatch):
    calls = []
    validate = TrainConfig.validate
    monkeypatch.setattr(TrainConfig, "validate", lambda self: (calls.append(self), validate(self))[1])
    run = run_config("quick", ["lr=5e-4", "lstm_hidden=64", "collisions=any", "total_steps=1e6"])
    assert len(calls) == 1 and calls[0] is run.train  # the merged config, not the preset on its way
    assert isinstance(run, RunConfig) and run.train.lr == 5e-4 and run.train.total_steps == 1_000_000
    assert run.model.lstm_hidden == 64 and run.task.collisions == "any"
    assert set(run.changed) == {"lr", "total_steps", "model_overrides", "task"}
    assert run.changed_values()["lr"] == 5e-4
    assert run.model is run.train.model_config()  # built once and kept


def test_the_merged_config_is_what_is_judged():
    run = run_config("quick", ["trainer=ppo", "num_envs=4"])  # quick's 2 PPO minibatches divide 4 envs
    assert run.train.num_envs == 4 and run.train.sections.algorithm.trainer == "ppo"
    with pytest.raises(TrainConfigError, match="'ppo_minibatches' \\(2\\) must divide 'num_envs' \\(3\\)"):
        run_config("quick", ["trainer=ppo", "num_envs=3"])


def test_each_section_checks_its_own_options():
    cfg = train_config("quick")
    algo, speed, val, ckpt = cfg.sections
    assert isinstance(algo, Algorithm) and algo.lr == cfg.lr and algo.trainer == "a2c"
    assert isinstance(speed, Speed) and speed.compile == cfg.compile
    assert isinstance(val, Validation) and val.val_interval == 250_000
    assert isinstance(ckpt, Checkpoints) and ckpt.keep_last == cfg.keep_last
    with pytest.raises(TrainConfigError, match="'lr' must be > 0"):
        dataclasses.replace(algo, lr=0.0)
    with pytest.raises(TrainConfigError, match="'compile' is 'sometimes'"):
        dataclasses.replace(speed, compile="sometimes")
    with pytest.raises(TrainConfigError, match="'plateau_window' \\(100\\) needs validations"):
        dataclasses.replace(val, plateau_window=100, val_interval=0)
    with pytest.raises(TrainConfigError, match="'keep_last' must be >= 1"):
        dataclasses.replace(ckpt, keep_last=0)


def test_rules_across_sections_still_hold():
    with pytest.raises(TrainConfigError, match="precision=bf16' is for the batched trainers"):
        run_config("quick", ["trainer=a3c", "precision=bf16"])
    with pytest.raises(TrainConfigError, match="'min_steps' \\(5\\) is above 'total_steps' \\(4\\)"):
        run_config("quick", ["total_steps=4", "min_steps=5"])


def test_a_replaced_config_builds_its_own_model():
    cfg = train_config("quick")
    small = cfg.model_config()
    wider = with_items(cfg, ["lstm_hidden=96"])
    assert wider.model_config().lstm_hidden == 96 and cfg.model_config() is small
    assert wider == from_run_tree(run_tree(wider)[0])  # what config.yaml holds reads back as the same config
