"""The render target (spec 6): the camera view of every visible mesh object,
drawn by ``lib_shading.render`` into the float image ``ShadingLab Render``.

Reading: the scene camera's numbers (:func:`camera_from_scene`) and the
evaluated meshes of all visible mesh objects. Writing: the image, following
spec 7 (an image of that name that Shading Lab did not create is left alone
unless the user asks to overwrite it).
"""

from __future__ import annotations

import time

import bpy

from ..lib_shading import camera as camera_mod
from ..lib_shading import jobs
from ..lib_shading import render as render_mod
from ..lib_shading.lighting import ShadingError
from . import blender_io, materials
from .image_store import check_image_writable, show_in_image_editor, store_image
from .steps import Heavy, run_inline

IMAGE_NAME = "ShadingLab Render"


def image_name(params) -> str:
    return params.image_name.strip() or IMAGE_NAME


def camera_from_scene(scene, depsgraph) -> camera_mod.Camera:
    """The scene camera as a :class:`lib_shading.camera.Camera` (render size =
    resolution times percentage)."""
    cam = scene.camera
    if cam is None:
        raise ShadingError("the render target needs a camera: add one and make it the scene camera")
    if cam.type != "CAMERA":
        raise ShadingError(f"the scene camera '{cam.name}' is a {cam.type.lower()}, not a camera")
    data = cam.data
    if data.type not in ("PERSP", "ORTHO"):
        raise ShadingError(f"camera '{cam.name}' is {data.type.lower()}: use a perspective or orthographic camera")
    r = scene.render
    w, h = camera_mod.render_size(r.resolution_x, r.resolution_y, r.resolution_percentage)
    return camera_mod.Camera(
        matrix_world=blender_io.matrix_to_numpy(cam.evaluated_get(depsgraph).matrix_world),
        kind=data.type, lens=data.lens, sensor_width=data.sensor_width, sensor_height=data.sensor_height,
        sensor_fit=data.sensor_fit, ortho_scale=data.ortho_scale, shift_x=data.shift_x, shift_y=data.shift_y,
        clip_start=data.clip_start, clip_end=data.clip_end, width=w, height=h,
        pixel_aspect_x=r.pixel_aspect_x, pixel_aspect_y=r.pixel_aspect_y,
    )


def visible_meshes(scene, view_layer):
    """Mesh objects that a render of the view layer draws."""
    return [o for o in scene.objects
            if o.type == "MESH" and o.visible_get(view_layer=view_layer) and not o.hide_render]


def world_color(scene) -> tuple:
    """What a mirror ray that hits nothing sees (spec 11): the World's
    background, linear RGB: its Background node's Color times Strength (the
    node feeding the World Output, as Cycles renders it; an unlinked colour
    only), else the World's viewport colour; black without a World."""
    world = scene.world
    if world is None:
        return (0.0, 0.0, 0.0)
    tree = world.node_tree if getattr(world, "use_nodes", True) else None
    if tree is not None:
        out = next((n for n in tree.nodes if n.type == "OUTPUT_WORLD" and n.is_active_output), None) or \
            next((n for n in tree.nodes if n.type == "OUTPUT_WORLD"), None)
        link = out.inputs["Surface"].links[0] if out is not None and out.inputs["Surface"].is_linked else None
        node = link.from_node if link is not None else None
        if node is not None and node.type == "BACKGROUND":
            colour, strength = node.inputs["Color"], node.inputs["Strength"]
            k = float(strength.default_value)
            return tuple(float(c) * k for c in colour.default_value[:3])
        if out is not None:
            return (0.0, 0.0, 0.0)              # a World whose surface is not a plain background: none
    return tuple(float(c) for c in world.color[:3])


def _cull(obj) -> bool:
    mat = obj.active_material
    return bool(mat is not None and getattr(mat, "use_backface_culling", False))


def read_scene_objects(objs, depsgraph, reader=None, read_uv=True) -> list:
    """The evaluated meshes of ``objs`` as ``lib_shading.render.SceneObject``
    (in order), each added to ``reader`` (a ``materials.TableReader``) if given;
    without ``read_uv`` their UV maps are not read (``Mesh.uv`` None)."""
    scene_objects = []
    for o in objs:
        with blender_io.EvaluatedMesh(o, depsgraph, read_uv=read_uv, read_edges=True) as (mesh, me):
            scene_objects.append(render_mod.SceneObject(mesh, o.name, _cull(o)))
            if reader is not None:
                reader.add(o, me, mesh)
    return scene_objects


def render_arrays(context, params, progress=None):
    """Read the scene and render; returns ``(lib RenderResult, camera, objects, lights, seconds_read,
    auto dict or None)``."""
    return run_inline(render_arrays_steps(context, params, progress))


def render_arrays_steps(context, params, progress=None):
    """:func:`render_arrays` as a generator (see ``shade.shade_steps``): the
    read here, then the render (``lib_shading.jobs.render``, with the Auto
    choice), which touches no Blender data, as one yielded
    :class:`steps.Heavy` step."""
    scene = context.scene
    depsgraph = context.evaluated_depsgraph_get()
    t0 = time.perf_counter()
    camera = camera_from_scene(scene, depsgraph)
    objs = visible_meshes(scene, context.view_layer)
    if not objs:
        raise ShadingError("the scene has no visible mesh object to render")
    for o in objs:
        if o.mode == "EDIT":
            raise ShadingError(f"object '{o.name}' is in Edit Mode: switch to Object Mode (Tab) and shade again")
    job = params.job()
    # Materials (spec 10): a table over every drawn triangle, when some object has a material of its own.
    table_warnings = []
    reader = materials.TableReader(job.material, table_warnings) \
        if any(materials.object_uses_materials(o) for o in objs) else None
    # Only Auto's choice looks at the UV map (its texture-detail measure).
    scene_objects = read_scene_objects(objs, depsgraph, reader, read_uv=params.mode == "AUTO")
    if reader is not None:
        job.materials = reader.table()
    job.world_color = world_color(scene)
    lights = blender_io.scene_lights(scene, depsgraph, params.units, params.lights)
    shadows = blender_io.scene_shadows(scene, depsgraph, params)
    job.options.shadows = shadows
    t1 = time.perf_counter()
    # Live relighting (addon.relight) asks for the render's surface samples: it gets the RenderResult.
    keep = params.extra.get("keep") if params.mode != "AUTO" else None
    done = yield Heavy(lambda: jobs.render(scene_objects, camera, lights, job, progress, keep=keep is not None))
    done.rendered.warnings[:0] = table_warnings
    if keep is not None:
        keep(done.rendered)
    return done.rendered, camera, scene_objects, lights, t1 - t0, done.auto, \
        (shadows.counts() if shadows is not None else None)


def render_scene_steps(context, obj, params, result, progress=None):
    """Fill ``result`` (a ``shade.ShadeResult``) with a render of the camera
    view. A generator (see ``shade.shade_steps``)."""
    t0 = time.perf_counter()
    name = image_name(params)
    check_image_writable(name, params.overwrite)
    res, camera, objs, lights, read_s, auto, rays = yield from render_arrays_steps(context, params, progress)
    t1 = time.perf_counter()
    img = store_image(name, res.rgba, params.overwrite)
    # bpy.context, not the context the steps began with: they may resume in a later modal call.
    show_in_image_editor(bpy.context, img)
    t2 = time.perf_counter()
    result.vertices = sum(o.mesh.n_vertices for o in objs)
    result.triangles = sum(o.mesh.n_triangles for o in objs)
    result.pixels = int(camera.width * camera.height)
    result.lights = len(lights)
    if not lights:
        result.warnings.append("the scene has no lights: only the ambient term is shaded")
    result.warnings += res.warnings
    result.output = img.name
    result.auto = auto
    result.rays = rays
    if res.rays:
        result.rays = dict(result.rays or {}, eye=int(res.rays))
    if res.reflection_rays:
        result.rays = dict(result.rays or {}, reflection=[int(n) for n in res.reflection_rays])   # per bounce
    result.seconds = {"read": read_s, "shade": (t1 - t0) - read_s, "write": t2 - t1, "total": t2 - t0}
    result.stages = {k: float(v) for k, v in res.stages.items()}
    # shade.shade_steps adds the settings shared by every target.
    result.settings = {"objects": [o.name for o in objs], "size": [int(camera.width), int(camera.height)]}
    return result
