"""Feature extractors for the ``live`` scene source: the field's dense ResNet-18 and DETR rows from rendered frames.

Everything here reads weights from files or folders the user names; nothing is ever fetched from a hub.

DETR rows follow the field's ``detr_features_22cls.hdf5`` layout (docs/architecture.md, peers.md section 1), one
row of 264 float32 per decoder query or detection: columns 0-255 the decoder feature, 256 the score, 257 the label
(1-based index into ``TARGET_CLASSES``; 23 = no object), 258-259 zeros, 260-263 the box x1, y1, x2, y2 in pixels
of the frame.

``LiveFeatureExtractor`` bundles a ResNet-18 and a DETR extractor into the ``extract(frames, events)`` method that
``mtnav.world.live.crawl_scene`` calls once per reachable cell.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np
import torch
from torch.nn import functional as F

from mtnav.constants import CLASS_INDEX, NUM_CLASSES
from mtnav.errors import BadFileError, MissingFileError
from mtnav.fileio import read_json
from mtnav.perception.resnet18 import IMAGENET_MEAN, IMAGENET_STD, ResNet18Extractor

DETR_ROW = 264
DETR_FEATURE_DIM = 256
COL_SCORE, COL_LABEL = 256, 257
COL_BOX = slice(260, 264)

# COCO category names (as ``DetrForObjectDetection``'s COCO checkpoints name them in ``config.id2label``) that
# are one of the 22 target classes. A ready ``label_map`` for a COCO model; the field's own DETR was fine-tuned on
# the 22 classes, whose model needs no map. COCO has no lamp, kettle, pan, pot, switch, stove burner, garbage can,
# coffee machine or plate category, so those classes never appear with a COCO model.
COCO_LABEL_MAP: dict[str, str] = {
    "clock": "AlarmClock", "book": "Book", "bowl": "Bowl", "cell phone": "CellPhone", "chair": "Chair",
    "refrigerator": "Fridge", "laptop": "Laptop", "microwave": "Microwave", "remote": "RemoteControl",
    "sink": "Sink", "tv": "Television", "toaster": "Toaster",
}


def detr_rows(features: np.ndarray, scores: np.ndarray, labels: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Assemble (N, 264) rows in the field's layout from (N, 256) features, (N,) scores and labels, (N, 4) boxes."""
    features = np.asarray(features, dtype=np.float32).reshape(-1, DETR_FEATURE_DIM)
    n = len(features)
    rows = np.zeros((n, DETR_ROW), dtype=np.float32)
    rows[:, :DETR_FEATURE_DIM] = features
    rows[:, COL_SCORE] = np.asarray(scores, dtype=np.float32).reshape(n)
    rows[:, COL_LABEL] = np.asarray(labels, dtype=np.float32).reshape(n)
    rows[:, COL_BOX] = np.asarray(boxes, dtype=np.float32).reshape(n, 4)
    return rows


@runtime_checkable
class DetrExtractor(Protocol):
    """Anything that turns a batch of frames (and their simulator events) into one (N, 264) array per frame."""

    def detect(self, frames: np.ndarray, events: Sequence[Any]) -> list[np.ndarray]: ...


def _target_of(name: str, label_map: Mapping[str, str] | None) -> str | None:
    """The target class a model class name stands for, or None (it then counts as "no object")."""
    if label_map is None:
        return name if name in CLASS_INDEX else None
    return label_map.get(name)


class TransformersDetr:
    """DETR features from a ``transformers`` ``DetrForObjectDetection`` saved in a local folder.

    ``model_dir`` is a folder written by ``save_pretrained`` (``config.json`` + weights); it is opened with
    ``local_files_only=True``, so a missing file is an error, never a download. ``label_map`` maps the model's class
    names (``config.id2label``) to the 22 target classes; without it the model's class names must be those classes
    (a DETR fine-tuned on them, as the field's was). Model classes outside the map join DETR's "no object" class.

    Each query gives one row: the decoder's last hidden state (256), the probability and 1-based label of the most
    probable of the 22 classes and "no object" (23), and the box in pixels of the input frame. All queries are
    kept by default (the field's files carry label-23 rows); ``score_threshold`` keeps only queries whose best
    target-class probability reaches it. Frames are normalised with ImageNet's mean/std and resized so the shorter
    side is ``image_size`` (800 is DETR's evaluation size).
    """

    def __init__(self, model_dir: str | Path, label_map: Mapping[str, str] | str | Path | None = None,
                 score_threshold: float | None = None, image_size: int = 800, device: str | torch.device = "cpu",
                 batch_size: int = 8) -> None:
        try:
            from transformers import DetrForObjectDetection
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "TransformersDetr needs the 'transformers' package (pip install transformers); it only reads a "
                "local model folder") from None
        model_dir = Path(model_dir)
        if not (model_dir / "config.json").is_file():
            raise MissingFileError(f"{model_dir}: not a saved DETR model folder (no config.json); save one with "
                                    "DetrForObjectDetection.save_pretrained")
        try:
            model = DetrForObjectDetection.from_pretrained(str(model_dir), local_files_only=True)
        except (OSError, ValueError) as e:
            raise BadFileError(f"{model_dir}: could not load a DetrForObjectDetection from it ({e})") from None
        if model.config.d_model != DETR_FEATURE_DIM:
            raise BadFileError(f"{model_dir}: d_model is {model.config.d_model}; the field's rows hold "
                             f"{DETR_FEATURE_DIM}-d decoder features")
        self.label_map = _read_label_map(label_map)
        self.model_dir = model_dir
        self.device = torch.device(device)
        self.model = model.eval().to(self.device)
        self.score_threshold = score_threshold
        self.image_size = image_size
        self.batch_size = batch_size
        self._bucket = self._class_buckets(model.config.id2label, model.config.num_labels)

    def _class_buckets(self, id2label: Mapping[int, str], num_labels: int) -> torch.Tensor:
        """(num_labels + 1, 23) 0/1 matrix summing model-class probabilities into target classes + no object."""
        m = torch.zeros(num_labels + 1, NUM_CLASSES + 1)
        mapped = 0
        for i in range(num_labels):
            target = _target_of(str(id2label.get(i, id2label.get(str(i), ""))), self.label_map)
            if target is not None and target not in CLASS_INDEX:
                raise BadFileError(f"label map sends model class {id2label.get(i)!r} to {target!r}, which is not one "
                                 f"of the 22 target classes")
            m[i, CLASS_INDEX[target] if target is not None else NUM_CLASSES] = 1.0
            mapped += target is not None
        m[num_labels, NUM_CLASSES] = 1.0  # DETR's last logit is "no object"
        if mapped == 0:
            raise BadFileError(f"{self.model_dir}: none of the model's classes maps to a target class; give a "
                             "label_map (e.g. COCO_LABEL_MAP for a COCO model)")
        return m

    def _prepare(self, frames: np.ndarray) -> torch.Tensor:
        x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div_(255.0)
        h, w = x.shape[-2:]
        scale = self.image_size / min(h, w)
        size = (round(h * scale), round(w * scale))
        if size != (h, w):
            x = F.interpolate(x, size=size, mode="bilinear", align_corners=False, antialias=scale < 1)
        mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
        return (x - mean) / std

    @torch.inference_mode()
    def detect(self, frames: np.ndarray, events: Sequence[Any] = ()) -> list[np.ndarray]:
        frames = np.asarray(frames)
        if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
            raise ValueError(f"frames must be (B, H, W, 3) uint8 RGB, got {frames.shape} {frames.dtype}")
        h, w = frames.shape[1:3]
        out: list[np.ndarray] = []
        for i in range(0, len(frames), self.batch_size):
            x = self._prepare(frames[i:i + self.batch_size]).to(self.device)
            res = self.model(pixel_values=x, pixel_mask=torch.ones(x.shape[0], *x.shape[-2:], dtype=torch.long,
                                                                      device=self.device))
            probs = res.logits.float().softmax(-1) @ self._bucket.to(self.device)  # (B, Q, 23)
            score, label = probs.max(-1)
            best_target = probs[..., :NUM_CLASSES].max(-1).values
            cx, cy, bw, bh = res.pred_boxes.float().unbind(-1)
            boxes = torch.stack([(cx - bw / 2) * w, (cy - bh / 2) * h, (cx + bw / 2) * w, (cy + bh / 2) * h], -1)
            feats = res.last_hidden_state.float()
            for b in range(x.shape[0]):
                keep = slice(None) if self.score_threshold is None else best_target[b] >= self.score_threshold
                out.append(detr_rows(feats[b][keep].cpu().numpy(), score[b][keep].cpu().numpy(),
                                     (label[b][keep] + 1).cpu().numpy(), boxes[b][keep].cpu().numpy()))
        return out


def _read_label_map(label_map: Mapping[str, str] | str | Path | None) -> dict[str, str] | None:
    """A label map given inline or as a JSON file ``{model class name: target class}``."""
    if label_map is None or isinstance(label_map, Mapping):
        return None if label_map is None else {str(k): str(v) for k, v in label_map.items()}
    path = Path(label_map)
    data = read_json(path, "label map file")
    if not isinstance(data, dict) or not all(isinstance(v, str) for v in data.values()):
        raise BadFileError(f"{path}: a label map is a JSON object {{model class name: target class name}}")
    return {str(k): v for k, v in data.items()}


class GroundTruthDetector:
    """DETR-format rows from the simulator's own knowledge: one row per visible target-class object.

    For crawling without DETR weights (an oracle detector): the box comes from ``event.instance_detections2D``
    (AI2-THOR fills it when the controller has ``renderInstanceSegmentation=True``), the score is 1, and the
    256-d feature is a fixed random unit vector per class drawn from ``seed``, so rows of one class agree. No
    detection noise is added; the rows are exactly what the metadata says is visible.
    """

    def __init__(self, seed: int = 0) -> None:
        g = np.random.default_rng(seed).standard_normal((NUM_CLASSES, DETR_FEATURE_DIM)).astype(np.float32)
        self.class_features = g / np.linalg.norm(g, axis=1, keepdims=True)

    def detect(self, frames: np.ndarray, events: Sequence[Any]) -> list[np.ndarray]:
        out = []
        for ev in events:
            boxes = getattr(ev, "instance_detections2D", None)
            if boxes is None:
                raise ValueError("GroundTruthDetector needs event.instance_detections2D: create the controller with "
                                 "renderInstanceSegmentation=True")
            labels, rows_box = [], []
            for obj in ev.metadata["objects"]:
                c = CLASS_INDEX.get(obj["objectType"])
                if c is None or not obj["visible"] or obj["objectId"] not in boxes:
                    continue
                labels.append(c)
                rows_box.append(np.asarray(boxes[obj["objectId"]], dtype=np.float32).reshape(4))
            lab = np.asarray(labels, dtype=np.int64)
            out.append(detr_rows(self.class_features[lab], np.ones(len(lab)), lab + 1,
                                 np.asarray(rows_box, dtype=np.float32).reshape(-1, 4)))
        return out


class LiveFeatureExtractor:
    """The ``extract(frames, events)`` that ``crawl_scene`` calls: ResNet-18 maps and/or DETR rows per frame."""

    def __init__(self, resnet: ResNet18Extractor | None = None, detr: DetrExtractor | None = None) -> None:
        if resnet is None and detr is None:
            raise ValueError("LiveFeatureExtractor needs a ResNet-18 extractor, a DETR extractor, or both")
        if detr is not None and not isinstance(detr, DetrExtractor):
            raise TypeError(f"detr must have a detect(frames, events) method, got {type(detr).__name__}")
        self.resnet = resnet
        self.detr = detr

    def extract(self, frames: np.ndarray, events: Sequence[Any]) -> tuple[np.ndarray | None, list[np.ndarray] | None]:
        resnet = None if self.resnet is None else self.resnet(frames)
        detr = None if self.detr is None else self.detr.detect(frames, events)
        if detr is not None and len(detr) != len(frames):
            raise ValueError(f"the DETR extractor returned {len(detr)} arrays for {len(frames)} frames")
        return resnet, detr


__all__ = ["DETR_ROW", "DETR_FEATURE_DIM", "COL_SCORE", "COL_LABEL", "COL_BOX", "COCO_LABEL_MAP", "detr_rows",
           "DetrExtractor", "TransformersDetr", "GroundTruthDetector", "LiveFeatureExtractor"]
