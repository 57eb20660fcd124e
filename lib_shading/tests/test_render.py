"""The screen renderer (lib_shading.render) against analytic truth.

Truth is computed per pixel by casting the camera ray through the pixel
centre onto the exact (planar) surface and evaluating the model there in
float64, independently of the rasterizer.
"""

import math

import numpy as np
import pytest

from lib_shading.camera import Camera
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material
from lib_shading.render import RenderSettings, SceneObject, clip_near, edge_mask, render
from test_camera import look


def quad(corners, normal=None, matrix_world=None):
    m = Mesh.from_faces(np.asarray(corners, float), [[0, 1, 2, 3]],
                        matrix_world=np.eye(4) if matrix_world is None else matrix_world)
    if normal is not None:
        m.corner_normals = np.tile(normal, (4, 1)).astype(float)
    else:
        n = np.cross(m.positions[1] - m.positions[0], m.positions[2] - m.positions[0])
        m.corner_normals = np.tile(n / np.linalg.norm(n), (4, 1))
    return m


def cube(half=1.0):
    p = np.array([[x, y, z] for x in (-half, half) for y in (-half, half) for z in (-half, half)], float)
    faces = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    m = Mesh.from_faces(p, faces)
    # Orient outward and give flat corner normals.
    fixed = []
    for f in faces:
        q = p[f]
        n = np.cross(q[1] - q[0], q[2] - q[0])
        fixed.append(f if np.dot(n, q.mean(0)) > 0 else f[::-1])
    m = Mesh.from_faces(p, fixed)
    cn = []
    for f in fixed:
        q = p[f]
        n = np.cross(q[1] - q[0], q[2] - q[0])
        cn += [n / np.linalg.norm(n)] * 4
    m.corner_normals = np.array(cn)
    return m


DIFFUSE = Material(ka=0.0, kd=1.0, ks=0.0)


def lambert_truth(cam, plane_point, plane_normal, light_pos, mask_fn=None):
    """Kd * max(0, N.L) at the ray-plane hit of every pixel centre; NaN where no hit."""
    H, W = cam.height, cam.width
    jj, ii = np.mgrid[0:H, 0:W]
    o, d = cam.pixel_ray((ii + 0.5).ravel(), (jj + 0.5).ravel())
    n = np.asarray(plane_normal, float)
    t = ((np.asarray(plane_point) - o) @ n) / (d @ n)
    p = o + t[:, None] * d
    L = np.asarray(light_pos) - p
    L /= np.linalg.norm(L, axis=1, keepdims=True)
    val = np.maximum(L @ n, 0.0)
    return val.reshape(H, W), p.reshape(H, W, 3)


def grazing_scene():
    # A long floor seen at a grazing angle, lit by a point light near the floor.
    floor = quad([[-2, 0, 0], [2, 0, 0], [2, 40, 0], [-2, 40, 0]], normal=(0, 0, 1))
    cam = Camera(matrix_world=look((0, -1, 0.6), (0, 6, 0)), width=64, height=48, lens=30)
    light = Light("POINT", position=(0.3, 2.0, 0.4))
    return floor, cam, light


def test_perspective_correct_matches_truth_and_affine_does_not():
    floor, cam, light = grazing_scene()
    truth, _ = lambert_truth(cam, (0, 0, 0), (0, 0, 1), light.position)
    errs = {}
    for interp in ("PERSPECTIVE", "AFFINE"):
        res = render([SceneObject(floor)], cam, DIFFUSE, [light], settings=RenderSettings("PHONG", interpolation=interp))
        full = res.rgba[..., 3] == 1.0
        assert full.sum() > 1000
        errs[interp] = np.abs(res.rgba[..., 0] - truth)[full].max()
    print("grazing plane, max error: perspective-correct %.2e, affine %.3f" % (errs["PERSPECTIVE"], errs["AFFINE"]))
    assert errs["PERSPECTIVE"] < 1e-3
    assert errs["AFFINE"] > 0.05


def test_depth_buffer_nearest_wins_in_any_order_and_objects_occlude():
    cam = Camera(matrix_world=look((0, 0, 10), (0, 0, 0), up=(0, 1, 0)), width=40, height=40, lens=50)
    near = quad([[-1, -1, 1], [1, -1, 1], [1, 1, 1], [-1, 1, 1]])
    far = quad([[-3, -3, 0], [3, -3, 0], [3, 3, 0], [-3, 3, 0]])
    mat_near = Material(ka=1.0, kd=0.0, ks=0.0, base_color=(1, 0, 0))
    for order in ((near, far), (far, near)):
        res = render([SceneObject(m) for m in order], cam, mat_near, [], settings=RenderSettings("FLAT"))
        assert res.interior_object[20, 20] and res.rgba[20, 20, 3] == 1
    # Colour by depth through a point light at the camera: the near square is brighter.
    light = Light("POINT", position=(0, 0, 10))
    opts = __import__("lib_shading.lighting", fromlist=["ShadeOptions"]).ShadeOptions(attenuation="INVERSE_SQUARE")
    for order in ((near, far), (far, near)):
        res = render([SceneObject(m) for m in order], cam, DIFFUSE, [light], opts, RenderSettings("FLAT"))
        assert res.rgba[20, 20, 0] == pytest.approx(1 / 81, rel=1e-4)     # near square at distance 9
        assert res.rgba[5, 20, 0] == pytest.approx(1 / 100, rel=0.05)     # far square around it


def test_shared_edges_cover_each_sample_once_and_supersampled_alpha_is_area():
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), kind="ORTHO", ortho_scale=8.0,
                 width=32, height=32)
    # A quad whose diagonal runs through sample centres; 2 x 2 samples per pixel.
    sq = quad([[-2, -2, 0], [2, -2, 0], [2, 2, 0], [-2, 2, 0]])
    for s in (1, 2, 3):
        res = render([SceneObject(sq)], cam, DIFFUSE, [], settings=RenderSettings("FLAT", supersample=s))
        assert res.samples == (16 * s) ** 2            # 4 units = 16 px wide, no double cover on the diagonal
        assert res.rgba[..., 3].sum() == pytest.approx(16 * 16)
    # A disc-like octagon at s = 4: coverage equals its area in pixels within sampling error.
    ang = np.linspace(0, 2 * np.pi, 9)[:-1] + 0.1
    octa = Mesh.from_faces(np.c_[2.3 * np.cos(ang), 2.3 * np.sin(ang), np.zeros(8)], [list(range(8))])
    octa.corner_normals = np.tile([0, 0, 1.0], (8, 1))
    area_px = 0.5 * 8 * 2.3 ** 2 * math.sin(2 * math.pi / 8) * 16
    res = render([SceneObject(octa)], cam, DIFFUSE, [], settings=RenderSettings("FLAT", supersample=4))
    assert res.rgba[..., 3].sum() == pytest.approx(area_px, rel=0.01)


def test_gouraud_and_flat_on_a_plane():
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), width=24, height=24)
    sq = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    light = Light("POINT", position=(0, 0, 2))
    flat = render([SceneObject(sq)], cam, DIFFUSE, [light], settings=RenderSettings("FLAT"))
    full = flat.rgba[..., 3] == 1
    np.testing.assert_allclose(flat.rgba[..., 0][full], 1.0, atol=1e-6)    # centre value, L = N there
    g = render([SceneObject(sq)], cam, DIFFUSE, [light], settings=RenderSettings("GOURAUD"))
    corner = 2 / math.sqrt(2 ** 2 + 2)                                       # N.L at a corner
    assert g.rgba[..., 0][full].min() >= corner - 1e-6
    assert g.rgba[..., 0][full].max() <= corner + 1e-6                      # linear between equal corners


def test_back_faces_are_shaded_flipped_or_culled():
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), width=16, height=16)
    # Normal points away from the camera (-Z): a back face.
    sq = quad([[-1, -1, 0], [-1, 1, 0], [1, 1, 0], [1, -1, 0]])
    assert sq.corner_normals[0, 2] == -1
    light = Light("POINT", position=(0, 0, 5))
    res = render([SceneObject(sq)], cam, DIFFUSE, [light], settings=RenderSettings("PHONG"))
    assert res.rgba[8, 8, 0] == pytest.approx(1.0, abs=1e-3)               # lit as if facing the camera
    culled = render([SceneObject(sq, cull_backfaces=True)], cam, DIFFUSE, [light])
    assert culled.rgba.max() == 0.0


def test_triangles_crossing_the_near_plane_are_clipped_not_lost():
    """A floor running from behind the camera to far in front: the part in
    front of clip start is drawn exactly (against the ray-plane truth); no NaN."""
    floor = quad([[-5, -20, 0], [5, -20, 0], [5, 20, 0], [-5, 20, 0]], normal=(0, 0, 1))
    cam = Camera(matrix_world=look((0, 0, 0.5), (0, 4, 0)), width=48, height=48, lens=18, clip_start=0.5)
    light = Light("POINT", position=(0.0, 1.0, 0.3))
    src, w = clip_near(cam.to_camera(floor.positions[floor.corner_verts[floor.tri_corners]].reshape(-1, 3))
                       .reshape(-1, 3, 3), cam.clip_start)
    assert len(src) > floor.n_triangles                                      # some triangles became two
    res = render([SceneObject(floor)], cam, DIFFUSE, [light])
    assert np.isfinite(res.rgba).all()
    truth, p = lambert_truth(cam, (0, 0, 0), (0, 0, 1), light.position)
    full = res.rgba[..., 3] == 1
    assert full.sum() > 400
    assert np.abs(res.rgba[..., 0] - truth)[full].max() < 1e-3


def test_camera_inside_a_cube_sees_its_back_faces_everywhere():
    """The camera at the cube's centre: every pixel shows an inside (back-facing)
    wall, shaded with the flipped normal; full coverage, no NaN."""
    c = cube(2.0)
    cam = Camera(matrix_world=look((0, 0, 0), (0, 1, 0)), width=32, height=24, lens=20, clip_start=0.1)
    light = Light("POINT", position=(0, 0, 0))
    res = render([SceneObject(c)], cam, DIFFUSE, [light], settings=RenderSettings("PHONG"))
    assert np.isfinite(res.rgba).all()
    assert (res.rgba[..., 3] == 1).all()
    assert res.rgba[..., 0].min() > 0.3           # lit from the centre: flipped normals face the light


def test_object_behind_the_camera_draws_nothing():
    c = cube(1.0)
    c.matrix_world = np.eye(4)
    c.matrix_world[:3, 3] = (0, -10, 0)
    cam = Camera(matrix_world=look((0, 0, 0), (0, 1, 0)), width=20, height=20)
    res = render([SceneObject(c)], cam, DIFFUSE, [Light("SUN")])
    assert res.rgba.max() == 0 and res.pixels == 0 and res.triangles == 0


def test_orthographic_camera_matches_the_analytic_plane():
    """Orthographic view of a tilted plane: V is the camera's +Z everywhere;
    Phong specular from a sun, checked against the formula at each ray hit."""
    n = np.array([0.0, -0.5, 1.0]) / math.sqrt(1.25)
    u = np.array([1.0, 0, 0])
    v = np.cross(n, u)
    pts = [(-2 * u - 2 * v), (2 * u - 2 * v), (2 * u + 2 * v), (-2 * u + 2 * v)]
    plane = quad(pts, normal=n)
    cam = Camera(matrix_world=look((0, -6, 6), (0, 0, 0)), kind="ORTHO", ortho_scale=3.0, width=30, height=30)
    sun = Light("SUN", axis=(0.2, 0.6, -1.0))
    mat = Material(ka=0.0, kd=0.5, ks=0.5, shininess=10.0)
    res = render([SceneObject(plane)], cam, mat, [sun])
    Ldir = -sun.axis
    V = cam.rotation[:, 2]
    ndl = max(n @ Ldir, 0)
    R = 2 * ndl * n - Ldir
    want = 0.5 * ndl + 0.5 * max(R @ V, 0) ** 10
    full = res.rgba[..., 3] == 1
    assert full.all()
    np.testing.assert_allclose(res.rgba[..., 0][full], want, atol=2e-6)


def test_one_by_one_render():
    """A 1 x 1 image: the single pixel's centre ray hits the sphere-like cube face."""
    c = cube(1.0)
    cam = Camera(matrix_world=look((0, -5, 0), (0, 0, 0)), width=1, height=1)
    for s in (1, 3):
        res = render([SceneObject(c)], cam, DIFFUSE, [Light("POINT", position=(0, -5, 0))],
                     settings=RenderSettings("GOURAUD", supersample=s))
        assert res.rgba.shape == (1, 1, 4) and np.isfinite(res.rgba).all()
        assert res.rgba[0, 0, 3] == 1.0
        # Gouraud: every corner of the face has N.L = 4 / sqrt(18) for a light at the camera.
        assert res.rgba[0, 0, 0] == pytest.approx(4 / math.sqrt(18), abs=1e-5)


def test_edge_mask_marks_silhouettes_not_smooth_interiors():
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), width=40, height=40)
    sq = quad([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]])
    mask = edge_mask([SceneObject(sq)], cam, "PHONG")
    assert not mask[20, 20] and mask[20, :].any()
    # FLAT: the diagonal of the quad is inside one face, not a crease.
    assert not edge_mask([SceneObject(sq)], cam, "FLAT")[20, 20]


def test_far_outside_triangles_are_clipped_to_the_guard_band_and_stay_exact():
    """A floor reaching 1e7 units to every side, seen from 0.5 above it: after
    the near-plane clip its vertices land beyond 2**28 px, where the exact
    rasterizer cannot take them; the guard band brings them in. Every pixel
    sees the floor (full coverage, each sample once) and the shading matches
    the ray-plane truth."""
    from lib_shading import raster
    from lib_shading.render import clip_frame

    big = 1e7
    floor = quad([[-big, -big, 0], [big, -big, 0], [big, big, 0], [-big, big, 0]], normal=(0, 0, 1))
    cam = Camera(matrix_world=look((0, 0, 0.5), (0, 0.5, 0)), width=48, height=40, lens=18, clip_start=0.1)
    light = Light("POINT", position=(0.2, 1.0, 0.4))
    cam_tris = cam.to_camera(floor.positions[floor.corner_verts[floor.tri_corners]].reshape(-1, 3)).reshape(-1, 3, 3)
    src, w = clip_near(cam_tris, cam.clip_start)
    near_only = cam.project_camera(np.einsum("mkj,mjc->mkc", w, cam_tris[src]).reshape(-1, 3))[:, :2]
    with pytest.raises(ValueError):
        raster.subpixel_bits(near_only.reshape(-1, 3, 2), cam.width, cam.height)
    src, w = clip_frame(cam_tris, cam)
    framed = cam.project_camera(np.einsum("mkj,mjc->mkc", w, cam_tris[src]).reshape(-1, 3))[:, :2]
    assert np.abs(framed).max() <= 3 * max(cam.width, cam.height)
    for s in (1, 2):
        res = render([SceneObject(floor)], cam, DIFFUSE, [light], settings=RenderSettings("PHONG", supersample=s))
        assert res.samples == cam.width * cam.height * s * s
        assert (res.rgba[..., 3] == 1).all()
    truth, _ = lambert_truth(cam, (0, 0, 0), (0, 0, 1), light.position)
    res = render([SceneObject(floor)], cam, DIFFUSE, [light])
    assert np.abs(res.rgba[..., 0] - truth).max() < 1e-3


def test_a_huge_triangle_covers_exactly_the_samples_inside_it():
    """Orthographic, a triangle with vertices 1e9 units (4e9 px) away whose
    one edge crosses the frame: coverage equals the analytic point-in-triangle
    test of every pixel centre (float64, in the plane's own coordinates)."""
    A, B, C = np.array([-1e9, -2.9e8]), np.array([1e9, 2.9e8 + 1.234]), np.array([0.3e9, 1e9])
    tri = Mesh.from_faces(np.array([[*A, 0], [*B, 0], [*C, 0]]), [[0, 1, 2]])
    tri.corner_normals = np.tile([0, 0, 1.0], (3, 1))
    cam = Camera(matrix_world=look((0, 0, 5), (0, 0, 0), up=(0, 1, 0)), kind="ORTHO", ortho_scale=8.0,
                 width=32, height=32)
    res = render([SceneObject(tri)], cam, DIFFUSE, [], settings=RenderSettings("FLAT"))
    jj, ii = np.mgrid[0:32, 0:32]
    o, _ = cam.pixel_ray((ii + 0.5).ravel(), (jj + 0.5).ravel())
    p = o[:, :2]

    def side(a, b):
        return (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])

    sides = np.stack([side(A, B), side(B, C), side(C, A)])
    inside = np.all(sides > 0, axis=0).reshape(32, 32)
    # The edge A-B crosses the frame, and no pixel centre lies near it.
    dist_px = np.abs(sides[0]) / np.linalg.norm(B - A) * 4.0
    assert 0 < inside.sum() < 32 * 32 and dist_px.min() > 1e-3
    np.testing.assert_array_equal(res.rgba[..., 3] == 1, inside)
    assert res.samples == inside.sum()


def test_relighting_the_kept_samples_is_a_new_render():
    """keep=True: the visible surface samples, shaded again under other
    lights and materials, give the image that a new render gives."""
    floor, cam, light = grazing_scene()
    c = cube(0.5)
    c.matrix_world = np.eye(4)
    c.matrix_world[:3, 3] = (0.3, 3.0, 0.5)
    objs = [SceneObject(floor), SceneObject(c)]
    other = [Light("POINT", position=(-0.5, 3.0, 1.0)), Light("SUN", axis=(0.3, 0.2, -1.0))]
    shiny = Material(ka=0.2, kd=0.5, ks=0.4, shininess=20.0, base_color=(0.9, 0.6, 0.3))
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        settings = RenderSettings(mode, supersample=2)
        first = render(objs, cam, DIFFUSE, [light], settings=settings, keep=True)
        assert first.surface.n_samples == first.samples
        again = first.surface.relight(shiny, other, cam.viewer())
        fresh = render(objs, cam, shiny, other, settings=settings)
        np.testing.assert_allclose(again, fresh.rgba, rtol=0, atol=1e-6)
        assert np.abs(again - first.rgba).max() > 0.05
