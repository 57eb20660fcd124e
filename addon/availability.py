"""Which options apply, and why not: shared by the panel (greyed-out rows
with a reason) and the operators' ``poll`` (``poll_message_set``).

The messages are short enough for the sidebar and say what to do.
"""

from __future__ import annotations

from ..lib_shading.lighting import ShadingError

PHONG_VERTEX = "Phong is per pixel: use the Texture or Render target"
NO_CAMERA = "Ks > 0 needs a camera: add one, or set Ks to 0"
NO_SPECULAR = "No specular term: Ks is 0"
FLAT_NORMALS = "Flat uses the face normal"
PHYSICAL_ATTENUATION = "Physical units are always inverse-square"
PHYSICAL_INTENSITY = "Physical units use each light's Power/Strength"
PHYSICAL_AREA = "Area lights are not matched to Cycles in Physical units"
ALL_VISIBLE = "Lights: All Visible uses every visible light"
RENDER_ONLY = "Interpolation applies to camera renders"
FLAT_INTERPOLATION = "Flat shading has nothing to interpolate"
NO_UV = "The mesh has no UV map: UV > Smart UV Project"
RENDER_NO_CAMERA = "The render target needs a camera"
SCENE_NO_CAMERA = "The scene needs a camera"
NO_MESH = "Select a mesh object to shade"
EDIT_MODE = "Switch to Object Mode (Tab) to shade"


def phong_vertex(settings) -> str | None:
    return PHONG_VERTEX if settings.mode == "PHONG" and settings.target == "VERTEX_COLORS" else None


def needs_camera(scene, settings) -> str | None:
    return NO_CAMERA if settings.ks > 0 and scene.camera is None else None


def invalid_value(settings) -> str | None:
    """The first out-of-range setting (spec 1: rejected, never clamped)."""
    try:
        params = settings.to_params()
        params.mode, params.target = "FLAT", "VERTEX_COLORS"  # the combination is checked apart
        params.validate()
    except ShadingError as err:
        return str(err)
    return None


def settings_problem(scene) -> str | None:
    """Why a shade with the scene's settings cannot run, or None."""
    settings = scene.shading_lab
    return phong_vertex(settings) or invalid_value(settings) or needs_camera(scene, settings)


def object_problem(obj) -> str | None:
    if obj is None or obj.type != "MESH":
        return NO_MESH
    if obj.mode == "EDIT":
        return EDIT_MODE
    return None


def in_sidebar(context) -> bool:
    """True when called from a 3D View's sidebar (the Shading Lab panel),
    where a shade uses exactly the scene's settings."""
    area, region = getattr(context, "area", None), getattr(context, "region", None)
    return area is not None and region is not None and area.type == "VIEW_3D" and region.type == "UI"


def shade_problem(context) -> str | None:
    """The reason the Shade button is off, or None.

    The object checks always apply. The settings checks apply from the
    sidebar only: from a script the operator's own properties override the
    scene settings (``bpy.ops.shading_lab.shade(ks=0)``), so they are checked
    when it runs, with the same messages, instead of in ``poll``.
    """
    problem = object_problem(context.active_object)
    if problem is None and in_sidebar(context):
        problem = settings_problem(context.scene)
    return problem


class NeedsSceneCamera:
    """Mixin for the operators that render through the scene camera (compare,
    reference render): their ``poll`` says so when there is none."""

    @classmethod
    def poll(cls, context):
        if context.scene.camera is None:
            cls.poll_message_set(SCENE_NO_CAMERA)
            return False
        return True


def wrap_words(text: str, too_long) -> list:
    """``text`` split greedily at spaces into lines, each as long as
    ``too_long(line)`` allows (a single word longer than that stands alone
    on its line). An empty text gives no line."""
    lines, line = [], ""
    for word in text.split():
        trial = f"{line} {word}".strip()
        if line and too_long(trial):
            lines.append(line)
            line = word
        else:
            line = trial
    if line:
        lines.append(line)
    return lines
