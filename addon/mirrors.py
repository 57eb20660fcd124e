"""Mirror reflections for the texture and vertex-colour targets (spec 11):
whether a shade traces them, and the rest of the scene it traces them in,
read as the render reads it (``render.read_scene_objects``)."""

from __future__ import annotations

from ..lib_shading.lighting import ShadingError
from ..lib_shading.reflect import MirrorScene
from . import materials, render
from .params import ShadeParams


def reflects(obj, params: ShadeParams) -> bool:
    """The shade of ``obj`` traces mirror reflections (spec 11): a depth > 0
    and some face with Kr > 0."""
    return params.reflection_depth > 0 and _mirrored(obj, params)


def mirror_scene(context, depsgraph, obj, me_eval, mesh, params: ShadeParams, job, warnings):
    """The rest of the scene for the reflections of ``obj`` (its evaluated
    ``me_eval`` and ``geometry.Mesh``; called inside its ``EvaluatedMesh``
    block): every other mesh the render draws, read as the render reads
    them, with one material table over ``obj`` then them when any has
    materials of its own; the World colour for a miss. A
    ``lib_shading.reflect.MirrorScene``."""
    scene = context.scene
    if scene.camera is None:
        raise ShadingError("mirror reflections need a viewer: add a camera to the scene (or set Kr to 0)")
    others = [o for o in render.visible_meshes(scene, context.view_layer) if o.name != obj.name]
    for o in others:
        if o.mode == "EDIT":
            raise ShadingError(f"object '{o.name}' is in Edit Mode: switch to Object Mode (Tab) and shade again")
    reader = None
    if any(materials.object_uses_materials(o) for o in [obj] + others):
        reader = materials.TableReader(job.material, warnings)
        reader.add(obj, me_eval, mesh)
    objects = render.read_scene_objects(others, depsgraph, reader)
    return MirrorScene([so.mesh for so in objects], None if reader is None else reader.table(),
                       int(params.reflection_depth), render.world_color(scene))


def rays_of(shadows, job) -> dict | None:
    """``ShadeResult.rays`` of a texture or vertex-colour shade: the shadow
    rays, and the mirror rays per bounce."""
    rays = shadows.counts() if shadows is not None else None
    ms = job.mirror_scene
    if ms is not None and ms.rays is not None:
        rays = dict(rays or {}, reflection=[int(n) for n in ms.rays])
    return rays


def _mirrored(obj, params: ShadeParams) -> bool:
    """Some face of ``obj`` would reflect: the scene's Kr, or a material of its own with Kr > 0."""
    own = [slot.material for slot in obj.material_slots if materials.uses_own_settings(slot.material)]
    if len(own) < len(obj.material_slots) or not own:
        if params.kr > 0:
            return True
    return any(materials.settings_of(m).kr > 0 for m in own)
