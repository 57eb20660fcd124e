"""What the render target reads of a mesh: only what its mode needs. The UV
map (on a dense mesh the largest per-corner array) is read for Auto's
choice only (as Blender holds it); the other modes render without it."""

import importlib

import numpy as np

import bpy
import scenes


def _render(extension, **overrides):
    mod = importlib.import_module(f"{extension.__name__}.addon.render")
    params = bpy.context.scene.shading_lab.to_params().with_overrides(target="RENDER", **overrides).validate()
    res, camera, objs, *_ = mod.render_arrays(bpy.context, params)
    return res, objs


def test_only_auto_reads_the_uv_map(extension, empty_scene):
    scenes.sphere_scene()
    empty_scene.render.resolution_x, empty_scene.render.resolution_y = 64, 48
    empty_scene.render.resolution_percentage = 100
    me = bpy.data.objects["Sphere"].data
    assert len(me.uv_layers) == 1                                  # the scene has a UV map to read
    for mode in ("PHONG", "GOURAUD", "FLAT"):
        res, objs = _render(extension, mode=mode)
        assert [o.mesh.uv for o in objs] == [None], mode
        assert res.pixels > 0.2 * 64 * 48
    res, objs = _render(extension, mode="AUTO")
    uv = objs[0].mesh.uv
    assert uv is not None and uv.shape == (len(me.loops), 2)
    expected = np.empty(2 * len(me.loops), np.float32)
    me.uv_layers[0].uv.foreach_get("vector", expected)
    np.testing.assert_array_equal(uv.ravel(), expected)
