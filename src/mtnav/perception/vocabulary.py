"""The fixed vocabulary of the 7×7 semantic view: surface classes and depth bins.

A view code is ``surface_class * N_DEPTH_BINS + depth_bin``. The vocabulary is append-only: a code, once given,
never changes meaning, so compact datasets stay readable when types are added (there is headroom up to
``N_SURFACE_CLASSES``).
"""

from __future__ import annotations

import numpy as np

# Structural surfaces first, then every AI2-THOR 5.0 object type in procthor's iTHOR+RoboTHOR metadata (118),
# in alphabetical order. "other" takes any type not listed (e.g. a new ProcTHOR asset type).
STRUCTURAL: tuple[str, ...] = ("void", "floor", "wall", "ceiling", "other")
OBJECT_TYPES: tuple[str, ...] = (
    "AlarmClock", "AluminumFoil", "Apple", "ArmChair", "BaseballBat", "BasketBall", "Bathtub", "BathtubBasin",
    "Bed", "Blinds", "Book", "Boots", "Bottle", "Bowl", "Box", "Bread", "ButterKnife", "CD", "Cabinet", "Candle",
    "CellPhone", "Chair", "Cloth", "CoffeeMachine", "CoffeeTable", "CounterTop", "CreditCard", "Cup", "Curtains",
    "Desk", "DeskLamp", "Desktop", "DiningTable", "DishSponge", "DogBed", "Drawer", "Dresser", "Dumbbell", "Egg",
    "Faucet", "Floor", "FloorLamp", "Footstool", "Fork", "Fridge", "GarbageBag", "GarbageCan", "HandTowel",
    "HandTowelHolder", "HousePlant", "Kettle", "KeyChain", "Knife", "Ladle", "Laptop", "LaundryHamper", "Lettuce",
    "LightSwitch", "Microwave", "Mirror", "Mug", "Newspaper", "Ottoman", "Painting", "Pan", "PaperTowelRoll",
    "Pen", "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "Poster", "Pot", "Potato", "RemoteControl",
    "RoomDecor", "Safe", "SaltShaker", "ScrubBrush", "Shelf", "ShelvingUnit", "ShowerCurtain", "ShowerDoor",
    "ShowerGlass", "ShowerHead", "SideTable", "Sink", "SinkBasin", "SoapBar", "SoapBottle", "Sofa", "Spatula",
    "Spoon", "SprayBottle", "Statue", "Stool", "StoveBurner", "StoveKnob", "TVStand", "TableTopDecor", "TeddyBear",
    "Television", "TennisRacket", "TissueBox", "Toaster", "Toilet", "ToiletPaper", "ToiletPaperHanger", "Tomato",
    "Towel", "TowelHolder", "VacuumCleaner", "Vase", "Watch", "WateringCan", "Window", "WineBottle",
)
SURFACE_CLASSES: tuple[str, ...] = STRUCTURAL + OBJECT_TYPES
N_SURFACE_CLASSES = 160  # codes 123..159 are reserved headroom
VOID, FLOOR, WALL, CEILING, OTHER = range(5)
SURFACE_INDEX: dict[str, int] = {name: i for i, name in enumerate(SURFACE_CLASSES)}
SURFACE_INDEX["Floor"] = FLOOR  # the iTHOR Floor object is the floor surface, not an object class
SURFACE_INDEX["Wall"] = WALL  # procedural apartments' interior wall objects are wall surface

# Depth bins: 0.75 m wide, the last open-ended, so that 1.5 m (the success distance) is a bin edge.
DEPTH_BIN_WIDTH = 0.75
N_DEPTH_BINS = 8
DEPTH_BIN_EDGES: tuple[float, ...] = tuple(DEPTH_BIN_WIDTH * k for k in range(1, N_DEPTH_BINS))
N_CODES = N_SURFACE_CLASSES * N_DEPTH_BINS

assert len(SURFACE_CLASSES) <= N_SURFACE_CLASSES and len(set(SURFACE_CLASSES)) == len(SURFACE_CLASSES)


def surface_class(object_type: str) -> int:
    """Surface class of an object type; unknown types are ``OTHER`` rather than an error (new assets)."""
    return SURFACE_INDEX.get(object_type, OTHER)


def depth_bin(depth: np.ndarray) -> np.ndarray:
    """Depth bin (0..N_DEPTH_BINS-1) of distances in metres."""
    return np.searchsorted(np.asarray(DEPTH_BIN_EDGES), np.asarray(depth), side="right").astype(np.uint16)


def view_code(surface: np.ndarray, depth: np.ndarray) -> np.ndarray:
    """``surface * N_DEPTH_BINS + depth_bin(depth)`` as uint16."""
    return (np.asarray(surface, dtype=np.uint16) * N_DEPTH_BINS + depth_bin(depth)).astype(np.uint16)
