"""Comparison benchmark: what ``compare`` costs at a few sizes.

The scene is the demo's (``examples/demo.py``: a UV sphere and Suzanne, one
point light, a camera, 1920x1080). For each ``--sizes`` entry it runs the
command a user runs, cold, in its own process:

    blender --command shading_lab compare SCENE.blend --engines cycles --size WxH --output DIR

(the ``blender_tests/blender`` stand-in), and prints the whole command's wall
time with the seconds of each render from its ``compare.json``: ours per mode
and Cycles per mode (at compare's default samples). docs/compare.md points at
the section this writes in docs/performance.md. Not a test: it measures.

    .venv/blender-5.3/bin/python benchmarks/bench_compare.py [--sizes 480x270,640x360,960x540]
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="shading_lab_bench_"))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import install_extension  # noqa: E402

import _report  # noqa: E402

STANDIN = os.path.join(ROOT, "blender_tests", "blender")


def demo_scene(path):
    """The demo's scene (its own ``build_scene``), saved to ``path``."""
    spec = importlib.util.spec_from_file_location("shading_lab_demo", os.path.join(ROOT, "examples", "demo.py"))
    demo = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(demo)
    scene, objects = demo.build_scene()
    bpy.ops.wm.save_as_mainfile(filepath=path)
    return scene.render.resolution_x, scene.render.resolution_y, [o.name for o in objects]


def run_compare(path, size, out_dir):
    """One cold command-line comparison: ``(wall seconds, compare.json)``."""
    env = dict(os.environ, BLENDER_PYTHON=sys.executable)
    t0 = time.perf_counter()
    proc = subprocess.run([STANDIN, "--command", "shading_lab", "compare", path, "--engines", "cycles",
                           "--size", size, "--output", out_dir], capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr)
    with open(os.path.join(out_dir, "compare.json")) as fh:
        return wall, json.load(fh)


def span(values):
    lo, hi = min(values), max(values)
    return f"{lo:.1f} s" if round(lo, 1) == round(hi, 1) else f"{lo:.1f}-{hi:.1f} s"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="480x270,640x360,960x540")
    args = ap.parse_args()
    install_extension.main(tempfile.mkdtemp(prefix="shading_lab_dist_"))
    work = tempfile.mkdtemp(prefix="shading_lab_compare_")
    path = os.path.join(work, "demo.blend")
    w, h, names = demo_scene(path)
    rows = []
    for size in args.sizes.split(","):
        wall, report = run_compare(path, size, os.path.join(work, size))
        renders = report["renders"]
        ours = [r["seconds"] for r in renders if r["what"].startswith("ours_")]
        cycles = [r["seconds"] for r in renders if r["what"].startswith("cycles_")]
        samples = sorted({r.get("samples") for r in renders if r["what"].startswith("cycles_")} - {None})
        default = " (default)" if tuple(report["size"]) == (640, 360) else ""
        rows.append(f"| {report['size'][0]}×{report['size'][1]}{default} | {wall:.1f} s | {span(ours)} | "
                    f"{span(cycles)} | {', '.join(map(str, samples))} |")
        print(f"compare {size}: whole command {wall:.1f} s, ours per mode {span(ours)}, Cycles per mode "
              f"{span(cycles)}", flush=True)
    lines = [f"The demo scene ({' and '.join(names)}, one point light, {w}×{h}), "
             "`blender --command shading_lab compare SCENE.blend --engines cycles --size WxH` in a new process "
             "per size (flat, Gouraud and Phong; the whole command's wall time, and each render's seconds from "
             "its compare.json).", "",
             "| size | whole command | ours per mode | Cycles per mode | Cycles samples |",
             "|---|---|---|---|---|", *rows]
    _report.record("compare", "Compare: the command at a few sizes", lines,
                   f"{_report.python()} benchmarks/bench_compare.py --sizes {args.sizes}")


if __name__ == "__main__":
    main()
