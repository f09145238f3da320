"""Training config: presets, key=value routing and type checks, the reward a model is trained with, config.yaml."""

from __future__ import annotations

import pytest

from mtnav.models.presets import preset_config
from mtnav.train.config import TrainConfigError, read_config, train_config, write_config
from mtnav.train.envs import reward_config
from mtnav.train.run import resolve_run
from mtnav.env.scenes import SceneProvider


def test_overrides_route_to_training_and_model_options():
    cfg = train_config("quick", ["total_steps=1234", "lr=3e-4", "lstm_hidden=64", "trainer=ppo", "num_envs=8"])
    assert cfg.total_steps == 1234 and cfg.lr == 3e-4 and cfg.trainer == "ppo"
    assert cfg.model_overrides["lstm_hidden"] == 64
    model = cfg.model_config()
    assert model.lstm_hidden == 64 and model.size == "small"
    assert train_config("paper").model_config().lstm_hidden == 512


@pytest.mark.parametrize("item, needle", [
    ("no_such_key=1", "no_such_key"),
    ("num_envs=many", "num_envs"),
    ("lr=fast", "lr"),
    ("lstm_hidden=big", "lstm_hidden"),
    ("trainer=sac", "trainer"),
    ("progress=maybe", "progress"),
    ("num_envs", "key=value"),
])
def test_bad_options_name_the_key(item, needle):
    with pytest.raises(TrainConfigError, match=needle):
        train_config("quick", [item])


def test_unknown_preset_is_named():
    with pytest.raises(TrainConfigError, match="nope"):
        train_config("nope")


def test_reward_terms_follow_the_model():
    mt = reward_config(preset_config("mt"))
    assert (mt.search, mt.navigation, mt.exploration, mt.obstacle) == (0.01, 0.01, -0.01, -0.01)
    assert mt.meta_ability_episodes == 200_000
    base = reward_config(preset_config("baseline"))
    assert (base.search, base.navigation, base.exploration, base.obstacle) == (0.0, 0.0, 0.0, 0.0)
    assert base.meta_ability_episodes == 0 and base.success == 5.0 and base.step == -0.01
    assert reward_config(preset_config("rma_all")).meta_ability_episodes is None
    two = reward_config(preset_config("it_st"))
    assert two.search == 0.01 and two.navigation == 0.0 and two.obstacle == 0.0


def test_config_yaml_round_trip_and_resume_rules(tmp_path):
    cfg = train_config("quick", ["lstm_hidden=64", "seed=3"])
    write_config(tmp_path / "config.yaml", cfg)
    assert read_config(tmp_path / "config.yaml") == cfg
    again, path = resolve_run(cfg, tmp_path, resume=True, changed={"total_steps": 99})
    assert path == tmp_path and again.total_steps == 99 and again.seed == 3
    with pytest.raises(TrainConfigError, match="lr"):
        resolve_run(cfg, tmp_path, resume=True, changed={"lr": 1.0})
    with pytest.raises(FileExistsError, match="--resume"):
        resolve_run(cfg, tmp_path, resume=False)
    (tmp_path / "bad.yaml").write_text("train: {lr: fast, trainer: a2c, total_steps: 5}\n")
    with pytest.raises(TrainConfigError, match="bad.yaml.*lr"):
        read_config(tmp_path / "bad.yaml")


def test_cli_names_the_bad_key_and_the_missing_data(tmp_path, capsys):
    from mtnav.cli.main import main

    assert main(["train", "quick", "bogus_key=1"]) == 2
    assert "bogus_key" in capsys.readouterr().err
    assert main(["train", "quick", f"data={tmp_path / 'nothing'}", "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert "nothing" in err and "mtnav data build" in err
    assert not (tmp_path / "run").exists()  # refused before a run folder was made


def test_zero_shot_training_draws_only_seen_goals(test_dataset):
    import numpy as np

    from mtnav.constants import TARGET_CLASSES
    from mtnav.env.episodes import sample_training_episode
    from mtnav.models.zeroshot import unseen_classes
    from mtnav.offline.reader import OfflineDataset
    from mtnav.train.envs import SeenGoalsProvider

    ds = OfflineDataset(test_dataset)
    provider = SeenGoalsProvider(ds, "14/8")
    rng = np.random.default_rng(0)
    names = ds.split_scenes("train")
    goals = {TARGET_CLASSES[sample_training_episode(rng, provider, names).target] for _ in range(300)}
    assert goals and not goals & set(unseen_classes("14/8"))
    plain = {TARGET_CLASSES[sample_training_episode(rng, SceneProvider(ds), names).target] for _ in range(300)}
    assert plain & set(unseen_classes("14/8"))  # without the filter the unseen goals do come up


def test_only_the_train_bench_takes_options(capsys):
    from mtnav.cli.main import main

    assert main(["bench", "env", "precision=fp32"]) == 2
    assert "only `mtnav bench train` takes key=value options" in capsys.readouterr().err
