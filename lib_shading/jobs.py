"""One entry point per shade job: a job's settings go down once, its result
comes back once.

- :func:`shade_corners`: vertex colours (FLAT, GOURAUD, or AUTO: FLAT or
  GOURAUD per face, as Phong cannot be stored per corner).
- :func:`bake`: the texture in UV space (FLAT, GOURAUD, PHONG, or AUTO: per
  face the cheapest method within the tolerance).
- :func:`render`: the camera view of several objects (the same modes).

Each one makes the Auto choice when asked, then runs the pipeline, and hands
back a :class:`JobResult`. They only call the public functions of
``pipelines``, ``auto``, ``bake`` and ``render``; no shading happens here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import auto, bake as bake_mod, pipelines, reflect, render as render_mod
from .lighting import Material, ShadeOptions, ShadingError, Viewer

AUTO = "AUTO"


@dataclass
class Job:
    """The settings of one shade.

    - ``mode``: ``FLAT``, ``GOURAUD``, ``PHONG`` or ``AUTO``.
    - ``material``, ``options``: as for ``lighting.shade_points``.
    - ``normals``: ``BLENDER``, ``MEAN``, ``AREA`` or ``ANGLE``.
    - ``tolerance``: Auto's largest error per channel (linear), > 0.
    - ``resolution``, ``margin``: the texture's size and margin in texels.
    - ``interpolation``, ``supersample``, ``visibility`` (``RASTER`` or
      ``RAYS``): the render's.
    - ``materials``: a ``materials.MaterialTable`` over the triangles (the
      render: of all objects, in order), or None: ``material`` everywhere.
      Auto's estimate then uses ``materials.envelope()`` (Cd multiplies
      every method alike, so the estimate compares the lighting with Cd = 1).
    """

    mode: str
    material: Material
    options: ShadeOptions | None = None
    normals: str = "BLENDER"
    tolerance: float = auto.DEFAULT_TOLERANCE
    resolution: int = bake_mod.DEFAULT_RESOLUTION
    margin: int = bake_mod.DEFAULT_MARGIN
    interpolation: str = "PERSPECTIVE"
    supersample: int = 1
    materials: object = None
    visibility: str = "RASTER"
    #: Mirror bounces where Kr > 0 (spec 11), and the colour a mirror ray that
    #: hits nothing sees (the World's; black without one).
    reflection_depth: int = 2
    world_color: tuple = (0.0, 0.0, 0.0)
    #: The texture and vertex colours: a ``reflect.MirrorScene`` (the rest of
    #: the scene, to trace reflections in), or None: the local model.
    mirror_scene: object = None

    @property
    def general(self) -> bool:
        """A material table that is not one material with a constant Cd."""
        return self.materials is not None and self.materials.uniform is None

    def estimate_material(self) -> Material:
        """The material of Auto's estimate: ``material``, or the table's
        uniform one, or its envelope."""
        if self.materials is None:
            return self.material
        return self.materials.uniform or self.materials.envelope()


@dataclass
class JobResult:
    """What a job hands back.

    - ``values``: vertex colours ``(k, 3) float32`` (corner ``i`` is
      ``values[index[i]]``, or ``values[i]`` when ``index`` is None); the
      texture ``(N, N, 4) float32``; the render ``(h, w, 4) float32``. Rows
      bottom-up for images.
    - ``warnings``: messages for the user.
    - ``auto``: Auto only (else None): ``auto.AutoReport.to_dict()`` with the
      ``target`` and a one-line ``summary`` (:func:`auto_summary`).
    - ``stats``: the bake's ``bake.BakeStats``; ``baked``: the bake's
      ``bake.BakeResult`` (with its kept surface samples when asked);
      ``rendered``: the render's ``render.RenderResult`` (else None).
    """

    values: np.ndarray
    index: np.ndarray | None = None
    warnings: list = field(default_factory=list)
    auto: dict | None = None
    stats: bake_mod.BakeStats | None = None
    baked: bake_mod.BakeResult | None = None
    rendered: render_mod.RenderResult | None = None
    #: Vertex colours in Auto mode: the method chosen per face ``(f,)`` (0 FLAT, 1 GOURAUD).
    auto_faces: object = None


def shade_corners(mesh, lights, viewer: Viewer | None, job: Job) -> JobResult:
    """Vertex colours of ``mesh`` (a ``geometry.Mesh``); with
    ``job.mirror_scene``, plus the mirror reflections of its corners
    (``reflect.corner_reflections``; the result is then per corner)."""
    done = _shade_corners(mesh, lights, viewer, job)
    if job.mirror_scene is None or job.reflection_depth <= 0:
        return done
    if job.mode == "FLAT":
        flat = np.ones(mesh.n_faces, bool)
    elif job.mode == AUTO:
        flat = np.asarray(done.auto_faces) == 0
    else:
        flat = np.zeros(mesh.n_faces, bool)
    extra = reflect.corner_reflections(job.mirror_scene, mesh, flat, job.normals, job.material, lights, viewer,
                                       job.options, job.materials)
    if extra is not None:
        rgb = done.values if done.index is None else np.take(done.values, done.index, axis=0)
        done.values, done.index = (rgb + extra).astype(np.float32), None
    return done


def _shade_corners(mesh, lights, viewer: Viewer | None, job: Job) -> JobResult:
    if job.general:
        return _corners_materials(mesh, lights, viewer, job)
    material = job.material if job.materials is None else job.materials.uniform
    if job.mode != AUTO:
        rgb, index = pipelines.shade_corners_indexed(mesh, job.mode, material, lights, viewer, job.normals,
                                                     job.options)
        return JobResult(rgb, index)
    rgb, choice = auto.shade_auto_corners(mesh, material, lights, viewer, job.tolerance, job.normals,
                                          job.options)
    return _auto_corners_result(rgb, choice)


def _auto_corners_result(rgb, choice) -> JobResult:
    """Auto's vertex colours ``rgb (C, 3) float32`` as a JobResult: its
    report, and a warning for the faces that would need Phong."""
    rep = choice.report
    rep.texels = {}
    warnings = []
    if rep.over_tolerance:
        warnings.append(
            f"Auto: {rep.over_tolerance} faces would need Phong to stay within the tolerance {rep.tolerance:g}, "
            "which vertex colours cannot store: they are Gouraud; use the texture target for Phong there")
    done = JobResult(rgb, None, warnings, auto_dict(rep, "VERTEX_COLORS"))
    done.auto_faces = choice.face_method
    return done


def _corners_materials(mesh, lights, viewer, job: Job) -> JobResult:
    """Vertex colours with several materials or a varying Cd: FLAT or
    GOURAUD per material (``pipelines.shade_corners_materials``); Auto
    chooses per face with the table's envelope, then each face's corners
    come from its method."""
    if job.materials.needs_viewer() and viewer is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")
    if job.mode != AUTO:
        return JobResult(pipelines.shade_corners_materials(mesh, job.mode, job.materials, lights, viewer,
                                                           job.normals, job.options))
    choice = auto.choose(mesh, job.estimate_material(), lights, viewer, job.tolerance, job.normals, job.options,
                         texels=None)
    flat = pipelines.shade_corners_materials(mesh, "FLAT", job.materials, lights, viewer, job.normals, job.options)
    gouraud = pipelines.shade_corners_materials(mesh, "GOURAUD", job.materials, lights, viewer, job.normals,
                                                job.options)
    use_flat = np.take(np.asarray(choice.face_method) == 0, mesh.corner_faces())
    rgb = np.where(use_flat[:, None], flat, gouraud)
    return _auto_corners_result(rgb, choice)


def bake(mesh, lights, viewer: Viewer | None, job: Job, progress=None, keep: bool = False) -> JobResult:
    """The texture of ``mesh`` (with its UV map) in UV space. ``progress``:
    as for ``bake.bake_texture`` (which raises ``bake.Cancelled``); ``keep``:
    the result keeps its surface samples for relighting (``baked.kept``)."""
    choice = None
    if job.mode == AUTO and mesh.uv is not None:
        # Per face the cheapest method within the tolerance, then one bake
        # with each face in its method. Without a UV map the bake below
        # stops with its own message.
        choice = auto.choose(mesh, job.estimate_material(), lights, viewer, job.tolerance, job.normals,
                             job.options, texels=auto.expected_texels(mesh, job.resolution))
    mode = bake_mod.MIXED if choice is not None else "FLAT" if job.mode == AUTO else job.mode
    baked = bake_mod.bake_texture(mesh, mode, job.material, lights, viewer, normals_method=job.normals,
                                  options=job.options, resolution=job.resolution, margin=job.margin,
                                  progress=progress, face_modes=None if choice is None else choice.face_method,
                                  keep=keep, materials=job.materials, mirror_scene=job.mirror_scene)
    stats = baked.stats
    warnings = list(stats.warnings)
    if stats.covered == 0:
        warnings.append("no texel centre lies inside a UV triangle: the UVs are degenerate or outside [0, 1]")
    report = None
    if choice is not None:
        choice.report.texels = dict(stats.mode_texels)
        report = auto_dict(choice.report, "TEXTURE")
    return JobResult(baked.image, None, warnings, report, stats=stats, baked=baked)


def render(objects, camera, lights, job: Job, progress=None, keep: bool = False) -> JobResult:
    """The camera view of ``objects`` (``render.SceneObject``, whose
    ``face_modes`` Auto sets) seen by ``camera`` (``camera.Camera``).
    ``keep``: the result keeps its surface samples for relighting."""
    mode, report = job.mode, None
    if mode == AUTO:
        report = auto_dict(choose_face_methods(objects, camera, lights, job), "RENDER")
        mode = render_mod.MIXED
    settings = render_mod.RenderSettings(mode, job.normals, job.interpolation, job.supersample, job.visibility,
                                         job.reflection_depth)
    res = render_mod.render(objects, camera, job.material, lights, job.options, settings, progress, keep=keep,
                            materials=job.materials, world_color=job.world_color)
    return JobResult(res.rgba, None, list(res.warnings), report, rendered=res)


def choose_face_methods(objects, camera, lights, job: Job) -> auto.AutoReport:
    """Auto for a render: per object, the cheapest method per face within the
    tolerance (``auto.choose`` with the object's expected pixel count, over
    the faces that face the camera), stored as its ``face_modes``, with the
    world geometry Auto built for the render to reuse; returns one report
    for all objects."""
    reports = []
    for so in objects:
        choice = auto.choose(so.mesh, job.estimate_material(), lights, camera.viewer(), job.tolerance, job.normals,
                             job.options, texels=auto.expected_pixels(so.mesh, camera), target="RENDER",
                             faces=auto.facing_faces(so.mesh, camera))
        so.face_modes = choice.face_method
        so.world = choice.world              # None: Phong everywhere, the render builds its own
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


def auto_dict(report: auto.AutoReport, target: str) -> dict:
    """The ``auto`` field of a report: the AutoReport (tolerance, counts of
    faces and texels per method, the reasons), the target and a summary line."""
    d = report.to_dict()
    d["target"] = target
    d["summary"] = auto_summary(report)
    return d


def auto_summary(report: auto.AutoReport) -> str:
    """One line: the faces (and texels) per method, and the tolerance."""
    c, t = report.counts, report.texels
    parts = []
    for name, label in (("FLAT", "flat"), ("GOURAUD", "Gouraud"), ("PHONG", "Phong")):
        if t:
            parts.append(f"{c.get(name, 0)} {label} ({t.get(name, 0)} texels)")
        else:
            parts.append(f"{c.get(name, 0)} {label}")
    return f"Auto (tol {report.tolerance:g}): faces " + ", ".join(parts)
