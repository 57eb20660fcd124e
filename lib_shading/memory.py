"""A shade's peak memory, estimated before it starts, and the check that
refuses a shade the machine cannot hold.

The estimate (:func:`estimate`) is a sum of parts, each a count the shade
knows before any work (triangles, texels or pixels and samples, threads)
times a measured cost per item: what the shade allocates over what the
process held before it (the scene, Blender's own copy of the mesh), at its
peak, including the result written into Blender (the image's pixels). A
texture's peak is the larger of two moments, the end of the bake and the
write of the image into Blender, which comes after the mesh is let go: the
part for Blender's copy counts only what it adds beyond that. The
costs were measured on smooth UV spheres (one quad per two triangles, half
a vertex per triangle) with ``blender_tests/memory_probe.py``, which reads
the kernel's peak resident set (``VmHWM``) of a child process after
resetting it; ``blender_tests/test_memory.py`` checks the estimate against
that measurement at three sizes per target (within :data:`TOLERANCE`).
The texture and render costs are Phong's (the vertex colours' Gouraud's),
used for every mode: Flat and Gouraud hold less per sample, so for them the
estimate is on the high side. A mesh with more corners or vertices per
triangle than the spheres (all triangles: three corners per triangle, not
two), or Auto's choice, which runs before the shade, take more than it
says.

The check (:func:`check`) compares the estimate with the memory the system
can give without swapping (:func:`available`: ``MemAvailable`` of
``/proc/meminfo`` on Linux; where that is not known there is no check) and
raises :class:`MemoryLimitError`, a :class:`lighting.ShadingError` whose
message gives both figures and what to lower. ``ignore=True`` (the scene
setting *No Memory Limit*, ``--ignore-memory-limit`` on the command
line) skips it.

:func:`resident` reads what the process holds now and at its peak
(Linux): the texture target records it at each of its steps, in the
report's ``memory``.

The environment variable ``SHADING_LAB_MEMORY_AVAILABLE`` (bytes, or a
number with ``K``, ``M`` or ``G``) replaces the system's figure: tests use
it to force a low limit, and a user may use it to keep the add-on within a
budget.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

from . import bake, render
from .lighting import ShadingError

#: The environment variable that replaces the memory available (see the module docstring).
ENV_AVAILABLE = "SHADING_LAB_MEMORY_AVAILABLE"
#: Where Linux tells the memory available.
_MEMINFO = "/proc/meminfo"
#: The largest relative error of the estimate against the measured peak that the tests accept.
TOLERANCE = 0.25

MB = 1 << 20

# Measured costs (bytes; see the module docstring). ``t``: triangles.
#: Vertex colours: per triangle (the mesh read, the world geometry, the colours, the attribute written).
CORNERS_PER_TRIANGLE = 228.0
CORNERS_FIXED = 2 * MB
# The texture's peak is the larger of two moments (``addon/texture.py``): the
# end of the bake (our image, the mesh read, the bands' set-up) and the write
# of the image into Blender (our image and Blender's copy of it; the mesh is
# let go before it).
#: Texture: per texel, held from the bake to the write (our RGBA float32 image; during the bake
#: also the coverage mask and the margin's work).
TEXTURE_PER_TEXEL = 17.0
#: Texture: per triangle during the bake (the mesh read, with what Blender adds to read it, the
#: vertex table of position and normal, each triangle's bands).
TEXTURE_PER_TRIANGLE = 200.0
#: Texture: per triangle of the bands in flight (rasterizer and interpolation set-up, held per band).
TEXTURE_PER_BAND_TRIANGLE = 560.0
#: Texture: per texel, Blender's copy of the image (``Image.pixels``), made after the bake.
TEXTURE_COPY_PER_TEXEL = 16.0
#: Texture: per triangle, still held when the image is written (Blender's triangulation of the
#: mesh, memory the allocator keeps from the bake).
TEXTURE_WRITE_PER_TRIANGLE = 100.0
TEXTURE_FIXED = 8 * MB
#: Render: per pixel (our image, the interior masks, Blender's copy of the image).
RENDER_PER_PIXEL = 22.5
#: Render: per sample of the bands in flight (depth keys, winners, samples, box filter).
RENDER_PER_BAND_SAMPLE = 80.0
#: Render: per triangle (the mesh read without its UV map, with Blender's corner edges; world
#: geometry; the projection of every vertex and the pass over the triangles; the closed-surface
#: test beside them).
RENDER_PER_TRIANGLE = 150.0
#: Render: per triangle of the bands in flight (the set-up of the triangles that reach them).
RENDER_PER_BAND_TRIANGLE = 80.0
RENDER_FIXED = 0
#: The texture's part for Blender's copy of the image: what it adds beyond the memory let go before it.
COPY_PART = "Blender's copy, beyond what the bake let go"
#: A kept buffer for live relighting: per covered texel or visible sample, at most (PHONG: index,
#: triangle, position, normal; the render adds a back-facing flag).
KEPT_PER_SAMPLE = 41.0


@dataclass
class Estimate:
    """``total`` bytes at the shade's peak, ``parts`` ``{name: bytes}`` (they
    add up to ``total``), ``what`` the shade in words."""

    total: int
    parts: dict = field(default_factory=dict)
    what: str = ""

    def to_dict(self) -> dict:
        return {"estimate": int(self.total), "parts": {k: int(v) for k, v in self.parts.items()}}


def _bands(rows: int, band_rows: int) -> int:
    return max(1, -(-int(rows) // max(1, int(band_rows))))


def estimate(target: str, triangles: int, *, resolution: int = 0, width: int = 0, height: int = 0,
             supersample: int = 1, threads: int = 1, keep: bool = False) -> Estimate:
    """The peak memory of one shade (see the module docstring).

    - ``target``: ``VERTEX_COLORS``, ``TEXTURE`` or ``RENDER``;
    - ``triangles``: of the shaded mesh (a render: of every visible mesh);
    - ``resolution``: the texture's size; ``width``, ``height``,
      ``supersample``: the render's;
    - ``threads``: the bands in flight at once (:func:`surface.worker_threads`);
    - ``keep``: the shade keeps its surface samples for live relighting.
    """
    t = max(0, int(triangles))
    threads = max(1, int(threads))
    parts = {}
    if target == "VERTEX_COLORS":
        parts["mesh and colours"] = CORNERS_PER_TRIANGLE * t
        parts["fixed"] = CORNERS_FIXED
        what = f"vertex colours of {t:,} triangles"
    elif target == "TEXTURE":
        n = max(1, int(resolution))
        bands = _bands(n, min(n, max(bake.MIN_BAND_ROWS, bake.BAND_TEXELS // n)))
        parts["image"] = TEXTURE_PER_TEXEL * n * n
        parts["mesh"] = TEXTURE_PER_TRIANGLE * t
        parts["bands' set-up"] = TEXTURE_PER_BAND_TRIANGLE * t * min(threads, bands) / bands
        # Blender's copy comes after the mesh and the set-up are let go: it
        # counts only where it (with what is still held then) is larger.
        written = TEXTURE_COPY_PER_TEXEL * n * n + TEXTURE_WRITE_PER_TRIANGLE * t
        parts[COPY_PART] = max(0.0, written - parts["mesh"] - parts["bands' set-up"])
        parts["fixed"] = TEXTURE_FIXED
        if keep:
            parts["kept for relighting"] = KEPT_PER_SAMPLE * n * n
        what = f"a {n}x{n} texture of {t:,} triangles"
    elif target == "RENDER":
        s = max(1, int(supersample))
        w, h = max(1, int(width)), max(1, int(height))
        samples = w * h * s * s
        band_rows = max(1, min(h, max(render.BAND_SAMPLES // max(w * s * s, 1), render.MIN_BAND_ROWS // s)))
        in_flight = min(samples, band_rows * w * s * s * threads)
        parts["image"] = RENDER_PER_PIXEL * w * h
        parts["bands"] = RENDER_PER_BAND_SAMPLE * in_flight
        bands = _bands(h, band_rows)
        parts["mesh"] = RENDER_PER_TRIANGLE * t
        parts["bands' set-up"] = RENDER_PER_BAND_TRIANGLE * t * min(threads, bands) / bands
        parts["fixed"] = RENDER_FIXED
        if keep:
            parts["kept for relighting"] = KEPT_PER_SAMPLE * samples
        what = (f"a {w}x{h} render" + (f" at {s}x{s} supersampling" if s > 1 else "")
                + f" of {t:,} triangles")
    else:
        raise ValueError(f"unknown target {target!r}")
    parts = {k: int(round(v)) for k, v in parts.items()}
    return Estimate(sum(parts.values()), parts, what)


def _parse_bytes(text: str) -> int:
    text = text.strip().upper().removesuffix("B").strip()
    scale = {"K": 1 << 10, "M": 1 << 20, "G": 1 << 30}.get(text[-1:], 1)
    number = (text[:-1] if scale > 1 else text).strip()
    value = float(number)
    if not value >= 0:
        raise ValueError(text)
    return int(value * scale)


def available() -> int | None:
    """Bytes the system can give without swapping: ``$SHADING_LAB_MEMORY_AVAILABLE``
    if set, else ``MemAvailable`` of ``/proc/meminfo`` (Linux), else None (not known)."""
    forced = os.environ.get(ENV_AVAILABLE, "").strip()
    if forced:
        try:
            return _parse_bytes(forced)
        except ValueError:
            raise ShadingError(f"{ENV_AVAILABLE}={forced!r}: expected a number of bytes, "
                               "for example 2G or 500M") from None
    try:
        with open(_MEMINFO, encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


#: Where Linux tells a process's resident set.
_STATUS = "/proc/self/status"


def resident() -> dict | None:
    """``{"resident": bytes, "peak": bytes}``: this process's resident set
    now (``VmRSS``) and its largest so far (``VmHWM``), from
    ``/proc/self/status`` (Linux); None where that is not known."""
    found = {}
    try:
        with open(_STATUS, encoding="ascii") as f:
            for line in f:
                if line.startswith(("VmRSS:", "VmHWM:")):
                    found["resident" if line.startswith("VmRSS") else "peak"] = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return found if len(found) == 2 else None


class MemoryLimitError(ShadingError):
    """The shade's estimate exceeds the memory available; nothing was done."""


def _size(n: float) -> str:
    if n >= 1 << 30:
        return f"{n / (1 << 30):.1f} GB"
    return f"{n / MB:.0f} MB" if n >= 10 * MB else f"{n / MB:.1f} MB"


def check(est: Estimate, ignore: bool = False, free: int | None = None, target: str = "") -> None:
    """Raise :class:`MemoryLimitError` if ``est`` exceeds ``free`` bytes
    (default :func:`available`), unless ``ignore`` or nothing is known."""
    if ignore:
        return
    free = available() if free is None else free
    if free is None or est.total <= free:
        return
    lower = {"TEXTURE": "the texture's resolution",
             "RENDER": "the render's resolution (or its percentage) or the supersampling"}.get(target, "")
    biggest = max((k for k in est.parts if k != "fixed"), key=est.parts.get, default=None)
    most = f" (most for the {biggest})" if biggest else ""
    raise MemoryLimitError(
        f"not started: {est.what} needs about {_size(est.total)}{most}, "
        f"but {_size(free)} is available; lower {lower + ', or ' if lower else ''}the triangle count "
        "(a Decimate modifier), or close other programs; to shade anyway, tick No Memory Limit "
        "(--ignore-memory-limit on the command line)")
