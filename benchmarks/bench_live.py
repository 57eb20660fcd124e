"""Benchmark: live relighting through the installed extension.

A smooth UV sphere of 160 x 160 segments (50,880 triangles), a point light
and a camera. For each target, live update is turned on, the first live
shade builds what is kept (a rebuild), then several changes follow, each a
coefficient, a light or (for textures) the camera, and after each one the
scheduled re-shade runs through ``live.process_pending()``, the call the
timer makes. Prints, per target, the first shade's seconds, the median (and
the range) over the changes of that call's wall time, its budget, the
kind of each shade (relight, rebuild, full), whether live update stayed on,
and the memory kept; and writes them into its section of docs/performance.md
(``_report.record``).

Not a test: it measures. Run (with a venv python that has bpy):
    python benchmarks/bench_live.py [SEGMENTS] [CHANGES]
"""

import importlib
import os
import statistics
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

MODULE = "bl_ext.user_default.shading_lab"

#: (label, target, mode, resolution): the issue's goals, and the other modes of the texture.
CASES = [
    ("vertex colours, Gouraud", "VERTEX_COLORS", "GOURAUD", None),
    ("vertex colours, Flat", "VERTEX_COLORS", "FLAT", None),
    ("texture 1024², Phong", "TEXTURE", "PHONG", 1024),
    ("texture 1024², Gouraud", "TEXTURE", "GOURAUD", 1024),
    ("texture 1024², Flat", "TEXTURE", "FLAT", 1024),
    ("texture 2048², Phong", "TEXTURE", "PHONG", 2048),
    ("render 1280x720, Phong", "RENDER", "PHONG", None),
    # A material of the sphere's own, its Cd from a 512² image; the changes are its coefficients.
    ("texture 1024², Phong, image Cd", "TEXTURE", "PHONG", 1024),
    ("render 1280x720, Phong, image Cd", "RENDER", "PHONG", None),
]


def build(segments):
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_uv_sphere_add(segments=segments, ring_count=segments)
    obj = bpy.context.active_object
    obj.data.shade_smooth()
    light, cam = _scene.add_point_light_and_camera(scene, (3, -3, 4), (0, -4.5, 0.5), (1.46, 0, 0))
    r = scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = 1280, 720, 100
    bpy.context.view_layer.objects.active = obj
    return scene, obj, light, cam


def image_material(obj):
    """A material of ``obj``'s own whose Cd is a 512² image (Principled BSDF's Base Color)."""
    import numpy as np

    img = bpy.data.images.new("Bench", 512, 512)
    img.pixels.foreach_set(np.random.default_rng(3).random(512 * 512 * 4).astype(np.float32))
    mat = bpy.data.materials.new("BenchImage")
    if mat.node_tree is None:
        mat.use_nodes = True
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    mat.node_tree.links.new(tex.outputs["Color"], mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"])
    m = mat.shading_lab
    m.use_scene_settings, m.base_color_from, m.ks = False, "IMAGE", 0.5
    obj.data.materials.clear()
    obj.data.materials.append(mat)
    return m


def changes(scene, light, cam, target, material=None):
    """The k-th change: a coefficient, the light, or the camera (textures);
    with ``material``, that material's coefficients."""
    s = scene.shading_lab
    if material is not None:
        def mat_kd(k):
            material.kd = 0.5 + 0.02 * (k % 10)

        def mat_shininess(k):
            material.shininess = 10.0 + k

        return [mat_kd, mat_shininess]

    def kd(k):
        s.kd = 0.5 + 0.02 * (k % 10)

    def shininess(k):
        s.shininess = 10.0 + k

    def move_light(k):
        light.location.x = 3.0 - 0.1 * k

    def move_camera(k):
        cam.location.x = 0.05 * k

    steps = [kd, move_light, shininess]
    if target == "TEXTURE":
        steps.append(move_camera)
    return steps


def run_case(live, relight, scene, obj, light, cam, target, mode, resolution, n_changes, material=None):
    s = scene.shading_lab
    live.free()
    s.live_update = False
    s.target, s.mode, s.ks = target, mode, 0.5
    if resolution:
        s.resolution = resolution
    s.live_update = True                         # schedules the first live shade
    t0 = time.perf_counter()
    assert live.process_pending(), "live update did not schedule a shade"
    first = time.perf_counter() - t0
    first_kind = live.state.last_kind
    kinds, seconds, phases = [], [], []
    steps = changes(scene, light, cam, target, material)
    for k in range(n_changes):
        if not s.live_update:
            break
        steps[k % len(steps)](k + 1)
        bpy.context.view_layer.update()          # the depsgraph handler schedules (lights, camera)
        t0 = time.perf_counter()
        ran = live.process_pending()
        elapsed = time.perf_counter() - t0
        if not ran:
            continue
        seconds.append(elapsed)
        kinds.append(live.state.last_kind)
        if live.state.last_result is not None:
            phases.append(live.state.last_result.seconds)
    budget, _ = live.budget(s.to_params(), scene)
    kept = relight.kept_bytes()
    stayed = s.live_update
    error = s.last_error
    s.live_update = False
    live.free()
    return dict(first=first, first_kind=first_kind, seconds=seconds, kinds=kinds, phases=phases, budget=budget,
                kept=kept, stayed=stayed, error=error, pixels=s.last_pixels)


def main():
    segments = int(sys.argv[1]) if len(sys.argv) > 1 else 160
    n_changes = int(sys.argv[2]) if len(sys.argv) > 2 else 12
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
    live = importlib.import_module(MODULE + ".addon.live")
    relight = importlib.import_module(MODULE + ".addon.relight")
    scene, obj, light, cam = build(segments)
    tris = sum(len(p.vertices) - 2 for p in obj.data.polygons)
    print(f"bench_live: Blender {bpy.app.version_string}, {os.cpu_count()} cores")
    print(f"mesh: smooth UV sphere {segments} x {segments}, {len(obj.data.vertices)} vertices, {tris} triangles; "
          f"{n_changes} changes per target after the first shade")
    print(f"{'target':26s} {'first':>7s} {'median':>7s} {'min':>7s} {'max':>7s} {'budget':>7s}  "
          f"{'kept MB':>7s}  shades, live")
    table = ["| target | first shade | relight median (min-max) | budget | kept | live update |",
             "|---|---|---|---|---|---|"]
    for label, target, mode, resolution in CASES:
        material = image_material(obj) if "image Cd" in label else None
        r = run_case(live, relight, scene, obj, light, cam, target, mode, resolution, n_changes, material)
        sec = r["seconds"]
        med = statistics.median(sec) if sec else float("nan")
        kinds = {k: r["kinds"].count(k) for k in sorted(set(r["kinds"]))}
        verdict = "within" if med <= r["budget"] else "OVER"
        print(f"{label:26s} {r['first']:7.3f} {med:7.3f} {min(sec, default=float('nan')):7.3f} "
              f"{max(sec, default=float('nan')):7.3f} {r['budget']:7.3f}  {r['kept'] / 2**20:7.1f}  "
              f"first {r['first_kind']}, then {kinds}, live {'on' if r['stayed'] else 'OFF'}; "
              f"median {verdict} budget")
        if r["phases"]:
            ph = {name: statistics.median(p[name] for p in r["phases"]) for name in ("read", "shade", "write")}
            print(f"{'':26s} phases (median): read {ph['read']:.3f} s, shade {ph['shade']:.3f} s, "
                  f"write {ph['write']:.3f} s; {r['pixels']} texels or pixels")
        if not r["stayed"]:
            print(f"{'':26s} {r['error']}")
        table.append(f"| {label} | {r['first']:.3f} s | {med:.3f} s ({min(sec, default=float('nan')):.3f}-"
                     f"{max(sec, default=float('nan')):.3f}) | {r['budget']:.2f} s | {r['kept'] / 2**20:.1f} MB | "
                     f"{'stayed on' if r['stayed'] else 'turned off'} |")
    _report.record(
        "live", "Live update: relighting after a change", [
            f"A smooth UV sphere of {segments} x {segments} segments ({tris:,} triangles), one point light, a "
            f"camera, through the installed extension: live update on, the first live shade builds what is kept, "
            f"then {n_changes} changes (a coefficient, a light, and for textures the camera; with an image Cd, the "
            "coefficients of the sphere's own material), each followed by "
            "`live.process_pending()`, the call the timer makes. Median wall time of that call.", ""] + table,
        f"{_report.python()} benchmarks/bench_live.py {segments} {n_changes}")


if __name__ == "__main__":
    main()
