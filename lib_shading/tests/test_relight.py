"""Live relighting of kept surface buffers (lib_shading.relight) equals a
bake or a render from scratch with the new lights, viewer and coefficients."""

import dataclasses

import numpy as np
import pytest

from lib_shading import bake, relight
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError, Viewer
from lib_shading.render import RenderSettings, SceneObject, render
from lib_shading.tests.test_bake import LIGHTS, MATERIAL, VIEWER, two_faces, uv_sphere
from lib_shading.tests.test_camera import look
from lib_shading.camera import Camera
from lib_shading.tolerances import REORDERED_SUM_RTOL


def assert_same(relit, fresh):
    np.testing.assert_allclose(relit, fresh, rtol=REORDERED_SUM_RTOL, atol=REORDERED_SUM_RTOL)

OTHER_MATERIAL = Material(ka=0.3, kd=0.4, ks=0.8, shininess=7.0, base_color=(0.2, 0.7, 0.4),
                          specular_color=(0.5, 0.5, 1.0), ambient_color=(0.2, 0.2, 0.2), specular_model="BLINN")
OTHER_LIGHTS = [Light("SPOT", position=(-2.0, -3.0, 2.0), axis=(0.5, 0.8, -0.5), color=(2.0, 1.5, 1.0),
                      spot_size=1.2, spot_blend=0.3)]
OTHER_VIEWER = Viewer("PERSPECTIVE", position=(-4.0, -3.0, 1.0))
CHANGES = {
    "coefficients": dict(material=OTHER_MATERIAL),
    "lights": dict(lights=OTHER_LIGHTS),
    "viewer": dict(viewer=OTHER_VIEWER),
    "attenuation": dict(options=ShadeOptions(attenuation="INVERSE_SQUARE")),
    "everything": dict(material=OTHER_MATERIAL, lights=OTHER_LIGHTS, viewer=OTHER_VIEWER,
                       options=ShadeOptions(attenuation="INVERSE_SQUARE")),
}


def baked(mesh, mode, material=MATERIAL, lights=LIGHTS, viewer=VIEWER, options=None, keep=False, n=48, margin=3):
    return bake.bake_texture(mesh, mode, material, lights, viewer, "BLENDER", options, n, margin, keep=keep,
                             threads=2)


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
@pytest.mark.parametrize("change", sorted(CHANGES))
def test_a_texture_relight_equals_a_bake_from_scratch(mode, change):
    mesh = uv_sphere(16, 8)
    first = baked(mesh, mode, keep=True)
    live = relight.LiveTexture.from_bake(first, margin=3, threads=2)
    assert live.n_samples == first.stats.covered and len(live.margin_dst) == first.stats.margin_filled > 0
    assert max(live.starts) >= 0 and min(live.starts) == -1          # runs shaded in place, and scattered ones
    before = first.image.copy()
    new = dict(material=MATERIAL, lights=LIGHTS, viewer=VIEWER, options=None) | CHANGES[change]
    fresh = baked(mesh, mode, **new).image
    assert not np.allclose(fresh, before)                                # the change shows
    relit = relight.relight_texture(live, new["material"], new["lights"], new["viewer"], new["options"])
    assert relit is first.image                                          # the kept image, rewritten
    assert_same(relit, fresh)                                            # the same stage on the same samples
    back = relight.relight_texture(live, MATERIAL, LIGHTS, VIEWER)
    assert_same(back, before)


def test_overlapping_uvs_keep_the_winning_triangle():
    s = 1 / 12
    a = [(1 * s, 1 * s), (7 * s, 1 * s), (1 * s, 7 * s)]
    b = [(2 * s, 2 * s), (8 * s, 2 * s), (2 * s, 8 * s)]
    mesh = two_faces(a, b)
    first = baked(mesh, "FLAT", keep=True, n=12, margin=1)
    live = relight.LiveTexture.from_bake(first, margin=1)
    assert first.stats.overlapping == 6 and live.n_samples == first.stats.covered == 24
    relit = relight.relight_texture(live, OTHER_MATERIAL, OTHER_LIGHTS, VIEWER)
    assert_same(relit, baked(mesh, "FLAT", OTHER_MATERIAL, OTHER_LIGHTS, n=12, margin=1).image)


def test_memory_is_counted_and_inputs_are_checked():
    first = baked(uv_sphere(8, 4), "PHONG", keep=True, n=16)
    live = relight.LiveTexture.from_bake(first, margin=3)
    assert relight.nbytes(live) >= 16 * 16 * 16 + live.n_samples * 36
    with pytest.raises(ValueError, match="keep=True"):
        relight.LiveTexture.from_bake(baked(uv_sphere(8, 4), "PHONG", n=16), margin=3)
    with pytest.raises(ShadingError, match="viewer"):
        relight.relight_texture(live, MATERIAL, LIGHTS, None)
    with pytest.raises(ShadingError):
        relight.relight_texture(live, dataclasses.replace(MATERIAL, kd=2.0), LIGHTS, VIEWER)


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_a_render_relight_on_threads_equals_a_render_from_scratch(mode):
    mesh = uv_sphere(16, 8)
    cam = Camera(matrix_world=look((0.5, -5.0, 1.5), (0, 0, 0)), width=40, height=30)
    settings = RenderSettings(mode, supersample=2)
    first = render([SceneObject(mesh)], cam, MATERIAL, LIGHTS, settings=settings, keep=True)
    for material, lights in ((OTHER_MATERIAL, LIGHTS), (MATERIAL, OTHER_LIGHTS)):
        fresh = render([SceneObject(mesh)], cam, material, lights, settings=settings).rgba
        relit = relight.relight_render(first.surface, material, lights, viewer=cam.viewer(), threads=2)
        assert np.abs(relit - first.rgba).max() > 0.01
        assert_same(relit, fresh)
