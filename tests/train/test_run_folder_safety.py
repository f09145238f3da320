"""One writer per run folder, a resume that trusts only its checkpoint, and options checked when they are parsed.

Each test here failed on the code before issue #35: two trainings of one folder both ran (and interleaved their
logs), a cut config.yaml retrained the run under the defaults, lr=inf and num_envs=1e20 crashed after the run
folder was written, and ``${oc.env:HOME}`` in a run name printed the home folder.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from mtnav.cli.main import main
from mtnav.errors import InUseError, OptionError
from mtnav.fileio import RUN_LOCK_FILE, run_lock
from mtnav.config.train import TrainConfigError, check_rollout_memory, read_config
from mtnav.config.train_presets import train_config
from mtnav.train.run import train

TINY = ["num_envs=4", "rollout=5", "val_episodes=1", "val_envs=2", "progress=false", "threads=1",
        "lstm_hidden=16", "fusion_channels=4", "compile=off"]


def _cfg(data, *items):
    return train_config("quick", [f"data={data}", *TINY, *items])


HOLD = textwrap.dedent("""
    import sys, time
    from mtnav.fileio import run_lock
    with run_lock(sys.argv[1], "mtnav train"):
        print("held", flush=True)
        time.sleep(60)
""")


def _holder(folder: Path) -> subprocess.Popen:
    """Another process holding ``folder``'s run lock (as a training would), once it has said so."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(folder)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_writer_of_a_run_folder_is_refused_naming_the_holder(test_dataset, tmp_path):
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "total_steps=40", "ckpt_interval=20")
    train(cfg, run)
    rows = (run / "metrics" / "train.jsonl").read_text()
    proc = _holder(run)
    try:
        with pytest.raises(InUseError, match=rf"in use by process {proc.pid} \(mtnav train\)"):
            train(cfg.replace(total_steps=80), run, resume=True, changed={"total_steps": 80})
        with pytest.raises(InUseError, match=str(proc.pid)):  # a new run into the same folder as well
            train(cfg, tmp_path / "run")
    finally:
        proc.kill()
        proc.wait()
    assert (run / "metrics" / "train.jsonl").read_text() == rows  # the refused resume wrote nothing
    # the holder is dead (kill -9): its lock is taken over, and the resume trains
    assert str(proc.pid) in (run / RUN_LOCK_FILE).read_text()
    resumed = train(cfg.replace(total_steps=80), run, resume=True, changed={"total_steps": 80})
    assert resumed["steps"] == 80
    assert (run / RUN_LOCK_FILE).read_text().split()[0] == str(os.getpid())


def test_the_run_lock_is_reentrant_in_one_process_and_released_on_an_error(tmp_path):
    with run_lock(tmp_path, "mtnav report"):
        with run_lock(tmp_path, "mtnav train"):  # a report's job holds its run while it trains it
            pass
    with pytest.raises(RuntimeError):
        with run_lock(tmp_path):
            raise RuntimeError("boom")
    proc = _holder(tmp_path)  # released: another process can take it
    proc.kill()
    proc.wait()


def test_two_resumes_started_together_leave_one_writer(test_dataset, tmp_path):
    """The issue's first case: `mtnav train --resume` twice at the same moment. One trains, the other is refused
    with exit status 2, and the log holds one row per update."""
    run = tmp_path / "run"
    args = ["quick", f"data={test_dataset}", *TINY, "total_steps=40", "ckpt_interval=20"]
    assert main(["train", *args, "--run-dir", str(run)]) == 0
    more = [a if not a.startswith("total_steps") else "total_steps=400" for a in args]
    cmd = [sys.executable, "-m", "mtnav.cli.main", "train", *more, "--run-dir", str(run), "--resume"]
    procs = [subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=600) for p in procs]
    codes = sorted(p.returncode for p in procs)
    assert codes == [0, 2], outs
    refused = next(err for p, (_, err) in zip(procs, outs) if p.returncode == 2)
    assert "this run folder is in use by process" in refused
    steps = [int(line.split('"step": ')[1].split(",")[0].rstrip("}"))
             for line in (run / "metrics" / "train.jsonl").read_text().splitlines()]
    assert steps == sorted(set(steps)) and steps[-1] == 400  # one row per update, no second writer's rows


def _cut_after_task(path: Path) -> None:
    lines = path.read_text().splitlines(keepends=True)
    at = next(i for i, line in enumerate(lines) if line.startswith("task:"))
    path.write_text("".join(lines[: at + 3]))


def test_a_resume_goes_on_with_its_checkpoint_config_when_config_yaml_is_damaged(test_dataset, tmp_path, notices):
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "collisions=any", "total_steps=40", "ckpt_interval=20")
    train(cfg, run)
    _cut_after_task(run / "config.yaml")
    assert read_config(run / "config.yaml").task.collisions == "move_ahead"  # what the cut file alone says
    resumed = train(cfg.replace(total_steps=60), run, resume=True, changed={"total_steps": 60})
    assert resumed["steps"] == 60
    restored = read_config(run / "config.yaml")
    assert restored.task.collisions == "any" and restored.total_steps == 60  # the run's rules, the resume's length
    assert (run / "config.yaml.broken").is_file()
    said = notices.text()
    assert "config.yaml" in said and "task.collisions" in said and "checkpoint" in said


def test_a_resume_refuses_nothing_a_resume_may_change(test_dataset, tmp_path, notices):
    """A resume that lengthened the run and was stopped before its next checkpoint: config.yaml's longer
    total_steps is the run's, not a damage."""
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "total_steps=40", "ckpt_interval=20")
    train(cfg, run)
    text = (run / "config.yaml").read_text().replace("total_steps: 40", "total_steps: 60")
    (run / "config.yaml").write_text(text)
    assert train(cfg, run, resume=True)["steps"] == 60
    assert not (run / "config.yaml.broken").exists() and "differs" not in notices.text()


def test_an_unreadable_config_yaml_is_restored_from_the_checkpoint(test_dataset, tmp_path):
    run = tmp_path / "run"
    cfg = _cfg(test_dataset, "lr=3e-4", "total_steps=40", "ckpt_interval=20")
    train(cfg, run)
    (run / "config.yaml").write_text("train: [unclosed\n")
    train(cfg.replace(total_steps=60), run, resume=True, changed={"total_steps": 60})
    assert read_config(run / "config.yaml").lr == pytest.approx(3e-4)


@pytest.mark.parametrize("item, message", [
    ("lr=inf", "'train.lr' must be a finite number"),
    ("lr=nan", "'train.lr' must be a finite number"),
    ("success=-inf", "'task.rewards.success' must be a finite number"),
    ("num_envs=1e20", "'train.num_envs' is out of range"),
    ("num_envs=1e6", "'num_envs' must be at most 65,536"),
    ("rollout=1e9", "'rollout' must be at most"),
    ("total_steps=1e19", "'train.total_steps' is out of range"),
    ("lstm_hidden=1e9", "'lstm_hidden' must be at most"),
    ("max_steps_train=1e12", "'max_steps_train' must be at most"),
    ("seed=2147483648", r"'seed' must be in 0 \.\. 2\*\*31 - 1"),
])
def test_numbers_no_option_can_mean_are_refused_when_parsed(item, message):
    with pytest.raises(OptionError, match=message):
        train_config("quick", [item])


def test_a_rollout_beyond_the_machines_memory_is_refused():
    check_rollout_memory(128, 5, "a2c", memory=2**30)  # 128 x 6 x 100,352 B = 77 MB
    # 4,096 x 101 samples x 512 x 49 x 4 B = 41.5 GB = 38.7 GiB
    with pytest.raises(TrainConfigError, match=r"'num_envs' x 'rollout' \(4,096 x 100\) need about 38\.7 GiB"):
        check_rollout_memory(4096, 100, "a2c", memory=16 * 2**30)
    check_rollout_memory(4096, 100, "a3c", memory=2**30)  # A3C keeps no batched rollout


@pytest.mark.parametrize("item", ["lr=inf", "num_envs=1e20", "seed=-1"])
def test_a_refused_option_leaves_no_run_folder(test_dataset, tmp_path, capsys, item):
    run = tmp_path / "run"
    assert main(["train", "quick", f"data={test_dataset}", *TINY, "total_steps=40", item, "--run-dir", str(run)]) == 2
    assert "error" in capsys.readouterr().err
    assert not run.exists()


@pytest.mark.parametrize("seed", ["18446744073709551616", "2147483648", "-1"])
def test_eval_checks_its_seed_as_train_does(test_dataset, capsys, seed):
    assert main(["eval", "--agent", "random", "--data", str(test_dataset), "--split", "val", "--seed", seed]) == 2
    assert "--seed must be in 0 .. 2**31 - 1" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [2**64, 2**32, -1])
def test_the_gym_envs_check_their_reset_seed(test_dataset, seed):
    """An env's seed is one 32-bit word (the seeds a run derives for its env workers reach 2**32 - 1)."""
    import gymnasium as gym

    import mtnav.gym  # noqa: F401 - registers the env

    env = gym.make("mtnav/ObjectNav-v0", data=str(test_dataset), split="val")
    with pytest.raises(OptionError, match=r"reset\(seed=...\) must be in 0 \.\. 2\*\*32 - 1"):
        env.reset(seed=seed)
    env.reset(seed=2**32 - 1)
    env.close()


def test_option_values_are_never_interpolated(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("MTNAV_SECRET", "leaked")
    assert main(["config", "show", "quick", "name=run_${oc.env:MTNAV_SECRET}", "data=d/${train.lr}"]) == 0
    shown = capsys.readouterr().out
    assert "name: run_${oc.env:MTNAV_SECRET}" in shown and "data: d/${train.lr}" in shown
    assert "leaked" not in shown
    cfg = train_config("quick", ["name=run_${oc.env:MTNAV_SECRET}"])
    assert cfg.name == "run_${oc.env:MTNAV_SECRET}" and cfg.run_name == "run_${oc.env:MTNAV_SECRET}"
    # a config.yaml (and so a budget file's options, which take the same reader) is read literally too
    (tmp_path / "config.yaml").write_text("train:\n  name: r_${oc.env:MTNAV_SECRET}\n  total_steps: 10\ntask: {}\n"
                                          "model: {preset: small}\n")
    assert read_config(tmp_path / "config.yaml").name == "r_${oc.env:MTNAV_SECRET}"


def test_eval_of_a_run_folder_names_its_best_checkpoint(test_dataset, tmp_path, capsys):
    run = tmp_path / "run"
    train(_cfg(test_dataset, "total_steps=40"), run)
    assert main(["eval", "--agent", str(run), "--data", str(test_dataset), "--split", "val"]) == 2
    err = capsys.readouterr().err
    assert "is a run folder, not a checkpoint file" in err and str(run / "checkpoints" / "best.pt") in err


def test_config_show_of_a_missing_folder_says_so(tmp_path, capsys):
    assert main(["config", "show", str(tmp_path / "runs" / "mt")]) == 2
    err = capsys.readouterr().err
    assert "no such run folder" in err
    assert main(["config", "show", str(tmp_path)]) == 2
    assert "a folder without a config.yaml" in capsys.readouterr().err


def test_a_rollout_the_machine_cannot_hold_is_refused_before_the_run_folder(test_dataset, tmp_path, capsys,
                                                                             monkeypatch):
    """A fact of the machine that trains: refused by `mtnav train` before it writes anything, while the same
    config still reads on a machine that only shows it."""
    import mtnav.config.train as config

    monkeypatch.setattr(config, "physical_memory", lambda: 2**20)  # a 1 MiB machine
    run = tmp_path / "run"
    assert main(["train", "quick", f"data={test_dataset}", *TINY, "total_steps=40", "--run-dir", str(run)]) == 2
    assert "need about" in capsys.readouterr().err and not run.exists()
    assert main(["config", "show", "quick", "num_envs=4"]) == 0
