"""Benchmark: the cost of Auto's estimate against the PHONG bake, and a least
squares fit of ``auto.ESTIMATE_COST["TEXTURE"]`` (bpy-free).

For the sweep's scenes (12 to 4,096 triangles) at lattice levels 2, 4 and 8,
times ``auto.choose`` (the level forced) and, in turn with it, the PHONG bake
of a reference scene at the sweep's texture size, so that both see the same
moments of the machine; each pair is the best of ``--repeat`` runs. The cost
is expressed in PHONG texels (``choose`` seconds over the seconds per covered
texel), which is what the gate compares, then fitted as ``fixed + triangles
* (triangle + sample * samples)`` by least squares on relative residuals.
Prints, per point, the measured cost, the current constants' model and the
fit's, and the fitted constants beside the current ones; then, for the
sweep's texture points at ``--resolution``, the level the current constants
choose and the estimate's measured share of the PHONG time there.

The PHONG bake of a fresh process is up to twice as slow as inside the
sweep: glibc returns each large freed array to the system, so every bake
pays the page faults of new memory, while in the sweep (after its large
truth arrays) the heap keeps them. The script therefore runs itself with
``MALLOC_MMAP_THRESHOLD_`` and ``MALLOC_TRIM_THRESHOLD_`` raised (``--cold``:
not), so that its PHONG texel costs what it costs in the sweep.

Run: python benchmarks/bench_estimate_cost.py [--resolution 1024] [--repeat 5] [--cold]
Not a test: it measures.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from lib_shading import auto  # noqa: E402
from lib_shading.evaluation import analytic, sweep  # noqa: E402

#: Meshes of the fit: (scene, segments).
FIT_MESHES = (("cube", 8), ("plane", 4), ("sphere", 8), ("torus", 8), ("sphere", 16), ("torus", 16),
              ("cube", 32), ("plane", 16), ("sphere", 32), ("torus", 32), ("plane", 32), ("sphere", 48),
              ("sphere", 64), ("torus", 64))
FIT_LEVELS = (2, 4, 8)
#: glibc's settings that keep large freed arrays in the heap (as in the sweep).
WARM_HEAP = {"MALLOC_MMAP_THRESHOLD_": "1000000000", "MALLOC_TRIM_THRESHOLD_": "4000000000"}
#: The reference scene whose PHONG bake sets the cost of one texel.
REFERENCE = ("torus", 16)


def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _peaks(scene) -> int:
    return len(scene.lights) if scene.material.ks > 0 and scene.viewer is not None else 0


def _choose_at(scene, level, texels):
    """``auto.choose`` with the lattice level forced to ``level``."""
    real = auto.estimate_level
    auto.estimate_level = lambda *args, **kwargs: level
    try:
        return auto.choose(scene.mesh, scene.material, scene.lights, scene.viewer, auto.DEFAULT_TOLERANCE,
                           texels=texels)
    finally:
        auto.estimate_level = real


def measure(resolution: int, repeat: int):
    """Rows ``(scene, segments, triangles, samples, level, cost in texels, choose s, PHONG s per texel)``."""
    ref = analytic.make_scene(*REFERENCE)
    covered = sweep.bake_job(ref, resolution, "PHONG")[0].stats.covered
    rows = []
    for name, seg in FIT_MESHES:
        scene = analytic.make_scene(name, seg)
        for level in FIT_LEVELS:
            choose = phong = np.inf
            for _ in range(repeat):      # in turns: both see the same moments of the machine
                choose = min(choose, _best(lambda: _choose_at(scene, level, 10 ** 9), 1))
                phong = min(phong, _best(lambda: sweep.bake_job(ref, resolution, "PHONG"), 1))
            per_texel = phong / covered
            rows.append((name, seg, scene.mesh.n_triangles, auto.lattice_size(level) + _peaks(scene), level,
                         choose / per_texel, choose, per_texel))
    return rows


def fit(rows) -> dict:
    a = np.array([[1.0, r[2], r[2] * r[3]] for r in rows])
    y = np.array([r[5] for r in rows])
    c, *_ = np.linalg.lstsq(a / y[:, None], np.ones(len(y)), rcond=None)
    return {"fixed": float(c[0]), "triangle": float(c[1]), "sample": float(c[2])}


def model(c, triangles, samples) -> float:
    return c["fixed"] + triangles * (c["triangle"] + c["sample"] * samples)


def check_points(resolution: int, repeat: int):
    """Per texture point of the sweep where Auto estimates: the chosen level,
    the gate's modelled share and the measured share of the PHONG time."""
    for name in analytic.SCENES:
        for seg in (8, 16, 32, 64):
            scene = analytic.make_scene(name, seg)
            texels = auto.expected_texels(scene.mesh, resolution)
            n = scene.mesh.n_triangles
            level = auto.estimate_level(n, texels, "TEXTURE", _peaks(scene))
            if not level:
                print(f"  {name:<6} {seg:4} {n:6} triangles: level 0 (Phong everywhere, no estimate)")
                continue
            choose = phong = np.inf
            for _ in range(repeat):
                choose = min(choose, _best(lambda: auto.choose(scene.mesh, scene.material, scene.lights,
                                                               scene.viewer, auto.DEFAULT_TOLERANCE,
                                                               texels=texels), 1))
                phong = min(phong, _best(lambda: sweep.bake_job(scene, resolution, "PHONG"), 1))
            modelled = auto.estimate_cost(n, auto.lattice_size(level) + _peaks(scene)) / texels
            print(f"  {name:<6} {seg:4} {n:6} triangles: level {level:2}, estimate {choose * 1e3:6.2f} ms, "
                  f"PHONG {phong * 1e3:6.1f} ms, share {choose / phong:.3f} (modelled {modelled:.3f}, "
                  f"budget {auto.ESTIMATE_BUDGET:.2f})")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=1024)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--cold", action="store_true", help="keep glibc's default (a fresh process's PHONG cost)")
    args = ap.parse_args(argv)
    if not args.cold and any(os.environ.get(k) != v for k, v in WARM_HEAP.items()):
        os.execve(sys.executable, [sys.executable, os.path.abspath(__file__), *sys.argv[1:]],
                  dict(os.environ, **WARM_HEAP))
    print(f"bench_estimate_cost: numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load average {sweep.load_average()}; best of {args.repeat}, texture {args.resolution}^2, "
          f"{'cold' if args.cold else 'warm'} heap")
    rows = measure(args.resolution, args.repeat)
    fitted = fit(rows)
    current = auto.ESTIMATE_COST["TEXTURE"]
    print("  scene  segs   tris samples level  measured  current model  fitted model  (PHONG texels)")
    for name, seg, n, s, level, cost, choose, per_texel in rows:
        print(f"  {name:<6} {seg:4} {n:6} {s:5} {level:5}  {cost:9.0f}  {model(current, n, s):13.0f}  "
              f"{model(fitted, n, s):12.0f}   ({choose * 1e3:.2f} ms, {per_texel * 1e6:.4f} us/texel)")
    pt = np.array([r[7] for r in rows])
    print(f"  PHONG per texel: {np.min(pt) * 1e6:.4f} to {np.max(pt) * 1e6:.4f} us (median "
          f"{np.median(pt) * 1e6:.4f})")
    print("  fitted:  " + ", ".join(f"{k} {v:.3g}" for k, v in fitted.items()))
    print("  current: " + ", ".join(f"{k} {v:.3g}" for k, v in current.items()))
    print("  the sweep's points at the current constants:")
    check_points(args.resolution, args.repeat)
    print(f"  load average after: {sweep.load_average()}")


if __name__ == "__main__":
    main()
