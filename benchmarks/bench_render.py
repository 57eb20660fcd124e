"""Render-target benchmark: ~100k triangles at 1920x1080.

Prints our PHONG render's pixels per second and seconds, and, in the same
run, Cycles (reference material, 1 sample) and Eevee (1 sample), with the
ratios. Run with a venv's python (bpy):

    .venv/blender-5.3/bin/python benchmarks/bench_render.py [--size 1920x1080] [--no-eevee]
"""

import argparse
import glob
import importlib
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))

import bpy  # noqa: E402


def install():
    tool = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    out = tempfile.mkdtemp(prefix="shading_lab_dist_")
    subprocess.run([sys.executable, tool, "build", "--source-dir", ROOT, "--output-dir", out], check=True,
                   capture_output=True)
    zipf = glob.glob(os.path.join(out, "shading_lab-*.zip"))[0]
    bpy.ops.extensions.package_install_files(filepath=zipf, repo="user_default", enable_on_install=True,
                                             overwrite=True)
    ext = importlib.import_module("bl_ext.user_default.shading_lab")
    for name in ("render", "compare"):
        importlib.import_module(f"{ext.__name__}.addon.{name}")
    return ext.addon


def scene(width, height):
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=256, ring_count=200, radius=1.0)
    obj = bpy.context.active_object
    obj.data.polygons.foreach_set("use_smooth", [True] * len(obj.data.polygons))
    for kind, loc in (("POINT", (2, -2.5, 3)), ("POINT", (-3, -1.5, 1))):
        data = bpy.data.lights.new(kind, kind)
        lo = bpy.data.objects.new(kind, data)
        sc.collection.objects.link(lo)
        lo.location = loc
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    cam.location = (0, -4.2, 0)
    cam.rotation_euler = (1.5707963, 0, 0)
    sc.camera = cam
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = width, height, 100
    obj.data.calc_loop_triangles()
    return len(obj.data.loop_triangles)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--no-eevee", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    addon = install()
    tris = scene(w, h)
    params = bpy.context.scene.shading_lab.to_params().with_overrides(mode="PHONG", target="RENDER").validate()
    addon.render.render_arrays(bpy.context, params)          # warm-up (imports, caches)
    t0 = time.perf_counter()
    res, cam, objs, lights, read_s, _auto = addon.render.render_arrays(bpy.context, params)
    ours = time.perf_counter() - t0
    px = w * h
    print(f"blender {bpy.app.version_string}, {tris} triangles, {w}x{h}, {res.pixels} object pixels")
    print(f"ours PHONG (s=1):   {ours:8.3f} s  {px / ours / 1e6:8.2f} Mpixel/s  (read {read_s:.3f} s)")
    engines = ["cycles"] + ([] if args.no_eevee else ["eevee"])
    seconds = {}
    for engine in engines:
        _, secs = addon.compare.engine_render(bpy.context, params, engine, "FORMULA", samples=1)
        seconds[engine] = secs
        print(f"{engine:7s} 1 sample: {secs:8.3f} s  {px / secs / 1e6:8.2f} Mpixel/s  ratio {engine}/ours {secs / ours:6.2f}")
    import _report

    _report.record(
        "render", "Render: PHONG camera view against Cycles and Eevee", [
            f"{tris:,} triangles at {w} x {h} ({res.pixels:,} object pixels), one sample per pixel.", "",
            "| | seconds | Mpixel/s | engine / ours |", "|---|---|---|---|",
            f"| ours, PHONG (read {read_s:.3f} s) | {ours:.3f} s | {px / ours / 1e6:.2f} | |",
        ] + [f"| {e}, reference material, 1 sample | {t:.3f} s | {px / t / 1e6:.2f} | {t / ours:.2f}x |"
             for e, t in seconds.items()] + ["", "Engine times include scene sync and shader compilation."],
        f"{_report.python()} benchmarks/bench_render.py --size {w}x{h}",
        [{"target": "Render", "workload": f"PHONG, {tris:,} triangles, {w} x {h}", "ours": f"{ours:.3f} s",
          "engine": f"Cycles 1 sample {seconds['cycles']:.2f} s", "ratio": f"{seconds['cycles'] / ours:.2f}x",
          "headline": True}])


if __name__ == "__main__":
    main()
