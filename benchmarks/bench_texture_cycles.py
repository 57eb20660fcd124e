"""Benchmark: the texture target's PHONG bake through the add-on,
against Cycles' own DIFFUSE bake of the same mesh at the same resolution.

For a ~100k-triangle UV sphere (``primitive_uv_sphere_add``, 317 segments x
160 rings = 100,806 triangles, smooth, its own UV map), one point light and a
camera, at 2048^2 and 4096^2 it prints

- our PHONG texture bake through ``shade.shade_object`` (the full path: read
  the evaluated mesh, bake, write the float image), best of ``--repeat``
  runs: seconds of each phase, the bake's own ``stats.seconds``, and shaded
  (covered) texels per second, over the full path, the whole bake and the
  bake's shade phase; then, once, what the Shade operator adds, packing
  the image for undo (``addon/packing.py``; Cycles' bake leaves its image
  unpacked too);
- peak memory, two ways: tracemalloc's peak over one extra full-path run
  (the NumPy and Python allocations, which excludes Blender's own image
  buffer and its packed copy, and the bake's image, which from 4 MB up
  lives in a memory map: ``bake._zeros``), and the process peak RSS
  (``resource.getrusage`` maxrss) before and after this resolution's runs
  (a high-water mark: it only grows when a run needs more than any before);
- Cycles' DIFFUSE bake (1 sample, direct light only, CPU, margin 16) into an
  Image Texture node's new float image of the same resolution, timed around
  ``bpy.ops.object.bake`` (it includes Cycles' scene sync and BVH build), and
  the ratio Cycles / ours;

and the scanline oracle's texels per second on a small case.

``--dense``: instead, the dense case, a 4,000,000-triangle UV sphere (2000 x
1001, the mesh ``primitive_uv_sphere_add`` makes, built from NumPy arrays in
seconds by ``_scene.uv_sphere_mesh``) at 4096^2: ours (the full path) and
Cycles' bake, each in its own child process so that each one's peak RSS is
its own, with the goals' ratios (Cycles / ours >= 10, ours' peak RSS below
Cycles') and each side's CPU seconds (all threads: where they equal the
wall time, the side had about one core to itself), and where ours' bake
goes (its bands' stages, ``BakeStats.stages``); written to its own section
of docs/performance.md. ``--segments``,
``--rings`` and ``--size`` change the dense case (then nothing is written).

Not a test: it measures. Run with a venv's python (bpy):

    .venv/blender-5.3/bin/python benchmarks/bench_texture_cycles.py [--sizes 2048,4096] [--repeat 3] [--dense]
"""

import argparse
import importlib
import os
import resource
import sys
import tempfile
import time
import tracemalloc

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import _report  # noqa: E402
import _scene  # noqa: E402
import bench_raster  # noqa: E402
import install_extension  # noqa: E402

EXT = "bl_ext.user_default.shading_lab"
GOAL_TEXELS_PER_S = 20e6
GOAL_RATIO = 20.0
GOAL_DENSE_RATIO = 10.0
DENSE = (2000, 1001, 4096)      # segments, rings (4,000,000 triangles), resolution


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # kB on Linux


def build(segments, rings, bulk=False):
    """The UV sphere scene: ``primitive_uv_sphere_add``, or with ``bulk`` the
    same mesh from NumPy arrays (``_scene.uv_sphere_mesh``: the operator
    takes tens of minutes at millions of faces). Returns ``(scene, object,
    triangles, seconds to build the mesh)``."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    t0 = time.perf_counter()
    if bulk:
        obj = bpy.data.objects.new("Sphere", _scene.uv_sphere_mesh(segments, rings))
        scene.collection.objects.link(obj)
    else:
        bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=rings, radius=1.0)
        obj = bpy.context.active_object
    built = time.perf_counter() - t0
    obj.data.shade_smooth()
    _scene.add_point_light_and_camera(scene, (3, -2, 4), (0, -5, 2), (1.19, 0, 0))
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    obj.data.calc_loop_triangles()
    return scene, obj, len(obj.data.loop_triangles), built


class StatsRecorder:
    """Wraps the installed add-on's ``lib_shading.bake.bake_texture`` to keep
    the last bake's :class:`BakeStats` (``addon/texture.py`` calls it through
    the module, so the wrapper is what it calls)."""

    def __init__(self, bake_module):
        self.module = bake_module
        self.original = bake_module.bake_texture
        self.last = None

        def wrapper(*args, **kwargs):
            res = self.original(*args, **kwargs)
            self.last = res.stats
            return res

        bake_module.bake_texture = wrapper


def bench_ours(shade, packing, recorder, scene, obj, n, repeat):
    params = scene.shading_lab.to_params().with_overrides(
        mode="PHONG", target="TEXTURE", resolution=n, margin=16, ks=0.5).validate()
    best = best_stats = None
    rss_start = maxrss_mb()
    for _ in range(repeat):
        result = shade.shade_object(bpy.context, obj, params)
        if best is None or result.seconds["total"] < best.seconds["total"]:
            best, best_stats = result, recorder.last
    tracemalloc.start()
    result = shade.shade_object(bpy.context, obj, params)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_after = maxrss_mb()
    # What the Shade operator (and saving) adds: packing the image (addon/packing.py).
    img = bpy.data.images[result.output]
    t0 = time.perf_counter()
    packing.keep_pixels(img)
    pack_seconds = time.perf_counter() - t0
    s, b = best.seconds, best_stats.seconds
    covered = best_stats.covered
    full = covered / s["total"]
    print(f"ours PHONG {n}^2 (best of {repeat}, {best_stats.threads} threads): covered {covered} texels "
          f"({covered / n / n:.1%}), margin filled {best_stats.margin_filled}")
    print(f"  full path: read {s['read']:.3f} s, bake {s['shade']:.3f} s, image write {s['write']:.3f} s, "
          f"total {s['total']:.3f} s")
    print(f"  bake stats.seconds: setup {b['setup']:.3f} s, shade {b['shade']:.3f} s, "
          f"margin {b['margin']:.3f} s, total {b['total']:.3f} s")
    print(f"  shaded texels/s: {full / 1e6:.1f} M (full path)   {covered / b['total'] / 1e6:.1f} M (whole bake)   "
          f"{covered / b['shade'] / 1e6:.1f} M (shade phase)   goal >= {GOAL_TEXELS_PER_S / 1e6:.0f} M (full path): "
          f"{'met' if full >= GOAL_TEXELS_PER_S else 'NOT met'}")
    with_pack = s["total"] + pack_seconds
    print(f"  + packing the image, as the Shade operator does before its undo step (and saving does): "
          f"{pack_seconds:.3f} s -> {with_pack:.3f} s, {covered / with_pack / 1e6:.1f} M texels/s")
    image_mb = 16 * n * n / 1e6
    where = ("not in it: a memory map" if 16 * n * n >= recorder.module.MAPPED_BYTES else "in it")
    print(f"  peak memory: tracemalloc {peak / 1e6:.0f} MB over one full-path run ({peak / n / n:.1f} B/texel; "
          f"the bake's image, {image_mb:.0f} MB, is {where}); process maxrss {rss_start:.0f} -> {rss_after:.0f} MB "
          f"over these runs")
    return s["total"], with_pack, covered


def bench_cycles(scene, obj, n, cpu=None):
    """Cycles' bake of ``obj`` at ``n``^2: returns its wall seconds (and puts
    the process CPU seconds of the bake, all threads, in ``cpu["seconds"]``
    when ``cpu`` is a dict)."""
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 0
    scene.render.bake.margin = 16
    mat = bpy.data.materials.get("CyclesBake") or bpy.data.materials.new("CyclesBake")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    if not obj.data.materials:
        obj.data.materials.append(mat)
    nodes = mat.node_tree.nodes
    for node in [nd for nd in nodes if nd.bl_idname == "ShaderNodeTexImage"]:
        nodes.remove(node)
    img = bpy.data.images.new(f"CyclesBake {n}", n, n, alpha=True, float_buffer=True)
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.select = True
    nodes.active = tex
    bpy.ops.object.select_all(action="DESELECT")
    obj.select_set(True)
    bpy.context.view_layer.objects.active = obj
    rss_before = maxrss_mb()
    t0, c0 = time.perf_counter(), time.process_time()
    res = bpy.ops.object.bake(type="DIFFUSE", pass_filter={"DIRECT"}, target="IMAGE_TEXTURES", margin=16,
                              use_clear=True)
    seconds = time.perf_counter() - t0
    if cpu is not None:
        cpu["seconds"] = time.process_time() - c0
    if res != {"FINISHED"}:
        raise SystemExit(f"cycles bake failed: {res}")
    rss_after = maxrss_mb()
    import numpy as np

    px = np.empty(n * n * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    rgb = px.reshape(-1, 4)[:, :3]
    print(f"cycles DIFFUSE bake {n}^2 (1 sample, direct only, CPU, margin 16): {seconds:.3f} s, "
          f"{n * n / seconds / 1e6:.2f} M texels/s of the image; process maxrss {rss_before:.0f} -> {rss_after:.0f} MB; "
          f"(check: {np.count_nonzero(rgb.max(1) > 0) / (n * n):.1%} of texels lit, mean RGB {rgb.mean():.3f})")
    bpy.data.images.remove(img)
    return seconds


def dense_child(which, segments, rings, n):
    """One side of the dense case, in this (child) process: prints
    ``RESULT {json}`` with its seconds and peak RSS (MB), the peak RSS after
    building the scene, and for ours the phases."""
    import json

    scene, obj, tris, built = build(segments, rings, bulk=True)
    built_rss = maxrss_mb()
    print(f"{which}: mesh UV sphere {segments} x {rings}, {len(obj.data.vertices)} vertices, {tris} triangles, "
          f"built from arrays in {built:.2f} s (peak RSS {built_rss:.0f} MB); load average {load_average()}")
    out = {"triangles": tris, "built": built, "built_rss": built_rss}
    if which == "ours":
        install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
        shade = importlib.import_module(f"{EXT}.addon.shade")
        importlib.import_module(f"{EXT}.addon.texture")
        recorder = StatsRecorder(importlib.import_module(f"{EXT}.lib_shading.bake"))
        params = scene.shading_lab.to_params().with_overrides(
            mode="PHONG", target="TEXTURE", resolution=n, margin=16, ks=0.5).validate()
        c0 = time.process_time()
        result = shade.shade_object(bpy.context, obj, params)
        out["cpu"] = time.process_time() - c0
        s, b = result.seconds, recorder.last.seconds
        covered = recorder.last.covered
        print(f"ours PHONG {n}^2, {tris} triangles, {recorder.last.threads} threads: read {s['read']:.3f} s, "
              f"bake {s['shade']:.3f} s (setup {b['setup']:.3f}, shade {b['shade']:.3f}, margin {b['margin']:.3f}), "
              f"write {s['write']:.3f} s, total {s['total']:.3f} s; covered {covered} texels, "
              f"{covered / s['total'] / 1e6:.2f} M texels/s (full path)")
        seconds = s["total"]
        stages = {k: float(v) for k, v in recorder.last.stages.items()}
        out.update(phases={k: float(v) for k, v in s.items()}, bake={k: float(v) for k, v in b.items()},
                   covered=int(covered), stages=stages)
        print("ours, the bands' stages (seconds summed over the threads): "
              + ", ".join(f"{k} {v:.3f}" for k, v in stages.items()))
    else:
        cpu = {}
        seconds = bench_cycles(scene, obj, n, cpu)
        out["cpu"] = cpu["seconds"]
    out.update(seconds=seconds, rss=maxrss_mb())
    print("RESULT " + json.dumps(out))


def stage_lines(ours):
    """Where the dense bake's shade phase goes: the bands' stages
    (``BakeStats.stages``, seconds summed over the threads)."""
    st = ours["stages"]
    total = sum(st.values())
    tris = ours["triangles"]
    parts = ", ".join(f"{k} {v:.2f} s ({100 * v / total:.0f}%)" for k, v in st.items())
    per_tri = st.get("setup", 0.0) + st.get("rasterize", 0.0)
    return [f"The bands' stages, summed over the threads ({total:.2f} thread-seconds): {parts}. The per-band set-up "
            f"and the runs are per-triangle work: {per_tri:.2f} s, {1e6 * per_tri / tris:.2f} µs per triangle, "
            f"against {st.get('shade', 0.0):.2f} s of shading {ours['covered']:,} texels."]


def dense(args):
    import json
    import subprocess

    seg, rings, n = args.segments, args.rings, args.size
    out = {}
    for which in ("ours", "cycles"):
        proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", which, "--segments", str(seg),
                               "--rings", str(rings), "--size", str(n)], capture_output=True, text=True)
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith(("ours", "cycles", "RESULT"))]
        for ln in lines[:-1]:
            print(ln)
        if proc.returncode != 0 or not lines or not lines[-1].startswith("RESULT"):
            raise SystemExit(f"the {which} child failed: {proc.stderr[-2000:]}")
        out[which] = res = json.loads(lines[-1][len("RESULT "):])
        print(f"  {which}: {res['seconds']:.3f} s ({res['cpu']:.2f} CPU seconds, all threads), peak RSS "
              f"{res['rss']:.0f} MB in its own process ({res['built_rss']:.0f} MB after building the scene)")
    ours, cyc = out["ours"], out["cycles"]
    tris = ours["triangles"]
    ratio = cyc["seconds"] / ours["seconds"]
    rss_met = ours["rss"] < cyc["rss"]
    print(f"dense ratio cycles / ours at {n}^2, {tris} triangles: {ratio:.1f}x "
          f"(goal >= {GOAL_DENSE_RATIO:g}x: {'met' if ratio >= GOAL_DENSE_RATIO else 'NOT met'}); "
          f"peak RSS ours {ours['rss']:.0f} MB, cycles {cyc['rss']:.0f} MB "
          f"(goal: below Cycles': {'met' if rss_met else 'NOT met'})")
    load = load_average()
    cpu_ratio = cyc["cpu"] / ours["cpu"]
    print(f"CPU seconds (all threads; equal to the wall time where a side had about one core): "
          f"ours {ours['cpu']:.2f}, cycles {cyc['cpu']:.2f}, ratio {cpu_ratio:.1f}x")
    print(f"load average after: {load}")
    if (seg, rings, n) != DENSE:
        print("(not written to docs/performance.md: not the dense case's mesh and size)")
        return
    s, b = ours["phases"], ours["bake"]
    _report.record(
        "texture-dense", "Texture, dense mesh: PHONG bake against Cycles' DIFFUSE bake", [
            f"A UV sphere of {seg} x {rings} ({tris:,} triangles, smooth, its own UV map; the mesh of "
            "`primitive_uv_sphere_add`, built from arrays), one point light, margin 16, "
            f"{n}². Ours once through `shade.shade_object` (read, bake, image write); Cycles' DIFFUSE bake "
            "(CPU, 1 sample, direct light only, margin 16) into a new float image. Each in its own process, "
            "so that each peak RSS (`getrusage` maxrss, with the scene) is its own.",
            "",
            "| | seconds | CPU seconds (all threads) | peak RSS | peak RSS after building the scene |",
            "|---|---|---|---|---|",
            f"| ours | {ours['seconds']:.2f} s | {ours['cpu']:.2f} s | {ours['rss']:.0f} MB | "
            f"{ours['built_rss']:.0f} MB |",
            f"| Cycles | {cyc['seconds']:.2f} s | {cyc['cpu']:.2f} s | {cyc['rss']:.0f} MB | "
            f"{cyc['built_rss']:.0f} MB |",
            "",
            f"Ratio Cycles / ours: **{ratio:.1f}x** (goal >= {GOAL_DENSE_RATIO:g}x: "
            f"{'met' if ratio >= GOAL_DENSE_RATIO else 'not met'}); in CPU seconds {cpu_ratio:.1f}x; ours' peak "
            f"RSS below Cycles': {'met' if rss_met else 'not met'}.",
            "",
            f"Ours by phase: read {s['read']:.2f} s, bake {s['shade']:.2f} s (set-up {b['setup']:.2f} s, shade "
            f"{b['shade']:.2f} s, margin {b['margin']:.2f} s), image write {s['write']:.2f} s; "
            f"{ours['covered']:,} texels covered, {ours['covered'] / ours['seconds'] / 1e6:.2f} M texels/s over "
            "the full path.",
            "",
            *stage_lines(ours)],
        f"{_report.python()} benchmarks/bench_texture_cycles.py --dense",
        [{"target": "Texture", "workload": f"PHONG, {tris:,} triangles, {n}²", "ours": f"{ours['seconds']:.2f} s",
          "engine": f"Cycles bake {cyc['seconds']:.2f} s", "ratio": f"{ratio:.1f}x", "headline": False}])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="2048,4096")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--segments", type=int, help="the sphere's segments (317; 2000 with --dense)")
    ap.add_argument("--rings", type=int, help="the sphere's rings (160; 1001 with --dense)")
    ap.add_argument("--dense", action="store_true", help="the 4M-triangle case at 4096^2 instead")
    ap.add_argument("--size", type=int, default=DENSE[2], help="the dense case's resolution (4096)")
    ap.add_argument("--child", choices=("ours", "cycles"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    dense_case = args.dense or args.child
    args.segments = args.segments or (DENSE[0] if dense_case else 317)
    args.rings = args.rings or (DENSE[1] if dense_case else 160)
    if args.child:
        return dense_child(args.child, args.segments, args.rings, args.size)
    if args.dense:
        print(f"bench_texture_cycles --dense: Blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
              f"{os.cpu_count()} CPUs, load average {load_average()}")
        return dense(args)
    sizes = [int(v) for v in args.sizes.split(",")]
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
    shade = importlib.import_module(f"{EXT}.addon.shade")
    packing = importlib.import_module(f"{EXT}.addon.packing")
    importlib.import_module(f"{EXT}.addon.texture")
    recorder = StatsRecorder(importlib.import_module(f"{EXT}.lib_shading.bake"))
    import numpy as np

    print(f"bench_texture_cycles: Blender {bpy.app.version_string}, python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, {os.cpu_count()} CPUs, load average {load_average()}")
    scene, obj, tris, built = build(args.segments, args.rings)
    print(f"mesh: UV sphere {args.segments} x {args.rings}, {len(obj.data.vertices)} vertices, {tris} triangles "
          f"(primitive_uv_sphere_add {built:.2f} s)")
    rows = []
    for n in sizes:
        rows.append((n, *bench_ours(shade, packing, recorder, scene, obj, n, args.repeat)))
    report = []
    for n, ours, with_pack, _covered in rows:
        cyc = bench_cycles(scene, obj, n)
        ratio = cyc / ours
        report.append((n, ours, with_pack, _covered, cyc))
        print(f"ratio cycles / ours at {n}^2: {ratio:.1f}x (ours {ours:.3f} s full path, cycles {cyc:.3f} s; "
              f"goal >= {GOAL_RATIO:.0f}x: {'met' if ratio >= GOAL_RATIO else 'NOT met'}); "
              f"{cyc / with_pack:.1f}x with the operator's packing")
    bench_raster.bench_oracle()      # the scanline oracle, for the record (bpy-free, same case)
    print(f"load average after: {load_average()}")
    _report.record(
        "texture", "Texture: PHONG bake against Cycles' DIFFUSE bake", [
            f"A UV sphere of {args.segments} x {args.rings} ({tris:,} triangles, smooth, its own UV map), one point "
            f"light, margin 16; ours best of {args.repeat} through `shade.shade_object` (read, bake, image write), "
            "then what the Shade operator adds (packing the image for undo); Cycles' DIFFUSE bake (CPU, 1 sample, "
            "direct light only, margin 16) into a new float image, in the same run.",
            "",
            "| size | ours, full path | shaded texels/s | + packing | Cycles | ratio (with packing) |",
            "|---|---|---|---|---|---|",
        ] + [f"| {n}² | {ours:.3f} s | {cov / ours / 1e6:.1f} M | {wp:.3f} s | {cyc:.2f} s | "
             f"**{cyc / ours:.1f}x** ({cyc / wp:.1f}x) |" for n, ours, wp, cov, cyc in report] + [
            "",
            f"Goals: {GOAL_TEXELS_PER_S / 1e6:.0f} M shaded texels/s over the full path, and {GOAL_RATIO:.0f}x "
            "Cycles."],
        f"{_report.python()} benchmarks/bench_texture_cycles.py --sizes {args.sizes} --repeat {args.repeat}",
        [{"target": "Texture", "workload": f"PHONG, {tris:,} triangles, {n}²", "ours": f"{ours:.3f} s",
          "engine": f"Cycles bake {cyc:.2f} s", "ratio": f"{cyc / ours:.1f}x", "headline": n == max(sizes)}
         for n, ours, _wp, _cov, cyc in report])


if __name__ == "__main__":
    main()
