"""Benchmark: the texture target's PHONG bake (bpy-free).

For two ~100k-triangle UV-mapped meshes (a lat-long UV sphere, which covers
nearly the whole square, and a torus unwrapped into 128 islands, which covers
about two thirds of it and needs a margin) at 2048^2 and 4096^2 texels, prints

- shaded texels per second: covered texels / the ``shade`` phase
  (rasterize, interpolate, evaluate the lighting model per texel), and
  covered texels / the whole bake (also set-up and the 16 px margin);
- the peak extra memory (tracemalloc, beyond the image itself) per texel;

and the scanline oracle's texels per second on a small case. Each timing is
the best of ``--repeat`` runs: on a shared machine the best run is the one
least disturbed by other work (the load average is printed).

Run: python benchmarks/bench_raster.py [--quick] [--threads N] [--repeat R]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
import tracemalloc

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from lib_shading import bake, raster  # noqa: E402
from lib_shading.evaluation import scanline  # noqa: E402
from lib_shading.geometry import Mesh  # noqa: E402
from lib_shading.lighting import Light, Material, Viewer  # noqa: E402

MATERIAL = Material(ka=0.1, kd=0.7, ks=0.5, shininess=32.0, base_color=(0.8, 0.5, 0.3))
LIGHTS = [Light("POINT", position=(3.0, -2.0, 4.0))]
VIEWER = Viewer("PERSPECTIVE", position=(0.0, -5.0, 2.0))


def uv_sphere(segments: int, rings: int) -> Mesh:
    """Lat-long UV sphere: ``2 * segments * (rings - 1)`` triangles, smooth
    corner normals, the UV seam and the poles split in UV."""
    th = np.pi * np.arange(1, rings) / rings
    ph = 2 * np.pi * np.arange(segments) / segments
    t, p = np.meshgrid(th, ph, indexing="ij")
    ring = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1).reshape(-1, 3)
    pos = np.vstack([[0.0, 0.0, 1.0], ring, [0.0, 0.0, -1.0]])
    bottom = len(pos) - 1
    s = np.arange(segments)
    s1 = (s + 1) % segments
    u0, u1 = s / segments, (s + 1) / segments

    def vid(r, k):                       # ring r = 0 .. rings - 2
        return 1 + r * segments + k

    top = np.stack([np.zeros(segments, int), vid(0, s), vid(0, s1)], 1)
    top_uv = np.stack([np.stack([(u0 + u1) / 2, np.ones(segments)], 1),
                       np.stack([u0, np.full(segments, 1 - 1 / rings)], 1),
                       np.stack([u1, np.full(segments, 1 - 1 / rings)], 1)], 1)
    r = np.arange(rings - 2)[:, None]
    quads = np.stack([vid(r, s), vid(r + 1, s), vid(r + 1, s1), vid(r, s1)], -1).reshape(-1, 4)
    va, vb = 1 - (r + 1) / rings, 1 - (r + 2) / rings
    uu0, uu1 = np.broadcast_to(u0, (rings - 2, segments)), np.broadcast_to(u1, (rings - 2, segments))
    vva, vvb = np.broadcast_to(va, (rings - 2, segments)), np.broadcast_to(vb, (rings - 2, segments))
    quad_uv = np.stack([np.stack([uu0, vva], -1), np.stack([uu0, vvb], -1),
                        np.stack([uu1, vvb], -1), np.stack([uu1, vva], -1)], 2).reshape(-1, 4, 2)
    bot = np.stack([vid(rings - 2, s), np.full(segments, bottom), vid(rings - 2, s1)], 1)
    bot_uv = np.stack([np.stack([u0, np.full(segments, 1 / rings)], 1),
                       np.stack([(u0 + u1) / 2, np.zeros(segments)], 1),
                       np.stack([u1, np.full(segments, 1 / rings)], 1)], 1)
    sizes = np.concatenate([np.full(segments, 3), np.full(len(quads), 4), np.full(segments, 3)])
    corner_verts = np.concatenate([top.ravel(), quads.ravel(), bot.ravel()])
    uv = np.concatenate([top_uv.reshape(-1, 2), quad_uv.reshape(-1, 2), bot_uv.reshape(-1, 2)])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    mesh = Mesh(pos, corner_verts, starts, sizes, uv=uv)
    mesh.corner_normals = pos[corner_verts]
    return mesh


def torus_islands(nu: int, nv: int, islands_u: int = 16, islands_v: int = 8) -> Mesh:
    """Torus of ``nu x nv`` quads (``2 nu nv`` triangles), unwrapped into
    ``islands_u x islands_v`` rectangular UV islands packed in a grid with
    gaps, as a typical unwrap: coverage about two thirds, margin needed."""
    R, r = 2.0, 0.7
    i, j = np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij")
    uang, vang = i * 2 * np.pi / nu, j * 2 * np.pi / nv
    pos = np.stack([(R + r * np.cos(vang)) * np.cos(uang), (R + r * np.cos(vang)) * np.sin(uang),
                    r * np.sin(vang)], -1).reshape(-1, 3)
    normal = np.stack([np.cos(vang) * np.cos(uang), np.cos(vang) * np.sin(uang), np.sin(vang)], -1).reshape(-1, 3)
    a = i * nv + j
    b = ((i + 1) % nu) * nv + j
    c = ((i + 1) % nu) * nv + (j + 1) % nv
    d = i * nv + (j + 1) % nv
    quads = np.stack([a, b, c, d], -1).reshape(-1, 4)
    # UV: quad (i, j) corner (di, dj) -> island (i // pu, j // pv), local cell.
    pu, pv = nu // islands_u, nv // islands_v
    cell_u, cell_v = 1.0 / islands_u, 1.0 / islands_v
    pad = 0.1
    corner_uv = []
    for di, dj in ((0, 0), (1, 0), (1, 1), (0, 1)):
        ii, jj = i + di, j + dj
        iu, iv = i // pu, j // pv
        lu = (ii - iu * pu) / pu
        lv = (jj - iv * pv) / pv
        u = (iu + pad + (1 - 2 * pad) * lu) * cell_u
        v = (iv + pad + (1 - 2 * pad) * lv) * cell_v
        corner_uv.append(np.stack([u, v], -1).reshape(-1, 2))
    uv = np.stack(corner_uv, 1).reshape(-1, 2)
    sizes = np.full(len(quads), 4)
    mesh = Mesh(pos, quads.ravel(), np.arange(len(quads)) * 4, sizes, uv=uv)
    mesh.corner_normals = normal[quads.ravel()]
    return mesh


def load_average() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def bench_bake(name, mesh, n, threads, repeat):
    best = None
    for _ in range(repeat):
        image, stats = bake.bake_texture(mesh, "PHONG", MATERIAL, LIGHTS, VIEWER, "BLENDER",
                                         resolution=n, margin=16, threads=threads)
        if best is None or stats.seconds["total"] < best.seconds["total"]:
            best = stats
        del image
    tracemalloc.start()
    image, _ = bake.bake_texture(mesh, "PHONG", MATERIAL, LIGHTS, VIEWER, "BLENDER",
                                 resolution=n, margin=16, threads=threads)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    # The image may live in a memory map (bake._zeros), which tracemalloc does not see.
    extra = peak - (0 if bake.is_mapped(image) else image.nbytes)
    del image
    s = best.seconds
    print(f"  {name:<14} {n:>5}^2  {best.triangles:>7} tris  covered {best.covered / n / n:5.1%}  "
          f"setup {s['setup']:.3f}s  shade {s['shade']:.3f}s  margin {s['margin']:.3f}s  total {s['total']:.3f}s")
    print(f"  {'':<14} shaded texels/s: {best.covered / s['shade'] / 1e6:6.1f} M (shade phase)   "
          f"{best.covered / s['total'] / 1e6:6.1f} M (whole bake)   "
          f"peak extra memory {extra / 1e6:7.1f} MB = {extra / n / n:5.1f} B/texel")
    return best


def bench_oracle():
    """The scanline oracle (pure Python) on a small case: a 12 x 6 UV sphere
    at 64^2, Phong with a plain-Python per-texel model."""
    mesh = uv_sphere(12, 6)
    n = 64
    tris = raster.uv_to_pixel(mesh.uv[mesh.tri_corners], n, n)
    pos = mesh.positions[mesh.corner_verts[mesh.tri_corners]]
    nrm = mesh.corner_normals[mesh.tri_corners]
    light = (3.0, -2.0, 4.0)
    eye = (0.0, -5.0, 2.0)

    def shade(p, nn):
        if nn is None:
            return (0.1,)
        lx, ly, lz = (light[k] - p[k] for k in range(3))
        ll = math.sqrt(lx * lx + ly * ly + lz * lz)
        ndl = (nn[0] * lx + nn[1] * ly + nn[2] * lz) / ll
        return (0.1 + 0.7 * max(0.0, ndl),)

    s = raster.subpixel_bits(tris, n, n)
    t0 = time.perf_counter()
    out = scanline.scanline_phong(tris.tolist(), nrm.tolist(), n, n, s, shade, positions=pos.tolist())
    dt = time.perf_counter() - t0
    t0 = time.perf_counter()
    vectorised = sum(len(f.pixel) for f in raster.rasterize(tris, n, n))
    dv = time.perf_counter() - t0
    print(f"  scanline oracle (pure Python), {len(tris)} triangles at {n}^2: {len(out)} texels in {dt:.3f}s "
          f"= {len(out) / dt / 1e3:.1f} k texels/s   (raster.rasterize: {vectorised} texels in {dv * 1e3:.1f} ms)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="1024^2 and 2048^2 only, one repeat")
    ap.add_argument("--threads", type=int, default=None, help="worker threads (default: CPUs)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    resolutions = (1024, 2048) if args.quick else (2048, 4096)
    repeat = 1 if args.quick else args.repeat
    print(f"bench_raster: numpy {np.__version__}, python {sys.version.split()[0]}, "
          f"{os.cpu_count()} CPUs, threads {args.threads or 'default'}, load average {load_average()}")
    t0 = time.perf_counter()
    meshes = [("uv sphere", uv_sphere(256, 197)), ("torus islands", torus_islands(512, 98, 16, 7))]
    print(f"  meshes built in {time.perf_counter() - t0:.2f}s")
    for name, mesh in meshes:
        for n in resolutions:
            bench_bake(name, mesh, n, args.threads, repeat)
    bench_oracle()
    print(f"  load average after: {load_average()}")


if __name__ == "__main__":
    main()
