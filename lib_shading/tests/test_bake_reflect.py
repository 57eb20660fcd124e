"""Mirror reflections in the texture and vertex colours (spec 11: V is the
scene camera's), against analytic truth: a mirror plane baked under a
sphere equals, texel by texel, the model at the sphere's analytic hit
(reference_model, no lib_shading lighting); two facing mirrors sum a
geometric series in Kr; Kr = 0 leaves the bake as it was."""

from types import SimpleNamespace

import numpy as np
import pytest

from conftest import make_uv_sphere
from lib_shading.bake import bake_texture
from lib_shading.geometry import Mesh
from lib_shading.jobs import Job, shade_corners
from lib_shading.lighting import Light, Material, ShadingError, Viewer
from lib_shading.materials import MaterialEntry, MaterialTable
from lib_shading.reflect import MirrorScene
from reference_model import material_kwargs, reference_point
from test_render import quad

CD = (0.2, 0.3, 0.4)
DOWN = Viewer("ORTHOGRAPHIC", direction=(0.0, 0.0, 1.0))     # V straight up: mirror rays go straight up


def floor(half, z=0.0, up=True, uv=True):
    """A square of side 2 half at height z, facing up (or down), UV 0..1 over it."""
    c = [[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]]
    uvs = [(0, 0), (1, 0), (1, 1), (0, 1)]
    if not up:
        c, uvs = c[::-1], uvs[::-1]
    m = Mesh.from_faces(np.asarray(c, float), [[0, 1, 2, 3]], uv=np.array(uvs, float) if uv else None,
                        matrix_world=np.eye(4))
    m.corner_normals = np.tile((0.0, 0.0, 1.0 if up else -1.0), (4, 1))
    return m


def table(meshes, materials):
    return MaterialTable.build([MaterialEntry(m) for m in materials],
                               [np.full(m.n_faces, k) for k, m in enumerate(meshes)],
                               [m.tri_faces for m in meshes], None, [m.tri_corners for m in meshes])


@pytest.mark.parametrize("mode", ["PHONG", "GOURAUD", "FLAT"])
def test_two_facing_mirrors_baked_sum_a_geometric_series(mode):
    """Ambient only: the local colour is Cd everywhere, and every mirror ray
    (V straight up) bounces straight between z = 0 and z = 4, so each texel
    is Cd (1 + Kr + ... + Kr^depth)."""
    a, b = floor(1.0), floor(50.0, 4.0, up=False)
    n = 8
    for kr in (0.3, 1.0):
        m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=kr)
        for depth in (0, 1, 2, 8):
            scene = MirrorScene([b], None, depth, (5.0, 5.0, 5.0))
            res = bake_texture(a, mode, m, [], DOWN, "ANGLE", resolution=n, margin=0, mirror_scene=scene)
            want = np.array(CD) * sum(kr ** k for k in range(depth + 1))
            np.testing.assert_allclose(res.image[..., :3], np.broadcast_to(want, (n, n, 3)), rtol=1e-5)
            rays = n * n if mode != "FLAT" else 1          # FLAT: one ray from the face's centre
            assert res.stats.reflection_rays == ([rays] * depth if depth else [])


def grid():
    """Four unit quads around the vertex (0, 0, 0) (vertex 4), facing up."""
    p = np.array([[x, y, 0.0] for y in (-1, 0, 1) for x in (-1, 0, 1)])
    m = Mesh.from_faces(p, [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 7, 6], [4, 5, 8, 7]], matrix_world=np.eye(4))
    m.corner_normals = np.tile((0.0, 0.0, 1.0), (m.n_corners, 1))
    return m


@pytest.mark.parametrize("mode", ["GOURAUD", "FLAT", "AUTO"])
def test_two_facing_mirrors_in_vertex_colours_sum_a_geometric_series(mode):
    """As the bake's: a GOURAUD corner takes its ray from its vertex, a FLAT
    one from its face's centre (the corners of the centre vertex: the mesh's
    border is where a ray coming back may leave the mirror)."""
    a, b = grid(), floor(50.0, 4.0, up=False)
    inner = a.corner_verts == 4
    for kr in (0.3, 1.0):
        m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=kr)
        for depth in (0, 1, 3, 8):
            scene = MirrorScene([b], None, depth, (5.0, 5.0, 5.0))
            done = shade_corners(a, [], DOWN, Job(mode, m, normals="ANGLE", reflection_depth=depth,
                                                  mirror_scene=scene))
            rgb = done.values if done.index is None else done.values[done.index]
            want = np.array(CD) * sum(kr ** k for k in range(depth + 1))
            check = np.ones(len(rgb), bool) if mode == "FLAT" else inner
            np.testing.assert_allclose(rgb[check], np.broadcast_to(want, (int(check.sum()), 3)), rtol=1e-5)
            if depth:
                assert scene.rays[0] == 16 and (mode != "FLAT" or scene.rays.tolist() == [16] * depth)


def test_kr_zero_leaves_the_bake_and_vertex_colours_as_they_were():
    a, b = floor(1.0), floor(50.0, 4.0, up=False)
    light = Light("POINT", position=(0.3, 0.2, 2.0))
    m = Material(ka=0.1, kd=0.7, ks=0.4, base_color=CD, kr=0.0)
    for mode in ("PHONG", "GOURAUD", "FLAT"):
        plain = bake_texture(a, mode, m, [light], DOWN, "ANGLE", resolution=16)
        traced = bake_texture(a, mode, m, [light], DOWN, "ANGLE", resolution=16,
                              mirror_scene=MirrorScene([b], None, 2, (1.0, 1.0, 1.0)))
        assert np.array_equal(plain.image, traced.image) and traced.stats.reflection_rays == []
    for mode in ("GOURAUD", "FLAT"):
        plain = shade_corners(a, [light], DOWN, Job(mode, m, normals="ANGLE"))
        traced = shade_corners(a, [light], DOWN, Job(mode, m, normals="ANGLE",
                                                     mirror_scene=MirrorScene([b], None, 2, (1.0, 1.0, 1.0))))
        assert np.array_equal(plain.values, traced.values) and np.array_equal(plain.index, traced.index)


def test_reflections_without_a_viewer_are_an_error():
    a, b = floor(1.0), floor(50.0, 4.0, up=False)
    m = Material(ka=1.0, kd=0.0, ks=0.0, kr=0.5)
    with pytest.raises(ShadingError, match="mirror reflections need a viewer"):
        bake_texture(a, "PHONG", m, [], None, "ANGLE", resolution=4, mirror_scene=MirrorScene([b]))
    with pytest.raises(ShadingError, match="mirror reflections need a viewer"):
        shade_corners(a, [], None, Job("GOURAUD", m, normals="ANGLE", mirror_scene=MirrorScene([b])))


def _sphere_hit(o, d, c, r):
    """The nearest t > 0 of o + t d on the sphere (c, r), else None (float64)."""
    oc = o - c
    b = np.dot(oc, d)
    disc = b * b - (np.dot(oc, oc) - r * r)
    if disc < 0:
        return None
    t = -b - np.sqrt(disc)
    return t if t > 1e-9 else None


def test_a_baked_mirror_plane_shows_the_sphere_seen_from_the_scene_camera():
    """A perfect mirror floor (Kr = 1, Ka = Kd = Ks = 0) under a sphere, baked
    PHONG: each texel is the model at the analytic hit of its mirror ray
    (V from the scene camera) on the true sphere, with V the reversed ray,
    or black (the world) where it misses: at most 2 % of the texels over 0.016
    (the mesh's facets against the true sphere, at the silhouette)."""
    centre, half, n = np.array([0.2, 0.5, 1.4]), 3.0, 48
    sphere = make_uv_sphere(64, 32)
    sphere.matrix_world = np.eye(4)
    sphere.matrix_world[:3, 3] = centre
    ground = floor(half)
    mirror = Material(ka=0.0, kd=0.0, ks=0.0, kr=1.0)
    ball = Material(ka=0.15, kd=0.6, ks=0.5, shininess=30.0, base_color=(0.9, 0.5, 0.2))
    eye = np.array([0.0, -6.0, 2.0])
    viewer = Viewer("PERSPECTIVE", position=eye)
    light = Light("POINT", position=(2.5, -2.0, 4.0))
    res = bake_texture(ground, "PHONG", mirror, [light], viewer, "ANGLE", resolution=n, margin=0,
                       mirror_scene=MirrorScene([sphere], table([ground, sphere], [mirror, ball]), 1))
    want = np.zeros((n, n, 3))
    hits = 0
    for j in range(n):
        for i in range(n):
            P = np.array([-half + 2 * half * (i + 0.5) / n, -half + 2 * half * (j + 0.5) / n, 0.0])
            V = (eye - P) / np.linalg.norm(eye - P)
            R = 2 * V[2] * np.array([0.0, 0.0, 1.0]) - V
            t = _sphere_hit(P, R, centre, 1.0)
            if t is None:
                continue
            hits += 1
            H = P + t * R
            want[j, i] = reference_point(H, (H - centre), lights=[light],
                                         viewer=SimpleNamespace(kind="ORTHOGRAPHIC", direction=-R),
                                         **material_kwargs(ball))
    assert hits > 100
    err = np.abs(res.image[..., :3] - want).max(axis=2)
    share = np.mean(err > 0.016)
    print(f"{hits} texels see the sphere; {100 * share:.2f} % over 0.016; median error over hits "
          f"{np.median(err[want.max(axis=2) > 0]):.2g}, largest {err.max():.2g}")
    assert share <= 0.02
    assert res.stats.reflection_rays == [n * n]
