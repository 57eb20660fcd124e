"""Ray-traced shadows: the factor ``vis_l`` of spec 1 and 11.

    I = Ia Ka Cd + sum_l vis_l * att_l * Il * (diffuse + specular)

:class:`Shadows` holds the BVH of every occluder (world-space triangles of
every visible mesh that casts shadows, whatever is being shaded) and answers
:meth:`Shadows.visibility` for one light and a chunk of shading points; the
lighting kernel (``lighting.shade_rows``) calls it per light through
``ShadeOptions.shadows`` and multiplies the light's attenuation by it. With
``ShadeOptions.shadows = None`` (shadows Off) nothing here runs.

- SUN: one ray per point toward ``-axis``, to infinity.
- POINT, SPOT: one ray per point to the light; a hit beyond it does not count.
- AREA: ``area_samples`` rays per point to fixed points of the light's shape
  (:func:`area_points`: stratified, the same for every point, so the result is
  deterministic); ``vis`` is the unoccluded fraction. L stays at the centre.

A (point, light) pair with no unshadowed contribution traces nothing: no
normal, ``N.L <= 0``, or an attenuation of 0 (outside a spot's cone). Its
factor is 1 (the term is 0 anyway). Occluders that are one closed convex
mesh (:func:`closed_convex`; up to ``CONVEX_CHECK_TRIANGLES`` triangles)
trace nothing at all: a ray that leaves such a surface never meets it again,
so ``N.L`` alone decides (the factor is 1). The rays traced and skipped are counted
(:attr:`Shadows.rays_traced`, :attr:`Shadows.rays_skipped`; per ray, an area
light's samples count one each).

With ``keep=True`` a :class:`Shadows` remembers each light's visibility per
chunk of points (keyed by the points, normals and origin themselves, and the
light's geometry: kind, position, direction, cone, shape and size, not its
colour or intensity), up to ``KEEP_BYTES``. Live relighting keeps one: a
change of the coefficients or of a light's colour, or a camera move (the
viewer only), traces no ray; a moved or added light traces that light only.
The points are recognised by their values chunk by chunk, so the first
relight of a texture, which takes the bake's samples in another order of
chunks, traces once more.
:attr:`Shadows.rays_reused` counts the factors taken from what was kept.

A ray starts at the point moved off its surface by ``trace.offset_ray_origin``
along the shading normal ``N`` (which faces the light wherever a ray is
traced: ``N.L > 0``). Points are float32 relative to the kernel's origin and
are moved to the BVH's origin in float64 first.
"""

from __future__ import annotations

import math
import threading

import numpy as np

from . import bvh as bvh_mod
from . import trace

SHADOW_MODES = ("OFF", "RAY_TRACED")
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")
DEFAULT_AREA_SAMPLES = 16
MAX_AREA_SAMPLES = 1024

#: Occluders of at most this many triangles are checked for being one closed
#: convex mesh (the check is O(triangles x vertices)).
CONVEX_CHECK_TRIANGLES = 2048

#: A vertex more than this times the mesh's size outside a face's plane
#: makes the mesh non-convex.
CONVEX_REL = 1e-6


def closed_convex(triangles) -> bool:
    """Whether ``triangles (t, 3, 3)`` form one closed convex surface: every
    edge (by vertex position) shared by exactly two triangles, and every
    vertex on one side of every non-degenerate triangle's plane (within
    ``CONVEX_REL`` of the size). False above ``CONVEX_CHECK_TRIANGLES``."""
    tri = np.asarray(triangles, dtype=np.float64).reshape(-1, 3, 3)
    t = tri.shape[0]
    if t < 4 or t > CONVEX_CHECK_TRIANGLES:
        return False
    verts, inv = np.unique(tri.reshape(-1, 3), axis=0, return_inverse=True)
    ids = inv.reshape(t, 3)
    edges = np.sort(np.concatenate([ids[:, [0, 1]], ids[:, [1, 2]], ids[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    if not (counts == 2).all():
        return False
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    ok = length > 0
    n = n[ok] / length[ok, None]
    size = float(np.max(verts.max(axis=0) - verts.min(axis=0)))
    d = verts @ n.T - (n * tri[ok, 0]).sum(axis=1)[None, :]          # (vertices, faces) signed distances
    tol = CONVEX_REL * size
    return bool(((d <= tol).all(axis=0) | (d >= -tol).all(axis=0)).all())


#: At most this many bytes of kept visibility factors (4 per point and light).
KEEP_BYTES = 256 << 20


def area_points(shape: str, n: int) -> np.ndarray:
    """``(n, 2) float64`` points in [-1, 1]^2 (SQUARE, RECTANGLE) or the unit
    disk (DISK, ELLIPSE): stratified in one coordinate ((i + 1/2) / n), the
    golden-ratio sequence in the other; the disk by Shirley's concentric map.
    Scaled by the light's half sizes they are its sample points."""
    n = max(1, int(n))
    i = np.arange(n, dtype=np.float64)
    u = (i + 0.5) / n
    v = np.mod(0.5 + i * (math.sqrt(5.0) - 1.0) / 2.0, 1.0)
    a, b = 2.0 * u - 1.0, 2.0 * v - 1.0
    if str(shape).upper() in ("DISK", "ELLIPSE"):
        big = np.abs(a) > np.abs(b)
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(big, a, b)
            phi = np.where(big, (np.pi / 4) * (b / a), np.pi / 2 - (np.pi / 4) * (a / b))
        phi = np.where((a == 0) & (b == 0), 0.0, phi)
        a, b = r * np.cos(phi), r * np.sin(phi)
    return np.stack([a, b], axis=1)


class Shadows:
    """The occluders' BVH and the shadow settings (see the module docstring).

    ``Shadows(triangles (t, 3, 3) world, area_samples=16)``; or from a built
    ``bvh`` with :meth:`from_bvh`. Thread-safe (the bands of a bake or render
    share it)."""

    def __init__(self, triangles=None, area_samples: int = DEFAULT_AREA_SAMPLES, *, built=None, threads: int = 1,
                 keep: bool = False):
        n = int(area_samples)
        if not 1 <= n <= MAX_AREA_SAMPLES:
            raise ValueError(f"area shadow samples must be from 1 to {MAX_AREA_SAMPLES}, got {area_samples!r}")
        self.area_samples = n
        self.bvh = built if built is not None else bvh_mod.build(np.zeros((0, 3, 3)) if triangles is None
                                                                 else triangles)
        #: One closed convex mesh: no ray is ever traced (see the module docstring).
        self.convex = built is None and triangles is not None and closed_convex(triangles)
        self.threads = threads
        self.rays_traced = 0
        self.rays_skipped = 0
        self.rays_reused = 0
        self.keep = keep
        self._kept = {}
        self._kept_bytes = 0
        self._lock = threading.Lock()

    def __deepcopy__(self, memo):
        # Shared, not copied (settings records that hold one are deep-copied).
        return self

    @classmethod
    def from_bvh(cls, built: bvh_mod.BVH, area_samples: int = DEFAULT_AREA_SAMPLES) -> "Shadows":
        return cls(area_samples=area_samples, built=built)

    def counts(self) -> dict:
        """``{"traced": int, "skipped": int}`` so far (and ``"reused"``, the
        rays whose answer was kept, when there were any)."""
        out = {"traced": int(self.rays_traced), "skipped": int(self.rays_skipped)}
        if self.rays_reused:
            out["reused"] = int(self.rays_reused)
        return out

    def reset_counts(self) -> None:
        with self._lock:
            self.rays_traced = self.rays_skipped = self.rays_reused = 0

    @property
    def kept_bytes(self) -> int:
        return int(self._kept_bytes)

    def _key(self, light, P, N, origin, att):
        sig = (light.kind, tuple(np.round(np.asarray(light.position, np.float64), 12)),
               tuple(np.asarray(light.axis, np.float64)), float(light.spot_size), float(light.spot_blend),
               getattr(light, "shape", ""), tuple(np.asarray(getattr(light, "half_u", np.zeros(3)), np.float64)),
               tuple(np.asarray(getattr(light, "half_v", np.zeros(3)), np.float64)), att is None)
        return (sig, P.shape, str(P.dtype), hash(np.ascontiguousarray(P).tobytes()),
                hash(np.ascontiguousarray(N).tobytes()), tuple(np.asarray(origin, np.float64)))

    def light_points(self, light) -> np.ndarray:
        """The world points ``(m, 3) float64`` rays go to for a POINT, SPOT or
        AREA light (one for POINT and SPOT)."""
        if light.kind != "AREA":
            return np.asarray(light.position, np.float64)[None, :]
        uv = area_points(getattr(light, "shape", "SQUARE"), self.area_samples)
        hu = np.asarray(getattr(light, "half_u", np.zeros(3)), np.float64)
        hv = np.asarray(getattr(light, "half_v", np.zeros(3)), np.float64)
        return np.asarray(light.position, np.float64) + uv[:, :1] * hu + uv[:, 1:] * hv

    def visibility(self, light, P, N, ndl, att, origin, dt) -> np.ndarray | None:
        """``vis (n,)`` of ``dt`` in [0, 1] for ``light`` at the points ``P (3,
        n)`` (relative to ``origin (3,)`` float64) with unit normals ``N (3,
        n)``; ``ndl (n,)`` N.L and ``att (n,)`` or None as the kernel has them.
        Returns None when no ray is traced (every factor 1)."""
        key = None
        if self.keep:
            key = self._key(light, P, N, origin, att)
            kept = self._kept.get(key)
            if kept is not None:
                with self._lock:
                    if kept[2]:
                        self._kept[key] = (kept[0], kept[1], False)   # traced by prefetch for this shade
                    else:
                        self.rays_reused += kept[1]
                return None if kept[0] is None else kept[0].astype(dt, copy=False)
        vis, traced = self._visibility(light, P, N, ndl, att, origin, dt)
        if key is not None:
            size = 0 if vis is None else vis.nbytes
            with self._lock:
                if self._kept_bytes + size <= KEEP_BYTES:
                    self._kept[key] = (vis, traced, False)
                    self._kept_bytes += size
        return vis

    def prefetch(self, rows, lighting) -> None:
        """Trace, in one batch per light, the visibility of every chunk of
        ``rows`` (a list of ``(P, N)`` ``(3, k)`` rows as the kernel gets
        them, relative to ``lighting.options.origin``) that is not kept yet,
        and keep it (``keep=True`` only). N.L and the attenuation are formed
        as ``lighting.shade_rows`` forms them, so each chunk's later
        :meth:`visibility` call finds exactly its entry."""
        if not self.keep:
            return
        from .lighting import attenuation, dot3, light_shines, normalize_rows

        options = lighting.options
        dt, o = options.dtype, options.origin
        for light in lighting.lights:
            if not light_shines(light, o):
                continue
            todo = []
            for P, N in rows:
                P = np.asarray(P, dtype=dt)
                N = np.asarray(N, dtype=dt)
                with np.errstate(all="ignore"):
                    d2 = at_light = cos_spot = None
                    if light.kind == "SUN":
                        L = (-light.axis).astype(dt)[:, None]
                    else:
                        L = (light.position - o).astype(dt)[:, None] - P
                        _, d2, at_light = normalize_rows(L, dt)
                        if light.kind == "SPOT":
                            cos_spot = dot3(L, -light.axis.astype(dt)[:, None])
                    ndl = dot3(N, L)
                    att = attenuation(light, d2, at_light, cos_spot, options)
                key = self._key(light, P, N, o, att)
                if key not in self._kept:
                    todo.append((key, P, N, ndl, att))
            if not todo:
                continue
            # One wavefront for all the chunks: their points side by side.
            P = np.concatenate([t[1] for t in todo], axis=1)
            N = np.concatenate([t[2] for t in todo], axis=1)
            ndl = np.concatenate([t[3] for t in todo])
            atts = [t[4] for t in todo]
            att = None if all(a is None for a in atts) else np.concatenate(
                [np.ones(t[1].shape[1], dt) if a is None else a for t, a in zip(todo, atts)])
            vis, traced = self._visibility(light, P, N, ndl, att, o, dt)
            at = 0
            with self._lock:
                for key, p, _, _, _ in todo:
                    k = p.shape[1]
                    part = None if vis is None else np.ascontiguousarray(vis[at:at + k])
                    if part is not None and (part == 1).all():
                        part = None
                    size = 0 if part is None else part.nbytes
                    if self._kept_bytes + size <= KEEP_BYTES:
                        self._kept[key] = (part, traced * k // max(1, P.shape[1]), True)
                        self._kept_bytes += size
                    at += k

    def _visibility(self, light, P, N, ndl, att, origin, dt):
        """:meth:`visibility` without what is kept: ``(vis or None, rays traced)``."""
        n = P.shape[1]
        need = ndl > 0
        if att is not None:
            need &= att > 0
        idx = np.flatnonzero(need)
        m = idx.size
        if m == 0 or self.bvh.ref_tri.size == 0 or self.convex:
            with self._lock:
                self.rays_skipped += n * self._rays_per_point(light)
            return None, 0
        shift = (np.asarray(origin, np.float64) - self.bvh.origin)
        p = (P[:, idx].T.astype(np.float64) + shift).astype(np.float32)
        nrm = np.ascontiguousarray(N[:, idx].T, dtype=np.float32)
        o = trace.offset_ray_origin(p, nrm)
        if light.kind == "SUN":
            d = np.broadcast_to((-np.asarray(light.axis, np.float64)).astype(np.float32), o.shape)
            occ = trace.intersect_p(self.bvh, o, d, np.float32(np.inf), threads=self.threads)
            lit = (~occ).astype(dt)
            k = 1
        else:
            targets = (self.light_points(light) - self.bvh.origin).astype(np.float32)   # (k, 3)
            k = targets.shape[0]
            d = (targets[:, None, :] - o[None, :, :]).reshape(-1, 3)
            oo = np.broadcast_to(o[None], (k,) + o.shape).reshape(-1, 3)
            occ = trace.intersect_p(self.bvh, oo, d, np.float32(1.0), threads=self.threads).reshape(k, m)
            lit = (k - occ.sum(axis=0)).astype(dt) / dt(k)
        vis = np.ones(n, dtype=dt)
        vis[idx] = lit
        with self._lock:
            self.rays_traced += m * k
            self.rays_skipped += (n - m) * k
        return vis, m * k

    def _rays_per_point(self, light) -> int:
        return self.area_samples if light.kind == "AREA" else 1


__all__ = ["Shadows", "area_points", "closed_convex", "SHADOW_MODES", "AREA_SHAPES", "DEFAULT_AREA_SAMPLES", "MAX_AREA_SAMPLES"]
