"""Property-based tests (hypothesis) of lib_shading on random meshes,
degenerate ones included.

Random meshes take their vertices from a small integer grid, so that
duplicate vertices, collinear corners, zero-area faces, repeated indices,
loose vertices and opposite faces come up often, and a face is either
exactly degenerate or clearly not (an integer triangle has area 0 or at
least 1/2). Lights and the viewer sit anywhere.

Properties:

- every output is finite and non-negative, and bounded by
  ``Ia Ka Cd + sum_l Il (Kd Cd + Ks Cs)`` (so a clamped target only ever
  clips the top);
- moving mesh, lights and viewer together by a rigid transform changes no
  result (through ``matrix_world``, or applied to the positions);
- renumbering faces (and starting each face at another corner) or vertices
  only permutes the results.

The model is discontinuous where N.L or N.V crosses 0 (the specular term
switches on with a jump when n is small, and the N.V > 0 rule cuts it at
grazing views), so points within 1e-6 of those are left out of the
comparisons; so are vertices whose every normal sum cancels, whose fallback
is by definition "the first face" and so depends on face order.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import corpus  # noqa: F401  (puts the repository root on sys.path)
from lib_shading import pipelines
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material, ShadeOptions, Viewer

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TOL = 1e-4        # absolute, float32 results of order 1 (x^n amplifies rounding by n; n <= 200 here)
GRAZING = 1e-6    # |N.L| and |N.V| under this are discontinuities of the model: not compared
METHODS = ("MEAN", "AREA", "ANGLE")

coord = st.integers(-3, 3)
finite = st.floats(-6, 6, allow_nan=False, allow_infinity=False)


@st.composite
def meshes(draw):
    n_v = draw(st.integers(0, 9))
    pos = np.array(draw(st.lists(st.tuples(coord, coord, coord), min_size=n_v, max_size=n_v)),
                   dtype=np.float64).reshape(-1, 3)
    faces = []
    if n_v:
        faces = draw(st.lists(st.lists(st.integers(0, n_v - 1), min_size=3, max_size=6), max_size=8))
        if draw(st.booleans()) and faces:  # an opposite twin of a face
            faces.append(faces[0][::-1])
    return Mesh.from_faces(pos, faces)


@st.composite
def scenes(draw):
    mesh = draw(meshes())
    lights = []
    for _ in range(draw(st.integers(0, 3))):
        color = draw(st.tuples(*[st.floats(0, 2)] * 3))
        if draw(st.booleans()):
            lights.append(Light("POINT", position=draw(st.tuples(finite, finite, finite)), color=color))
        else:
            axis = draw(st.tuples(finite, finite, finite))
            if np.linalg.norm(axis) < 1e-3:
                axis = (0.0, 0.0, -1.0)
            lights.append(Light("SUN", axis=axis, color=color))
    material = Material(
        ka=draw(st.floats(0, 1)), kd=draw(st.floats(0, 1)), ks=draw(st.floats(0, 1)),
        shininess=draw(st.floats(1, 200)), base_color=draw(st.tuples(*[st.floats(0, 1)] * 3)),
        specular_color=draw(st.tuples(*[st.floats(0, 1)] * 3)),
        specular_model=draw(st.sampled_from(["PHONG", "BLINN"])))
    viewer = Viewer("PERSPECTIVE", position=draw(st.tuples(finite, finite, finite)))
    return mesh, material, lights, viewer


def shade_all(mesh, material, lights, viewer, dtype=np.float32):
    opts = ShadeOptions(dtype=dtype)
    out = {"flat": pipelines.shade_flat(mesh, material, lights, viewer, opts)}
    for m in METHODS:
        out[m] = pipelines.shade_gouraud(mesh, material, lights, viewer, m, opts)
    return out


def upper_bound(material, lights):
    m = material
    cd, cs, ia = (np.asarray(c) for c in (m.base_color, m.specular_color, m.ambient_color))
    return ia * m.ka * cd + sum((np.asarray(li.color) * (m.kd * cd + m.ks * cs) for li in lights), np.zeros(3))


@SETTINGS
@given(scenes(), st.sampled_from([np.float32, np.float64]))
def test_outputs_are_finite_non_negative_and_bounded(scene, dtype):
    mesh, material, lights, viewer = scene
    bound = upper_bound(material, lights) * (1 + 1e-5) + 1e-6
    for key, arr in shade_all(mesh, material, lights, viewer, dtype).items():
        assert arr.dtype == dtype
        assert np.all(np.isfinite(arr)), key
        assert np.all(arr >= 0), key
        assert np.all(arr <= bound), key


@SETTINGS
@given(scenes(), st.sampled_from([np.float32, np.float64]))
def test_non_finite_vertices_do_not_leak(scene, dtype):
    mesh, material, lights, viewer = scene
    if mesh.n_vertices == 0:
        return
    mesh.positions[0] = (np.nan, np.inf, -np.inf)
    for key, arr in shade_all(mesh, material, lights, viewer, dtype).items():
        assert np.all(np.isfinite(arr)), key


def _stable(points, normals, valid, lights, viewer):
    """``(n,) bool``: points away from the model's discontinuities."""
    ok = np.ones(len(points), dtype=bool)
    n = normals
    vd = viewer.position - points
    vlen = np.linalg.norm(vd, axis=1)
    ok &= vlen > 1e-6
    ndv = np.einsum("ij,ij->i", n, vd) / np.maximum(vlen, 1e-300)
    ok &= ~valid | (np.abs(ndv) > GRAZING)
    for li in lights:
        if li.kind == "SUN":
            L = np.broadcast_to(-li.axis, points.shape)
        else:
            d = li.position - points
            dl = np.linalg.norm(d, axis=1)
            ok &= dl > 1e-6
            L = d / np.maximum(dl, 1e-300)[:, None]
        ndl = np.einsum("ij,ij->i", n, L)
        ok &= ~valid | (np.abs(ndl) > GRAZING)
        # Phong's R.V and Blinn's N.H cross 0 too; that is continuous for n >= 1.
    return ok


def _rigid(draw_angle, axis, t):
    r = corpus.rotation(axis, draw_angle)
    return corpus.affine(r, t)


rigid = st.builds(_rigid, st.floats(-math.pi, math.pi),
                  st.tuples(st.floats(0.1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                  st.tuples(finite, finite, finite))


def _moved(lights, viewer, m):
    r, t = m[:3, :3], m[:3, 3]
    new_lights = [Light(li.kind, r @ li.position + t, r @ li.axis, li.color) for li in lights]
    return new_lights, Viewer("PERSPECTIVE", position=r @ viewer.position + t)


def _masks(mesh, lights, viewer):
    """Points to compare for FLAT (per face) and GOURAUD (per corner, each method)."""
    w = pipelines.world_geometry(mesh)
    flat = _stable(w.face_centers, w.face_normals, w.face_valid, lights, viewer)
    from lib_shading import geometry, normals as nm

    faces = geometry.face_geometry(mesh.positions, mesh)
    per = {}
    for m in METHODS:
        vn, vvalid = nm.vertex_normals(mesh.positions, mesh, m, faces)
        vn, vvalid = nm.transform_normals(vn, mesh.matrix_world, vvalid)
        per[m] = _stable(w.positions, vn, vvalid, lights, viewer)[mesh.corner_verts]
    return flat, per


@SETTINGS
@given(scenes(), rigid, st.booleans())
def test_rigid_motion_of_everything_changes_nothing(scene, m, through_matrix):
    mesh, material, lights, viewer = scene
    base = shade_all(mesh, material, lights, viewer)
    flat_ok, per_ok = _masks(mesh, lights, viewer)
    if through_matrix:
        moved = Mesh(mesh.positions, mesh.corner_verts, mesh.face_starts, mesh.face_sizes, matrix_world=m)
    else:
        moved = Mesh(mesh.positions @ m[:3, :3].T + m[:3, 3], mesh.corner_verts, mesh.face_starts,
                     mesh.face_sizes)
    lights2, viewer2 = _moved(lights, viewer, m)
    after = shade_all(moved, material, lights2, viewer2)
    np.testing.assert_allclose(after["flat"][flat_ok], base["flat"][flat_ok], atol=TOL, rtol=0)
    for k in METHODS:
        np.testing.assert_allclose(after[k][per_ok[k]], base[k][per_ok[k]], atol=TOL, rtol=0, err_msg=k)


def _cancelling_vertices(mesh):
    """Vertices whose normal sums (area-weighted) cancel: their fallback is the
    first valid face in face order, so it depends on that order."""
    from lib_shading import geometry

    faces = geometry.face_geometry(mesh.positions, mesh)
    cf = mesh.corner_faces()
    good = faces.valid[cf] if len(cf) else np.zeros(0, bool)
    cv = mesh.corner_verts[good]
    av = faces.area_vectors[cf[good]]
    s = np.zeros((mesh.n_vertices, 3))
    mag = np.zeros(mesh.n_vertices)
    np.add.at(s, cv, av)
    np.add.at(mag, cv, np.linalg.norm(av, axis=1))
    un = np.zeros((mesh.n_vertices, 3))
    np.add.at(un, cv, faces.normals[cf[good]])
    cnt = np.bincount(cv, minlength=mesh.n_vertices)
    return ((np.linalg.norm(s, axis=1) <= 1e-3 * mag) | (np.linalg.norm(un, axis=1) <= 1e-3 * cnt)) & (cnt > 0)


@SETTINGS
@given(scenes(), st.randoms(use_true_random=False))
def test_face_and_vertex_order_do_not_matter(scene, rnd):
    mesh, material, lights, viewer = scene
    base = shade_all(mesh, material, lights, viewer)
    # Renumber the vertices, shuffle the faces, and start each face at another corner.
    perm_v = list(range(mesh.n_vertices))
    rnd.shuffle(perm_v)
    new_index = np.empty(mesh.n_vertices, dtype=np.int64)
    new_index[perm_v] = np.arange(mesh.n_vertices)
    positions = mesh.positions[perm_v] if mesh.n_vertices else mesh.positions
    order = list(range(mesh.n_faces))
    rnd.shuffle(order)
    faces, corner_map = [], []
    for f in order:
        s, k = mesh.face_starts[f], mesh.face_sizes[f]
        shift = rnd.randrange(k)
        idx = [s + (i + shift) % k for i in range(k)]
        corner_map += idx
        faces.append([int(new_index[mesh.corner_verts[c]]) for c in idx])
    shuffled = Mesh.from_faces(positions, faces)
    after = shade_all(shuffled, material, lights, viewer)
    corner_map = np.array(corner_map, dtype=np.int64)
    np.testing.assert_allclose(after["flat"], base["flat"][order], atol=TOL, rtol=0)
    flat_ok, per_ok = _masks(mesh, lights, viewer)
    keep = ~_cancelling_vertices(mesh)[mesh.corner_verts]
    for k in METHODS:
        ok = (per_ok[k] & keep)[corner_map]
        np.testing.assert_allclose(after[k][ok], base[k][corner_map][ok], atol=TOL, rtol=0, err_msg=k)


@pytest.mark.parametrize("seed", range(3))
def test_cancelling_fallback_is_the_first_face_and_is_order_dependent(seed):
    """The documented exception above, shown: two opposite copies of a face;
    which copy comes first decides the fallback normal."""
    c = corpus.opposite_faces_cancel()
    a = pipelines.shade_gouraud(c.mesh, c.material, c.lights, c.viewer, "MEAN")
    swapped = corpus.tri_mesh(c.mesh.positions, [[0, 2, 1], [0, 1, 2]])
    b = pipelines.shade_gouraud(swapped, c.material, c.lights, c.viewer, "MEAN")
    assert np.abs(a.max() - b.max()) > 0.1
