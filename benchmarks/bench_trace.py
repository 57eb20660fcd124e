"""Benchmark: shadow rays through the ray engine (lib_shading.bvh, lib_shading.trace).

The scene: Suzanne at subdivision level 3 over a ground plane (about 63k
triangles), one point light; the rays go from random surface points (offset
by the engine's rule) to the light. Prints, in one run:

- the BVH build: seconds, seconds per million triangles, bytes per triangle,
  depth and references (split large triangles), also on a million triangles;
- shadow rays per second through ``trace.intersect_p`` (1 and 2 threads), and
  eye rays (closest hit) through ``trace.intersect``; where the time goes (inner nodes, triangle tests; node visits and triangle
  tests per ray);
- the same rays through Blender's ``mathutils.bvhtree`` in a Python loop,
  trimesh's NumPy intersector (few rays: it is slow) and Embree through the
  ``embreex`` wheel (one call), with the ratio of each to ours; an engine not
  installed is reported missing.

Each figure is the best of ``--repeat`` runs (the machine may be shared; the
load average is printed). Writes its section of docs/performance.md.

Run: python benchmarks/bench_trace.py [--rays N] [--repeat R] [--no-write]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from lib_shading import bvh as bvh_mod  # noqa: E402
from lib_shading import trace  # noqa: E402

LIGHT = np.array([2.0, -2.5, 4.0])


def suzanne_scene() -> np.ndarray:
    """World triangles ``(t, 3, 3) float64``: Suzanne (subdivision 3) over a 10 x 10 plane."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_monkey_add()
    mod = bpy.context.active_object.modifiers.new("Subdivision", "SUBSURF")
    mod.levels = mod.render_levels = 3
    bpy.ops.mesh.primitive_plane_add(size=10, location=(0, 0, -1.2))
    dg = bpy.context.evaluated_depsgraph_get()
    out = []
    for ob in bpy.context.scene.objects:
        ev = ob.evaluated_get(dg)
        me = ev.to_mesh()
        me.calc_loop_triangles()
        co = np.empty(len(me.vertices) * 3, np.float32)
        me.vertices.foreach_get("co", co)
        m = np.array(ob.matrix_world)
        co = co.reshape(-1, 3) @ m[:3, :3].T + m[:3, 3]
        tv = np.empty(len(me.loop_triangles) * 3, np.int32)
        me.loop_triangles.foreach_get("vertices", tv)
        out.append(co[tv.reshape(-1, 3)])
        ev.to_mesh_clear()
    return np.concatenate(out).astype(np.float64)


def suzanne_mesh():
    """The scene's Suzanne (subdivision 3, smooth) as a ``lib_shading`` Mesh with its UV map (bulk reads)."""
    import bpy

    from lib_shading.geometry import Mesh

    ob = bpy.data.objects["Suzanne"]
    for poly in ob.data.polygons:
        poly.use_smooth = True
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    me = ev.to_mesh()
    me.calc_loop_triangles()

    def get(coll, attr, n, w, dt):
        buf = np.empty(n * w, dt)
        coll.foreach_get(attr, buf)
        return buf.reshape(n, w) if w > 1 else buf

    nv, nc, nf, nt = len(me.vertices), len(me.loops), len(me.polygons), len(me.loop_triangles)
    mesh = Mesh(get(me.vertices, "co", nv, 3, np.float32).astype(np.float64),
                get(me.loops, "vertex_index", nc, 1, np.int64), get(me.polygons, "loop_start", nf, 1, np.int64),
                get(me.polygons, "loop_total", nf, 1, np.int64),
                get(me.loop_triangles, "loops", nt, 3, np.int64), get(me.loop_triangles, "polygon_index", nt, 1,
                                                                       np.int64),
                corner_normals=get(me.corner_normals, "vector", nc, 3, np.float32).astype(np.float64),
                uv=get(me.uv_layers.active.uv, "vector", nc, 2, np.float32).astype(np.float64),
                matrix_world=np.array(ob.matrix_world))
    return mesh


def cycles_bake(n):
    """Cycles' DIFFUSE bake (direct light, 1 sample, CPU) of Suzanne at ``n``^2: seconds."""
    import bpy

    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    ob = bpy.data.objects["Suzanne"]
    mat = bpy.data.materials.new("Bake")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    ob.data.materials.append(mat)
    img = bpy.data.images.new("Bake", n, n, alpha=True, float_buffer=True)
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    mat.node_tree.nodes.active = tex
    bpy.ops.object.select_all(action="DESELECT")
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    t0 = time.perf_counter()
    res = bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT", "COLOR"}, target="IMAGE_TEXTURES", margin=16,
                              use_clear=True)
    seconds = time.perf_counter() - t0
    if res != {"FINISHED"}:
        raise SystemExit(f"cycles bake failed: {res}")
    return seconds


def texture_lines(tri, repeat):
    """Shadowed PHONG 1024^2 of Suzanne against Cycles' 1-sample DIFFUSE direct bake."""
    import bpy

    from lib_shading import bake, shadows
    from lib_shading.lighting import Light, Material, ShadeOptions

    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    bpy.context.scene.collection.objects.link(light)
    light.location = tuple(LIGHT)
    light.data.shadow_soft_size = 0.0
    mesh = suzanne_mesh()
    mat = Material(ka=0.0, kd=0.8, ks=0.0)
    lights = [Light("POINT", position=LIGHT)]
    n = 1024
    t_off, off = best(lambda: bake.bake_texture(mesh, "PHONG", mat, lights, None, resolution=n, margin=16), repeat)
    sh = {}

    def on():
        sh["s"] = shadows.Shadows(tri)
        return bake.bake_texture(mesh, "PHONG", mat, lights, None, options=ShadeOptions(shadows=sh["s"]),
                                 resolution=n, margin=16)

    t_on, res = best(on, repeat)
    t_cy = cycles_bake(n)
    c = sh["s"].counts()
    # Live relighting: the kept samples and the kept visibility (Shadows(keep=True)).
    kept = shadows.Shadows(tri, keep=True)
    buf = bake.bake_texture(mesh, "PHONG", mat, lights, None, options=ShadeOptions(shadows=kept), resolution=n,
                            margin=16, keep=True).surface
    buf.relight(mat, lights, None, ShadeOptions(shadows=kept))            # the kept samples' own order, once
    other = Material(ka=0.0, kd=0.5, ks=0.0)
    t_coef, _ = best(lambda: buf.relight(other, lights, None, ShadeOptions(shadows=kept)), repeat)
    moves = iter(range(1000))

    def move():
        k = next(moves)
        moved = [Light("POINT", position=LIGHT + np.array([0.05 * (k + 1), 0.0, 0.0]))]
        return buf.relight(mat, moved, None, ShadeOptions(shadows=kept))

    t_move, _ = best(move, repeat)
    print(f"live, {n}^2 with shadows: a coefficient change relights in {t_coef:.3f} s (no ray), "
          f"a moved light in {t_move:.2f} s")
    print(f"texture PHONG {n}^2: ours without shadows {t_off:.2f} s, with shadows {t_on:.2f} s "
          f"({c['traced']} rays traced, {c['skipped']} skipped); Cycles DIFFUSE direct 1 sample {t_cy:.2f} s")
    return [
        "",
        f"Texture, PHONG {n}² of the scene's Suzanne (Kd only, the point light), through `bake.bake_texture` "
        f"with the BVH build: without shadows {t_off:.2f} s; with ray-traced shadows {t_on:.2f} s "
        f"({c['traced']} shadow rays traced, {c['skipped']} skipped as facing away); Cycles' DIFFUSE bake "
        f"(direct light, 1 sample, CPU, margin 16), which traces shadows too: {t_cy:.2f} s. Cycles / ours with "
        f"shadows: {t_cy / t_on:.2f}x (goal 1.5x: {'met' if t_cy / t_on >= 1.5 else 'not met'}).",
        "",
        f"Live relighting of that texture with shadows (the kept samples and visibility, `Shadows(keep=True)`): "
        f"a coefficient change {t_coef:.3f} s with no ray; a moved light {t_move:.2f} s, all of it the light's "
        f"shadow rays again (goal 0.5 s: {'met' if t_move <= 0.5 else 'not met'}).",
    ], (t_on, t_cy)


def shadow_rays(b, tri, n, rng):
    """Offset rays from ``n`` random surface points to LIGHT (local frame), t_max 1."""
    k = rng.integers(0, len(tri), n)
    uv = rng.random((n, 2))
    uv = np.where(uv.sum(1, keepdims=True) > 1, 1 - uv, uv)
    T = tri[k] - b.origin
    p = T[:, 0] + uv[:, :1] * (T[:, 1] - T[:, 0]) + uv[:, 1:] * (T[:, 2] - T[:, 0])
    ng = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
    ng /= np.maximum(np.linalg.norm(ng, axis=1, keepdims=True), 1e-30)
    light = (LIGHT - b.origin).astype(np.float32)
    ng = np.where(((ng * (light - p)).sum(1) < 0)[:, None], -ng, ng)
    o = trace.offset_ray_origin(p.astype(np.float32), ng.astype(np.float32))
    return o, (light - o).astype(np.float32)


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rays", type=int, default=400_000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--no-texture", action="store_true", help="skip the texture bake against Cycles")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    lines, summary = [], []
    try:
        tri = suzanne_scene()
        have_bpy = True
    except ImportError:
        print("bpy missing: no Suzanne scene and no mathutils", file=sys.stderr)
        return 1
    load0 = os.getloadavg()

    t_build, b = best(lambda: bvh_mod.build(tri), args.repeat)
    print(f"build: {b.n_triangles} triangles, {b.ref_tri.size} references, depth {b.depth}, "
          f"{t_build:.3f} s ({t_build / b.n_triangles * 1e6:.2f} s per million), {b.bytes_per_triangle():.1f} B/triangle")
    big = np.concatenate([tri] * 16) + rng.normal(scale=1e-3, size=(16 * len(tri), 1, 3))
    t_big, bb = best(lambda: bvh_mod.build(big), 1)
    print(f"build: {bb.n_triangles} triangles in {t_big:.3f} s ({t_big / bb.n_triangles * 1e6:.2f} s per million), "
          f"{bb.bytes_per_triangle():.1f} B/triangle")
    del bb, big

    o, d = shadow_rays(b, tri, args.rays, rng)
    res = {}
    for threads in (1, 2):
        st = trace.TraceStats()
        t, occ = best(lambda: trace.intersect_p(b, o, d, np.float32(1.0), threads=threads,
                                                stats=st), args.repeat)
        res[threads] = (t, occ, st)
        per = args.repeat
        print(f"ours, {threads} thread(s): {args.rays / t / 1e6:.3f} M rays/s ({t:.2f} s), occluded {occ.mean():.3f}; "
              f"per ray {st.node_visits / st.rays:.1f} node visits, {st.tri_tests / st.rays:.1f} triangle tests; "
              f"nodes {st.time_nodes / per:.2f} s, triangles {st.time_triangles / per:.2f} s "
              f"(thread-seconds per run)")
    # Eye rays (closest hit, trace.intersect): from a camera point to random
    # triangle centres of the scene, no distance limit.
    cam = (np.array([0.0, -6.0, 2.0]) - b.origin).astype(np.float32)
    k = rng.integers(0, len(tri), args.rays)
    eo = np.broadcast_to(cam, (args.rays, 3)).copy()
    ed = ((tri[k].mean(axis=1) - b.origin) - cam).astype(np.float32)
    eye = {}
    for threads in (1, 2):
        t, hits = best(lambda: trace.intersect(b, eo, ed, threads=threads), args.repeat)
        eye[threads] = t
        print(f"ours, eye rays (closest hit), {threads} thread(s): {args.rays / t / 1e6:.3f} M rays/s ({t:.2f} s), "
              f"hit {hits.hit.mean():.3f}")
    # On a machine shared with other work two threads can be slower than one:
    # the figure is the faster of the two, and both are printed.
    best_threads = 1 if res[1][0] <= res[2][0] else 2
    ours = args.rays / res[best_threads][0]
    occ = res[1][1]

    # mathutils.bvhtree in a Python loop.
    from mathutils import Vector
    from mathutils.bvhtree import BVHTree

    local = (tri - b.origin).astype(np.float32).reshape(-1, 3).astype(np.float64)
    t0 = time.perf_counter()
    tree = BVHTree.FromPolygons([tuple(v) for v in local], [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(len(tri))],
                                epsilon=0.0)
    t_mu_build = time.perf_counter() - t0
    m = min(args.rays, 100_000)
    O = [Vector(v) for v in o[:m].astype(np.float64)]
    Dn = [Vector(v) for v in d[:m].astype(np.float64)]

    def mu():
        hit = np.zeros(m, bool)
        for i in range(m):
            dist = Dn[i].length
            hit[i] = tree.ray_cast(O[i], Dn[i] / dist, dist)[0] is not None
        return hit

    t_mu, mu_occ = best(mu, 1)
    mu_rate = m / t_mu
    agree = np.mean(mu_occ == occ[:m])
    print(f"mathutils.bvhtree (Python loop): {mu_rate / 1e6:.3f} M rays/s; build {t_mu_build:.2f} s; agrees on {agree * 100:.3f} %")

    missing = []
    tm_rate = em_rate = None
    try:
        import trimesh
        from trimesh.ray.ray_triangle import RayMeshIntersector

        mesh = trimesh.Trimesh(vertices=local, faces=np.arange(len(local)).reshape(-1, 3), process=False)
        inter = RayMeshIntersector(mesh)
        k = 200
        dn = d[:k] / np.linalg.norm(d[:k], axis=1, keepdims=True)
        t_tm, _ = best(lambda: inter.intersects_any(o[:k].astype(np.float64), dn.astype(np.float64)), 1)
        tm_rate = k / t_tm
        print(f"trimesh RayMeshIntersector (NumPy): {tm_rate:.0f} rays/s ({k} rays)")
    except ImportError as e:
        missing.append(f"trimesh ({e.name})")
    try:
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        scene = rtcore_scene.EmbreeScene()
        TriangleMesh(scene, (tri - b.origin).astype(np.float32))
        dist = np.linalg.norm(d, axis=1).astype(np.float32)
        dn = (d / dist[:, None]).astype(np.float32)
        t_em, em = best(lambda: scene.run(o, dn, dists=dist, query="OCCLUDED"), args.repeat)
        em_rate = args.rays / t_em
        em_occ = np.asarray(em) != -1
        print(f"Embree (embreex, one call): {em_rate / 1e6:.3f} M rays/s; agrees on {np.mean(em_occ == occ) * 100:.3f} %")
    except ImportError as e:
        missing.append(f"embreex ({e.name})")
    # What a gather and an element-wise call cost per element, here and now
    # (64k rays gathering from a node array of the tree's size).
    gi = rng.integers(0, b.wide_boxes.shape[1], 1 << 16)
    gsrc = b.wide_boxes[0]
    ga = rng.random(1 << 16).astype(np.float32)
    gout = ga.copy()
    t_take, _ = best(lambda: [np.take(gsrc, gi, mode="clip") for _ in range(50)], 3)
    t_sub, _ = best(lambda: [np.subtract(ga, ga, out=gout) for _ in range(50)], 3)
    ns_take, ns_sub = t_take / 50 / gi.size * 1e9, t_sub / 50 / gi.size * 1e9
    print(f"NumPy per element: gather {ns_take:.2f} ns, subtract {ns_sub:.2f} ns")
    # How much of a second core this process gets now: np.sort releases the
    # GIL, so two threads sorting take as long as one on two free cores.
    from concurrent.futures import ThreadPoolExecutor

    srt = rng.random(1 << 20)

    def sorts(k):
        with ThreadPoolExecutor(k) as ex:
            list(ex.map(lambda _: [np.sort(srt) for _ in range(4)], range(k)))

    t_s1, _ = best(lambda: sorts(1), 2)
    t_s2, _ = best(lambda: sorts(2), 2)
    cores = 2 * t_s1 / t_s2
    print(f"two threads of GIL-free np.sort: {cores:.2f}x one thread's throughput")
    load1 = os.getloadavg()
    print(f"load average before {load0[0]:.2f}, after {load1[0]:.2f}")
    if missing:
        print("missing (not installed): " + ", ".join(missing))

    st1 = res[1][2]
    lines += [
        f"Suzanne (subdivision 3) over a ground plane, {b.n_triangles} triangles, one point light; "
        f"{args.rays} shadow rays from random surface points to the light ({occ.mean() * 100:.1f} % occluded). "
        f"Best of {args.repeat} runs; load average {load0[0]:.2f} before, {load1[0]:.2f} after.",
        "",
        "| Engine | Shadow rays/s | Ours / engine |",
        "| --- | --- | --- |",
        f"| Ours (`trace.intersect_p`), 1 thread | {args.rays / res[1][0] / 1e6:.3f} M | "
        f"{ours / (args.rays / res[1][0]):.2f} |",
        f"| Ours, 2 threads | {args.rays / res[2][0] / 1e6:.3f} M | {ours / (args.rays / res[2][0]):.2f} |",
        f"| `mathutils.bvhtree` in a Python loop | {mu_rate / 1e6:.3f} M | {ours / mu_rate:.2f} |",
    ]
    eye_lines = [
        "",
        f"Eye rays (closest hit, `trace.intersect`), {args.rays} rays from a camera point to random triangle "
        f"centres: {args.rays / eye[1] / 1e6:.3f} M rays/s on 1 thread, {args.rays / eye[2] / 1e6:.3f} M rays/s "
        "on 2 threads.",
    ]
    if tm_rate:
        lines.append(f"| trimesh `RayMeshIntersector` (NumPy, 200 rays) | {tm_rate:.0f} | {ours / tm_rate:.0f} |")
    if em_rate:
        lines.append(f"| Embree (`embreex`, one call) | {em_rate / 1e6:.3f} M | {ours / em_rate:.3f} |")
    lines += eye_lines
    lines += [
        "",
        f"Agreement with `mathutils.bvhtree` on {m} rays: {agree * 100:.3f} %.",
        "",
        f"BVH build: {t_build:.3f} s for {b.n_triangles} triangles ({t_build / b.n_triangles * 1e6:.2f} s per million; "
        f"{b.ref_tri.size} references after splitting large triangles, depth {b.depth}), "
        f"{b.bytes_per_triangle():.1f} bytes per triangle; {16 * b.n_triangles} triangles in {t_big:.2f} s "
        f"({t_big / (16 * b.n_triangles) * 1e6:.2f} s per million). `mathutils` builds its tree in {t_mu_build:.2f} s "
        f"(from Python lists).",
        "",
        f"Where the time goes (1 thread, per run): inner nodes {st1.time_nodes / args.repeat:.2f} s, "
        f"triangle tests {st1.time_triangles / args.repeat:.2f} s; per ray {st1.node_visits / st1.rays:.1f} node visits "
        f"(of the 4-wide tree: four child boxes each) and {st1.tri_tests / st1.rays:.1f} triangle tests; "
        f"{(st1.time_nodes / st1.node_visits) * 1e9:.0f} ns per node visit and "
        f"{(st1.time_triangles / st1.tri_tests) * 1e9:.0f} ns per triangle test, in NumPy calls over the active rays.",
        "",
        f"Goal: at least 1 M shadow rays/s on 2 cores. Measured {ours / 1e6:.3f} M/s ({best_threads} thread(s) "
        f"faster in this run): not met. A ray costs {st1.time_nodes / st1.rays * 1e6:.1f} us in inner nodes and "
        f"{st1.time_triangles / st1.rays * 1e6:.1f} us in triangle tests on one thread; every node visit is some "
        f"forty gathers (measured here: {ns_take:.2f} ns per element through `np.take`) and eighty element-wise "
        f"NumPy calls ({ns_sub:.2f} ns per element) over the active rays, plus a fixed cost per traversal step "
        f"({st1.steps / args.repeat:.0f} steps per run), so NumPy's gathers, not the arithmetic or the tree, "
        "bound the rate. "
        f"Two threads ran at {res[1][0] / res[2][0]:.2f}x one thread's rate with the load average above; in the "
        f"same run two threads of `np.sort` (which releases the GIL) gave {cores:.2f}x one thread's throughput, "
        "so that is how much of the second core the machine left this process.",
    ]
    if missing:
        lines += ["", "Not installed in this run: " + ", ".join(missing) + "."]
    if not args.no_texture:
        more, (t_on, t_cy) = texture_lines(tri, args.repeat)
        lines += more
    summary.append(dict(target="Shadow rays", workload=f"{b.n_triangles // 1000}k triangles, point light",
                        ours=f"{ours / 1e6:.3f} M rays/s",
                        engine=f"Embree {em_rate / 1e6:.2f} M rays/s" if em_rate else "Embree missing",
                        ratio=f"{ours / em_rate:.3f}" if em_rate else "n/a", headline=False))
    if not args.no_write:
        from _report import record

        record("trace", "Shadow rays and the BVH build", lines, "python benchmarks/bench_trace.py", summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
