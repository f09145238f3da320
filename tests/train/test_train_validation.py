"""Validation during training: which episodes choose the best checkpoint."""

from __future__ import annotations

from mtnav.constants import CLASS_INDEX
from mtnav.models.zeroshot import unseen_classes
from mtnav.offline.reader import OfflineDataset
from mtnav.train.common import Validator
from mtnav.config.train_presets import train_config


def _validator(data, model: str, *extra: str) -> Validator:
    cfg = train_config(model, [f"data={data}", "size=small", "val_episodes=200", "progress=false", *extra])
    return Validator(OfflineDataset(data), cfg)


def test_zero_shot_validation_never_contains_an_unseen_class(test_dataset):
    full = _validator(test_dataset, "mt")
    all_targets = {s.target for s in full.specs}
    for split in ("18/4", "14/8"):
        unseen = {CLASS_INDEX[c] for c in unseen_classes(split)}
        zs = _validator(test_dataset, "mt_zs", f"zs_split={split}")
        assert zs.specs and not {s.target for s in zs.specs} & unseen
        assert all_targets & unseen  # the plain val list has unseen-class goals, so something was left out
        left_out = [s for s in full.specs if s.target in unseen]
        assert zs.account["unseen_left_out"] == len(left_out) > 0
        assert len(zs.specs) + len(left_out) == len(full.specs)
