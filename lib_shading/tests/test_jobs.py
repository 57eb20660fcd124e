"""lib_shading.jobs: one entry point per shade job. Each must give what the
pipeline functions it calls give (the corners, the bake, the render), and in
Auto mode hand back the choice as one report whose counts add up."""

import numpy as np
import pytest

from lib_shading import auto, bake, jobs, pipelines
from lib_shading.camera import Camera
from lib_shading.render import RenderSettings, SceneObject, render
from lib_shading.tolerances import REORDERED_SUM_RTOL
from test_bake import LIGHTS, MATERIAL, VIEWER, uv_sphere
from test_camera import look


def job(mode, **kwargs):
    return jobs.Job(mode, MATERIAL, None, "BLENDER", **kwargs)


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD"])
def test_corners_are_the_pipelines(mode):
    mesh = uv_sphere(12, 6)
    done = jobs.shade_corners(mesh, LIGHTS, VIEWER, job(mode))
    rgb, index = pipelines.shade_corners_indexed(mesh, mode, MATERIAL, LIGHTS, VIEWER, "BLENDER", None)
    got = done.values if done.index is None else done.values[done.index]
    want = rgb if index is None else rgb[index]
    np.testing.assert_array_equal(got, want)
    assert done.auto is None and done.warnings == []


def test_auto_corners_report_faces_and_no_texels():
    mesh = uv_sphere(12, 6)
    done = jobs.shade_corners(mesh, LIGHTS, VIEWER, job("AUTO", tolerance=0.02))
    rep = done.auto
    assert rep["target"] == "VERTEX_COLORS" and rep["counts"]["PHONG"] == 0
    assert sum(rep["counts"].values()) == mesh.n_faces
    assert rep["summary"].startswith("Auto (tol 0.02): faces ") and "texels" not in rep["summary"]
    assert done.values.shape == (mesh.n_corners, 3) and done.index is None


def test_bake_is_the_bake_and_auto_counts_every_covered_texel():
    mesh = uv_sphere(16, 8)
    done = jobs.bake(mesh, LIGHTS, VIEWER, job("PHONG", resolution=48, margin=2))
    want = bake.bake_texture(mesh, "PHONG", MATERIAL, LIGHTS, VIEWER, "BLENDER", None, 48, 2)
    np.testing.assert_array_equal(done.values[..., 3], want.image[..., 3])
    np.testing.assert_allclose(done.values, want.image, rtol=REORDERED_SUM_RTOL, atol=0)
    assert done.stats.covered == want.stats.covered > 0 and done.auto is None

    auto_done = jobs.bake(mesh, LIGHTS, VIEWER, job("AUTO", tolerance=0.02, resolution=48, margin=2))
    rep = auto_done.auto
    assert rep["target"] == "TEXTURE" and sum(rep["counts"].values()) == mesh.n_faces
    assert sum(rep["texels"].values()) == auto_done.stats.covered == want.stats.covered
    assert "texels)" in rep["summary"]


def test_a_bake_that_covers_nothing_says_so():
    mesh = uv_sphere(8, 4)
    mesh.uv = np.full_like(mesh.uv, 3.0)          # every UV outside [0, 1]
    done = jobs.bake(mesh, LIGHTS, VIEWER, job("FLAT", resolution=16, margin=0))
    assert done.stats.covered == 0 and any("no texel centre" in w for w in done.warnings)


def test_render_auto_reports_all_objects_together():
    cam = Camera(matrix_world=look((0, -6, 2), (0, 0, 0)), width=48, height=32, lens=35)
    meshes = [uv_sphere(10, 5), uv_sphere(14, 7)]
    objects = [SceneObject(m, f"s{i}") for i, m in enumerate(meshes)]
    done = jobs.render(objects, cam, LIGHTS, job("AUTO", tolerance=0.02))
    rep = done.auto
    assert rep["target"] == "RENDER" and sum(rep["counts"].values()) == sum(m.n_faces for m in meshes)
    assert all(o.face_modes is not None and len(o.face_modes) == o.mesh.n_faces for o in objects)
    # The render is the MIXED render of the faces' chosen methods.
    want = render(objects, cam, MATERIAL, LIGHTS, None, RenderSettings("MIXED"))
    np.testing.assert_allclose(done.values, want.rgba, rtol=REORDERED_SUM_RTOL, atol=0)
    assert done.rendered.rgba is done.values and set(rep["counts"]) == set(auto.METHODS)
