"""Benchmark: GOURAUD vertex colours of a ~1M-triangle mesh, against Cycles'
own DIFFUSE bake to vertex colours of the same mesh (1 sample, direct light).

Prints the seconds of read, shade and write, Cycles' bake seconds, and their
ratio, and writes them into its section of docs/performance.md
(``_report.record``). Not a test: it measures. Run: `make bench` (or with a
venv python: python benchmarks/bench_vertex_colors.py [SEGMENTS]).
"""

import os
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import _report  # noqa: E402
import _scene  # noqa: E402
import install_extension  # noqa: E402


def torus_mesh(segments):
    """A torus of ``segments x segments/2`` quads (2 triangles each), built in
    bulk with foreach_set (bpy.ops primitives take minutes at this size)."""
    import numpy as np

    nu, nv = segments, segments // 2
    u = np.repeat(np.arange(nu), nv) * (2 * np.pi / nu)
    v = np.tile(np.arange(nv), nu) * (2 * np.pi / nv)
    co = np.stack([(2 + 0.7 * np.cos(v)) * np.cos(u), (2 + 0.7 * np.cos(v)) * np.sin(u), 0.7 * np.sin(v)], 1)
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    a = i * nv + j
    b = ((i + 1) % nu) * nv + j
    c = ((i + 1) % nu) * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    quads = np.stack([a, b, c, d], -1).reshape(-1, 4)
    me = bpy.data.meshes.new("Torus")
    me.vertices.add(len(co))
    me.vertices.foreach_set("co", co.astype(np.float32).ravel())
    me.loops.add(quads.size)
    me.loops.foreach_set("vertex_index", quads.astype(np.int32).ravel())
    me.polygons.add(len(quads))
    me.polygons.foreach_set("loop_start", (np.arange(len(quads)) * 4).astype(np.int32))
    me.update(calc_edges=True)
    me.shade_smooth()
    return me


def build(segments):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    obj = bpy.data.objects.new("Torus", torus_mesh(segments))
    scene.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    _scene.add_point_light_and_camera(scene, (3, -3, 4), (0, -8, 3), (1.2, 0, 0))
    return scene, obj


def main():
    segments = int(sys.argv[1]) if len(sys.argv) > 1 else 1000  # 1000 x 500 quads = 1M triangles
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
    import importlib

    shade = importlib.import_module("bl_ext.user_default.shading_lab.addon.shade")
    scene, obj = build(segments)
    params = scene.shading_lab.to_params().with_overrides(mode="GOURAUD", ks=0.5)
    best = None
    for _ in range(3):
        result = shade.shade_object(bpy.context, obj, params)
        if best is None or result.seconds["total"] < best.seconds["total"]:
            best = result
    n_tris = best.triangles

    # Cycles' own bake of the same mesh to a colour attribute.
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    mat = bpy.data.materials.new("BakeDiffuse")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    obj.data.materials.append(mat)
    attr = obj.data.color_attributes.new("CyclesBake", "FLOAT_COLOR", "CORNER")
    obj.data.color_attributes.active_color = attr
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    t0 = time.perf_counter()
    bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="VERTEX_COLORS")
    cycles_seconds = time.perf_counter() - t0

    s = best.seconds
    print(f"bench_vertex_colors: Blender {bpy.app.version_string}, {os.cpu_count()} cores")
    print(f"mesh: {best.vertices} vertices, {n_tris} triangles (torus, {segments} x {segments // 2} quads)")
    print(f"shading_lab GOURAUD vertex colours (best of 3): read {s['read']:.3f} s, shade {s['shade']:.3f} s, "
          f"write {s['write']:.3f} s, total {s['total']:.3f} s")
    print(f"cycles DIFFUSE bake to vertex colours (1 sample, direct): {cycles_seconds:.3f} s")
    ratio = cycles_seconds / s["total"]
    print(f"ratio cycles / shading_lab: {ratio:.1f}x (goal: >= 15x)")
    workload = f"GOURAUD, {n_tris:,} triangles"
    _report.record(
        "vertex-colors", "Vertex colours: GOURAUD against Cycles' bake to vertex colours", [
            f"A torus of {segments} x {segments // 2} quads: {best.vertices:,} vertices, {n_tris:,} triangles, "
            "smooth; one point light, Ks 0.5.",
            "",
            "| | read | shade | write | total |",
            "|---|---|---|---|---|",
            f"| ours, GOURAUD vertex colours (best of 3) | {s['read']:.3f} s | {s['shade']:.3f} s | "
            f"{s['write']:.3f} s | {s['total']:.3f} s |",
            "",
            f"Cycles' DIFFUSE bake to vertex colours of the same mesh (CPU, 1 sample, direct light only): "
            f"{cycles_seconds:.3f} s, **{ratio:.1f}x** ours (goal: at least 15x).",
        ],
        f"{_report.python()} benchmarks/bench_vertex_colors.py {segments}",
        [{"target": "Vertex colours", "workload": workload, "ours": f"{s['total']:.3f} s",
          "engine": f"Cycles bake {cycles_seconds:.2f} s", "ratio": f"{ratio:.1f}x", "headline": True}])


if __name__ == "__main__":
    main()
