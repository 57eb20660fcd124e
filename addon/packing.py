"""Keeping the pixels of a result image (spec 7: undo, and saving).

A float image that Shading Lab fills lives in memory only. Blender keeps
its pixels in the .blend, and in the undo steps, only when the image is
packed (``Image.pack()``: an uncompressed OpenEXR inside the file). An
unpacked one comes back blank after an undo then a redo, or after saving
and opening the file again.

Packing took 0.08-0.12 s at 2048^2 and 0.30-0.37 s at 4096^2 (measured,
bpy 4.5 and 5.3), a third of the whole shade at 4096^2, so it is done where
it is needed rather than in every shade:

- the Shade operator packs the image it wrote, before its undo step is
  pushed (:func:`keep_pixels`);
- a ``save_pre`` handler packs every Shading Lab image that is not packed
  or has changed since (``--save`` on the command line, Ctrl+S, a script's
  ``save_as_mainfile``).

So Live update and scripts that call ``shade.shade_object`` themselves
leave the image unpacked until the file is saved.
"""

from __future__ import annotations

import bpy
from bpy.app.handlers import persistent

from . import blender_io


def needs_packing(img) -> bool:
    return blender_io.is_owned(img) and img.has_data and (img.packed_file is None or img.is_dirty)


def keep_pixels(img) -> None:
    """Pack ``img`` (a Shading Lab image) if its pixels are not packed yet."""
    if needs_packing(img):
        img.pack()


@persistent
def pack_before_save(*_args):
    for img in bpy.data.images:
        if needs_packing(img):
            try:
                img.pack()
            except RuntimeError as err:  # never stop a save; say what was not kept
                print(f"shading_lab: warning: image '{img.name}' could not be packed, its pixels are not saved: {err}")


def register():
    if pack_before_save not in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.append(pack_before_save)


def unregister():
    if pack_before_save in bpy.app.handlers.save_pre:
        bpy.app.handlers.save_pre.remove(pack_before_save)
