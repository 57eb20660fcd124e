"""Relighting a bake's kept surface samples (lib_shading.relight) equals a
bake from scratch with the new lights, viewer and coefficients."""

import dataclasses

import numpy as np
import pytest

from lib_shading import bake, relight
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError, Viewer
from lib_shading.tolerances import RELIGHT_ATOL, RELIGHT_RTOL
from lib_shading.tests.test_bake import LIGHTS, MATERIAL, VIEWER, two_faces, uv_sphere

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
def test_a_relight_equals_a_bake_from_scratch(mode, change):
    mesh = uv_sphere(16, 8)
    first = baked(mesh, mode, keep=True)
    kept = first.kept
    assert kept is not None and kept.n_samples == first.stats.covered
    new = dict(material=MATERIAL, lights=LIGHTS, viewer=VIEWER, options=None) | CHANGES[change]
    fresh = baked(mesh, mode, **new).image
    assert not np.allclose(fresh, first.image.copy())                  # the change shows
    relit = relight.relight_texture(kept, new["material"], new["lights"], new["viewer"], new["options"])
    assert relit is first.image                                         # the kept buffer, rewritten
    if mode == "GOURAUD":
        np.testing.assert_allclose(relit, fresh, rtol=RELIGHT_RTOL, atol=RELIGHT_ATOL)
    else:
        np.testing.assert_array_equal(relit, fresh)                     # the same kernel on the same samples
    # ... and back again.
    back = relight.relight_texture(kept, MATERIAL, LIGHTS, VIEWER)
    np.testing.assert_allclose(back, baked(mesh, mode).image, rtol=RELIGHT_RTOL, atol=RELIGHT_ATOL)


def test_overlapping_uvs_keep_the_winning_triangle():
    s = 1 / 12
    a = [(1 * s, 1 * s), (7 * s, 1 * s), (1 * s, 7 * s)]
    b = [(2 * s, 2 * s), (8 * s, 2 * s), (2 * s, 8 * s)]
    mesh = two_faces(a, b)
    first = baked(mesh, "FLAT", keep=True, n=12, margin=1)
    assert first.stats.overlapping == 6 and first.kept.n_samples == first.stats.covered == 24
    assert len(np.unique(first.kept.pixel)) == 24
    relit = relight.relight_texture(first.kept, OTHER_MATERIAL, OTHER_LIGHTS, VIEWER)
    np.testing.assert_array_equal(relit, baked(mesh, "FLAT", OTHER_MATERIAL, OTHER_LIGHTS, n=12, margin=1).image)


def test_the_margin_is_resolved_again_and_uncovered_texels_stay_empty():
    mesh = uv_sphere(12, 6)
    first = baked(mesh, "PHONG", keep=True, n=32, margin=2)
    assert len(first.kept.margin_dst) == first.stats.margin_filled > 0
    relit = relight.relight_texture(first.kept, OTHER_MATERIAL, LIGHTS, VIEWER)
    fresh = baked(mesh, "PHONG", OTHER_MATERIAL, n=32, margin=2).image
    np.testing.assert_array_equal(relit, fresh)


def test_memory_is_reported_and_what_cannot_be_kept_is_not():
    mesh = uv_sphere(12, 6)
    kept = baked(mesh, "PHONG", keep=True, n=32).kept
    assert kept.nbytes >= 32 * 32 * 16 + kept.n_samples * 28
    assert baked(mesh, "PHONG").kept is None
    faces = np.zeros(mesh.n_faces, np.int64)
    mixed = bake.bake_texture(mesh, bake.MIXED, MATERIAL, LIGHTS, VIEWER, face_modes=faces, resolution=16, keep=True)
    assert mixed.kept is None


def test_a_relight_checks_its_inputs():
    kept = baked(uv_sphere(8, 4), "PHONG", keep=True, n=16).kept
    with pytest.raises(ShadingError, match="viewer"):
        relight.relight_texture(kept, MATERIAL, LIGHTS, None)
    with pytest.raises(ShadingError):
        relight.relight_texture(kept, dataclasses.replace(MATERIAL, kd=2.0), LIGHTS, VIEWER)
