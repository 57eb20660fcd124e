"""Image storage for the texture and render targets (spec 6, 7): a float
image datablock that Shading Lab owns, created, resized or (when the user
asks) overwritten, and shown in the open Image Editors.

An image of the target name that Shading Lab did not create is left alone
unless the user asks to overwrite it.
"""

from __future__ import annotations

import numpy as np

import bpy

from ..lib_shading.lighting import ShadingError
from . import blender_io


def check_image_writable(name: str, overwrite: bool):
    """The image ``name`` if it exists (None if not); raises
    :class:`ShadingError` if Shading Lab did not make it and ``overwrite`` is off."""
    img = bpy.data.images.get(name)
    if img is not None and not blender_io.is_owned(img) and not overwrite:
        raise ShadingError(
            f"an image '{name}' already exists and was not made by Shading Lab: "
            "choose another image name, or tick Overwrite")
    return img


def store_image(name: str, rgba: np.ndarray, overwrite: bool = False):
    """Write ``rgba (h, w, 4)`` (row 0 at the bottom, linear, premultiplied)
    into the float image ``name``, creating or resizing it; returns the image."""
    h, w = rgba.shape[:2]
    img = check_image_writable(name, overwrite)
    if img is not None and (tuple(img.size) != (w, h) or not img.is_float or img.source != "GENERATED"):
        if blender_io.is_owned(img):
            bpy.data.images.remove(img)
        else:  # overwrite asked: keep the user's datablock, replace its content
            img.source = "GENERATED"
            img.generated_float = True
            img.scale(w, h)
        img = bpy.data.images.get(name)
    if img is None:
        img = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True, is_data=False)
    img[blender_io.OWNED_KEY] = "image"
    img.alpha_mode = "PREMUL"
    # Kept in the file although no material uses it (the result the user asked for).
    img.use_fake_user = True
    img.pixels.foreach_set(np.ascontiguousarray(rgba, dtype=np.float32).ravel())
    img.update()
    # Not packed here: see addon/packing.py (the operator and saving pack it).
    return img


def show_in_image_editor(context, img) -> bool:
    """Show ``img`` in every open Image Editor; True if there was one."""
    shown = False
    wm = getattr(context, "window_manager", None)
    for window in (wm.windows if wm is not None else []):
        for area in window.screen.areas:
            if area.type == "IMAGE_EDITOR":
                area.spaces.active.image = img
                area.tag_redraw()
                shown = True
    return shown
