"""The observation's keys as declarations: every key the env can give is a :class:`Sensor` registered here.

The env's own keys (the table of docs/architecture.md) are *core* sensors: the env computes them in its fused
numpy path, and they are registered so that their names are reserved and listed. A thinking that needs an input
the env does not give yet declares an *added* sensor, a function of the step (:class:`StepView`) that returns
one row per env, and lists it in its class's ``sensors``; then

- the observation space of both envs (:func:`mtnav.env.spaces.observation_space`) gets a box of its shape,
- the single env, the vector env and its worker processes compute it at every reset and step,
- the model's synthetic observations (:func:`mtnav.models.observation.dummy_observation`) hold it, and
- every env a run trains, validates and evaluates on is built with the sensors its model's thinkings name
  (:meth:`mtnav.config.model.ModelConfig.sensors`).

A sensor sees what the agent itself knows of its step (the action it took, whether it moved, its pose relative to
the episode's start, its step count), never the target: a zero-shot model's inputs may depend on its target only
through the embedding (:mod:`mtnav.env.zeroshot`). An input that must remember more than one step belongs to the
memories (:mod:`mtnav.env.memory`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from mtnav.contracts.plugins import load_plugins

NO_ACTION = -1  # StepView.action at an episode's first observation: no action led there


@dataclass(frozen=True)
class StepView:
    """What an added sensor reads of one batched step: numpy arrays with one row per env (the single env passes
    a batch of one). The rows are the envs whose observation is being made (at a reset, only the reset ones)."""

    action: Any  # (B,) int64: the action that led to this observation; NO_ACTION at an episode's start
    moved: Any  # (B,) bool: that action succeeded (False after a collision; True at an episode's start)
    pose: Any  # (B, 4) float32: x, z relative to the episode's start, rotation, horizon
    steps: Any  # (B,) int64: actions taken in this episode so far


@dataclass(frozen=True)
class Sensor:
    """One observation key: its name, per-env ``shape`` and ``dtype``, bounds, and how it is computed.

    ``observe`` maps a :class:`StepView` to an array ``(B, *shape)`` of ``dtype``; None marks a core sensor,
    which the env writes itself (its shape may then name a memory capacity, as ``InputSpec`` does).
    """

    name: str
    shape: tuple[int | str, ...]
    observe: Callable[[StepView], Any] | None = None
    dtype: str = "float32"
    low: float = float("-inf")
    high: float = float("inf")
    help: str = ""

    @property
    def core(self) -> bool:
        return self.observe is None


_SENSORS: dict[str, Sensor] = {}


def register_sensor(sensor: Sensor) -> Sensor:
    """Make ``sensor`` available to envs and thinkings; the same sensor again is a no-op, another of a name an
    error (a core key cannot be replaced)."""
    if not isinstance(sensor.name, str) or not sensor.name.isidentifier():
        raise ValueError(f"a sensor needs a name that is an identifier, got {sensor.name!r}")
    if sensor.dtype not in ("float32", "int64"):
        raise ValueError(f"sensor {sensor.name!r}: dtype must be float32 or int64, got {sensor.dtype!r}")
    if not sensor.core and not all(isinstance(n, int) and n > 0 for n in sensor.shape):
        raise ValueError(f"sensor {sensor.name!r}: an added sensor's shape holds positive ints, got {sensor.shape}")
    known = _SENSORS.get(sensor.name)
    if known is not None and known != sensor:
        what = "one of the env's own keys" if known.core else "already registered"
        raise ValueError(f"a sensor named {sensor.name!r} is {what}; choose another name")
    _SENSORS[sensor.name] = sensor
    return sensor


def sensor(name: str) -> Sensor:
    """The registered sensor ``name``; an unknown name is an error listing the known ones."""
    if name not in _SENSORS:
        load_plugins()  # a sensor of another package registers with its thinking
    try:
        return _SENSORS[name]
    except KeyError:
        raise ValueError(f"unknown sensor {name!r}; known: {', '.join(sorted(_SENSORS))} (a sensor of another "
                         "package is registered with its thinking, found through the `mtnav.thinkings` entry "
                         "point)") from None


def added_sensors(names: Iterable[str]) -> tuple[Sensor, ...]:
    """The added (non-core) sensors called ``names``, in order and once each; a core name is an error."""
    out = []
    for name in dict.fromkeys(names):
        s = sensor(name)
        if s.core:
            raise ValueError(f"sensor {name!r} is one of the env's own keys: every env gives it already")
        out.append(s)
    return tuple(out)


def registered_sensors() -> tuple[Sensor, ...]:
    """Every sensor, the env's own first, then those of plug-ins in registration order."""
    load_plugins()
    return tuple(_SENSORS.values())


# The env's own keys (docs/architecture.md's table); shapes as InputSpec writes them, capacities by name.
for _name, _shape, _dtype, _help in (
    ("image", (512, 7, 7), "float32", "the ResNet-18 layer-4 map of the view"),
    ("image_cells", (49,), "int64", "the map as its 49 cells' rows of the env's cell table (cells=True)"),
    ("objects", (22, 262), "float32", "one detection row per class plus the target indicator column"),
    ("target", (), "int64", "the target class's index"),
    ("target_embedding", ("E",), "float32", "the target's word embedding (zero-shot models)"),
    ("pose", (4,), "float32", "x, z relative to the episode's start, rotation, horizon"),
    ("last_action_success", (1,), "float32", "1 unless the last action collided"),
    ("tomg", ("D_n", 9), "float32", "the target-oriented memory graph's sightings"),
    ("tomg_count", (), "int64", "valid TOMG rows"),
    ("history", ("D_e", 4), "float32", "the pose history"),
    ("history_count", (), "int64", "valid history rows"),
    ("obstacles", ("D_o", 2), "float32", "the unreachable cells met"),
    ("obstacle_count", (), "int64", "valid obstacle rows"),
):
    register_sensor(Sensor(_name, _shape, None, _dtype, help=_help))
CORE_SENSORS: tuple[str, ...] = tuple(_SENSORS)

__all__ = ["CORE_SENSORS", "NO_ACTION", "Sensor", "StepView", "added_sensors", "register_sensor",
           "registered_sensors", "sensor"]
