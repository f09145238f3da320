"""The observation's layout and the memories' sizes: what the env writes and the thinkings read.

Two object rows exist and must not be confused:

- a **detection row** (``DETECTION_ROW_DIM`` = 261): the best detection of one class in one state, as the dataset
  stores it and ``SceneData.object_matrix`` returns it — 256 appearance, box/300 (4), confidence;
- an **object row** of the observation (``OBJECT_ROW_DIM`` = 262): a detection row plus the target indicator
  (1 on the target class's row), the ``objects`` key the search thinking reads.

The field's DETR rows (264 values a detection, the dense ``detr_features_22cls.hdf5``) are laid out by
``DETR_*`` below. docs/architecture.md has the whole observation table.
"""

from __future__ import annotations

from mtnav.constants import NUM_CLASSES

GRID = 7  # the 7x7 cells of the ResNet-18 layer-4 map: every thinking's output lives on this grid
IMAGE_CHANNELS = 512
RESNET_SHAPE: tuple[int, int, int] = (IMAGE_CHANNELS, GRID, GRID)  # the ``image`` key, one state's ResNet map

# One detection row: appearance, box / 300, confidence.
APPEARANCE_DIM = 256
BOX_COLUMNS = slice(APPEARANCE_DIM, APPEARANCE_DIM + 4)  # x1, y1, x2, y2 divided by the 300-pixel frame
CONFIDENCE_COLUMN = APPEARANCE_DIM + 4  # 260
DETECTION_ROW_DIM = CONFIDENCE_COLUMN + 1  # 261

# One object row of the observation: a detection row, then the target indicator.
TARGET_INDICATOR_COLUMN = DETECTION_ROW_DIM  # 261
OBJECT_ROW_DIM = TARGET_INDICATOR_COLUMN + 1  # 262
OBJECTS_SHAPE: tuple[int, int] = (NUM_CLASSES, OBJECT_ROW_DIM)  # the ``objects`` key

# The field's DETR row (per detection, in the dense HDF5 files).
DETR_DIM = 264
DETR_SCORE_COL, DETR_LABEL_COL = APPEARANCE_DIM, APPEARANCE_DIM + 1
DETR_BOX_COLS = slice(260, 264)

# Memories: fixed-capacity rows plus a count (valid rows [0:count], oldest first, zero padding).
POSE_WIDTH = 4  # x, z (relative to the episode start), rotation, horizon (deg)
TOMG_WIDTH = 9  # target box / 300 (4), confidence (1), pose (4) at the sighting
CELL_WIDTH = 2  # x, z of an obstacle cell
TOMG_CAPACITY = 27  # the paper's target-oriented memory graph
TOMG_THRESHOLD = 0.4  # a sighting is stored when the target's confidence exceeds this (MT's TOMG)
OBSTACLE_CAPACITY = 32
DEFAULT_HISTORY_CAPACITY = 201  # the field's longest episode (200 steps, living rooms) plus its start

__all__ = [
    "APPEARANCE_DIM", "BOX_COLUMNS", "CELL_WIDTH", "CONFIDENCE_COLUMN", "DEFAULT_HISTORY_CAPACITY", "DETECTION_ROW_DIM",
    "DETR_BOX_COLS", "DETR_DIM", "DETR_LABEL_COL", "DETR_SCORE_COL", "GRID", "IMAGE_CHANNELS", "OBJECTS_SHAPE",
    "OBJECT_ROW_DIM", "OBSTACLE_CAPACITY", "POSE_WIDTH", "RESNET_SHAPE", "TARGET_INDICATOR_COLUMN", "TOMG_CAPACITY",
    "TOMG_THRESHOLD", "TOMG_WIDTH",
]
