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
from lib_shading.geometry import Mesh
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


def facing_grid(n: int) -> Mesh:
    """An ``n`` x ``n`` grid of quads in the plane y = 0, facing -y (the
    cameras below), with Blender's kind of per-vertex normals: every
    triangle is drawn, twice as many as the vertices."""
    u = np.linspace(-1.0, 1.0, n + 1)
    x, z = np.meshgrid(u, u, indexing="ij")
    positions = np.stack([x.ravel(), np.zeros(x.size), z.ravel()], axis=1)
    at = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    faces = np.stack([at[:-1, :-1], at[1:, :-1], at[1:, 1:], at[:-1, 1:]], axis=-1).reshape(-1, 4)
    grid = Mesh.from_faces(positions, faces.tolist())
    grid.vertex_normals = np.tile([0.0, -1.0, 0.0], (len(positions), 1))
    return grid


def test_bands_on_several_threads_make_the_vertex_table_once(monkeypatch):
    # The PHONG bands gather their corners from one per-vertex table, made by
    # the first band that needs it: a band that comes while it is being made
    # waits for it rather than makes a second (at 8M triangles, 183 MB each).
    # (A mesh drawn whole: more triangles drawn than it has vertices.)
    sphere = facing_grid(12)
    cam = Camera(matrix_world=look((0.2, -3.2, 0.3), (0.0, 0, 0.0)), width=64, height=48, lens=40)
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


def test_a_dense_mesh_takes_its_drawn_vertices_rows_the_same_as_a_table(dense, monkeypatch):
    # Fewer triangles drawn than the mesh has vertices: the PHONG corners are
    # the rows of their own vertices (surface.vertex_rows), made per band, no
    # table of every vertex; the same values, so the same image, bit for bit.
    cam = Camera(matrix_world=look((0.9, -3.2, 0.8), (0.35, 0, 0.1)), width=160, height=90, lens=40)
    made = []
    vertex_table = surface.vertex_table

    def counted(world, origin):
        made.append(1)
        return vertex_table(world, origin)

    monkeypatch.setattr(surface, "vertex_table", counted)
    rows = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=2)
    assert made == [] and 0 < rows.triangles - rows.unseen < dense.n_vertices          # drawn: fewer
    monkeypatch.setattr(render_mod._Corners, "choose", lambda self, src: None)     # a table, whatever is drawn
    table = render([SceneObject(dense)], cam, MATERIAL, LIGHTS, settings=RenderSettings("PHONG"), threads=2)
    assert made == [1]
    np.testing.assert_array_equal(rows.rgba, table.rgba)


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
