"""Benchmark: GOURAUD vertex colours of a ~1M-triangle mesh, against Cycles'
own DIFFUSE bake to vertex colours of the same mesh (1 sample, direct light).

Prints the seconds of read, shade and write, Cycles' bake seconds, and their
ratio. Not a test: it measures. Run: `make bench` (or with a venv python:
python benchmarks/bench_vertex_colors.py [SEGMENTS]).
"""

import os
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import install_extension  # noqa: E402


def build(segments):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments // 2)
    obj = bpy.context.active_object
    obj.data.shade_smooth()
    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    scene.collection.objects.link(light)
    light.location = (3, -3, 4)
    light.data.shadow_soft_size = 0.0
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    cam.location = (0, -6, 0)
    cam.rotation_euler = (1.5708, 0, 0)
    scene.camera = cam
    return scene, obj


def main():
    segments = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
    import importlib

    shade = importlib.import_module("bl_ext.user_default.shading_lab.addon.shade")
    scene, obj = build(segments)
    n_tris = sum(len(p.vertices) - 2 for p in obj.data.polygons) if segments < 200 else None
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
    print(f"mesh: {best.vertices} vertices, {n_tris} triangles (UV sphere, {segments} segments)")
    print(f"shading_lab GOURAUD vertex colours (best of 3): read {s['read']:.3f} s, shade {s['shade']:.3f} s, "
          f"write {s['write']:.3f} s, total {s['total']:.3f} s")
    print(f"cycles DIFFUSE bake to vertex colours (1 sample, direct): {cycles_seconds:.3f} s")
    print(f"ratio cycles / shading_lab: {cycles_seconds / s['total']:.1f}x (goal: >= 15x)")


if __name__ == "__main__":
    main()
