"""Wavefront ray queries over a :class:`~lib_shading.bvh.BVH`, in NumPy.

Two queries over many rays at once:

- :func:`intersect_p` -- is there any hit with ``0 < t < t_max``? (shadows)
- :func:`intersect` -- the closest hit: ``t``, triangle, barycentrics
  (for rays from the eye and reflections: a hit's point is
  ``o + t d`` and its attributes interpolate with ``(1 - b1 - b2, b1, b2)``
  over the triangle's corners).

A ray is ``o + t d`` with ``o (n, 3)`` and ``d (n, 3)`` in world space
(``d`` need not be unit length: a shadow ray to a point light uses
``d = light - o`` and ``t_max = 1``). Rays are grouped by the signs of their
direction's components and the axis of its largest one (so a block's slab
test knows each axis's near plane, and its triangle test one shear
permutation), in Morton order of their origins within a group (neighbouring
rays visit the same nodes: the gathers hit the cache), and taken in blocks of
at most ``BLOCK_RAYS``; each ray of a block has its own stack (a row of an ``(n,
depth) int32`` array) and every step pops one entry of each active ray:
an internal node of the BVH's 4-wide form tests its four slots' boxes (slab
test, with pbrt's conservative ``1 + 2 gamma(3)`` widening) and pushes
those hit (for :func:`intersect`, nearest last, so it is popped first); a
leaf tests its triangles. A ray leaves the block's active set when its stack is empty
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

from .bvh import BVH, morton_codes

#: Rays traversed together (one stack row each); bounds memory to about
#: ``BLOCK_RAYS * (12 * wide_depth + 100)`` bytes per thread.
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


def _take(a: np.ndarray, i: np.ndarray) -> np.ndarray:
    """``a[i]`` for indices known to be in range (``np.take`` in clip mode
    skips the bounds errors: several times faster than fancy indexing)."""
    return np.take(a, i, mode="clip")


def _slabs(boxes, c: int, planes, node, origin, inv, combine, out, tmp) -> None:
    """``out`` = ``combine`` (``np.fmax`` for the near end, ``np.fmin`` for
    the far one) over the three axes of ``(box plane - origin) * inv``: the
    ray parameters where the rays cross the boxes' planes ``planes`` (one
    per axis, the rows ``c + planes[axis]`` of ``boxes``, gathered at
    ``node``); ``origin``, ``inv`` the rays' origins and inverse directions
    per axis, ``tmp`` scratch of the same size, in place."""
    for axis in range(3):
        dst = out if axis == 0 else tmp
        np.subtract(_take(boxes[c + planes[axis]], node), origin[axis], out=dst)
        np.multiply(dst, inv[axis], out=dst)
        if axis:
            combine(out, tmp, out=out)


def _ray_class(d: np.ndarray) -> np.ndarray:
    """The axis permutation class ``(n,) int8`` of each direction: ``2 kz +
    swap`` with ``kz`` the axis of the largest component and ``swap`` its
    sign (negative: x and y swap, keeping the triangles' winding)."""
    a = np.abs(d)
    kz = np.argmax(a, axis=1)
    dz = np.take_along_axis(d, kz[:, None], 1)[:, 0]
    return (2 * kz + (dz < 0)).astype(np.int8)


def _perm(cls: int):
    kz = cls // 2
    kx = (kz + 1) % 3
    ky = (kx + 1) % 3
    if cls % 2:
        kx, ky = ky, kx
    return kx, ky, kz


def _triangle_test(bvh: BVH, R, ray: np.ndarray, tri: np.ndarray, t_max: np.ndarray):
    """Watertight test of pairs (``ray (p,)`` of the block, ``tri (p,)``).

    ``R`` holds the block's rays in permuted components (``okx, oky, okz``:
    origin; ``sx, sy, sz``: shear). Returns ``hit (p,) bool`` (``0 < t <
    t_max``) and ``T, det, V, W`` (``t = T / det``, ``b1 = V / det``, ``b2 =
    W / det``).
    """
    kx, ky, kz = R["perm"]
    T = bvh.tri_soa
    ox, oy, oz = _take(R["o"][0], ray), _take(R["o"][1], ray), _take(R["o"][2], ray)
    sx, sy, sz = _take(R["sx"], ray), _take(R["sy"], ray), _take(R["sz"], ray)
    X, Y, Z = [], [], []
    for j in range(3):
        pz = _take(T[3 * j + kz], tri) - oz
        X.append((_take(T[3 * j + kx], tri) - ox) - sx * pz)
        Y.append((_take(T[3 * j + ky], tri) - oy) - sy * pz)
        Z.append(sz * pz)
    U = X[2] * Y[1] - Y[2] * X[1]
    V = X[0] * Y[2] - Y[0] * X[2]
    W = X[1] * Y[0] - Y[1] * X[0]
    zero = (U == 0) | (V == 0) | (W == 0)
    if zero.any():
        # An edge function exactly 0 in float32 is recomputed in float64
        # from the same float32 sheared coordinates (Woop et al.); rounding
        # the result back to float32 keeps its sign.
        Xd = [x[zero].astype(np.float64) for x in X]
        Yd = [y[zero].astype(np.float64) for y in Y]
        U[zero] = Xd[2] * Yd[1] - Yd[2] * Xd[1]
        V[zero] = Xd[0] * Yd[2] - Yd[0] * Xd[2]
        W[zero] = Xd[1] * Yd[0] - Yd[1] * Xd[0]
    neg = (U < 0) | (V < 0) | (W < 0)
    pos = (U > 0) | (V > 0) | (W > 0)
    det = U + V + W
    Tn = U * Z[0] + V * Z[1] + W * Z[2]
    # 0 < t = T / det < t_max, without dividing: compare with det's sign.
    ad = np.abs(det)
    Ts = np.where(det < 0, -Tn, Tn)
    hit = ~(neg & pos) & (det != 0) & (Ts > 0) & (Ts < t_max * ad)
    return hit, Tn, det, V, W


def _trace_block(bvh: BVH, o, d, t_max, cls: int, closest: bool, stats: TraceStats):
    """Trace one block of rays of one class ``8 perm + signs`` (``perm`` from
    :func:`_ray_class`; ``signs``: bit 2, 1, 0 set where the x, y, z
    component's sign bit is set)."""
    n = o.shape[0]
    kx, ky, kz = _perm(cls // 8)
    # The near plane of each slab: lo (row 0-2 of a child's box) for a
    # positive component, hi (row 3-5) for a negative one.
    nx, ny, nz = 3 * ((cls >> 2) & 1), 1 + 3 * ((cls >> 1) & 1), 2 + 3 * (cls & 1)
    fx, fy, fz = 3 - nx, 5 - ny, 7 - nz
    oT = np.ascontiguousarray(o.T)
    dT = np.ascontiguousarray(d.T)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = (np.float32(1.0) / dT).astype(np.float32)
        dz = dT[kz]
        R = {"perm": (kx, ky, kz), "o": (oT[kx], oT[ky], oT[kz]),
             "sx": (dT[kx] / dz).astype(np.float32), "sy": (dT[ky] / dz).astype(np.float32),
             "sz": (np.float32(1.0) / dz).astype(np.float32)}
    Ox, Oy, Oz = oT
    Ix, Iy, Iz = inv
    tmax = t_max.copy()
    # A pop pushes at most four: three more entries per level of the tree.
    D = 3 * bvh.wide_depth + 2
    # The stacks, level-major: entry s of ray i is stack[s * n + i].
    stack = np.empty(n * D, dtype=np.int32)
    stack[:n] = 0
    sp = np.ones(n, dtype=np.int32)
    occluded = np.zeros(n, dtype=bool)
    best_tri = np.full(n, -1, dtype=np.int32)
    b1 = np.zeros(n, dtype=np.float32)
    b2 = np.zeros(n, dtype=np.float32)
    active = np.arange(n, dtype=np.int32)
    if bvh.ref_tri.size == 0:
        active = active[:0]
    cb = bvh.wide_boxes
    kids = bvh.wide_children
    zero = np.float32(0)
    t_nodes = t_tris = 0.0
    while active.size:
        stats.steps += 1
        c0 = time.perf_counter()
        s = _take(sp, active) - 1
        sp[active] = s
        e = _take(stack, s * n + active)
        inner = e >= 0
        a = np.compress(inner, active)
        if a.size:
            node = np.compress(inner, e)
            stats.node_visits += a.size
            stats.box_tests += 4 * a.size
            origin = (_take(Ox, a), _take(Oy, a), _take(Oz, a))
            inv = (_take(Ix, a), _take(Iy, a), _take(Iz, a))
            tm = _take(tmax, a)
            hits, nears = [], []
            k = a.size
            near = np.empty(k, np.float32)
            far = np.empty(k, np.float32)
            tmp = np.empty(k, np.float32)
            for c in (0, 6, 12, 18):
                # The block's rays share their direction's signs: the near
                # plane of each axis is fixed (no min/max per slab).
                # A ray parallel to a slab with its origin on the slab's
                # plane gives 0 * inf = NaN, which np.fmax/fmin ignore (that
                # plane does not constrain: conservative).
                _slabs(cb, c, (nx, ny, nz), node, origin, inv, np.fmax, near, tmp)
                np.fmax(near, zero, out=near)
                _slabs(cb, c, (fx, fy, fz), node, origin, inv, np.fmin, far, tmp)
                np.fmin(far, tm, out=far)
                np.multiply(far, _WIDEN, out=far)
                hits.append(near <= far)
                nears.append(near)
                if closest:
                    near = np.empty(k, np.float32)
            kid = [_take(kids[j], node) for j in range(4)]
            if closest:
                # Push the farthest first, so the nearest is popped next: a
                # sorting network of compare-exchanges, descending near (a
                # missed slot counts as infinitely far: it goes first and is
                # overwritten).
                inf = np.float32(np.inf)
                key = [np.where(h, x, inf) for h, x in zip(hits, nears)]
                for p, q in ((0, 1), (2, 3), (0, 2), (1, 3), (1, 2)):
                    sw = key[p] < key[q]
                    key[p], key[q] = np.where(sw, key[q], key[p]), np.where(sw, key[p], key[q])
                    kid[p], kid[q] = np.where(sw, kid[q], kid[p]), np.where(sw, kid[p], kid[q])
                    hits[p], hits[q] = hits[p] ^ (sw & (hits[p] ^ hits[q])), hits[q] ^ (sw & (hits[p] ^ hits[q]))
            # Each slot is written at the top, which moves up only if the
            # slot was hit: a missed slot is overwritten or left above it.
            top = _take(sp, a)
            base = top * n + a
            for j in range(4):
                stack[base] = kid[j]
                if j < 3:
                    base += hits[j] * n
                top += hits[j]
            sp[a] = top
        c1 = time.perf_counter()
        if a.size < active.size:
            leafm = ~inner
            la = np.compress(leafm, active)
            leaf = ~np.compress(leafm, e)
            start = _take(bvh.leaf_start, leaf)
            cnt = _take(bvh.leaf_start, leaf + 1) - start
            ray = np.repeat(la, cnt)
            ref = np.arange(ray.size, dtype=np.int32) + np.repeat(start - (np.cumsum(cnt) - cnt).astype(np.int32), cnt)
            tri = _take(bvh.ref_tri, ref)
            stats.tri_tests += ray.size
            hit, Tn, det, Vv, W = _triangle_test(bvh, R, ray, tri, _take(tmax, ray))
            if hit.any():
                hr = np.compress(hit, ray)
                if not closest:
                    occluded[hr] = True
                    sp[hr] = 0
                else:
                    dh = det[hit]
                    t = (Tn[hit] / dh).astype(np.float32)
                    np.minimum.at(tmax, hr, t)
                    win = t == tmax[hr]
                    wr = hr[win]
                    best_tri[wr] = tri[hit][win]
                    b1[wr] = Vv[hit][win] / dh[win]
                    b2[wr] = W[hit][win] / dh[win]
        c2 = time.perf_counter()
        t_nodes += c1 - c0
        t_tris += c2 - c1
        active = np.compress(_take(sp, active) > 0, active)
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
    # Rays of one class (shear permutation and direction signs) together,
    # so a block's shear components and slab planes are fixed; then blocks
    # of at most BLOCK_RAYS.
    sb = np.signbit(d)
    cls = (_ray_class(d).astype(np.int64) * 8 + 4 * sb[:, 0] + 2 * sb[:, 1] + sb[:, 2])
    # Within a class, rays in Morton order of their origins: neighbouring
    # rays visit the same nodes, so the gathers of a step hit the cache.
    if n > 1:
        lo = np.array([o[:, i].min() for i in range(3)])
        hi = np.array([o[:, i].max() for i in range(3)])
        code = morton_codes(o, lo, hi) >> np.uint64(6)
        order = np.argsort(code | (cls.astype(np.uint64) << np.uint64(57)))
    else:
        order = np.zeros(n, dtype=np.int64)
    counts = np.bincount(cls, minlength=48)
    blocks, at = [], 0
    for c in range(48):
        for i in range(at, at + int(counts[c]), BLOCK_RAYS):
            blocks.append((c, i, min(at + int(counts[c]), i + BLOCK_RAYS)))
        at += int(counts[c])

    def one(b):
        c, i, j = b
        idx = order[i:j]
        s = TraceStats()
        # Infinite inverse directions meet zero distances in the slab test
        # (NaN, which fmin/fmax ignore); errstate is per thread.
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return _trace_block(bvh, o[idx], d[idx], t_max[idx], c, closest, s), s

    if threads > 1 and len(blocks) > 1:
        with ThreadPoolExecutor(threads) as ex:
            out = list(ex.map(one, blocks))
    else:
        out = [one(b) for b in blocks]
    for _, s in out:
        st.add(s)
    if closest:
        res = Hits(np.full(n, np.inf, np.float32), np.full(n, -1, np.int32), np.zeros(n, np.float32),
                   np.zeros(n, np.float32))
        for (c, i, j), (r, _) in zip(blocks, out):
            idx = order[i:j]
            res.t[idx], res.tri[idx], res.b1[idx], res.b2[idx] = r
    else:
        res = np.zeros(n, dtype=bool)
        for (c, i, j), (r, _) in zip(blocks, out):
            res[order[i:j]] = r
    st.time_total += time.perf_counter() - c0
    return res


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
