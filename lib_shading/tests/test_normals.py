"""Vertex normals (MEAN, AREA, ANGLE, BLENDER), fallbacks and the
object-to-world normal transform (spec 4), against analytic normals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import make_cube, make_icosphere, make_uv_sphere, rotation
from lib_shading.geometry import Mesh, face_geometry
from lib_shading.normals import (corner_angles, corner_normals, normal_matrix, transform_normals,
                                 vertex_normals)

# Tolerances, named once.
TOL_SPHERE = 1e-3   # a vertex normal of a fine sphere mesh against the radial direction
TOL_EXACT = 1e-12   # absolute, normals that are exact by symmetry or by hand

SMOOTH_METHODS = ["MEAN", "AREA", "ANGLE"]


def vnormals(mesh, method):
    fg = face_geometry(mesh.positions, mesh)
    return vertex_normals(mesh.positions, mesh, method, fg)


@pytest.fixture(scope="module")
def icosphere_faces(icosphere):
    return face_geometry(icosphere.positions, icosphere)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_icosphere_vertex_normals_are_radial(icosphere, icosphere_faces, method):
    n, valid = vertex_normals(icosphere.positions, icosphere, method, icosphere_faces)
    assert valid.all()
    assert n.shape == (icosphere.n_vertices, 3) and n.dtype == np.float64
    radial = icosphere.positions / np.linalg.norm(icosphere.positions, axis=1, keepdims=True)
    np.testing.assert_allclose(np.linalg.norm(icosphere.positions, axis=1), 1.0, atol=TOL_EXACT)
    err = np.linalg.norm(n - radial, axis=1)
    assert err.max() < TOL_SPHERE, (method, err.max())
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=TOL_EXACT)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_icosphere_normals_do_not_depend_on_the_radius(method):
    small, big = make_icosphere(2, radius=1e-4), make_icosphere(2, radius=1e4)
    n_small, _ = vnormals(small, method)
    n_big, _ = vnormals(big, method)
    np.testing.assert_allclose(n_small, n_big, atol=1e-9)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_icosphere_error_shrinks_with_the_edge_length(method):
    """The discretisation error is O(h): about half per subdivision level,
    and zero at the 12 symmetric vertices of the icosahedron."""
    errs = []
    for level in (3, 4, 5):
        mesh = make_icosphere(level)
        n, _ = vnormals(mesh, method)
        e = np.linalg.norm(n - mesh.positions, axis=1)
        assert e[:12].max() < TOL_EXACT  # 5-fold symmetric: exact
        errs.append(e.max())
    assert errs[1] < 0.6 * errs[0] and errs[2] < 0.6 * errs[1], errs


def _independent_vertex_normals(mesh, method):
    """MEAN / AREA / ANGLE vertex normals with plain loops over faces, from
    np.cross and corner angles (for the comparison on the UV sphere)."""
    acc = np.zeros((mesh.n_vertices, 3))
    for f in range(mesh.n_faces):
        idx = mesh.corner_verts[mesh.face_starts[f]:mesh.face_starts[f] + mesh.face_sizes[f]]
        p = mesh.positions[idx]
        nv = sum(np.cross(p[i], p[(i + 1) % len(p)]) for i in range(len(p)))  # Newell
        unit = nv / np.linalg.norm(nv)
        for i, v in enumerate(idx):
            if method == "AREA":
                acc[v] += nv
            elif method == "MEAN":
                acc[v] += unit
            else:
                a, b = p[(i + 1) % len(p)] - p[i], p[i - 1] - p[i]
                acc[v] += unit * math.acos(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return acc / np.linalg.norm(acc, axis=1, keepdims=True)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_uv_sphere_vertex_normals(uv_sphere, method):
    # Triangles at the poles, quads elsewhere: n-gon face normals feed the vertex normals.
    n, valid = vnormals(uv_sphere, method)
    assert valid.all()
    np.testing.assert_allclose(n, _independent_vertex_normals(uv_sphere, method), atol=TOL_EXACT * 100)
    radial = uv_sphere.positions
    # The poles are exact by symmetry, and every normal lies in its meridian plane.
    np.testing.assert_allclose(n[0], [0, 0, 1], atol=TOL_EXACT)
    np.testing.assert_allclose(n[-1], [0, 0, -1], atol=TOL_EXACT)
    azimuth = np.stack([-radial[:, 1], radial[:, 0], np.zeros(len(radial))], axis=1)
    np.testing.assert_allclose(np.einsum("ij,ij->i", n, azimuth), 0.0, atol=TOL_EXACT)
    if method == "MEAN":
        # The unit normals of the faces above and below a vertex ring tilt by
        # nearly opposite amounts: MEAN is radial to O(h^2) here (AREA and ANGLE,
        # weighted unequally above and below, only to O(h)).
        assert np.linalg.norm(n - radial, axis=1).max() < TOL_SPHERE


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_cube_vertex_normals_are_the_diagonals(method):
    mesh = make_cube(half=0.7, center=(1, 2, 3))
    n, valid = vnormals(mesh, method)
    assert valid.all()
    diag = np.sign(mesh.positions - np.array([1.0, 2.0, 3.0])) / math.sqrt(3)
    np.testing.assert_allclose(n, diag, atol=TOL_EXACT)


def test_area_and_angle_weights_by_hand():
    # Vertex 0 at the origin is shared by:
    #   face A in the z = 0 plane, normal +Z, area 2, corner angle 90 deg at vertex 0;
    #   face B in the x = 0 plane, normal +X, area 1/2, corner angle 45 deg at vertex 0.
    pts = np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0],   # A: right angle at the origin
                    [0, 1, 1], [0, 0, 1]], float)       # B: (0, 4, 3) -> 45 deg at the origin
    mesh = Mesh.from_faces(pts, [[0, 1, 2], [0, 3, 4]])
    fg = face_geometry(pts, mesh)
    np.testing.assert_allclose(fg.normals, [[0, 0, 1], [1, 0, 0]], atol=TOL_EXACT)
    np.testing.assert_allclose(np.linalg.norm(fg.area_vectors, axis=1), [4.0, 1.0], atol=TOL_EXACT)
    ang = corner_angles(pts, mesh)
    np.testing.assert_allclose(ang[[0, 3]], [math.pi / 2, math.pi / 4], atol=TOL_EXACT)
    np.testing.assert_allclose(ang[[1, 2]], [math.pi / 4, math.pi / 4], atol=TOL_EXACT)
    expected = {
        "MEAN": np.array([1.0, 0, 1.0]),                  # unit normals, equal weights
        "AREA": np.array([1.0, 0, 4.0]),                  # cross products: 2 * area
        "ANGLE": np.array([math.pi / 4, 0, math.pi / 2]),  # corner angles
    }
    for method, e in expected.items():
        n, valid = vnormals(mesh, method)
        assert valid[0]
        np.testing.assert_allclose(n[0], e / np.linalg.norm(e), atol=TOL_EXACT, err_msg=method)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_opposite_coincident_faces_fall_back_to_a_valid_normal(method):
    # The same triangle twice, wound both ways: every summed normal cancels.
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    mesh = Mesh.from_faces(pts, [[0, 1, 2], [0, 2, 1]])
    with np.errstate(all="raise"):
        n, valid = vnormals(mesh, method)
    assert valid.all()
    assert np.all(np.isfinite(n))
    # Area-weighted also cancels; the chain ends with the first non-degenerate face.
    np.testing.assert_allclose(n, np.tile([0, 0, 1.0], (3, 1)), atol=TOL_EXACT)


def test_cancelling_mean_falls_back_to_the_area_weighted_normal():
    # Opposite unit normals at vertex 0 (MEAN sums to zero), unequal areas:
    # the area-weighted normal (the bigger face, -Z) is used.
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [3, 0, 0], [0, 3, 0]], float)
    mesh = Mesh.from_faces(pts, [[0, 1, 2], [0, 4, 3]])  # +Z (area 1/2), -Z (area 9/2)
    n, valid = vnormals(mesh, "MEAN")
    assert valid[0]
    np.testing.assert_allclose(n[0], [0, 0, -1], atol=TOL_EXACT)
    # ANGLE: both corners are 90 deg, the angle sum cancels too -> area-weighted.
    n, valid = vnormals(mesh, "ANGLE")
    np.testing.assert_allclose(n[0], [0, 0, -1], atol=TOL_EXACT)


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_a_loose_vertex_is_invalid_and_finite(method):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5]], float)
    mesh = Mesh.from_faces(pts, [[0, 1, 2]])
    n, valid = vnormals(mesh, method)
    np.testing.assert_array_equal(valid, [True, True, True, False])
    np.testing.assert_array_equal(n[3], 0.0)
    assert np.all(np.isfinite(n))


@pytest.mark.parametrize("method", SMOOTH_METHODS)
def test_vertices_of_degenerate_faces_only_are_invalid(method):
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],
                    [2, 2, 2], [3, 3, 3], [4, 4, 4],      # collinear
                    [7, 7, 7], [np.nan, 0, 0], [8, 8, 8]])  # has a NaN vertex
    mesh = Mesh.from_faces(pts, [[0, 1, 2], [3, 4, 5], [6, 7, 8], [0, 1]])
    with np.errstate(all="raise"):
        n, valid = vnormals(mesh, method)
    np.testing.assert_array_equal(valid, [True, True, True] + [False] * 6)
    assert np.all(np.isfinite(n))
    np.testing.assert_allclose(n[:3], np.tile([0, 0, 1.0], (3, 1)), atol=TOL_EXACT)


def test_a_nan_vertex_does_not_spoil_its_neighbours():
    mesh = make_icosphere(1)
    pos = mesh.positions.copy()
    pos[0] = np.nan
    bad = Mesh(pos, mesh.corner_verts, mesh.face_starts, mesh.face_sizes)
    for method in SMOOTH_METHODS:
        n, valid = vnormals(bad, method)
        assert np.all(np.isfinite(n))
        assert not valid[0]
        # The neighbours of vertex 0 keep a normal from their other faces.
        assert valid[1:].all()
        assert np.all(np.einsum("ij,ij->i", n[1:], pos[1:]) > 0.9)


def test_blender_corner_normals_pass_through_with_face_fallback():
    mesh = make_cube()
    fg = face_geometry(mesh.positions, mesh)
    given = np.tile([0.0, 0.0, 2.0], (mesh.n_corners, 1))  # not unit: renormalised
    given[5] = 0.0                                          # zero: falls back to its face
    given[7] = np.nan                                       # NaN: falls back to its face
    m = Mesh(mesh.positions, mesh.corner_verts, mesh.face_starts, mesh.face_sizes, corner_normals=given)
    n, valid = corner_normals(m.positions, m, "BLENDER", fg)
    assert valid.all() and np.all(np.isfinite(n))
    cf = m.corner_faces()
    for c in range(m.n_corners):
        expected = fg.normals[cf[c]] if c in (5, 7) else [0, 0, 1]
        np.testing.assert_allclose(n[c], expected, atol=TOL_EXACT)
    with pytest.raises(ValueError):
        corner_normals(mesh.positions, mesh, "BLENDER", fg)  # no corner normals given
    with pytest.raises(ValueError):
        vertex_normals(mesh.positions, mesh, "SHARP", fg)


def test_corner_normals_of_vertex_methods_repeat_the_vertex_normal():
    mesh = make_cube()
    fg = face_geometry(mesh.positions, mesh)
    for method in SMOOTH_METHODS:
        n, valid = corner_normals(mesh.positions, mesh, method, fg)
        np.testing.assert_allclose(n, np.sign(mesh.positions[mesh.corner_verts]) / math.sqrt(3), atol=TOL_EXACT)
        assert valid.all()


# --- world space: the inverse transpose ----------------------------------------------------

LINEAR_MAPS = {
    "non-uniform": np.diag([3.0, 1.0, 0.25]),
    "negative x": np.diag([-1.0, 1.0, 1.0]),
    "negative non-uniform, rotated": rotation((1, 2, -1), 0.7) @ np.diag([2.0, -0.5, 4.0]),
    "all negative": np.diag([-2.0, -3.0, -0.1]),
    "rotated, scaled, rotated": rotation((0, 0, 1), 0.3) @ np.diag([5.0, 0.2, 1.0]) @ rotation((1, 0, 0), 1.1),
    "sheared": np.array([[1.0, 0.8, 0.0], [0.0, 1.0, 0.0], [0.3, 0.0, 1.0]]),
}


@pytest.mark.parametrize("name", list(LINEAR_MAPS))
def test_transform_normals_gives_the_analytic_world_normal(name):
    """The unit sphere under x -> A x is the quadric |A^-1 q|^2 = 1; its
    outward normal at q is the gradient A^-T A^-1 q (by the chain rule), for
    any A, including negative scale (the outside stays outside)."""
    A = LINEAR_MAPS[name]
    rng = np.random.default_rng(11)
    p = rng.normal(size=(200, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)  # object-space points = object normals
    m = np.eye(4)
    m[:3, :3] = A
    m[:3, 3] = (4.0, -5.0, 6.0)                    # a translation plays no part
    q = p @ A.T                                     # world points (without the translation)
    Ainv = np.linalg.inv(A)
    grad = (q @ Ainv.T) @ Ainv                      # row form of A^-T A^-1 q
    expected = grad / np.linalg.norm(grad, axis=1, keepdims=True)
    got, valid = transform_normals(p, m)
    assert valid.all() and got.dtype == np.float64
    np.testing.assert_allclose(got, expected, atol=1e-12)
    # Outward: the normal points away from the ellipsoid's centre.
    assert np.all(np.einsum("ij,ij->i", got, q) > 0)
    # Perpendicular to the transformed surface: tangents t at p map to A t.
    t = np.cross(p, rng.normal(size=(200, 3)))
    np.testing.assert_allclose(np.einsum("ij,ij->i", got, t @ A.T), 0.0, atol=1e-9)


def test_transform_normals_of_an_axis_aligned_box_under_negative_scale():
    # Object +X face under scale (-2, 1, 1) ends up on the world -X side: outward is -X.
    m = np.diag([-2.0, 1.0, 1.0, 1.0])
    got, valid = transform_normals(np.eye(3), m)
    np.testing.assert_allclose(got, np.diag([-1.0, 1.0, 1.0]), atol=TOL_EXACT)
    assert valid.all()


def test_singular_matrix_gives_invalid_finite_normals():
    for m in (np.diag([1.0, 0.0, 1.0, 1.0]), np.zeros((4, 4)), np.full((4, 4), np.nan)):
        with np.errstate(all="raise"):
            got, valid = transform_normals(np.eye(3), m)
        assert not valid.any()
        assert np.all(np.isfinite(got))
        assert normal_matrix(m)[1] is False


def test_transform_normals_keeps_the_validity_mask():
    got, valid = transform_normals(np.array([[0, 0, 1.0], [0, 0, 0], [np.nan, 0, 0], [1, 0, 0]]),
                                   np.eye(4), np.array([True, True, True, False]))
    np.testing.assert_array_equal(valid, [True, False, False, False])
    assert np.all(np.isfinite(got))
    np.testing.assert_array_equal(got[1:], 0.0)
