"""Egocentric and polar transforms and masked reductions against hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from mtnav.thinking.exploration import polar_history
from mtnav.thinking.geometry import (
    egocentric_xz,
    masked_mean,
    masked_softmax,
    polar,
    relative_angles,
    valid_mask,
    zero_padding,
)
from mtnav.thinking.navigation import egocentric_tomg

R2 = math.sqrt(2.0)


def pose(x: float, z: float, rot: float, hor: float = 0.0) -> torch.Tensor:
    return torch.tensor([[x, z, rot, hor]])


def points(*xz: tuple[float, float]) -> torch.Tensor:
    return torch.tensor([list(xz)], dtype=torch.float32)


@pytest.mark.parametrize(
    ("heading", "world_delta", "expected"),
    [
        (0, (1.0, 0.0), (1.0, 0.0)),  # facing +z: +x is to the right
        (90, (1.0, 0.0), (0.0, 1.0)),  # facing +x: +x is straight ahead
        (90, (0.0, -1.0), (1.0, 0.0)),  # facing +x (east): -z (south) is to the right
        (45, (1.0, 1.0), (0.0, R2)),  # diagonal heading, diagonal step: sqrt(2) ahead
        (180, (1.0, 0.0), (-1.0, 0.0)),  # facing -z: +x is to the left
        (270, (0.0, 2.0), (2.0, 0.0)),  # facing -x (west): +z (north) is to the right
    ],
)
def test_heading_frame(heading: int, world_delta: tuple[float, float], expected: tuple[float, float]) -> None:
    agent = pose(1.0, 2.0, heading)
    target = points((1.0 + world_delta[0], 2.0 + world_delta[1]))
    got = egocentric_xz(target, agent, "heading")[0, 0]
    assert got.tolist() == pytest.approx(expected, abs=1e-6)


def test_translation_frame_is_the_papers_equation() -> None:
    got = egocentric_xz(points((2.0, 2.5), (0.0, 0.0)), pose(1.0, 2.0, 90), "translation")[0]
    assert got.flatten().tolist() == pytest.approx([1.0, 0.5, -1.0, -2.0])


def test_unknown_frame_is_named() -> None:
    with pytest.raises(ValueError, match="egocentric_frame 'polar'"):
        egocentric_xz(points((0.0, 0.0)), pose(0, 0, 0), "polar")


def test_relative_angles() -> None:
    nodes = torch.tensor([[[90.0, 30.0], [0.0, 0.0]]])
    got = relative_angles(nodes, pose(0, 0, 315, 30))[0]
    # node 1: Δrot = 90 - 315 = -225 deg, Δhor = 0; node 2: Δrot = -315 deg, Δhor = -30 deg
    s225 = math.sin(math.radians(-225))
    c225 = math.cos(math.radians(-225))
    assert got[0].tolist() == pytest.approx([s225, c225, 0.0, 1.0], abs=1e-6)
    assert got[1].tolist() == pytest.approx([math.sqrt(0.5), math.sqrt(0.5), -0.5, math.sqrt(3) / 2], abs=1e-6)


def test_polar() -> None:
    got = polar(points((3.0, 4.0), (0.0, 0.0), (-1.0, 0.0)))[0]
    assert got[0].tolist() == pytest.approx([5.0, 0.6, 0.8])
    assert got[1].tolist() == [0.0, 0.0, 0.0]  # the bearing of the agent's own cell is undefined: 0, 0
    assert got[2].tolist() == pytest.approx([1.0, -1.0, 0.0])


def test_egocentric_tomg_row() -> None:
    tomg = torch.tensor([[[0.1, 0.2, 0.3, 0.4, 0.9, 1.0, 2.0, 90.0, 30.0]]])
    got = egocentric_tomg(tomg, pose(1.0, 1.0, 0.0, 0.0))[0, 0]
    expected = [0.1, 0.2, 0.3, 0.4, 0.9, 0.0, 1.0, 1.0, 0.0, 0.5, math.sqrt(3) / 2]
    assert got.tolist() == pytest.approx(expected, abs=1e-6)


def test_polar_history_row() -> None:
    history = torch.tensor([[[1.0, 1.0, 0.0, 0.0]]])
    got = polar_history(history, pose(0.0, 0.0, 90.0, 0.0), "heading")[0, 0]
    # facing +x, the cell (1, 1) is 1 ahead and 1 to the left; Δrot = -90 deg
    expected = [R2, -1 / R2, 1 / R2, -1.0, 0.0, 0.0, 1.0]
    assert got.tolist() == pytest.approx(expected, abs=1e-6)
    # the paper's frame (the default): world axes, the cell is at bearing 45 deg from +z whatever the heading
    got = polar_history(history, pose(0.0, 0.0, 90.0, 0.0))[0, 0]
    assert got.tolist() == pytest.approx([R2, 1 / R2, 1 / R2, -1.0, 0.0, 0.0, 1.0], abs=1e-6)


def test_valid_mask_clamps_to_capacity() -> None:
    got = valid_mask(torch.tensor([0, 2, 5]), 3)
    assert got.tolist() == [[False, False, False], [True, True, False], [True, True, True]]


def test_masked_mean() -> None:
    values = torch.tensor([[[1.0], [3.0], [100.0]], [[7.0], [8.0], [9.0]]])
    mask = torch.tensor([[True, True, False], [False, False, False]])
    assert masked_mean(values, mask).tolist() == [[2.0], [0.0]]


def test_masked_softmax() -> None:
    logits = torch.tensor([[0.0, math.log(3.0), 50.0], [1.0, 2.0, 3.0]])
    mask = torch.tensor([[True, True, False], [False, False, False]])
    got = masked_softmax(logits, mask)
    assert got[0].tolist() == pytest.approx([0.25, 0.75, 0.0])
    assert got[1].tolist() == [0.0, 0.0, 0.0]


def test_zero_padding_removes_nan() -> None:
    rows = torch.tensor([[[1.0, 2.0], [float("nan"), float("inf")]]])
    got = zero_padding(rows, torch.tensor([[True, False]]))
    assert got.tolist() == [[[1.0, 2.0], [0.0, 0.0]]]
