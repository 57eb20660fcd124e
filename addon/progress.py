"""Blender's progress indicator for long shades.

``shade_object(..., progress=callback)`` calls ``callback(fraction)`` with a
fraction in [0, 1] as its work advances (the command line prints these). The
:class:`Progress` callback shows them with
``window_manager.progress_begin/update/end``:

- at once, when the work looks heavy (:func:`looks_heavy`);
- otherwise lazily, on the first call after ``delay`` seconds, so that quick
  shades never flash a progress bar;
- never in background mode (no window to show it in).

It returns True ("go on"): a shade run by ``execute`` (scripts, the
command line, vertex colours) runs inside one operator call, where Blender
sees no key press. The Shade button runs a texture or render modally
instead (``operators.SHADINGLAB_OT_shade.invoke``, ``shade.ShadeJob``): its
bake goes to a worker thread, the operator shows the progress and Esc
cancels.
"""

from __future__ import annotations

import time

import bpy

#: Above this many triangles (vertex colours) a shade takes about a second.
HEAVY_TRIANGLES = 1_000_000
#: Above this many texels or samples (texture, render) likewise.
HEAVY_SAMPLES = 2_000_000


def looks_heavy(obj, params) -> bool:
    """A cheap guess whether shading ``obj`` takes about a second or more."""
    if params.target == "TEXTURE":
        return params.resolution ** 2 >= HEAVY_SAMPLES
    if params.target == "RENDER":
        r = bpy.context.scene.render
        pixels = r.resolution_x * r.resolution_y * (r.resolution_percentage / 100.0) ** 2
        return pixels * params.supersample ** 2 >= HEAVY_SAMPLES
    me = getattr(obj, "data", None)
    polys = len(me.polygons) if me is not None and hasattr(me, "polygons") else 0
    return polys * 2 >= HEAVY_TRIANGLES


class Progress:
    """A progress callback for ``shade_object``; use it as a context manager
    so that ``progress_end`` always runs."""

    def __init__(self, window_manager, heavy: bool = False, delay: float = 1.0):
        self.wm = window_manager
        self.enabled = window_manager is not None and not bpy.app.background
        self.delay = delay
        self.t0 = time.monotonic()
        self.started = False
        self.calls = 0
        self.last = 0.0
        if heavy:
            self._begin()

    def _begin(self):
        if self.enabled and not self.started:
            self.wm.progress_begin(0, 1000)
            self.started = True

    def __call__(self, fraction: float) -> bool:
        self.calls += 1
        try:
            fraction = min(max(float(fraction), 0.0), 1.0)
        except (TypeError, ValueError):
            return True
        self.last = fraction
        if not self.started and time.monotonic() - self.t0 >= self.delay:
            self._begin()
        if self.started:
            self.wm.progress_update(int(fraction * 1000))
        return True

    def close(self):
        if self.started:
            self.wm.progress_end()
            self.started = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
