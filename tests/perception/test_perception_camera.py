"""The camera model: height, basis, projection and frustum, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mtnav.perception.camera import (
    CAMERA_OFFSET_Y, FOCAL, camera_basis, camera_height, in_frustum, pixel_rays, project, to_camera,
)

CAM = np.array([0.0, 1.5759992599487305, 0.0])


def test_camera_height_is_the_default_agents():
    assert camera_height(0.9009995460510254) == pytest.approx(1.5759992599487305, abs=1e-9)
    assert CAMERA_OFFSET_Y == pytest.approx(0.675, abs=1e-3)
    assert FOCAL == pytest.approx(150.0)  # 90° on 300 px: 150 / tan(45°)


def test_basis_follows_the_rotation_convention():
    # rotation 0 looks along +z, 90 along +x; horizon 30 tips the view 30° down
    np.testing.assert_allclose(camera_basis(0, 0)[2], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(camera_basis(90, 0)[2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(camera_basis(90, 0)[0], [0, 0, -1], atol=1e-12)  # Unity: right of +x is -z
    f = camera_basis(0, 30)[2]
    np.testing.assert_allclose(f, [0, -0.5, math.sqrt(3) / 2], atol=1e-12)


def test_known_points_land_on_the_expected_pixels():
    # 0.5 m right at 1 m ahead: u = 150 + 150 * 0.5 / 1 = 225, on the horizon row v = 150
    u, v = project(to_camera(CAM + [0.5, 0.0, 1.0], CAM, camera_basis(0, 0)))
    assert (u, v) == (pytest.approx(225.0), pytest.approx(150.0))
    # 0.25 m up at 1 m ahead: v = 150 - 150 * 0.25 = 112.5
    u, v = project(to_camera(CAM + [0.0, 0.25, 1.0], CAM, camera_basis(0, 0)))
    assert (u, v) == (pytest.approx(150.0), pytest.approx(112.5))
    # facing +x, a point 0.5 m towards +z is on the left: u = 150 - 75
    u, v = project(to_camera(CAM + [1.0, 0.0, 0.5], CAM, camera_basis(90, 0)))
    assert (u, v) == (pytest.approx(75.0), pytest.approx(150.0))
    # looking down 30°, the point 30° below the horizon is the image centre
    u, v = project(to_camera(CAM + [0.0, -math.tan(math.radians(30)), 1.0], CAM, camera_basis(0, 30)))
    assert (u, v) == (pytest.approx(150.0), pytest.approx(150.0))


def test_frustum_is_the_square_90_degree_frame():
    basis = camera_basis(0, 0)
    pts = CAM + np.array([
        [0.0, 0.0, 1.0],     # ahead: in
        [0.0, 0.0, -1.0],    # behind: out
        [0.9, 0.0, 1.0],     # 42° to the right: in
        [1.1, 0.0, 1.0],     # 47.7° to the right: out
        [0.0, -0.95, 1.0],   # 43.5° down: in
        [0.0, -1.05, 1.0],   # 46.4° down: out
    ])
    assert in_frustum(to_camera(pts, CAM, basis)).tolist() == [True, False, True, False, True, False]


def test_pixel_rays_invert_the_projection():
    basis = camera_basis(135, 30)
    u = np.array([10.0, 150.0, 290.0])
    v = np.array([40.0, 150.0, 260.0])
    d = pixel_rays(u, v, basis)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), 1.0)
    u2, v2 = project(to_camera(CAM + 2.0 * d, CAM, basis))
    np.testing.assert_allclose(u2, u, atol=1e-9)
    np.testing.assert_allclose(v2, v, atol=1e-9)
