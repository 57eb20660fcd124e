"""Ray-traced shadows through the one lighting kernel (vis_l of spec 1, 11):
the exact shadow of a sphere in a PHONG bake, no change where nothing is
blocked, the skipped pairs, area lights, suns and point lights."""

import numpy as np
import pytest

from lib_shading import bake, shadows
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material, ShadeOptions, shade_points
from lib_shading.tests.test_trace import uv_sphere

MAT = Material(ka=0.2, kd=0.7, ks=0.0, base_color=(0.8, 0.6, 0.4))


def plane_mesh(half=2.0, z=0.0):
    """One quad [-half, half]^2 at height z, normal +Z, UV = the square mapped to [0, 1]^2."""
    pos = np.array([[-half, -half, z], [half, -half, z], [half, half, z], [-half, half, z]], float)
    uv = (pos[:, :2] + half) / (2 * half)
    return Mesh(pos, np.arange(4), np.array([0]), np.array([4]), uv=uv,
                corner_normals=np.tile([0.0, 0.0, 1.0], (4, 1)))


def test_phong_bake_shadow_of_a_sphere_is_exact():
    """Texels farther than one texel from the exact shadow edge are the
    ambient term alone inside the sphere's shadow and the full model outside."""
    c, r = np.array([0.2, -0.1, 0.9]), 0.45
    light = Light("POINT", position=(0.6, 0.3, 2.8))
    n, half = 128, 2.0
    sh = shadows.Shadows(np.concatenate([uv_sphere(c, r, 192, 96), plane_mesh(3.0).positions[[[0, 1, 2], [0, 2, 3]]]]))
    opts = ShadeOptions(shadows=sh)
    img = bake.bake_texture(plane_mesh(half), "PHONG", MAT, [light], None, options=opts, resolution=n, margin=0,
                            threads=2).image
    lit_img = bake.bake_texture(plane_mesh(half), "PHONG", MAT, [light], None, resolution=n, margin=0).image
    h = 2 * half / n
    g = (np.arange(n) + 0.5) * h - half
    X, Y = np.meshgrid(g, g, indexing="xy")             # image rows are v (y), columns u (x)

    def inside(px, py):
        p = np.stack([px, py, np.zeros_like(px)], -1).reshape(-1, 3)
        d = light.position - p
        L = np.linalg.norm(d, axis=1)
        d /= L[:, None]
        s = ((c - p) * d).sum(1)
        return ((((c - p) ** 2).sum(1) - s * s < r * r) & (s > 0) & (s < L)).reshape(px.shape)

    shadow = inside(X, Y)
    settled = np.ones_like(shadow)
    for a in np.linspace(0, 2 * np.pi, 16, endpoint=False):
        settled &= inside(X + h * np.cos(a), Y + h * np.sin(a)) == shadow
    ambient = MAT.ka * np.array(MAT.base_color)
    assert (settled & shadow).sum() > 300 and (settled & ~shadow).sum() > 5000
    np.testing.assert_allclose(img[settled & shadow][:, :3], np.broadcast_to(ambient, ((settled & shadow).sum(), 3)),
                               rtol=1e-6)
    np.testing.assert_array_equal(img[settled & ~shadow], lit_img[settled & ~shadow])
    c = sh.counts()
    assert c["traced"] == n * n and c["skipped"] == 0


@pytest.mark.parametrize("mode", ["FLAT", "GOURAUD", "PHONG"])
def test_nothing_blocked_gives_the_unshadowed_image(mode):
    """A plane under a point light and a sun with shadows on: the same image as
    shadows Off (every ray traced, none blocked); and an empty occluder set
    traces none and gives the same bits."""
    lights = [Light("POINT", position=(0.3, 0.2, 2.0)), Light("SUN", axis=(0.2, 0.1, -1.0))]
    mesh = plane_mesh()
    off = bake.bake_texture(mesh, mode, MAT, lights, None, resolution=64, margin=0).image
    sh = shadows.Shadows(mesh.positions[[[0, 1, 2], [0, 2, 3]]])
    on = bake.bake_texture(plane_mesh(), mode, MAT, lights, None, options=ShadeOptions(shadows=sh), resolution=64,
                           margin=0).image
    np.testing.assert_allclose(on, off, rtol=1e-6, atol=0)
    assert sh.counts()["traced"] > 0
    empty = shadows.Shadows(np.zeros((0, 3, 3)))
    none = bake.bake_texture(plane_mesh(), mode, MAT, lights, None, options=ShadeOptions(shadows=empty),
                             resolution=64, margin=0).image
    np.testing.assert_array_equal(none, off)
    assert empty.counts()["traced"] == 0


def test_pairs_with_no_contribution_trace_nothing():
    """A sphere lit by a point light: only points with N.L > 0 trace; a spot
    traces only inside its cone; a light of zero intensity traces nothing."""
    floor = np.array([[[-9, -9, -5.0], [9, -9, -5.0], [9, 9, -5.0]]])
    tri = np.concatenate([uv_sphere(np.zeros(3), 1.0, 32, 16), floor])     # not one convex mesh alone
    sh = shadows.Shadows(tri)
    rng = np.random.default_rng(0)
    nrm = rng.normal(size=(5000, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    pts = nrm * 1.0
    light = Light("POINT", position=(0.0, 0.0, 5.0))
    shade_points(pts, nrm, None, MAT, [light], None, ShadeOptions(shadows=sh))
    facing = ((light.position - pts) * nrm).sum(1) > 0
    c = sh.counts()
    assert c["traced"] == facing.sum() and c["skipped"] == (~facing).sum()
    sh2 = shadows.Shadows(tri)
    spot = Light("SPOT", position=(0.0, 0.0, 5.0), axis=(0, 0, -1), spot_size=np.radians(10))
    dark = Light("POINT", position=(0.0, 0.0, 5.0), color=(0, 0, 0))
    shade_points(pts, nrm, None, MAT, [spot, dark], None, ShadeOptions(shadows=sh2))
    to = pts - spot.position
    cone = (to / np.linalg.norm(to, axis=1, keepdims=True))[:, 2] < -np.cos(np.radians(5))
    assert sh2.counts()["traced"] == (facing & cone).sum()


def test_area_light_visibility_is_the_unoccluded_fraction():
    """A square area light half hidden, as seen from below its centre, by a
    half-plane half-way up: vis is exactly 1/2; the sample points lie in the
    light's shape and are the same every time."""
    for shape in shadows.AREA_SHAPES:
        p = shadows.area_points(shape, 16)
        np.testing.assert_array_equal(p, shadows.area_points(shape, 16))
        assert (np.abs(p) <= 1).all()
        if shape in ("DISK", "ELLIPSE"):
            assert (np.hypot(p[:, 0], p[:, 1]) <= 1 + 1e-12).all()
    blocker = np.array([[[-9, -9, 1.0], [0, -9, 1.0], [0, 9, 1.0]], [[-9, -9, 1.0], [0, 9, 1.0], [-9, 9, 1.0]]])
    sh = shadows.Shadows(blocker, area_samples=16)
    for shape in ("SQUARE", "DISK"):
        light = Light("AREA", position=(0, 0, 2.0), axis=(0, 0, -1), shape=shape, half_u=(0.5, 0, 0),
                      half_v=(0, 0.5, 0))
        P = np.zeros((3, 1), np.float32)
        N = np.array([[0], [0], [1]], np.float32)
        vis = sh.visibility(light, P, N, np.ones(1, np.float32), None, np.zeros(3), np.float32)
        assert vis[0] == 0.5
    # Moved aside: the whole light is visible, or hidden.
    vis = sh.visibility(light, np.array([[3.0], [0], [0]], np.float32), N, np.ones(1, np.float32), None,
                        np.zeros(3), np.float32)
    assert vis[0] == 1.0


def test_sun_traces_to_infinity_and_point_lights_to_the_light():
    """An occluder above a point light blocks the sun but not the point light below it."""
    roof = np.array([[[-9, -9, 5.0], [9, -9, 5.0], [9, 9, 5.0]], [[-9, -9, 5.0], [9, 9, 5.0], [-9, 9, 5.0]]])
    sh = shadows.Shadows(roof)
    P = np.zeros((3, 4), np.float32)
    N = np.tile(np.array([[0], [0], [1]], np.float32), 4)
    one = np.ones(4, np.float32)
    sun = Light("SUN", axis=(0.1, 0, -1))
    point = Light("POINT", position=(0, 0, 4.0))
    assert sh.visibility(sun, P, N, one, None, np.zeros(3), np.float32).tolist() == [0, 0, 0, 0]
    assert sh.visibility(point, P, N, one, None, np.zeros(3), np.float32).tolist() == [1, 1, 1, 1]
    # The same points far from the origin of the kernel (shifted in float64).
    far = np.array([1000.0, 0, 0])
    Pf = np.zeros((3, 4), np.float32)
    roof_far = shadows.Shadows(roof + far)
    assert roof_far.visibility(sun, Pf, N, one, None, far, np.float32).tolist() == [0, 0, 0, 0]
    with pytest.raises(ValueError):
        shadows.Shadows(roof, area_samples=0)


def test_kept_visibility_traces_only_what_changed():
    """With keep=True: the same points and light trace nothing the second
    time (a colour or intensity change included); a moved light traces
    again, and the result equals a shade from scratch."""
    c, r = np.array([0.2, -0.1, 0.9]), 0.45
    occluders = np.concatenate([uv_sphere(c, r, 48, 24), plane_mesh(3.0).positions[[[0, 1, 2], [0, 2, 3]]]])
    light = Light("POINT", position=(0.6, 0.3, 2.8))
    kept = shadows.Shadows(occluders, keep=True)
    buf = bake.bake_texture(plane_mesh(), "PHONG", MAT, [light], None, options=ShadeOptions(shadows=kept),
                            resolution=64, margin=0, keep=True)
    first = kept.counts()["traced"]
    assert first == 64 * 64 and kept.kept_bytes > 0
    # The first relight shades the kept samples in texel order (other chunks
    # than the bake's): it traces once more; from then on they are kept.
    buf.surface.relight(MAT, [light], None, ShadeOptions(shadows=kept))
    kept.reset_counts()
    brighter = Light("POINT", position=(0.6, 0.3, 2.8), color=(2.0, 1.5, 1.0))
    relit = buf.surface.relight(MAT, [brighter], None, ShadeOptions(shadows=kept))
    assert kept.counts()["traced"] == 0 and kept.counts()["reused"] == first
    fresh = bake.bake_texture(plane_mesh(), "PHONG", MAT, [brighter], None,
                              options=ShadeOptions(shadows=shadows.Shadows(occluders)), resolution=64, margin=0)
    covered = fresh.image[..., 3] > 0
    np.testing.assert_allclose(relit[covered], fresh.image[covered], rtol=2e-6)
    kept.reset_counts()
    moved = Light("POINT", position=(-0.5, 0.3, 2.8))
    relit = buf.surface.relight(MAT, [brighter, moved], None, ShadeOptions(shadows=kept))
    assert kept.counts()["traced"] == 64 * 64 and kept.counts()["reused"] == 64 * 64
    fresh = bake.bake_texture(plane_mesh(), "PHONG", MAT, [brighter, moved], None,
                              options=ShadeOptions(shadows=shadows.Shadows(occluders)), resolution=64, margin=0)
    np.testing.assert_allclose(relit[covered], fresh.image[covered], rtol=2e-6)


def test_a_closed_convex_mesh_alone_traces_no_ray():
    from lib_shading.tests.test_trace import box

    from lib_shading.tests.conftest import make_icosphere

    ico = make_icosphere(3)
    sphere = ico.positions[ico.corner_verts[ico.tri_corners]]          # shared vertices, as in Blender
    cube, _ = box(np.array([-1.0, -1, -1]), np.array([1.0, 1, 1]))
    assert shadows.closed_convex(sphere) and shadows.closed_convex(cube)
    assert not shadows.closed_convex(sphere[: len(sphere) // 2])                 # open
    assert not shadows.closed_convex(np.concatenate([sphere, sphere + [3.0, 0, 0]]))   # two
    dent = sphere.copy()
    top = sphere.reshape(-1, 3)[np.argmax(sphere.reshape(-1, 3)[:, 2])]
    dent[(dent == top).all(-1)] = top * 0.5                                      # a vertex pushed in
    assert not shadows.closed_convex(dent)
    sh = shadows.Shadows(sphere)
    rng = np.random.default_rng(0)
    nrm = rng.normal(size=(3000, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    light = Light("POINT", position=(0.0, 0.0, 5.0))
    alone = shade_points(nrm, nrm, None, MAT, [light], None, ShadeOptions(shadows=sh))
    assert sh.counts() == {"traced": 0, "skipped": 3000}
    np.testing.assert_array_equal(alone, shade_points(nrm, nrm, None, MAT, [light], None))
