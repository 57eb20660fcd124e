"""Camera projection (lib_shading.camera) against hand-computed Blender numbers."""

import math

import numpy as np
import pytest

from lib_shading.camera import Camera, render_size
from lib_shading.lighting import ShadingError


def look(location, target, up=(0, 0, 1)):
    """A camera world matrix looking from ``location`` at ``target`` (-Z forward, +Y up)."""
    loc, tgt = np.asarray(location, float), np.asarray(target, float)
    z = loc - tgt
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, loc
    return m


def test_perspective_horizontal_fit_centre_and_edges():
    cam = Camera(width=200, height=100, lens=50, sensor_width=36)
    # The optical axis lands on the image centre.
    np.testing.assert_allclose(cam.project([[0, 0, -5]])[0], [100, 50, 5])
    # A point at X/z = (36/2)/50 is on the right edge (horizontal fit: sensor width spans W).
    np.testing.assert_allclose(cam.project([[0.36, 0, -1]])[0, 0], 200)
    # Square pixels: the same angle vertically is 100 pixels up.
    np.testing.assert_allclose(cam.project([[0, 0.36, -1]])[0, 1], 150)


def test_auto_fit_uses_the_larger_dimension_and_vertical_fit_uses_sensor_height():
    tall = Camera(width=100, height=200, lens=50, sensor_width=36, sensor_fit="AUTO")
    np.testing.assert_allclose(tall.project([[0, 0.36, -1]])[0, 1], 200)   # sensor width spans the height
    vert = Camera(width=200, height=100, lens=50, sensor_width=36, sensor_height=24, sensor_fit="VERTICAL")
    np.testing.assert_allclose(vert.project([[0, 0.24, -1]])[0, 1], 100)   # sensor height spans H
    hor = Camera(width=100, height=200, lens=50, sensor_width=36, sensor_fit="HORIZONTAL")
    np.testing.assert_allclose(hor.project([[0.36, 0, -1]])[0, 0], 100)


def test_lens_shift_moves_by_the_fitted_dimension():
    cam = Camera(width=200, height=100, shift_x=0.25, shift_y=-0.1)
    np.testing.assert_allclose(cam.project([[0, 0, -3]])[0, :2], [100 - 50, 50 + 20])


def test_orthographic_scale_and_depth():
    m = look((0, -10, 0), (0, 0, 0))
    cam = Camera(matrix_world=m, kind="ORTHO", ortho_scale=4.0, width=80, height=40)
    p = cam.project([[1.0, 3.0, 0.5]])[0]
    np.testing.assert_allclose(p, [40 + 1.0 * 20, 20 + 0.5 * 20, 13.0])
    assert cam.viewer().kind == "ORTHOGRAPHIC"
    np.testing.assert_allclose(cam.viewer().direction, [0, -1, 0], atol=1e-12)


def test_pixel_ray_round_trip_and_scale_is_ignored():
    m = look((1, -6, 2), (0, 0, 0))
    m[:3, :3] *= 3.0  # Blender uses the camera matrix without its scale
    cam = Camera(matrix_world=m, width=64, height=48, lens=35, shift_x=0.1)
    o, d = cam.pixel_ray([10.5, 40.25], [3.5, 47.0])
    pts = o + 7.0 * d
    back = cam.project(pts)
    np.testing.assert_allclose(back[:, :2], [[10.5, 3.5], [40.25, 47.0]], atol=1e-9)
    np.testing.assert_allclose(back[:, 2], 7.0)


def test_render_size_and_bad_cameras():
    assert render_size(1920, 1080, 50) == (960, 540)
    assert render_size(1, 1, 1) == (1, 1)
    with pytest.raises(ShadingError, match="clip"):
        Camera(clip_start=2.0, clip_end=1.0)
    with pytest.raises(ShadingError, match="panoramic|supported"):
        Camera(kind="PANO")
    with pytest.raises(ShadingError, match="1 x 1"):
        Camera(width=0, height=5)
