"""Live relighting: the kept surface buffer of a bake or a render
(:class:`surface.SurfaceBuffer`, ``keep=True``) shaded again under new
lighting, then resolved again; nothing is rasterized or interpolated again.

    bake_texture(..., keep=True) --> LiveTexture.from_bake --> relight_texture
    render(..., keep=True)       --> result.surface        --> relight_render

What may change between the shade that kept the buffer and a relight: what
the lighting stage takes (:class:`surface.Lighting`): the coefficients and
colours, the specular model, attenuation, units, the lights, and for a
texture the viewer (a moved camera changes V only). What may not: the
geometry, the UV map, the image or render size, the mode, the normals
method, the supersampling and, for a render, the camera (it decides which
samples are seen). The caller keys the buffer on those.

A relight shades with the same stage as the bake and the render
(:class:`surface.Shader`) on the same samples, so it gives their result
(within :data:`tolerances.REORDERED_SUM_RTOL`: the kernel's BLAS product may round
a row by its place in a block): FLAT and GOURAUD evaluate the faces or
corners once and gather or interpolate, PHONG evaluates every sample.

The texture's resolve, kept too (:class:`LiveTexture`):

- the samples in texel order, cut into chunks of at most
  :data:`RELIGHT_CHUNK`: a chunk that is one run of consecutive texels (at
  least :data:`LONG_RUN` long) is shaded straight into the image, the others
  are shaded and scattered; so a well-packed UV map costs next to no
  scatter (on the 50k-triangle sphere at 1024^2 the scatter in the bake's
  order took about a quarter of a relight);
- the image ``(N, N, 4) float32`` of the bake, rewritten in place (its
  uncovered texels stay as they are: zero, or the margin's copies, which are
  written again);
- the margin as a map: ``margin_dst``, ``margin_src`` ``(m,) int64``, each
  margin texel and the covered texel it copies (:func:`margin.fill_margin`,
  run once on the texel indices), so a relight's margin is one gather.

Memory: the buffer (40 bytes per covered texel for PHONG, 28 GOURAUD, 16
FLAT, as ``bake_texture`` says, and one more per visible render sample for
its back-facing flag), the texture's image (16 bytes per texel) and 16
bytes per margin texel; :func:`nbytes` counts it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from . import surface
from .margin import TEXEL, fill_margin, map_threads
from .lighting import Material, ShadeOptions, Viewer
from .render import _resolve_render

#: Samples per chunk of a kept texture (the unit of parallel work).
RELIGHT_CHUNK = 1 << 17
#: Runs of consecutive covered texels at least this long are shaded in place.
LONG_RUN = 512


def nbytes(obj) -> int:
    """Bytes held by the NumPy arrays of a kept buffer (``LiveTexture`` or
    ``SurfaceBuffer``): the samples, the image and margin map, and the
    geometry they refer to (meshes, world positions and normals)."""
    if isinstance(obj, LiveTexture):
        return nbytes(obj.buffer) + int(obj.image.nbytes + obj.margin_dst.nbytes + obj.margin_src.nbytes)
    arrays = [getattr(c, f) for c in obj.chunks for f in ("index", "tri", "back", "position", "normal", "bc")]
    arrays.append(obj.geometry.tri_face)
    for o in obj.geometry.objects:
        arrays += list(vars(o.mesh).values()) + list(vars(o.world).values())
    seen, total = set(), 0
    for a in arrays:
        if isinstance(a, np.ndarray) and id(a) not in seen:
            seen.add(id(a))
            total += a.nbytes
    return int(total)


@dataclass
class LiveTexture:
    """A bake's surface buffer with its resolve kept (see the module docstring)."""

    buffer: surface.SurfaceBuffer
    image: np.ndarray
    margin_dst: np.ndarray
    margin_src: np.ndarray
    threads: int = 1
    #: Per chunk of ``buffer.chunks``: its first texel if it is one run shaded in place, else -1.
    starts: list = None

    @property
    def resolution(self) -> int:
        return int(self.buffer.width)

    @property
    def n_samples(self) -> int:
        return self.buffer.n_samples

    @classmethod
    def from_bake(cls, baked, margin: int, threads: int | None = None) -> "LiveTexture":
        """From a :class:`bake.BakeResult` of ``bake_texture(..., keep=True)``
        with that ``margin``; it rewrites the bake's image."""
        if baked.surface is None:
            raise ValueError("the bake kept no surface samples: call bake_texture with keep=True")
        return cls.from_buffer(baked.surface, margin, threads, baked.image)

    @classmethod
    def from_buffer(cls, buffer: surface.SurfaceBuffer, margin: int, threads: int | None = None,
                    image: np.ndarray | None = None) -> "LiveTexture":
        """From a bake's kept buffer, with that ``margin``; ``image`` ``(N, N,
        4) float32`` the image it rewrites (None: a new one, zero where no
        texel is covered or copied by the margin)."""
        n = buffer.width
        covered = np.zeros(n * n, bool)
        for chunk in buffer.chunks:
            covered[chunk.index] = True
        dst = src = np.zeros(0, np.int64)
        if margin > 0 and covered.any() and not covered.all():
            # The margin fill run on texel indices: each filled texel then holds its source's.
            marks = np.zeros((n, n, 4), np.float32)
            ids = marks.view(np.int32).reshape(n * n, 4)
            ids[:, 0] = np.where(covered, np.arange(n * n, dtype=np.int32), -1)
            fill_margin(marks, covered.reshape(n, n), margin, threads=threads or 1)
            dst = np.flatnonzero(~covered & (ids[:, 0] >= 0))
            src = ids[dst, 0].astype(np.int64)
        chunks, starts = _in_texel_order(buffer.chunks)
        buffer = dataclasses.replace(buffer, chunks=chunks)
        if image is None:
            image = np.zeros((n, n, 4), np.float32)
        return cls(buffer, image, dst, src, surface.worker_threads(threads), starts)

    def resolve(self, shader: surface.Shader) -> np.ndarray:
        """The texture's resolve: the kept texels shaded by ``shader`` into
        :attr:`image` (in place, runs straight into the image, the rest
        scattered), then the margin's copies. Returns :attr:`image`."""
        buffer = self.buffer
        shader.prefetch(buffer.chunks)          # kept shadows: this buffer's rays in one batch
        texels = self.image.reshape(-1).view(TEXEL)
        flat = self.image.reshape(-1, 4)

        def chunk(k):
            c, start = buffer.chunks[k], self.starts[k]
            if start >= 0:
                shader.shade(c, out=flat[start:start + len(c)])
            else:
                texels[c.index] = shader.shade(c).reshape(-1).view(TEXEL)

        map_threads(chunk, len(buffer.chunks), self.threads)
        if len(self.margin_dst):
            texels[self.margin_dst] = texels[self.margin_src]
        return self.image


def _in_texel_order(chunks):
    """The samples of ``chunks`` (one method each) sorted by texel, cut
    into runs shaded in place and groups of short runs (:func:`_blocks`):
    ``(chunks, starts)``."""
    by_method = {}
    for c in chunks:
        by_method.setdefault(c.method, []).append(c)
    out, starts = [], []
    for method, group in sorted(by_method.items()):
        index = np.concatenate([c.index for c in group])
        order = np.argsort(index, kind="stable")
        index = index[order]

        def gather(name, axis):
            parts = [getattr(c, name) for c in group]
            if any(p is None for p in parts):
                return None
            return np.take(np.concatenate(parts, axis=axis), order, axis=axis)

        tri, back = gather("tri", 0), gather("back", 0)
        position, normal, bc = gather("position", 1), gather("normal", 1), gather("bc", 1)
        coord = gather("coord", 1)
        cut = (lambda a, lo, hi: None if a is None else a[..., lo:hi])
        for a, z, start in _blocks(index):
            out.append(surface.SurfaceSamples(method, index[a:z], tri[a:z], cut(back, a, z), cut(position, a, z),
                                              cut(normal, a, z), cut(bc, a, z), cut(coord, a, z)))
            starts.append(start)
    return out, starts


def _blocks(index: np.ndarray) -> list:
    """``[(a, z, start)]`` over sorted texel indices ``index (k,)``: runs of
    consecutive texels at least LONG_RUN long, cut at RELIGHT_CHUNK, shaded
    in place from texel ``start``; the short runs between them grouped into
    blocks of about RELIGHT_CHUNK samples (``start`` -1: scattered)."""
    k = len(index)
    cuts = (np.flatnonzero(np.diff(index) != 1) + 1).tolist()
    blocks, group = [], None
    for a, z in zip([0] + cuts, cuts + [k]):
        if z - a >= LONG_RUN:
            if group is not None:
                blocks.append((group, a, -1))
                group = None
            blocks.extend((b, min(b + RELIGHT_CHUNK, z), int(index[b])) for b in range(a, z, RELIGHT_CHUNK))
        else:
            group = a if group is None else group
            if z - group >= RELIGHT_CHUNK:
                blocks.append((group, z, -1))
                group = None
    if group is not None and group < k:
        blocks.append((group, k, -1))
    return blocks


def relight_texture(live: LiveTexture, material: Material, lights, viewer: Viewer | None,
                    options: ShadeOptions | None = None, materials=None) -> np.ndarray:
    """Shade the kept texels under new lighting and resolve them: returns
    ``live.image`` ``(N, N, 4) float32``, rewritten in place (rows
    bottom-up). Raises :class:`ShadingError` for bad coefficients or a
    missing viewer. ``materials``: a ``materials.MaterialTable`` (spec 10),
    or None."""
    buffer = live.buffer
    return live.resolve(buffer.shader(buffer.lighting(material, lights, viewer, options, materials)))   # (tables: thread-safe)


def relight_render(buffer: surface.SurfaceBuffer, material: Material, lights, options: ShadeOptions | None = None,
                   viewer: Viewer | None = None, threads: int | None = None, materials=None) -> np.ndarray:
    """Shade a render's kept samples under new lighting (the viewer is the
    render's camera, which the buffer was made for) and resolve them (box
    filter, coverage), band by band on ``threads`` threads: ``(h, w, 4)
    float32`` premultiplied RGBA, row 0 at the bottom, as ``render`` gives."""
    shader = buffer.shader(buffer.lighting(material, lights, viewer, options, materials))   # (tables: thread-safe)
    shader.prefetch(buffer.chunks)
    return _resolve_render(buffer, shader, threads)
