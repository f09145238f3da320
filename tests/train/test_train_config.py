"""Training config: presets, key=value routing and type checks, the reward a model is trained with, config.yaml."""

from __future__ import annotations

import pytest

from mtnav.config.model_presets import preset_config
from mtnav.config.train import TrainConfigError, read_config, write_config
from mtnav.config.train_presets import train_config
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
    assert "only `mtnav bench train` and `rows` take key=value options" in capsys.readouterr().err
    assert main(["bench", "train", "--jobs", "2"]) == 2
    assert "only `mtnav bench rows` takes --rows, --jobs" in capsys.readouterr().err


def test_run_folder_errors_are_one_line_and_come_before_anything_is_written(tmp_path, capsys, test_dataset):
    from mtnav.cli.main import main

    afile = tmp_path / "afile"
    afile.write_text("x")
    with pytest.raises(NotADirectoryError, match="afile: is a file"):
        resolve_run(train_config("quick"), afile, resume=False)
    base = ["train", "quick", f"data={test_dataset}", "total_steps=80", "progress=false"]
    assert main([*base, "--run-dir", str(afile)]) == 2
    assert "is a file, not a run folder" in capsys.readouterr().err
    run = tmp_path / "run"
    write_config(run / "config.yaml", train_config("quick"))
    assert main([*base, "--run-dir", str(run)]) == 2
    err = capsys.readouterr().err
    assert "already holds a run; add --resume" in err and "Traceback" not in err
    assert main([*base, "seed=-1", "--run-dir", str(tmp_path / "neg")]) == 2
    assert "'seed' must be in 0 .. 2**31 - 1, got -1" in capsys.readouterr().err
    import torch

    if not torch.cuda.is_available():
        assert main([*base, "device=cuda", "--run-dir", str(tmp_path / "gpu")]) == 2
        assert "device=cuda, but torch sees no CUDA device" in capsys.readouterr().err
        assert not (tmp_path / "gpu").exists()  # refused before a run folder was made
    with pytest.raises(TrainConfigError, match="trainer=a3c runs on the CPU"):
        train_config("quick", ["trainer=a3c", "device=cuda"])


@pytest.mark.slow
def test_resume_takes_the_runs_own_data_and_options_may_follow_the_flags(tmp_path, monkeypatch, capsys,
                                                                        test_dataset):
    """``train quick --run-dir R --resume`` used the preset's data=data/ithor instead of the run's; and key=value
    items after a flag were refused by argparse."""
    from mtnav.cli.main import main

    run = tmp_path / "run"
    tiny = ["num_envs=4", "rollout=10", "val_episodes=1", "val_envs=2", "lstm_hidden=32", "fusion_channels=4"]
    assert main(["train", "quick", *tiny, "--run-dir", str(run), f"data={test_dataset}", "total_steps=40",
                 "progress=false", "threads=1"]) == 0
    monkeypatch.chdir(tmp_path)  # no data/ithor here
    capsys.readouterr()
    assert main(["train", "quick", *tiny, "--run-dir", str(run), "--resume", "total_steps=80"]) == 0
    assert "trained 80 steps" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # a stray flag is still argparse's error
        main(["train", "quick", "--run-dir", str(run), "--resume", "--bogus"])
    assert "unrecognized arguments: --bogus" in capsys.readouterr().err


def test_paper_and_quick_presets_share_the_studied_schedule():
    from mtnav.config.train_presets import LEARNING_SCHEDULE, QUICK_BATCH

    paper, quick = train_config("paper"), train_config("quick")
    assert {k: getattr(paper, k) for k in LEARNING_SCHEDULE} == LEARNING_SCHEDULE
    # quick: the same schedule in a wider batch, with the same samples (so the same updates) per env step
    assert {k: getattr(quick, k) for k in LEARNING_SCHEDULE} == {**LEARNING_SCHEDULE, **QUICK_BATCH}
    assert quick.num_envs * quick.rollout == paper.num_envs * paper.rollout == 640
    assert (quick.num_envs, quick.rollout) == (128, 5)
    assert LEARNING_SCHEDULE["lr"] == 7e-4 and LEARNING_SCHEDULE["num_envs"] == 32
    assert train_config("paper").total_episodes == 3_000_000 and train_config("paper").model_config().size == "paper"
    a3c = train_config("paper", ["trainer=a3c", "lr=1e-4", "adam_eps=1e-3", "amsgrad=true"])  # the paper's own
    assert a3c.trainer == "a3c" and a3c.lr == 1e-4


def test_only_rank_0_reports_the_run(monkeypatch, capsys, test_dataset) -> None:
    """Under torchrun every rank returns from training; only rank 0, which validated and wrote the checkpoint,
    prints the result (another rank's 'val SR 0.0, checkpoint None' would read as a failed run)."""
    from mtnav.cli.main import main

    result = {"steps": 80, "episodes": 3, "seconds": 1.0, "checkpoint": "c.pt", "run_dir": "r",
              "val": {"success": 0.5, "spl": 0.25}}
    monkeypatch.setattr("mtnav.train.run.train", lambda *a, **k: result)
    monkeypatch.setenv("RANK", "1")
    assert main(["train", "quick", f"data={test_dataset}", "total_steps=80"]) == 0
    assert capsys.readouterr().out == ""
    monkeypatch.setenv("RANK", "0")
    assert main(["train", "quick", f"data={test_dataset}", "total_steps=80"]) == 0
    assert "val SR 50.0 SPL 25.0; checkpoint c.pt" in capsys.readouterr().out
