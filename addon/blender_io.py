"""Blender data in and out, in bulk (``foreach_get`` / ``foreach_set``).

Reading: the evaluated mesh (modifiers applied) of an object, its lights and
the viewer, as lib_shading structures. Writing: the ``ShadingLab`` corner
attribute, following spec 7 (never overwrite data the add-on did not create).
"""

from __future__ import annotations

import contextlib

import numpy as np

import bpy

from ..lib_shading.geometry import Mesh
from ..lib_shading.lighting import Light, ShadingError, Viewer, physical_light_color
from ..lib_shading.shadows import Shadows

#: Custom property (on a mesh, image or object) that lists what Shading Lab created.
OWNED_KEY = "shading_lab_owned"


# --------------------------------------------------------------------------- reading

def _get(collection, attr: str, count: int, width: int, dtype) -> np.ndarray:
    """``foreach_get`` of ``attr`` into a new ``(count, width)`` (or, for
    ``width`` 1, ``(count,)``) array of ``dtype``."""
    buf = np.empty(count * width, dtype=dtype)
    if count:
        collection.foreach_get(attr, buf)
    return buf.reshape(count, width) if width > 1 else buf


def _get_index(collection, item_type, attr: str, count: int, width: int = 1) -> np.ndarray:
    """``foreach_get`` of the integer property ``attr`` of ``item_type`` (a
    ``bpy.types`` struct, e.g. ``MeshLoopTriangle``): ``(count, width)`` (or
    ``(count,)``) ``int32``.

    ``foreach_get`` copies a stored array in one pass only when the buffer's
    item type is the property's own, signedness included; else it reads item
    by item. Blender declares index properties such as
    ``MeshLoopTriangle.loops`` and ``MeshPolygon.loop_start`` unsigned, so
    they are read into ``uint32`` and viewed as ``int32`` (Blender's indices
    are C ints: the values are unchanged). On 7,991,928 triangles (Blender
    5.3) ``loops`` takes 0.016 s against 0.89 s into ``int32``; on
    3,998,792 faces ``loop_start`` 0.002 s against 0.16 s.
    """
    unsigned = item_type.bl_rna.properties[attr].subtype == "UNSIGNED"
    buf = _get(collection, attr, count, width, np.uint32 if unsigned else np.int32)
    return buf.view(np.int32)


def matrix_to_numpy(matrix) -> np.ndarray:
    """``mathutils.Matrix`` -> ``(4, 4) float64``."""
    return np.array([list(row) for row in matrix], dtype=np.float64)


def _attribute(me, name, domain_len, width, dtype, prop):
    """Bulk-read a built-in attribute (fast path), or None if it is absent."""
    attr = me.attributes.get(name)
    if attr is None or len(attr.data) != domain_len:
        return None
    return _get(attr.data, prop, domain_len, width, dtype)


def _positions(me, n_v: int) -> np.ndarray:
    """``(v, 3) float32`` vertex positions: the ``position`` attribute (one
    copy), else ``vertices.co`` (read vertex by vertex)."""
    positions = _attribute(me, "position", n_v, 3, np.float32, "vector")
    return positions if positions is not None else _get(me.vertices, "co", n_v, 3, np.float32)


def _corner_verts(me, n_c: int) -> np.ndarray:
    """``(c,) int32`` vertex of each corner: the ``.corner_vert`` attribute
    (one copy), else ``loops.vertex_index``."""
    corner_verts = _attribute(me, ".corner_vert", n_c, 1, np.int32, "value")
    return corner_verts if corner_verts is not None else _get(me.loops, "vertex_index", n_c, 1, np.int32)


def _faces(me, n_f: int, n_c: int):
    """``(face_starts (f,) int32, face_sizes (f,) int32)`` of ``me``: the
    sizes are the differences of the starts (the last face ends at corner
    ``n_c``), which costs less than reading ``loop_total``."""
    face_starts = _get_index(me.polygons, bpy.types.MeshPolygon, "loop_start", n_f)
    face_sizes = np.empty(n_f, np.int32)
    if n_f:
        np.subtract(face_starts[1:], face_starts[:-1], out=face_sizes[:-1])
        face_sizes[-1] = n_c - face_starts[-1]
    return face_starts, face_sizes


def mesh_from_blender(me, matrix_world=None, need_uv: bool = False, need_triangles: bool = True,
                      lazy_faces: bool = False, read_uv: bool = True, read_edges: bool = False) -> Mesh:
    """Read a ``bpy.types.Mesh`` (already evaluated) into a :class:`Mesh`.

    Positions stay in object space; ``matrix_world (4, 4) float64`` goes with
    them. Blender's own normals are read in the domain Blender keeps them
    (``Mesh.normals_domain``): per vertex for smooth meshes, else per corner.
    Blender computes them on first use, inside that read: on 3,995,966
    vertices (Blender 5.3) the first read of ``vertex_normals`` takes 0.36 s,
    a second 0.01 s (``vertices.normal``, the same values, 0.2 s: item by
    item). The triangulation (``loop_triangles``) is read only if
    ``need_triangles``. With ``lazy_faces`` the faces (``polygons.loop_start``
    and the sizes from it, about 20 ms per 4M faces) are read on first use
    only: ``me`` must then stay valid
    while the :class:`Mesh` is used (see :class:`EvaluatedMesh`). Without
    ``read_uv`` (and ``need_uv``) the UV map is not read (``Mesh.uv`` is
    None): a render that does not choose by Auto needs none, and on a dense
    mesh it is the largest per-corner array (``(c, 2) float64``). With
    ``read_edges`` Blender's corner edges are read too (``Mesh.corner_edges``,
    and ``Mesh.edge_count``): the render's closed-surface test then sorts
    nothing.
    """
    n_v, n_c, n_f = len(me.vertices), len(me.loops), len(me.polygons)
    positions = _positions(me, n_v)
    corner_verts = _corner_verts(me, n_c)
    if lazy_faces:
        face_starts = face_sizes = None
    else:
        face_starts, face_sizes = _faces(me, n_f, n_c)
    tri_corners = tri_faces = None
    if need_triangles:
        me.calc_loop_triangles()
        n_t = len(me.loop_triangles)
        tri_corners = _get_index(me.loop_triangles, bpy.types.MeshLoopTriangle, "loops", n_t, 3)
        # The face of each triangle: Blender's own array (``loop_triangle_polygons``,
        # a plain copy) is ~80x faster to read than ``loop_triangles.polygon_index``.
        tri_polys = getattr(me, "loop_triangle_polygons", None)
        if tri_polys is not None and len(tri_polys) == n_t:
            tri_faces = _get(tri_polys, "value", n_t, 1, np.int32)
        else:
            tri_faces = _get(me.loop_triangles, "polygon_index", n_t, 1, np.int32)
    corner_normals = vertex_normals = None
    if getattr(me, "normals_domain", "CORNER") == "POINT":
        vertex_normals = _get(me.vertex_normals, "vector", n_v, 3, np.float32)
    else:
        corner_normals = _get(me.corner_normals, "vector", n_c, 3, np.float32)
    corner_edges = None
    if read_edges:
        corner_edges = _attribute(me, ".corner_edge", n_c, 1, np.int32, "value")
    uv = None
    layer = active_render_uv(me) if (read_uv or need_uv) else None
    if layer is not None:
        uv = _get(layer.uv, "vector", n_c, 2, np.float32)
    elif need_uv:
        raise ShadingError(
            f"mesh '{me.name}' has no UV map: add one (UV > Smart UV Project, or UV > Unwrap) and shade again"
        )
    return Mesh(
        positions, corner_verts, face_starts, face_sizes, tri_corners, tri_faces,
        corner_normals=corner_normals, uv=uv,
        matrix_world=np.eye(4) if matrix_world is None else matrix_to_numpy(matrix_world),
        vertex_normals=vertex_normals, defer_triangles=not need_triangles,
        faces_loader=(lambda: _faces(me, n_f, n_c)) if lazy_faces else None, face_count=n_f,
        corner_edges=corner_edges, edge_count=len(me.edges) if corner_edges is not None else None,
    )


def active_render_uv(me):
    for layer in me.uv_layers:
        if layer.active_render:
            return layer
    return me.uv_layers.active


class EvaluatedMesh:
    """Context manager: the evaluated (modifier-applied) mesh of ``obj``.

    ``with EvaluatedMesh(obj, depsgraph) as (mesh, me_eval): ...``: read from
    a temporary ``to_mesh`` copy of the evaluated mesh (``me_eval``), freed
    on exit (see :func:`evaluated_copy`). With ``lazy_faces`` the faces are
    read on first use, which must come before the exit (after it they
    raise).
    """

    def __init__(self, obj, depsgraph, need_uv=False, need_triangles=True, lazy_faces=False, read_uv=True,
                 read_edges=False):
        self.obj, self.depsgraph, self.read_uv, self.read_edges = obj, depsgraph, read_uv, read_edges
        self.need_uv, self.need_triangles, self.lazy_faces = need_uv, need_triangles, lazy_faces
        self.mesh = None

    def __enter__(self):
        self.obj_eval = self.obj.evaluated_get(self.depsgraph)
        self._copy = evaluated_copy(self.obj_eval)
        self.me_eval = self._copy.__enter__()
        try:
            self.mesh = mesh_from_blender(self.me_eval, self.obj_eval.matrix_world, self.need_uv,
                                          self.need_triangles, self.lazy_faces, self.read_uv, self.read_edges)
        except BaseException:
            self.__exit__()
            raise
        return self.mesh, self.me_eval

    def __exit__(self, *exc):
        if self.mesh is not None and self.mesh.faces_loader is not None:
            self.mesh.faces_loader = _faces_after_exit    # the Blender mesh may be gone
        self._copy.__exit__(None, None, None)
        return False


#: The ``to_mesh`` copies in use: ``{evaluated object's pointer: [mesh, readers]}``.
_COPIES = {}


@contextlib.contextmanager
def evaluated_copy(obj_eval):
    """Context manager: a temporary ``to_mesh`` copy of the evaluated mesh of
    the evaluated object ``obj_eval``, freed (``to_mesh_clear``) when the
    last block that uses it ends. An object has one such copy at a time:
    blocks on the same object nest (the inner one reads the outer one's
    copy), so that an inner block never frees what an outer one still reads.

    Why a copy: Blender's Python API gives a mesh its own copy of every
    array it reads that the mesh shares (as the depsgraph's evaluated mesh
    shares its positions, corners and edges with the file's): read from the
    depsgraph's mesh, those copies stay in Blender after the shade (about
    190 MB at 7,991,928 triangles); read from a copy, they go with it. The
    copy itself shares every array with the evaluated mesh, and its normals
    and triangulation too: the reads cost the same (at 7,991,928 triangles,
    Blender 5.3: 0.09 s against 0.08 s with the normals made, 0.34 s
    against 0.33 s when the read makes them).
    """
    key = obj_eval.as_pointer()
    held = _COPIES.get(key)
    if held is None:
        held = _COPIES[key] = [obj_eval.to_mesh(), 0]
    held[1] += 1
    try:
        yield held[0]
    finally:
        held[1] -= 1
        if held[1] == 0:
            del _COPIES[key]
            obj_eval.to_mesh_clear()


def _faces_after_exit():
    raise RuntimeError("the faces of an evaluated mesh were first used after its EvaluatedMesh block ended: "
                       "read them inside the block (or pass lazy_faces=False)")


def scene_lights(scene, depsgraph, units: str, which: str = "VISIBLE") -> list[Light]:
    """The lights of spec 2, in world space, as :class:`Light` records."""
    view_layer = depsgraph.view_layer
    lights = []
    for obj in scene.objects:
        if obj.type != "LIGHT" or not obj.visible_get(view_layer=view_layer):
            continue
        data = obj.data
        settings = getattr(data, "shading_lab", None)
        if which == "PICKED" and settings is not None and not settings.use:
            continue
        ob_eval = obj.evaluated_get(depsgraph)
        m = matrix_to_numpy(ob_eval.matrix_world)
        color = np.array(data.color[:], dtype=np.float64)
        if units == "PHYSICAL":
            il = physical_light_color(data.type, color, float(data.energy))
        else:
            intensity = float(settings.intensity) if settings is not None else 1.0
            if not np.isfinite(intensity) or intensity < 0:
                raise ShadingError(f"light '{obj.name}' has a negative or invalid Shading Lab intensity ({intensity})")
            il = color * intensity
        kind = data.type
        shape, half_u, half_v = "SQUARE", np.zeros(3), np.zeros(3)
        if kind == "AREA":
            # The shape's half extents along the light's local X and Y (object scale included).
            shape = data.shape
            sx = float(data.size)
            sy = float(data.size_y) if shape in ("RECTANGLE", "ELLIPSE") else sx
            half_u, half_v = m[:3, 0] * (sx / 2), m[:3, 1] * (sy / 2)
        lights.append(Light(
            kind=kind, position=m[:3, 3], axis=-m[:3, 2], color=il,
            spot_size=float(getattr(data, "spot_size", np.pi)),
            spot_blend=float(getattr(data, "spot_blend", 0.0)),
            name=obj.name, shape=shape, half_u=half_u, half_v=half_v,
        ))
    return lights


def scene_occluders(scene, depsgraph) -> np.ndarray:
    """World triangles ``(t, 3, 3) float64`` of every mesh that casts
    shadows: visible in the view layer, render-visible, its Shadow ray
    visibility on (``visible_shadow``); whatever is being shaded. Read in
    bulk (``foreach_get``) from the evaluated meshes (modifiers applied),
    each through a temporary copy (:func:`evaluated_copy`)."""
    view_layer = depsgraph.view_layer
    parts = []
    for obj in scene.objects:
        if obj.type != "MESH" or obj.hide_render or not obj.visible_get(view_layer=view_layer) \
                or not getattr(obj, "visible_shadow", True):
            continue
        ob_eval = obj.evaluated_get(depsgraph)
        with evaluated_copy(ob_eval) as me:
            me.calc_loop_triangles()
            n_v, n_c, n_t = len(me.vertices), len(me.loops), len(me.loop_triangles)
            if n_t == 0:
                continue
            co = _positions(me, n_v).astype(np.float64)
            # The triangles' vertices as the corners' vertices (what
            # ``loop_triangles.vertices`` gives, read item by item: 1.2 s on
            # 8M triangles, against 0.1 s for the two bulk reads and the gather).
            tv = _corner_verts(me, n_c)[_get_index(me.loop_triangles, bpy.types.MeshLoopTriangle, "loops", n_t, 3)]
            m = matrix_to_numpy(ob_eval.matrix_world)
            world = co @ m[:3, :3].T + m[:3, 3]
            parts.append(world[tv])
    return np.concatenate(parts) if parts else np.zeros((0, 3, 3))


def scene_shadows(scene, depsgraph, params):
    """The occluders' :class:`lib_shading.shadows.Shadows` when ``params``
    ray-traces shadows, else None."""
    if getattr(params, "shadows", "OFF") != "RAY_TRACED":
        return None
    given = getattr(params, "extra", {}).get("shadows")
    if given is not None:
        return given                     # live relighting's kept occluders
    return Shadows(scene_occluders(scene, depsgraph), params.area_samples)


def scene_viewer(scene, depsgraph):
    """The viewer of spec 3 from ``scene.camera``, or None when there is none."""
    cam = scene.camera
    if cam is None:
        return None
    m = matrix_to_numpy(cam.evaluated_get(depsgraph).matrix_world)
    if cam.type == "CAMERA" and cam.data.type == "ORTHO":
        return Viewer("ORTHOGRAPHIC", direction=m[:3, 2])
    return Viewer("PERSPECTIVE", position=m[:3, 3])


def scene_inputs(scene, depsgraph, params, mesh: Mesh, result):
    """The lights (``params.units``, ``params.lights``) and viewer for one
    shade of ``mesh``; records the mesh and light counts, and a warning when
    there is no light, in ``result`` (a ``shade.ShadeResult``)."""
    lights = scene_lights(scene, depsgraph, params.units, params.lights)
    viewer = scene_viewer(scene, depsgraph)
    result.vertices, result.triangles, result.lights = mesh.n_vertices, mesh.n_triangles, len(lights)
    if not lights:
        result.warnings.append("the scene has no lights: only the ambient term is shaded")
    return lights, viewer


# --------------------------------------------------------------------------- ownership

def owned_names(id_block) -> set[str]:
    value = id_block.get(OWNED_KEY, "")
    return set(n for n in str(value).split("\n") if n) if isinstance(value, str) else set()


def mark_owned(id_block, name: str) -> None:
    names = owned_names(id_block) | {name}
    id_block[OWNED_KEY] = "\n".join(sorted(names))


def is_owned(id_block) -> bool:
    """True for a whole datablock (image, object) that Shading Lab created."""
    return bool(id_block.get(OWNED_KEY))


# --------------------------------------------------------------------------- writing

def same_topology(me_orig, mesh: Mesh) -> bool:
    """True when the evaluated ``mesh`` has the corners of ``me_orig`` (so a
    corner attribute computed on it can be stored on the original mesh)."""
    n_c = len(me_orig.loops)
    if n_c != mesh.n_corners or len(me_orig.polygons) != mesh.n_faces:
        return False
    return bool(np.array_equal(_corner_verts(me_orig, n_c), mesh.corner_verts))


def check_attribute_writable(me, name: str, overwrite: bool) -> None:
    """Raise :class:`ShadingError` if ``name`` exists on ``me`` and was not
    made by Shading Lab, unless ``overwrite`` (spec 7)."""
    attr = me.attributes.get(name)
    if attr is None or overwrite or name in owned_names(me):
        return
    raise ShadingError(
        f"mesh '{me.name}' already has an attribute '{name}' that Shading Lab did not create: "
        f"choose another attribute name, or tick Overwrite"
    )


def write_corner_colors(me, name: str, rgb: np.ndarray, overwrite: bool, index=None) -> None:
    """Store colours as a FLOAT_COLOR CORNER attribute, A = 1: ``rgb (c, 3)
    float``, or with ``index (c,) int``, ``rgb (k, 3)`` gathered by it (one
    gather of RGBA rows, straight into the buffer that is handed to Blender)."""
    check_attribute_writable(me, name, overwrite)
    attr = me.attributes.get(name)
    if attr is not None and (attr.domain != "CORNER" or attr.data_type != "FLOAT_COLOR"):
        me.attributes.remove(attr)
        attr = None
    if attr is None:
        attr = me.attributes.new(name, "FLOAT_COLOR", "CORNER")
    rgba = np.ones((len(rgb), 4), dtype=np.float32)
    rgba[:, :3] = rgb
    if index is not None:
        rgba = np.take(rgba, index, axis=0)
    attr.data.foreach_set("color", rgba.ravel())
    mark_owned(me, name)
    me.update()
