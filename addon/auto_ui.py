"""Auto mode in the UI: a sub-panel of the Shading Lab panel that
analyses the active mesh and shows what Auto would choose per face and why.

The analysis reads the evaluated mesh, the scene's lights and camera and the
current settings (the tolerance is ``scene.shading_lab.tolerance``, the one
that Shade in Auto mode uses); it changes no data (the report lives on the window
manager, not in the .blend). The numeric work is :mod:`lib_shading.auto`.
"""

from __future__ import annotations

import json

import bpy

from ..lib_shading import auto
from ..lib_shading.lighting import ShadingError
from . import availability as av
from . import blender_io


def analyse(context, obj, tolerance: float) -> dict:
    scene = context.scene
    params = scene.shading_lab.to_params()
    depsgraph = context.evaluated_depsgraph_get()
    with blender_io.EvaluatedMesh(obj, depsgraph) as (mesh, _me):
        # The texel or pixel estimate that Shade in Auto mode uses for this target.
        faces = None
        if params.target == "TEXTURE":
            texels = auto.expected_texels(mesh, params.resolution)
        elif params.target == "RENDER":
            from .render import camera_from_scene

            camera = camera_from_scene(scene, depsgraph)
            texels = auto.expected_pixels(mesh, camera)
            faces = auto.facing_faces(mesh, camera)
        else:
            texels = None
        lights = blender_io.scene_lights(scene, depsgraph, params.units, params.lights)
        viewer = blender_io.scene_viewer(scene, depsgraph)
        choice = auto.choose(mesh, params.material(), lights, viewer, tolerance, params.normals, params.options(),
                             texels=texels, target="RENDER" if params.target == "RENDER" else "TEXTURE", faces=faces)
    report = choice.report.to_dict()
    report["object"] = obj.name
    report["target"] = params.target
    return report


class SHADINGLAB_OT_auto_analyse(bpy.types.Operator):
    """Estimate per face the cheapest method within the tolerance (changes no data)"""

    bl_idname = "shading_lab.auto_analyse"
    bl_label = "Analyse"
    bl_options = {"REGISTER"}

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        return obj is not None and obj.type == "MESH" and obj.mode != "EDIT"

    def execute(self, context):
        obj = context.active_object
        wm = context.window_manager
        try:
            report = analyse(context, obj, context.scene.shading_lab.tolerance)
        except (ShadingError, ValueError) as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        wm.shading_lab_auto_report = json.dumps(report)
        self.report({"INFO"}, auto.AutoReport(**{k: report[k] for k in (
            "tolerance", "faces", "counts")}, reason=report["reason"]).summary())
        return {"FINISHED"}


def draw_report(layout, report: dict) -> None:
    c = report.get("counts", {})
    col = layout.column(align=True)
    col.label(text=f"{report.get('object', '')}: {report.get('object_method', '').lower()}")
    for name in auto.METHODS:
        col.label(text=f"{name.capitalize()}: {c.get(name, 0)} faces", icon="DOT")
    col.label(text=f"Highlight half-width {report.get('highlight_half_width_deg', 0):.1f} deg")
    col.label(text=f"Faces' normal spread {report.get('median_normal_spread_deg', 0):.1f} deg (median)")
    box = layout.box()
    for name in auto.METHODS:
        why = report.get("reasons", {}).get(name)
        if why:
            _wrapped(box, f"{name.capitalize()}: {why}")
    if report.get("object_method") != "MIXED":
        _wrapped(box, report.get("reason", ""))


def _wrapped(layout, text: str, width: int = 44) -> None:
    col = layout.column(align=True)
    for line in av.wrap_words(text, lambda trial: len(trial) > width):
        col.label(text=line)


class SHADINGLAB_PT_auto(bpy.types.Panel):
    bl_label = "Auto"
    bl_idname = "SHADINGLAB_PT_auto"
    bl_parent_id = "SHADINGLAB_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shading Lab"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.prop(context.scene.shading_lab, "tolerance", text="Tolerance")
        row.operator(SHADINGLAB_OT_auto_analyse.bl_idname, text="", icon="VIEWZOOM")
        text = context.window_manager.shading_lab_auto_report
        if text:
            try:
                draw_report(layout, json.loads(text))
            except (ValueError, TypeError):
                pass


_classes = (SHADINGLAB_OT_auto_analyse, SHADINGLAB_PT_auto)


def register():
    bpy.types.WindowManager.shading_lab_auto_report = bpy.props.StringProperty(options={"SKIP_SAVE"})
    for cls in _classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
    del bpy.types.WindowManager.shading_lab_auto_report
