"""The render target (spec 6): the camera view of every visible mesh object,
drawn by ``lib_shading.render`` into the float image ``ShadingLab Render``.

Reading: the scene camera's numbers (:func:`camera_from_scene`) and the
evaluated meshes of all visible mesh objects. Writing: the image, following
spec 7 (an image of that name that Shading Lab did not create is left alone
unless the user asks to overwrite it).
"""

from __future__ import annotations

import time

import numpy as np

import bpy

from ..lib_shading import auto
from ..lib_shading import camera as camera_mod
from ..lib_shading import render as render_mod
from ..lib_shading.lighting import ShadingError
from . import blender_io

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


def _cull(obj) -> bool:
    mat = obj.active_material
    return bool(mat is not None and getattr(mat, "use_backface_culling", False))


def check_image_writable(name: str, overwrite: bool):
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


def render_arrays(context, params, progress=None):
    """Read the scene and render; returns ``(lib RenderResult, camera, objects, lights, seconds_read,
    auto report or None)``."""
    from .shade import run_inline

    return run_inline(render_arrays_steps(context, params, progress))


def render_arrays_steps(context, params, progress=None):
    """:func:`render_arrays` as a generator (see ``shade.shade_steps``): the
    read here, then the Auto choice and the render, which touch no Blender
    data, as one yielded :class:`shade.Heavy` step."""
    from .shade import Heavy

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
    scene_objects = []
    for o in objs:
        with blender_io.EvaluatedMesh(o, depsgraph) as (mesh, _me):
            scene_objects.append(render_mod.SceneObject(mesh, o.name, _cull(o)))
    lights = blender_io.scene_lights(scene, depsgraph, params.units, params.lights)
    t1 = time.perf_counter()
    # Live relighting (addon.relight) asks for the render's surface samples: it gets the RenderResult.
    keep = params.extra.get("keep") if params.mode != "AUTO" else None

    def work():
        mode, auto_report = params.mode, None
        if mode == "AUTO":
            auto_report = choose_face_methods(scene_objects, camera, params, lights)
            mode = render_mod.MIXED
        settings = render_mod.RenderSettings(mode, params.normals, params.interpolation, params.supersample)
        res = render_mod.render(scene_objects, camera, params.material(), lights, params.options(), settings,
                                progress, keep=keep is not None)
        return res, auto_report

    res, auto_report = yield Heavy(work)
    if keep is not None:
        keep(res)
    return res, camera, scene_objects, lights, t1 - t0, auto_report


def choose_face_methods(scene_objects, camera, params, lights):
    """Auto for a render: per object, the cheapest method per face within the
    tolerance (``lib_shading.auto.choose``, with the object's expected pixel
    count), stored as its ``face_modes``; returns one report for all objects."""
    reports = []
    for so in scene_objects:
        choice = auto.choose(so.mesh, params.material(), lights, camera.viewer(), params.tolerance, params.normals,
                             params.options(), texels=auto.expected_pixels(so.mesh, camera), target="RENDER",
                             faces=auto.facing_faces(so.mesh, camera))
        so.face_modes = choice.face_method
        so.world = choice.world              # the render reuses Auto's world geometry (None: Phong everywhere)
        reports.append((so.name, choice.report))
    if len(reports) == 1:
        return reports[0][1]
    first = reports[0][1]
    counts = {name: sum(r.counts.get(name, 0) for _, r in reports) for name in auto.METHODS}
    methods = {r.object_method for _, r in reports}
    return auto.AutoReport(
        first.tolerance, sum(r.faces for _, r in reports), counts,
        highlight_half_width_deg=first.highlight_half_width_deg,
        object_method=methods.pop() if len(methods) == 1 else "MIXED",
        reason="; ".join(f"{name}: {r.reason}" for name, r in reports),
        seconds=sum(r.seconds for _, r in reports))


def render_scene_steps(context, obj, params, result, progress=None):
    """Fill ``result`` (a ``shade.ShadeResult``) with a render of the camera
    view. A generator (see ``shade.shade_steps``)."""
    t0 = time.perf_counter()
    name = image_name(params)
    check_image_writable(name, params.overwrite)
    res, camera, objs, lights, read_s, auto_report = yield from render_arrays_steps(context, params, progress)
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
    if auto_report is not None:
        from .shade import auto_dict

        result.auto = auto_dict(auto_report, params.target)
    result.seconds = {"read": read_s, "shade": (t1 - t0) - read_s, "write": t2 - t1, "total": t2 - t0}
    # shade.shade_steps adds the settings shared by every target.
    result.settings = {"objects": [o.name for o in objs], "size": [int(camera.width), int(camera.height)]}
    return result
