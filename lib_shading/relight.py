"""Relighting: shade a bake's kept surface samples again, with other lights,
another viewer or other coefficients, and resolve them into the image.

    bake_texture(..., keep=True) --> TextureSamples (the covered texels and
    what shading needs at each, the margin's sources, the image buffer)
    relight_texture(samples, material, lights, viewer) --> the same image,
    shaded anew: the lighting stage and the resolve only

Nothing about the mesh, the UV map, the resolution, the mode or the normals
method may change between the bake and a relight: those decide which texels
are covered and what is interpolated at them (the caller keys the samples on
them and bakes again when one changes). Everything the lighting model takes
may change: the coefficients and colours, the specular model, attenuation,
units, the lights and the viewer (for a texture a moved camera changes V only).

What is kept per covered texel (``k`` texels, each once, sorted by texel):

- every mode: ``pixel (k,) int32``, the flat texel index ``j * N + i``;
- FLAT: ``point (1, k) int32``, the texel's face: a relight shades the
  faces (the kept :class:`pipelines.ShadingPoints` of
  :func:`pipelines.flat_points`) and gathers;
- GOURAUD: ``point (3, k) int32``, the shading points (vertices or corners,
  :func:`pipelines.gouraud_points`) of the texel triangle's corners, and
  ``bary (3, k) float32`` its barycentrics (those of the rasterizer's
  snapped triangle): a relight shades the points and interpolates;
- PHONG: ``points (3, k) float32`` (world position minus ``origin``) and
  ``normals (3, k) float32`` (unit, or zero for none): exactly what the bake
  shaded, so a relight runs the lighting kernel (:func:`lighting.shade_rows`)
  on them and gives the bake's own bits.

Plus ``margin_dst``, ``margin_src (m,) int64``: the margin's texels and the
covered texel each copies (:func:`bake.fill_margin`), and the image
``(N, N, 4) float32`` itself, rewritten in place (uncovered texels stay 0).

Memory (``nbytes``): 16 bytes per texel of the image, plus per covered texel
8 (FLAT), 28 (GOURAUD) or 28 (PHONG) bytes, plus 16 per margin texel, plus
the shading points of FLAT and GOURAUD (28 bytes per face, vertex or corner).

Writing: the samples are cut into blocks of at most :data:`RELIGHT_CHUNK`;
a block that is one run of consecutive texels (at least :data:`LONG_RUN`
long) is shaded straight into the image, the others into a buffer that is
scattered, so a well-packed UV map costs no scatter at all.

FLAT and PHONG relights equal a bake from scratch bit for bit; GOURAUD ones
differ from it by float32 rounding only (the bake interpolates along runs of
texels, a relight from the barycentrics), see
:data:`tolerances.RELIGHT_RTOL`.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

import numpy as np

from . import pipelines
from .bake import _TEXEL, MODES, _map
from .geometry import Mesh
from .lighting import Material, ShadeOptions, ShadingError, Viewer, needs_viewer, shade_rows
from .pipelines import ShadingPoints

#: Samples per unit of parallel work in a relight.
RELIGHT_CHUNK = 1 << 17
#: Runs of consecutive covered texels at least this long are shaded in place.
LONG_RUN = 512


@dataclass
class TextureSamples:
    """The surface samples of one bake, kept for relighting (see the module
    docstring for the fields' meaning). ``blocks``: ``[(a, z, start)]``,
    samples ``a:z`` in one unit of work, written to texels ``start ...``
    in place, or scattered where ``start`` is -1."""

    mode: str
    resolution: int
    pixel: np.ndarray
    image: np.ndarray
    margin_dst: np.ndarray
    margin_src: np.ndarray
    blocks: list
    n_triangles: int = 0
    origin: np.ndarray = None
    points: np.ndarray = None        # PHONG: (3, k) float32
    normals: np.ndarray = None       # PHONG: (3, k) float32
    shading: ShadingPoints = None    # FLAT, GOURAUD
    point: np.ndarray = None         # FLAT (1, k), GOURAUD (3, k) int32
    bary: np.ndarray = None          # GOURAUD (3, k) float32

    @property
    def n_samples(self) -> int:
        return len(self.pixel)

    @property
    def nbytes(self) -> int:
        """Bytes held by the samples, the shading points and the image."""
        arrays = (self.pixel, self.image, self.margin_dst, self.margin_src, self.points, self.normals, self.point,
                  self.bary)
        held = sum(a.nbytes for a in arrays if a is not None)
        return int(held + (self.shading.nbytes if self.shading is not None else 0))

    @classmethod
    def from_bake(cls, mesh: Mesh, mode: str, normals_method: str, rast, records: dict, margin_record,
                  options: ShadeOptions, image: np.ndarray) -> "TextureSamples":
        """Gather what :class:`bake._BandBaker` recorded (``records``: per
        band, ``[(pixel, tri, values), ...]``, the texels it wrote last) and
        the margin's ``[(dst, src), ...]``."""
        chunks = [c for r0 in sorted(records) for c in records[r0]]
        pixel = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0, np.int64)
        order = np.argsort(pixel, kind="stable")                     # texel order: runs of texels
        pixel = pixel[order]
        out = cls(mode=mode, resolution=int(image.shape[0]), pixel=pixel.astype(np.int32), image=image,
                  margin_dst=_cat([d for d, _ in margin_record or ()]),
                  margin_src=_cat([s for _, s in margin_record or ()]),
                  blocks=_blocks(pixel), n_triangles=mesh.n_triangles)
        if mode == "PHONG":
            values = (np.concatenate([c[2] for c in chunks], axis=1) if chunks
                      else np.zeros((6, 0), np.float32))
            values = np.take(values, order, axis=1)
            out.points, out.normals = values[:3], values[3:]
            out.origin = np.array(options.origin, dtype=np.float64)
            return out
        tri = np.concatenate([c[1] for c in chunks])[order] if chunks else np.zeros(0, np.int64)
        if mode == "FLAT":
            out.shading = pipelines.flat_points(mesh, options)
            out.point = np.take(mesh.tri_faces, tri).astype(np.int32)[None, :]
            return out
        # GOURAUD: the barycentrics at each texel from the rasterizer's planes (in texel indices).
        n = out.resolution
        all_planes = rast.barycentric_planes()                              # (t, 3, 3) float64
        out.bary = np.empty((3, len(pixel)), np.float32)
        for a in range(0, len(pixel), RELIGHT_CHUNK):                     # (bounded temporaries)
            z = min(a + RELIGHT_CHUNK, len(pixel))
            i = (pixel[a:z] % n).astype(np.float64)
            j = (pixel[a:z] // n).astype(np.float64)
            planes = np.take(all_planes, tri[a:z], axis=0)                  # (b, 3, 3)
            out.bary[:, a:z] = (planes[:, 0] * i[:, None] + planes[:, 1] * j[:, None] + planes[:, 2]).T
        out.shading = pipelines.gouraud_points(mesh, normals_method, options)
        corners = np.take(mesh.tri_corners, tri, axis=0).T               # (3, k)
        if out.shading.index is not None:
            corners = np.take(out.shading.index, corners)
        out.point = np.ascontiguousarray(corners, dtype=np.int32)
        return out


def _cat(parts) -> np.ndarray:
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


def _blocks(pixel: np.ndarray) -> list:
    """The units of work over sorted texel indices ``pixel (k,)``: runs of
    consecutive texels at least LONG_RUN long, cut at RELIGHT_CHUNK, are
    in-place blocks; the short runs between them are grouped into scattered
    blocks of about RELIGHT_CHUNK samples."""
    k = len(pixel)
    cuts = (np.flatnonzero(np.diff(pixel) != 1) + 1).tolist()
    blocks, group = [], None
    for a, z in zip([0] + cuts, cuts + [k]):
        if z - a >= LONG_RUN:
            if group is not None:
                blocks.append((group, a, -1))
                group = None
            for b in range(a, z, RELIGHT_CHUNK):
                e = min(b + RELIGHT_CHUNK, z)
                blocks.append((b, e, int(pixel[b])))
        else:
            group = a if group is None else group
            if z - group >= RELIGHT_CHUNK:
                blocks.append((group, z, -1))
                group = None
    if group is not None:
        blocks.append((group, k, -1))
    return blocks


def relight_texture(samples: TextureSamples, material: Material, lights, viewer: Viewer | None,
                    options: ShadeOptions | None = None, *, threads: int | None = None) -> np.ndarray:
    """Shade ``samples`` again and resolve them: returns ``samples.image``
    ``(N, N, 4) float32``, rewritten in place (rows bottom-up, as
    :func:`bake.bake_texture`). ``material``, ``lights``, ``viewer``,
    ``options`` as for :func:`bake.bake_texture` (the working origin stays
    the bake's own). Raises :class:`ShadingError` for bad coefficients or a
    missing viewer."""
    material.validate()
    if needs_viewer(material) and viewer is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")
    if samples.mode not in MODES:
        raise ShadingError(f"samples of mode {samples.mode!r} cannot be relit")
    threads = max(1, min(int(threads if threads is not None else (os.cpu_count() or 1)), 8))
    flat_image = samples.image.reshape(-1, 4)
    texels = samples.image.reshape(-1).view(_TEXEL)
    if samples.mode == "PHONG":
        options = dataclasses.replace(options or ShadeOptions(), origin=samples.origin)
    else:
        # The model at the faces (FLAT) or the corners (GOURAUD): (3, n) rows.
        table = pipelines.shade_at(samples.shading.with_options(options), material, lights, viewer).T
        table = np.ascontiguousarray(table, dtype=np.float32)
        if samples.mode == "FLAT":                       # RGBA texels, gathered whole
            rgba_table = np.ones((table.shape[1], 4), np.float32)
            rgba_table[:, :3] = table.T
            table = rgba_table.reshape(-1).view(_TEXEL)

    def block(b):
        a, z, start = samples.blocks[b]
        rgba = flat_image[start:start + z - a] if start >= 0 else np.empty((z - a, 4), np.float32)
        if samples.mode == "PHONG":
            shade_rows(samples.points[:, a:z], samples.normals[:, a:z], None, material, lights, viewer, options,
                       finite=True, texels=rgba)
        elif samples.mode == "FLAT":
            np.take(table, samples.point[0, a:z], out=rgba.reshape(-1).view(_TEXEL), mode="clip")  # (clip: unbuffered)
        else:
            pt, w = samples.point[:, a:z].astype(np.intp), samples.bary[:, a:z]
            acc, term = np.empty(z - a, np.float32), np.empty(z - a, np.float32)
            for ch in range(3):
                np.take(table[ch], pt[0], out=acc, mode="clip")
                acc *= w[0]
                for v in (1, 2):
                    np.take(table[ch], pt[v], out=term, mode="clip")
                    term *= w[v]
                    acc += term
                rgba[:, ch] = acc
            rgba[:, 3] = 1.0
        if start < 0:
            texels[samples.pixel[a:z]] = rgba.reshape(-1).view(_TEXEL)

    _map(block, len(samples.blocks), threads)
    if len(samples.margin_dst):
        texels[samples.margin_dst] = texels[samples.margin_src]
    return samples.image
