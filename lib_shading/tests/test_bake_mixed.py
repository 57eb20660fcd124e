"""lib_shading.bake with ``face_modes`` (Auto mode): each face in its
own method. Every texel must be what the bake in its face's method gives
it (coverage exactly, colours to REORDERED_SUM_RTOL), whatever the mix, the
thread count or overlapping UVs."""

import numpy as np
import pytest

from lib_shading import bake, raster
from lib_shading.lighting import ShadingError
from lib_shading.tolerances import REORDERED_SUM_RTOL

from test_bake import LIGHTS, MATERIAL, VIEWER, two_faces, uv_sphere


def bake_it(mesh, mode, resolution=64, margin=0, **kwargs):
    return bake.bake_texture(mesh, mode, MATERIAL, LIGHTS, VIEWER, "BLENDER", None, resolution, margin, **kwargs)


def owner_face(mesh, n):
    """``(n, n)`` the face owning each texel (-1: uncovered), from the rasterizer's coverage."""
    tris = raster.uv_to_pixel(mesh.uv[mesh.tri_corners], n, n)
    owner = raster.Rasterizer(tris, n, n).coverage().owner
    return np.where(owner >= 0, mesh.tri_faces[np.maximum(owner, 0)], -1)


@pytest.mark.parametrize("code", [0, 1, 2])
def test_one_method_everywhere_is_that_mode(code):
    mesh = uv_sphere(16, 8)
    fixed, _ = bake_it(mesh, bake.MODES[code], margin=4)
    mixed, stats = bake_it(mesh, bake.MIXED, margin=4, face_modes=np.full(mesh.n_faces, code))
    # Coverage is exact; colours are BLAS sums over other blocks of texels.
    np.testing.assert_array_equal(mixed[..., 3], fixed[..., 3])
    np.testing.assert_allclose(mixed, fixed, rtol=REORDERED_SUM_RTOL, atol=0)
    assert stats.mode == bake.MIXED
    assert stats.mode_texels[bake.MODES[code]] == stats.covered
    assert sum(stats.mode_texels.values()) == stats.covered


@pytest.mark.parametrize("threads", [1, 3])
def test_random_mix_takes_each_texel_from_its_faces_method(threads):
    mesh = uv_sphere(16, 8)
    n = 96
    modes = np.random.default_rng(3).integers(0, 3, mesh.n_faces)
    images = [bake_it(mesh, m, n).image for m in bake.MODES]
    mixed, stats = bake_it(mesh, "PHONG", n, face_modes=modes, threads=threads)   # mode is replaced
    face = owner_face(mesh, n)
    covered = face >= 0
    assert np.array_equal(covered, mixed[..., 3] == 1.0)
    method = modes[np.maximum(face, 0)]
    want = np.choose(method[..., None], images)
    np.testing.assert_allclose(mixed[covered], want[covered], rtol=REORDERED_SUM_RTOL, atol=0)
    assert not mixed[~covered].any()
    counts = np.bincount(method[covered], minlength=3)
    assert stats.mode_texels == {"FLAT": counts[0], "GOURAUD": counts[1], "PHONG": counts[2]}


def test_overlapping_uvs_later_triangle_wins_in_its_own_method():
    tri = [(0.1, 0.1), (0.9, 0.1), (0.1, 0.9)]
    mesh = two_faces(tri, tri)                      # face 1 lies exactly on face 0 in UV
    n = 32
    gouraud_1 = bake_it(mesh, "GOURAUD", n).image
    mixed, stats = bake_it(mesh, bake.MIXED, n, face_modes=np.array([2, 1]))
    covered = mixed[..., 3] == 1.0
    np.testing.assert_array_equal(mixed[covered], gouraud_1[covered])
    assert stats.overlapping == stats.covered > 0
    assert stats.mode_texels == {"FLAT": 0, "GOURAUD": stats.covered, "PHONG": 0}


def test_bad_face_modes_are_errors():
    mesh = uv_sphere(8, 4)
    with pytest.raises(ShadingError, match="one entry per face"):
        bake_it(mesh, "FLAT", face_modes=np.zeros(3, int))
    with pytest.raises(ShadingError, match="0 \\(FLAT\\), 1 \\(GOURAUD\\) or 2"):
        bake_it(mesh, "FLAT", face_modes=np.full(mesh.n_faces, 3))
    with pytest.raises(ShadingError, match="0 \\(FLAT\\), 1 \\(GOURAUD\\) or 2"):
        bake_it(mesh, "FLAT", face_modes=np.full(mesh.n_faces, 0.5))
    with pytest.raises(ShadingError, match="needs face_modes"):
        bake_it(mesh, bake.MIXED)
