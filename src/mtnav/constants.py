"""Facts of the task shared by every layer: classes, actions, grid, room types and splits.

These are the conventions of the SAVN/HOZ/DOA/MT family of offline AI2-THOR datasets, so that data built here
and data downloaded by a user mean the same thing.
"""

from __future__ import annotations

from mtnav.errors import OptionError

# The 22 target classes of the field, in the field's order (index = label - 1 in the DETR files).
TARGET_CLASSES: tuple[str, ...] = (
    "AlarmClock", "Book", "Bowl", "CellPhone", "Chair", "CoffeeMachine", "DeskLamp", "FloorLamp",
    "Fridge", "GarbageCan", "Kettle", "Laptop", "LightSwitch", "Microwave", "Pan", "Plate", "Pot",
    "RemoteControl", "Sink", "StoveBurner", "Television", "Toaster",
)
NUM_CLASSES = len(TARGET_CLASSES)
CLASS_INDEX: dict[str, int] = {c: i for i, c in enumerate(TARGET_CLASSES)}
NO_OBJECT_LABEL = NUM_CLASSES + 1  # DETR label 23 = "no object"

# The episode pickles carry a 60x1 one-hot "glove_embedding" over SAVN's alphabetical 60-class list; these are
# the positions of the 22 targets in it (recovered from the released val pickles).
SAVN60_INDEX: dict[str, int] = {
    "AlarmClock": 0, "Book": 3, "Bowl": 4, "CellPhone": 10, "Chair": 11, "CoffeeMachine": 12, "DeskLamp": 14,
    "FloorLamp": 18, "Fridge": 19, "GarbageCan": 20, "Kettle": 22, "Laptop": 26, "LightSwitch": 27,
    "Microwave": 28, "Pan": 32, "Plate": 37, "Pot": 38, "RemoteControl": 39, "Sink": 42, "StoveBurner": 48,
    "Television": 50, "Toaster": 53,
}

# Actions, in the field's order. The first five are graph moves; Done ends the episode.
ACTIONS: tuple[str, ...] = ("MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown", "Done")
MOVE_AHEAD, ROTATE_LEFT, ROTATE_RIGHT, LOOK_UP, LOOK_DOWN, DONE = range(6)
NUM_ACTIONS = len(ACTIONS)
NUM_MOVES = 5

GRID_SIZE = 0.25  # metres between reachable cells
ROTATIONS: tuple[int, ...] = (0, 45, 90, 135, 180, 225, 270, 315)
ROTATION_STEP = 45
HORIZONS: tuple[int, ...] = (0, 30)  # 30 = looking down
HORIZON_STEP = 30
VISIBILITY_DISTANCE = 1.5  # metres, AI2-THOR's default visibilityDistance
AGENT_RADIUS = 0.2  # metres, the default agent's capsule radius
AGENT_HEIGHT = 1.8  # metres, the default agent's capsule height (centred on the body, y 0.9 above the floor)
AGENT_Y_ITHOR = 0.9009995  # the y that the field's grid.json records for iTHOR
FRAME_SIZE = 300  # pixels, the field's egocentric frame
FIELD_OF_VIEW = 90.0  # degrees, iTHOR's default fieldOfView

ROOM_TYPES: tuple[str, ...] = ("kitchen", "living_room", "bedroom", "bathroom")
# iTHOR floorplan numbering: kitchens 1-30, living rooms 201-230, bedrooms 301-330, bathrooms 401-430.
ROOM_OFFSET: dict[str, int] = {"kitchen": 0, "living_room": 200, "bedroom": 300, "bathroom": 400}
ROBOTHOR_ROOM = "apartment"


def ithor_scene(room_type: str, number: int) -> str:
    """The AI2-THOR name of the `number`-th (1-based) floorplan of a room type."""
    if not 1 <= number <= 30:
        raise OptionError(f"iTHOR floorplans are numbered 1-30 per room type, got {number}")
    return f"FloorPlan{ROOM_OFFSET[room_type] + number}"


def ithor_room_type(scene: str) -> str:
    """Room type of an iTHOR scene name such as ``FloorPlan212``."""
    if not scene.startswith("FloorPlan") or not scene[9:].isdigit():
        raise OptionError(f"not an iTHOR scene name: {scene!r}")
    n = int(scene[9:])
    for room, off in sorted(ROOM_OFFSET.items(), key=lambda kv: -kv[1]):
        if off < n <= off + 30:
            return room
    raise OptionError(f"not an iTHOR scene name: {scene!r}")


def ithor_split(scene: str) -> str:
    """train = floorplans 1-20 of each type, val = odd 21-29, test = even 22-30 (the field's actual split)."""
    n = int(scene[9:]) - ROOM_OFFSET[ithor_room_type(scene)]
    if n <= 20:
        return "train"
    return "val" if n % 2 == 1 else "test"


ROBOTHOR_TRAIN: tuple[str, ...] = tuple(f"FloorPlan_Train{i}_{j}" for i in range(1, 13) for j in range(1, 6))
ROBOTHOR_VAL: tuple[str, ...] = tuple(f"FloorPlan_Val{i}_{j}" for i in range(1, 4) for j in range(1, 6))
# RoboTHOR has no test split, and the paper reports its val apartments. A checkpoint chosen on the episodes it is
# reported on is chosen on its test: so here the five Val1 apartments are the selection split ("val") and the ten
# Val2-Val3 apartments the reported one ("test"), apartments apart (docs/reports.md).
ROBOTHOR_SELECT: tuple[str, ...] = tuple(s for s in ROBOTHOR_VAL if s.startswith("FloorPlan_Val1_"))
ROBOTHOR_REPORT: tuple[str, ...] = tuple(s for s in ROBOTHOR_VAL if s not in ROBOTHOR_SELECT)
ITHOR_SCENES: tuple[str, ...] = tuple(ithor_scene(r, n) for r in ROOM_TYPES for n in range(1, 31))


def scenes_for_split(split: str, source: str = "ithor", room_types: tuple[str, ...] = ROOM_TYPES) -> list[str]:
    """Scene names of a split: ``source`` is ``ithor`` or ``robothor``; ``split`` is train, val or test."""
    if source == "robothor":
        if split == "train":
            return list(ROBOTHOR_TRAIN)
        if split == "val":  # RoboTHOR's 15 val apartments: 5 to choose checkpoints on, 10 to report
            return list(ROBOTHOR_SELECT)
        if split == "test":
            return list(ROBOTHOR_REPORT)
        raise OptionError(f"unknown split {split!r}: choose train, val or test")
    if split not in ("train", "val", "test"):
        raise OptionError(f"unknown split {split!r}: choose train, val or test")
    return [s for s in ITHOR_SCENES if ithor_room_type(s) in room_types and ithor_split(s) == split]


def room_type_of(scene: str) -> str:
    """Room type of any scene name of the field (iTHOR floorplan or RoboTHOR apartment)."""
    if scene.startswith("FloorPlan_"):
        return ROBOTHOR_ROOM
    if scene.startswith(PROCEDURAL_PREFIX):  # Procedural_<room type>_<seed>_<index>
        room = scene[len(PROCEDURAL_PREFIX):].rsplit("_", 2)[0]
        if room in ROOM_TYPES or room == ROBOTHOR_ROOM:
            return room
        raise OptionError(f"not a procedural scene name: {scene!r}")
    return ithor_room_type(scene)


PROCEDURAL_PREFIX = "Procedural_"


def procedural_scene(room_type: str, seed: int, index: int) -> str:
    """Name of a procedural scene, e.g. ``Procedural_kitchen_7_0003`` (room type, dataset seed, index)."""
    return f"{PROCEDURAL_PREFIX}{room_type}_{seed}_{index:04d}"
