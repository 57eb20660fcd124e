"""A dense mesh in a small image: the render drops the triangles that cover
no sample before their set-up (render.CULL_UNSEEN, the bake's cull), and
the image is the one it gives with that cull off: the same coverage and
winners sample for sample (integer work), the same colours to rounding."""

import time

import numpy as np
import pytest

from conftest import make_icosphere
from lib_shading import render as render_mod
from lib_shading import surface
from lib_shading.camera import Camera
from lib_shading.lighting import Light, Material
from lib_shading.render import RenderSettings, SceneObject, render
from lib_shading.tolerances import REORDERED_SUM_RTOL
from test_camera import look

MATERIAL = Material(ka=0.1, kd=0.7, ks=0.5, shininess=24.0, base_color=(0.8, 0.5, 0.3))
LIGHTS = [Light("POINT", position=(3.0, -2.0, 4.0)), Light("POINT", position=(-3.0, -1.5, 1.0))]


@pytest.fixture(scope="module")
def dense():
    sphere = make_icosphere(8)                            # 1,310,720 triangles
    assert sphere.n_triangles == 1_310_720
    sphere.vertex_normals = sphere.positions.copy()       # Blender's normals, as a smooth sphere has them
    return sphere


@pytest.mark.parametrize("mode, supersample, size", [("PHONG", 1, (160, 90)), ("GOURAUD", 2, (64, 40))])
def test_the_cull_drops_work_never_samples(dense, monkeypatch, mode, supersample, size):
    # Off-centre, so that the sphere's silhouette and the frame's edge both cut triangles.
    cam = Camera(matrix_world=look((0.9, -3.2, 0.8), (0.35, 0, 0.1)), width=size[0], height=size[1], lens=40)
    settings = RenderSettings(mode, "BLENDER", supersample=supersample)
    on = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings(**vars(settings)))
    with monkeypatch.context() as m:
        m.setattr(render_mod, "CULL_UNSEEN", False)
        off = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings(**vars(settings)))
    assert off.unseen == 0 and on.unseen > 0.5 * on.triangles            # most of the work is gone
    assert on.triangles == off.triangles and on.hidden == off.hidden and on.samples == off.samples
    assert np.array_equal(on.rgba[..., 3], off.rgba[..., 3])              # coverage, sample for sample
    assert np.array_equal(on.interior_object, off.interior_object)
    assert np.array_equal(on.interior_face, off.interior_face)            # the same winning faces' edges
    np.testing.assert_allclose(on.rgba, off.rgba, rtol=REORDERED_SUM_RTOL, atol=1e-7)
    assert on.pixels > 0.2 * cam.width * cam.height


def test_bands_on_several_threads_make_the_vertex_table_once(monkeypatch):
    # The PHONG bands gather their corners from one per-vertex table, made by
    # the first band that needs it: a band that comes while it is being made
    # waits for it rather than makes a second (at 8M triangles, 183 MB each).
    sphere = make_icosphere(3)
    sphere.vertex_normals = sphere.positions.copy()
    cam = Camera(matrix_world=look((0.9, -3.2, 0.8), (0.0, 0, 0.0)), width=64, height=48, lens=40)
    made = []
    vertex_table = surface.vertex_table

    def slow_table(world, origin):
        made.append(1)
        time.sleep(0.2)                                   # long enough for every band to come meanwhile
        return vertex_table(world, origin)

    monkeypatch.setattr(render_mod, "BAND_SAMPLES", 64 * 8)
    monkeypatch.setattr(render_mod, "MIN_BAND_ROWS", 1)
    one = render([SceneObject(sphere)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=1)
    monkeypatch.setattr(surface, "vertex_table", slow_table)
    four = render([SceneObject(sphere)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=4)
    assert made == [1]
    np.testing.assert_array_equal(one.rgba, four.rgba)    # the same table, the same arithmetic per band


def test_a_dense_mesh_in_smaller_bands_gives_the_same_image(dense, monkeypatch):
    # Bands of fewer rows for many drawn triangles (render.BAND_TRIANGLES):
    # the same coverage and winners sample for sample, the same colours to
    # the rounding of sums taken in other chunks.
    cam = Camera(matrix_world=look((0.9, -3.2, 0.8), (0.35, 0, 0.1)), width=160, height=90, lens=40)
    counts = []
    run_bands = surface.run_bands

    def counting(tasks, *args, **kwargs):
        counts.append(len(tasks))
        return run_bands(tasks, *args, **kwargs)

    monkeypatch.setattr(surface, "run_bands", counting)
    monkeypatch.setattr(render_mod, "MIN_BAND_ROWS", 1)
    wide = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=2)
    monkeypatch.setattr(render_mod, "BAND_TRIANGLES", 300)
    narrow = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=2)
    assert counts[0] == 1 and counts[1] > 8                              # one band, then many
    assert np.array_equal(wide.rgba[..., 3], narrow.rgba[..., 3])
    assert np.array_equal(wide.interior_face, narrow.interior_face)
    assert wide.samples == narrow.samples and wide.pixels > 0.2 * cam.width * cam.height
    np.testing.assert_allclose(wide.rgba, narrow.rgba, rtol=REORDERED_SUM_RTOL, atol=1e-7)
