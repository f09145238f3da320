"""``mtnav bench rows``: a row's model as one-thread jobs side by side, from a checkpoint, on the tiny dataset."""

from __future__ import annotations

import pytest
import torch

from mtnav.bench.rows import _checkpoint_of, _trainer_config, bench_row
from mtnav.errors import OptionError
from mtnav.models.policy import build_policy

pytestmark = pytest.mark.slow

TINY = ["num_envs=4", "rollout=5", "val_episodes=2", "progress=false", "compile=off", "lstm_hidden=32",
        "fusion_channels=4"]


def test_two_jobs_sum_their_rates_and_start_from_the_runs_checkpoint(test_dataset, tmp_path):
    cfg = _trainer_config("baseline", "budget", str(test_dataset), TINY)
    assert cfg.threads == 1 and cfg.val_interval == 0 and cfg.model == "baseline"
    best = tmp_path / "runs" / "baseline" / "seed0" / "checkpoints" / "best.pt"
    best.parent.mkdir(parents=True)
    torch.save({"state_dict": build_policy(cfg.model_config()).state_dict()}, best)
    assert _checkpoint_of(tmp_path, "baseline") == str(best)
    out = bench_row("baseline", "budget", str(test_dataset), TINY, str(best), 2, 0.5)
    assert len(out["per_job"]) == 2 and all(r > 0 for r in out["per_job"])
    assert out["steps_per_s"] == pytest.approx(sum(out["per_job"]), abs=0.2) and out["trained"]
    shares = [out[f"share_{k}"] for k in ("env", "policy_step", "update", "rest")]
    assert all(0.0 <= s <= 1.0 for s in shares) and sum(shares) == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(OptionError, match="runs/doa/seed0/checkpoints/best.pt"):
        _checkpoint_of(tmp_path, "doa")


def test_a_checkpoint_of_another_model_stops_the_bench(test_dataset, tmp_path):
    other = _trainer_config("mt", "budget", str(test_dataset), TINY)
    path = tmp_path / "mt.pt"
    torch.save({"state_dict": build_policy(other.model_config()).state_dict()}, path)
    with pytest.raises(RuntimeError, match="a job of 'baseline' exited"):
        bench_row("baseline", "budget", str(test_dataset), TINY, str(path), 1, 0.2)


def test_a_zero_shot_row_needs_the_embeddings_and_trains_with_them(test_dataset, glove):
    from mtnav.experiments.spec import ExperimentError

    with pytest.raises(ExperimentError, match="mt_zs_18_4.*--embeddings"):
        _trainer_config("mt_zs_18_4", "budget", str(test_dataset), TINY)
    cfg = _trainer_config("mt_zs_18_4", "budget", str(test_dataset), TINY, str(glove))
    assert cfg.model_config().embeddings == str(glove.resolve()) and cfg.model_config().zs_split == "18/4"
    out = bench_row("mt_zs_18_4", "budget", str(test_dataset), TINY, None, 1, 0.5, str(glove))
    assert out["per_job"][0] > 0 and not out["trained"]
