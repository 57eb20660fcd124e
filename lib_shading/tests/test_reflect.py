"""Mirror reflections (lib_shading.reflect) against analytic truth:
termination as a geometric series between two facing mirrors, no ray
re-hitting the point it leaves, and clear errors for bad input."""

import numpy as np
import pytest

from conftest import make_uv_sphere
from lib_shading.camera import Camera
from lib_shading.lighting import Light, Material, ShadingError
from lib_shading.render import RenderSettings, SceneObject, render
from test_camera import look
from test_render import quad

CD = (0.2, 0.3, 0.4)


def facing_mirrors():
    """Planes z = 0 (facing up) and z = 4 (facing down), 100 units wide; a
    camera halfway looking straight down with a narrow view: every mirror ray
    bounces straight back and forth."""
    a = quad([[-50, -50, 0], [50, -50, 0], [50, 50, 0], [-50, 50, 0]], normal=(0, 0, 1))
    b = quad([[-50, -50, 4], [-50, 50, 4], [50, 50, 4], [50, -50, 4]], normal=(0, 0, -1))
    cam = Camera(matrix_world=look((0, 0, 2), (0, 0, 0), up=(0, 1, 0)), width=8, height=8, lens=100)
    return [SceneObject(a), SceneObject(b)], cam


@pytest.mark.parametrize("visibility", ["RASTER", "RAYS"])
@pytest.mark.parametrize("mode", ["PHONG", "GOURAUD", "FLAT"])
def test_two_facing_mirrors_sum_a_geometric_series(visibility, mode):
    """Ambient only (Ka = 1, Ia = 1): the local colour is Cd everywhere, so the
    sample sees Cd (1 + Kr + ... + Kr^depth); nothing is added at the depth limit."""
    objects, cam = facing_mirrors()
    for kr in (0.3, 0.9, 1.0):
        m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=kr)
        for depth in (0, 1, 2, 5, 8):
            res = render(objects, cam, m, [], settings=RenderSettings(mode, "ANGLE", reflection_depth=depth,
                                                                     visibility=visibility),
                         world_color=(5.0, 5.0, 5.0))
            want = np.array(CD) * sum(kr ** k for k in range(depth + 1))
            np.testing.assert_allclose(res.rgba[..., :3], np.broadcast_to(want, (8, 8, 3)), rtol=1e-5)
            assert res.reflection_rays == [64] * depth


def test_mirror_rays_that_miss_see_the_world_colour_and_depth_zero_is_off():
    objects, cam = facing_mirrors()
    m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=0.5)
    one = render(objects[:1], cam, m, [], settings=RenderSettings("PHONG", "ANGLE"), world_color=(1.0, 0.5, 0.0))
    np.testing.assert_allclose(one.rgba[4, 4, :3], np.array(CD) + 0.5 * np.array([1.0, 0.5, 0.0]), rtol=1e-6)
    black = render(objects[:1], cam, m, [], settings=RenderSettings("PHONG", "ANGLE"))
    np.testing.assert_allclose(black.rgba[4, 4, :3], CD, rtol=1e-6)
    off = render(objects[:1], cam, m, [], settings=RenderSettings("PHONG", "ANGLE", reflection_depth=0),
                 world_color=(1.0, 0.5, 0.0))
    np.testing.assert_allclose(off.rgba[4, 4, :3], CD, rtol=1e-6)
    assert off.reflection_rays == []


@pytest.mark.parametrize("elevation", [1.0, 3.0, 10.0, 30.0, 60.0, 89.0])
def test_a_mirror_ray_never_hits_the_point_it_leaves_a_plane(elevation):
    """A mirror plane far from the origin seen at grazing to steep angles:
    every mirror ray must leave it and see the world (local + Kr * world)."""
    e = np.radians(elevation)
    c = np.array([3000.0, -2000.0, 500.0])
    plane = quad(c + np.array([[-40, -40, 0], [40, -40, 0], [40, 40, 0], [-40, 40, 0]]), normal=(0, 0, 1))
    eye = c + 3.0 * np.array([0.0, -np.cos(e), np.sin(e)])
    cam = Camera(matrix_world=look(eye, c), width=24, height=24, lens=50, clip_end=1e4)
    m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=1.0)
    for visibility in ("RASTER", "RAYS"):
        res = render([SceneObject(plane)], cam, m, [], settings=RenderSettings("PHONG", visibility=visibility),
                     world_color=(1.0, 1.0, 1.0))
        full = res.rgba[..., 3] == 1
        assert full.sum() > 100
        np.testing.assert_allclose(res.rgba[..., :3][full], np.broadcast_to(np.array(CD) + 1.0, (full.sum(), 3)),
                                   rtol=1e-6)


def test_a_mirror_ray_never_hits_its_own_convex_object():
    """A flat-shaded convex sphere (FLAT: the mirror normal is the face's):
    no mirror ray can meet it again, so every sample is local + world."""
    sphere = make_uv_sphere(24, 12)
    cam = Camera(matrix_world=look((0.4, -4.0, 1.5), (0, 0, 0)), width=64, height=64)
    m = Material(ka=1.0, kd=0.0, ks=0.0, base_color=CD, kr=1.0)
    for visibility in ("RASTER", "RAYS"):
        res = render([SceneObject(sphere)], cam, m, [], settings=RenderSettings("FLAT", "ANGLE", visibility=visibility),
                     world_color=(0.0, 1.0, 0.0))
        full = res.rgba[..., 3] == 1
        assert full.sum() > 500
        np.testing.assert_allclose(res.rgba[..., :3][full], np.broadcast_to(np.array(CD) + [0, 1, 0], (full.sum(), 3)),
                                   rtol=1e-6)


def test_relighting_a_kept_render_keeps_its_reflections():
    objects, cam = facing_mirrors()
    lights = [Light("POINT", position=(0.5, 0.2, 2.5))]
    m = Material(ka=0.2, kd=0.6, ks=0.3, base_color=CD, kr=0.6)
    other = Material(ka=0.1, kd=0.8, ks=0.0, base_color=(0.9, 0.1, 0.1), kr=0.25)
    first = render(objects, cam, m, lights, settings=RenderSettings("PHONG", "ANGLE", reflection_depth=3),
                   keep=True)
    again = first.surface.relight(other, lights, cam.viewer())
    fresh = render(objects, cam, other, lights, settings=RenderSettings("PHONG", "ANGLE", reflection_depth=3))
    np.testing.assert_allclose(again, fresh.rgba, rtol=1e-5, atol=1e-6)
    assert np.abs(again - first.rgba).max() > 0.05


@pytest.mark.parametrize("kr", [-0.1, 1.5, float("nan")])
def test_kr_out_of_range_is_an_error(kr):
    objects, cam = facing_mirrors()
    with pytest.raises(ShadingError, match=r"Kr must lie in \[0, 1\]"):
        render(objects, cam, Material(kr=kr), [])


@pytest.mark.parametrize("depth", [-1, 9, 2.5, True, "2"])
def test_reflection_depth_out_of_range_is_an_error(depth):
    objects, cam = facing_mirrors()
    with pytest.raises(ShadingError, match="reflection depth must be a whole number from 0 to 8"):
        render(objects, cam, Material(kr=0.5), [], settings=RenderSettings(reflection_depth=depth))


def _mirror_scene():
    from lib_shading.materials import MaterialEntry, MaterialTable

    sphere = make_uv_sphere(64, 32)
    sphere.matrix_world = np.eye(4)
    sphere.matrix_world[:3, 3] = (0.2, 0.5, 1.4)
    floor = quad([[-30, -30, 0], [30, -30, 0], [30, 30, 0], [-30, 30, 0]], normal=(0, 0, 1))
    mirror = Material(ka=0.0, kd=0.0, ks=0.0, kr=1.0)
    ball = Material(ka=0.15, kd=0.6, ks=0.5, shininess=30.0, base_color=(0.9, 0.5, 0.2))
    cam = Camera(matrix_world=look((0.0, -6.0, 2.0), (0.0, 0.0, 0.2)), width=96, height=96, lens=40)
    light = Light("POINT", position=(2.5, -2.0, 4.0))
    table = MaterialTable.build([MaterialEntry(ball), MaterialEntry(mirror)],
                                [np.zeros(sphere.n_faces, int), np.ones(floor.n_faces, int)],
                                [sphere.tri_faces, floor.tri_faces], None, [sphere.tri_corners, floor.tri_corners])
    return sphere, floor, ball, cam, light, table


@pytest.mark.parametrize("visibility", ["RASTER", "RAYS"])
def test_a_perfect_mirror_shows_the_mirrored_scene(visibility):
    """A sphere over a perfect mirror plane (Kr = 1, Ka = Kd = Ks = 0): the
    reflection equals the render, without the mirror, of the sphere and the
    light mirrored through the plane (a negative-determinant matrix_world),
    seen by the same camera: at most 1 % of the reflection's pixels over 0.016."""
    sphere, floor, ball, cam, light, table = _mirror_scene()
    settings = RenderSettings("PHONG", "ANGLE", visibility=visibility, reflection_depth=1)
    with_mirror = render([SceneObject(sphere, "ball"), SceneObject(floor, "mirror")], cam, ball, [light],
                         settings=settings, materials=table, keep=True)
    image = sphere.matrix_world.copy()
    flip = np.diag([1.0, 1.0, -1.0, 1.0])
    mirrored = make_uv_sphere(64, 32)
    mirrored.matrix_world = flip @ image
    mirrored_light = Light("POINT", position=light.position * [1, 1, -1])
    alone = render([SceneObject(mirrored)], cam, ball, [mirrored_light],
                   settings=RenderSettings("PHONG", "ANGLE", visibility=visibility))
    # The reflection's pixels: the mirror render sees the floor, the mirrored render its sphere.
    floor_tri = set(range(sphere.n_triangles, sphere.n_triangles + floor.n_triangles))
    sees_floor = np.zeros(cam.width * cam.height, bool)
    for ch in with_mirror.surface.chunks:
        sees_floor[ch.index] = np.isin(ch.tri, list(floor_tri))
    reflection = sees_floor.reshape(cam.height, cam.width) & (alone.rgba[..., 3] == 1)
    assert reflection.sum() > 500
    err = np.abs(with_mirror.rgba[..., :3] - alone.rgba[..., :3]).max(axis=2)[reflection]
    share = np.mean(err > 0.016)
    print(f"{visibility}: {reflection.sum()} reflection pixels, {100 * share:.2f} % over 0.016, max {err.max():.3g}")
    assert share <= 0.01
    assert with_mirror.reflection_rays == [int(sees_floor.sum())]
    # The floor itself is black: where the reflection misses the sphere it shows the (black) world.
    misses = sees_floor.reshape(cam.height, cam.width) & (alone.rgba[..., 3] == 0)
    assert misses.sum() > 100 and with_mirror.rgba[..., :3][misses].max() == 0.0


@pytest.mark.parametrize("visibility", ["RASTER", "RAYS"])
def test_each_reflected_hit_takes_its_own_shadows(visibility):
    """Two facing mirrors, a light between them off the axis and a small
    occluder that shades the lower mirror's centre only (outside the view and
    off the mirror rays' path; the third hit, a reflected one, is in its shadow): the centre sees a, b, a, b, ... with a in
    shadow (ambient only) and b lit, each bounce weighted by Kr^k; with
    shadows off a is lit too."""
    from lib_shading import pipelines, shadows
    from lib_shading.lighting import ShadeOptions

    objects, cam = facing_mirrors()
    blocker = quad([[0.7, -0.3, 1.5], [1.3, -0.3, 1.5], [1.3, 0.3, 1.5], [0.7, 0.3, 1.5]], normal=(0, 0, 1))
    objects = objects + [SceneObject(blocker)]
    light = Light("POINT", position=(2.0, 0.0, 3.0))
    tris = np.concatenate([pipelines.world_geometry(o.mesh, None).positions[o.mesh.corner_verts[o.mesh.tri_corners]]
                           for o in objects])
    kr = 0.5
    m = Material(ka=0.2, kd=0.6, ks=0.0, kr=kr)
    # The path of pixel (4, 4)'s ray, bouncing between z = 0 and z = 4, in float64.
    o, d = cam.pixel_ray(4.5, 4.5)
    o, d = o[0], d[0] / np.linalg.norm(d[0])
    points = []
    for k in range(4):
        plane_z = 0.0 if k % 2 == 0 else 4.0
        o = o + (plane_z - o[2]) / d[2] * d
        points.append(o.copy())
        d = d * [1, 1, -1]

    def local(k, shadows_on):
        n = np.array([0, 0, 1.0]) if k % 2 == 0 else np.array([0, 0, -1.0])
        L = light.position - points[k]
        u = (1.5 - points[k][2]) / L[2]                      # where the way to the light crosses z = 1.5
        x, y = points[k][:2] + u * L[:2]
        blocked = 0 < u < 1 and 0.7 <= x <= 1.3 and -0.3 <= y <= 0.3
        return 0.2 + (0.0 if shadows_on and blocked else 0.6 * max(0.0, n @ L / np.linalg.norm(L)))

    # The lower mirror in shadow at the first and the third hit (a reflected one), the upper one lit.
    assert local(0, True) == local(2, True) == 0.2 and local(1, True) > 0.4 and local(3, True) > 0.4
    for depth in (1, 2, 3):
        for on in (True, False):
            opts = ShadeOptions(shadows=shadows.Shadows(tris)) if on else ShadeOptions()
            res = render(objects, cam, m, [light], opts,
                         RenderSettings("PHONG", "ANGLE", visibility=visibility, reflection_depth=depth))
            want = sum(kr ** k * local(k, on) for k in range(depth + 1))
            assert res.rgba[4, 4, 0] == pytest.approx(want, rel=1e-5), (depth, on)
