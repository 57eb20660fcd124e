"""Benchmark: the texture bake (or the render) of two versions of
``lib_shading``, alternating in one process (bpy-free).

On a shared machine the time of one bake moves by tens of per cent from run
to run, which hides a change of a few per cent. This script takes the
``lib_shading`` of two git revisions (or the working tree, ``WORK``), imports
each under its own name, and bakes the same mesh with them in turns, A B B A
A B ..., so that both see the same slow and fast moments. It prints, for each,
the median and the minimum of every phase of ``BakeStats.seconds``.

    python benchmarks/bench_ab.py REV_A [REV_B] [--threads 2] [--size 2048]
                                  [--rounds 10] [--mesh sphere|torus]
    python benchmarks/bench_ab.py REV_A [REV_B] --render [--dense] [--rounds 10]

``REV_B`` defaults to ``WORK``, the working tree. The meshes are those of
``bench_raster.py`` (a UV sphere of 100,352 triangles, or a torus unwrapped
into 128 islands), PHONG, one point light, margin 16. ``--render``: instead
a PHONG render at 1920 x 1080 of the UV sphere of ``bench_render.py``
(256 x 200, 101,888 triangles; with ``--dense`` 2828 x 1414, 7,991,928
triangles), its normals per vertex as Blender gives a smooth mesh's, seen
from the camera of those scenes, and the phases of ``RenderResult.seconds``
and ``stages``. Not a test: it measures.
"""

from __future__ import annotations

import argparse
import importlib
import os
import subprocess
import sys
import tempfile

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bench_raster  # noqa: E402

PHASES = ("setup", "shade", "margin", "total")


def materialise(rev: str, package: str, into: str) -> str:
    """Write ``lib_shading`` of ``rev`` (``WORK``: the working tree) as the
    package ``into/package``, its subpackages too (not the tests); returns
    the package name."""
    target = os.path.join(into, package)
    if rev == "WORK":
        listing = [os.path.relpath(os.path.join(d, name), ROOT)
                   for d, _, names in os.walk(os.path.join(ROOT, "lib_shading")) for name in names]
    else:
        listing = subprocess.run(["git", "-C", ROOT, "ls-tree", "-r", "--name-only", rev, "lib_shading/"],
                                 capture_output=True, text=True, check=True).stdout.split()
    for path in listing:
        inner = os.path.relpath(path, "lib_shading")
        if not path.endswith(".py") or inner.split(os.sep)[0] == "tests":
            continue
        if rev == "WORK":
            with open(os.path.join(ROOT, path)) as fh:
                text = fh.read()
        else:
            text = subprocess.run(["git", "-C", ROOT, "show", f"{rev}:{path}"], capture_output=True, text=True,
                                  check=True).stdout
        os.makedirs(os.path.dirname(os.path.join(target, inner)), exist_ok=True)
        with open(os.path.join(target, inner), "w") as fh:
            fh.write(text)
    return package


def import_versions(rev_a: str, rev_b: str, modules, prefix: str = "shading_lab_ab_") -> dict:
    """``{"A": (rev_a, module, ...), "B": (rev_b, ...)}``: the ``modules``
    (names inside ``lib_shading``, such as ``"bake"``) of each revision,
    materialised into a new temporary folder and imported under their own
    package names."""
    into = tempfile.mkdtemp(prefix=prefix)
    sys.path.insert(0, into)
    versions = {}
    for label, rev in (("A", rev_a), ("B", rev_b)):
        package = materialise(rev, f"lib_shading_{label.lower()}", into)
        versions[label] = (rev, *(importlib.import_module(f"{package}.{m}") for m in modules))
    return versions


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rev_a")
    ap.add_argument("rev_b", nargs="?", default="WORK")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--size", type=int, default=2048)
    ap.add_argument("--rounds", type=int, default=10, help="bakes of each version")
    ap.add_argument("--mesh", choices=("sphere", "torus"), default="sphere")
    ap.add_argument("--render", action="store_true", help="the render at 1920 x 1080 instead of the bake")
    ap.add_argument("--dense", action="store_true", help="--render: the 7,991,928-triangle sphere")
    args = ap.parse_args(argv)
    if args.render:
        return main_render(args)
    versions = import_versions(args.rev_a, args.rev_b, ["bake"])
    mesh = bench_raster.uv_sphere(256, 197) if args.mesh == "sphere" else bench_raster.torus_islands(512, 98, 16, 7)
    print(f"bench_ab: numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load average {bench_raster.load_average()}; {args.mesh} {args.size}^2, {args.threads} threads, "
          f"{args.rounds} bakes each, in turns")
    times = {label: [] for label in versions}
    for r in range(args.rounds):
        order = ("A", "B") if r % 2 == 0 else ("B", "A")
        for label in order:
            bake = versions[label][1]
            image, stats = bake.bake_texture(mesh, "PHONG", bench_raster.MATERIAL, bench_raster.LIGHTS,
                                             bench_raster.VIEWER, "BLENDER", resolution=args.size, margin=16,
                                             threads=args.threads)
            times[label].append([stats.seconds[p] for p in PHASES])
            del image
    for label, (rev, _) in versions.items():
        t = np.array(times[label])
        cells = "  ".join(f"{p} {np.median(t[:, k]):.3f} ({t[:, k].min():.3f})" for k, p in enumerate(PHASES))
        print(f"  {label} {rev:<10} median (min) s: {cells}")
    print(f"  load average after: {bench_raster.load_average()}")


def render_scene(dense: bool):
    """``(mesh, camera matrix_world)`` of ``--render``: the sphere with its
    vertex normals (the unit sphere's positions), the camera at (0, -4.2, 0)
    looking along +y."""
    mesh = bench_raster.uv_sphere(*((2828, 1415) if dense else (256, 201)))
    mesh.uv = mesh.corner_normals = None
    mesh.vertex_normals = mesh.positions.copy()
    look = np.array([[1.0, 0, 0, 0], [0, 0, -1, -4.2], [0, 1, 0, 0], [0, 0, 0, 1]])
    return mesh, look


def main_render(args):
    versions = import_versions(args.rev_a, args.rev_b, ["render", "camera"])
    mesh, look = render_scene(args.dense)
    lights = [bench_raster.Light("POINT", position=(2.0, -2.5, 3.0)),
              bench_raster.Light("POINT", position=(-3.0, -1.5, 1.0))]
    print(f"bench_ab --render: numpy {np.__version__}, python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load average {bench_raster.load_average()}; {mesh.n_triangles:,} triangles, 1920 x 1080, "
          f"{args.threads} threads, {args.rounds} renders each, in turns")
    times = {label: [] for label in versions}
    names = None
    for r in range(args.rounds):
        for label in (("A", "B") if r % 2 == 0 else ("B", "A")):
            _, render, camera = versions[label]
            cam = camera.Camera(matrix_world=look, width=1920, height=1080)
            obj = render.SceneObject(mesh, "Sphere")
            res = render.render([obj], cam, bench_raster.MATERIAL, lights, settings=render.RenderSettings("PHONG"),
                                threads=args.threads)
            phases = {"total": res.seconds["total"], **res.stages}
            names = names or list(phases)
            times[label].append([phases.get(p, 0.0) for p in names])
            del res
    for label, (rev, _, _) in versions.items():
        t = np.array(times[label])
        cells = "  ".join(f"{p} {np.median(t[:, k]):.3f} ({t[:, k].min():.3f})" for k, p in enumerate(names))
        print(f"  {label} {rev:<10} median (min) s: {cells}")
    print(f"  load average after: {bench_raster.load_average()}")


if __name__ == "__main__":
    main()
