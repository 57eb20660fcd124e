"""Image files for the texture and render targets (spec 6, "Files"), written
with OpenImageIO (Blender's bundled copy), top row first as in every file.

- ``.exr``: linear float RGBA, as computed (never clamped).
- ``.png``: linear values clamped to [0, 1] and encoded with the standard
  sRGB transfer function, 16 bit by default (8 on request). The arrays are
  premultiplied by alpha (Blender's convention); PNG stores straight alpha,
  so colour is divided by alpha first where alpha > 0.
- Blender's view transform is never applied.

Arrays handed in are float ``(h, w, 4)`` with row 0 at the bottom, as
``Image.pixels`` and the lib_shading targets store them.
"""

from __future__ import annotations

import os

import numpy as np


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The standard sRGB transfer function on values clamped to [0, 1]."""
    x = np.clip(np.nan_to_num(np.asarray(linear, dtype=np.float64), nan=0.0), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def srgb_decode(encoded: np.ndarray) -> np.ndarray:
    x = np.asarray(encoded, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


#: Pixels per band of rows that a file's values are made in: the float64
#: temporaries of the encoding are one band's (an 8192 x 8192 image's
#: would be gigabytes each), the values the same.
BAND_PIXELS = 1 << 20


def _png_values(top_first: np.ndarray, bits: int) -> np.ndarray:
    """``(n, w, 4) uint8 | uint16``: rows of premultiplied linear RGBA as a
    PNG stores them (straight alpha, sRGB-encoded colour)."""
    alpha = np.clip(top_first[..., 3:4], 0.0, 1.0)
    straight = np.where(alpha > 0, top_first[..., :3] / np.where(alpha > 0, alpha, 1.0), 0.0)
    enc = np.concatenate([srgb_encode(straight), alpha], axis=2)
    top = 255 if bits == 8 else 65535
    return np.round(enc * top).astype(np.uint8 if bits == 8 else np.uint16)


def write_rgba(path: str, rgba: np.ndarray, bits: int = 16) -> None:
    """Write ``rgba (h, w, 4)`` (row 0 at the bottom) to ``path`` (.exr or
    .png), its values made band by band of rows (:data:`BAND_PIXELS`)."""
    import OpenImageIO as oiio

    rgba = np.asarray(rgba, dtype=np.float32)
    if rgba.ndim != 3 or rgba.shape[2] != 4:
        raise ValueError(f"expected an (h, w, 4) array, got {rgba.shape}")
    h, w = rgba.shape[:2]
    ext = os.path.splitext(path)[1].lower()
    if ext == ".exr":
        spec = oiio.ImageSpec(w, h, 4, oiio.FLOAT)
        spec.attribute("compression", "zip")
        values, dtype = (lambda rows: np.nan_to_num(rows, nan=0.0)), np.float32
    elif ext == ".png":
        if bits not in (8, 16):
            raise ValueError("PNG files are 8 or 16 bit")
        values, dtype = (lambda rows: _png_values(rows, bits)), (np.uint8 if bits == 8 else np.uint16)
        spec = oiio.ImageSpec(w, h, 4, oiio.UINT8 if bits == 8 else oiio.UINT16)
        spec.attribute("oiio:ColorSpace", "sRGB")
        spec.attribute("oiio:UnassociatedAlpha", 1)
    else:
        raise ValueError(f"{path}: the file must end in .exr or .png")
    data = np.empty((h, w, 4), dtype)                       # top row first, as in the file
    step = max(1, BAND_PIXELS // max(w, 1))
    for r in range(0, h, step):
        data[r:r + step] = values(rgba[max(0, h - r - step):h - r][::-1])
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise OSError(f"{path}: OpenImageIO cannot write this format: {oiio.geterror()}")
    try:
        if not out.open(path, spec):
            raise OSError(f"{path}: cannot open for writing: {out.geterror()}")
        if not out.write_image(data):
            raise OSError(f"{path}: cannot write: {out.geterror()}")
    finally:
        out.close()


def read_rgba(path: str) -> np.ndarray:
    """Read an image file back as float ``(h, w, 4)``, row 0 at the bottom
    (values as stored: PNG values are the encoded ones, scaled to [0, 1])."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(path)
    px = np.asarray(buf.get_pixels(oiio.FLOAT), dtype=np.float32)
    if px.ndim == 2:
        px = px[..., None]
    if px.shape[2] == 3:
        px = np.concatenate([px, np.ones(px.shape[:2] + (1,), np.float32)], axis=2)
    return np.ascontiguousarray(px[::-1])


def image_rgba(img) -> np.ndarray:
    """A Blender image's pixels as ``(h, w, 4) float32``, row 0 at the bottom."""
    w, h = img.size
    buf = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)


def write_result_file(result, path: str, write_atomic, bits: int = 16) -> None:
    """Write the image a texture or render shade made (``result.output`` is
    the image's name) to ``path``, atomically."""
    import bpy

    img = bpy.data.images.get(result.output)
    if img is None:
        raise ValueError(f"the result image {result.output!r} was not found")
    rgba = image_rgba(img)
    write_atomic(path, lambda tmp: write_rgba(tmp, rgba, bits))
