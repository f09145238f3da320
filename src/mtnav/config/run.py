"""One run's configuration, made once from the command line: :class:`RunConfig` (train, task, model).

``mtnav train PRESET key=value ...`` merges the preset and the items in one parse and validates the result once
(the preset's own config is not validated on its way: it is a step of the merge, not a run), then hands the
process this object. The training section is the flat :class:`~mtnav.config.train.TrainConfig` every command,
budget file and ``config.yaml`` reads and writes, with its typed sections (``run.train.sections``); the task and
the model are built from it once and kept.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from mtnav.config.model import ModelConfig
from mtnav.config.task import TaskConfig
from mtnav.config.train import TrainConfig
from mtnav.config.train_presets import merged


@dataclass(frozen=True)
class RunConfig:
    """A run: its training options (``train``), the task it trains (``task``) and the model (``model``), and which
    fields the command line set (``changed``: a resumed run may change only some of them)."""

    train: TrainConfig
    changed: tuple[str, ...] = ()

    @property
    def task(self) -> TaskConfig:
        return self.train.task

    @property
    def model(self) -> ModelConfig:
        return self.train.model_config()

    def changed_values(self) -> dict[str, object]:
        """The fields the command line set, with their values (what ``--resume`` compares with the run's)."""
        return {name: getattr(self.train, name) for name in self.changed}


def run_config(preset: str, items: Iterable[str] = ()) -> RunConfig:
    """The run of training preset ``preset`` (or a model preset) with ``key=value`` items: parsed once,
    validated once."""
    return RunConfig(*merged(preset, items))
