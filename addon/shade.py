"""The shade job as a plain function: operators, the command line and live
update all call :func:`shade_object`.

    read (evaluated mesh, lights, viewer) -> one lib_shading.jobs call -> write

The house reads top-down: operators, the command line and the panel call
this module; it calls the target modules (``texture``, ``render``), which
read Blender data, hand the job to ``lib_shading.jobs`` once and store what
comes back (``image_store``, ``blender_io``).

:func:`shade_steps` is the same job as a generator that yields its bake or
render (the part that touches no Blender data) as one ``steps.Heavy`` step:
:func:`shade_object` runs it in one go, and :class:`ShadeJob` runs that step
in a worker thread for the Shade button, which can then be cancelled.
"""

from __future__ import annotations

import threading
import time
from dataclasses import asdict, dataclass, field

import bpy

from ..lib_shading import allocator, jobs, memory, surface
from ..lib_shading.camera import render_size
from ..lib_shading.lighting import ShadingError, needs_viewer
from . import blender_io, materials, mirrors, render, texture
from .params import ShadeParams
from .steps import Heavy, run_inline


@dataclass
class ShadeResult:
    """What one shade did (the fields of the command line's REPORT.json)."""

    object: str
    mode: str
    target: str
    vertices: int = 0
    triangles: int = 0
    pixels: int = 0
    seconds: dict = field(default_factory=lambda: {"read": 0.0, "shade": 0.0, "write": 0.0, "total": 0.0})
    warnings: list = field(default_factory=list)
    blender_version: str = ""
    output: str = ""
    lights: int = 0
    settings: dict = field(default_factory=dict)
    #: Auto mode only (else None): what it chose and why, ``lib_shading.jobs.auto_dict``.
    auto: dict = None
    #: Rays traced (else None): the shadow rays ``"traced"`` and ``"skipped"``
    #: (skipped: point and light pairs with no unshadowed contribution) with
    #: ray-traced shadows, ``"eye"`` (one per screen sample) with ray-cast
    #: visibility, and ``"reflection"``, the mirror rays per bounce.
    rays: dict = None
    #: The memory estimated before the shade started (``memory.Estimate.to_dict``) and what was available.
    memory: dict = field(default_factory=dict)
    #: Render only (else None): where its time went, seconds per stage
    #: (``lib_shading.render.RenderResult.stages``: the set-up's stages, then
    #: the bands' stages summed over the threads that ran them).
    stages: dict = None

    def to_dict(self) -> dict:
        return asdict(self)


def pick_object(scene, view_layer, name: str | None):
    """The object to shade: ``name``, else the active object, else the only mesh."""
    if name:
        obj = scene.objects.get(name)
        if obj is None:
            raise ShadingError(f"no object named '{name}' in scene '{scene.name}': check the name, "
                               "or leave it out to shade the active object")
    else:
        obj = view_layer.objects.active
        if obj is None or obj.type != "MESH":
            meshes = [o for o in scene.objects if o.type == "MESH"]
            if len(meshes) != 1:
                raise ShadingError(
                    "no active mesh object and the scene has "
                    f"{len(meshes)} meshes: name one (for example --object {meshes[0].name!r})"
                    if meshes else "the scene has no mesh object to shade: add a mesh (Add > Mesh)"
                )
            obj = meshes[0]
    if obj.type != "MESH":
        raise ShadingError(f"object '{obj.name}' is a {obj.type.lower()}, not a mesh: pick a mesh object")
    return obj


def check_can_shade(obj, scene, params: ShadeParams) -> None:
    """Errors that can be known before any work (also used by poll messages)."""
    params.validate()
    if obj.mode == "EDIT":
        raise ShadingError(f"object '{obj.name}' is in Edit Mode: switch to Object Mode (Tab) and shade again")
    if needs_viewer(params.material()) and scene.camera is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")


def shade_object(context, obj, params: ShadeParams, progress=None) -> ShadeResult:
    """Shade ``obj`` with ``params`` into the target; returns a :class:`ShadeResult`.

    Raises :class:`ShadingError` (a message for the user) before changing any
    data when the input is bad.
    """
    return run_inline(shade_steps(context, obj, params, progress))


def shade_steps(context, obj, params: ShadeParams, progress=None):
    """:func:`shade_object` as a generator: the reading and the writing of
    Blender data happen in it, and the bake or render in between (texture
    and render targets) is yielded as one ``steps.Heavy`` step, whose result
    is sent back. :func:`run_inline` runs it in one go; :class:`ShadeJob`
    runs the step in a worker thread, so that the UI can cancel it."""
    scene = context.scene
    t0 = time.perf_counter()
    check_can_shade(obj, scene, params)
    depsgraph = context.evaluated_depsgraph_get()
    result = ShadeResult(object=obj.name, mode=params.mode, target=params.target,
                         blender_version=bpy.app.version_string)
    result.memory = check_memory(context, obj, params, depsgraph)
    if params.target in ("RENDER", "TEXTURE"):
        if params.target == "RENDER":
            yield from render.render_scene_steps(context, obj, params, result, progress)
        else:
            yield from texture.bake_texture_steps(context, obj, params, result, progress)
        # The shared settings, then what the target added (the render: the objects drawn, the image size).
        result.settings = {**_settings_dict(params), **result.settings}
        record_last_run(scene, result)
        allocator.release_freed()                 # what the shade freed, back to the system, not kept by Blender
        return result
    target_me = obj.data  # the vertex-colour target (params.validate() admits no other)
    blender_io.check_attribute_writable(target_me, params.attribute_name, params.overwrite)

    # Faces are read only if the shading needs them (not for Gouraud with
    # Blender's per-vertex normals): everything that uses them is in this block.
    own = materials.object_uses_materials(obj)
    mirrored = mirrors.reflects(obj, params)
    with blender_io.EvaluatedMesh(obj, depsgraph, need_triangles=params.mode == "AUTO" or own or mirrored,
                                  lazy_faces=True) as (mesh, me_eval):
        lights, viewer = blender_io.scene_inputs(scene, depsgraph, params, mesh, result)
        shadows = blender_io.scene_shadows(scene, depsgraph, params)
        job = params.job(shadows)
        if own:
            job.materials = materials.read_table([(obj, me_eval, mesh)], job.material, result.warnings)
        if mirrored:
            job.mirror_scene = mirrors.mirror_scene(context, depsgraph, obj, me_eval, mesh, params, job,
                                                    result.warnings)
        t1 = time.perf_counter()
        done = jobs.shade_corners(mesh, lights, viewer, job)
        result.rays = mirrors.rays_of(shadows, job)
        rgb, index = done.values, done.index
        result.warnings.extend(done.warnings)
        result.auto = done.auto
        t2 = time.perf_counter()
        same = blender_io.same_topology(target_me, mesh)
        if not same:
            target_me = companion_mesh(obj, depsgraph, params, result)
    blender_io.write_corner_colors(target_me, params.attribute_name, rgb, params.overwrite, index)
    result.output = f"{target_me.name}:{params.attribute_name}"
    t3 = time.perf_counter()
    result.seconds = {"read": t1 - t0, "shade": t2 - t1, "write": t3 - t2, "total": t3 - t0}
    result.settings = _settings_dict(params)
    record_last_run(scene, result)
    return result


def _triangles(obj, depsgraph) -> int:
    """The triangles of the evaluated mesh of ``obj``, counted without reading
    it: a face of k corners makes k - 2."""
    data = obj.evaluated_get(depsgraph).data
    if not isinstance(data, bpy.types.Mesh):
        return 0
    return max(0, len(data.loops) - 2 * len(data.polygons))


def estimate_memory(context, obj, params: ShadeParams, depsgraph=None) -> memory.Estimate:
    """The shade's peak memory (``lib_shading.memory.estimate``), from the
    counts of the evaluated meshes (a render: every visible mesh)."""
    depsgraph = depsgraph or context.evaluated_depsgraph_get()
    keep = params.extra.get("keep") is not None
    threads = surface.worker_threads(None)
    if params.target == "RENDER":
        scene = context.scene
        tris = sum(_triangles(o, depsgraph) for o in render.visible_meshes(scene, context.view_layer))
        r = scene.render
        w, h = render_size(r.resolution_x, r.resolution_y, r.resolution_percentage)
        return memory.estimate("RENDER", tris, width=w, height=h, supersample=params.supersample,
                               threads=threads, keep=keep)
    return memory.estimate(params.target, _triangles(obj, depsgraph), resolution=params.resolution,
                           threads=threads, keep=keep)


def check_memory(context, obj, params: ShadeParams, depsgraph=None) -> dict:
    """Estimate the shade's memory and refuse it (``memory.MemoryLimitError``,
    a ShadingError) where that exceeds the memory available, unless
    ``params.ignore_memory_limit``. Returns the estimate and the available
    bytes (None: not known) for the report."""
    est = estimate_memory(context, obj, params, depsgraph)
    free = memory.available()
    memory.check(est, params.ignore_memory_limit, free, params.target)
    return {**est.to_dict(), "available": free}


class ShadeJob:
    """A shade whose heavy step runs in a worker thread (the Shade button's
    modal run): the main thread reads and writes Blender data, the worker
    only computes, and :meth:`cancel` stops it at its next progress report.

        job = ShadeJob(context, obj, params)   # reads; starts the worker
        while not job.poll():                  # from a timer, in the main thread
            show(job.fraction)                 # 0..1, set by the worker
        job.result                             # a ShadeResult (data written)

    :meth:`poll` raises :class:`ShadingError` when the shade fails or was
    cancelled (nothing is changed then).
    """

    def __init__(self, context, obj, params: ShadeParams):
        self.fraction = 0.0
        self.result = None
        self._cancel = threading.Event()
        self._steps = shade_steps(context, obj, params, progress=self._progress)
        self._thread = None
        self._outcome = None
        self._advance(lambda: next(self._steps))

    @property
    def done(self) -> bool:
        return self.result is not None

    def _progress(self, fraction: float) -> bool:
        # Called in the worker: no Blender data here.
        self.fraction = float(fraction)
        return not self._cancel.is_set()

    def _advance(self, step) -> None:
        try:
            request = step()
        except StopIteration as stop:
            self.result = stop.value
            return
        self._outcome = None
        self._thread = threading.Thread(target=self._work, args=(request,), name="shading_lab_shade", daemon=True)
        self._thread.start()

    def _work(self, request: Heavy) -> None:
        try:
            self._outcome = (True, request.fn())
        except BaseException as exc:  # noqa: B036 (handed to the main thread by poll)
            self._outcome = (False, exc)

    def poll(self) -> bool:
        """True once the shade has finished (its data written). Main thread only."""
        if self.done:
            return True
        if self._thread.is_alive():
            return False
        ok, value = self._outcome
        self._advance((lambda: self._steps.send(value)) if ok else (lambda: self._steps.throw(value)))
        return self.done

    def cancel(self) -> None:
        self._cancel.set()

    def wait(self, interval: float = 0.01) -> ShadeResult:
        """Poll until done (scripts and tests); returns the result."""
        while not self.poll():
            self._thread.join(interval)
        return self.result


def _settings_dict(params: ShadeParams) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(params).items() if k != "extra"}


def companion_name(obj) -> str:
    return f"ShadingLab {obj.name}"


def companion_mesh(obj, depsgraph, params: ShadeParams, result: ShadeResult):
    """Modifiers changed the topology, so a corner attribute cannot live on the
    user's mesh. The result goes on a companion object that Shading Lab owns,
    a copy of the evaluated mesh with the same transform."""
    name = companion_name(obj)
    comp = bpy.data.objects.get(name)
    if comp is not None and not blender_io.is_owned(comp):
        raise ShadingError(
            f"modifiers change the topology of '{obj.name}', and the result object '{name}' "
            "already exists but was not made by Shading Lab: rename or remove it"
        )
    # new_from_object keeps the evaluated mesh's normals, UVs and attributes.
    new_me = bpy.data.meshes.new_from_object(obj.evaluated_get(depsgraph))
    new_me.name = name
    blender_io.mark_owned(new_me, params.attribute_name)
    if comp is None:
        comp = bpy.data.objects.new(name, new_me)
        comp[blender_io.OWNED_KEY] = "object"
        for coll in obj.users_collection:
            coll.objects.link(comp)
    else:
        old = comp.data
        comp.data = new_me
        if old is not None and old.users == 0 and blender_io.owned_names(old):
            bpy.data.meshes.remove(old)
    comp.matrix_world = obj.matrix_world.copy()
    result.warnings.append(
        f"modifiers change the topology of '{obj.name}': the result is on object '{name}' "
        "(the user's mesh is left as it is)"
    )
    return new_me


def rays_text(rays) -> str:
    """One line for *Last Run*: the rays a shade traced (``ShadeResult.rays``), or ""."""
    if not rays:
        return ""
    parts = []
    if "traced" in rays:
        parts.append(f"Shadow rays: {rays['traced']:,} traced, {rays.get('skipped', 0):,} skipped")
    if "eye" in rays:
        parts.append(f"eye rays: {rays['eye']:,}")
    if "reflection" in rays:
        parts.append("mirror rays: " + " + ".join(f"{n:,}" for n in rays["reflection"]))
    text = "; ".join(parts)
    return text[:1].upper() + text[1:]


def record_last_run(scene, result: ShadeResult) -> None:
    s = scene.shading_lab
    s.last_object = result.object
    s.last_seconds = result.seconds["total"]
    s.last_triangles = result.triangles
    s.last_pixels = result.pixels
    s.last_warnings = "; ".join(result.warnings)
    s.last_auto = result.auto["summary"] if result.auto else ""
    s.last_rays = rays_text(result.rays)
    s.last_error = ""
