"""The texture target (spec 6): bake the shading into a float image in UV
space, named ``ShadingLab <object>`` unless the user names another."""

from __future__ import annotations

import time

import bpy

from ..lib_shading import allocator, bake, jobs, memory
from ..lib_shading.lighting import ShadingError
from . import blender_io, materials, mirrors
from .image_store import check_image_writable, show_in_image_editor, store_image
from .steps import Heavy


def image_name(obj, params) -> str:
    return params.image_name or f"ShadingLab {obj.name}"


def bake_texture_steps(context, obj, params, result, progress=None):
    """Bake ``obj`` with ``params`` into its image; fills ``result`` (a
    ``shade.ShadeResult``). A generator (see ``shade.shade_steps``): it
    yields the bake (``lib_shading.jobs.bake``), which touches no Blender
    data, as one :class:`steps.Heavy` step."""
    t0 = time.perf_counter()
    # The process's resident memory after each step (Linux), for the report:
    # where the memory goes, measured, next to the estimate made before.
    measured = {}

    def measure(step):
        now = memory.resident()
        if now is not None:
            measured[step] = now

    measure("start")
    scene = context.scene
    name = image_name(obj, params)
    check_image_writable(name, params.overwrite)
    depsgraph = context.evaluated_depsgraph_get()
    shadows = blender_io.scene_shadows(scene, depsgraph, params)
    job = params.job(shadows)
    with blender_io.EvaluatedMesh(obj, depsgraph, need_uv=True) as (mesh, me_eval):
        lights, viewer = blender_io.scene_inputs(scene, depsgraph, params, mesh, result)
        if materials.object_uses_materials(obj):
            job.materials = materials.read_table([(obj, me_eval, mesh)], job.material, result.warnings)
        if mirrors.reflects(obj, params):
            job.mirror_scene = mirrors.mirror_scene(context, depsgraph, obj, me_eval, mesh, params, job,
                                                    result.warnings)
    t1 = time.perf_counter()
    measure("mesh read")
    # Live relighting (addon.relight) asks for the bake's surface samples: it gets the BakeResult.
    keep = params.extra.get("keep")
    try:
        done = yield Heavy(lambda: jobs.bake(mesh, lights, viewer, job, progress, keep=keep is not None))
    except bake.Cancelled:
        raise ShadingError("the bake was cancelled; nothing was changed") from None
    except ShadingError as exc:
        if str(exc).startswith("the UV map cannot be baked"):
            # UVs too far out for the rasterizer: say what the user can do.
            raise ShadingError(f"{exc}: bring the UVs back near [0, 1] (in the UV Editor: UV > Pack Islands, "
                               "or UV > Smart UV Project)") from exc
        raise
    t2 = time.perf_counter()
    measure("baked")
    result.auto = done.auto
    result.rays = mirrors.rays_of(shadows, job)
    result.warnings.extend(done.warnings)
    # The mesh read, and what the job holds of the scene, go before Blender
    # makes its copy of the image (as large as ours): on a dense mesh the
    # mesh and the two images at once would be the shade's peak.
    del mesh, job, lights, viewer, shadows
    allocator.release_freed()                 # and what the bake's threads freed, kept by the C allocator
    measure("mesh let go")
    img = store_image(name, done.values, params.overwrite)
    measure("image written")
    if keep is not None:
        keep(done.baked)
    # bpy.context, not the context the steps began with: they may resume in a later modal call.
    show_in_image_editor(bpy.context, img)
    t3 = time.perf_counter()
    result.pixels = int(done.stats.covered)
    result.output = img.name
    result.seconds = {"read": t1 - t0, "shade": t2 - t1, "write": t3 - t2, "total": t3 - t0}
    if measured:
        result.memory["measured"] = measured
