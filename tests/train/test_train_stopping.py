"""The plateau rule: on synthetic val curves, and in a run whose validations are scripted."""

from __future__ import annotations

import json

import pytest
import torch

from mtnav.train import bookkeeping
from mtnav.config.train import TrainConfigError
from mtnav.config.train_presets import train_config
from mtnav.train.run import train
from mtnav.config.stopping import PlateauRule, stop_reason

RULE = PlateauRule(window=1_000_000, delta=2.0, min_steps=1_500_000)


def _curve(*srs: float, every: int = 250_000) -> list[tuple[int, float]]:
    return [(every * (i + 1), sr) for i, sr in enumerate(srs)]


def _first_stop(rule: PlateauRule, curve: list[tuple[int, float]]) -> int | None:
    """The step at which a run validated along ``curve`` stops (None: it trains to its maximum)."""
    for i in range(1, len(curve) + 1):
        if rule.reached(curve[:i]):
            return curve[i - 1][0]
    return None


def test_a_flat_curve_stops_at_the_minimum_length():
    # 250k..: flat at 45; the first step with a validation one window back is 1.25M, the minimum is 1.5M
    assert _first_stop(RULE, _curve(*[45.0] * 12)) == 1_500_000


def test_a_rising_curve_trains_on_until_it_flattens():
    # +3 points every 250k up to 2M, then flat: at 2.75M the best (24) is 24 - 21 (best at 1.75M) = 3 above; at
    # 3M it is 24 - 24 = 0 above the best at 2M
    srs = [3.0 * i for i in range(1, 9)] + [24.0] * 8
    assert _first_stop(RULE, _curve(*srs)) == 3_000_000


def test_a_curve_that_rises_slowly_but_steadily_keeps_training():
    # +0.6 points every 250k is +2.4 a million steps: never below the 2-point rise the rule asks for
    assert _first_stop(RULE, _curve(*[10 + 0.6 * i for i in range(20)])) is None


def test_the_best_so_far_counts_not_the_last_validation():
    # a dip after a peak: the best stays 50, so the curve has not risen one window after the peak
    srs = [20.0, 35.0, 50.0, 40.0, 42.0, 44.0, 46.0, 48.0]
    assert _first_stop(PlateauRule(1_000_000, 2.0, 0), _curve(*srs)) == 1_750_000
    # rising by exactly delta is rising: stop needs strictly less
    assert not PlateauRule(500_000, 2.0, 0).reached(_curve(10.0, 10.0, 12.0))
    assert PlateauRule(500_000, 2.0, 0).reached(_curve(10.0, 10.0, 11.99))


def test_an_inactive_rule_never_stops_and_the_caps_come_first():
    assert _first_stop(PlateauRule(0), _curve(*[45.0] * 12)) is None
    flat = _curve(*[45.0] * 8)
    assert stop_reason(RULE, flat, 2_000_000, 2_000_000, 10, 0) == "total_steps"
    assert stop_reason(RULE, flat, 1_000_000, 0, 500, 500) == "total_episodes"
    assert stop_reason(RULE, flat, 2_000_000, 4_000_000, 10, 0) == "plateau"
    assert stop_reason(RULE, flat, 2_010_000, 4_000_000, 10, 0) is None  # only decided at a validation


def test_the_options_are_checked(test_dataset):
    base = [f"data={test_dataset}", "total_steps=1000"]
    with pytest.raises(TrainConfigError, match="val_interval"):
        train_config("quick", [*base, "plateau_window=500", "val_interval=0"])
    with pytest.raises(TrainConfigError, match="val_interval"):
        train_config("quick", [*base, "plateau_window=100", "val_interval=200"])
    with pytest.raises(TrainConfigError, match="min_steps"):
        train_config("quick", [*base, "min_steps=2000"])
    with pytest.raises(TrainConfigError, match="plateau_delta"):
        train_config("quick", [*base, "plateau_window=500", "val_interval=100", "plateau_delta=0"])


class _Scripted:
    """Stands in for the validator: returns the next SR of a script, and counts its calls."""

    script: list[float] = []
    calls = 0

    def __init__(self, *args, **kwargs) -> None:
        pass

    def __call__(self, model) -> dict[str, float]:
        sr = _Scripted.script[min(_Scripted.calls, len(_Scripted.script) - 1)]
        _Scripted.calls += 1
        return {"success": sr, "spl": sr / 2, "episodes": 8.0}


TINY = ["num_envs=8", "rollout=10", "val_episodes=2", "val_envs=4", "progress=false", "threads=1",
        "lstm_hidden=32", "fusion_channels=4", "compile=off"]
RULED = ["val_interval=80", "ckpt_interval=80", "plateau_window=240", "plateau_delta=2", "keep_last=10"]


@pytest.mark.slow
def test_a_run_stops_where_its_scripted_curve_flattens_and_a_resume_keeps_the_curve(test_dataset, tmp_path,
                                                                                     monkeypatch):
    # val SR 10, 30, 31, 31.5, 31.8 at steps 80..400 (8 envs x 10 steps an update): at 400 the best (31.8) is
    # 1.8 points above the best at 160 (30), so the run stops there and its final validation is the one at 400
    monkeypatch.setattr(bookkeeping, "Validator", _Scripted)
    _Scripted.script, _Scripted.calls = [0.10, 0.30, 0.31, 0.315, 0.318, 0.9], 0
    cfg = train_config("quick", [f"data={test_dataset}", *TINY, *RULED, "total_steps=8000"])
    summary = train(cfg, tmp_path / "full")
    assert summary["steps"] == 400 and summary["stop"]["reason"] == "plateau"
    assert _Scripted.calls == 5  # no second validation at the stop
    assert [s for s, _ in summary["stop"]["val_curve"]] == [80, 160, 240, 320, 400]
    written = json.loads((tmp_path / "full" / "metrics" / "summary.json").read_text())
    assert written["stop"]["step"] == 400 and written["best_val"]["step"] == 400

    # the same run cut at 320 by its cap, then resumed with the cap raised: the curve comes back from the
    # checkpoint, so it stops at 400 too
    _Scripted.calls = 0
    cut = train(train_config("quick", [f"data={test_dataset}", *TINY, *RULED, "total_steps=320"]), tmp_path / "cut")
    assert cut["steps"] == 320 and cut["stop"]["reason"] == "total_steps"
    resumed = train(cfg, tmp_path / "cut", resume=True, changed={"total_steps": 8000})
    assert resumed["steps"] == 400 and resumed["stop"]["reason"] == "plateau"
    assert resumed["stop"]["val_curve"] == summary["stop"]["val_curve"]


@pytest.mark.slow
def test_a_finished_run_extended_under_a_longer_rule_equals_the_run_trained_under_it(test_dataset, tmp_path,
                                                                                       monkeypatch):
    # val SR 10, 30, 31, 31.5, 31.8, then 90: with no minimum the run stops at 400 (as above); with min_steps=560
    # it trains on, and the best (90 from 480) is no longer rising one window later, at 720
    monkeypatch.setattr(bookkeeping, "Validator", _Scripted)
    script = [0.10, 0.30, 0.31, 0.315, 0.318, 0.9]
    base = [f"data={test_dataset}", *TINY, *RULED, "total_steps=8000"]
    _Scripted.script, _Scripted.calls = script, 0
    longer = train(train_config("quick", [*base, "min_steps=560"]), tmp_path / "longer")
    assert longer["steps"] == 720 and longer["stop"]["reason"] == "plateau"
    _Scripted.calls = 0
    short = train(train_config("quick", base), tmp_path / "short")
    assert short["steps"] == 400
    # its stop checkpoint as older code wrote it, without the training time: the finished run's summary gives it
    stop_ckpt = tmp_path / "short" / "checkpoints" / "ckpt-000000000400.pt"
    payload = torch.load(stop_ckpt, weights_only=True)
    payload["extra"].pop("train_seconds")
    torch.save(payload, stop_ckpt)
    extended = train(train_config("quick", base), tmp_path / "short", resume=True, changed={"min_steps": 560})
    assert extended["steps"] == 720 and extended["stop"]["val_curve"] == longer["stop"]["val_curve"]
    assert extended["param_digest"] == longer["param_digest"]  # the resume is exact: the same weights
    assert extended["seconds"] == pytest.approx(short["seconds"] + extended["sitting_seconds"])  # both sittings


# The budget study's measured curves (docs/results/budget/curves.json; val SR on all 1,000 val episodes): the
# Baseline of its first sitting, validated every 1M steps to 29M, and DOA as the issue (#32) measured it.
BASELINE_30M = [35.3, 33.1, 35.4, 37.1, 41.1, 44.8, 46.7, 48.9, 49.8, 48.5, 50.6, 51.9, 52.1, 52.5, 50.8, 53.5, 54.1,
                48.7, 50.3, 53.2, 50.5, 52.9, 53.0, 52.3, 50.5, 53.8, 53.0, 53.2, 53.3]
DOA_30M = [(1, 32.9), (2, 37.8), (3, 45.7), (4, 47.0), (5, 51.2), (7, 56.8), (12, 59.8), (20, 65.2), (29, 69.6)]
# the budget study's IT+ST, seed 0 (docs/results/budget/curves.json): val SR at 1M, 2M, ..., 30M
IT_ST_30M = [35.6, 38.9, 42.2, 55.2, 58.0, 63.6, 67.3, 66.2, 70.2, 66.8, 64.7, 67.3, 69.4, 72.5, 70.6, 72.2, 72.9,
             69.9, 70.9, 71.0, 72.1, 73.8, 72.0, 72.8, 74.1, 73.1, 75.2, 75.9, 74.5, 75.4]


def test_the_budget_rule_on_the_curves_it_was_chosen_from():
    """At 22M the Baseline's best (54.1, at 17M) is 2.2 points above its best by 12M (51.9): below the 3-point
    threshold, so it stops; at 21M the gain over 11M was 54.1 - 50.6 = 3.5 and it went on. DOA gains 8.4 and 9.8
    points over the 10M windows ending at 20M and 29M: it never stops. The plateau rule (2 points over 1M, not
    before 3M) had stopped the Baseline at 3M."""
    from mtnav.config.stopping import BUDGET_RULE

    baseline = _curve(*BASELINE_30M, every=1_000_000)
    assert _first_stop(BUDGET_RULE, baseline) == 22_000_000
    assert _first_stop(BUDGET_RULE, [(m * 1_000_000, sr) for m, sr in DOA_30M]) is None
    assert _first_stop(PlateauRule(1_000_000, 2.0, 3_000_000), baseline) == 3_000_000


def test_the_budget_rule_would_stop_it_st_three_points_short_so_the_report_trains_a_fixed_budget():
    """IT+ST's best by 9M is 70.2 and by 19M 72.9 (at 17M): 2.7 points in 10M, so the rule stops it at 19M. It went
    on to 75.9 at 28M, 3.0 points more; the release report keeps its fixed 30M for that reason."""
    from mtnav.config.stopping import BUDGET_RULE

    it_st = _curve(*IT_ST_30M, every=1_000_000)
    stop = _first_stop(BUDGET_RULE, it_st)
    assert stop == 19_000_000
    best_then = max(sr for step, sr in it_st if step <= stop)
    assert (best_then, max(sr for _, sr in it_st)) == (72.9, 75.9)
