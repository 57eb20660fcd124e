"""Ray-cast visibility: the render's surface samples filled by rays from the eye.

The render (:mod:`lib_shading.render`) has two ways to find what each
screen sample sees; everything after that (the surface samples, the shading
stage, the resolve) is the same:

- ``RASTER`` (the default): the exact rasterizer and its depth pass;
- ``RAYS``: one ray per screen sample through its centre, with the same
  camera model (:meth:`camera.Camera.pixel_ray`: perspective or
  orthographic, shift, sensor fit, pixel aspect) and the same
  supersampling, and its closest hit (:func:`trace.intersect` over a
  :class:`bvh.BVH` of the drawn triangles).

    screen sample (i, j) of band rows lo..hi, centre ((i + 0.5)/s, (j + 0.5)/s) px
        --Camera.pixel_ray, from depth clip_start to clip_end--> ray
        --trace.intersect--> closest triangle, barycentrics (1 - b1 - b2, b1, b2)
        --the triangle's corners--> surface.SurfaceSamples (the rasterizer's layout)

What the samples hold is what the rasterizer gives them:

- FLAT: the triangle (and its back flag);
- GOURAUD: ``bc``, the hit's barycentrics on the source triangle: the
  perspective-correct weights (AFFINE: the screen-space ones, the
  barycentrics times each corner's depth, renormalised);
- PHONG: the corners' positions and normals (:func:`surface.corner_table`,
  the normals flipped on back faces) weighted by ``bc``, the normal
  renormalised (:func:`surface.phong_samples`);
- every method also carries ``bc`` (what a per-sample base colour needs).

Where the two can differ (see the README's "Ray-cast visibility"):

- a sample centre on a shared edge within float rounding: the rasterizer's
  top-left rule gives it to exactly one triangle, the watertight ray test to
  at least one (the engine keeps the one it met last at equal distance);
- depth ties (coplanar overlapping surfaces): the rasterizer gives them to
  the earlier object and triangle; the ray to whichever the traversal keeps;
- the ray engine works in float32 relative to the scene's bounding box
  centre (:mod:`lib_shading.bvh`): triangles whose coordinates are far
  beyond float32's 24 bits of the distances involved (say a vertex 1e9
  units away) move by float32 rounding, which the exact rasterizer does
  not do;
- AFFINE on a triangle cut by the near plane: the rasterizer interpolates
  across the clipped pieces in screen space, the ray across the whole
  triangle's projection.

Hidden back faces need nothing: a ray's closest hit is never behind a
front face. Triangles of objects with back-face culling that face away
from the camera, and triangles with a non-finite vertex, are left out of the
tree.
"""

from __future__ import annotations

import numpy as np

from . import bvh as bvh_mod
from . import surface
from . import trace
from .camera import Camera

VISIBILITIES = ("RASTER", "RAYS")


class EyeRays:
    """Fills the surface samples of bands of screen-sample rows by ray casting.

    - ``geometry``: the render's :class:`surface.SurfaceGeometry`;
    - ``camera``: the render's :class:`camera.Camera`; ``s`` samples per pixel;
    - ``keep (T,) bool``: the global triangles that can be seen (in the tree);
    - ``back (T,) bool``: the global triangles facing away from the camera
      (spec 6; shaded with flipped normals);
    - ``code``: the method of every sample (0 FLAT, 1 GOURAUD, 2 PHONG), or
      None with ``tri_methods (T,) int8`` (MIXED);
    - ``affine``: screen-space weights instead of perspective-correct ones;
    - ``corner_phong``: a function of global triangles ``(n,) int64`` giving
      their PHONG corners ``(n, 3, 6) float64`` (position minus the origin,
      then the normal), as the rasterizer's band uses;
    - ``tri_coord`` ``(T, 3, 3)`` or None: where Cd varies, each triangle's
      corner Cd coordinates (``materials.MaterialTable.tri_coord``), which
      PHONG samples carry interpolated (``coord``), as the rasterizer's do.

    ``rays`` counts the rays cast, ``stats`` (:class:`trace.TraceStats`) the
    traversal's work; both summed over bands (threads add under the GIL
    between NumPy calls, so the counts are approximate only if bands add at
    once: each band adds its own totals once, at its end).
    """

    def __init__(self, geometry: surface.SurfaceGeometry, camera: Camera, s: int, keep: np.ndarray,
                 back: np.ndarray, code, tri_methods, affine: bool, corner_phong, tri_coord=None):
        self.geometry = geometry
        self.camera = camera
        self.s = int(s)
        self.Ws = camera.width * self.s
        self.back = np.asarray(back, bool)
        self.code = code
        self.tri_methods = tri_methods
        self.affine = bool(affine) and not camera.orthographic
        self.corner_phong = corner_phong
        self.tri_coord = tri_coord
        tris, positions = [], []
        for sob in geometry.objects:
            mesh = sob.mesh
            if mesh.n_triangles == 0:
                continue
            tv = mesh.corner_verts[mesh.tri_corners]
            positions.append(np.take(sob.world.positions, tv, axis=0))               # (t, 3, 3) float64
            tris.append(np.arange(mesh.n_triangles) + sob.tri_offset)
        if tris:
            tri_all = np.concatenate(tris)
            pos_all = np.concatenate(positions)
        else:
            tri_all, pos_all = np.zeros(0, np.int64), np.zeros((0, 3, 3))
        with np.errstate(invalid="ignore"):
            finite = np.isfinite(pos_all).all(axis=(1, 2))
        use = finite & np.take(np.asarray(keep, bool), tri_all) if len(tri_all) else finite
        #: ``(n,) int64``: the global triangle of each of the tree's triangles.
        self.tree_tri = tri_all[use].astype(np.int64)
        self._positions = pos_all[use]
        self.bvh = bvh_mod.build(self._positions)
        self.rays = 0
        self.stats = trace.TraceStats()

    # ------------------------------------------------------------------ rays
    def primary_rays(self, lo: int, hi: int):
        """The rays of sample rows ``lo .. hi``: ``(origin (n, 3), direction
        (n, 3))`` float64, world space, ``n = (hi - lo) * Ws`` in sample
        order (row-major, row ``lo`` first). The origin is at depth
        ``clip_start`` and the direction has unit depth, so the ray
        parameter is the depth beyond ``clip_start``."""
        cam, s = self.camera, self.s
        j, i = np.divmod(np.arange(lo * self.Ws, hi * self.Ws, dtype=np.int64), self.Ws)
        px = (i + 0.5) / s
        py = (j + 0.5) / s
        o, d = cam.pixel_ray(px, py)
        o += cam.clip_start * d
        return o, d

    def _barycentrics(self, o, d, local, b1, b2) -> np.ndarray:
        """``(3, k) float64``: the weights of the hit triangles' corners,
        recomputed in float64 from the world corners and the float64 ray
        (Moller-Trumbore; the engine's float32 ones on a triangle thousands
        of units wide are off by its coordinates' float32 rounding), clipped
        to [0, 1] and summing to 1; the engine's where the triangle is
        degenerate to the ray."""
        p = np.take(self._positions, local, axis=0)                          # (k, 3, 3) float64
        e1 = p[:, 1] - p[:, 0]
        e2 = p[:, 2] - p[:, 0]
        pv = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, pv)
        tv = o - p[:, 0]
        qv = np.cross(tv, e1)
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.einsum("ij,ij->i", tv, pv) / det
            v = np.einsum("ij,ij->i", d, qv) / det
        ok = np.isfinite(u) & np.isfinite(v)
        u = np.where(ok, u, b1)
        v = np.where(ok, v, b2)
        bc = np.stack([1.0 - u - v, u, v])
        np.clip(bc, 0.0, 1.0, out=bc)                  # a centre on an edge: rounding, no weight below 0
        bc /= np.maximum(bc.sum(axis=0), 1e-300)
        return bc

    def visible(self, lo: int, hi: int, clock=None):
        """``(chunks, src)``: the band's surface samples (a list of
        :class:`surface.SurfaceSamples`, one per method present) and ``src
        ((hi - lo) * Ws,) int64``, the global triangle each sample sees (-1:
        none)."""
        clock = clock or surface.StageClock()
        n_band = (hi - lo) * self.Ws
        base = lo * self.Ws
        src = np.full(n_band, -1, np.int64)
        if n_band == 0 or len(self.tree_tri) == 0:
            return [], src
        o, d = self.primary_rays(lo, hi)
        stats = trace.TraceStats()
        hits = trace.intersect(self.bvh, trace.to_local(self.bvh, o), d.astype(np.float32),
                               np.float32(self.camera.clip_end - self.camera.clip_start), threads=1, stats=stats)
        self.rays += n_band
        self.stats.add(stats)
        clock.lap("trace")
        hit = np.flatnonzero(hits.hit)
        if not len(hit):
            return [], src
        local = hits.tri[hit].astype(np.int64)
        tri = np.take(self.tree_tri, local)
        src[hit] = tri
        bc = self._barycentrics(o[hit], d[hit], local, hits.b1[hit], hits.b2[hit])
        if self.affine:
            # Screen-space weights: lambda_v proportional to bc_v * z_v.
            cam = self.camera
            pos = np.take(self._positions, local, axis=0)                     # (k, 3, 3)
            z = -((pos - cam.location) @ cam.rotation[:, 2])                  # (k, 3) depths
            w = bc.T * z
            w /= np.maximum(w.sum(axis=1, keepdims=True), 1e-300)
            bc = np.ascontiguousarray(w.T)
        index = hit + base
        methods = np.full(len(hit), self.code, np.int8) if self.tri_methods is None else self.tri_methods[tri]
        back = np.take(self.back, tri)
        chunks = []
        clock.lap("interpolate")
        for code in np.unique(methods).tolist():
            sel = None if len(methods) and methods[0] == code and np.all(methods == code) else \
                np.flatnonzero(methods == code)
            idx = index if sel is None else index[sel]
            t = tri if sel is None else tri[sel]
            w = bc if sel is None else np.ascontiguousarray(bc[:, sel])          # float64
            b = back if sel is None else back[sel]
            if code == surface.PHONG:
                corners = self.corner_phong(t)                                # (k, 3, 6) float64
                if b.any():
                    corners[b, :, 3:] *= -1.0                                 # back faces: normals flipped
                values = np.empty((6, len(t)), np.float32)
                for c in range(6):                     # in float64: positions thousands of units out stay exact
                    values[c] = w[0] * corners[:, 0, c] + w[1] * corners[:, 1, c] + w[2] * corners[:, 2, c]
                ch = surface.phong_samples(values, idx, t)
                ch.bc = w.astype(np.float32)
                if self.tri_coord is not None:
                    ch.coord = _weighted(w, np.take(self.tri_coord, t, axis=0))
                chunks.append(ch)
            else:
                chunks.append(surface.SurfaceSamples(code, idx, t, b if b.any() else None, bc=w.astype(np.float32)))
        clock.lap("interpolate")
        return chunks, src


def _weighted(w: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """``(c, k) float32``: corner values ``corners (k, 3, c)`` weighted by ``w (3, k)``."""
    c = corners.astype(np.float64)
    return np.ascontiguousarray((w[0][:, None] * c[:, 0] + w[1][:, None] * c[:, 1] + w[2][:, None] * c[:, 2]).T,
                                dtype=np.float32)


__all__ = ["EyeRays", "VISIBILITIES"]
