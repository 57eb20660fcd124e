"""Auto mode as the texture target runs it: ``auto.choose`` with
the texel count from ``auto.expected_texels``, then one ``bake`` with
``face_modes``. Within the tolerance of the Phong bake of the same mesh on
every sweep scene; vertex colours say where they cannot keep it."""

import numpy as np
import pytest

from lib_shading import auto, bake
from lib_shading.evaluation import analytic

RES = 256


def _bake_auto(sc, tol, res=RES):
    choice = auto.choose(sc.mesh, sc.material, sc.lights, sc.viewer, tol,
                         texels=auto.expected_texels(sc.mesh, res))
    mixed = bake.bake_texture(sc.mesh, bake.MIXED, sc.material, sc.lights, sc.viewer, resolution=res, margin=0,
                              face_modes=choice.face_method)
    return choice, mixed


@pytest.mark.parametrize("name", analytic.SCENES)
@pytest.mark.parametrize("seg", [8, 32])
@pytest.mark.parametrize("tol", [0.005, 0.02])
def test_auto_bake_within_tolerance_of_the_phong_bake(name, seg, tol):
    sc = analytic.make_scene(name, seg)
    choice, mixed = _bake_auto(sc, tol)
    phong = bake.bake_texture(sc.mesh, "PHONG", sc.material, sc.lights, sc.viewer, resolution=RES, margin=0)
    covered = phong.image[..., 3] == 1.0
    assert np.array_equal(covered, mixed.image[..., 3] == 1.0)
    assert np.abs(mixed.image[covered] - phong.image[covered]).max() <= tol
    assert sum(mixed.stats.mode_texels.values()) == mixed.stats.covered
    # Faces per method and texels per method agree: no texels for an unused method.
    for name_, n in choice.report.counts.items():
        assert n > 0 or mixed.stats.mode_texels[name_] == 0


def test_expected_texels_is_close_to_the_covered_count():
    for name in analytic.SCENES:
        sc = analytic.make_scene(name, 16)
        got = bake.bake_texture(sc.mesh, "FLAT", sc.material, sc.lights, sc.viewer, resolution=RES,
                                margin=0).stats.covered
        assert abs(auto.expected_texels(sc.mesh, RES) - got) <= 0.03 * got + 64, name


def test_expected_texels_without_uvs_is_zero():
    sc = analytic.make_scene("cube", 4)
    sc.mesh.uv = None
    assert auto.expected_texels(sc.mesh, RES) == 0


def test_vertex_colours_where_phong_would_be_needed_say_so():
    sc = analytic.make_scene("sphere", 16)
    tol = 0.01
    rgb, choice = auto.shade_auto_corners(sc.mesh, sc.material, sc.lights, sc.viewer, tol)
    r = choice.report
    assert r.counts["PHONG"] == 0
    assert r.over_tolerance == int(np.count_nonzero(choice.gouraud_error > tol)) > 0
    assert "texture target" in r.reasons["GOURAUD"]
    # A flat face's corners hold its colour, within the tolerance of Gouraud's corner colours.
    flat = (choice.face_method == auto.FLAT)[sc.mesh.corner_faces()]
    assert flat.any()
    assert np.abs(rgb[flat] - choice.corner_colors[flat]).max() <= tol
    np.testing.assert_array_equal(rgb[~flat], choice.corner_colors[~flat])
