"""TransformersDetr on a tiny randomly initialised DETR saved to a temporary folder (no hub, no download).

The ``transformers`` package is optional; these tests run where it is installed and are skipped elsewhere.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

transformers = pytest.importorskip("transformers")
torch = pytest.importorskip("torch")

from mtnav.constants import CLASS_INDEX, NO_OBJECT_LABEL  # noqa: E402
from mtnav.perception.extractors import (  # noqa: E402
    COCO_LABEL_MAP, COL_BOX, COL_LABEL, COL_SCORE, DETR_ROW, TransformersDetr,
)

QUERIES = 6


def save_tiny_detr(folder, labels: list[str], class_bias: list[float]) -> None:
    """A 1-layer DETR whose class logits are ``class_bias`` (incl. no object, last) and boxes a fixed box."""
    bb = transformers.ResNetConfig(embedding_size=16, hidden_sizes=[16, 16, 32, 32], depths=[1, 1, 1, 1],
                                   layer_type="basic", out_features=["stage4"])
    cfg = transformers.DetrConfig(
        use_timm_backbone=False, backbone_config=bb, use_pretrained_backbone=False, d_model=256,
        encoder_layers=1, decoder_layers=1, encoder_ffn_dim=32, decoder_ffn_dim=32, num_queries=QUERIES,
        num_labels=len(labels), id2label=dict(enumerate(labels)), label2id={n: i for i, n in enumerate(labels)},
    )
    torch.manual_seed(0)
    model = transformers.DetrForObjectDetection(cfg)
    with torch.no_grad():
        model.class_labels_classifier.weight.zero_()
        model.class_labels_classifier.bias.copy_(torch.tensor(class_bias))
        last = model.bbox_predictor.layers[-1]
        last.weight.zero_()
        box = torch.tensor([0.5, 0.5, 0.2, 0.4])  # cx, cy, w, h of the frame
        last.bias.copy_(torch.log(box / (1 - box)))
    model.save_pretrained(folder)


FRAMES = np.random.default_rng(0).integers(0, 256, (2, 300, 300, 3), dtype=np.uint8)


def test_coco_model_rows_through_the_label_map(tmp_path):
    save_tiny_detr(tmp_path, ["tv", "chair", "person"], [5.0, 0.0, 0.0, 0.0])
    rows = TransformersDetr(tmp_path, label_map=COCO_LABEL_MAP, image_size=64).detect(FRAMES)
    assert len(rows) == 2 and rows[0].shape == (QUERIES, DETR_ROW)
    p_tv = math.exp(5) / (math.exp(5) + 3)
    np.testing.assert_allclose(rows[0][:, COL_SCORE], p_tv, rtol=1e-5)
    assert (rows[0][:, COL_LABEL] == CLASS_INDEX["Television"] + 1).all()
    np.testing.assert_allclose(rows[1][:, COL_BOX], np.tile([120, 90, 180, 210], (QUERIES, 1)), atol=1e-3)
    feats = rows[0][:, :256]
    assert np.isfinite(feats).all() and not np.allclose(feats[0], feats[1])  # one decoder output per query


def test_unmapped_classes_count_as_no_object(tmp_path):
    save_tiny_detr(tmp_path, ["tv", "chair", "person"], [0.0, 0.0, 5.0, 0.0])
    rows = TransformersDetr(tmp_path, label_map=COCO_LABEL_MAP, image_size=64).detect(FRAMES)[0]
    assert (rows[:, COL_LABEL] == NO_OBJECT_LABEL).all()
    np.testing.assert_allclose(rows[:, COL_SCORE], (math.exp(5) + 1) / (math.exp(5) + 3), rtol=1e-5)
    kept = TransformersDetr(tmp_path, label_map=COCO_LABEL_MAP, image_size=64, score_threshold=0.5).detect(FRAMES)
    assert [r.shape for r in kept] == [(0, DETR_ROW), (0, DETR_ROW)]


def test_field_model_needs_no_map_and_map_files_are_read(tmp_path):
    save_tiny_detr(tmp_path / "field", ["Fridge", "Toaster"], [0.0, 4.0, 0.0])
    rows = TransformersDetr(tmp_path / "field", image_size=64).detect(FRAMES)[0]
    assert (rows[:, COL_LABEL] == CLASS_INDEX["Toaster"] + 1).all()
    save_tiny_detr(tmp_path / "coco", ["tv", "chair", "person"], [0.0, 5.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="none of the model's classes maps"):
        TransformersDetr(tmp_path / "coco", image_size=64)
    map_file = tmp_path / "map.json"
    map_file.write_text(json.dumps({"chair": "Chair"}))
    rows = TransformersDetr(tmp_path / "coco", label_map=map_file, image_size=64).detect(FRAMES)[0]
    assert (rows[:, COL_LABEL] == CLASS_INDEX["Chair"] + 1).all()
    map_file.write_text(json.dumps({"chair": "Sofa"}))
    with pytest.raises(ValueError, match="'Sofa', which is not one of the 22"):
        TransformersDetr(tmp_path / "coco", label_map=map_file, image_size=64)


def test_missing_model_folder_is_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no config.json"):
        TransformersDetr(tmp_path / "nowhere")
