"""Materials (spec 10), the Blender side: each object's material slots and
faces, each material's Shading Lab settings, and its Cd source (the
Principled BSDF's Base Color, its Image Texture node with its UV map, or a
colour attribute) read into a ``lib_shading.materials.MaterialTable``.

Entry 0 of a table is always the scene's settings: faces with no material,
an empty slot, or a material with Use Scene Settings on (the default) use
it, so that a file made before materials existed shades as it did.

Bad input never stops the shade: a missing or unreadable image, a node tree
without a Principled BSDF, a Base Color linked to something else than an
Image Texture, a UV map or attribute that does not exist, each falls back to
the material's colour (:func:`material_colour`) with a warning; a material
index beyond the slots takes the last slot, as Blender's renderers do.
"""

from __future__ import annotations

import os

import numpy as np

import bpy

from ..lib_shading.lighting import Material, ShadingError
from ..lib_shading.materials import CdSource, MaterialEntry, MaterialTable, srgb_to_linear
from . import blender_io

#: Colour spaces whose values are already linear (or data), as Blender names them.
LINEAR_SPACES = ("Non-Color", "Linear Rec.709", "Linear", "Linear CIE-XYZ E", "Raw", "Generic Data",
                 "scene_linear")


def settings_of(mat):
    """The material's ``shading_lab`` settings, or None (no material, or the
    add-on's properties not registered on it)."""
    return getattr(mat, "shading_lab", None) if mat is not None else None


def uses_own_settings(mat) -> bool:
    s = settings_of(mat)
    return s is not None and not s.use_scene_settings


def object_uses_materials(obj) -> bool:
    """Some slot of ``obj`` holds a material with its own settings."""
    return any(uses_own_settings(slot.material) for slot in obj.material_slots)


def principled(mat):
    """The Principled BSDF of ``mat``'s node tree: the one linked to the
    active Material Output's Surface, else the first one; None if none."""
    if mat is None or (bpy.app.version < (5, 0, 0) and not mat.use_nodes):   # 5.0+: always nodes
        return None
    tree = mat.node_tree
    if tree is None:
        return None
    for node in tree.nodes:
        if node.type == "OUTPUT_MATERIAL" and node.is_active_output:
            surface = node.inputs.get("Surface")
            if surface is not None and surface.is_linked and surface.links[0].from_node.type == "BSDF_PRINCIPLED":
                return surface.links[0].from_node
    return next((n for n in tree.nodes if n.type == "BSDF_PRINCIPLED"), None)


def material_colour(mat) -> tuple:
    """Cd of Base Color From MATERIAL: the Principled BSDF's Base Color where
    nothing is linked to it, else the viewport display colour."""
    node = principled(mat)
    if node is not None:
        socket = node.inputs.get("Base Color")
        if socket is not None and not socket.is_linked:
            return tuple(float(c) for c in socket.default_value[:3])
    return tuple(float(c) for c in mat.diffuse_color[:3])


def fallback_colour(mat) -> tuple:
    """The material's colour, where an image or attribute fails: the
    Principled BSDF's Base Color value (linked or not), else the viewport
    display colour."""
    node = principled(mat)
    if node is not None and node.inputs.get("Base Color") is not None:
        return tuple(float(c) for c in node.inputs["Base Color"].default_value[:3])
    return tuple(float(c) for c in mat.diffuse_color[:3])


def image_node(mat, warnings: list):
    """The Image Texture node linked to the Principled BSDF's Base Color, or
    None with a warning."""
    node = principled(mat)
    if node is None:
        warnings.append(f"material '{mat.name}' has no Principled BSDF: its base colour is its viewport colour")
        return None
    socket = node.inputs.get("Base Color")
    if socket is None or not socket.is_linked:
        warnings.append(f"material '{mat.name}': nothing is linked to the Base Color, so there is no image: "
                        "its Base Color value is used")
        return None
    src = socket.links[0].from_node
    if src.type != "TEX_IMAGE":
        warnings.append(f"material '{mat.name}': the Base Color comes from a '{src.bl_label}' node, not an Image "
                        "Texture: its Base Color value is used")
        return None
    return src


def node_uv_map(node, warnings: list, mat) -> str:
    """The UV map name an Image Texture node uses ('' for the active render one)."""
    vector = node.inputs.get("Vector")
    if vector is None or not vector.is_linked:
        return ""
    src = vector.links[0].from_node
    if src.type == "UVMAP":
        return src.uv_map
    if src.type == "TEX_COORD" and vector.links[0].from_socket.name == "UV":
        return ""
    warnings.append(f"material '{mat.name}': the image's Vector input comes from a '{src.bl_label}' node, which "
                    "Shading Lab does not evaluate: the active render UV map is used")
    return ""


#: Images read before: ``{(name, library, extension): (raw pixels, CdSource)}``; a read that finds the same
#: raw pixels hands over the same CdSource (so a relight's Cd cache holds). A few entries, small images only.
_SOURCES = {}
_SOURCE_ENTRIES = 4
_SOURCE_PIXELS = 4096 * 4096
#: The one attribute source (what an attribute Cd depends on is the table's per-corner colours).
_ATTRIBUTE = CdSource("ATTRIBUTE")
#: The sRGB decoding of the 256 byte values.
_SRGB_LUT = srgb_to_linear(np.arange(256, dtype=np.float32) / np.float32(255.0))


def image_source(img, extension: str, warnings: list, label: str, cache: dict):
    """The :class:`CdSource` of ``img`` sampled with ``extension``, or None
    with a warning (:func:`image_pixels`); the same object as last time
    when the image's pixels have not changed."""
    if img is None:
        return image_pixels(img, warnings, label, cache)
    key = (img.name, getattr(img.library, "filepath", None), extension)
    w, h = (int(v) for v in img.size)
    channels = int(img.channels)
    old = _SOURCES.get(key)
    if old is not None and w * h * channels == old[0].size:
        raw = np.empty(w * h * channels, np.float32)
        img.pixels.foreach_get(raw)
        if np.array_equal(raw, old[0]) and old[2] == (img.colorspace_settings.name, img.is_float):
            return old[1]
    px = image_pixels(img, warnings, label, cache)
    if px is None:
        return None
    source = CdSource("IMAGE", px, extension)
    if w * h <= _SOURCE_PIXELS:
        raw = np.empty(w * h * channels, np.float32)
        img.pixels.foreach_get(raw)
        _SOURCES[key] = (raw, source, (img.colorspace_settings.name, img.is_float))
        while len(_SOURCES) > _SOURCE_ENTRIES:
            _SOURCES.pop(next(iter(_SOURCES)))
    return source


def image_pixels(img, warnings: list, label: str, cache: dict):
    """``(h, w, 3) float32`` linear RGB of ``img`` (row 0 at the bottom), or
    None with a warning. Float images are linear in Blender already; byte
    images are converted from their colour space (sRGB by the standard
    formula, linear and Non-Color as they are, others through OpenImageIO
    with Blender's OCIO configuration)."""
    if img is None:
        warnings.append(f"{label}: the Image Texture node has no image: its Base Color value is used")
        return None
    key = (img.name, getattr(img.library, "filepath", None))
    if key in cache:
        return cache[key]
    w, h = (int(v) for v in img.size)
    channels = int(img.channels)
    if w * h == 0 or channels == 0:
        if img.packed_file is not None:
            why = "is packed but could not be read"
        elif img.source == "FILE" and not os.path.exists(bpy.path.abspath(img.filepath, library=img.library)):
            why = f"is missing (no file at '{img.filepath}')"
        else:
            why = "has no pixels (zero size)"
        warnings.append(f"{label}: image '{img.name}' {why}: its Base Color value is used")
        cache[key] = None
        return None
    buf = np.empty(w * h * channels, np.float32)
    img.pixels.foreach_get(buf)
    px = buf.reshape(h, w, channels)
    rgb = np.repeat(px[:, :, :1], 3, axis=2) if channels < 3 else px[:, :, :3]
    rgb = np.ascontiguousarray(rgb)
    space = img.colorspace_settings.name
    if not img.is_float and not getattr(img.colorspace_settings, "is_data", False) and space not in LINEAR_SPACES:
        if space == "sRGB":
            # Byte images hold k / 255 exactly: the decoding of each of the 256 values, looked up.
            rgb = np.take(_SRGB_LUT, np.clip(np.rint(rgb * np.float32(255.0)), 0, 255).astype(np.uint8))
        else:
            rgb = _ocio_to_linear(rgb, space, warnings, label)
    cache[key] = rgb
    return rgb


def _ocio_to_linear(rgb: np.ndarray, space: str, warnings: list, label: str) -> np.ndarray:
    """``rgb`` from colour space ``space`` to Blender's scene linear, with
    OpenImageIO and Blender's OCIO configuration; sRGB with a warning if
    that fails."""
    try:
        import OpenImageIO as oiio

        config = os.path.join(bpy.utils.resource_path("LOCAL"), "datafiles", "colormanagement", "config.ocio")
        if not os.path.exists(config):
            config = os.environ.get("OCIO", "")
        h, w = rgb.shape[:2]
        buf = oiio.ImageBuf(oiio.ImageSpec(w, h, 3, oiio.FLOAT))
        buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, 3), rgb)
        out = oiio.ImageBufAlgo.colorconvert(buf, space, "scene_linear", colorconfig=config)
        if out.has_error:
            raise RuntimeError(out.geterror())
        return np.ascontiguousarray(out.get_pixels(oiio.FLOAT).reshape(h, w, 3), dtype=np.float32)
    except Exception as exc:  # noqa: BLE001 (any failure: a warning, and the sRGB formula)
        warnings.append(f"{label}: colour space '{space}' could not be converted ({exc}): decoded as sRGB")
        return srgb_to_linear(rgb)


def corner_uv(me, name: str):
    """``(c, 2) float32`` the UV map ``name`` ('' the active render one), or None."""
    layer = blender_io.active_render_uv(me) if not name else me.uv_layers.get(name)
    if layer is None:
        return None
    uv = np.empty(len(me.loops) * 2, np.float32)
    if len(me.loops):
        layer.uv.foreach_get("vector", uv)
    return uv.reshape(-1, 2)


def corner_colours(me, name: str):
    """``(c, 3) float32`` the linear colour attribute ``name`` per corner
    (a point attribute gathered to the corners; byte colours decoded from
    sRGB, as Blender's ``color``), or None."""
    attr = me.color_attributes.get(name) if hasattr(me, "color_attributes") else None
    if attr is None:
        attr = me.attributes.get(name)
        if attr is None or attr.data_type not in ("FLOAT_COLOR", "BYTE_COLOR"):
            return None
    n = len(attr.data)
    rgba = np.empty(n * 4, np.float32)
    if n:
        attr.data.foreach_get("color", rgba)
    rgb = rgba.reshape(-1, 4)[:, :3]
    if attr.domain == "POINT":
        cv = np.empty(len(me.loops), np.int32)
        me.loops.foreach_get("vertex_index", cv)
        return np.ascontiguousarray(np.take(rgb, cv, axis=0))
    if attr.domain == "CORNER" and n == len(me.loops):
        return np.ascontiguousarray(rgb)
    return None


def _own_material(mat, scene_material: Material, colour) -> Material:
    s = settings_of(mat)
    m = Material(ka=float(s.ka), kd=float(s.kd), ks=float(s.ks), shininess=float(s.shininess),
                 base_color=tuple(float(c) for c in colour), specular_color=tuple(s.specular_color),
                 ambient_color=scene_material.ambient_color, specular_model=scene_material.specular_model,
                 kr=float(s.kr))
    try:
        return m.validate()
    except ShadingError as exc:
        raise ShadingError(f"material '{mat.name}': {exc}") from None


class TableReader:
    """Builds one shade's :class:`MaterialTable` object by object
    (:meth:`add` inside each object's ``EvaluatedMesh`` block, then
    :meth:`table`)."""

    def __init__(self, scene_material: Material, warnings: list):
        self.scene_material = scene_material.validate()
        self.warnings = warnings
        self.entries = [MaterialEntry(self.scene_material, name="(scene)")]
        self._const = {}           # material name -> entry of its constant Cd (own or fallback)
        self._images = {}          # material name -> (entry, uv map name) of its image Cd
        self._attrs = {}           # material name -> (entry, attribute name)
        self._pixels = {}
        self.face_materials, self.tri_faces, self.tri_corners, self.corner_coords = [], [], [], []
        self.varying = False
        self._warned = set()

    def _warn(self, message: str) -> None:
        if message not in self._warned:
            self._warned.add(message)
            self.warnings.append(message)

    def _constant(self, mat, colour=None) -> int:
        key = (mat.name, None if colour is None else tuple(colour))
        if key not in self._const:
            s = settings_of(mat)
            if colour is None:
                colour = material_colour(mat) if s.base_color_from == "MATERIAL" else tuple(s.base_color)
            self.entries.append(MaterialEntry(_own_material(mat, self.scene_material, colour), name=mat.name))
            self._const[key] = len(self.entries) - 1
        return self._const[key]

    def _entry(self, mat):
        """``(entry, kind, source name)`` for a material (kind None: constant)."""
        if not uses_own_settings(mat):
            return 0, None, None
        s = settings_of(mat)
        if s.base_color_from == "IMAGE":
            if mat.name not in self._images:
                w = []
                node = image_node(mat, w)
                source = None if node is None else image_source(node.image, node.extension, w,
                                                                f"material '{mat.name}'", self._pixels)
                for msg in w:
                    self._warn(msg)
                if source is None:
                    self._images[mat.name] = None
                else:
                    uv_name = node_uv_map(node, w, mat)
                    for msg in w:
                        self._warn(msg)
                    entry = MaterialEntry(_own_material(mat, self.scene_material, fallback_colour(mat)),
                                          source, mat.name)
                    self.entries.append(entry)
                    self._images[mat.name] = (len(self.entries) - 1, uv_name)
            got = self._images[mat.name]
            if got is None:
                return self._constant(mat, fallback_colour(mat)), None, None
            return got[0], "IMAGE", got[1]
        if s.base_color_from == "ATTRIBUTE":
            if mat.name not in self._attrs:
                entry = MaterialEntry(_own_material(mat, self.scene_material, fallback_colour(mat)),
                                      _ATTRIBUTE, mat.name)
                self.entries.append(entry)
                self._attrs[mat.name] = (len(self.entries) - 1, s.attribute_name)
            return self._attrs[mat.name][0], "ATTRIBUTE", self._attrs[mat.name][1]
        return self._constant(mat), None, None

    def add(self, obj, me, mesh) -> None:
        """Object ``obj`` with its evaluated ``me`` and its ``geometry.Mesh``
        ``mesh`` (triangulated): the entry of each face and the corners'
        coordinates for a varying Cd."""
        n_f = len(me.polygons)
        index = np.zeros(n_f, np.int32)
        if n_f:
            me.polygons.foreach_get("material_index", index)
        slots = [slot.material for slot in obj.material_slots]
        face_entry = np.zeros(n_f, np.int32)
        coords = None
        if slots and n_f:
            if index.max(initial=0) >= len(slots) or index.min(initial=0) < 0:
                self._warn(f"object '{obj.name}': faces have a material index beyond its {len(slots)} material "
                           "slots: they take the last slot, as Blender's renderers do")
                index = np.clip(index, 0, len(slots) - 1)
            for k in np.unique(index).tolist():
                mat = slots[k]
                if mat is None:
                    continue                                     # an empty slot: the scene settings
                faces = index == k
                entry, kind, source = self._entry(mat)
                if kind is not None:
                    values = corner_uv(me, source) if kind == "IMAGE" else corner_colours(me, source)
                    if values is None:
                        what = f"UV map '{source}'" if kind == "IMAGE" and source else \
                            "UV map" if kind == "IMAGE" else f"colour attribute '{source}'"
                        self._warn(f"object '{obj.name}' has no {what} for material '{mat.name}': "
                                   "its Base Color value is used")
                        entry = self._constant(mat, fallback_colour(mat))
                    else:
                        if coords is None:
                            coords = np.zeros((mesh.n_corners, 3), np.float32)
                        corners = np.flatnonzero(np.repeat(faces, mesh.face_sizes))
                        coords[corners, :values.shape[1]] = values[corners]
                        self.varying = True
                face_entry[faces] = entry
        self.face_materials.append(face_entry)
        self.tri_faces.append(mesh.tri_faces)
        self.tri_corners.append(mesh.tri_corners)
        self.corner_coords.append(coords)

    def table(self) -> MaterialTable:
        return MaterialTable.build(self.entries, self.face_materials, self.tri_faces,
                                   self.corner_coords if self.varying else None, self.tri_corners)


def reference_source(mat, scene_material: Material, warnings: list, cache: dict):
    """What the comparison's node-tree reference builds for a slot's
    material, resolved as a shade resolves it: ``(Material, kind, detail)``
    with ``kind`` None (constant Cd), ``"IMAGE"`` (``detail`` the Image
    Texture node) or ``"ATTRIBUTE"`` (``detail`` the attribute name)."""
    if not uses_own_settings(mat):
        return scene_material, None, None
    s = settings_of(mat)
    if s.base_color_from == "IMAGE":
        node = image_node(mat, warnings)
        if node is not None and image_pixels(node.image, warnings, f"material '{mat.name}'", cache) is not None:
            return _own_material(mat, scene_material, fallback_colour(mat)), "IMAGE", node
        return _own_material(mat, scene_material, fallback_colour(mat)), None, None
    if s.base_color_from == "ATTRIBUTE":
        return _own_material(mat, scene_material, fallback_colour(mat)), "ATTRIBUTE", s.attribute_name
    colour = material_colour(mat) if s.base_color_from == "MATERIAL" else tuple(s.base_color)
    return _own_material(mat, scene_material, colour), None, None


def read_table(items, scene_material: Material, warnings: list) -> MaterialTable:
    """The table for ``items``, ``(obj, evaluated me, geometry.Mesh)`` each."""
    reader = TableReader(scene_material, warnings)
    for obj, me, mesh in items:
        reader.add(obj, me, mesh)
    return reader.table()
