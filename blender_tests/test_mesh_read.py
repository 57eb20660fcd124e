"""The bulk read of a Blender mesh (``addon.blender_io``) gives exactly what
Blender's item-by-item properties give: positions, corners, faces, the
triangulation (``loop_triangles``), each triangle's face, Blender's own
normals, and the shadow occluders' world triangles.

The bulk read takes faster paths (index properties read into unsigned
buffers, face sizes from the face starts, the triangles' vertices through
the corners); the reference here is the plain Python attribute of each
item (``MeshLoopTriangle.loops``, ``MeshPolygon.loop_total``,
``MeshVertex.normal``, ...), another code path in Blender. The meshes mix
every kind of face Blender triangulates differently: flat, concave,
bow-tie, non-planar and degenerate quads, triangles and n-gons, smooth,
flat and mixed, with and without modifiers.
"""

import importlib

import numpy as np
import pytest

import bpy

# Quads of every shape: flat, concave (a dart, both ways round), bow-tie,
# non-planar, and degenerate (collinear corners, coincident corners, a point).
QUADS = [
    [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)],
    [(0, 0, 0), (1, 0.3, 0), (2, 0, 0), (1, 2, 0)],
    [(1, 0.3, 0), (2, 0, 0), (1, 2, 0), (0, 0, 0)],
    [(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)],
    [(0, 0, 0), (1, 0, 0.7), (1, 1, 0), (0, 1, 0.7)],
    [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)],
    [(0, 0, 0), (0, 0, 0), (1, 0, 0), (0, 1, 0)],
    [(0.5, 0.5, 0.5)] * 4,
]
TRIANGLES = [[(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 0, 0), (1, 1, 1), (2, 2, 2)]]
NGONS = [
    [(np.cos(a), np.sin(a), 0) for a in np.linspace(0, 2 * np.pi, 6)[:-1]],            # convex pentagon
    [(0, 0, 0), (2, 0, 0), (2, 2, 0), (1, 0.5, 0), (0, 2, 0)],                         # concave pentagon
    [(np.cos(a) * (1 + (i % 2)), np.sin(a) * (1 + (i % 2)), 0.2 * (i % 3))              # non-planar star
     for i, a in enumerate(np.linspace(0, 2 * np.pi, 9)[:-1])],
]


def _io(extension):
    return importlib.import_module(f"{extension.__name__}.addon.blender_io")


def _object(name, faces, shade="SMOOTH", modifiers=(), location=(0, 0, 0), scale=(1, 1, 1)):
    """A mesh object of the given faces (each a list of points), each face
    shifted so that none overlaps another. The vertices are numbered
    backwards, so that no corner has its vertex's index."""
    verts, polys = [], []
    for i, face in enumerate(faces):
        polys.append(list(range(len(verts), len(verts) + len(face))))
        verts.extend((x + 3.0 * i, y, z) for x, y, z in face)
    n = len(verts)
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts[::-1], [], [[n - 1 - v for v in poly] for poly in polys])
    me.update()
    if shade == "SMOOTH":
        me.shade_smooth()
    elif shade == "FLAT":
        me.shade_flat()
    else:                                    # smooth with one flat face: Blender keeps corner normals
        me.shade_smooth()
        me.polygons[0].use_smooth = False
    obj = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(obj)
    obj.location, obj.scale = location, scale
    obj.rotation_euler = (0.3, -0.5, 0.9)
    for kind in modifiers:
        mod = obj.modifiers.new(kind.title(), kind)
        if kind == "SUBSURF":
            mod.levels = 1
        elif kind == "ARRAY":
            mod.count = 3
    return obj


def _items(collection, attr, dtype):
    """``attr`` of every item of ``collection``, read one item at a time."""
    return np.array([getattr(item, attr) if np.ndim(getattr(item, attr)) == 0 else tuple(getattr(item, attr))
                     for item in collection], dtype=dtype)


CASES = {
    "quads and triangles, smooth": dict(faces=QUADS + TRIANGLES),
    "quads, triangles and n-gons, flat": dict(faces=QUADS + NGONS + TRIANGLES, shade="FLAT"),
    "n-gons first, smooth and flat": dict(faces=NGONS + QUADS, shade="MIXED"),
    "after modifiers": dict(faces=QUADS[:5] + NGONS + TRIANGLES, modifiers=("SUBSURF", "MIRROR", "ARRAY")),
    "after modifiers, flat": dict(faces=QUADS + NGONS, shade="FLAT", modifiers=("MIRROR", "TRIANGULATE")),
}


@pytest.mark.parametrize("lazy_faces", [False, True])
@pytest.mark.parametrize("case", sorted(CASES))
def test_bulk_read_equals_blenders_items(extension, empty_scene, case, lazy_faces):
    io = _io(extension)
    obj = _object("Read", **CASES[case])
    depsgraph = bpy.context.evaluated_depsgraph_get()
    with io.EvaluatedMesh(obj, depsgraph, lazy_faces=lazy_faces, read_edges=True) as (mesh, me):
        n_t = len(me.loop_triangles)
        np.testing.assert_array_equal(mesh.corner_edges, _items(me.loops, "edge_index", np.int64))
        assert mesh.edge_count == len(me.edges)
        # Each corner's edge joins its vertex and the next corner's, as the closed-surface test counts on.
        edge_verts = _items(me.edges, "vertices", np.int64).reshape(-1, 2)
        cv, starts = _items(me.loops, "vertex_index", np.int64), _items(me.polygons, "loop_start", np.int64)
        sizes = _items(me.polygons, "loop_total", np.int64)
        nxt = np.arange(len(cv)) + 1
        nxt[starts + sizes - 1] = starts
        ends = np.sort(edge_verts[mesh.corner_edges], axis=1)
        np.testing.assert_array_equal(ends, np.sort(np.stack([cv, cv[nxt]], axis=1), axis=1))
        assert n_t == len(me.loops) - 2 * len(me.polygons) > 0
        np.testing.assert_array_equal(mesh.positions, _items(me.vertices, "co", np.float32))
        np.testing.assert_array_equal(mesh.corner_verts, _items(me.loops, "vertex_index", np.int64))
        np.testing.assert_array_equal(mesh.face_starts, _items(me.polygons, "loop_start", np.int64))
        np.testing.assert_array_equal(mesh.face_sizes, _items(me.polygons, "loop_total", np.int64))
        np.testing.assert_array_equal(mesh.tri_corners, _items(me.loop_triangles, "loops", np.int64))
        np.testing.assert_array_equal(mesh.tri_faces, _items(me.loop_triangles, "polygon_index", np.int64))
        if me.normals_domain == "POINT":
            assert mesh.corner_normals is None
            np.testing.assert_array_equal(mesh.vertex_normals, _items(me.vertices, "normal", np.float32))
        else:
            assert mesh.vertex_normals is None
            np.testing.assert_array_equal(mesh.corner_normals, _items(me.loops, "normal", np.float32))


def test_cases_cover_the_normal_domains_and_faces(extension, empty_scene):
    """The meshes above reach each domain of Blender's normals, and quads, triangles and n-gons."""
    seen, sizes = set(), set()
    for case in CASES.values():
        obj = _object("Case", **case)
        me = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        seen.add(me.normals_domain)
        sizes |= set(_items(me.polygons, "loop_total", np.int64).tolist())
    assert seen == {"POINT", "FACE", "CORNER"}
    assert {3, 4, 5, 8} <= sizes


def test_reads_of_one_object_nest(extension, empty_scene):
    """A read inside another of the same object (the shadows' occluders
    inside a shade's read, whose faces come on first use) shares the outer
    read's temporary copy: the outer one can still read its faces after the
    inner one ends; the copy goes with the outer one."""
    io = _io(extension)
    obj = _object("Nested", QUADS + NGONS, modifiers=("SUBSURF",))
    depsgraph = bpy.context.evaluated_depsgraph_get()
    with io.EvaluatedMesh(obj, depsgraph, lazy_faces=True) as (mesh, me):
        occluders = io.scene_occluders(bpy.context.scene, depsgraph)
        with io.EvaluatedMesh(obj, depsgraph) as (inner, me_inner):
            assert me_inner == me
        assert len(occluders) == mesh.n_triangles > 0
        np.testing.assert_array_equal(mesh.face_sizes, _items(me.polygons, "loop_total", np.int64))
        assert io._COPIES
    assert not io._COPIES


def test_occluders_equal_blenders_items(extension, empty_scene):
    io = _io(extension)
    scene = bpy.context.scene
    a = _object("A", QUADS + NGONS + TRIANGLES, modifiers=("SUBSURF", "MIRROR"), location=(1, 2, 3), scale=(2, 1, 0.5))
    b = _object("B", QUADS[:4], shade="FLAT", location=(-4, 0, 1))
    c = _object("NoShadow", TRIANGLES)
    c.visible_shadow = False
    depsgraph = bpy.context.evaluated_depsgraph_get()
    expected = []
    for obj in (a, b):
        ob_eval = obj.evaluated_get(depsgraph)
        me = ob_eval.data
        me.calc_loop_triangles()
        m = np.array([list(row) for row in ob_eval.matrix_world], dtype=np.float64)
        world = _items(me.vertices, "co", np.float64) @ m[:3, :3].T + m[:3, 3]
        expected.append(world[_items(me.loop_triangles, "vertices", np.int64)])
    expected = np.concatenate(expected)
    got = io.scene_occluders(scene, depsgraph)
    assert got.shape == expected.shape == (len(expected), 3, 3)
    tolerances = importlib.import_module(f"{extension.__name__}.lib_shading.tolerances")
    np.testing.assert_allclose(got, expected, rtol=tolerances.REORDERED_SUM_RTOL, atol=1e-12)
    # In Edit Mode the occluders come from a temporary copy of the evaluated mesh: the same triangles.
    bpy.context.view_layer.objects.active = b
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        in_edit = io.scene_occluders(scene, bpy.context.evaluated_depsgraph_get())
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    np.testing.assert_allclose(in_edit, expected, rtol=tolerances.REORDERED_SUM_RTOL, atol=1e-12)


@pytest.mark.parametrize("primitive", ["uv_sphere", "cube", "torus", "monkey", "grid", "cylinder"])
def test_the_closed_surface_test_by_blenders_edges_decides_as_by_sorting(extension, empty_scene, primitive):
    """The render's closed-surface test on Blender's own edges decides as
    the sorted test on the triangles alone, on closed and open primitives,
    and with one face turned over."""
    render = importlib.import_module(f"{extension.__name__}.lib_shading.render")
    getattr(bpy.ops.mesh, f"primitive_{primitive}_add")()
    obj = bpy.context.active_object
    verdicts = []
    for turned in (False, True):
        if turned:
            import bmesh

            bm = bmesh.new()
            bm.from_mesh(obj.data)
            bm.faces.ensure_lookup_table()
            bm.faces[3].normal_flip()
            bm.to_mesh(obj.data)
            bm.free()
            obj.data.update()
        with _io(extension).EvaluatedMesh(obj, bpy.context.evaluated_depsgraph_get(), read_edges=True) as (mesh, _):
            assert mesh.corner_edges is not None
            tv = mesh.corner_verts[mesh.tri_corners]
            expect = render.encloses_outward(tv, mesh.positions, 1.0)
            assert render.encloses_outward_by_edges(mesh, tv) == expect
            verdicts.append(expect)
    closed = primitive in ("uv_sphere", "cube", "torus", "cylinder")
    assert verdicts == [closed, False]
