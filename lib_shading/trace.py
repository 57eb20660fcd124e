"""Wavefront ray queries over a :class:`~lib_shading.bvh.BVH`, in NumPy.

Two queries over many rays at once:

- :func:`intersect_p` -- is there any hit with ``0 < t < t_max``? (shadows)
- :func:`intersect` -- the closest hit: ``t``, triangle, barycentrics
  (for rays from the eye and reflections: a hit's point is
  ``o + t d`` and its attributes interpolate with ``(1 - b1 - b2, b1, b2)``
  over the triangle's corners).

A ray is ``o + t d`` with ``o (n, 3)`` and ``d (n, 3)`` in world space
(``d`` need not be unit length: a shadow ray to a point light uses
``d = light - o`` and ``t_max = 1``). Rays are taken in blocks of
``BLOCK_RAYS``; each ray of a block has its own stack (a row of an ``(n,
depth) int32`` array) and every step pops one entry of each active ray:
an internal node tests its two children's boxes (slab test, with pbrt's
conservative ``1 + 2 gamma(3)`` widening) and pushes those hit; a leaf tests
its triangles. A ray leaves the block's active set when its stack is empty
or, for :func:`intersect_p`, at its first hit. Nothing loops over rays in
Python: a step is a few dozen NumPy calls over the active rays.

The ray/triangle test is the watertight one of Woop, Benthin and Wald (2013):
the ray's direction is permuted so that its largest component is z, the
triangle is sheared into the ray's space, and the three edge functions
decide; an edge function that is exactly 0 in float32 is recomputed in
float64, so a ray through a shared edge or vertex hits at least one of the
triangles sharing it (no leak), whatever the triangles' orientation (both
sides hit).

Self-intersection is avoided by one rule, :func:`offset_ray_origin` (Wächter
and Binder, *A Fast and Robust Method for Avoiding Self-Intersection*, Ray
Tracing Gems, ch. 6): the origin moves along the geometric normal by a fixed
number of float32 ulps of its coordinates (so the offset scales with the
distance from the BVH's origin), or by a small absolute amount near 0.
"""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from .bvh import BVH

#: Rays traversed together (one stack row each); bounds memory to about
#: ``BLOCK_RAYS * (4 * depth + 100)`` bytes per thread.
BLOCK_RAYS = 1 << 16

#: Wächter and Binder's constants (Ray Tracing Gems, ch. 6): ``ORIGIN`` is the
#: distance from 0 below which the offset is absolute (``FLOAT_SCALE``
#: along the normal), ``INT_SCALE`` the offset in float32 ulps elsewhere.
OFFSET_ORIGIN = 1.0 / 32.0
OFFSET_FLOAT_SCALE = 1.0 / 65536.0
OFFSET_INT_SCALE = 256.0

#: pbrt's gamma(3) = 3u / (1 - 3u), u = 2**-24: a slab test's far distance is
#: widened by ``1 + 2 gamma(3)`` so rounding never misses a box.
_GAMMA3 = 3 * 2.0 ** -24 / (1 - 3 * 2.0 ** -24)
_WIDEN = np.float32(1 + 2 * _GAMMA3)


def offset_ray_origin(p: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Move ``p (k, 3) float32`` off its surface along ``n (k, 3)``.

    ``n`` is the surface's geometric normal, pointing to the side the ray
    leaves on (flip it for a ray leaving the back). Points are relative to
    the BVH's origin (:func:`to_local`). Returns ``(k, 3) float32``.
    """
    p = np.ascontiguousarray(p, dtype=np.float32)
    n = np.asarray(n, dtype=np.float32)
    of_i = (OFFSET_INT_SCALE * n).astype(np.int32)
    bits = p.view(np.int32)
    moved = np.where(p < 0, bits - of_i, bits + of_i).view(np.float32)
    near = np.abs(p) < OFFSET_ORIGIN
    return np.where(near, p + np.float32(OFFSET_FLOAT_SCALE) * n, moved).astype(np.float32)


def to_local(bvh: BVH, points) -> np.ndarray:
    """World points ``(k, 3)`` -> float32 relative to ``bvh.origin``."""
    return (np.asarray(points, dtype=np.float64) - bvh.origin).astype(np.float32)


@dataclass
class Hits:
    """Closest hits of ``n`` rays: ``t (n,) float32`` (inf: none), ``tri (n,)
    int32`` (-1: none), ``b1, b2 (n,) float32`` barycentrics of vertices 1
    and 2 (vertex 0 has ``1 - b1 - b2``)."""

    t: np.ndarray
    tri: np.ndarray
    b1: np.ndarray
    b2: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.tri >= 0


@dataclass
class TraceStats:
    """Counts and times of a query (summed over blocks and threads)."""

    rays: int = 0
    steps: int = 0
    node_visits: int = 0
    box_tests: int = 0
    tri_tests: int = 0
    time_nodes: float = 0.0
    time_triangles: float = 0.0
    time_total: float = 0.0

    def add(self, other: "TraceStats") -> None:
        for k in self.__dataclass_fields__:
            setattr(self, k, getattr(self, k) + getattr(other, k))


class _Rays:
    """Per-ray set-up of a block: origins, inverse directions, shear."""

    def __init__(self, o, d, t_max):
        self.o = o
        self.d = d
        with np.errstate(divide="ignore"):
            self.inv = (np.float32(1.0) / d).astype(np.float32)
        self.t_max = t_max
        a = np.abs(d)
        kz = np.argmax(a, axis=1)
        kx = (kz + 1) % 3
        ky = (kx + 1) % 3
        dz = np.take_along_axis(d, kz[:, None], 1)[:, 0]
        swap = dz < 0          # keep the winding: swap kx and ky
        kx, ky = np.where(swap, ky, kx), np.where(swap, kx, ky)
        self.perm = np.stack([kx, ky, kz], axis=1).astype(np.intp)
        dx = np.take_along_axis(d, kx[:, None], 1)[:, 0]
        dy = np.take_along_axis(d, ky[:, None], 1)[:, 0]
        self.sx = (dx / dz).astype(np.float32)
        self.sy = (dy / dz).astype(np.float32)
        self.sz = (np.float32(1.0) / dz).astype(np.float32)


def _triangle_test(bvh: BVH, rays: _Rays, ray: np.ndarray, tri: np.ndarray, t_max: np.ndarray):
    """Watertight test of pairs (``ray (p,)``, ``tri (p,)``) against ``t_max (p,)``.

    Returns ``hit (p,) bool`` and, for the hits only, ``t, b1, b2``.
    """
    V = bvh.tri[tri] - rays.o[ray][:, None, :]                      # (p, 3, 3)
    P = np.take_along_axis(V, rays.perm[ray][:, None, :], axis=2)   # permuted coords
    pz = P[:, :, 2]
    X = P[:, :, 0] - rays.sx[ray][:, None] * pz
    Y = P[:, :, 1] - rays.sy[ray][:, None] * pz
    U = X[:, 2] * Y[:, 1] - Y[:, 2] * X[:, 1]
    Vv = X[:, 0] * Y[:, 2] - Y[:, 0] * X[:, 2]
    W = X[:, 1] * Y[:, 0] - Y[:, 1] * X[:, 0]
    zero = (U == 0) | (Vv == 0) | (W == 0)
    if zero.any():
        Xd, Yd = X[zero].astype(np.float64), Y[zero].astype(np.float64)
        U[zero] = (Xd[:, 2] * Yd[:, 1] - Yd[:, 2] * Xd[:, 1]).astype(np.float32)
        Vv[zero] = (Xd[:, 0] * Yd[:, 2] - Yd[:, 0] * Xd[:, 2]).astype(np.float32)
        W[zero] = (Xd[:, 1] * Yd[:, 0] - Yd[:, 1] * Xd[:, 0]).astype(np.float32)
        # float64 products rounded to float32 keep their sign (a tiny
        # non-zero product never rounds to 0 there); exact zeros stay 0.
    neg = (U < 0) | (Vv < 0) | (W < 0)
    pos = (U > 0) | (Vv > 0) | (W > 0)
    det = U + Vv + W
    inside = ~(neg & pos) & (det != 0)
    Z = rays.sz[ray][:, None] * pz
    T = U * Z[:, 0] + Vv * Z[:, 1] + W * Z[:, 2]
    # t = T / det in (0, t_max), without dividing: compare with det's sign.
    sdet = np.sign(det)
    Ts = T * sdet
    ad = np.abs(det)
    hit = inside & (Ts > 0) & (Ts < t_max * ad)
    return hit, T, det, Vv, W


def _trace_block(bvh: BVH, o, d, t_max, closest: bool, stats: TraceStats):
    n = o.shape[0]
    rays = _Rays(o, d, t_max.copy())
    D = bvh.depth + 3
    stack = np.empty(n * D, dtype=np.int32)
    stack[0::D] = 0
    sp = np.ones(n, dtype=np.int64)
    occluded = np.zeros(n, dtype=bool)
    best_tri = np.full(n, -1, dtype=np.int32)
    b1 = np.zeros(n, dtype=np.float32)
    b2 = np.zeros(n, dtype=np.float32)
    active = np.arange(n, dtype=np.int64)
    if bvh.ref_tri.size == 0:
        active = active[:0]
    tmax = rays.t_max
    t_nodes = t_tris = 0.0
    while active.size:
        stats.steps += 1
        c0 = time.perf_counter()
        s = sp[active] - 1
        sp[active] = s
        e = stack[active * D + s]
        inner = e >= 0
        a = active[inner]
        if a.size:
            node = e[inner]
            stats.node_visits += a.size
            stats.box_tests += 2 * a.size
            B = bvh.child_boxes[node]                       # (k, 12)
            oa = rays.o[a]
            ia = rays.inv[a]
            tm = tmax[a]
            t0 = (B[:, 0:3] - oa) * ia
            t1 = (B[:, 3:6] - oa) * ia
            t2 = (B[:, 6:9] - oa) * ia
            t3 = (B[:, 9:12] - oa) * ia
            nearL = np.fmax(np.fmax.reduce(np.fmin(t0, t1), axis=1), 0)
            farL = np.fmin(np.fmin.reduce(np.fmax(t0, t1), axis=1), tm) * _WIDEN
            nearR = np.fmax(np.fmax.reduce(np.fmin(t2, t3), axis=1), 0)
            farR = np.fmin(np.fmin.reduce(np.fmax(t2, t3), axis=1), tm) * _WIDEN
            hitL = nearL <= farL
            hitR = nearR <= farR
            kids = bvh.children[node]
            # Push the far child first so the near one is popped next.
            rfirst = nearR > nearL
            first = np.where(rfirst, kids[:, 1], kids[:, 0])
            second = np.where(rfirst, kids[:, 0], kids[:, 1])
            h1 = np.where(rfirst, hitR, hitL)
            h2 = np.where(rfirst, hitL, hitR)
            base = a * D + sp[a]
            stack[base] = first
            base = base + h1
            # A missed "first" is overwritten by "second"; an entry above
            # the new top is ignored.
            stack[base] = second
            sp[a] += h1.astype(np.int64) + h2
        c1 = time.perf_counter()
        la = active[~inner]
        if la.size:
            leaf = ~e[~inner]
            start = bvh.leaf_start[leaf]
            cnt = bvh.leaf_start[leaf + 1] - start
            ray = np.repeat(la, cnt)
            offs = np.arange(ray.size) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            ref = np.repeat(start, cnt) + offs
            tri = bvh.ref_tri[ref]
            stats.tri_tests += ray.size
            hit, T, det, Vv, W = _triangle_test(bvh, rays, ray, tri, tmax[ray])
            if hit.any():
                hr = ray[hit]
                if not closest:
                    occluded[hr] = True
                    sp[hr] = 0
                else:
                    t = (T[hit] / det[hit]).astype(np.float32)
                    np.minimum.at(tmax, hr, t)
                    win = t == tmax[hr]
                    wr = hr[win]
                    best_tri[wr] = tri[hit][win]
                    b1[wr] = (Vv[hit][win] / det[hit][win])
                    b2[wr] = (W[hit][win] / det[hit][win])
        c2 = time.perf_counter()
        t_nodes += c1 - c0
        t_tris += c2 - c1
        active = active[sp[active] > 0]
    stats.time_nodes += t_nodes
    stats.time_triangles += t_tris
    stats.rays += n
    if closest:
        t = np.where(best_tri >= 0, tmax, np.float32(np.inf)).astype(np.float32)
        return t, best_tri, b1, b2
    return occluded


def _run(bvh, o, d, t_max, closest, threads, stats):
    o = np.ascontiguousarray(o, dtype=np.float32).reshape(-1, 3)
    d = np.ascontiguousarray(d, dtype=np.float32).reshape(-1, 3)
    n = o.shape[0]
    t_max = np.broadcast_to(np.asarray(t_max, dtype=np.float32), (n,)).copy()
    st = stats if stats is not None else TraceStats()
    c0 = time.perf_counter()
    blocks = [(i, min(n, i + BLOCK_RAYS)) for i in range(0, n, BLOCK_RAYS)]

    def one(b):
        s = TraceStats()
        r = _trace_block(bvh, o[b[0]:b[1]], d[b[0]:b[1]], t_max[b[0]:b[1]], closest, s)
        return r, s

    if threads > 1 and len(blocks) > 1:
        with ThreadPoolExecutor(threads) as ex:
            out = list(ex.map(one, blocks))
    else:
        out = [one(b) for b in blocks]
    for _, s in out:
        st.add(s)
    st.time_total += time.perf_counter() - c0
    if closest:
        if not out:
            return Hits(np.full(0, np.inf, np.float32), np.zeros(0, np.int32), np.zeros(0, np.float32),
                        np.zeros(0, np.float32))
        parts = list(zip(*[r for r, _ in out]))
        return Hits(*[np.concatenate(p) for p in parts])
    if not out:
        return np.zeros(0, dtype=bool)
    return np.concatenate([r for r, _ in out])


def intersect_p(bvh: BVH, origins, directions, t_max, *, threads: int = 1,
                stats: TraceStats | None = None) -> np.ndarray:
    """Any hit with ``0 < t < t_max``: ``(n,) bool``.

    ``origins``, ``directions`` ``(n, 3)`` relative to ``bvh.origin``
    (float32; see :func:`to_local`), ``t_max`` scalar or ``(n,)`` (``inf``
    for a ray to infinity). Origins on a surface must be offset first
    (:func:`offset_ray_origin`). A zero direction never hits.
    """
    return _run(bvh, origins, directions, t_max, False, threads, stats)


def intersect(bvh: BVH, origins, directions, t_max=np.inf, *, threads: int = 1,
              stats: TraceStats | None = None) -> Hits:
    """The closest hit with ``0 < t < t_max`` of each ray (:class:`Hits`)."""
    return _run(bvh, origins, directions, t_max, True, threads, stats)


__all__ = ["BLOCK_RAYS", "Hits", "TraceStats", "intersect", "intersect_p", "offset_ray_origin", "to_local"]
