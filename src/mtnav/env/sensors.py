"""The added sensors of one env (:mod:`mtnav.contracts.sensors`): what they read of each step, and their values.

Both envs hold one :class:`AddedSensors`: it keeps the action that led to each env's current observation (the one
fact of a step that the observation does not already hold) and computes every added sensor for the rows being
observed, checking that each returns the shape and dtype it declared.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mtnav.contracts import NO_ACTION, Sensor, StepView, added_sensors


class AddedSensors:
    """The sensors called ``names`` for ``num_envs`` env rows; empty (and free) when ``names`` is empty."""

    def __init__(self, names: Sequence[str], num_envs: int) -> None:
        self.sensors: tuple[Sensor, ...] = added_sensors(names)
        self.last_action = np.full(int(num_envs), NO_ACTION, np.int64)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.sensors)

    def __bool__(self) -> bool:
        return bool(self.sensors)

    def begin(self, rows: np.ndarray | Sequence[int]) -> None:
        """Episodes start in ``rows``: no action led to their first observation."""
        if self.sensors:
            self.last_action[rows] = NO_ACTION

    def acted(self, rows: np.ndarray | slice, actions: np.ndarray) -> None:
        """The envs of ``rows`` took ``actions`` (nothing to keep without sensors: the env's step stays as it was)."""
        if self.sensors:
            self.last_action[rows] = actions

    def observe(self, rows: np.ndarray | slice, moved: np.ndarray, pose: np.ndarray, steps: np.ndarray
                ) -> dict[str, np.ndarray]:
        """Every added sensor's ``(B, *shape)`` values for the envs of ``rows``: ``moved`` and ``pose`` are those
        rows', ``steps`` every env's step count."""
        if not self.sensors:
            return {}
        view = StepView(action=self.last_action[rows].copy(), moved=np.asarray(moved, bool),
                        pose=np.asarray(pose, np.float32), steps=np.asarray(steps[rows], np.int64))
        b = len(view.action)
        out = {}
        for s in self.sensors:
            value = np.asarray(s.observe(view))
            want = (b, *s.shape)
            if value.shape != want:
                raise ValueError(f"sensor {s.name!r} returned shape {value.shape} for {b} env(s); it declares "
                                 f"{tuple(s.shape)} a row, so {want}")
            if not (np.issubdtype(value.dtype, np.floating if s.dtype == "float32" else np.integer)
                    or value.dtype == bool):
                raise ValueError(f"sensor {s.name!r} returned dtype {value.dtype}; it declares {s.dtype}")
            out[s.name] = np.ascontiguousarray(value, dtype=s.dtype)
        return out
