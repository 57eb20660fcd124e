"""Benchmark: rays from the eye and mirror reflections against the rasterizer and Cycles.

In one run (the load average printed before and after; the machine may be
shared, so the ratios, taken within the run, are the figures to read):

1. **Visibility at 1920 x 1080**, a smooth sphere of 101,888 triangles on a
   floor, PHONG: the rasterized render's samples per second against the
   ray-cast render's primary rays per second (``visibility="RAYS"``, one ray
   per sample; also per second of the trace stage alone). Goal: 1 M rays/s
   on 2 cores.
2. **Shadows and one mirror bounce at 1920 x 1080**: the same scene, the
   floor a mirror (Kr 0.5), reflection depth 1, ray-traced shadows where this
   build has them (``ShadeOptions.shadows``); ours (bpy-free, set-up and the
   tree included) against Cycles at 1 sample (CPU, 1 bounce, no denoising)
   of the same meshes. Goal: within 2x of Cycles.
3. **Crossover**: rasterized against ray-cast render time of the same
   480 x 270 image as the sphere grows from 1k to 4M triangles; the chart
   goes to docs/images/bench/raster_vs_rays.png and the table into its
   section of docs/bench.md.

Not a test: it measures. Run with a venv's python (bpy, for Cycles):

    .venv/blender-5.3/bin/python benchmarks/bench_rays.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "lib_shading", "tests"))

import numpy as np  # noqa: E402

try:
    import bpy  # noqa: E402
except ImportError:                      # Cycles is then left out
    bpy = None
import _report  # noqa: E402
from lib_shading import render as render_mod  # noqa: E402
from lib_shading.camera import Camera  # noqa: E402
from lib_shading.geometry import Mesh  # noqa: E402
from lib_shading.lighting import Light, Material, ShadeOptions  # noqa: E402
from lib_shading.materials import MaterialEntry, MaterialTable  # noqa: E402
from lib_shading.render import RenderSettings, SceneObject  # noqa: E402
from test_camera import look  # noqa: E402

BALL = Material(ka=0.1, kd=0.7, ks=0.5, shininess=32.0, base_color=(0.9, 0.5, 0.3))
MIRROR = Material(ka=0.05, kd=0.4, ks=0.0, base_color=(0.3, 0.35, 0.4), kr=0.5)
LIGHT = Light("POINT", position=(2.0, -3.0, 4.0), color=(1.0, 0.95, 0.9))
DOC = os.path.join(ROOT, "docs", "bench.md")
CHART = os.path.join(ROOT, "docs", "images", "bench", "raster_vs_rays.png")
BEGIN = "<!-- raster vs rays: written by benchmarks/bench_rays.py -->"
END = "<!-- end of raster vs rays -->"


def sphere(segments: int, rings: int) -> Mesh:
    """A unit UV sphere of triangles only, ``2 segments (rings - 1)``
    triangles, with its exact (radial) corner normals; built in bulk."""
    s, r = segments, rings
    theta = np.pi * np.arange(1, r) / r
    phi = 2 * np.pi * np.arange(s) / s
    ring = np.stack([np.outer(np.sin(theta), np.cos(phi)), np.outer(np.sin(theta), np.sin(phi)),
                     np.outer(np.cos(theta), np.ones(s))], -1).reshape(-1, 3)
    pos = np.concatenate([[[0, 0, 1.0]], ring, [[0, 0, -1.0]]])
    south = len(pos) - 1
    j = np.arange(s)
    g = lambda k, jj: 1 + k * s + jj % s                                   # noqa: E731
    k = np.arange(r - 2)[:, None]
    a, b, c, d = g(k, j), g(k + 1, j), g(k + 1, j + 1), g(k, j + 1)
    tris = np.concatenate([np.stack([np.zeros(s, int), g(0, j), g(0, j + 1)], 1),
                           np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3),
                           np.stack([np.full(s, south), g(r - 2, j + 1), g(r - 2, j)], 1)])
    cv = tris.reshape(-1).astype(np.int64)
    m = Mesh(pos, cv, np.arange(len(tris), dtype=np.int64) * 3, np.full(len(tris), 3, np.int64))
    m.corner_normals = pos[cv].copy()
    return m


def floor() -> Mesh:
    m = Mesh.from_faces(np.array([[-6, -6, -1.0], [6, -6, -1.0], [6, 6, -1.0], [-6, 6, -1.0]]), [[0, 1, 2, 3]])
    m.corner_normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    return m


def camera(w, h):
    return Camera(matrix_world=look((0.4, -4.2, 1.3), (0.0, 0.0, -0.3)), width=w, height=h, lens=40)


def timed(fn, repeat=1):
    best, out = math.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def visibility(lines, repeat):
    ball, cam = sphere(256, 200), camera(1920, 1080)
    objs = [SceneObject(ball, "Sphere"), SceneObject(floor(), "Floor")]
    t_r, r = timed(lambda: render_mod.render(objs, cam, BALL, [LIGHT], settings=RenderSettings("PHONG")), repeat)
    t_y, y = timed(lambda: render_mod.render(objs, cam, BALL, [LIGHT],
                                             settings=RenderSettings("PHONG", visibility="RAYS")), repeat)
    threads = min(os.cpu_count() or 1, 8)
    trace_wall = y.stages.get("trace", 0.0) / threads
    raster_rate = cam.width * cam.height / t_r
    ray_rate = y.rays / t_y
    lines += [
        f"Visibility, {ball.n_triangles + 2:,} triangles, 1920 x 1080, PHONG ({threads} threads):",
        f"- rasterized: {t_r:.2f} s, {raster_rate / 1e6:.2f} M samples/s",
        f"- ray cast: {t_y:.2f} s for {y.rays:,} primary rays, {ray_rate / 1e6:.3f} M rays/s over the whole "
        f"render, {y.rays / max(trace_wall, 1e-9) / 1e6:.3f} M rays/s over the trace stage "
        f"({y.stages.get('trace', 0):.1f} thread-seconds); tree build {y.stages.get('tree', 0):.2f} s",
        f"- ray cast / rasterized time: {t_y / t_r:.1f}x; goal 1 M rays/s: "
        f"{'met' if ray_rate >= 1e6 else f'not met ({ray_rate / 1e6:.3f} M)'}",
        "",
    ]
    return {"raster_s": t_r, "rays_s": t_y, "rays_per_s": ray_rate}


def mirrored(lines, repeat):
    ball, fl, cam = sphere(256, 200), floor(), camera(1920, 1080)
    objs = [SceneObject(ball, "Sphere"), SceneObject(fl, "Floor")]
    table = MaterialTable.build([MaterialEntry(BALL), MaterialEntry(MIRROR)],
                                [np.zeros(ball.n_faces, int), np.ones(fl.n_faces, int)],
                                [ball.tri_faces, fl.tri_faces], None, [ball.tri_corners, fl.tri_corners])
    has_shadows = "shadows" in ShadeOptions.__dataclass_fields__

    def ours():
        options = ShadeOptions()
        if has_shadows:
            from lib_shading import shadows

            tris = np.concatenate([np.take(o.mesh.positions, o.mesh.corner_verts[o.mesh.tri_corners], axis=0)
                                   for o in objs])
            options.shadows = shadows.Shadows(tris) if hasattr(shadows, "Shadows") else None
        return render_mod.render(objs, cam, BALL, [LIGHT], options,
                                 RenderSettings("PHONG", reflection_depth=1), materials=table,
                                 world_color=(0.05, 0.05, 0.05))

    try:
        t_o, res = timed(ours, repeat)
    except TypeError as exc:             # a shadows API other than the one assumed: without shadows
        has_shadows = False
        lines.append(f"(shadows left out: {exc})")
        t_o, res = timed(ours, repeat)
    lines += [f"Shadows {'on' if has_shadows else 'not in this build'}, one mirror bounce (floor Kr 0.5), "
              f"1920 x 1080: ours {t_o:.2f} s ({res.reflection_rays[0]:,} mirror rays)"]
    out = {"ours_s": t_o, "shadows": has_shadows}
    if bpy is None:
        lines += ["- Cycles: no bpy in this Python", ""]
        return out
    t_c = cycles_time(ball, 2)                    # best of 2: the first render also loads the kernels
    lines += [f"- Cycles, 1 sample, 1 bounce, CPU: {t_c:.2f} s; ours / Cycles {t_o / t_c:.2f}x (goal <= 2x: "
              f"{'met' if t_o <= 2 * t_c else 'not met'})", ""]
    out["cycles_s"] = t_c
    return out


def cycles_time(ball: Mesh, repeat) -> float:
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    me = bpy.data.meshes.new("Sphere")
    me.from_pydata(ball.positions.tolist(), [], ball.corner_verts.reshape(-1, 3).tolist())
    me.shade_smooth()
    scene.collection.objects.link(bpy.data.objects.new("Sphere", me))
    fl = bpy.data.meshes.new("Floor")
    fl.from_pydata([(-6, -6, -1), (6, -6, -1), (6, 6, -1), (-6, 6, -1)], [], [(0, 1, 2, 3)])
    scene.collection.objects.link(bpy.data.objects.new("Floor", fl))
    mat = bpy.data.materials.new("Mirror")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Metallic"].default_value = 0.5
    bsdf.inputs["Roughness"].default_value = 0.0
    fl.materials.append(mat)
    light = bpy.data.objects.new("Point", bpy.data.lights.new("Point", "POINT"))
    light.location = LIGHT.position
    scene.collection.objects.link(light)
    cam = camera(1920, 1080)
    cobj = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cobj)
    import mathutils

    cobj.matrix_world = mathutils.Matrix(cam.matrix_world.tolist())
    cobj.data.lens = 40
    scene.camera = cobj
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 1920, 1080, 100
    r.engine = "CYCLES"
    c = scene.cycles
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = "CPU", 1, False, False
    c.max_bounces = c.glossy_bounces = 1
    c.diffuse_bounces = c.transmission_bounces = c.volume_bounces = c.transparent_max_bounces = 0
    best = math.inf
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        best = min(best, time.perf_counter() - t)
    return best


def crossover(lines, quick):
    sizes = [(16, 32), (32, 64), (64, 128), (128, 256), (256, 512), (512, 1024), (1024, 2048)]
    if quick:
        sizes = sizes[:4]
    cam = camera(480, 270)
    rows = []
    for seg, rings in ((r, s) for s, r in sizes):
        ball = sphere(seg, rings)
        objs = [SceneObject(ball, "Sphere")]
        t_r, _ = timed(lambda: render_mod.render(objs, cam, BALL, [LIGHT], settings=RenderSettings("PHONG")), 2)
        t_y, _ = timed(lambda: render_mod.render(objs, cam, BALL, [LIGHT],
                                                 settings=RenderSettings("PHONG", visibility="RAYS")), 2)
        rows.append((ball.n_triangles, t_r, t_y))
        print(f"  {ball.n_triangles:>9,} triangles: rasterized {t_r:.3f} s, ray cast {t_y:.3f} s", flush=True)
    lines.append("Crossover, 480 x 270, PHONG (best of 2):")
    lines += [f"- {n:,} triangles: rasterized {a:.3f} s, ray cast {b:.3f} s ({b / a:.1f}x)" for n, a, b in rows]
    lines.append("")
    return rows


def write_chart(rows):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r[0] for r in rows]
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(n, [r[1] for r in rows], "o-", label="rasterized")
    ax.loglog(n, [r[2] for r in rows], "s-", label="ray cast (one eye ray per sample)")
    ax.set_xlabel("triangles")
    ax.set_ylabel("render time (s), 480 x 270, PHONG")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    os.makedirs(os.path.dirname(CHART), exist_ok=True)
    fig.savefig(CHART, dpi=110)


def write_section(rows, load_text, machine):
    body = [BEGIN, "## Rasterized against ray-cast visibility", "",
            "The same 480 x 270 PHONG render of a smooth sphere, its surface samples found by the rasterizer",
            "or by one ray from the eye per sample (`benchmarks/bench_rays.py`; best of 2; load average",
            f"{load_text} on {machine}).", "",
            "![rasterized against ray cast](images/bench/raster_vs_rays.png)", "",
            "| Triangles | Rasterized (s) | Ray cast (s) | Ray cast / rasterized |", "|---|---|---|---|"]
    body += [f"| {n:,} | {a:.3f} | {b:.3f} | {b / a:.1f}x |" for n, a, b in rows]
    faster = [n for n, a, b in rows if b < a]
    body += ["", ("Ray casting is faster from about {:,} triangles on.".format(faster[0]) if faster else
                  "Over this range the rasterizer is faster at every size: its cost grows with the triangles it "
                  "sets up, the ray cast's with the rays times the depth of the tree, and in NumPy each ray's "
                  "traversal costs far more than a rasterized sample."), END, ""]
    text = open(DOC, encoding="utf-8").read() if os.path.exists(DOC) else ""
    if BEGIN in text and END in text:
        a, b = text.index(BEGIN), text.index(END) + len(END) + 1
        text = text[:a] + "\n".join(body) + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + "\n".join(body)
    with open(DOC, "w", encoding="utf-8") as f:
        f.write(text)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="smaller sweep, one repeat")
    p.add_argument("--no-write", action="store_true", help="print only")
    p.add_argument("--reuse-sweep", action="store_true",
                   help="keep the crossover figures of the last full run (docs/images/bench/raster_vs_rays.json) "
                        "and measure parts 1 and 2 only")
    args = p.parse_args()
    repeat = 1 if args.quick else 2
    before = load()
    lines = [f"Load average before: {before}", ""]
    print(lines[0], flush=True)
    vis = visibility(lines, repeat)
    print("\n".join(lines[-6:]), flush=True)
    mir = mirrored(lines, 1)
    print("\n".join(lines[-4:]), flush=True)
    sweep_json = os.path.splitext(CHART)[0] + ".json"
    if args.reuse_sweep and os.path.exists(sweep_json):
        import json

        with open(sweep_json, encoding="utf-8") as f:
            kept = json.load(f)
        rows = [tuple(r) for r in kept["rows"]]
        lines.append(f"Crossover, 480 x 270, PHONG (best of 2), from the earlier full run (load average "
                     f"{kept['load']}):")
        lines += [f"- {n:,} triangles: rasterized {a:.3f} s, ray cast {b:.3f} s ({b / a:.1f}x)" for n, a, b in rows]
        lines.append("")
        sweep_load = kept["load"]
    else:
        rows = crossover(lines, args.quick)
        sweep_load = None
    after = load()
    lines.append(f"Load average after: {after}")
    print("\n".join(lines))
    if args.no_write:
        return
    m = _report.machine()
    if sweep_load is None:
        import json

        write_chart(rows)
        write_section(rows, f"{before} to {after}", _report.short_machine(m))
        with open(sweep_json, "w", encoding="utf-8") as f:
            json.dump({"rows": rows, "load": f"{before} to {after}"}, f)
    summary = []
    if "cycles_s" in mir:
        summary.append({"target": "Render", "workload": f"PHONG, 101,890 triangles, 1920 x 1080, "
                        f"{'shadows, ' if mir['shadows'] else ''}1 mirror bounce",
                        "ours": f"{mir['ours_s']:.2f} s", "engine": f"Cycles 1 sample {mir['cycles_s']:.2f} s",
                        "ratio": f"{mir['cycles_s'] / mir['ours_s']:.2f}x", "headline": False})
    _report.record("rays", "Rays from the eye and mirror reflections", lines,
                   f"{_report.python()} benchmarks/bench_rays.py", summary)
    del vis


if __name__ == "__main__":
    main()
