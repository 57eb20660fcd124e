"""The texture target (spec 6): bake the shading into a float image in UV
space, named ``ShadingLab <object>`` unless the user names another."""

from __future__ import annotations

import time

import bpy

from ..lib_shading import auto, bake
from ..lib_shading.lighting import ShadingError
from . import blender_io
from .render import check_image_writable, show_in_image_editor, store_image
from .shade import auto_dict, scene_inputs


def image_name(obj, params) -> str:
    return params.image_name or f"ShadingLab {obj.name}"


def bake_texture_steps(context, obj, params, result, progress=None):
    """Bake ``obj`` with ``params`` into its image; fills ``result``. A
    generator (see ``shade.shade_steps``): it yields the bake, which touches
    no Blender data, as one :class:`shade.Heavy` step."""
    from .shade import Heavy

    t0 = time.perf_counter()
    scene = context.scene
    name = image_name(obj, params)
    check_image_writable(name, params.overwrite)
    depsgraph = context.evaluated_depsgraph_get()
    with blender_io.EvaluatedMesh(obj, depsgraph, need_uv=True) as (mesh, _me_eval):
        lights, viewer = scene_inputs(scene, depsgraph, params, mesh, result)
    t1 = time.perf_counter()
    # Live relighting (addon.relight) asks for the bake's surface samples: it gets the BakeResult.
    keep = params.extra.get("keep")

    def work():
        choice = None
        if params.mode == "AUTO" and mesh.uv is not None:
            # Per face the cheapest method within the tolerance, then one bake
            # with each face in its method (lib_shading.auto, bake face_modes).
            # Without a UV map the bake below stops with its own message.
            choice = auto.choose(mesh, params.material(), lights, viewer, params.tolerance, params.normals,
                                 params.options(), texels=auto.expected_texels(mesh, params.resolution))
        baked = bake.bake_texture(
            mesh, bake.MIXED if choice is not None else "FLAT" if params.mode == "AUTO" else params.mode,
            params.material(), lights, viewer,
            normals_method=params.normals, options=params.options(),
            resolution=params.resolution, margin=params.margin, progress=progress,
            face_modes=None if choice is None else choice.face_method, keep=keep is not None,
        )
        return choice, baked, baked.stats

    try:
        choice, baked, stats = yield Heavy(work)
    except bake.Cancelled:
        raise ShadingError("the bake was cancelled; nothing was changed") from None
    except ShadingError as exc:
        if str(exc).startswith("the UV map cannot be baked"):
            # UVs too far out for the rasterizer: say what the user can do.
            raise ShadingError(f"{exc}: bring the UVs back near [0, 1] (in the UV Editor: UV > Pack Islands, "
                               "or UV > Smart UV Project)") from exc
        raise
    t2 = time.perf_counter()
    if choice is not None:
        choice.report.texels = dict(stats.mode_texels)
        result.auto = auto_dict(choice.report, params.target)
    result.warnings.extend(stats.warnings)
    if stats.covered == 0:
        result.warnings.append("no texel centre lies inside a UV triangle: the UVs are degenerate or outside [0, 1]")
    img = store_image(name, baked.image, params.overwrite)
    if keep is not None:
        keep(baked)
    # bpy.context, not the context the steps began with: they may resume in a later modal call.
    show_in_image_editor(bpy.context, img)
    t3 = time.perf_counter()
    result.pixels = int(stats.covered)
    result.output = img.name
    result.seconds = {"read": t1 - t0, "shade": t2 - t1, "write": t3 - t2, "total": t3 - t0}
