"""Benchmark: Auto against PHONG at chosen points of the bench sweep, for two
versions of ``lib_shading`` alternating in one process (bpy-free).

Each point is timed as the sweep times it (:mod:`lib_shading.evaluation.sweep`:
``bake_job`` / ``render_job``, Auto including ``auto.choose``). The versions
and modes run in turns, so both see the same slow and fast moments of a
shared machine; the script prints, per version and point, the best of the
rounds for FLAT, GOURAUD, PHONG and AUTO, the time of ``auto.choose`` and
Auto's time over PHONG's (the sweep's ``vs_phong_seconds``).

    python benchmarks/bench_auto_ab.py REV_A [REV_B] [--rounds 5]
        [--points texture:plane:32:0.02 render:sphere:8:0.02 ...]

``REV_B`` defaults to ``WORK``, the working tree. A point is
``target:scene:segments:tolerance`` (texture at 1024^2, render at 384^2, the
sweep's sizes). Not a test: it measures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_ab import import_versions  # noqa: E402
import bench_raster  # noqa: E402

#: The points of the sweep where Auto was measured above 1.15x PHONG.
POINTS = ("texture:torus:32:0.005", "texture:torus:32:0.02", "texture:torus:32:0.05", "texture:plane:32:0.005",
          "texture:plane:32:0.02", "texture:plane:32:0.05", "texture:plane:16:0.02", "texture:cube:64:0.02",
          "render:sphere:8:0.02", "render:plane:8:0.02")
MODES = ("FLAT", "GOURAUD", "PHONG", "AUTO")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev_a")
    ap.add_argument("rev_b", nargs="?", default="WORK")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--resolution", type=int, default=1024)
    ap.add_argument("--render-size", type=int, default=384)
    ap.add_argument("--points", nargs="*", default=POINTS)
    args = ap.parse_args(argv)
    versions = import_versions(args.rev_a, args.rev_b, ["evaluation.sweep", "evaluation.analytic"],
                               "shading_lab_auto_ab_")
    print(f"bench_auto_ab: numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load average {bench_raster.load_average()}; {args.rounds} rounds, best of each")
    for point in args.points:
        target, name, seg, tol = point.split(":")
        seg, tol = int(seg), float(tol)
        best = {(v, m): np.inf for v in versions for m in MODES}
        choose = {v: np.inf for v in versions}
        jobs = {}
        for label, (rev, sweep, analytic) in versions.items():
            scene = analytic.make_scene(name, seg)
            if target == "texture":
                jobs[label] = lambda mode, sweep=sweep, scene=scene: sweep.bake_job(
                    scene, args.resolution, mode, tol if mode == "AUTO" else None)
            else:
                camera = sweep.render_camera(scene, args.render_size)
                jobs[label] = lambda mode, sweep=sweep, scene=scene, camera=camera: sweep.render_job(
                    scene, camera, mode, tol if mode == "AUTO" else None)
        for r in range(args.rounds):
            for label in (("A", "B") if r % 2 == 0 else ("B", "A")):
                for mode in MODES:
                    t0 = time.perf_counter()
                    _, choice = jobs[label](mode)
                    dt = time.perf_counter() - t0
                    best[label, mode] = min(best[label, mode], dt)
                    if choice is not None:
                        choose[label] = min(choose[label], choice.report.seconds)
        for label, (rev, *_) in versions.items():
            cells = "  ".join(f"{m} {best[label, m] * 1e3:7.2f}" for m in MODES)
            print(f"  {point:<24} {label} {rev:<8} ms: {cells}  choose {choose[label] * 1e3:6.2f}  "
                  f"auto/phong {best[label, 'AUTO'] / best[label, 'PHONG']:.2f}")
    print(f"  load average after: {bench_raster.load_average()}")


if __name__ == "__main__":
    main()
