"""Hidden back faces (lib_shading.render.hidden_back_faces): the render skips
the back faces of closed, outward objects before rasterizing, and the image
is the one it gives when it rasterizes every triangle (the same switch off):
the same coverage sample for sample, the same colours. Where the skip is not
provable (inverted, open, cut by the near plane, camera inside) nothing is
skipped.
"""

import math

import numpy as np
import pytest

from conftest import make_uv_sphere
from lib_shading import render as render_mod
from lib_shading.camera import Camera
from lib_shading.geometry import Mesh
from lib_shading.lighting import Light, Material
from lib_shading.render import RenderSettings, SceneObject, encloses_outward, render
from lib_shading.tolerances import REORDERED_SUM_RTOL
from test_camera import look

MATERIAL = Material(ka=0.1, kd=0.7, ks=0.5, shininess=24.0, base_color=(0.8, 0.5, 0.3))
LIGHTS = [Light("POINT", position=(3.0, -2.0, 4.0)), Light("POINT", position=(-3.0, -1.5, 1.0))]


def torus(nu=48, nv=24, R=1.0, r=0.4):
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    u, v = i * 2 * np.pi / nu, j * 2 * np.pi / nv
    pos = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], -1)
    pos = pos.reshape(-1, 3)
    a, b = i * nv + j, ((i + 1) % nu) * nv + j
    c, d = ((i + 1) % nu) * nv + (j + 1) % nv, i * nv + (j + 1) % nv
    quads = np.stack([a, b, c, d], -1).reshape(-1, 4)
    # Outward: the quad's normal against the direction from the tube's centre line.
    q = pos[quads]
    n = np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])
    centre = q.mean(axis=1)
    ring = centre.copy()
    ring[:, 2] = 0
    ring *= R / np.linalg.norm(ring, axis=1, keepdims=True)
    if np.einsum("ij,ij->i", n, centre - ring).mean() < 0:
        quads = quads[:, ::-1]
    return Mesh.from_faces(pos, quads.tolist())


def grid_cube(n=6, half=1.0):
    """A cube whose six faces are n x n grids of quads sharing their edge
    vertices: closed, outward, flat faces."""
    index = {}
    pos = []

    def vid(p):
        if p not in index:
            index[p] = len(pos)
            pos.append(p)
        return index[p]

    faces = []
    for axis in range(3):
        for side in (0, n):
            for a in range(n):
                for b in range(n):
                    def point(da, db):
                        p = [0, 0, 0]
                        p[axis] = side
                        p[(axis + 1) % 3] = a + da
                        p[(axis + 2) % 3] = b + db
                        return vid(tuple(p))
                    f = [point(0, 0), point(1, 0), point(1, 1), point(0, 1)]
                    faces.append(f if side == n else f[::-1])
    p = np.array(pos, float) * (2 * half / n) - half
    return Mesh.from_faces(p, faces)


def flipped(mesh):
    """The same surface with every face wound the other way (inward normals)."""
    starts, sizes = mesh.face_starts, mesh.face_sizes
    faces = [mesh.corner_verts[s:s + k][::-1].tolist() for s, k in zip(starts, sizes)]
    return Mesh.from_faces(mesh.positions, faces, matrix_world=mesh.matrix_world)


def moved(mesh, offset=(0, 0, 0), scale=(1, 1, 1)):
    m = np.diag([*scale, 1.0])
    m[:3, 3] = offset
    return Mesh.from_faces(mesh.positions, [mesh.corner_verts[s:s + k].tolist()
                                            for s, k in zip(mesh.face_starts, mesh.face_sizes)], matrix_world=m)


def both(monkeypatch, objects, cam, settings=None, keep=False):
    """The render with the skip and without it; asserts they agree."""
    settings = settings or RenderSettings("PHONG")
    settings.normals = "ANGLE"                            # smooth normals from the geometry
    on = render(objects, cam, MATERIAL, LIGHTS, settings=RenderSettings(**vars(settings)), keep=keep, threads=1)
    with monkeypatch.context() as m:
        m.setattr(render_mod, "HIDE_BACK_FACES", False)
        off = render(objects, cam, MATERIAL, LIGHTS, settings=RenderSettings(**vars(settings)), keep=keep,
                     threads=2)
    assert off.hidden == 0
    assert np.array_equal(on.rgba[..., 3], off.rgba[..., 3])              # coverage, sample for sample
    np.testing.assert_allclose(on.rgba, off.rgba, rtol=REORDERED_SUM_RTOL, atol=1e-7)
    assert np.array_equal(on.interior_object, off.interior_object)
    assert np.array_equal(on.interior_face, off.interior_face)
    assert on.samples == off.samples
    assert on.triangles + on.hidden == off.triangles
    return on, off


def camera(location=(0.3, -4.0, 1.2), target=(0, 0, 0), **kw):
    kw.setdefault("width", 160)
    kw.setdefault("height", 120)
    return Camera(matrix_world=look(location, target), **kw)


@pytest.mark.parametrize("mode,s", [("PHONG", 1), ("GOURAUD", 1), ("FLAT", 2), ("PHONG", 3)])
def test_closed_sphere_skips_its_hidden_back_faces_and_renders_the_same(monkeypatch, mode, s):
    sphere = make_uv_sphere(64, 32)
    on, off = both(monkeypatch, [SceneObject(sphere)], camera(), RenderSettings(mode, supersample=s))
    assert on.hidden > 0.4 * sphere.n_triangles
    assert on.pixels > 0.2 * 160 * 120


def test_orthographic_camera_skips_and_renders_the_same(monkeypatch):
    cam = camera(kind="ORTHOGRAPHIC", ortho_scale=3.0)
    on, _ = both(monkeypatch, [SceneObject(make_uv_sphere(48, 24))], cam)
    assert on.hidden > 0


def test_torus_and_mixed_mode(monkeypatch):
    t = torus()
    rng = np.random.default_rng(3)
    modes = rng.integers(0, 3, t.n_faces).astype(np.int8)
    cam = camera((0.5, -3.0, 2.2))
    on, _ = both(monkeypatch, [SceneObject(t, face_modes=modes)], cam, RenderSettings("MIXED"))
    assert on.hidden > 0
    on, _ = both(monkeypatch, [SceneObject(t)], cam, RenderSettings("PHONG", supersample=2))
    assert on.hidden > 0


def test_cube_with_flat_faces(monkeypatch):
    on, _ = both(monkeypatch, [SceneObject(grid_cube())], camera((2.5, -3.5, 2.0)), RenderSettings("FLAT"))
    assert on.hidden > 0
    on, _ = both(monkeypatch, [SceneObject(grid_cube())], camera((2.5, -3.5, 2.0)), RenderSettings("PHONG"))
    assert on.hidden > 0


def test_two_overlapping_closed_objects(monkeypatch):
    a = make_uv_sphere(48, 24)
    b = moved(make_uv_sphere(40, 20), offset=(0.7, -0.3, 0.2), scale=(0.8, 0.8, 0.8))
    on, _ = both(monkeypatch, [SceneObject(a), SceneObject(b)], camera())
    assert on.hidden > 0
    on, _ = both(monkeypatch, [SceneObject(b), SceneObject(a)], camera(), RenderSettings("GOURAUD", supersample=2))
    assert on.hidden > 0


def test_mirrored_object_counts_its_handedness(monkeypatch):
    """A mirror in matrix_world turns the winding over in world space: still
    outward (skipped); the flipped mesh under the same mirror is inverted."""
    sphere = make_uv_sphere(48, 24)
    mirrored = moved(sphere, scale=(-1, 1, 1))
    on, _ = both(monkeypatch, [SceneObject(mirrored)], camera())
    assert on.hidden > 0
    on, _ = both(monkeypatch, [SceneObject(flipped(mirrored))], camera())
    assert on.hidden == 0


def test_inverted_closed_mesh_is_not_skipped(monkeypatch):
    inside_out = flipped(make_uv_sphere(48, 24))
    on, off = both(monkeypatch, [SceneObject(inside_out)], camera())
    assert on.hidden == 0
    # The far, inner wall shows: its faces point at the camera.
    assert on.pixels > 0.2 * 160 * 120


def test_one_inverted_component_keeps_the_whole_object(monkeypatch):
    """An outward sphere with a small inverted sphere in front of it: the
    total volume is positive, but one component's is not."""
    big = make_uv_sphere(32, 16)
    small = flipped(make_uv_sphere(16, 8))
    pos = np.concatenate([big.positions, small.positions * 0.3 + [0, -1.8, 0]])
    faces = [big.corner_verts[s:s + k].tolist() for s, k in zip(big.face_starts, big.face_sizes)]
    faces += [(small.corner_verts[s:s + k] + big.n_vertices).tolist()
              for s, k in zip(small.face_starts, small.face_sizes)]
    both_parts = Mesh.from_faces(pos, faces)
    tv = both_parts.corner_verts[both_parts.tri_corners]
    assert not encloses_outward(tv, both_parts.positions, 1.0)
    on, _ = both(monkeypatch, [SceneObject(both_parts)], camera())
    assert on.hidden == 0


def test_open_hemisphere_seen_from_inside_is_not_skipped(monkeypatch):
    sphere = make_uv_sphere(48, 24)
    faces = [sphere.corner_verts[s:s + k].tolist() for s, k in zip(sphere.face_starts, sphere.face_sizes)
             if sphere.positions[sphere.corner_verts[s:s + k], 2].min() >= -1e-9]
    bowl = Mesh.from_faces(sphere.positions, faces)          # the upper half, open at the equator
    cam = camera((0.0, -0.3, -2.5), (0, 0, 0.5))
    on, _ = both(monkeypatch, [SceneObject(bowl)], cam)
    assert on.hidden == 0
    assert on.pixels > 0.2 * 160 * 120                    # the inside (back faces) is seen


def test_mesh_crossing_the_near_plane_is_not_skipped(monkeypatch):
    cam = camera((0.0, -1.5, 0.0), clip_start=0.8)        # the near plane cuts the sphere's front
    on, _ = both(monkeypatch, [SceneObject(make_uv_sphere(48, 24))], cam)
    assert on.hidden == 0 and on.pixels > 0


def test_object_far_outside_the_frame_is_not_skipped(monkeypatch):
    """A sphere reaching far beyond the guard band is clipped, so nothing of it is skipped."""
    big = moved(make_uv_sphere(48, 24), offset=(6.0, 0, 0), scale=(5.0, 5.0, 5.0))
    on, _ = both(monkeypatch, [SceneObject(big), SceneObject(make_uv_sphere(32, 16))], camera((0, -6, 0)))
    assert 0 < on.hidden < make_uv_sphere(32, 16).n_triangles


def test_camera_inside_a_closed_sphere_sees_its_inside(monkeypatch):
    cam = camera((0.0, 0.0, 0.0), (0, 1, 0), lens=20, clip_start=0.05)
    on, _ = both(monkeypatch, [SceneObject(make_uv_sphere(48, 24))], cam)
    assert on.hidden == 0
    assert (on.rgba[..., 3] == 1).all()


def test_relighting_a_kept_render_with_skipped_faces(monkeypatch):
    sphere = make_uv_sphere(48, 24)
    on, off = both(monkeypatch, [SceneObject(sphere)], camera(), keep=True)
    assert on.hidden > 0
    lights = [Light("POINT", position=(-2.0, -3.0, 0.5))]
    a = on.surface.relight(MATERIAL, lights, camera().viewer())
    b = off.surface.relight(MATERIAL, lights, camera().viewer())
    assert np.array_equal(a[..., 3], b[..., 3])
    np.testing.assert_allclose(a, b, rtol=REORDERED_SUM_RTOL, atol=1e-7)
    fresh = render([SceneObject(sphere)], camera(), MATERIAL, lights, settings=RenderSettings(normals="ANGLE"))
    np.testing.assert_allclose(a, fresh.rgba, rtol=REORDERED_SUM_RTOL, atol=1e-7)


def _tv(faces):
    return np.asarray(faces, np.int64)


def test_encloses_outward_against_hand_made_cases():
    tetra = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], float)
    closed = _tv([[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]])
    vol = np.dot(np.cross(tetra[1] - tetra[0], tetra[2] - tetra[0]), tetra[3] - tetra[0])
    assert vol > 0
    assert encloses_outward(closed, tetra, 1.0)
    assert not encloses_outward(closed[:, ::-1], tetra, 1.0)              # inverted
    assert encloses_outward(closed[:, ::-1], tetra, -1.0)                 # inverted by a mirror, then back
    assert not encloses_outward(closed[:3], tetra, 1.0)                   # open
    bad = closed.copy()
    bad[0] = bad[0][::-1]
    assert not encloses_outward(bad, tetra, 1.0)                          # one triangle the other way
    assert not encloses_outward(np.concatenate([closed, closed]), tetra, 1.0)   # every edge four times
    fin = np.concatenate([closed, _tv([[0, 1, 4], [1, 0, 4]])])           # a two-sided fin on edge 0-1
    assert not encloses_outward(fin, np.concatenate([tetra, [[0.5, -1, 0]]]), 1.0)
    assert not encloses_outward(np.concatenate([closed, _tv([[0, 0, 1]])]), tetra, 1.0)   # a repeated vertex
    flat = tetra.copy()
    flat[3] = [0.2, 0.2, 0.0]                                              # zero volume
    assert not encloses_outward(closed, flat, 1.0)
    assert not encloses_outward(closed, np.where(tetra == 1, np.nan, tetra), 1.0)
    # Two tetrahedra sharing only vertex 0, the second a point reflection of
    # the first (so inverted), smaller: the total volume is positive, the
    # second component's is not; components are joined across edges only.
    pos = np.concatenate([tetra, -0.5 * tetra[1:]])
    other = np.array([0, 4, 5, 6])[closed]
    assert not encloses_outward(np.concatenate([closed, other]), pos, 1.0)
    assert encloses_outward(np.concatenate([closed, other[:, ::-1]]), pos, 1.0)


@pytest.mark.parametrize("chunk", [7, 1000])
def test_chunked_passes_skip_and_render_as_without_the_skip(monkeypatch, chunk):
    # The facing, far-plane and hidden-back-face passes run in chunks of
    # SCREEN_CHUNK triangles: with chunks that split the mesh (7: not a divisor
    # of its count; 1000: a few) the skip still leaves the image of the render
    # that rasterizes every triangle, and every chunk finds its hidden faces.
    sphere = make_uv_sphere(64, 32)
    whole = render([SceneObject(sphere)], camera(), MATERIAL, LIGHTS, threads=1,
                   settings=RenderSettings("PHONG", normals="ANGLE"))
    monkeypatch.setattr(render_mod, "SCREEN_CHUNK", chunk)
    assert sphere.n_triangles % chunk and sphere.n_triangles > 3 * chunk
    two = [SceneObject(sphere), SceneObject(moved(sphere, (1.6, 1.0, 0.3), (0.7, 0.7, 0.7)))]
    on, off = both(monkeypatch, two, camera())
    on1, _ = both(monkeypatch, [SceneObject(sphere)], camera())
    assert on1.hidden == whole.hidden > 0.4 * sphere.n_triangles
    assert np.array_equal(on1.rgba, whole.rgba)
    assert on.hidden > 0.8 * sphere.n_triangles


@pytest.mark.parametrize("kind", ["PERSPECTIVE", "ORTHOGRAPHIC"])
@pytest.mark.parametrize("handed", [1.0, -1.0])
def test_the_passs_facing_is_the_camera_space_test(kind, handed):
    """The pass reads facing from the screen area; on every triangle it must
    agree with the camera-space test (render._camera_back), including the
    nearly edge-on ones and those reaching past the guard band or behind
    the camera, where it takes that test itself."""
    rng = np.random.default_rng(7)
    cam = camera(kind=kind, width=320, height=200)
    n = 20000
    centre = rng.uniform(-3, 3, (n, 1, 3)) + np.array([0.0, 0.0, 0.0])
    size = 10.0 ** rng.uniform(-6, 0.5, (n, 1, 1))
    tris = centre + size * rng.normal(size=(n, 3, 3))
    # A third nearly edge-on: the third vertex close to the plane through the
    # eye (perspective) or parallel to the view (orthographic) and the edge.
    k = n // 3
    eye = cam.matrix_world[:3, 3]
    axis = cam.matrix_world[:3, 2]
    for i in range(k):
        p0, p1 = tris[i, 0], tris[i, 1]
        d = (p0 - eye) if kind == "PERSPECTIVE" else axis
        along = rng.uniform(-1, 1) * (p1 - p0) + rng.uniform(-1, 1) * d * size[i, 0, 0]
        tris[i, 2] = p0 + along + rng.normal() * 1e-13 * np.linalg.norm(along) * np.cross(d, p1 - p0)
    positions = tris.reshape(-1, 3)
    tv = np.arange(3 * n).reshape(n, 3)
    cols = render_mod._camera_columns(cam, positions)
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        verts = render_mod._vertex_columns(cam, positions, 1)
    scan = render_mod._scan(tv, verts, cam, 1, handed, False, None)
    expect = render_mod._camera_back([np.take(c, tv) for c in cols], cam, handed)
    assert scan.whole.any() and (~scan.whole).any()
    assert np.array_equal(scan.back, expect)


@pytest.mark.parametrize("graph", ["random", "paths"])
def test_components_against_a_breadth_first_search(graph):
    rng = np.random.default_rng(3)
    n = 400
    if graph == "random":
        u, v = rng.integers(0, n, 300), rng.integers(0, n, 300)
    else:                                                  # long chains: many jumps to the roots
        u = np.concatenate([np.arange(0, 199), np.arange(201, 399)])
        v = u + 1
        u, v = np.concatenate([u, [5]]), np.concatenate([v, [390]])
    label = render_mod._components(u.astype(np.int64), v.astype(np.int64), n)
    adj = [[] for _ in range(n)]
    for a, b in zip(u.tolist(), v.tolist()):
        adj[a].append(b)
        adj[b].append(a)
    expect = np.full(n, -1)
    for start in range(n):
        if expect[start] >= 0:
            continue
        expect[start], todo = start, [start]
        while todo:
            for m in adj[todo.pop()]:
                if expect[m] < 0:
                    expect[m] = start
                    todo.append(m)
    assert np.array_equal(label, expect)                   # each the smallest node of its component


def test_components_over_faces_give_the_same_verdict():
    """encloses_outward with the triangles' faces as groups (fewer nodes for
    the components) decides as it does over the triangles."""
    for mesh in (torus(), grid_cube(4), make_uv_sphere(24, 12)):
        tv = mesh.corner_verts[mesh.tri_corners]
        for t, handed in ((tv, 1.0), (tv[:, ::-1], 1.0), (tv[:, ::-1], -1.0)):
            assert encloses_outward(t, mesh.positions, handed, mesh.tri_faces) == \
                encloses_outward(t, mesh.positions, handed)
        # Two parts, one inverted: each part a component of its own, over faces too.
        other = moved(mesh, (5, 0, 0))
        both_tv = np.concatenate([tv, other.corner_verts[other.tri_corners][:, ::-1] + len(mesh.positions)])
        pos = np.concatenate([mesh.positions, other.positions])
        faces = np.concatenate([mesh.tri_faces, other.tri_faces + mesh.n_faces])
        assert not encloses_outward(both_tv, pos, 1.0, faces)
        assert not encloses_outward(both_tv, pos, 1.0)


def with_edges(mesh, flip=False):
    """``mesh`` with Blender's kind of edges: each corner's edge to the next
    corner of its face, the edges' vertices in (min, max) order (or the
    other way with ``flip``, as Blender may store them)."""
    starts, sizes, cv = mesh.face_starts, mesh.face_sizes, mesh.corner_verts
    nxt = np.arange(len(cv)) + 1
    nxt[starts + sizes - 1] = starts
    a, b = cv, cv[nxt]
    n = len(mesh.positions)
    key = np.minimum(a, b).astype(np.int64) * n + np.maximum(a, b)
    uniq, corner_edges = np.unique(key, return_inverse=True)
    edge_verts = np.stack([uniq // n, uniq % n], axis=1)
    if flip:
        edge_verts = edge_verts[:, ::-1]
    m = Mesh(mesh.positions, mesh.corner_verts, mesh.face_starts, mesh.face_sizes, mesh.tri_corners,
             mesh.tri_faces, corner_edges=corner_edges, edge_verts=edge_verts)
    return m


def _joined(a, b):
    return Mesh(np.concatenate([a.positions, b.positions]),
                np.concatenate([a.corner_verts, b.corner_verts + len(a.positions)]),
                np.concatenate([a.face_starts, b.face_starts + a.n_corners]),
                np.concatenate([a.face_sizes, b.face_sizes]),
                np.concatenate([a.tri_corners, b.tri_corners + a.n_corners]),
                np.concatenate([a.tri_faces, b.tri_faces + a.n_faces]))


def test_the_closed_surface_test_by_blenders_edges_decides_as_the_sorted_one():
    """With the mesh's edges (Blender's corner edges) the test counts and
    scatters instead of sorting; on closed, inverted, open, mirrored-in-part
    and non-manifold meshes it decides as encloses_outward does."""
    cases = {"torus": torus(), "cube": grid_cube(4), "sphere": make_uv_sphere(24, 12)}
    cases["inverted"] = flipped(cases["torus"])
    cases["open"] = Mesh.from_faces(cases["cube"].positions,
                                    [cases["cube"].corner_verts[s:s + n].tolist() for s, n in
                                     zip(cases["cube"].face_starts[1:], cases["cube"].face_sizes[1:])])
    cases["one part inverted"] = _joined(cases["sphere"], flipped(moved(cases["torus"], (5, 0, 0))))
    cases["two parts"] = _joined(cases["sphere"], moved(cases["torus"], (5, 0, 0)))
    cases["doubled"] = _joined(cases["sphere"], cases["sphere"])          # every edge four times, once merged
    doubled = cases["doubled"]
    cases["doubled"] = Mesh(doubled.positions[:len(cases["sphere"].positions)],
                            doubled.corner_verts % len(cases["sphere"].positions), doubled.face_starts,
                            doubled.face_sizes, doubled.tri_corners, doubled.tri_faces)
    t = cases["torus"]
    faces = [t.corner_verts[s:s + n].tolist() for s, n in zip(t.face_starts, t.face_sizes)]
    faces[7] = faces[7][::-1]
    cases["one face turned"] = Mesh.from_faces(t.positions, faces)
    verdicts = {}
    for name, mesh in cases.items():
        tv = mesh.corner_verts[mesh.tri_corners]
        expect = encloses_outward(tv, mesh.positions, 1.0)
        for flip in (False, True):
            got = render_mod.encloses_outward_by_edges(with_edges(mesh, flip), tv)
            assert got == expect, (name, flip)
        verdicts[name] = expect
    assert verdicts == {"torus": True, "cube": True, "sphere": True, "inverted": False, "open": False,
                        "one part inverted": False, "two parts": True, "doubled": False,
                        "one face turned": False}


def test_the_vertex_columns_are_the_camera_space_points_and_the_frame_distances(monkeypatch):
    """The render's per-vertex columns (render._camera_columns,
    _inside_frame, Camera.project_columns) against Camera.to_camera, the
    guard band's plane distances and Camera.project_camera."""
    rng = np.random.default_rng(11)
    cam = camera(width=320, height=200)
    points = rng.uniform(-8, 8, (5000, 3))
    points[:5] = [np.nan, 0, 0], [np.inf, 0, 0], cam.matrix_world[:3, 3], [0, 0, 1e30], [1, 1, 1]
    cols = render_mod._camera_columns(cam, points)
    with np.errstate(invalid="ignore", over="ignore"):
        ref = cam.to_camera(points)
        np.testing.assert_allclose(np.stack(cols, axis=1), ref, rtol=1e-12, atol=1e-12)
        inside = render_mod._inside_frame(cols, cam, 2)
        distances = render_mod._frame_distances(np.stack(cols, axis=1), cam, 2)
        assert np.array_equal(inside, np.all(distances >= 0, axis=1))
        assert inside.any() and (~inside).any()
        np.testing.assert_array_equal(np.stack(cam.project_columns(*cols), axis=1),
                                      cam.project_camera(np.stack(cols, axis=1)))
        # The render's pass in chunks (render._vertex_columns): the same bits, and the columns made
        # again for any vertices are those of the whole array.
        monkeypatch.setattr(render_mod, "SCREEN_CHUNK", 777)
        verts = render_mod._vertex_columns(cam, points, 2)
        px, py, depth = cam.project_columns(*cols)
        for got, want in ((verts.px, px * 2), (verts.py, py * 2), (verts.depth, depth), (verts.inside, inside),
                          (verts.finite, np.all(np.isfinite(np.stack(cols)), axis=0)),
                          (verts.far, -cols[2] > cam.clip_end)):
            np.testing.assert_array_equal(got, want)
        at = rng.integers(0, len(points), (40, 3))
        for got, col in zip(verts.camera_columns(at), cols):
            np.testing.assert_array_equal(got, col[at])
