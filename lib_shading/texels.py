"""Texel sampling for the sweep and for Auto's mixed output.

A small, self-contained UV rasterizer: which triangle covers each texel
centre, with its barycentric weights, and FLAT / GOURAUD / PHONG / mixed
per-face shading of the covered texels. It follows the texture conventions
of spec 6 (texel (i, j) has its centre at ``((i + 0.5) / W, (j + 0.5) / H)``,
row 0 at the bottom, a top-left rule so that a texel on a shared edge is
covered once). It does no margin fill: the sweep compares covered texels.

The project's texture target (``bake``) is written separately; this module
is what the sweep and Auto share, so that the methods are timed on one
sampler. bpy-free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import Mesh
from .lighting import Material, ShadeOptions, Viewer, shade_points
from .normals import normalize
from . import pipelines


@dataclass
class TexelCover:
    """The covered texels of a square ``resolution`` image.

    - ``pixel`` ``(k,) int64``: flat index ``j * W + i`` of each covered texel.
    - ``tri``   ``(k,) int64``: its triangle (index into ``mesh.tri_corners``).
    - ``bary``  ``(k, 3) float64``: barycentric weights of the triangle's corners.
    """

    resolution: int
    pixel: np.ndarray
    tri: np.ndarray
    bary: np.ndarray

    @property
    def n_texels(self) -> int:
        return len(self.pixel)

    def image(self, values: np.ndarray, fill=np.nan) -> np.ndarray:
        """``(k, c)`` values -> ``(H, W, c)`` image (``fill`` where uncovered)."""
        values = np.asarray(values)
        out = np.full((self.resolution * self.resolution,) + values.shape[1:], fill, dtype=np.float64)
        out[self.pixel] = values
        return out.reshape((self.resolution, self.resolution) + values.shape[1:])


def _edge(ax, ay, bx, by, px, py):
    return (bx - ax) * (py - ay) - (by - ay) * (px - ax)


def cover_uv(mesh: Mesh, resolution: int, max_batch: int = 1 << 22) -> TexelCover:
    """Rasterize the UV triangles of ``mesh`` at ``resolution`` (square).

    Triangles are grouped by the size of their texel bounding box, so the work
    is vectorised; a texel on an edge shared by two triangles goes to one of
    them (top-left rule). Where triangles overlap, the later one wins.
    """
    if mesh.uv is None:
        raise ValueError("the mesh has no UV map")
    res = int(resolution)
    uv = mesh.uv[mesh.tri_corners] * res - 0.5  # texel-index space: centre of texel i is i
    x, y = uv[..., 0], uv[..., 1]
    area = _edge(x[:, 0], y[:, 0], x[:, 1], y[:, 1], x[:, 2], y[:, 2])
    ok = np.isfinite(area) & (np.abs(area) > 1e-14)
    # Orient every triangle counter-clockwise in texel space.
    flip = ok & (area < 0)
    order = np.where(flip[:, None], [0, 2, 1], [0, 1, 2])
    x = np.take_along_axis(x, order, axis=1)
    y = np.take_along_axis(y, order, axis=1)
    x0 = np.clip(np.ceil(x.min(axis=1)), 0, res - 1)
    x1 = np.clip(np.floor(x.max(axis=1)), 0, res - 1)
    y0 = np.clip(np.ceil(y.min(axis=1)), 0, res - 1)
    y1 = np.clip(np.floor(y.max(axis=1)), 0, res - 1)
    ok &= (x.max(axis=1) >= 0) & (x.min(axis=1) <= res - 1) & (y.max(axis=1) >= 0) & (y.min(axis=1) <= res - 1)
    ok &= (x1 >= x0) & (y1 >= y0)
    w = np.where(ok, x1 - x0 + 1, 0).astype(np.int64)
    h = np.where(ok, y1 - y0 + 1, 0).astype(np.int64)
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)

    # Top-left rule for a counter-clockwise triangle (y up): an edge a->b is
    # "top" if horizontal and going left (b.x < a.x), "left" if going down.
    bias = []
    for a, b in ((1, 2), (2, 0), (0, 1)):  # the edge opposite corner 0, 1, 2
        dx, dy = x[:, b] - x[:, a], y[:, b] - y[:, a]
        top_left = ((dy == 0) & (dx < 0)) | (dy < 0)
        bias.append(top_left)

    owner = np.full(res * res, -1, dtype=np.int64)
    tris = np.nonzero(ok)[0]
    keys = w[tris] * (res + 1) + h[tris]
    sort = np.argsort(keys, kind="stable")
    tris, keys = tris[sort], keys[sort]
    bounds = np.nonzero(np.diff(keys))[0] + 1
    for group in np.split(tris, bounds):
        if not len(group):
            continue
        gw, gh = int(w[group[0]]), int(h[group[0]])
        cells = gw * gh
        step = max(1, max_batch // cells)
        oy, ox = np.divmod(np.arange(cells), gw)
        for s in range(0, len(group), step):
            g = group[s:s + step]
            px = x0[g, None] + ox[None, :]
            py = y0[g, None] + oy[None, :]
            inside = np.ones(px.shape, dtype=bool)
            for k, (a, b) in enumerate(((1, 2), (2, 0), (0, 1))):
                e = _edge(x[g, a, None], y[g, a, None], x[g, b, None], y[g, b, None], px, py)
                inside &= np.where(bias[k][g, None], e >= 0, e > 0)
            rows, cols = np.nonzero(inside)
            if len(rows):
                # Increasing triangle order within the batch: later wins.
                owner[py[rows, cols] * res + px[rows, cols]] = g[rows]
    pixel = np.nonzero(owner >= 0)[0]
    tri = owner[pixel]
    # Barycentric weights from the original (unflipped) UVs.
    uvt = mesh.uv[mesh.tri_corners[tri]] * res - 0.5
    py, px = np.divmod(pixel, res)
    a, b, c = uvt[:, 0], uvt[:, 1], uvt[:, 2]
    den = _edge(a[:, 0], a[:, 1], b[:, 0], b[:, 1], c[:, 0], c[:, 1])
    w0 = _edge(b[:, 0], b[:, 1], c[:, 0], c[:, 1], px, py) / den
    w1 = _edge(c[:, 0], c[:, 1], a[:, 0], a[:, 1], px, py) / den
    bary = np.stack([w0, w1, 1.0 - w0 - w1], axis=1)
    return TexelCover(res, pixel, tri, bary)


# ------------------------------------------------------------------ shading

def interpolate_corners(mesh: Mesh, cover: TexelCover, corner_values: np.ndarray, rows=None) -> np.ndarray:
    """Barycentric interpolation of per-corner values at covered texels
    (``rows``: a subset of the covered texels, default all)."""
    tri = cover.tri if rows is None else cover.tri[rows]
    bary = cover.bary if rows is None else cover.bary[rows]
    tc = mesh.tri_corners[tri]
    vals = np.asarray(corner_values)
    out = vals[tc[:, 0]] * bary[:, 0:1]
    out += vals[tc[:, 1]] * bary[:, 1:2]
    out += vals[tc[:, 2]] * bary[:, 2:3]
    return out


def phong_points(mesh: Mesh, cover: TexelCover, world: pipelines.WorldGeometry, rows=None):
    """Interpolated world positions and renormalised interpolated normals at
    covered texels: ``(points (k, 3), normals (k, 3), valid (k,))``."""
    cpos = world.positions[mesh.corner_verts]
    pts = interpolate_corners(mesh, cover, cpos, rows)
    nrm, valid = normalize(interpolate_corners(mesh, cover, world.corner_normals, rows))
    tri = cover.tri if rows is None else cover.tri[rows]
    cvalid = world.corner_valid[mesh.tri_corners[tri]].all(axis=1)
    return pts, nrm, valid & cvalid


def shade_texels(mesh: Mesh, cover: TexelCover, mode: str, material: Material, lights, viewer: Viewer | None,
                 normals_method: str = "BLENDER", options: ShadeOptions | None = None,
                 world: pipelines.WorldGeometry | None = None) -> np.ndarray:
    """``(k, 3) float32`` colour of each covered texel for FLAT, GOURAUD or PHONG."""
    mode = mode.upper()
    if mode == "FLAT":
        face = pipelines.shade_flat(mesh, material, lights, viewer, options, world)
        return face[mesh.tri_faces[cover.tri]]
    if mode == "GOURAUD":
        corner = pipelines.shade_gouraud(mesh, material, lights, viewer, normals_method, options, world)
        return interpolate_corners(mesh, cover, corner).astype(np.float32)
    if mode == "PHONG":
        world = world if world is not None and world.corner_normals is not None \
            else pipelines.world_geometry(mesh, normals_method)
        pts, nrm, valid = phong_points(mesh, cover, world)
        return shade_points(pts, nrm, valid, material, lights, viewer, pipelines._with_origin(options, world.origin))
    raise ValueError(f"unknown mode {mode!r}")


def shade_texels_mixed(mesh: Mesh, cover: TexelCover, face_method: np.ndarray, material: Material, lights,
                       viewer: Viewer | None, normals_method: str = "BLENDER",
                       options: ShadeOptions | None = None,
                       world: pipelines.WorldGeometry | None = None,
                       face_colors=None, corner_colors=None) -> np.ndarray:
    """``(k, 3) float32``: each texel shaded by its face's method
    (``face_method (f,) int``: 0 FLAT, 1 GOURAUD, 2 PHONG). Only the work each
    method needs is done: flat colours for flat faces' texels, corner colours
    for Gouraud faces' texels, per-texel evaluation for Phong faces' texels.
    ``face_colors`` / ``corner_colors`` may be given when already computed."""
    world = world if world is not None and world.corner_normals is not None \
        else pipelines.world_geometry(mesh, normals_method)
    options = pipelines._with_origin(options, world.origin)
    method = np.asarray(face_method)[mesh.tri_faces[cover.tri]]
    out = np.empty((cover.n_texels, 3), dtype=np.float32)
    flat_rows = np.nonzero(method == 0)[0]
    if len(flat_rows):
        if face_colors is None:
            face_colors = pipelines.shade_flat(mesh, material, lights, viewer, options, world)
        out[flat_rows] = face_colors[mesh.tri_faces[cover.tri[flat_rows]]]
    g_rows = np.nonzero(method == 1)[0]
    if len(g_rows):
        if corner_colors is None:
            corner_colors = pipelines.shade_gouraud(mesh, material, lights, viewer, normals_method, options, world)
        out[g_rows] = interpolate_corners(mesh, cover, corner_colors, g_rows)
    p_rows = np.nonzero(method == 2)[0]
    if len(p_rows):
        pts, nrm, valid = phong_points(mesh, cover, world, p_rows)
        out[p_rows] = shade_points(pts, nrm, valid, material, lights, viewer, options)
    return out
