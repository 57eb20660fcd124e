"""Benchmark: the cost of a per-sample base colour (spec 10).

A smooth UV sphere of about 100,000 triangles with its lat-long UV map, a
point light, a sun and a viewer. PHONG texture bake at 2048² and a PHONG
1920 x 1080 render, each with a constant Cd (today's path) and with Cd
from a 1024² image (bilinear, at the UV of each sample), alternated in one
run; prints the medians and their ratio (the goal: at most 1.15), the load
average before and after, and writes them into its section of
docs/performance.md (``_report.record``).

Not a test: it measures. Run (with a venv python that has bpy, for the
version line):
    python benchmarks/bench_materials.py [REPEATS]
"""

import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "lib_shading", "tests"))

import numpy as np  # noqa: E402

try:
    import bpy  # noqa: E402,F401  (the Blender version in the report only)
except ImportError:
    pass
import _report  # noqa: E402
from lib_shading import bake, render  # noqa: E402
from lib_shading.camera import Camera  # noqa: E402
from lib_shading.lighting import Light, Material, Viewer  # noqa: E402
from lib_shading.materials import CdSource, MaterialEntry, MaterialTable  # noqa: E402
from test_bake import uv_sphere  # noqa: E402
from test_camera import look  # noqa: E402

MATERIAL = Material(ka=0.1, kd=0.7, ks=0.5, shininess=32.0)
LIGHTS = [Light("POINT", position=(2.0, -3.0, 4.0), color=(1.0, 0.9, 0.8)),
          Light("SUN", axis=(0.3, 0.2, -1.0), color=(0.3, 0.3, 0.4))]
VIEWER = Viewer("PERSPECTIVE", position=(1.0, -6.0, 3.0))


def image_table(mesh):
    pixels = np.random.default_rng(1).random((1024, 1024, 3)).astype(np.float32)
    coords = np.zeros((mesh.n_corners, 3), np.float32)
    coords[:, :2] = mesh.uv
    return MaterialTable.build([MaterialEntry(MATERIAL, CdSource("IMAGE", pixels))], [np.zeros(mesh.n_faces, int)],
                               [mesh.tri_faces], [coords], [mesh.tri_corners])


def timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(repeats=3):
    load_before = os.getloadavg()
    mesh = uv_sphere(226, 222)
    table = image_table(mesh)
    cam = Camera(matrix_world=look((0.0, -4.0, 1.0), (0, 0, 0)), width=1920, height=1080, lens=40)
    objs = [render.SceneObject(mesh)]
    settings = render.RenderSettings("PHONG")
    cases = {
        "texture": (lambda: bake.bake_texture(mesh, "PHONG", MATERIAL, LIGHTS, VIEWER, resolution=2048, margin=0),
                    lambda: bake.bake_texture(mesh, "PHONG", MATERIAL, LIGHTS, VIEWER, resolution=2048, margin=0,
                                              materials=table)),
        "render": (lambda: render.render(objs, cam, MATERIAL, LIGHTS, None, settings),
                   lambda: render.render(objs, cam, MATERIAL, LIGHTS, None, settings, materials=table)),
    }
    times = {k: ([], []) for k in cases}
    for name, (plain, image) in cases.items():
        plain(), image()                                     # warm-up
        for _ in range(repeats):
            times[name][0].append(timed(plain))
            times[name][1].append(timed(image))
    load_after = os.getloadavg()
    lines = [f"{mesh.n_triangles:,} triangles, PHONG, medians of {repeats} alternated runs; Cd from a 1024² "
             "image, bilinear, against a constant Cd. Load average before "
             f"{load_before[0]:.2f}, after {load_after[0]:.2f} (2 cores, shared with other work).", "",
             "| Workload | Constant Cd | Image Cd | Ratio | Goal |", "|---|---|---|---|---|"]
    summary = []
    for name, label in (("texture", "texture bake 2048²"), ("render", "render 1920 x 1080")):
        a, b = statistics.median(times[name][0]), statistics.median(times[name][1])
        ratio = b / a
        print(f"{label}: constant Cd {a:.3f} s, image Cd {b:.3f} s, ratio {ratio:.3f} (goal <= 1.15)")
        lines.append(f"| {label} | {a:.3f} s | {b:.3f} s | {ratio:.2f}x | <= 1.15x |")
    print(f"load average before {load_before}, after {load_after}")
    _report.record("materials", "Image base colour against a constant one", lines,
                   "python benchmarks/bench_materials.py", summary)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
