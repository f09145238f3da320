"""ImageNet ResNet-18 in plain ``torch.nn``, for the field's ``resnet18_featuremap.hdf5`` from rendered frames.

torchvision does not import beside this project's torch build, so the network is written here with torchvision's
``resnet18`` parameter names: the ImageNet checkpoint a user already has (``resnet18-f37072fd.pth``) loads with
``torch.load(weights_only=True)`` and ``load_state_dict(strict=True)``. Weights are only ever read from a file the
user names; nothing is downloaded.

Preprocessing follows the field: SAVN's ``resnet_input_transform`` (``utils/net_util.py``; ECCV-VN, HOZ and their
descendants keep it) scales the 300x300 RGB frame to 224x224 on both sides with PIL's bilinear filter, then
applies ImageNet's mean/std. PIL's bilinear filter widens its support when shrinking (anti-aliasing); torch's
``interpolate(mode="bilinear", antialias=True)`` does the same, so the two agree to within rounding. The features
are the layer-4 map (after its final ReLU): (512, 7, 7) for a 224x224 input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from mtnav.fileio import load_refusal

INPUT_SIZE = 224
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
FEATURE_SHAPE = (512, 7, 7)


class BasicBlock(nn.Module):
    """torchvision's two-convolution residual block; ``downsample`` only where the shape changes."""

    def __init__(self, in_ch: int, out_ch: int, stride: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(in_ch, out_ch, 3, stride=stride, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(out_ch)
        self.relu = nn.ReLU(inplace=True)
        self.conv2 = nn.Conv2d(out_ch, out_ch, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(out_ch)
        self.downsample: nn.Module | None = None
        if stride != 1 or in_ch != out_ch:
            self.downsample = nn.Sequential(nn.Conv2d(in_ch, out_ch, 1, stride=stride, bias=False),
                                            nn.BatchNorm2d(out_ch))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.bn2(self.conv2(out))
        return self.relu(out + identity)


class ResNet18(nn.Module):
    """ResNet-18 whose ``state_dict`` keys and shapes are torchvision's ``resnet18``.

    ``forward`` returns the layer-4 map (what the field stores); ``avgpool`` and ``fc`` exist only so that an
    ImageNet classification checkpoint loads with strict keys.
    """

    def __init__(self, num_classes: int = 1000) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        self.layer1 = nn.Sequential(BasicBlock(64, 64), BasicBlock(64, 64))
        self.layer2 = nn.Sequential(BasicBlock(64, 128, 2), BasicBlock(128, 128))
        self.layer3 = nn.Sequential(BasicBlock(128, 256, 2), BasicBlock(256, 256))
        self.layer4 = nn.Sequential(BasicBlock(256, 512, 2), BasicBlock(512, 512))
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.fc = nn.Linear(512, num_classes)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        return self.layer4(self.layer3(self.layer2(self.layer1(x))))


def load_resnet18(path: str | Path) -> ResNet18:
    """A ResNet-18 with the weights of a torchvision ``resnet18`` state_dict file, in eval mode.

    The file must hold exactly torchvision's keys (``num_batches_tracked`` may be absent, as in checkpoints
    saved before it existed); anything else is refused with the file's name and the offending keys.
    """
    path = Path(path)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such ResNet-18 weight file") from None
    except Exception as e:  # torch raises several types for a file that is not a weights-only checkpoint
        raise ValueError(f"{path}: not a torch weights file that loads with weights_only=True "
                         f"({load_refusal(e)})") from None
    if not isinstance(state, dict) or not all(isinstance(v, torch.Tensor) for v in state.values()):
        raise ValueError(f"{path}: expected a state_dict (parameter name -> tensor), got {type(state).__name__}; "
                         "save the network's state_dict(), not a training checkpoint")
    model = ResNet18()
    try:
        model.load_state_dict(state, strict=True)
    except RuntimeError as e:
        missing = sorted(set(model.state_dict()) - set(state) - _optional_keys(model))
        unexpected = sorted(set(state) - set(model.state_dict()))
        detail = "; ".join(part for part in (
            f"missing keys {missing[:8]}" if missing else "",
            f"unexpected keys {unexpected[:8]}" if unexpected else "",
        ) if part) or str(e).splitlines()[0]
        raise ValueError(f"{path}: not a torchvision resnet18 state_dict ({detail})") from None
    return model.eval()


def _optional_keys(model: nn.Module) -> set[str]:
    return {k for k in model.state_dict() if k.endswith("num_batches_tracked")}


def preprocess_frames(frames: np.ndarray, size: int = INPUT_SIZE) -> torch.Tensor:
    """(B, H, W, 3) uint8 RGB frames -> (B, 3, size, size) float32, resized on both sides and normalised."""
    frames = np.asarray(frames)
    if frames.ndim == 3:
        frames = frames[None]
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (B, H, W, 3) uint8 RGB, got {frames.shape} {frames.dtype}")
    x = torch.from_numpy(np.ascontiguousarray(frames)).permute(0, 3, 1, 2).float().div_(255.0)
    if x.shape[-2:] != (size, size):
        x = F.interpolate(x, size=(size, size), mode="bilinear", align_corners=False, antialias=True)
    mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    return (x - mean) / std


class ResNet18Extractor:
    """Frames -> the field's (512, 7, 7) ResNet-18 maps, batched, without gradients."""

    def __init__(self, model: ResNet18, device: str | torch.device = "cpu", batch_size: int = 32) -> None:
        if batch_size < 1:
            raise ValueError(f"batch_size must be at least 1, got {batch_size}")
        self.device = torch.device(device)
        self.model = model.eval().to(self.device)
        self.batch_size = batch_size

    @classmethod
    def from_file(cls, path: str | Path, device: str | torch.device = "cpu", batch_size: int = 32
                  ) -> ResNet18Extractor:
        return cls(load_resnet18(path), device=device, batch_size=batch_size)

    @torch.inference_mode()
    def __call__(self, frames: np.ndarray) -> np.ndarray:
        """(B, H, W, 3) uint8 -> (B, 512, 7, 7) float32 numpy."""
        frames = np.asarray(frames)
        if frames.ndim == 3:
            frames = frames[None]
        out = []
        for i in range(0, len(frames), self.batch_size):
            x = preprocess_frames(frames[i:i + self.batch_size]).to(self.device)
            out.append(self.model(x).float().cpu().numpy())
        if not out:
            return np.zeros((0, *FEATURE_SHAPE), dtype=np.float32)
        return np.concatenate(out).astype(np.float32, copy=False)


__all__ = ["ResNet18", "BasicBlock", "load_resnet18", "preprocess_frames", "ResNet18Extractor", "INPUT_SIZE",
           "IMAGENET_MEAN", "IMAGENET_STD", "FEATURE_SHAPE"]
