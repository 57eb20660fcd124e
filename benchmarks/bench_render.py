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

``--dense``: instead, the dense case, a smooth UV-mapped sphere of 7,991,928
triangles (2828 segments x 1414 rings, built in bulk from arrays as
``bench_texture_cycles.py --dense`` does), the same lights and camera. Each
run is cold, in its own child process through the ``blender`` stand-in:
Cycles at 1 sample (``compare.engine_render``, in a ``--python`` script)
and ours PHONG at 1920x1080 on the command line in turns, ``--repeat``
times each (each side's run of median wall time is the one reported and
recorded), then ours PHONG as a 8192² texture once; for each the wall
time, the seconds it reports and the child's peak RSS (``wait4``). For ours it prints where the render's time
goes (the report's ``stages``) and where the memory goes:
the parts of the estimate the shade made before it started
(``lib_shading.memory``) against the measured peak, and for the texture
what the child held after each step of the shade (the report's
``memory.measured``: its resident set and its peak so far). Heavy (about 10 GB of
memory in all, a few minutes on 2 cores):

    .venv/blender-5.3/bin/python benchmarks/bench_render.py --dense [--repeat 3] [--segments 2828 --rings 1414]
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


DENSE = (2828, 1414)
DENSE_TEXTURE = 8192

CYCLES_SCRIPT = """
import importlib, json, sys, time, bpy
compare = importlib.import_module("bl_ext.user_default.shading_lab.addon.compare")
params = bpy.context.scene.shading_lab.to_params().with_overrides(mode="PHONG", target="RENDER").validate()
t0 = time.perf_counter()
compare.engine_render(bpy.context, params, "cycles", "FORMULA", samples=1)
print("CYCLES " + json.dumps({"seconds": time.perf_counter() - t0}))
"""


def child(args):
    """Run the stand-in with ``args``; returns ``(stdout, wall seconds, peak RSS MB)`` of that child alone
    (``os.wait4``'s resource use of that process)."""
    env = dict(os.environ, BLENDER_PYTHON=sys.executable)
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen([STANDIN, *map(str, args)], stdout=out, stderr=err, text=True, env=env)
        _pid, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        if proc.returncode != 0:
            raise RuntimeError(err.read()[-2000:])
        return out.read(), wall, usage.ru_maxrss / 1024


def dense(args):
    """The dense case (see the module docstring)."""
    import _scene

    segments, rings = args.segments or DENSE[0], args.rings or DENSE[1]
    install()
    bpy.ops.wm.read_homefile(use_empty=True)
    sc = bpy.context.scene
    t0 = time.perf_counter()
    me = _scene.uv_sphere_mesh(segments, rings)
    obj = bpy.data.objects.new("Sphere", me)
    sc.collection.objects.link(obj)
    bpy.context.view_layer.objects.active = obj
    for kind, loc in (("POINT", (2, -2.5, 3)), ("POINT", (-3, -1.5, 1))):
        lo = bpy.data.objects.new(kind, bpy.data.lights.new(kind, kind))
        sc.collection.objects.link(lo)
        lo.location = loc
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    sc.collection.objects.link(cam)
    cam.location, cam.rotation_euler = (0, -4.2, 0), (1.5707963, 0, 0)
    sc.camera = cam
    sc.render.resolution_x, sc.render.resolution_y, sc.render.resolution_percentage = 1920, 1080, 100
    tris = len(me.loops) - 2 * len(me.polygons)
    out_dir = tempfile.mkdtemp(prefix="shading_lab_bench_dense_")
    path = os.path.join(out_dir, "scene.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    built = time.perf_counter() - t0
    load0 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"bench_render --dense: blender {bpy.app.version_string}, {os.cpu_count()} CPUs, load average {load0}; "
          f"UV sphere {segments} x {rings}, {tris:,} triangles, built and saved in {built:.1f} s")
    bpy.ops.wm.read_homefile(use_empty=True)                       # this process lets the mesh go
    runs = {}
    report = os.path.join(out_dir, "report.json")
    # One after another, each in its own child process: Cycles and our render
    # in turns, --repeat times (each side's run of median wall time is the
    # one reported), then the texture once.
    script = os.path.join(out_dir, "cycles.py")
    with open(script, "w") as f:
        f.write(CYCLES_SCRIPT)

    def ours(extra):
        out, wall, rss = child(["--command", "shading_lab", "shade", path, *extra, "--report", report])
        with open(report) as fh:
            rep = json.load(fh)
        return {"wall": wall, "seconds": rep["seconds"], "rss": rss, "memory": rep["memory"],
                "stages": rep.get("stages") or {}}

    render_args = ("--target", "render", "--mode", "phong")
    turns = {"cycles": [], "render": []}
    for _ in range(max(1, args.repeat)):
        out, wall, rss = child(["-b", path, "--python-exit-code", "1", "--python", script])
        cyc = json.loads([x for x in out.splitlines() if x.startswith("CYCLES ")][-1][7:])
        turns["cycles"].append({"wall": wall, "seconds": cyc["seconds"], "rss": rss})
        turns["render"].append(ours(render_args))
    for side in turns:
        by_wall = sorted(turns[side], key=lambda r: r["wall"])
        runs[side] = dict(by_wall[(len(by_wall) - 1) // 2], walls=[r["wall"] for r in turns[side]])
    cyc = runs["cycles"]
    print(f"  Cycles 1 sample 1920x1080, {len(cyc['walls'])} runs: process wall "
          + ", ".join(f"{w:.2f}" for w in cyc["walls"]) + f" s; the median run: render {cyc['seconds']:.2f} s, "
          f"peak RSS {cyc['rss']:.0f} MB")
    print(f"  ours PHONG render, {len(runs['render']['walls'])} runs in turns with those: process wall "
          + ", ".join(f"{w:.2f}" for w in runs["render"]["walls"]) + " s; the median run:")
    runs["texture"] = ours(("--target", "texture", "--mode", "phong", "--resolution", DENSE_TEXTURE))
    for label in ("render", "texture"):
        wall, rss, rep = runs[label]["wall"], runs[label]["rss"], runs[label]
        sec = rep["seconds"]
        print(f"  ours PHONG {label} (command line, cold): wall {wall:.2f} s (read {sec['read']:.2f}, shade "
              f"{sec['shade']:.2f}, write {sec['write']:.2f}, total {sec['total']:.2f}); peak RSS {rss:.0f} MB")
        if runs[label]["stages"]:
            print("    stages (s; the bands' summed over the threads): "
                  + ", ".join(f"{k} {v:.2f}" for k, v in runs[label]["stages"].items()))
        mem = rep["memory"]
        print(f"    estimated before the start: {mem['estimate'] / 2**20:.0f} MB over the scene: "
              + ", ".join(f"{k} {v / 2**20:.0f} MB" for k, v in mem["parts"].items()))
        if mem.get("measured"):
            steps = mem["measured"]
            print("    measured in the child after each step (resident / peak so far): "
                  + ", ".join(f"{k} {v['resident'] / 2**20:.0f} / {v['peak'] / 2**20:.0f} MB" for k, v in steps.items()))
            added = rss * 2**20 - steps["start"]["resident"]
            print(f"    the shade added {added / 2**20:.0f} MB at its peak over the {steps['start']['resident'] / 2**20:.0f} "
                  f"MB held at its start; estimate / added {mem['estimate'] / added:.2f}")
    load1 = " ".join(f"{x:.2f}" for x in os.getloadavg())
    ratio_t = runs["cycles"]["wall"] / runs["render"]["wall"]
    ratio_m = runs["render"]["rss"] / runs["cycles"]["rss"]
    print(f"  Cycles / ours, process wall: {ratio_t:.2f} (goal > 1); ours / Cycles peak RSS: {ratio_m:.2f} "
          f"(goal < 1); texture {DENSE_TEXTURE}² peak RSS {runs['texture']['rss'] / 1024:.2f} GB (goal <= 4 GB); "
          f"load average after: {load1}")
    if (segments, rings) != DENSE:
        print("(not written to docs/performance.md: not the dense case's mesh)")
        return
    import _report

    walls = {side: ", ".join(f"{w:.2f}" for w in runs[side]["walls"]) for side in ("cycles", "render")}
    lines = [f"A smooth UV-mapped sphere of {tris:,} triangles ({segments} x {rings}), two point lights, 1920 x 1080; "
             "each run cold, in its own process (the `blender` stand-in), one after another: Cycles and our render "
             f"in turns, {len(runs['render']['walls'])} times each (process wall, Cycles {walls['cycles']} s, ours "
             f"{walls['render']} s; below, each side's run of median wall time), then the texture once; "
             f"load average {load0} before, {load1} after (the machine is shared: figures under load).", "",
             "| | process wall | reported | peak RSS |", "|---|---|---|---|",
             f"| Cycles 1 sample | {runs['cycles']['wall']:.2f} s | render {runs['cycles']['seconds']:.2f} s | "
             f"{runs['cycles']['rss']:.0f} MB |"]
    for label in ("render", "texture"):
        r = runs[label]
        what = "PHONG render 1920 x 1080" if label == "render" else f"PHONG texture {DENSE_TEXTURE}²"
        lines.append(f"| ours {what} | {r['wall']:.2f} s | total {r['seconds']['total']:.2f} s (read "
                     f"{r['seconds']['read']:.2f}, shade {r['seconds']['shade']:.2f}) | {r['rss']:.0f} MB |")
    lines += ["", f"Cycles / ours (process wall): {ratio_t:.2f}, goal above 1. Ours / Cycles (peak RSS): "
              f"{ratio_m:.2f}, goal below 1. Texture {DENSE_TEXTURE}² peak RSS: "
              f"{runs['texture']['rss'] / 1024:.2f} GB, goal at most 4 GB.", "",
              "Where the render's time goes (its report's `stages`: seconds; the set-up's stages on one "
              "thread, the bands' summed over the threads that ran them):", "",
              "| " + " | ".join(runs["render"]["stages"]) + " |",
              "|" + "---|" * len(runs["render"]["stages"]),
              "| " + " | ".join(f"{v:.2f}" for v in runs["render"]["stages"].values()) + " |", "",
              "Where the memory goes (the estimate each shade makes before it starts, over the scene already "
              "loaded):", "", "| | " + " | ".join(["part", "MB"]) + " |", "|---|---|---|"]
    for label in ("render", "texture"):
        for k, v in runs[label]["memory"]["parts"].items():
            lines.append(f"| {label} | {k} | {v / 2**20:.0f} |")
    steps = runs["texture"]["memory"].get("measured")
    if steps:
        added = runs["texture"]["rss"] * 2**20 - steps["start"]["resident"]
        lines += ["", "Measured in the texture's process after each step of the shade: its resident set, and its "
                  "peak so far (the peak was reached during the step where it last rose):", "",
                  "| step | resident | peak so far |", "|---|---|---|"]
        lines += [f"| {k} | {v['resident'] / 2**20:.0f} MB | {v['peak'] / 2**20:.0f} MB |" for k, v in steps.items()]
        lines += ["", f"The texture's shade added {added / 2**20:.0f} MB at its peak over the "
                  f"{steps['start']['resident'] / 2**20:.0f} MB held at its start; its estimate / that: "
                  f"{runs['texture']['memory']['estimate'] / added:.2f}."]
    _report.record("render-dense", "Render and texture, dense mesh: memory and time against Cycles", lines,
                   f"{_report.python()} benchmarks/bench_render.py --dense")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--eevee", action="store_true")
    ap.add_argument("--dense", action="store_true", help="the 8M-triangle case instead (see the docstring)")
    ap.add_argument("--segments", type=int, help="--dense: the sphere's segments (2828)")
    ap.add_argument("--rings", type=int, help="--dense: the sphere's rings (1414)")
    args = ap.parse_args()
    if args.dense:
        return dense(args)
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
