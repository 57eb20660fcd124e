"""FLAT and GOURAUD pipelines (spec 4, 5) against an independent evaluation
at analytically known points and normals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import affine, make_cube, make_icosphere, rotation
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError, Viewer, shade_points
from lib_shading.pipelines import (face_colors_to_corners, shade_corners, shade_corners_indexed, shade_flat,
                                   shade_gouraud, world_geometry)
from reference_model import material_kwargs, reference_points

# Tolerances, named once.
TOL_F32 = 1e-5        # absolute, pipeline colours (float32) against the float64 reference
TOL_TRANSLATED = 1e-4  # absolute, the same scene moved by 1e6 (spec: kernel works relative to an origin)

MATERIAL = Material(ka=0.1, kd=0.6, ks=0.4, shininess=12.0, base_color=(0.9, 0.6, 0.3),
                    specular_color=(1.0, 1.0, 0.8), ambient_color=(0.5, 0.6, 0.7))


def scene_lights(offset=(0.0, 0.0, 0.0)):
    o = np.asarray(offset, dtype=np.float64)
    return [Light("POINT", position=o + (3.0, 2.0, 4.0), color=(1.0, 0.9, 0.8)),
            Light("SUN", axis=-np.array([0.3, -0.5, 0.8]), color=(0.3, 0.3, 0.4)),
            Light("SPOT", position=o + (0.0, -4.0, 1.0), axis=(0.0, 1.0, -0.2), spot_size=math.radians(60)),
            Light("AREA", position=o + (-3.0, 1.0, -2.0), color=(0.2, 0.4, 0.2))]


def scene_viewer(offset=(0.0, 0.0, 0.0)):
    return Viewer("PERSPECTIVE", position=np.asarray(offset, dtype=np.float64) + (4.0, -5.0, 3.0))


def reference(points, normals, material=MATERIAL, lights=None, viewer=None, **kw):
    lights = scene_lights() if lights is None else lights
    viewer = scene_viewer() if viewer is None else viewer
    return np.array(reference_points(points, normals, lights=lights, viewer=viewer,
                                     **material_kwargs(material.validate()), **kw))


def cube_face_quads(mesh):
    return [mesh.corner_verts[s:s + k] for s, k in zip(mesh.face_starts, mesh.face_sizes)]


MATRICES = {
    "identity": np.eye(4),
    "rotated, non-uniform, translated": affine(rotation((1, 2, 3), 0.6) @ np.diag([1.5, 0.5, 2.0]), (0.5, -1.0, 0.3)),
    "negative scale": affine(rotation((0, 1, 0), -0.4) @ np.diag([-1.0, 2.0, 0.7]), (0.0, 0.2, 0.0)),
}


@pytest.mark.parametrize("name", list(MATRICES))
def test_flat_cube_one_colour_per_face_at_centre_with_face_normal(name):
    m = MATRICES[name]
    mesh = make_cube(matrix_world=m)
    got = shade_flat(mesh, MATERIAL, scene_lights(), scene_viewer())
    assert got.shape == (6, 3) and got.dtype == np.float32
    # Independent: the world face centre is M applied to the mean of the four
    # corners; a box's outward normal points from its centre to the face centre.
    world_center = m[:3, :3] @ np.zeros(3) + m[:3, 3]
    centres, normals = [], []
    for quad in cube_face_quads(mesh):
        c = m[:3, :3] @ mesh.positions[quad].mean(axis=0) + m[:3, 3]
        centres.append(c)
        normals.append((c - world_center) / np.linalg.norm(c - world_center))
    expected = reference(centres, normals)
    np.testing.assert_allclose(got, expected, atol=TOL_F32, rtol=TOL_F32)
    assert len(np.unique(np.round(expected, 6), axis=0)) >= 4  # the faces really differ
    # As vertex colours: the face's colour on each of its corners.
    corners = shade_corners(mesh, "FLAT", MATERIAL, scene_lights(), scene_viewer())
    assert corners.shape == (24, 3)
    for f, (s, k) in enumerate(zip(mesh.face_starts, mesh.face_sizes)):
        np.testing.assert_array_equal(corners[s:s + k], np.tile(got[f], (k, 1)))


def test_flat_world_geometry_of_the_cube():
    m = MATRICES["negative scale"]
    mesh = make_cube(matrix_world=m)
    world = world_geometry(mesh)
    assert world.face_valid.all()
    centers = np.array([m[:3, :3] @ mesh.positions[q].mean(axis=0) + m[:3, 3] for q in cube_face_quads(mesh)])
    np.testing.assert_allclose(world.face_centers, centers, atol=1e-12)
    outward = centers - m[:3, 3]
    np.testing.assert_allclose(world.face_normals, outward / np.linalg.norm(outward, axis=1, keepdims=True),
                               atol=1e-12)


@pytest.mark.parametrize("method", ["MEAN", "AREA", "ANGLE"])
@pytest.mark.parametrize("name", ["identity", "rotated + translated"])
def test_gouraud_cube_evaluates_at_vertices_with_diagonal_normals(method, name):
    R = np.eye(3) if name == "identity" else rotation((2, -1, 1), 1.3)
    m = affine(R, (0.0, 0.0, 0.0) if name == "identity" else (1.0, 2.0, -0.5))
    mesh = make_cube(matrix_world=m)
    got = shade_gouraud(mesh, MATERIAL, scene_lights(), scene_viewer(), normals_method=method)
    assert got.shape == (24, 3) and got.dtype == np.float32
    obj = mesh.positions[mesh.corner_verts]             # (±1, ±1, ±1)
    points = obj @ R.T + m[:3, 3]
    normals = (obj / math.sqrt(3.0)) @ R.T              # (±1, ±1, ±1)/sqrt(3), rotated
    np.testing.assert_allclose(got, reference(points, normals), atol=TOL_F32, rtol=TOL_F32)
    # Corners of one vertex agree; the vertex colours differ across the cube.
    for v in range(8):
        rows = got[mesh.corner_verts == v]
        np.testing.assert_array_equal(rows, np.tile(rows[0], (len(rows), 1)))
    same = shade_corners(mesh, "GOURAUD", MATERIAL, scene_lights(), scene_viewer(), normals_method=method)
    np.testing.assert_array_equal(same, got)


def test_gouraud_normals_are_object_space_then_inverse_transpose():
    # Spec 4: the vertex normal (±1, ±1, ±1)/sqrt3 is computed in object
    # space, then carried by the inverse transpose of the 3x3 part:
    # for M = R S (S diagonal) that is R S^-1, renormalised.
    R, S = rotation((1, 0, 1), 0.5), np.array([2.0, 0.5, -1.5])
    m = affine(R @ np.diag(S), (0.3, 0.0, -0.2))
    mesh = make_cube(matrix_world=m)
    got = shade_gouraud(mesh, MATERIAL, scene_lights(), scene_viewer(), normals_method="MEAN")
    obj = mesh.positions[mesh.corner_verts]
    points = (obj * S) @ R.T + m[:3, 3]
    normals = (obj / S) @ R.T
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    np.testing.assert_allclose(got, reference(points, normals), atol=TOL_F32, rtol=TOL_F32)


def test_gouraud_blender_normals_are_per_corner():
    # Blender's corner normals of a flat-shaded cube: each corner carries its face normal.
    base = make_cube()
    cf = base.corner_faces()
    face_n = np.array([np.sign(base.positions[q].mean(axis=0)) for q in cube_face_quads(base)])
    mesh = Mesh(base.positions, base.corner_verts, base.face_starts, base.face_sizes,
                corner_normals=face_n[cf])
    got = shade_gouraud(mesh, MATERIAL, scene_lights(), scene_viewer(), normals_method="BLENDER")
    points = mesh.positions[mesh.corner_verts]
    np.testing.assert_allclose(got, reference(points, face_n[cf]), atol=TOL_F32, rtol=TOL_F32)


def _sphere_with_blender_vertex_normals(matrix_world=np.eye(4)):
    """An icosphere whose given (Blender) vertex normals are the analytic
    radial ones; the corners index them through ``corner_verts``."""
    base = make_icosphere(2)
    radial = base.positions / np.linalg.norm(base.positions, axis=1, keepdims=True)
    return Mesh(base.positions.astype(np.float32), base.corner_verts, base.face_starts, base.face_sizes,
                vertex_normals=radial.astype(np.float32), matrix_world=matrix_world,
                defer_triangles=True), radial


@pytest.mark.parametrize("name", list(MATRICES) + ["far out"])
def test_gouraud_blender_vertex_normals_are_shaded_per_vertex(name):
    # Blender's normals given per vertex (a smooth mesh): the model runs once
    # per vertex, at the world vertex with the inverse-transposed normal.
    m = MATRICES.get(name, affine(rotation((1, 1, 0), 0.7) @ np.diag([2.0, 1.0, 0.5]), (2e5, -1e5, 3e5)))
    mesh, radial = _sphere_with_blender_vertex_normals(m)
    offset = m[:3, 3] if name == "far out" else np.zeros(3)
    lights, viewer = scene_lights(offset), scene_viewer(offset)
    values, index = shade_corners_indexed(mesh, "GOURAUD", MATERIAL, lights, viewer, "BLENDER")
    assert values.shape == (mesh.n_vertices, 3) and values.dtype == np.float32
    np.testing.assert_array_equal(index, mesh.corner_verts)
    lin = m[:3, :3]
    points = mesh.positions.astype(np.float64) @ lin.T + m[:3, 3]
    normals = radial @ np.linalg.inv(lin)                   # rows times the inverse transpose
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    tol = TOL_TRANSLATED if name == "far out" else TOL_F32
    expected = reference(points, normals, lights=lights, viewer=viewer)
    np.testing.assert_allclose(values, expected, atol=tol, rtol=tol)
    assert np.ptp(values) > 0.3                             # lit and unlit sides both present


def test_gouraud_blender_vertex_normals_far_out_in_object_space():
    # Object coordinates far from the object's origin (a survey or CAD import):
    # float32 positions as Blender stores them; the working origin must be
    # subtracted before anything is rounded to float32 again.
    base, radial = _sphere_with_blender_vertex_normals()
    offset = np.array([1234567.3, -2345678.9, 345678.1])
    far = (base.positions * 1.37 + offset).astype(np.float32)
    mesh = Mesh(far, base.corner_verts, base.face_starts, base.face_sizes, vertex_normals=radial, defer_triangles=True)
    lights, viewer = scene_lights(offset), scene_viewer(offset)
    values, _ = shade_corners_indexed(mesh, "GOURAUD", MATERIAL, lights, viewer, "BLENDER")
    expected = reference(far.astype(np.float64), radial, lights=lights, viewer=viewer)
    np.testing.assert_allclose(values, expected, atol=TOL_TRANSLATED, rtol=0)
    assert np.ptp(values) > 0.3


def test_gouraud_blender_vertex_normals_zero_nan_and_singular_give_ambient():
    mesh, _ = _sphere_with_blender_vertex_normals()
    mesh.vertex_normals[0] = 0.0                            # a loose vertex: Blender gives (0, 0, 0)
    mesh.vertex_normals[1] = np.nan
    mesh.positions[2] = np.inf
    values, _ = shade_corners_indexed(mesh, "GOURAUD", MATERIAL, scene_lights(), scene_viewer(), "BLENDER")
    ambient = np.asarray(MATERIAL.ambient_color) * MATERIAL.ka * np.asarray(MATERIAL.base_color)
    assert np.isfinite(values).all()
    np.testing.assert_allclose(values[:3], np.tile(ambient, (3, 1)), atol=1e-7)
    assert np.ptp(values[3:]) > 0.3
    flat_out = Mesh(mesh.positions, mesh.corner_verts, mesh.face_starts, mesh.face_sizes,
                    vertex_normals=mesh.vertex_normals, matrix_world=affine(np.diag([1.0, 0.0, 1.0])))
    values, _ = shade_corners_indexed(flat_out, "GOURAUD", MATERIAL, scene_lights(), scene_viewer(), "BLENDER")
    np.testing.assert_allclose(values, np.tile(ambient, (len(values), 1)), atol=1e-7)
    empty = Mesh(np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64),
                 vertex_normals=np.zeros((0, 3)))
    values, index = shade_corners_indexed(empty, "GOURAUD", MATERIAL, scene_lights(), scene_viewer(), "BLENDER")
    assert values.shape == (0, 3) and index.shape == (0,)


def test_gouraud_blender_vertex_normals_extreme_scale_keeps_the_directions():
    # A normal matrix of 1e30 or 1e-30 (object scale 1e-30 or 1e30) would
    # overflow or underflow float32 unless it is scaled first; a uniform scale
    # keeps every normal, so the diffuse colours under a sun equal the truth.
    material = Material(ka=0.1, kd=0.6, ks=0.0)
    sun = [Light("SUN", axis=(0.0, 0.3, -1.0))]
    for s in (1e-30, 1e30):
        mesh, radial = _sphere_with_blender_vertex_normals(affine(np.eye(3) * s))
        got, _ = shade_corners_indexed(mesh, "GOURAUD", material, sun, None, "BLENDER")
        expected = reference(np.zeros_like(radial), radial, material=material, lights=sun)
        np.testing.assert_allclose(got, expected, atol=TOL_F32, rtol=TOL_F32)


def test_phong_cannot_be_stored_per_corner():
    mesh = make_cube()
    with pytest.raises(ShadingError, match="(?i)texture|render"):
        shade_corners(mesh, "PHONG", MATERIAL, scene_lights(), scene_viewer())
    with pytest.raises(ShadingError):
        shade_corners(mesh, "phong", MATERIAL, scene_lights(), scene_viewer())
    with pytest.raises(ValueError):
        shade_corners(mesh, "TOON", MATERIAL, scene_lights(), scene_viewer())


def test_specular_without_viewer_fails_in_the_pipelines():
    mesh = make_cube()
    for mode in ("FLAT", "GOURAUD"):
        with pytest.raises(ShadingError):
            shade_corners(mesh, mode, MATERIAL, scene_lights(), None, normals_method="MEAN")


@pytest.mark.parametrize("how", ["positions", "matrix_world"])
def test_large_coordinates_give_the_same_colours(how):
    offset = np.array([1e6, -1e6, 1e6])
    base = make_icosphere(2)
    A = rotation((0, 0, 1), 0.3) @ np.diag([1.0, 1.2, 0.8])  # det > 0
    topo = (base.corner_verts, base.face_starts, base.face_sizes)
    if how == "positions":  # the object's own coordinates are far out
        near = Mesh(base.positions @ A.T, *topo)
        far = Mesh(base.positions @ A.T + offset, *topo)
    else:                   # the object is moved far out by its matrix
        near = Mesh(base.positions, *topo, matrix_world=affine(A))
        far = Mesh(base.positions, *topo, matrix_world=affine(A, offset))
    material = Material(ka=0.1, kd=0.6, ks=0.5, shininess=32.0)
    near_args = (material, scene_lights(), scene_viewer())
    far_args = (material, scene_lights(offset), scene_viewer(offset))
    for att in ("NONE", "INVERSE_SQUARE"):
        a = shade_flat(near, *near_args, options=ShadeOptions(attenuation=att))
        b = shade_flat(far, *far_args, options=ShadeOptions(attenuation=att))
        np.testing.assert_allclose(b, a, atol=TOL_TRANSLATED, rtol=0)
        assert np.ptp(a) > 0.1
        a = shade_gouraud(near, *near_args, normals_method="MEAN", options=ShadeOptions(attenuation=att))
        b = shade_gouraud(far, *far_args, normals_method="MEAN", options=ShadeOptions(attenuation=att))
        np.testing.assert_allclose(b, a, atol=TOL_TRANSLATED, rtol=0)
    # The far FLAT colours against the reference: world triangles, their
    # vertex-mean centres and np.cross normals (exact for a triangle mesh
    # under a matrix of positive determinant).
    tri = (base.positions @ A.T)[base.corner_verts.reshape(-1, 3)]
    centres = tri.mean(axis=1)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    expected = reference(centres, normals, material=material)  # untranslated, float64
    np.testing.assert_allclose(shade_flat(far, *far_args), expected, atol=TOL_TRANSLATED, rtol=0)


def test_large_coordinates_need_the_origin_in_the_kernel():
    # The kernel subtracts the origin in float64 before going to float32.
    offset = np.array([3e6, 1e6, -2e6])
    rng = np.random.default_rng(5)
    pts = rng.uniform(-1, 1, (100, 3))
    nrm = rng.normal(size=(100, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    material = Material(ka=0.1, kd=0.6, ks=0.5, shininess=32.0)
    a = shade_points(pts, nrm, None, material, scene_lights(), scene_viewer())
    b = shade_points(pts + offset, nrm, None, material, scene_lights(offset), scene_viewer(offset),
                     ShadeOptions(origin=offset + 0.25))
    np.testing.assert_allclose(b, a, atol=TOL_TRANSLATED)
    np.testing.assert_allclose(a, reference(pts, nrm, material=material), atol=TOL_F32, rtol=TOL_F32)


def test_degenerate_face_gets_ambient_only_and_everything_stays_finite():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0],       # a good triangle
                    [2, 2, 2], [3, 3, 3], [4, 4, 4],       # collinear
                    [5, 5, 5],                             # loose vertex
                    [np.nan, 0, 0], [0, np.inf, 0], [1, 1, 1]], float)
    mesh = Mesh.from_faces(pts, [[0, 1, 2], [3, 4, 5], [7, 8, 9], [0, 1]])
    material = Material(ka=0.2, kd=0.7, ks=0.5, base_color=(1.0, 0.5, 0.25))
    ambient = np.array([0.2, 0.1, 0.05])
    lights = [Light("POINT", position=(0.0, 0.0, 0.0)), Light("POINT", position=(0.2, 0.2, 1.0)),
              Light("SUN")]
    viewers = [Viewer("PERSPECTIVE", position=(0.2, 0.2, 0.0)), Viewer("PERSPECTIVE", position=(0, 0, 0))]
    for viewer in viewers:
        with np.errstate(all="raise"):
            flat = shade_flat(mesh, material, lights, viewer)
        assert np.all(np.isfinite(flat))
        np.testing.assert_allclose(flat[1:], np.tile(ambient, (3, 1)), atol=TOL_F32)
        assert np.all(flat[0] > ambient)
        for method in ("MEAN", "AREA", "ANGLE"):
            with np.errstate(all="raise"):
                g = shade_gouraud(mesh, material, lights, viewer, normals_method=method)
            assert np.all(np.isfinite(g))
            # Corners of vertices with no valid face: ambient only.
            bad = np.isin(mesh.corner_verts, [3, 4, 5, 7, 8, 9])
            np.testing.assert_allclose(g[bad], np.tile(ambient, (bad.sum(), 1)), atol=TOL_F32)


def test_face_colors_to_corners():
    mesh = Mesh.from_faces(np.zeros((5, 3)), [[0, 1, 2], [1, 2, 3, 4]])
    out = face_colors_to_corners(mesh, np.array([[1, 0, 0], [0, 1, 0]], np.float32))
    np.testing.assert_array_equal(out, [[1, 0, 0]] * 3 + [[0, 1, 0]] * 4)


def test_world_positions_are_made_on_first_use_and_not_at_all_for_the_identity():
    # world_geometry leaves the float64 world positions unmade; where the
    # matrix is the identity, source_positions is the mesh's own array (the
    # render projects and tabulates from it), with the same values.
    from lib_shading.geometry import transform_points
    from lib_shading.pipelines import world_geometry

    sphere = make_icosphere(2)
    sphere.positions = sphere.positions.astype(np.float32)
    world = world_geometry(sphere, "ANGLE")
    assert world._positions is None
    assert world.source_positions is sphere.positions and world._positions is None
    assert world.positions.dtype == np.float64 and np.array_equal(world.positions, sphere.positions)
    moved = make_icosphere(2)
    moved.matrix_world = affine(rotation((1, 2, 3), 0.4), (1.0, -2.0, 0.5))
    world = world_geometry(moved, "ANGLE")
    assert world.source_positions is world.positions                  # made: not the object's
    assert np.array_equal(world.positions, transform_points(moved.positions, moved.matrix_world))
