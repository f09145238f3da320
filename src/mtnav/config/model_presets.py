"""Named models from one code path: two sizes (``paper``, ``small``) times the paper's ablations and baselines.

A preset is an ablation (which thinkings, MTC, R_MA, zero-shot) at a size. ``paper`` is the full MT model at the
paper's and its family's sizes (64-channel maps, LSTM input 7*7*64 = 3136, a 2-layer LSTM of 512); ``small`` is
the full MT model at sizes that train in minutes on 2 CPU cores. Every other preset uses the paper size unless
the override ``size=small`` is given, e.g. ``preset_config("doa", ["size=small"])``.

| preset | thinkings | MTC | R_MA | paper |
|---|---|---|---|---|
| ``mt`` (= ``paper``) | all five | on | early | Table 1 last row, Table 2 row 1 |
| ``it``, ``it_st``, ``it_st_nt``, ``it_st_nt_et`` | that prefix | on (``it``: off) | early (``it``: off) | Table 1 |
| ``no_mtc`` / ``no_rma`` / ``rma_all`` | all five | off / on / on | early / off / all | Table 2 rows 2-4 |
| ``baseline`` | intuition | off | off | the paper's baseline |
| ``doa`` | intuition + search (DOA attention) | off | off | DOA, the main comparison |
| ``mt_zs`` | all five, semantic targets | on | early | appendix C (``zs_split=14/8`` for the other split) |
| ``random`` | none | - | - | Random |
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from mtnav.contracts import PAPER_THINKINGS
from mtnav.config.model import ConfigError, ModelConfig, parse_overrides

# Sizes: field -> value. `paper` equals the ModelConfig defaults, written out so the two presets read side by side.
SIZES: dict[str, dict[str, Any]] = {
    "paper": dict(
        intuition_channels=64, search_attention_dim=512, search_heads=8, search_target_dim=64,
        navigation_channels=32, navigation_tcn_channels=16, target_hidden=32, exploration_channels=32,
        obstacle_channels=32, mtc_hidden=64, fusion_channels=64, lstm_hidden=512, lstm_layers=2, critic_hidden=64,
    ),
    "small": dict(
        intuition_channels=16, search_attention_dim=32, search_heads=4, search_target_dim=16,
        navigation_channels=16, navigation_tcn_channels=8, target_hidden=16, exploration_channels=16,
        obstacle_channels=16, mtc_hidden=16, fusion_channels=8, lstm_hidden=128, lstm_layers=1, critic_hidden=32,
    ),
}


def _mt(**changes: Any) -> ModelConfig:
    return ModelConfig(**changes)


def _subset(n: int) -> Callable[[], ModelConfig]:
    names = PAPER_THINKINGS[:n]
    return lambda: ModelConfig(thinkings=names, mtc=n > 1, rma="early" if n > 1 else "off")


# name -> (factory of the ablation at default sizes, size it is built at unless overridden)
PRESETS: dict[str, tuple[Callable[[], ModelConfig], str]] = {
    "paper": (_mt, "paper"),
    "small": (_mt, "small"),
    "mt": (_mt, "paper"),
    "it": (_subset(1), "paper"),
    "it_st": (_subset(2), "paper"),
    "it_st_nt": (_subset(3), "paper"),
    "it_st_nt_et": (_subset(4), "paper"),
    "no_mtc": (lambda: _mt(mtc=False), "paper"),
    "no_rma": (lambda: _mt(rma="off"), "paper"),
    "rma_all": (lambda: _mt(rma="all"), "paper"),
    "baseline": (lambda: _mt(thinkings=("intuition",), mtc=False, rma="off"), "paper"),
    "doa": (lambda: _mt(thinkings=("intuition", "search"), mtc=False, rma="off"), "paper"),
    "mt_zs": (lambda: _mt(zero_shot=True), "paper"),
    "random": (lambda: _mt(agent="random", thinkings=(), mtc=False, rma="off"), "paper"),
}


def preset_names() -> tuple[str, ...]:
    return tuple(PRESETS)


def preset_config(name: str, overrides: Iterable[str] | Mapping[str, Any] = ()) -> ModelConfig:
    """The config of preset ``name`` with ``key=value`` overrides applied (``size=`` first, then the rest)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown model preset {name!r}; known presets: {', '.join(PRESETS)}")
    factory, default_size = PRESETS[name]
    changes = parse_overrides(overrides)
    size = changes.pop("size", default_size)
    if size not in SIZES:
        raise ConfigError(f"model option 'size' is {size!r}; choose one of {', '.join(SIZES)}")
    base = factory()
    return ModelConfig.from_dict({**base.to_dict(), **SIZES[size], "size": size, **changes})
