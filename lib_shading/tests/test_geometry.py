"""Face geometry: the lecture's cross-product normal, Newell's n-gon normal,
degenerate faces and face centres (spec 4, 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import make_cube, rotation
from lib_shading.geometry import INDEX, Mesh, corner_faces, face_geometry, fan_triangulation, triangle_cross

# Tolerances, named once.
TOL_EXACT = 1e-12   # relative, float64 arithmetic on small integers / unit-size data
TOL_NORMAL = 1e-12  # absolute, unit normals of well-shaped faces


def lecture_normal(p1, p2, p3):
    """The lecture's formula, component by component, with scalars."""
    (x1, y1, z1), (x2, y2, z2), (x3, y3, z3) = p1, p2, p3
    xn = (y2 - y1) * (z3 - z1) - (z2 - z1) * (y3 - y1)
    yn = (z2 - z1) * (x3 - x1) - (x2 - x1) * (z3 - z1)
    zn = (x2 - x1) * (y3 - y1) - (y2 - y1) * (x3 - x1)
    return (xn, yn, zn)


def newell(points):
    """Newell's vector of a polygon: length = 2 * area, direction = normal."""
    nx = ny = nz = 0.0
    k = len(points)
    for i in range(k):
        (xi, yi, zi), (xj, yj, zj) = points[i], points[(i + 1) % k]
        nx += (yi - yj) * (zi + zj)
        ny += (zi - zj) * (xi + xj)
        nz += (xi - xj) * (yi + yj)
    return np.array([nx, ny, nz])


KNOWN_TRIANGLES = [
    # (p1, p2, p3, expected cross product worked out by hand)
    ((0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)),
    ((0, 0, 0), (0, 1, 0), (1, 0, 0), (0, 0, -1)),
    ((0, 0, 0), (0, 1, 0), (0, 0, 1), (1, 0, 0)),
    ((0, 0, 0), (0, 0, 1), (1, 0, 0), (0, 1, 0)),
    ((2, 0, 0), (0, 3, 0), (0, 0, 4), (12, 8, 6)),
    ((1, 2, 3), (4, 6, 8), (2, 5, 1), (-23, 11, 5)),
    ((1, 1, 1), (3, 1, 1), (1, 1, 5), (0, -8, 0)),
]


@pytest.mark.parametrize("p1,p2,p3,expected", KNOWN_TRIANGLES)
def test_triangle_cross_on_known_triangles(p1, p2, p3, expected):
    got = triangle_cross(np.array([p1]), np.array([p2]), np.array([p3]))
    assert got.shape == (1, 3) and got.dtype == np.float64
    np.testing.assert_array_equal(got[0], expected)
    np.testing.assert_array_equal(got[0], lecture_normal(p1, p2, p3))


def test_triangle_cross_matches_the_lecture_formula_on_random_triangles():
    rng = np.random.default_rng(3)
    p = rng.uniform(-10, 10, (200, 3, 3))
    got = triangle_cross(p[:, 0], p[:, 1], p[:, 2])
    expected = np.array([lecture_normal(*tri) for tri in p])
    np.testing.assert_allclose(got, expected, rtol=TOL_EXACT, atol=TOL_EXACT * 100)
    # Length = 2 * area (Heron), and perpendicular to both edges.
    a = np.linalg.norm(p[:, 1] - p[:, 0], axis=1)
    b = np.linalg.norm(p[:, 2] - p[:, 1], axis=1)
    c = np.linalg.norm(p[:, 0] - p[:, 2], axis=1)
    s = (a + b + c) / 2
    heron = np.sqrt(np.maximum(s * (s - a) * (s - b) * (s - c), 0))
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 2 * heron, rtol=1e-7)
    for e in (p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]):
        np.testing.assert_allclose(np.einsum("ij,ij->i", got, e), 0.0, atol=1e-9)


def test_triangle_face_normal_is_the_unit_cross_product():
    for p1, p2, p3, expected in KNOWN_TRIANGLES:
        mesh = Mesh.from_faces([p1, p2, p3], [[0, 1, 2]])
        fg = face_geometry(mesh.positions, mesh)
        e = np.array(expected, dtype=np.float64)
        assert fg.valid[0]
        np.testing.assert_allclose(fg.normals[0], e / np.linalg.norm(e), atol=TOL_NORMAL)
        np.testing.assert_allclose(fg.area_vectors[0], e, rtol=TOL_EXACT)


def _regular_polygon(k, radius=1.0, R=None, offset=(0.0, 0.0, 0.0)):
    pts = np.array([[radius * math.cos(2 * math.pi * i / k), radius * math.sin(2 * math.pi * i / k), 0.0]
                    for i in range(k)])
    if R is not None:
        pts = pts @ R.T
    return pts + np.asarray(offset)


NGONS = {
    "pentagon": _regular_polygon(5),
    "tilted hexagon": _regular_polygon(6, 2.0, rotation((1, 2, 3), 0.9), (5, -3, 2)),
    "concave L": np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], float),
    "non-planar quad": np.array([[0, 0, 0], [1, 0, 0.3], [1, 1, 0], [0, 1, 0.4]], float),
    "far-away 12-gon": _regular_polygon(12, 0.5, rotation((0, 1, 0), 0.4), (1e5, 2e5, -3e5)),
    "star (self-overlapping)": _regular_polygon(5)[[0, 2, 4, 1, 3]],
}


@pytest.mark.parametrize("name", list(NGONS))
def test_ngon_normal_equals_newells_vector(name):
    pts = NGONS[name]
    mesh = Mesh.from_faces(pts, [list(range(len(pts)))])
    fg = face_geometry(mesh.positions, mesh)
    # Newell's vector relative to the first vertex (same vector, better conditioned).
    nv = newell(pts - pts[0])
    np.testing.assert_allclose(fg.area_vectors[0], nv, rtol=1e-9, atol=1e-9 * np.abs(nv).max())
    assert fg.valid[0]
    np.testing.assert_allclose(fg.normals[0], nv / np.linalg.norm(nv), atol=1e-9)


def test_ngon_areas_are_known():
    fg = face_geometry(NGONS["concave L"], Mesh.from_faces(NGONS["concave L"], [list(range(6))]))
    np.testing.assert_allclose(fg.area_vectors[0], [0, 0, 2 * 3.0], rtol=TOL_EXACT)  # area 3
    k = 7
    pts = _regular_polygon(k, 1.5, rotation((1, 1, 0), 1.1))
    fg = face_geometry(pts, Mesh.from_faces(pts, [list(range(k))]))
    area = 0.5 * k * 1.5**2 * math.sin(2 * math.pi / k)
    np.testing.assert_allclose(np.linalg.norm(fg.area_vectors[0]), 2 * area, rtol=1e-12)


def test_cube_face_normals_point_outward_along_the_axes():
    mesh = make_cube(half=0.5, center=(3, -2, 1))
    fg = face_geometry(mesh.positions, mesh)
    assert fg.valid.all()
    expected = (fg.centers - np.array([3.0, -2.0, 1.0])) / 0.5
    np.testing.assert_allclose(fg.normals, expected, atol=TOL_NORMAL)
    np.testing.assert_allclose(np.linalg.norm(fg.area_vectors, axis=1), 2 * 1.0, rtol=TOL_EXACT)


def test_face_centres_are_the_mean_of_the_vertex_positions():
    # A lopsided quad: the vertex mean differs from the area centroid.
    pts = np.array([[0, 0, 0], [4, 0, 0], [4, 1, 0], [0, 3, 0]], float)
    mesh = Mesh.from_faces(pts, [[0, 1, 2, 3], [0, 1, 2]])
    fg = face_geometry(pts, mesh)
    np.testing.assert_allclose(fg.centers[0], [2.0, 1.0, 0.0], atol=TOL_NORMAL)
    np.testing.assert_allclose(fg.centers[1], [8 / 3, 1 / 3, 0.0], atol=TOL_NORMAL)


DEGENERATE = {
    "zero area (one point)": ([(1, 2, 3)] * 3, [0, 1, 2]),
    "collinear": ([(0, 0, 0), (1, 1, 1), (3, 3, 3)], [0, 1, 2]),
    "collinear, far from the origin": ([(1e6, 0, 0), (1e6 + 1, 2, 0), (1e6 + 2, 4, 0)], [0, 1, 2]),
    "duplicate vertex index": ([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [0, 1, 1]),
    "duplicate positions": ([(0, 0, 0), (1, 0, 0), (1, 0, 0)], [0, 1, 2]),
    "quad folded onto an edge": ([(0, 0, 0), (1, 0, 0)], [0, 1, 0, 1]),
    "sliver below the threshold": ([(0, 0, 0), (1, 0, 0), (0.5, 1e-14, 0)], [0, 1, 2]),
    "two corners": ([(0, 0, 0), (1, 0, 0)], [0, 1]),
    "one corner": ([(0, 0, 0)], [0]),
    "no corner": ([(0, 0, 0)], []),
    "NaN vertex": ([(0, 0, 0), (1, 0, 0), (np.nan, 1, 0)], [0, 1, 2]),
    "Inf vertex": ([(0, 0, 0), (1, 0, 0), (0, np.inf, 0)], [0, 1, 2]),
    "-Inf and Inf": ([(-np.inf, 0, 0), (np.inf, 0, 0), (0, 1, 0)], [0, 1, 2]),
    "cross product overflows": ([(0, 0, 0), (1e300, 0, 0), (0, 1e300, 0)], [0, 1, 2]),
}


@pytest.mark.parametrize("name", list(DEGENERATE))
def test_degenerate_faces_are_flagged_invalid(name):
    pts, face = DEGENERATE[name]
    good = [(0, 0, 10), (1, 0, 10), (0, 1, 10)]  # a healthy triangle next to it
    pts = list(pts) + good
    k = len(pts) - 3
    mesh = Mesh.from_faces(np.array(pts, dtype=np.float64), [face, [k, k + 1, k + 2]])
    with np.errstate(all="raise"):  # no floating-point warning escapes
        fg = face_geometry(mesh.positions, mesh)
    assert not fg.valid[0], name
    assert fg.valid[1]
    for arr in (fg.normals, fg.area_vectors):
        assert np.all(np.isfinite(arr))
    np.testing.assert_array_equal(fg.normals[0], 0.0)
    np.testing.assert_allclose(fg.normals[1], [0, 0, 1], atol=TOL_NORMAL)


@pytest.mark.parametrize("scale", [1e-7, 1e-3, 1.0, 1e4, 1e8])
def test_small_and_large_healthy_faces_stay_valid(scale):
    # The threshold is relative to the squared mean edge length (spec 4).
    pts = np.array([(0, 0, 0), (1, 0, 0), (0.5, 1e-4, 0)]) * scale
    fg = face_geometry(pts, Mesh.from_faces(pts, [[0, 1, 2]]))
    assert fg.valid[0]
    np.testing.assert_allclose(fg.normals[0], [0, 0, 1], atol=TOL_NORMAL)


def test_fan_triangulation_and_corner_faces():
    tri, faces = fan_triangulation(np.array([0, 3, 7, 12]), np.array([3, 4, 5, 2]))
    np.testing.assert_array_equal(tri, [[0, 1, 2], [3, 4, 5], [3, 5, 6], [7, 8, 9], [7, 9, 10], [7, 10, 11]])
    np.testing.assert_array_equal(faces, [0, 1, 1, 2, 2, 2])
    np.testing.assert_array_equal(corner_faces(np.array([0, 3, 7, 12]), np.array([3, 4, 5, 2]), 14),
                                  [0] * 3 + [1] * 4 + [2] * 5 + [3] * 2)
    mesh = make_cube()
    assert mesh.n_triangles == 12 and mesh.n_corners == 24 and mesh.n_faces == 6 and mesh.n_vertices == 8


def test_world_positions_apply_matrix_world():
    R = rotation((1, -1, 2), 0.8)
    m = np.eye(4)
    m[:3, :3] = R @ np.diag([2.0, -1.0, 0.5])
    m[:3, 3] = (10, 20, 30)
    mesh = make_cube(matrix_world=m)
    expected = np.array([m[:3, :3] @ p + m[:3, 3] for p in mesh.positions])
    np.testing.assert_allclose(mesh.world_positions(), expected, atol=1e-12)


def _lazy_cube(calls):
    """The cube with its faces behind a loader that counts its calls."""
    cube = make_cube()

    def loader():
        calls.append(1)
        return cube.face_starts.astype(np.int32), cube.face_sizes.astype(np.int32)

    return cube, Mesh(cube.positions, cube.corner_verts, None, None, faces_loader=loader,
                      face_count=cube.n_faces, defer_triangles=True)


def test_lazy_faces_load_once_on_first_use():
    calls = []
    cube, lazy = _lazy_cube(calls)
    assert lazy.n_faces == 6 and lazy.n_triangles == 12 and not lazy.faces_loaded and calls == []
    np.testing.assert_array_equal(lazy.face_sizes, cube.face_sizes)
    np.testing.assert_array_equal(lazy.face_starts, cube.face_starts)
    assert calls == [1] and lazy.faces_loaded and lazy.face_starts.dtype == INDEX
    assert lazy.n_triangles == 12
    np.testing.assert_array_equal(lazy.corner_faces(), cube.corner_faces())
    with pytest.raises(AttributeError):
        lazy.no_such_attribute


def test_lazy_faces_are_read_only_when_the_shading_needs_them():
    from lib_shading.lighting import Light, Material
    from lib_shading.pipelines import shade_corners_indexed

    lights, material = [Light("SUN", axis=(0.0, 0.0, -1.0))], Material(ks=0.0)
    calls = []
    cube, lazy = _lazy_cube(calls)
    lazy.vertex_normals = cube.positions / math.sqrt(3.0)       # per-vertex Blender normals
    shade_corners_indexed(lazy, "GOURAUD", material, lights, None, "BLENDER")
    assert calls == []                                          # no face work on this path
    shade_corners_indexed(lazy, "FLAT", material, lights, None)
    assert calls == [1]


@pytest.mark.parametrize("normals_per", ["vertex", "corner"])
def test_float32_mesh_is_kept_as_given_and_shades_as_its_float64_copy(normals_per):
    # Blender reads positions and normals as float32. The mesh keeps them
    # (no float64 copy); everything that computes with them converts to
    # float64 first, so the shade is the same as that of the same values
    # given in float64, bit for bit, in every target and mode.
    from conftest import make_uv_sphere
    from lib_shading.camera import Camera
    from lib_shading.lighting import Light, Material, Viewer
    from lib_shading.pipelines import shade_corners, world_geometry
    from lib_shading.render import RenderSettings, SceneObject, render
    from test_camera import look

    base = make_uv_sphere(24, 12)
    rng = np.random.default_rng(5)
    m = np.eye(4)
    m[:3, :3] = rotation((0.3, -0.5, 0.8), 0.7) * 1.3
    m[:3, 3] = (0.2, -0.1, 0.3)
    pos32 = (base.positions + rng.normal(scale=0.01, size=base.positions.shape)).astype(np.float32)
    if normals_per == "vertex":
        normals = {"vertex_normals": (pos32 / np.linalg.norm(pos32, axis=1, keepdims=True)).astype(np.float32)}
    else:
        cn = pos32[base.corner_verts] + rng.normal(scale=0.05, size=(base.n_corners, 3)).astype(np.float32)
        normals = {"corner_normals": cn.astype(np.float32)}

    def mesh(dtype):
        return Mesh(pos32.astype(dtype), base.corner_verts, base.face_starts, base.face_sizes, matrix_world=m,
                    **{k: v.astype(dtype) for k, v in normals.items()})

    m32, m64 = mesh(np.float32), mesh(np.float64)
    assert m32.positions.dtype == np.float32 and m64.positions.dtype == np.float64
    kept = Mesh(pos32, base.corner_verts, base.face_starts, base.face_sizes, **normals)
    assert np.shares_memory(kept.positions, pos32)                   # not copied
    assert all(np.shares_memory(getattr(kept, k), v) for k, v in normals.items())
    # The float64 geometry made of them: the same bits.
    for method in ("BLENDER", "ANGLE"):
        w32, w64 = world_geometry(m32, method), world_geometry(m64, method)
        for name in ("positions", "face_normals", "face_valid", "face_centers", "corner_normals", "corner_valid",
                     "origin", "vertex_normals"):
            a, b = getattr(w32, name), getattr(w64, name)
            assert (a is None and b is None) or (a.dtype == b.dtype and np.array_equal(a, b)), (method, name)
    material = Material(ka=0.1, kd=0.7, ks=0.5, shininess=24.0, base_color=(0.8, 0.5, 0.3))
    lights = [Light("POINT", position=(3.0, -2.0, 4.0)), Light("SUN", axis=(0.3, 0.4, -1.0))]
    viewer = Viewer("PERSPECTIVE", position=(0.5, -4.0, 1.0))
    for mode in ("FLAT", "GOURAUD"):
        a = shade_corners(m32, mode, material, lights, viewer)
        b = shade_corners(m64, mode, material, lights, viewer)
        assert np.array_equal(a, b), mode
    cam = Camera(matrix_world=look((0.5, -4.0, 1.0), (0.2, -0.1, 0.3)), width=48, height=36, lens=40)
    for mode in ("FLAT", "GOURAUD", "PHONG"):
        a = render([SceneObject(m32)], cam, material, lights, settings=RenderSettings(mode))
        b = render([SceneObject(m64)], cam, material, lights, settings=RenderSettings(mode))
        assert a.pixels > 300 and np.array_equal(a.rgba, b.rgba), mode
