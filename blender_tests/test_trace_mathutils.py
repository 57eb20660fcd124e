"""The ray engine against an independent one: Blender's own BVH
(``mathutils.bvhtree.BVHTree``, C code), on the same rays in a scene of
Suzanne (subdivided) over a ground plane."""

import importlib

import bpy
import numpy as np
from mathutils import Vector
from mathutils.bvhtree import BVHTree

from conftest import EXTENSION_MODULE


def suzanne_over_plane(level=2):
    """World-space triangles ``(t, 3, 3) float64`` of a subdivided Suzanne over a plane (in the current,
    empty, scene)."""
    bpy.ops.mesh.primitive_monkey_add(rotation=(0.3, 0.1, 0.7))
    mod = bpy.context.active_object.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = level
    bpy.ops.mesh.primitive_plane_add(size=8, location=(0, 0, -1.1))
    dg = bpy.context.evaluated_depsgraph_get()
    out = []
    for ob in bpy.context.scene.objects:
        me = ob.evaluated_get(dg).to_mesh()
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        m = np.array(ob.matrix_world)
        co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        tv = np.empty(len(me.loop_triangles) * 3, np.int32)
        me.loop_triangles.foreach_get("vertices", tv)
        out.append(co[tv.reshape(-1, 3)])
        ob.evaluated_get(dg).to_mesh_clear()
    return np.concatenate(out)


def test_closest_and_shadow_hits_agree_with_blender_bvhtree(empty_scene, extension):
    bvh = importlib.import_module(EXTENSION_MODULE + ".lib_shading.bvh")
    trace = importlib.import_module(EXTENSION_MODULE + ".lib_shading.trace")
    tri = suzanne_over_plane()
    b = bvh.build(tri)
    local = (tri - b.origin).astype(np.float32)
    tree = BVHTree.FromPolygons([tuple(v) for v in local.reshape(-1, 3).astype(np.float64)],
                                [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(len(local))], epsilon=0.0)
    rng = np.random.default_rng(7)
    n = 20000
    # Shadow rays from random surface points to a point light (offset origins).
    k = rng.integers(0, len(tri), n)
    uv = rng.random((n, 2))
    uv = np.where(uv.sum(1, keepdims=True) > 1, 1 - uv, uv)
    T = local[k].astype(np.float64)
    p = T[:, 0] + uv[:, :1] * (T[:, 1] - T[:, 0]) + uv[:, 1:] * (T[:, 2] - T[:, 0])
    ng = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    ng /= np.linalg.norm(ng, axis=1, keepdims=True)
    light = (np.array([1.5, -2.0, 3.5]) - b.origin).astype(np.float32)
    ng = np.where(((ng * (light - p)).sum(1) < 0)[:, None], -ng, ng)
    o = trace.offset_ray_origin(p.astype(np.float32), ng.astype(np.float32))
    d = (light - o).astype(np.float32)
    occ = trace.intersect_p(b, o, d, np.float32(1.0))
    # Random rays through the scene for the closest hit.
    o2 = (rng.uniform(-3, 3, (n, 3))).astype(np.float32)
    d2 = rng.normal(size=(n, 3)).astype(np.float32)
    hits = trace.intersect(b, o2, d2)

    ref_occ = np.zeros(n, bool)
    ref_t = np.full(n, np.inf)
    for i in range(n):
        L = Vector(d[i].astype(np.float64))
        dist = L.length
        loc, _, _, _ = tree.ray_cast(Vector(o[i].astype(np.float64)), L / dist, dist)
        ref_occ[i] = loc is not None
        D = Vector(d2[i].astype(np.float64))
        loc, _, _, t = tree.ray_cast(Vector(o2[i].astype(np.float64)), D.normalized())
        if loc is not None:
            ref_t[i] = t / D.length
    assert 0.2 < occ.mean() < 0.9                     # both kinds of answer occur
    assert np.mean(occ == ref_occ) >= 0.9999, f"shadow rays differ on {(occ != ref_occ).sum()} of {n}"
    gap = np.abs(np.where(hits.hit & np.isfinite(ref_t), ref_t - hits.t, 0.0))
    same = (np.isfinite(ref_t) == hits.hit) & (gap <= 1e-4 * np.maximum(1, np.nan_to_num(ref_t, posinf=1)))
    assert hits.hit.mean() > 0.3
    assert same.mean() >= 0.9999, f"closest hits differ on {(~same).sum()} of {n}"
