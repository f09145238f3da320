"""MT-ZS's fixed seen/unseen splits of the 22 classes (paper, appendix C), shared by models, training and tables.

"18/4: one object is extracted from each scene type (bedroom, living room, kitchen and bathroom) and placed into
the unseen objects category; 14/8: two objects from each. Once the target set has been divided, it will not be
changed." The paper does not list them; ours, fixed here, are picked per room type among the goals that occur
there (``ROOM_GOALS``, from the field's validation episodes) so that:

- every unseen class is a goal of its room type, and the 14/8 unseen set contains the 18/4 one;
- room-specific classes go first (Toaster only in kitchens, Television and FloorLamp only in living rooms,
  AlarmClock only in bedroom goals), so few room types lose a training goal they share;
- each has seen neighbours to be associated with (Toaster ~ Microwave, CoffeeMachine; Television ~
  RemoteControl; AlarmClock ~ CellPhone, Book; Pan ~ Pot; FloorLamp ~ DeskLamp; Laptop ~ CellPhone, Book);
- every room type keeps at least one seen goal for training (bathrooms, with only three goal classes,
  keep LightSwitch in 14/8).

| split | kitchen | living room | bedroom | bathroom |
|---|---|---|---|---|
| 18/4 | Toaster | Television | AlarmClock | Sink |
| 14/8 | Toaster, Pan | Television, FloorLamp | AlarmClock, Laptop | Sink, GarbageCan |
"""

from __future__ import annotations

from mtnav.constants import ROOM_TYPES, TARGET_CLASSES
from mtnav.errors import OptionError

# Goal classes of each room type in the field's validation episodes (test adds at most one kitchen class).
ROOM_GOALS: dict[str, tuple[str, ...]] = {
    "kitchen": ("Bowl", "Chair", "CoffeeMachine", "Fridge", "GarbageCan", "Kettle", "LightSwitch", "Microwave",
                "Pan", "Plate", "Pot", "Sink", "StoveBurner", "Toaster"),
    "living_room": ("Book", "CellPhone", "Chair", "DeskLamp", "FloorLamp", "GarbageCan", "Laptop", "LightSwitch",
                    "RemoteControl", "Television"),
    "bedroom": ("AlarmClock", "Book", "CellPhone", "Chair", "DeskLamp", "GarbageCan", "Laptop", "LightSwitch"),
    "bathroom": ("GarbageCan", "LightSwitch", "Sink"),
}

UNSEEN_BY_ROOM: dict[str, dict[str, tuple[str, ...]]] = {
    "18/4": {"kitchen": ("Toaster",), "living_room": ("Television",), "bedroom": ("AlarmClock",),
             "bathroom": ("Sink",)},
    "14/8": {"kitchen": ("Toaster", "Pan"), "living_room": ("Television", "FloorLamp"),
             "bedroom": ("AlarmClock", "Laptop"), "bathroom": ("Sink", "GarbageCan")},
}
ZS_SPLITS: tuple[str, ...] = tuple(UNSEEN_BY_ROOM)


def _check(split: str) -> None:
    if split not in UNSEEN_BY_ROOM:
        raise OptionError(f"unknown zero-shot split {split!r} (model option 'zs_split'); choose one of {ZS_SPLITS}")


def unseen_classes(split: str) -> tuple[str, ...]:
    """The unseen classes of a split, in class order."""
    _check(split)
    names = {c for per_room in UNSEEN_BY_ROOM[split].values() for c in per_room}
    return tuple(c for c in TARGET_CLASSES if c in names)


def seen_classes(split: str) -> tuple[str, ...]:
    """The classes that may be training targets (and that the detector sees while training), in class order."""
    unseen = set(unseen_classes(split))
    return tuple(c for c in TARGET_CLASSES if c not in unseen)


def seen_goals(split: str, room_type: str) -> tuple[str, ...]:
    """The training goals of a room type under a split."""
    _check(split)
    if room_type not in ROOM_GOALS:
        raise ValueError(f"unknown room type {room_type!r}; choose one of {ROOM_TYPES}")
    unseen = set(unseen_classes(split))
    return tuple(c for c in ROOM_GOALS[room_type] if c not in unseen)


__all__ = ["ROOM_GOALS", "UNSEEN_BY_ROOM", "ZS_SPLITS", "seen_classes", "seen_goals", "unseen_classes"]
