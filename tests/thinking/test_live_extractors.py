"""The plain-torch ResNet-18 (torchvision's keys, strict loading from a file), its preprocessing, the
ground-truth DETR rows, and dense features from a stand-in crawl."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from mtnav.constants import CLASS_INDEX
from mtnav.perception.extractors import (
    COL_BOX, COL_LABEL, COL_SCORE, DETR_ROW, GroundTruthDetector, LiveFeatureExtractor, detr_rows,
)
from mtnav.perception.resnet18 import (
    IMAGENET_MEAN, IMAGENET_STD, ResNet18, ResNet18Extractor, load_resnet18, preprocess_frames,
)
from mtnav.world.live import crawl_scene
from mtnav.testing.standin_controller import StandInController
from test_live_crawl import BOWL, C1, TV, state, tiny_scene


@pytest.fixture(scope="module")
def weights(tmp_path_factory) -> tuple[str, dict]:
    torch.manual_seed(0)
    model = ResNet18()
    # Random running statistics too, so that a load that ignored them would show.
    for m in model.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.normal_(0, 0.1)
            m.running_var.uniform_(0.5, 1.5)
    path = tmp_path_factory.mktemp("w") / "resnet18-random.pth"
    sd = model.state_dict()
    torch.save(sd, path)
    return str(path), sd


def test_state_dict_has_torchvision_names_and_shapes():
    sd = ResNet18().state_dict()
    assert len(sd) == 122  # torchvision resnet18: 102 parameters/buffers + 20 num_batches_tracked
    assert sd["conv1.weight"].shape == (64, 3, 7, 7)
    assert sd["layer2.0.downsample.0.weight"].shape == (128, 64, 1, 1)
    assert sd["layer4.1.bn2.running_var"].shape == (512,)
    assert sd["fc.weight"].shape == (1000, 512)
    assert not any(k.startswith("layer1.0.downsample") for k in sd)  # 64 -> 64 at stride 1 needs none


@pytest.mark.slow
def test_load_strict_and_layer4_output(weights):
    path, sd = weights
    model = load_resnet18(path)
    assert not model.training
    for k, v in model.state_dict().items():
        torch.testing.assert_close(v, sd[k])
    out = model(torch.randn(1, 3, 224, 224))
    assert out.shape == (1, 512, 7, 7)
    assert (out >= 0).all()  # layer 4 ends with a ReLU


def test_checkpoint_without_num_batches_tracked_loads(tmp_path, weights):
    _, sd = weights
    old = {k: v for k, v in sd.items() if not k.endswith("num_batches_tracked")}
    path = tmp_path / "old.pth"
    torch.save(old, path)
    torch.testing.assert_close(load_resnet18(path).state_dict()["bn1.weight"], sd["bn1.weight"])


def test_missing_key_is_refused_naming_the_file(tmp_path, weights):
    _, sd = weights
    broken = {k: v for k, v in sd.items() if k != "layer3.1.conv2.weight"}
    path = tmp_path / "broken.pth"
    torch.save(broken, path)
    with pytest.raises(ValueError, match=r"broken\.pth.*missing keys \['layer3\.1\.conv2\.weight'\]"):
        load_resnet18(path)


def test_unexpected_keys_and_non_state_dicts_are_refused(tmp_path, weights):
    _, sd = weights
    prefixed = tmp_path / "ddp.pth"
    torch.save({f"module.{k}": v for k, v in sd.items()}, prefixed)
    with pytest.raises(ValueError, match=r"ddp\.pth.*unexpected keys \['module\."):
        load_resnet18(prefixed)
    wrapped = tmp_path / "ckpt.pth"
    torch.save({"state_dict": sd, "epoch": 3}, wrapped)
    with pytest.raises(ValueError, match=r"ckpt\.pth: expected a state_dict"):
        load_resnet18(wrapped)
    junk = tmp_path / "junk.pth"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match=r"junk\.pth"):
        load_resnet18(junk)
    with pytest.raises(FileNotFoundError, match="nothing.pth"):
        load_resnet18(tmp_path / "nothing.pth")
    code = tmp_path / "code.pth"
    torch.save({"conv1.weight": _RunsCode()}, code)
    with pytest.raises(ValueError, match=r"code\.pth: .*posix\.system") as e:
        load_resnet18(code)
    assert "weights_only=False" not in str(e.value) and "succeed" not in str(e.value)


class _RunsCode:
    def __reduce__(self):
        import os

        return (os.system, ("true",))


def test_preprocessing_matches_pil_bilinear_within_a_grey_level():
    Image = pytest.importorskip("PIL.Image")
    rng = np.random.default_rng(1)
    frame = rng.integers(0, 256, (300, 300, 3), dtype=np.uint8)
    ref = np.asarray(Image.fromarray(frame).resize((224, 224), Image.BILINEAR), dtype=np.float64)
    x = preprocess_frames(frame)
    assert x.shape == (1, 3, 224, 224) and x.dtype == torch.float32
    grey = (x[0].permute(1, 2, 0).numpy() * IMAGENET_STD + IMAGENET_MEAN) * 255
    diff = np.abs(grey - ref)
    assert diff.max() <= 1.0 and diff.mean() < 0.5  # PIL rounds its result to uint8


def test_preprocessing_rejects_non_uint8():
    with pytest.raises(ValueError, match="uint8"):
        preprocess_frames(np.zeros((2, 300, 300, 3), dtype=np.float32))


def test_detr_rows_layout():
    rows = detr_rows(np.ones((2, 256)), [0.9, 0.2], [21, 23], [[1, 2, 3, 4], [5, 6, 7, 8]])
    assert rows.shape == (2, DETR_ROW) and rows.dtype == np.float32
    assert rows[1, COL_SCORE] == pytest.approx(0.2) and rows[1, COL_LABEL] == 23
    assert (rows[:, 258:260] == 0).all()
    np.testing.assert_array_equal(rows[0, COL_BOX], [1, 2, 3, 4])


def test_ground_truth_rows_from_standin_metadata():
    ctl = StandInController(tiny_scene())
    ev = ctl.step(action="TeleportFull", position={"x": C1[0], "y": 0.9009995, "z": C1[1]},
                  rotation={"x": 0, "y": 0, "z": 0}, horizon=0, standing=True)
    (rows,) = GroundTruthDetector(seed=3).detect(ev.frame[None], [ev])
    assert rows.shape == (1, DETR_ROW)  # only the TV is visible from c1 facing +z
    assert rows[0, COL_LABEL] == CLASS_INDEX["Television"] + 1 and rows[0, COL_SCORE] == 1.0
    # By hand: the TV's box spans x -0.45..+0.35 and y -0.25..+0.25 around the camera, its near face 1.20 m ahead
    # (z 1.70 - 0.50); focal length 150 px, so x1 = 150 - 150 * 0.45 / 1.2, x2 = 150 + 150 * 0.35 / 1.2, and
    # y = 150 -+ 150 * 0.25 / 1.2.
    np.testing.assert_allclose(rows[0, COL_BOX], [93.75, 118.75, 193.75, 181.25], atol=0.01)
    assert np.linalg.norm(rows[0, :256]) == pytest.approx(1.0, abs=1e-5)
    ctl.initialization_parameters["renderInstanceSegmentation"] = False
    ev = ctl.step(action="Pass")
    with pytest.raises(ValueError, match="renderInstanceSegmentation=True"):
        GroundTruthDetector().detect(ev.frame[None], [ev])


@pytest.mark.slow
def test_crawl_with_extractors_stores_each_state_features(weights):
    path, _ = weights
    resnet = ResNet18Extractor.from_file(path, batch_size=16)
    ctl = StandInController(tiny_scene())
    crawl = crawl_scene(ctl, "FloorPlan1", extractor=LiveFeatureExtractor(resnet=resnet, detr=GroundTruthDetector()))
    assert crawl.resnet.shape == (48, 512, 7, 7) and crawl.resnet.dtype == np.float32
    assert len(crawl.detr) == 48
    # Row i holds the features of state i's own frame (checked by re-rendering three states).
    for c, rot, hor in [(0, 45, 30), (1, 315, 0), (2, 180, 30)]:
        s = state(c, rot, hor)
        x, z = crawl.poses[s, :2].tolist()
        ev = ctl.step(action="TeleportFull", position={"x": x, "y": 0.9009995, "z": z},
                      rotation={"x": 0, "y": rot, "z": 0}, horizon=hor, standing=True)
        np.testing.assert_allclose(crawl.resnet[s], resnet(ev.frame[None])[0], rtol=1e-4, atol=1e-5)
    assert not np.allclose(crawl.resnet[state(0, 0, 0)], crawl.resnet[state(0, 180, 0)])
    # DETR rows agree with the visibility matrix: one row per visible target-class object.
    tv, bowl = crawl.object_ids.index(TV), crawl.object_ids.index(BOWL)
    for s in range(48):
        labels = set(crawl.detr[s][:, COL_LABEL].astype(int).tolist())
        assert (CLASS_INDEX["Television"] + 1 in labels) == bool(crawl.visible[s, tv])
        assert CLASS_INDEX["Bowl"] + 1 not in labels and not crawl.visible[s, bowl]


def test_crawl_refuses_frames_that_are_not_300_square(weights):
    path, _ = weights
    extractor = LiveFeatureExtractor(resnet=ResNet18Extractor.from_file(path))
    with pytest.raises(ValueError, match="width=300, height=300"):
        crawl_scene(StandInController(tiny_scene(), width=128, height=128), "FloorPlan1", extractor=extractor)


def test_feature_extractor_needs_something():
    with pytest.raises(ValueError, match="ResNet-18 extractor, a DETR extractor"):
        LiveFeatureExtractor()
