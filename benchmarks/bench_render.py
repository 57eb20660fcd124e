"""Render-target benchmark: ~100k triangles at 1920x1080, against Cycles.

The scene: a smooth UV sphere of 101,888 triangles (256 segments x 200
rings), two point lights, a perspective camera. In one run it prints

- the full command-line path, ``blender --command shading_lab shade
  SCENE.blend --target render`` (the ``blender_tests/blender`` stand-in),
  for PHONG at 1x1 and 4x4 supersampling and for AUTO: the report's
  ``seconds`` (read, shade, write, total), median of ``--repeat`` runs, and
  the child process's peak RSS;
- Cycles at 1 sample (CPU, reference material, no denoising) of the same
  scene, in this process, median of ``--repeat`` runs;
- in this process, bpy-free: the render's shaded samples per second
  (``lib_shading.render.render``) against the bake's shaded texels per
  second (``lib_shading.bake.bake_texture``, PHONG, 2048^2) on the same
  mesh, and the render's peak extra memory (tracemalloc);
- where the render's time goes: its stages on one thread
  (``RenderResult.stages``), and its rate over the stages the bake has too
  against the bake's, both on one thread;

and the goals' ratios: Cycles / ours (goal >= 5), 4x4 / 1x1 (goal <= 16),
bake texels/s / render samples/s (goal <= 1.5), Auto / PHONG (goal <= 1.15).
Not a test: it measures. Run with a venv's python (bpy):

    .venv/blender-5.3/bin/python benchmarks/bench_render.py [--size 1920x1080] [--repeat 3] [--eevee]
"""

import argparse
import importlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import install_extension  # noqa: E402

STANDIN = os.path.join(ROOT, "blender_tests", "blender")
GOALS = {"cycles_over_ours": 5.0, "ss4_over_ss1": 16.0, "bake_over_render_rate": 1.5, "auto_over_phong": 1.15}


def install():
    """Install the extension as a user does (and save the preferences, so that
    the command-line runs find it); returns its ``addon`` package."""
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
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
    return obj


def cli(path, out_dir, *args):
    """One command-line render; returns (report dict, wall seconds)."""
    report = os.path.join(out_dir, "report.json")
    env = dict(os.environ, BLENDER_PYTHON=sys.executable)
    t0 = time.perf_counter()
    proc = subprocess.run([STANDIN, "--command", "shading_lab", "shade", path, "--target", "render",
                           "--report", report, *args], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    with open(report) as fh:
        return json.load(fh), wall


def median_seconds(reports):
    return {k: float(np.median([r["seconds"][k] for r in reports])) for k in reports[0]["seconds"]}


def lib_rates(obj, width, height, repeat):
    """bpy-free: render samples/s and bake texels/s on the same mesh, and the
    render's tracemalloc peak."""
    from lib_shading import bake, render
    from lib_shading.camera import Camera
    from lib_shading.lighting import Light, Material

    ext = importlib.import_module("bl_ext.user_default.shading_lab")
    blender_io = importlib.import_module(f"{ext.__name__}.addon.blender_io")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    with blender_io.EvaluatedMesh(obj, depsgraph) as (mesh, _me):
        pass
    cam_obj = bpy.context.scene.camera
    cam = Camera(matrix_world=np.array(cam_obj.matrix_world), width=width, height=height)
    lights = [Light("POINT", position=tuple(o.location)) for o in bpy.context.scene.objects if o.type == "LIGHT"]
    mat = Material()
    objs = [render.SceneObject(mesh, obj.name)]
    render.render(objs, cam, mat, lights)                         # warm-up
    r_times, b_times = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = render.render(objs, cam, mat, lights)
        r_times.append(time.perf_counter() - t0)
        b = bake.bake_texture(mesh, "PHONG", mat, lights, cam.viewer(), resolution=2048, margin=0)
        b_times.append(b.stats.seconds["total"])
    tracemalloc.start()
    render.render(objs, cam, mat, lights)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    # Where the time goes: the render's stages on one thread (no thread
    # waits on another), and the bake on one thread, medians.
    stages, one = [], []
    for _ in range(repeat):
        t0 = time.perf_counter()
        stages.append(render.render(objs, cam, mat, lights, threads=1).stages)
        one.append(time.perf_counter() - t0)
        b1 = bake.bake_texture(mesh, "PHONG", mat, lights, cam.viewer(), resolution=2048, margin=0, threads=1)
        one.append(b1.stats.seconds["total"])
    stage_s = {k: float(np.median([st[k] for st in stages])) for k in stages[0]}
    one_thread = (float(np.median(one[0::2])), float(np.median(one[1::2])), b1.stats.covered)
    one_thread += (res.hidden, res.hidden + res.triangles)
    return (res.samples / float(np.median(r_times)), float(np.median(r_times)),
            b.stats.covered / float(np.median(b_times)), float(np.median(b_times)), peak, res.samples,
            stage_s, one_thread)


def coarse_auto(width, height, repeat):
    """bpy-free: Auto against PHONG on a coarse sphere (32 x 16 segments),
    where many faces need no Phong, through ``lib_shading.jobs.render``, the
    add-on's render job (Auto: ``auto.choose`` over the faces that face the
    camera, then the MIXED render). Returns ``(auto seconds, phong seconds,
    counts)``, medians, the two taking turns."""
    import bench_raster
    from lib_shading import jobs, render
    from lib_shading.camera import Camera
    from lib_shading.lighting import Light, Material

    mesh = bench_raster.uv_sphere(32, 16)
    cam_obj = bpy.context.scene.camera
    cam = Camera(matrix_world=np.array(cam_obj.matrix_world), width=width, height=height)
    lights = [Light("POINT", position=tuple(o.location)) for o in bpy.context.scene.objects if o.type == "LIGHT"]
    mat = Material(shininess=8.0)
    t_auto, t_phong = [], []
    for r in range(repeat + 1):
        t0 = time.perf_counter()
        done = jobs.render([render.SceneObject(mesh, "coarse")], cam, lights, jobs.Job("AUTO", mat))
        t1 = time.perf_counter()
        jobs.render([render.SceneObject(mesh, "coarse")], cam, lights, jobs.Job("PHONG", mat))
        t2 = time.perf_counter()
        if r:                                                       # the first round warms up
            t_auto.append(t1 - t0)
            t_phong.append(t2 - t1)
    return float(np.median(t_auto)), float(np.median(t_phong)), done.auto["counts"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--eevee", action="store_true")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.split("x"))
    addon = install()
    obj = scene(w, h)
    tris = len(obj.data.loop_triangles)
    out_dir = tempfile.mkdtemp(prefix="shading_lab_bench_render_")
    path = os.path.join(out_dir, "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    print(f"bench_render: blender {bpy.app.version_string}, numpy {np.__version__}, {os.cpu_count()} CPUs, "
          f"load average {' '.join(f'{x:.2f}' for x in os.getloadavg())}; {tris} triangles, {w}x{h}")

    runs = {"PHONG s=1": ("--mode", "phong"), "PHONG s=4": ("--mode", "phong", "--supersample", "4"),
            "AUTO s=1": ("--mode", "auto")}
    secs = {}
    for label, extra in runs.items():
        cli(path, out_dir, *extra)                                 # warm-up (file caches)
        reports = [cli(path, out_dir, *extra)[0] for _ in range(args.repeat)]
        secs[label] = median_seconds(reports)
        s = secs[label]
        print(f"  ours {label:9s} (command line, median of {args.repeat}): total {s['total']:.3f} s "
              f"(read {s['read']:.3f}, shade {s['shade']:.3f}, write {s['write']:.3f})")
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    print(f"  peak RSS of the command-line runs (largest child): {rss:.0f} MB")

    params = bpy.context.scene.shading_lab.to_params().with_overrides(mode="PHONG", target="RENDER").validate()
    engines = ["cycles"] + (["eevee"] if args.eevee else [])
    engine_s = {}
    for engine in engines:
        addon.compare.engine_render(bpy.context, params, engine, "FORMULA", samples=1)   # warm-up
        times = [addon.compare.engine_render(bpy.context, params, engine, "FORMULA", samples=1)[1]
                 for _ in range(args.repeat)]
        engine_s[engine] = float(np.median(times))
        print(f"  {engine} 1 sample (median of {args.repeat}): {engine_s[engine]:.3f} s")

    r_rate, r_s, b_rate, b_s, peak, samples, stage_s, one_thread = lib_rates(obj, w, h, args.repeat)
    print(f"  lib render PHONG s=1: {r_s:.3f} s, {samples} samples, {r_rate / 1e6:.2f} M samples/s; "
          f"peak extra memory {peak / 1e6:.0f} MB ({peak / (w * h):.1f} B/pixel)")
    print(f"  lib bake PHONG 2048^2 (margin 0): {b_s:.3f} s, {b_rate / 1e6:.2f} M texels/s")
    breakdown = stage_lines(stage_s, one_thread, samples)
    print("  where the render's time goes, one thread:")
    for line in breakdown[2:]:
        print("    " + line)
    a_s, p_s, counts = coarse_auto(w, h, args.repeat)
    print(f"  lib coarse sphere (32 x 16, {counts}): Auto {a_s:.3f} s (choose + MIXED render), PHONG {p_s:.3f} s, "
          f"ratio {a_s / p_s:.2f}")
    ratios = {
        "cycles_over_ours": engine_s["cycles"] / secs["PHONG s=1"]["total"],
        "ss4_over_ss1": secs["PHONG s=4"]["total"] / secs["PHONG s=1"]["total"],
        "bake_over_render_rate": b_rate / r_rate,
        "auto_over_phong": secs["AUTO s=1"]["total"] / secs["PHONG s=1"]["total"],
    }
    names = {"cycles_over_ours": "Cycles 1 sample / ours PHONG (command line total)",
             "ss4_over_ss1": "ours 4x4 / 1x1 (command line total)",
             "bake_over_render_rate": "bake texels/s / render samples/s",
             "auto_over_phong": "ours AUTO / PHONG (command line total)"}
    for key, value in ratios.items():
        goal = GOALS[key]
        met = value >= goal if key == "cycles_over_ours" else value <= goal
        print(f"  {names[key]:52s} {value:6.2f}  goal {'>=' if key == 'cycles_over_ours' else '<='} {goal:g}: "
              f"{'met' if met else 'NOT met'}")
    print(f"  load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    report(args, w, h, tris, secs, engine_s, rss, (r_rate, r_s, b_rate, b_s, peak, samples), (a_s, p_s, counts),
           ratios, names, breakdown)


#: The render's stages (``RenderResult.stages``) that the bake has too, and
#: what each is.
SHARED = ("rasterize", "select", "interpolate", "shade", "resolve")
STAGE_TEXT = {
    "geometry": "world geometry and lighting tables",
    "screen": "cull, clip, project; the hidden back faces (closed-surface test)",
    "rasterize": "per band: rasterizer set-up, runs",
    "depth": "1/z along the runs, the depth test (int64 keys)",
    "select": "the samples each run won in the depth test",
    "interpolate": "the visible samples' position and normal over z, divided by 1/z",
    "shade": "the lighting stage",
    "resolve": "box filter into the image",
    "masks": "interior masks (for the comparison)",
}


def stage_lines(stage_s, one_thread, samples):
    """Markdown lines: the render's stages on one thread, and its rate over
    the stages the bake has too against the bake's on one thread."""
    r_total, b_total, b_texels, hidden, tris = one_thread
    total = sum(stage_s.values())
    lines = ["| stage | seconds | share | what |", "|---|---|---|---|"]
    for k, v in stage_s.items():
        lines.append(f"| {k} | {v:.3f} s | {100 * v / total:.0f}% | {STAGE_TEXT.get(k, '')} |")
    shared = sum(stage_s.get(k, 0.0) for k in SHARED)
    lines += ["", f"One thread: the render {r_total:.3f} s ({samples / r_total / 1e6:.2f} M samples/s), of which "
              f"the stages the bake has too ({', '.join(SHARED)}) {shared:.3f} s ({samples / shared / 1e6:.2f} M "
              f"samples/s); the PHONG bake at 2048² {b_total:.3f} s ({b_texels / b_total / 1e6:.2f} M texels/s). "
              f"Back faces proven hidden and not rasterized: {hidden:,} of the {tris:,} triangles."]
    return lines


def report(args, w, h, tris, secs, engine_s, rss, rates, coarse, ratios, names, breakdown):
    """This run's figures into docs/performance.md and README's table (``benchmarks/_report.py``)."""
    import _report

    r_rate, r_s, b_rate, b_s, peak, samples = rates
    a_s, p_s, counts = coarse
    ours = secs["PHONG s=1"]["total"]
    lines = [f"A smooth UV sphere of {tris:,} triangles at {w} x {h}, two point lights; ours through "
             f"`blender --command shading_lab shade --target render` (the report's seconds, median of {args.repeat} "
             "runs after a warm-up), Cycles at 1 sample (CPU, reference material, no denoising) in the same run.", "",
             "| | total | read | shade | write |", "|---|---|---|---|---|"]
    for label, s in secs.items():
        lines.append(f"| ours {label} | {s['total']:.3f} s | {s['read']:.3f} s | {s['shade']:.3f} s | {s['write']:.3f} s |")
    for engine, t in engine_s.items():
        lines.append(f"| {engine} 1 sample | {t:.3f} s | | | |")
    lines += ["", f"Peak RSS of the command-line runs: {rss:.0f} MB. In this process, without Blender: the render "
              f"{r_s:.3f} s for {samples:,} samples ({r_rate / 1e6:.2f} M samples/s, peak extra memory "
              f"{peak / 1e6:.0f} MB), the PHONG bake at 2048² {b_s:.3f} s ({b_rate / 1e6:.2f} M texels/s); on a "
              f"coarse 32 x 16 sphere ({counts}, the render job of `lib_shading.jobs`) Auto {a_s:.3f} s against PHONG "
              f"{p_s:.3f} s ({a_s / p_s:.2f}).", "",
              "| goal | measured | target | |", "|---|---|---|---|"]
    for key, value in ratios.items():
        goal = GOALS[key]
        up = key == "cycles_over_ours"
        met = value >= goal if up else value <= goal
        lines.append(f"| {names[key]} | {value:.2f} | {'>=' if up else '<='} {goal:g} | {'met' if met else 'not met'} |")
    lines += ["", "Where the render's time goes (in this process, without Blender, PHONG at 1 sample, one thread "
              "so that no stage waits on another; `RenderResult.stages`, medians):", ""] + breakdown
    _report.record(
        "render", "Render: PHONG camera view against Cycles", lines,
        f"{_report.python()} benchmarks/bench_render.py --size {w}x{h} --repeat {args.repeat}",
        [{"target": "Render", "workload": f"PHONG, {tris:,} triangles, {w} x {h}", "ours": f"{ours:.3f} s",
          "engine": f"Cycles 1 sample {engine_s['cycles']:.2f} s", "ratio": f"{engine_s['cycles'] / ours:.2f}x",
          "headline": True}])


if __name__ == "__main__":
    main()
