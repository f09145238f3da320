"""``bench_env`` runs end to end and reports every figure with its target (a smoke test, not a timing test)."""

from __future__ import annotations

from mtnav.bench.env import TARGETS, bench_env
from mtnav.testing.toy import write_toy_dataset


def test_bench_env_reports_figures_and_targets(tmp_path, capsys):
    root = write_toy_dataset(tmp_path / "d", ("FloorPlan21", "FloorPlan221"))
    out = bench_env(root, seconds=0.1, num_envs=64)
    assert out["scenes"] == 2
    for key, target in TARGETS.items():
        assert out[key] > 0 and out[f"{key}_target"] == target
        assert out[f"{key}_ok"] == (out[key] <= target if key.startswith("rss") else out[key] >= target)
    assert out["feature_us_per_state"] > 0 and out["task_us_per_step"] >= 0
    printed = capsys.readouterr().out
    assert "single env" in printed
    assert "vector64_cells_steps_per_s" not in out and "maps as cells" not in printed  # toy stores: no cell table


def test_bench_env_times_the_cells_form_on_compact_data(test_dataset, capsys):
    out = bench_env(test_dataset, seconds=0.1, num_envs=8)
    assert out["vector8_cells_steps_per_s"] > 0 and out["vector8_steps_per_s"] > 0
    assert "maps as cells" in capsys.readouterr().out
