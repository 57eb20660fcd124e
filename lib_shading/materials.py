"""Materials (spec 10): coefficients per material, and the base colour Cd
per surface sample from a constant, an image or a colour attribute.

A :class:`MaterialTable` is part of a shade's lighting. It holds

- ``entries``: :class:`MaterialEntry` list; entry ``m`` has a valid
  :class:`lighting.Material` (its own Ka, Kd, Ks, n, Cd, Cs, Kr and the
  scene's Ia and specular model) and its Cd source (:class:`CdSource`);
- ``tri_material`` ``(T,) int32``: the entry of each global triangle (the
  numbering of :class:`surface.SurfaceGeometry`);
- ``tri_coord`` ``(T, 3, 3) float32`` or None: what each triangle's corners
  carry for a varying Cd: ``(u, v, 0)`` of the material's UV map (IMAGE) or
  the linear colour (ATTRIBUTE); zero for a constant Cd. None when no
  triangle has a varying Cd.

The lighting is linear in Cd (spec 1):
``I = Cd * (Ia Ka + sum att Il Kd max(0, N.L)) + sum att Il Ks Cs spec``.
So with a per-sample Cd the kernel (:func:`lighting.shade_rows`) gives the
two factors (``split``) or takes Cd per sample (``cd``), and every mode
applies Cd per sample (spec 10): PHONG in the kernel; GOURAUD interpolates
the two factors from the corners, ``I = Cd (Ia Ka + D~) + S~``; FLAT lights
once per face; vertex colours take Cd at the corner.

Nothing here reads Blender data: the add-on hands over the values, the
images' linear pixels and the per-corner coordinates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .lighting import Material, ShadingError

CD_KINDS = ("CONSTANT", "IMAGE", "ATTRIBUTE")
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")


@dataclass(eq=False)
class CdSource:
    """Where an entry's Cd comes from (compared by identity).

    - ``kind``: CONSTANT (the material's ``base_color``), IMAGE or ATTRIBUTE.
    - ``pixels`` ``(h, w, 3) float32``: IMAGE, linear RGB, row 0 at the
      bottom (the order of Blender's ``Image.pixels``); ``h, w >= 1``.
    - ``extension``: IMAGE, how UVs outside [0, 1] wrap (Blender's Image
      Texture node: REPEAT, EXTEND, CLIP (black outside) or MIRROR).
    """

    kind: str = "CONSTANT"
    pixels: np.ndarray = None
    extension: str = "REPEAT"

    def __post_init__(self):
        self.kind = str(self.kind).upper()
        if self.kind not in CD_KINDS:
            raise ShadingError(f"base colour source must be one of {', '.join(CD_KINDS)}, got {self.kind!r}")
        self.extension = str(self.extension).upper()
        if self.extension not in EXTENSIONS:
            self.extension = "REPEAT"
        if self.kind == "IMAGE":
            px = np.asarray(self.pixels, dtype=np.float32)
            if px.ndim != 3 or px.shape[2] < 3 or px.shape[0] < 1 or px.shape[1] < 1:
                raise ShadingError(f"an image base colour needs (h, w, 3) pixels, got shape {px.shape}")
            px = np.ascontiguousarray(px[:, :, :3])
            if not np.isfinite(px).all():
                px = np.where(np.isfinite(px), px, np.float32(0.0))
            self.pixels = px

    @property
    def varying(self) -> bool:
        return self.kind != "CONSTANT"

    def padded(self) -> np.ndarray:
        """``(h + 2, w + 2, 4) float32``: the pixels with a border of one
        texel as the extension continues them (REPEAT: the opposite edge;
        otherwise the edge itself), RGBA rows of 16 bytes that the bilinear
        filter gathers as one item each; made once."""
        pad = self.__dict__.get("_padded")
        if pad is None:
            px = self.pixels
            mode = "wrap" if self.extension == "REPEAT" else "edge"
            rgb = np.pad(px, ((1, 1), (1, 1), (0, 0)), mode=mode)
            pad = np.zeros(rgb.shape[:2] + (4,), np.float32)
            pad[:, :, :3] = rgb
            self.__dict__["_padded"] = pad
        return pad


@dataclass
class MaterialEntry:
    """One material of a shade: ``material`` (validated) and ``cd``."""

    material: Material
    cd: CdSource = field(default_factory=CdSource)
    name: str = ""


@dataclass
class MaterialTable:
    """The materials of a shade (see the module docstring)."""

    entries: list
    tri_material: np.ndarray
    tri_coord: np.ndarray = None

    def __post_init__(self):
        self.tri_material = np.asarray(self.tri_material, dtype=np.int32).ravel()
        if not self.entries:
            raise ShadingError("a material table needs at least one material")
        if len(self.tri_material) and (self.tri_material.min() < 0 or self.tri_material.max() >= len(self.entries)):
            raise ShadingError("a triangle's material index lies outside the material table")
        for e in self.entries:
            e.material.validate()
        if self.tri_coord is not None:
            self.tri_coord = np.ascontiguousarray(self.tri_coord, dtype=np.float32).reshape(-1, 3, 3)
            if not np.isfinite(self.tri_coord).all():
                self.tri_coord = np.where(np.isfinite(self.tri_coord), self.tri_coord, np.float32(0.0))
        if self.varying and self.tri_coord is None:
            raise ShadingError("an image or attribute base colour needs per-corner coordinates")

    # ------------------------------------------------------------------ building
    @classmethod
    def build(cls, entries, face_materials, tri_faces, corner_coords=None, tri_corners=None) -> "MaterialTable":
        """From per-object arrays: ``face_materials[o] (f_o,) int`` the entry
        of each face, ``tri_faces[o] (t_o,) int64`` each triangle's face,
        ``corner_coords[o] (c_o, 3) float32`` or None the corners'
        coordinates for a varying Cd, ``tri_corners[o] (t_o, 3) int64``."""
        tri_material = np.concatenate([np.take(np.asarray(fm, np.int32), tf) for fm, tf in
                                       zip(face_materials, tri_faces)]) if len(face_materials) else \
            np.zeros(0, np.int32)
        used = np.unique(tri_material).tolist()
        if not any(0 <= m < len(entries) and entries[m].cd.varying for m in used):
            return cls(entries, tri_material)
        parts = []
        for k, tf in enumerate(tri_faces):
            cc = None if corner_coords is None else corner_coords[k]
            if cc is None:
                parts.append(np.zeros((len(tf), 3, 3), np.float32))
            else:
                parts.append(np.take(np.asarray(cc, np.float32).reshape(-1, 3), tri_corners[k], axis=0))
        return cls(entries, tri_material, np.concatenate(parts) if parts else np.zeros((0, 3, 3), np.float32))

    @classmethod
    def single(cls, material: Material, n_triangles: int) -> "MaterialTable":
        return cls([MaterialEntry(material)], np.zeros(n_triangles, np.int32))

    # ------------------------------------------------------------------ queries
    @property
    def used(self) -> list:
        """The entries that some triangle uses (sorted indices)."""
        if not len(self.tri_material):
            return []
        return np.flatnonzero(np.bincount(self.tri_material, minlength=len(self.entries))).tolist()

    @property
    def varying(self) -> bool:
        """Some triangle has an image or attribute Cd."""
        return any(self.entries[m].cd.varying for m in self.used)

    @property
    def uniform(self) -> Material | None:
        """The one material every triangle uses with a constant Cd (today's
        single-material shade, with its fast paths), else None."""
        used = self.used or [0]
        if len(used) == 1 and not self.entries[used[0]].cd.varying:
            return self.entries[used[0]].material
        return None

    def needs_viewer(self) -> bool:
        return any(self.entries[m].material.ks > 0 for m in (self.used or [0]))

    def envelope(self) -> Material:
        """The material Auto's error estimate uses for the whole table: the
        largest Ka, Kd, Ks, n and Cs (per channel) over the used entries, and
        Cd white. Cd multiplies every method's lighting alike, so the
        estimate compares the lighting factors (Cd = 1); with every Cd <= 1
        that bounds the error of the colour."""
        ms = [self.entries[m].material for m in (self.used or [0])]
        first = ms[0]
        return Material(ka=max(m.ka for m in ms), kd=max(m.kd for m in ms), ks=max(m.ks for m in ms),
                        shininess=max(m.shininess for m in ms), base_color=(1.0, 1.0, 1.0),
                        specular_color=tuple(np.max([m.specular_color for m in ms], axis=0)),
                        ambient_color=first.ambient_color, specular_model=first.specular_model).validate()

    def groups(self, tri: np.ndarray):
        """``[(entry, indices into tri)]``: the samples (or triangles) ``tri
        (k,) int64`` grouped by their material (one group: ``slice(None)``)."""
        if len(self.entries) == 1:
            return [(0, slice(None))]
        return self.groups_of(np.take(self.tri_material, tri))

    def groups_of(self, mat: np.ndarray):
        """:meth:`groups` for given entries ``mat (k,) int``."""
        if len(self.entries) == 1:
            return [(0, slice(None))]
        if not len(mat):
            return []
        lo, hi = int(mat.min()), int(mat.max())
        if lo == hi:
            return [(lo, slice(None))]
        order = np.argsort(mat, kind="stable")
        bounds = np.searchsorted(mat[order], np.arange(lo, hi + 2))
        return [(m, order[bounds[m - lo]:bounds[m - lo + 1]]) for m in range(lo, hi + 1)
                if bounds[m - lo + 1] > bounds[m - lo]]

    # ------------------------------------------------------------------ Cd
    @property
    def cd_key(self) -> tuple:
        """What the Cd of every sample depends on besides the sample itself:
        the entry of each triangle, the constant colours, the Cd sources
        (by identity: a reader that finds an image unchanged hands over the
        same :class:`CdSource`) and the corners' coordinates; made once per
        table. Two tables with equal keys give every sample the same Cd
        (what a relight's Cd cache relies on)."""
        key = self.__dict__.get("_cd_key")
        if key is None:
            entries = tuple((m, e.cd) if e.cd.varying else (m, tuple(e.material.base_color))
                            for m, e in enumerate(self.entries))
            coord = None if self.tri_coord is None else hash(self.tri_coord.tobytes())
            key = self.__dict__["_cd_key"] = (entries, hash(self.tri_material.tobytes()), coord)
        return key

    def cd_at(self, tri: np.ndarray, bc: np.ndarray | None, coord: np.ndarray | None = None) -> np.ndarray:
        """``(3, k) float32``: Cd at samples of the global triangles ``tri
        (k,) int64`` with corner weights ``bc (3, k)``, or their Cd
        coordinates already interpolated, ``coord (3, k)`` (neither: the
        corners' mean)."""
        k = len(tri)
        cd = np.empty((3, k), np.float32)
        for m, sel in self.groups(tri):
            entry = self.entries[m]
            if not entry.cd.varying:
                cd[:, sel] = np.asarray(entry.material.base_color, np.float32)[:, None]
                continue
            if coord is not None:
                cd[:, sel] = self._decode(entry.cd, coord if isinstance(sel, slice) else coord[:, sel])
                continue
            t = tri[sel]
            corner = np.take(self.tri_coord, t, axis=0)                   # (n, 3, 3) corner, channel
            if bc is None:
                coord = corner.mean(axis=1).T
            else:
                w = bc[:, sel] if not isinstance(sel, slice) else bc
                coord = np.einsum("vn,nvc->cn", np.asarray(w, np.float32), corner)
            cd[:, sel] = self._decode(entry.cd, coord)
        return cd

    def cd_at_corners(self, corner_tri: np.ndarray, corner_slot: np.ndarray) -> np.ndarray:
        """``(3, k) float32``: Cd at triangle corners: ``corner_tri (k,)`` the
        global triangle, ``corner_slot (k,)`` which of its corners (0..2)."""
        k = len(corner_tri)
        bc = np.zeros((3, k), np.float32)
        bc[np.asarray(corner_slot), np.arange(k)] = 1.0
        return self.cd_at(np.asarray(corner_tri, np.int64), bc)

    @staticmethod
    def _decode(src: CdSource, coord: np.ndarray) -> np.ndarray:
        if src.kind == "ATTRIBUTE":
            return np.maximum(coord, np.float32(0.0))
        if src.extension in ("REPEAT", "EXTEND"):
            return sample_padded(src.padded(), coord[0], coord[1], src.extension)
        return sample_bilinear(src.pixels, coord[0], coord[1], src.extension)


def _wrap(i: np.ndarray, n: int, extension: str):
    """Texel indices ``i`` wrapped into ``[0, n)``; for CLIP also the mask
    of those inside."""
    if extension == "REPEAT":
        return np.mod(i, n), None
    if extension == "MIRROR":
        p = np.mod(i, 2 * n)
        return np.where(p >= n, 2 * n - 1 - p, p), None
    inside = (i >= 0) & (i < n) if extension == "CLIP" else None
    return np.clip(i, 0, n - 1), inside


def sample_bilinear(pixels: np.ndarray, u: np.ndarray, v: np.ndarray, extension: str = "REPEAT") -> np.ndarray:
    """Bilinear samples ``(3, k) float32`` of ``pixels (h, w, 3) float32``
    (row 0 at the bottom) at ``u, v (k,)``: texel ``(i, j)`` has its centre
    at ``((i + 0.5)/w, (j + 0.5)/h)``, as in Blender's Image Texture node
    (Linear). Outside [0, 1] by ``extension``; CLIP gives black outside.
    Non-finite coordinates give black."""
    h, w = pixels.shape[:2]
    with np.errstate(invalid="ignore", over="ignore"):
        x = np.asarray(u, np.float64) * w - 0.5
        y = np.asarray(v, np.float64) * h - 0.5
        bad = ~(np.isfinite(x) & np.isfinite(y) & (np.abs(x) < 1e12) & (np.abs(y) < 1e12))
        if bad.any():
            x = np.where(bad, 0.0, x)
            y = np.where(bad, 0.0, y)
        x0 = np.floor(x)
        y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)
    fy = (y - y0).astype(np.float32)
    x0 = x0.astype(np.int64)
    y0 = y0.astype(np.int64)
    flat = pixels.reshape(-1, 3)
    out = np.zeros((len(fx), 3), np.float32)
    for dy, wy in ((0, 1.0 - fy), (1, fy)):
        yy, yin = _wrap(y0 + dy, h, extension)
        for dx, wx in ((0, 1.0 - fx), (1, fx)):
            xx, xin = _wrap(x0 + dx, w, extension)
            weight = wx * wy
            if yin is not None:
                weight = weight * (yin & xin)
            out += np.take(flat, yy * w + xx, axis=0) * weight[:, None]
    if bad.any():
        out[bad] = 0.0
    return np.ascontiguousarray(out.T)


_RGBA = np.dtype("V16")


def sample_padded(padded: np.ndarray, u: np.ndarray, v: np.ndarray, extension: str) -> np.ndarray:
    """:func:`sample_bilinear` for REPEAT and EXTEND, fast: ``padded``
    from :meth:`CdSource.padded`; ``u, v (k,) float32``. The UVs are first
    brought into [0, 1) (REPEAT: their fractional part) or [0, 1] (EXTEND:
    clamped), so the four texels are always inside the padded image and
    are gathered as 16-byte items, with no wrap per texel. Returns
    ``(3, k) float32``; non-finite UVs give black."""
    hp, wp = padded.shape[:2]
    h, w = hp - 2, wp - 2
    with np.errstate(invalid="ignore", over="ignore"):
        u = np.asarray(u, np.float32)
        v = np.asarray(v, np.float32)
        if extension == "REPEAT":
            u = u - np.floor(u)
            v = v - np.floor(v)
        # (NaN and Inf end up outside [0, 1]: clipped, then blacked out below.)
        x = np.clip(u, 0.0, 1.0) * np.float32(w) + np.float32(0.5)    # padded texel coordinates
        y = np.clip(v, 0.0, 1.0) * np.float32(h) + np.float32(0.5)
        bad = ~(np.isfinite(u) & np.isfinite(v))
        if bad.any():
            x[bad] = 1.0
            y[bad] = 1.0
    x0 = x.astype(np.int32)                                            # x >= 0.5: truncation is floor
    y0 = y.astype(np.int32)
    np.minimum(x0, wp - 2, out=x0)
    np.minimum(y0, hp - 2, out=y0)
    fx = x - x0
    fy = y - y0
    items = padded.reshape(-1).view(_RGBA)
    at = y0 * np.int32(wp)
    at += x0
    # The four weights (k,), then the four RGBA texels (k, 4) summed with them.
    gx = np.float32(1.0) - fx
    w11 = fx * fy
    w10 = fx - w11                      # fx (1 - fy)
    w01 = fy - w11                      # (1 - fx) fy
    w00 = gx - w01                      # (1 - fx)(1 - fy)
    p00 = np.take(items, at).view(np.float32).reshape(-1, 4)
    p00 *= w00[:, None]
    p = np.take(items, at + 1).view(np.float32).reshape(-1, 4)
    p *= w10[:, None]
    p00 += p
    at += np.int32(wp)
    p = np.take(items, at).view(np.float32).reshape(-1, 4)
    p *= w01[:, None]
    p00 += p
    p = np.take(items, at + 1).view(np.float32).reshape(-1, 4)
    p *= w11[:, None]
    p00 += p
    if bad.any():
        p00[bad] = 0.0
    return np.ascontiguousarray(p00[:, :3].T)


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    """The standard sRGB transfer function inverted (IEC 61966-2-1), as
    Blender's colour management decodes "sRGB" images and byte colours."""
    c = np.asarray(c, np.float32)
    return np.where(c <= np.float32(0.04045), c / np.float32(12.92),
                    np.power(np.maximum(c + np.float32(0.055), 0) / np.float32(1.055), np.float32(2.4))).astype(np.float32)


def validate_kr(kr) -> float:
    if not (isinstance(kr, (int, float, np.floating)) and math.isfinite(kr) and 0.0 <= kr <= 1.0):
        raise ShadingError(f"Kr must lie in [0, 1], got {kr!r}")
    return float(kr)
