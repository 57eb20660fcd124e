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
- FLAT: ``face (k,) int32``, the texel's face: a relight shades the faces
  (:func:`pipelines.shade_flat`) and gathers;
- GOURAUD: ``corners (k, 3) int32``, the corners of the texel's triangle, and
  ``bary (3, k) float32`` its barycentrics (those of the rasterizer's snapped
  triangle): a relight shades the corners (:func:`pipelines.shade_gouraud`)
  and interpolates;
- PHONG: ``points (3, k) float32`` (world position minus ``origin``) and
  ``normals (3, k) float32`` (unit, or zero for none): exactly what the bake
  shaded, so a relight runs the lighting kernel (:func:`lighting.shade_rows`)
  on them and gives the bake's own bits.

Plus ``margin_dst``, ``margin_src (m,) int64``: the margin's texels and the
covered texel each copies (:func:`bake.fill_margin`), and the image
``(N, N, 4) float32`` itself, rewritten in place (uncovered texels stay 0).

Memory (``nbytes``): 16 bytes per texel of the image, plus per covered texel
8 (FLAT), 28 (GOURAUD) or 28 (PHONG) bytes, plus 16 per margin texel.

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

#: Samples per unit of parallel work in a relight.
RELIGHT_CHUNK = 1 << 17


@dataclass
class TextureSamples:
    """The surface samples of one bake, kept for relighting (see the module
    docstring for the fields' meaning)."""

    mode: str
    resolution: int
    mesh: Mesh
    normals_method: str
    pixel: np.ndarray
    image: np.ndarray
    margin_dst: np.ndarray
    margin_src: np.ndarray
    origin: np.ndarray = None
    face: np.ndarray = None
    corners: np.ndarray = None
    bary: np.ndarray = None
    points: np.ndarray = None
    normals: np.ndarray = None

    @property
    def n_samples(self) -> int:
        return len(self.pixel)

    @property
    def nbytes(self) -> int:
        """Bytes held by the samples and the image (not the mesh)."""
        arrays = (self.pixel, self.image, self.margin_dst, self.margin_src, self.face, self.corners, self.bary,
                  self.points, self.normals)
        return int(sum(a.nbytes for a in arrays if a is not None))

    @classmethod
    def from_bake(cls, mesh: Mesh, mode: str, normals_method: str, rast, records: dict, margin_record,
                  options: ShadeOptions, image: np.ndarray) -> "TextureSamples":
        """Gather what :class:`bake._BandBaker` recorded (``records``: per
        band, ``[(pixel, tri, values), ...]``, the texels it wrote last) and
        the margin's ``[(dst, src), ...]``."""
        chunks = [c for r0 in sorted(records) for c in records[r0]]
        pixel = np.concatenate([c[0] for c in chunks]) if chunks else np.zeros(0, np.int64)
        order = np.argsort(pixel, kind="stable")                     # texel order: a scatter that streams
        out = cls(mode=mode, resolution=int(image.shape[0]), mesh=mesh, normals_method=normals_method,
                  pixel=pixel[order].astype(np.int32), image=image,
                  margin_dst=_cat([d for d, _ in margin_record or ()]),
                  margin_src=_cat([s for _, s in margin_record or ()]))
        if mode == "PHONG":
            values = (np.concatenate([c[2] for c in chunks], axis=1) if chunks
                      else np.zeros((6, 0), np.float32))
            values = np.take(values, order, axis=1)
            out.points, out.normals = values[:3], values[3:]
            out.origin = np.array(options.origin, dtype=np.float64)
            return out
        tri = np.concatenate([c[1] for c in chunks])[order] if chunks else np.zeros(0, np.int64)
        if mode == "FLAT":
            out.face = np.take(mesh.tri_faces, tri).astype(np.int32)
            return out
        # GOURAUD: the barycentrics at each texel from the rasterizer's planes (in texel indices).
        n = out.resolution
        i = (out.pixel % n).astype(np.float64)
        j = (out.pixel // n).astype(np.float64)
        planes = np.take(rast.barycentric_planes(), tri, axis=0)          # (k, 3, 3)
        bary = planes[:, 0] * i[:, None] + planes[:, 1] * j[:, None] + planes[:, 2]   # (k, 3)
        out.bary = np.ascontiguousarray(bary.T, dtype=np.float32)
        out.corners = np.take(mesh.tri_corners, tri, axis=0).astype(np.int32)
        return out


def _cat(parts) -> np.ndarray:
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, np.int64)


def relight_texture(samples: TextureSamples, material: Material, lights, viewer: Viewer | None,
                    options: ShadeOptions | None = None, *, threads: int | None = None) -> np.ndarray:
    """Shade ``samples`` again and resolve them: returns ``samples.image``
    ``(N, N, 4) float32``, rewritten in place (rows bottom-up, as
    :func:`bake.bake_texture`). ``material``, ``lights``, ``viewer``,
    ``options`` as for :func:`bake.bake_texture`; ``options.origin`` is the
    bake's own (PHONG). Raises :class:`ShadingError` for bad coefficients or
    a missing viewer."""
    material.validate()
    if needs_viewer(material) and viewer is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")
    if samples.mode not in MODES:
        raise ShadingError(f"samples of mode {samples.mode!r} cannot be relit")
    options = options or ShadeOptions()
    threads = max(1, min(int(threads if threads is not None else (os.cpu_count() or 1)), 8))
    mesh, k = samples.mesh, samples.n_samples
    texels = samples.image.reshape(-1).view(_TEXEL)
    blocks = [(a, min(a + RELIGHT_CHUNK, k)) for a in range(0, k, RELIGHT_CHUNK)]

    if samples.mode == "PHONG":
        options = dataclasses.replace(options, origin=samples.origin)

        def block(b):
            a, z = blocks[b]
            rgba = np.empty((z - a, 4), np.float32)
            shade_rows(samples.points[:, a:z], samples.normals[:, a:z], None, material, lights, viewer, options,
                       finite=True, texels=rgba)
            texels[samples.pixel[a:z]] = rgba.reshape(-1).view(_TEXEL)
    elif samples.mode == "FLAT":
        face_rgb = np.asarray(pipelines.shade_flat(mesh, material, lights, viewer, options), np.float32)

        def block(b):
            a, z = blocks[b]
            rgba = np.ones((z - a, 4), np.float32)
            rgba[:, :3] = np.take(face_rgb, samples.face[a:z], axis=0)
            texels[samples.pixel[a:z]] = rgba.reshape(-1).view(_TEXEL)
    else:
        values, index = pipelines.shade_gouraud_indexed(mesh, material, lights, viewer, samples.normals_method,
                                                        options)
        corner_rgb = np.ascontiguousarray(values if index is None else np.take(values, index, axis=0),
                                          dtype=np.float32)

        def block(b):
            a, z = blocks[b]
            rgba = np.ones((z - a, 4), np.float32)
            rgb = rgba[:, :3]
            c = samples.corners[a:z]
            np.multiply(np.take(corner_rgb, c[:, 0], axis=0), samples.bary[0, a:z, None], out=rgb)
            for v in (1, 2):
                rgb += np.take(corner_rgb, c[:, v], axis=0) * samples.bary[v, a:z, None]
            texels[samples.pixel[a:z]] = rgba.reshape(-1).view(_TEXEL)

    _map(block, len(blocks), threads)
    if len(samples.margin_dst):
        texels[samples.margin_dst] = texels[samples.margin_src]
    return samples.image
