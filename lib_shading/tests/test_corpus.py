"""Tests on the bpy-free corpus of hard and bad meshes (corpus.py builds them).

For every case: no crash, no NaN or Inf in any output, the input (mesh,
material, lights, viewer) unchanged, and either the result checked against
an independent float64 truth (corpus.truth_point) or a clear error checked
by its text, naming the fix.
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

import corpus
from corpus import CORPUS, ambient, run_case, truth_point
from lib_shading import pipelines
from lib_shading.lighting import Light, Material, ShadeOptions, ShadingError, Viewer, shade_points

TOL = 2e-5          # absolute, float32 outputs of order 1
TOL_HUGE = 2e-5     # a scene 1e6 away from the world origin, relative to the same scene at the origin
TOL_SHINY = 2e-3    # shininess 10000: (1 - 1 ulp)^10000 in float32 is 0.9994


# --------------------------------------------------------------------------- helpers

def _snapshot(case):
    m = case.mesh
    arrays = {k: None if getattr(m, k) is None else np.array(getattr(m, k), copy=True)
              for k in ("positions", "corner_verts", "face_starts", "face_sizes", "tri_corners",
                        "tri_faces", "corner_normals", "uv", "matrix_world")}
    return arrays, copy.deepcopy(case.material), [(li.kind, li.position.copy(), li.axis.copy(), li.color.copy())
                                                  for li in case.lights], copy.deepcopy(case.viewer)


def _assert_unchanged(case, snap):
    arrays, material, lights, viewer = snap
    for k, v in arrays.items():
        now = getattr(case.mesh, k)
        if v is None:
            assert now is None, k
        else:
            assert now.dtype == v.dtype and np.array_equal(now, v, equal_nan=True), f"mesh.{k} changed"
    assert case.material == material
    assert len(case.lights) == len(lights)
    for li, (kind, pos, axis, color) in zip(case.lights, lights):
        assert li.kind == kind and np.array_equal(li.position, pos, equal_nan=True)
        assert np.array_equal(li.axis, axis) and np.array_equal(li.color, color)
    if viewer is None:
        assert case.viewer is None
    else:
        assert np.array_equal(case.viewer.position, viewer.position, equal_nan=True)


def run(case, dtype=np.float32):
    """Run every output, asserting shape, dtype, finiteness and an untouched input."""
    snap = _snapshot(case)
    out = run_case(case, dtype)
    _assert_unchanged(case, snap)
    m = case.mesh
    for key, arr in out.items():
        assert arr.dtype == dtype, key
        assert arr.shape == ((m.n_faces, 3) if key == "flat" else (m.n_corners, 3)), key
        assert np.all(np.isfinite(arr)), f"{key} has NaN or Inf"
    return out


def world_face_normals(mesh):
    """Independent face normals: Newell's sum over world positions, times
    sign(det) (a mirror reverses the winding); None where degenerate."""
    mw = mesh.matrix_world
    with np.errstate(all="ignore"):
        wp = mesh.positions @ mw[:3, :3].T + mw[:3, 3]
        det = np.linalg.det(mw[:3, :3]) if np.all(np.isfinite(mw)) else np.nan
    out = []
    for f in range(mesh.n_faces):
        s, k = mesh.face_starts[f], mesh.face_sizes[f]
        p = mesh.positions[mesh.corner_verts[s:s + k]]
        with np.errstate(all="ignore"):
            nrm = sum(np.cross(p[i], p[(i + 1) % k]) for i in range(k))
            edge = np.mean([np.linalg.norm(p[(i + 1) % k] - p[i]) for i in range(k)])
            ok = np.all(np.isfinite(nrm)) and edge > 0 and 0.5 * np.linalg.norm(nrm) > 1e-12 * edge ** 2
            ok = ok and np.isfinite(det) and abs(det) > 1e-30
        if not ok:
            out.append(None)
            continue
        wn = np.linalg.inv(mw[:3, :3]).T @ nrm
        out.append(wn / np.linalg.norm(wn))
    return out, wp


def flat_truth(case):
    mesh = case.mesh
    normals, wp = world_face_normals(mesh)
    rows = []
    for f, n in enumerate(normals):
        s, k = mesh.face_starts[f], mesh.face_sizes[f]
        center = wp[mesh.corner_verts[s:s + k]].mean(axis=0)
        rows.append(truth_point(center, n, case.material, case.lights, case.viewer, case.attenuation))
    return np.array(rows).reshape(-1, 3)


def corner_truth(case, vertex_normals):
    """Truth at each corner's vertex with ``vertex_normals[v]`` (None: ambient)."""
    wp = world_face_normals(case.mesh)[1]
    rows = [truth_point(wp[v], vertex_normals[v], case.material, case.lights, case.viewer, case.attenuation)
            for v in case.mesh.corner_verts]
    return np.array(rows).reshape(-1, 3)


def close(got, want, tol=TOL):
    got = np.asarray(got, dtype=np.float64)
    np.testing.assert_allclose(got, np.broadcast_to(want, got.shape), atol=tol, rtol=0)


UP = np.array([0.0, 0.0, 1.0])


# --------------------------------------------------------------------------- every case

@pytest.mark.parametrize("name", sorted(CORPUS))
def test_every_case_is_finite_and_leaves_the_input_alone(name):
    case = CORPUS[name]()
    run(case)
    run(case, np.float64)


def test_corpus_has_at_least_25_cases():
    assert len(CORPUS) >= 25


# --------------------------------------------------------------------------- truth, case by case

def test_single_triangle():
    c = corpus.single_triangle()
    out = run(c)
    close(out["flat"], flat_truth(c))
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP] * 3))
    assert out["flat"].max() > 0.3  # lit: not a trivial match


def test_zero_area_face_gets_ambient_only():
    c = corpus.zero_area_face()
    out = run(c)
    want = flat_truth(c)
    close(out["flat"], want)
    close(out["flat"][1], ambient(c.material))
    # Vertices 3 and 4 belong only to the degenerate face: no normal, ambient;
    # vertex 1 is shared with the good face and takes its normal.
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP, UP, UP, None, None]))


def test_collinear_vertices_keep_the_face_normal():
    c = corpus.collinear_vertices()
    out = run(c)
    close(out["flat"], truth_point((1.0, 0.25, 0.0), UP, c.material, c.lights, c.viewer))
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP] * 4))


def test_duplicate_vertices():
    c = corpus.duplicate_vertices()
    out = run(c)
    close(out["flat"], flat_truth(c))
    close(out["flat"][1], ambient(c.material))  # three coincident vertices: no normal
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP] * 4 + [None] * 3))


def test_loose_vertices_change_nothing():
    c = corpus.loose_vertices()
    out = run(c)
    alone = corpus._std(corpus.tri_mesh(c.mesh.positions[:3], [[0, 1, 2]]))
    ref = run(alone)
    for k in out:
        close(out[k], ref[k])
    close(out["flat"], flat_truth(c))


def test_non_manifold_edge():
    c = corpus.non_manifold_edge()
    out = run(c)
    close(out["flat"], flat_truth(c))
    for m in c.normals:
        assert np.ptp(out[f"gouraud_{m}"], axis=0).max() > 0  # not collapsed to ambient


def test_opposite_faces_fall_back_to_the_first_face_normal():
    c = corpus.opposite_faces_cancel()
    out = run(c)
    close(out["flat"], flat_truth(c))
    close(out["flat"][1], ambient(c.material))  # face 1 faces -z, away from the light
    # MEAN, AREA and ANGLE sums cancel to zero; the fallback is the first face's (+z).
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP] * 3))


def test_flipped_face_is_shaded_as_wound():
    c = corpus.flipped_normal()
    out = run(c)
    want = flat_truth(c)
    close(out["flat"], want)
    close(out["flat"][5], ambient(c.material))  # its normal points in, the light is outside


def test_empty_mesh():
    c = corpus.empty_mesh()
    out = run(c)
    assert all(len(v) == 0 for v in out.values())


def test_concave_ngon():
    c = corpus.concave_ngon()
    from lib_shading.geometry import face_geometry

    fg = face_geometry(c.mesh.positions, c.mesh)
    np.testing.assert_allclose(fg.area_vectors[0], (0, 0, 6.0), atol=1e-12)  # 2 * area, shoelace
    out = run(c)
    center = np.mean(c.mesh.positions, axis=0)
    close(out["flat"], truth_point(center, UP, c.material, c.lights, c.viewer))
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [UP] * 6))


def test_ngon_100():
    c = corpus.ngon_100()
    n = corpus.rotation((1, 2, 0), 0.7) @ UP
    from lib_shading.geometry import face_geometry

    fg = face_geometry(c.mesh.positions, c.mesh)
    np.testing.assert_allclose(fg.normals[0], n, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(fg.area_vectors[0]) / 2, 50 * math.sin(2 * math.pi / 100), rtol=1e-12)
    np.testing.assert_allclose(fg.centers[0], 0.0, atol=1e-15)
    out = run(c)
    close(out["flat"], truth_point((0, 0, 0), n, c.material, c.lights, c.viewer))
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, [n] * 100))


def test_light_on_a_vertex_contributes_nothing_there():
    c = corpus.light_on_vertex()
    out = run(c)
    wall = np.array([-1.0, 0.0, 0.0])
    for m in c.normals:
        g = out[f"gouraud_{m}"]
        close(g, corner_truth(c, [UP] * 3 + [wall] * 3))
        # At vertex 0 the light is at distance 0: ambient (not 1/0); at
        # vertices 1 and 2 it lies in the plane of the face: ambient too.
        close(g[:3], np.tile(ambient(c.material), (3, 1)))
    close(out["flat"], flat_truth(c))
    close(out["flat"][0], ambient(c.material))
    assert out["flat"][1].max() > ambient(c.material).max() + 0.1  # the wall is lit


def test_light_inside_a_closed_object_lights_nothing():
    c = corpus.light_inside_object()
    out = run(c)
    for arr in out.values():
        close(arr, np.tile(ambient(c.material), (len(arr), 1)))


def test_no_lights_gives_ambient():
    c = corpus.no_lights()
    out = run(c)
    for arr in out.values():
        close(arr, np.tile(ambient(c.material), (len(arr), 1)))


def test_shininess_0():
    c = corpus.shininess_0()
    out = run(c)
    want = corner_truth(c, [UP] * 3)
    for m in c.normals:
        close(out[f"gouraud_{m}"], want)
    # n = 0: the specular term is exactly Ks wherever it is on.
    v0 = np.array([-1.0, 0.2, 2.0]) / math.sqrt(5.04)
    np.testing.assert_allclose(want[0], 0.1 + 0.5 * v0[2] + 0.4, rtol=1e-12)


def test_shininess_10000():
    c = corpus.shininess_10000()
    out = run(c)
    want = corner_truth(c, [UP] * 3)
    for m in c.normals:
        close(out[f"gouraud_{m}"], want, TOL_SHINY)
    # Exactly at the mirror direction the highlight is Ks; a corner away is 0.
    np.testing.assert_allclose(want[0], 0.1 + 0.5 / math.sqrt(2) + 0.4, rtol=1e-9)
    assert out["gouraud_MEAN"][0, 0] > 0.1 + 0.5 / math.sqrt(2) + 0.39


def test_all_coefficients_zero_is_black():
    c = corpus.all_coefficients_zero()
    for arr in run(c).values():
        assert np.all(arr == 0.0)


def test_huge_coordinates_equal_the_scene_at_the_origin():
    near, far = corpus._unit_scene(), corpus.huge_coordinates()
    a, b = run(near), run(far)
    for k in a:
        close(b[k], a[k], TOL_HUGE)
    close(b["flat"], flat_truth(near))


def test_huge_coordinates_without_the_origin_would_be_worse(capsys):
    """The kernel works relative to an origin near the mesh. Shading the
    same world points with origin 0 loses float32 precision: at 1e6 one
    float32 step is 0.0625, so light and view directions are off by a few
    percent of the cube's size."""
    near, far = corpus._unit_scene(), corpus.huge_coordinates()
    w_far = pipelines.world_geometry(far.mesh)
    w_near = pipelines.world_geometry(near.mesh)
    want = shade_points(w_near.face_centers, w_near.face_normals, w_near.face_valid,
                        near.material, near.lights, near.viewer, ShadeOptions(dtype=np.float64))
    with_origin = shade_points(w_far.face_centers, w_far.face_normals, w_far.face_valid, far.material,
                               far.lights, far.viewer, ShadeOptions(origin=w_far.origin))
    no_origin = shade_points(w_far.face_centers, w_far.face_normals, w_far.face_valid, far.material,
                             far.lights, far.viewer, ShadeOptions())
    err_with = np.abs(with_origin - want).max()
    err_without = np.abs(no_origin - want).max()
    with capsys.disabled():
        print(f"\n1e6 offset, float32: error {err_with:.2e} relative to the mesh's centre, "
              f"{err_without:.2e} relative to the world origin")
    assert err_with < TOL_HUGE
    assert err_without > 100 * err_with and err_without > 1e-3


def test_tiny_coordinates_equal_the_unit_scene():
    a, b = run(corpus._unit_scene()), run(corpus.tiny_coordinates())
    for k in a:
        close(b[k], a[k])


@pytest.mark.parametrize("name,bad_vertex", [("nan_coordinates", 0), ("inf_coordinates", 8)])
def test_non_finite_vertex_only_its_faces_lose_their_normal(name, bad_vertex):
    c = getattr(corpus, name)()
    out = run(c)
    want = flat_truth(c)
    close(out["flat"], want)
    bad_faces = [f for f in range(c.mesh.n_faces)
                 if bad_vertex in c.mesh.corner_verts[c.mesh.face_starts[f]:c.mesh.face_starts[f] + 4]]
    assert len(bad_faces) == 1
    close(out["flat"][bad_faces[0]], ambient(c.material))
    vn = [None if v == bad_vertex else UP for v in range(c.mesh.n_vertices)]
    for m in c.normals:
        close(out[f"gouraud_{m}"], corner_truth(c, vn))


def test_overflowing_coordinates_get_ambient():
    c = corpus.overflowing_coordinates()
    out = run(c)
    for arr in out.values():
        close(arr, np.tile(ambient(c.material), (len(arr), 1)))


@pytest.mark.parametrize("name", ["nan_matrix_world", "zero_scale"])
def test_singular_or_nan_transform_gives_ambient(name):
    c = getattr(corpus, name)()
    for arr in run(c).values():
        close(arr, np.tile(ambient(c.material), (len(arr), 1)))


def _pre_transformed(case):
    """The same world geometry with the transform applied to the positions
    (and a mirror's winding reversed, so that faces still face out)."""
    m = case.mesh
    mw = m.matrix_world
    pos = m.positions @ mw[:3, :3].T + mw[:3, 3]
    faces = [list(m.corner_verts[s:s + k]) for s, k in zip(m.face_starts, m.face_sizes)]
    if np.linalg.det(mw[:3, :3]) < 0:
        faces = [f[::-1] for f in faces]
    return corpus.Case(corpus.tri_mesh(pos, faces), case.material, case.lights, case.viewer)


@pytest.mark.parametrize("name", ["negative_scale", "non_uniform_scale"])
def test_scale_matches_the_applied_transform(name):
    c = getattr(corpus, name)()
    out = run(c)
    close(out["flat"], flat_truth(c))
    ref = run(_pre_transformed(c))
    close(out["flat"], ref["flat"])
    # Outward normals: the face towards the light is lit, its opposite is not.
    assert np.ptp(out["flat"][:, 0]) > 0.3


def test_viewer_on_the_surface():
    c = corpus.viewer_on_surface()
    out = run(c)
    want = corner_truth(c, [UP] * 3)
    for m in c.normals:
        close(out[f"gouraud_{m}"], want)
    # At vertex 1 the viewer sits on the point: V is undefined, no highlight.
    no_spec = truth_point((1, 0, 0), UP, Material(ka=0.1, kd=0.7, ks=0.0, base_color=(0.9, 0.6, 0.3)),
                          c.lights, None)
    close(out["gouraud_MEAN"][1], no_spec)


def test_light_nearly_on_the_surface():
    c = corpus.light_nearly_on_surface()
    out = run(c)
    g = out["gouraud_MEAN"].astype(np.float64)
    # Vertex 0: the first light is 1e-10 away (under MIN_DISTANCE): nothing;
    # the second lies in the face's plane as seen from it... almost: N.L = 1e-6.
    want = corner_truth(c, [UP] * 3)
    np.testing.assert_allclose(g, want, rtol=1e-5, atol=TOL)
    # Vertex 1: inverse-square at 1e-6 gives Kd * 1e12, large but finite.
    assert g[1, 0] == pytest.approx(0.1 + 0.7 * 1e12, rel=1e-5)


def test_bad_blender_normals_fall_back_to_the_face_normal():
    c = corpus.bad_blender_normals()
    out = run(c)
    close(out["gouraud_BLENDER"], corner_truth(c, [UP] * 4))


# --------------------------------------------------------------------------- errors that name the fix

def test_ks_without_a_viewer_names_the_fix():
    c = corpus.single_triangle()
    with pytest.raises(ShadingError, match=r"add a camera to the scene \(or set Ks to 0\)"):
        pipelines.shade_flat(c.mesh, c.material, c.lights, None)
    c.material.ks = 0.0
    out = pipelines.shade_flat(c.mesh, c.material, c.lights, None)
    close(out, flat_truth(corpus.Case(c.mesh, c.material, c.lights, None)))


@pytest.mark.parametrize("field,value,message", [
    ("kd", 1.5, r"Kd must lie in \[0, 1\], got 1.5"),
    ("ka", -0.1, r"Ka must lie in \[0, 1\]"),
    ("ks", float("nan"), r"Ks must lie in \[0, 1\], got nan"),
    ("shininess", 10001.0, r"shininess must lie in \[0, 10000\]"),
    ("shininess", float("inf"), r"shininess must lie in \[0, 10000\]"),
    ("base_color", (1.0, -1.0, 0.0), "base colour must be finite and non-negative"),
    ("ambient_color", (1.0, float("nan"), 0.0), "ambient colour must be finite and non-negative"),
])
def test_out_of_range_coefficients_are_rejected_with_the_range(field, value, message):
    c = corpus.single_triangle()
    setattr(c.material, field, value)
    snap = c.mesh.positions.copy()
    with pytest.raises(ShadingError, match=message):
        pipelines.shade_gouraud(c.mesh, c.material, c.lights, c.viewer, "MEAN")
    assert np.array_equal(c.mesh.positions, snap)


def test_phong_per_corner_names_the_targets():
    c = corpus.single_triangle()
    with pytest.raises(ShadingError, match="use the texture or render target, or choose Flat or Gouraud"):
        pipelines.shade_corners(c.mesh, "PHONG", c.material, c.lights, c.viewer)


def test_unknown_normals_method_names_the_choices():
    c = corpus.single_triangle()
    with pytest.raises(ValueError, match="use MEAN, AREA or ANGLE"):
        pipelines.shade_gouraud(c.mesh, c.material, c.lights, c.viewer, "SMOOTH")


# --------------------------------------------------------------------------- precision

def test_float32_against_float64_on_the_corpus(capsys):
    """The largest |float32 - float64| over every output of every case
    (reported; the table is also in docs/failure-modes.md)."""
    rows = corpus.precision_table()
    worst = max(rows, key=lambda r: r[1] / max(r[2], 1.0))
    with capsys.disabled():
        print("\nfloat32 vs float64, largest |difference| per corpus case (value scale in brackets):")
        for name, diff, top in rows:
            print(f"  {name:28s} {diff:.3e}  [{top:.3g}]")
    for name, diff, top in rows:
        limit = TOL_SHINY if name == "shininess_10000" else 1e-5 * max(top, 1.0)
        assert diff <= limit, (name, diff, top)
    assert worst[1] / max(worst[2], 1.0) < TOL_SHINY
