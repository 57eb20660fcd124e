"""Live relighting: keep what a shade built, and re-run only the lighting
when nothing it was built from has changed.

After a live shade in FLAT, GOURAUD or PHONG (not Auto, whose per-face
choice depends on the lights) one :class:`Kept` record holds:

- the key: everything the kept data depends on (:func:`rebuild_key`): the
  evaluated mesh of the object, or for a render of every visible mesh
  (positions, Blender's normals, topology, the UV map for a texture, the
  object's transform; so modifiers and edits show through the evaluated
  mesh), the target, its size and name, the mode, the normals method, and
  for a render the camera, the supersampling, the interpolation, the visibility, the
  reflections (on or off, their depth and the World colour) and each
  object's backface culling. The mesh arrays are kept and compared whole (a
  digest of them cost more than reading them);
- the data: for vertex colours the points where the model is evaluated
  (:class:`lib_shading.pipelines.ShadingPoints`: faces for FLAT, vertices
  or corners for GOURAUD); for a texture the bake's surface buffer with the
  image and the margin map (:class:`lib_shading.relight.LiveTexture`); for
  a render its surface buffer (:class:`lib_shading.surface.SurfaceBuffer`).

A later live shade reads the evaluated meshes again (a bulk
``foreach_get``, a few milliseconds for 50k triangles) and compares keys:

- the same key: a **relight**. The lights and the viewer are read again, the
  lighting stage runs over the kept samples (PHONG per sample, GOURAUD at the
  corners then interpolated, FLAT per face), the target's resolve runs (the
  texture's margin, the render's box filter), and the result is written in
  bulk (``foreach_set``). The image is not packed (only a save packs it,
  :mod:`addon.packing`). Everything the lighting model takes is a relight:
  Ka, Kd, Ks, the shininess, the colours, the specular model, attenuation,
  units, a light's intensity, colour, position or direction, and, for a
  texture, the camera (only V changes); and a material's settings, its
  image's pixels and the faces' material slots (the material table is read
  again for every relight; an image or attribute base colour where the kept
  samples have no corner weights asks for a rebuild). Vertex colours of an
  object with materials of its own are shaded in full each time.
- another key: a **rebuild**, the full shade, which is kept in turn.

The record is freed (:func:`free`) when live update turns off, when another
object becomes active, on file load and on undo or redo (``addon.live``'s
handlers); a stale result never shows, because every live shade checks the
key first.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, fields
from types import SimpleNamespace

import numpy as np

import bpy

from ..lib_shading import pipelines
from ..lib_shading import relight as lib_relight
from ..lib_shading.shadows import Shadows
from . import blender_io, materials, mirrors, shade
from .image_store import show_in_image_editor, store_image
from .render import _cull, camera_from_scene, visible_meshes

#: Shade modes whose live shades can be kept and relit.
RELIT_MODES = ("FLAT", "GOURAUD", "PHONG")
#: Targets whose live shades can be kept and relit.
RELIT_TARGETS = ("VERTEX_COLORS", "TEXTURE", "RENDER")
#: The arrays of an evaluated mesh that kept data depends on (and, for a texture, "uv").
MESH_ARRAYS = ("positions", "corner_verts", "face_starts", "vertex_normals", "corner_normals", "matrix_world")


@dataclass
class Kept:
    """What a live shade built, for the relights that follow."""

    key: tuple                # (settings, {name: array}), see rebuild_key
    object: str
    target: str
    output: str               # the image name, or the name of the mesh holding the attribute
    vertices: int
    triangles: int
    data: object              # ShadingPoints, LiveTexture or SurfaceBuffer (vertex colours, texture, render)
    settings: dict = None     # the target's own part of ShadeResult.settings (the render's objects and size)

    @property
    def nbytes(self) -> int:
        """Bytes held: the kept data, and the mesh arrays of the key."""
        data = self.data.nbytes if self.target == "VERTEX_COLORS" else lib_relight.nbytes(self.data)
        return int(data + sum(a.nbytes for a in self.key[1].values()))

    def matches(self, key) -> bool:
        settings, arrays = key
        mine = self.key[1]
        return (settings == self.key[0] and arrays.keys() == mine.keys()
                and all(arrays[k].shape == mine[k].shape and np.array_equal(arrays[k], mine[k]) for k in arrays))


class _State:
    kept: Kept | None = None
    #: With ray-traced shadows: (area samples, occluder triangles, Shadows).
    shadows: tuple | None = None


state = _State()


def free(keep_shadows: bool = False) -> None:
    """Drop the kept record (its memory goes with it), and the kept shadows
    unless ``keep_shadows``."""
    state.kept = None
    if not keep_shadows:
        state.shadows = None


def kept_bytes() -> int:
    """Bytes held for relighting (0 when nothing is kept): the kept record,
    and with shadows the occluders, their BVH and the kept visibility."""
    total = state.kept.nbytes if state.kept is not None else 0
    if state.shadows is not None:
        _, tri, sh = state.shadows
        total += tri.nbytes + sh.bvh.nbytes + sh.kept_bytes
    return total


def kept_object() -> str | None:
    return state.kept.object if state.kept is not None else None


def relightable(params) -> bool:
    return params.target in RELIT_TARGETS and params.mode in RELIT_MODES


def live_shadows(context, params):
    """The occluders for a live shade with ray-traced shadows (else None): the
    kept :class:`Shadows` (its BVH and the lights' visibility per sample) while
    the occluding meshes, read again in bulk, are the same and the area
    samples too; else a new one (the BVH rebuilt), kept in turn. Its counts
    start from 0."""
    if getattr(params, "shadows", "OFF") != "RAY_TRACED":
        state.shadows = None
        return None
    tri = blender_io.scene_occluders(context.scene, context.evaluated_depsgraph_get())
    old = state.shadows
    if old is None or old[0] != params.area_samples or old[1].shape != tri.shape or not np.array_equal(old[1], tri):
        state.shadows = (params.area_samples, tri, Shadows(tri, params.area_samples, keep=True))
    sh = state.shadows[2]
    sh.reset_counts()
    return sh


def read_mesh(obj, depsgraph, params):
    """The evaluated mesh of ``obj`` as a :class:`Mesh` (faces read, no
    triangulation; the UV map for a texture: its absence is an error)."""
    with blender_io.EvaluatedMesh(obj, depsgraph, need_uv=params.target == "TEXTURE",
                                  need_triangles=False) as (mesh, _me):
        return mesh


def _mesh_arrays(mesh, uv: bool, prefix: str = "") -> dict:
    names = MESH_ARRAYS + (("uv",) if uv else ())
    return {prefix + name: np.asarray(getattr(mesh, name)) for name in names if getattr(mesh, name) is not None}


def rebuild_key(context, obj, params) -> tuple:
    """What kept data depends on, read now: ``((settings), {name: array})``,
    the settings that decide what is sampled and where it is written, and
    the arrays of the evaluated mesh of ``obj`` (for a render, of every
    visible mesh and the camera's numbers). Also returns the mesh of ``obj``
    as read (vertex colours shade it)."""
    depsgraph = context.evaluated_depsgraph_get()
    settings = (obj.name, params.target, params.mode, params.normals)
    if params.target == "VERTEX_COLORS":
        mesh = read_mesh(obj, depsgraph, params)
        return (settings + (params.attribute_name,), _mesh_arrays(mesh, uv=False)), mesh
    if params.target == "TEXTURE":
        mesh = read_mesh(obj, depsgraph, params)
        return (settings + (params.resolution, params.margin, params.image_name),
                _mesh_arrays(mesh, uv=True)), mesh
    camera = camera_from_scene(context.scene, depsgraph)
    arrays = {f"camera.{f.name}": np.asarray(getattr(camera, f.name)) for f in fields(camera)}
    objects = []
    for o in visible_meshes(context.scene, context.view_layer):
        arrays.update(_mesh_arrays(read_mesh(o, depsgraph, params), uv=False, prefix=f"{o.name}."))
        objects.append((o.name, _cull(o)))
    # Reflections: a kept render holds its mirror rays' tree only if some
    # material reflected when it was made, for its depth and World colour.
    from .render import world_color
    mirrored = params.reflection_depth > 0 and any(
        mirrors._mirrored(o, params) for o in visible_meshes(context.scene, context.view_layer))
    settings += (params.supersample, params.interpolation, params.visibility, params.image_name, mirrored,
                 params.reflection_depth if mirrored else 0, world_color(context.scene) if mirrored else None,
                 tuple(objects))                                   # the objects last (_material_table reads them)
    return (settings, arrays), None


def live_shade(context, obj, params):
    """One live shade of ``obj``: a relight if the kept record's key still
    holds, else a rebuild (kept in turn when the target and mode allow).
    Returns ``(ShadeResult, "relight" | "rebuild" | "full")`` ("full": a
    shade that cannot be kept, as Auto's)."""
    if not relightable(params) or (params.target == "VERTEX_COLORS" and materials.object_uses_materials(obj)) \
            or (params.target != "RENDER" and mirrors.reflects(obj, params)):
        # (Vertex colours with materials of their own: a full shade; their kept points are one material's.
        # A texture or vertex colours with reflections: a full shade; their relight has no mirror rays.)
        free()
        return shade.shade_object(context, obj, params), "full"
    shade.check_can_shade(obj, context.scene, params)
    t0 = time.perf_counter()
    key, mesh = rebuild_key(context, obj, params)
    shadows = live_shadows(context, params)
    kept = state.kept
    if kept is not None and kept.matches(key) and _output_intact(kept, params):
        table = _material_table(context, kept, params)
        if table is None or _buffer(kept).accepts(table[0]):
            return _relight(context, obj, params, kept, t0, table, shadows), "relight"
    free(keep_shadows=True)  # before the rebuild, so that the old buffers are gone while the new ones are made
    sink = []
    params.extra["keep"] = sink.append
    params.extra["shadows"] = shadows
    try:
        result = shade.shade_object(context, obj, params)
    finally:
        params.extra.pop("keep", None)
        params.extra.pop("shadows", None)
    own = {k: v for k, v in result.settings.items() if k in ("objects", "size")}
    if params.target == "VERTEX_COLORS":
        points = pipelines.corner_points(mesh, params.mode, params.normals, params.options())
        state.kept = Kept(key, obj.name, params.target, result.output.rsplit(":", 1)[0], result.vertices,
                          result.triangles, points)
    elif sink and sink[0].surface is not None:
        data = (lib_relight.LiveTexture.from_bake(sink[0], params.margin) if params.target == "TEXTURE"
                else sink[0].surface)
        state.kept = Kept(key, obj.name, params.target, result.output, result.vertices, result.triangles, data,
                          own)
    return result, "rebuild"


def _output_intact(kept: Kept, params) -> bool:
    """The target that the kept record writes still exists as it left it
    (undo, or a script, may have removed or resized it)."""
    if kept.target != "VERTEX_COLORS":
        img = bpy.data.images.get(kept.output)
        size = (kept.data.resolution,) * 2 if kept.target == "TEXTURE" else tuple(kept.data.extra["size"])
        return img is not None and tuple(img.size) == size and blender_io.is_owned(img)
    me = bpy.data.meshes.get(kept.output)
    n_corners = len(kept.key[1]["corner_verts"])
    return me is not None and len(me.loops) == n_corners


def _buffer(kept: Kept):
    return kept.data.buffer if kept.target == "TEXTURE" else kept.data


def _material_table(context, kept: Kept, params):
    """``(MaterialTable, warnings)`` for a relight of a texture or render,
    read now (materials, their images and the faces' material indices may
    have changed; the kept meshes give the triangles), or None when no
    object has a material of its own."""
    if kept.target == "VERTEX_COLORS":
        return None
    names = [kept.object] if kept.target == "TEXTURE" else [name for name, _cull in kept.key[0][-1]]
    objs = [bpy.data.objects.get(n) for n in names]
    if any(o is None for o in objs) or not any(materials.object_uses_materials(o) for o in objs):
        return None
    depsgraph = context.evaluated_depsgraph_get()
    warnings = []
    reader = materials.TableReader(params.material(), warnings)
    for o, sob in zip(objs, _buffer(kept).geometry.objects):
        reader.add(o, o.evaluated_get(depsgraph).data, sob.mesh)
    return reader.table(), warnings


def _relight(context, obj, params, kept: Kept, t0: float, table=None, shadows=None):
    """Shade the kept data with the scene's lights and viewer now, and write it
    (``table``: :func:`_material_table`'s, or None; with ``shadows``, the kept
    :class:`Shadows`, when they are ray traced)."""
    scene = context.scene
    depsgraph = context.evaluated_depsgraph_get()
    result = shade.ShadeResult(object=obj.name, mode=params.mode, target=params.target,
                               blender_version=bpy.app.version_string)
    counts = SimpleNamespace(n_vertices=kept.vertices, n_triangles=kept.triangles)   # what scene_inputs reports
    lights, viewer = blender_io.scene_inputs(scene, depsgraph, params, counts, result)
    table, table_warnings = table if table is not None else (None, [])
    result.warnings.extend(table_warnings)
    options = params.options()
    options.shadows = shadows
    t1 = time.perf_counter()
    if kept.target != "VERTEX_COLORS":
        if kept.target == "TEXTURE":
            image = lib_relight.relight_texture(kept.data, params.material(), lights, viewer, options,
                                                materials=table)
            result.pixels = kept.data.n_samples
        else:
            # The viewer is the scene camera's, the one the buffer was rendered with (it is in the key).
            image = lib_relight.relight_render(kept.data, params.material(), lights, options, viewer,
                                               materials=table)
            width, height = kept.data.extra["size"]
            result.pixels = int(width * height)
        t2 = time.perf_counter()
        img = store_image(kept.output, image, params.overwrite)
        show_in_image_editor(bpy.context, img)
    else:
        points = kept.data.with_options(options)
        rgb = pipelines.shade_at(points, params.material(), lights, viewer)
        t2 = time.perf_counter()
        blender_io.write_corner_colors(bpy.data.meshes[kept.output], params.attribute_name, rgb, params.overwrite,
                                       points.index)
    t3 = time.perf_counter()
    result.output = kept.output if kept.target != "VERTEX_COLORS" else f"{kept.output}:{params.attribute_name}"
    result.seconds = {"read": t1 - t0, "shade": t2 - t1, "write": t3 - t2, "total": t3 - t0}
    result.settings = {**shade._settings_dict(params), **(kept.settings or {})}
    result.rays = shadows.counts() if shadows is not None else None
    shade.record_last_run(scene, result)
    return result
