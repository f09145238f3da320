"""The training presets: ``quick`` and ``paper``, and :func:`train_config`, a preset plus ``key=value`` items.

Any model preset trains too, with the default training settings (``mtnav train baseline``).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from mtnav.config.model import ConfigError
from mtnav.config.model_presets import preset_config
from mtnav.config.train import TrainConfig, TrainConfigError, apply_items, deferred_validation


# The update schedule both presets share (docs/results/protocol/, 2 seeds): the batched trainer learns with it about
# as much per env step as the paper's A3C (val SR 25.0 vs 23.8 % at 50k); with the field's settings (lr 1e-4, Adam
# eps 1e-3, amsgrad, GAE 1, clip 100, 128 envs) it collapsed to an immediate Done (val SR 7.5 %) from 25k steps on.
LEARNING_SCHEDULE: dict[str, Any] = dict(trainer="a2c", num_envs=32, rollout=20, lr=7e-4, adam_eps=1e-5, amsgrad=False,
                                         gae_lambda=0.95, max_grad_norm=10.0)

# `quick` steps the same 640 samples an update as 128 environments x 5 steps: each kernel of the small model's
# step then runs on 4x the batch, 1.35-1.53x faster on 2 CPU cores (`mtnav bench train --preset quick`), and the
# updates per env step stay the same. Checked against 32 x 20 at equal steps, 2 seeds, best-on-val on 1,000 val
# episodes (docs/results/speed/): MT at 2M SR 82.0 +- 0.2 against 82.4 +- 0.5, DOA at 1.5M 33.7 +- 1.3 against
# 33.1 +- 7.8. At the paper's size it learned less by 400k steps (SR 34.9 +- 4.8 against 56.2 +- 0.0), so
# `paper` keeps 32 x 20, and `quick size=paper` wants `num_envs=32 rollout=20` too.
QUICK_BATCH: dict[str, Any] = dict(num_envs=128, rollout=5)

# `paper`: the seed's settings (3M episodes, R_MA in the first 1/15, the paper-size model) on the batched trainer,
# bf16 matmuls where fast; `trainer=a3c workers=18 lr=1e-4 adam_eps=1e-3 amsgrad=true gae_lambda=1
# max_grad_norm=100` is the paper's own trainer. `quick`: the `small` model, the wider batch, 2M steps (the length
# the learning-curve study, docs/results/curves/, shows still paying within 15 minutes on 2 cores), R_MA in its
# first 1/15, dropout 0.3, validated on 200 val episodes every 250k.
TRAIN_PRESETS: dict[str, dict[str, Any]] = {
    "paper": dict(model="paper", **LEARNING_SCHEDULE, precision="auto", total_episodes=3_000_000,
                  val_interval=2_000_000, val_episodes=250, ckpt_interval=1_000_000),
    "quick": dict(model="small", **{**LEARNING_SCHEDULE, **QUICK_BATCH}, total_steps=2_000_000, val_interval=250_000,
                  val_episodes=50, ckpt_interval=250_000),
}


def train_preset_names() -> tuple[str, ...]:
    return tuple(TRAIN_PRESETS)


def is_preset(name: str) -> bool:
    """Whether ``name`` is a training preset or a model preset."""
    if name in TRAIN_PRESETS:
        return True
    try:
        preset_config(name)
    except ConfigError:
        return False
    return True


def train_config(preset: str, overrides: Iterable[str] = ()) -> TrainConfig:
    """The config of training preset ``preset`` (or of a model preset, trained with the defaults), plus overrides,
    validated once (:func:`mtnav.config.run.run_config`, which also says which fields the overrides set).

    ``model=`` switches the model preset; the preset's own model overrides stay unless overridden again.
    """
    return merged(preset, overrides)[0]


def merged(preset: str, overrides: Iterable[str] = ()) -> tuple[TrainConfig, tuple[str, ...]]:
    """The preset with ``overrides`` applied in one parse, validated once; and the fields they set."""
    with deferred_validation():
        cfg, changed = apply_items(preset_base(preset), overrides)
    cfg.validate()
    return cfg, changed


def preset_base(preset: str) -> TrainConfig:
    """The config a preset starts from, before any override (not validated here: the merged config is)."""
    model = None
    if preset in TRAIN_PRESETS:
        base = dict(TRAIN_PRESETS[preset])
        base.setdefault("name", preset)
    else:
        try:
            model = preset_config(preset)
        except ConfigError:
            raise TrainConfigError(f"unknown preset {preset!r}: training presets {', '.join(TRAIN_PRESETS)}; or a "
                                   "model preset (mtnav model summary)") from None
        base = dict(model=preset, name=preset, total_steps=1_000_000)
    with deferred_validation():  # our own presets' values, typed already: no parse
        cfg = TrainConfig(**base)
    if model is not None and model.agent == "thinking":
        object.__setattr__(cfg, "_model", model)  # the preset just built, kept as model_config() keeps it
    return cfg
