"""Which scenes are train, val and test.

iTHOR follows the field's actual split (train = floorplans 1-20 of each room type, val = odd 21-29, test = even
22-30); RoboTHOR has 60 train and 15 val apartments (the paper evaluates on val; there is no test split): here its Val1
apartments are the val split, on which checkpoints are chosen, and Val2-Val3 the test split that is reported, so
selection never sees a reported episode. A
procedural dataset of ``count`` scenes per room type puts index i into val when i % 5 == 3, test when
i % 5 == 4, train otherwise, so every room type has all three splits from five scenes on.
"""

from __future__ import annotations

from mtnav.constants import PROCEDURAL_PREFIX, ROBOTHOR_SELECT, ROBOTHOR_TRAIN, ROBOTHOR_VAL, ithor_split
from mtnav.errors import OptionError

SPLITS = ("train", "val", "test")
SPLITS_KEY = "splits"  # where a manifest's build section lists the scenes of each split


def split_of(scene: str, source: str = "thor") -> str:
    """The split of a scene by its name (for data without a manifest, and when building)."""
    if scene.startswith(PROCEDURAL_PREFIX):
        i = int(scene.rsplit("_", 1)[1])
        return {3: "val", 4: "test"}.get(i % 5, "train")
    if scene in ROBOTHOR_TRAIN:
        return "train"
    if scene in ROBOTHOR_VAL:  # Val1 chooses checkpoints, Val2-3 are reported (mtnav.constants.ROBOTHOR_SELECT)
        return "val" if scene in ROBOTHOR_SELECT else "test"
    if scene.startswith("FloorPlan") and scene[9:].isdigit():
        return ithor_split(scene)
    return "train"  # an unknown naming scheme: usable for training, never silently evaluated on


def check_split(split: str) -> str:
    if split not in SPLITS:
        raise OptionError(f"unknown split {split!r}: choose one of {', '.join(SPLITS)}")
    return split
