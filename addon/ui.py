"""The 3D View sidebar: Shading Lab tab.

- Shading Lab (main): presets in the header, mode, target, Shade, live
  update, show/restore the result.
- Coefficients: Ka, Kd, Ks, shininess, the colours, the specular model.
- Lights: normals, attenuation, units, which lights, each light's
  intensity (and Use when lights are picked), the viewer.
- Output: the target's own options (attribute; image, resolution, margin;
  supersample, interpolation).
- Last Run: time, triangles, pixels, the memory kept for live relighting,
  what Auto chose, warnings, error.
- Material: the active object's active material's Shading Lab settings
  (also in the Properties editor's Material tab).

An option that does not apply is drawn in a row with ``enabled = False``
and a label that gives the reason (:mod:`.availability`).
"""

import bpy

from . import availability as av
from . import materials, relight
from .presets import SHADINGLAB_MT_presets
from .viewport import has_records

LIGHT_ICONS = {"POINT": "LIGHT_POINT", "SUN": "LIGHT_SUN", "SPOT": "LIGHT_SPOT", "AREA": "LIGHT_AREA"}


def reason(layout, text, icon="INFO"):
    """A greyed-out row's explanation, over as many label rows as the
    sidebar's width needs (:func:`fit_lines`): Blender cuts a label that is
    too long in its middle."""
    col = layout.column(align=True)
    for i, line in enumerate(fit_lines(text)):
        col.row().label(text=line, icon=icon if i == 0 else "BLANK1")
    return col


# Beside a label's text: the panel's and a box's margins, the icon, the
# sidebar's tab column, in UI units (20 px at scale 1), and a safety factor.
_LABEL_MARGIN_UNITS = 5.0
_LABEL_SAFETY = 0.92


def fit_lines(text, context=None, chars=None):
    """``text`` split at spaces into lines that fit the current region's
    width, measured with the UI font (``blf``). Without a region to draw in
    (background mode, the tests' recording layout) lines of ``chars``
    characters, or the text as one line if ``chars`` is None.
    """
    context = context or bpy.context
    region = getattr(context, "region", None)
    if bpy.app.background or region is None or region.width <= 1:
        if chars is None:
            return [text]

        def too_long(trial):
            return len(trial) > chars
    else:
        import blf

        prefs = context.preferences
        scale = prefs.system.ui_scale
        blf.size(0, prefs.ui_styles[0].widget.points * scale)
        room = (region.width - _LABEL_MARGIN_UNITS * 20 * scale) * _LABEL_SAFETY

        def too_long(trial):
            return blf.dimensions(0, trial)[0] > room
    return av.wrap_words(text, too_long) or [""]


def scene_lights(scene):
    return [o for o in scene.objects if o.type == "LIGHT"]


class _SidebarPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Shading Lab"


class SHADINGLAB_PT_main(_SidebarPanel, bpy.types.Panel):
    bl_label = "Shading Lab"
    bl_idname = "SHADINGLAB_PT_main"

    def draw_header_preset(self, context):
        self.layout.menu(SHADINGLAB_MT_presets.__name__, text=SHADINGLAB_MT_presets.bl_label, icon="PRESET")

    def draw(self, context):
        layout = self.layout
        scene = context.scene
        settings = scene.shading_lab

        layout.row().prop(settings, "mode", expand=True)
        if settings.mode == "AUTO":
            layout.prop(settings, "tolerance")
        layout.prop(settings, "target", text="Target")
        problem = av.phong_vertex(settings)
        if problem:
            reason(layout, problem, "ERROR")

        blocker = av.object_problem(context.active_object) or av.settings_problem(scene)
        row = layout.row()
        row.scale_y = 1.4
        if blocker:
            row.enabled = False
        row.operator("shading_lab.shade", text="Shade", icon="SHADING_RENDERED")
        if blocker and blocker != problem:
            reason(layout, blocker, "ERROR")

        layout.prop(settings, "live_update", icon="FILE_REFRESH")

        box = layout.box()
        row = box.row(align=True)
        row.prop(settings, "show_after_shade", text="Show After Shade")
        # The display mode on a row of its own: beside Show and Restore, at the
        # sidebar's default width, Blender cut its name ("Solid: At…").
        box.row(align=True).prop(settings, "show_mode", text="")
        row = box.row(align=True)
        show = row.row(align=True)
        if settings.target == "RENDER":
            show.enabled = False
        show.operator("shading_lab.show_result", text="Show", icon="HIDE_OFF")
        restore = row.row(align=True)
        if not has_records():
            restore.enabled = False
        restore.operator("shading_lab.restore_view", text="Restore", icon="LOOP_BACK")
        if settings.target == "RENDER":
            reason(box, "The render is an image: see it in an Image Editor")
        vt = scene.view_settings.view_transform
        if vt != "Standard":
            reason(box, f"View transform '{vt}' alters the colours on screen")


class SHADINGLAB_PT_coefficients(_SidebarPanel, bpy.types.Panel):
    bl_label = "Coefficients"
    bl_idname = "SHADINGLAB_PT_coefficients"
    bl_parent_id = "SHADINGLAB_PT_main"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        scene = context.scene
        settings = scene.shading_lab

        col = layout.column(align=True)
        col.prop(settings, "ka")
        col.prop(settings, "kd")
        col.prop(settings, "ks")
        problem = av.needs_camera(scene, settings)
        if problem:
            reason(layout, problem, "ERROR")

        spec = layout.column()
        if settings.ks == 0:
            spec.enabled = False
        spec.prop(settings, "shininess")
        spec.prop(settings, "specular_color")
        spec.prop(settings, "specular_model")
        if settings.ks == 0:
            reason(layout, av.NO_SPECULAR)

        mirror = layout.column()
        mirror.prop(settings, "kr")
        # "Reflection Depth" is cut at the sidebar's default width; the tooltip keeps the full name.
        mirror.prop(settings, "reflection_depth", text="Mirror Depth")   # also for materials with a Kr of their own

        col = layout.column()
        col.prop(settings, "base_color")
        col.prop(settings, "ambient_color")

        invalid = av.invalid_value(settings)
        if invalid:
            reason(layout, invalid, "ERROR")


class SHADINGLAB_PT_lights(_SidebarPanel, bpy.types.Panel):
    bl_label = "Lights and Normals"
    bl_idname = "SHADINGLAB_PT_lights"
    bl_parent_id = "SHADINGLAB_PT_main"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        scene = context.scene
        settings = scene.shading_lab
        physical = settings.units == "PHYSICAL"

        row = layout.row()
        if settings.mode == "FLAT":
            row.enabled = False
        row.prop(settings, "normals")
        if settings.mode == "FLAT":
            reason(layout, av.FLAT_NORMALS)

        layout.prop(settings, "units")
        row = layout.row()
        if physical:
            row.enabled = False
        row.prop(settings, "attenuation")
        if physical:
            reason(layout, av.PHYSICAL_ATTENUATION)

        layout.prop(settings, "shadows")
        row = layout.row()
        row.enabled = settings.shadows == "RAY_TRACED"
        row.prop(settings, "area_samples", text="Area Samples")  # the full name is cut at the default width
        layout.prop(settings, "lights")
        lights = scene_lights(scene)
        if not lights:
            reason(layout, "No lights: only the ambient term is shaded", "ERROR")
        picked = settings.lights == "PICKED"
        box = layout.box() if lights else None
        for obj in lights:
            data = obj.data
            col = box.column(align=True)
            head = col.row(align=True)
            use = head.row(align=True)
            if not picked:
                use.enabled = False
            use.prop(data.shading_lab, "use", text="")
            head.label(text=obj.name if obj.visible_get() else f"{obj.name} (hidden)",
                       icon=LIGHT_ICONS.get(data.type, "LIGHT"))
            value = col.row(align=True)
            if physical:
                value.prop(data, "energy", text="Power" if data.type != "SUN" else "Strength")
                sub = col.row()
                sub.enabled = False
                sub.prop(data.shading_lab, "intensity")
                if data.type == "AREA":
                    reason(col, av.PHYSICAL_AREA, "ERROR")
            else:
                value.prop(data.shading_lab, "intensity")
        if lights and not picked:
            reason(layout, av.ALL_VISIBLE)
        if lights and physical:
            reason(layout, av.PHYSICAL_INTENSITY)

        cam = scene.camera
        if cam is not None:
            reason(layout, f"Viewer: camera '{cam.name}'", "CAMERA_DATA")
        else:
            reason(layout, "No camera: Ks must be 0" if settings.ks > 0 else "No camera (not needed: Ks is 0)",
                   "ERROR" if settings.ks > 0 else "INFO")


class SHADINGLAB_PT_output(_SidebarPanel, bpy.types.Panel):
    bl_label = "Output"
    bl_idname = "SHADINGLAB_PT_output"
    bl_parent_id = "SHADINGLAB_PT_main"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        scene = context.scene
        settings = scene.shading_lab
        target = settings.target

        if target == "VERTEX_COLORS":
            layout.prop(settings, "attribute_name")
        else:
            layout.prop(settings, "image_name")
        layout.prop(settings, "overwrite")
        layout.prop(settings, "ignore_memory_limit")

        if target == "TEXTURE":
            layout.prop(settings, "resolution")
            layout.prop(settings, "margin")
            obj = context.active_object
            if obj is not None and obj.type == "MESH" and len(obj.data.uv_layers) == 0:
                reason(layout, av.NO_UV, "ERROR")
        if target == "RENDER":
            layout.prop(settings, "supersample")
            layout.prop(settings, "visibility")
            if scene.camera is None:
                reason(layout, av.RENDER_NO_CAMERA, "ERROR")
        row = layout.row()
        why = None
        if target != "RENDER":
            why = av.RENDER_ONLY
        elif settings.mode == "FLAT":
            why = av.FLAT_INTERPOLATION
        if why:
            row.enabled = False
        row.prop(settings, "interpolation")
        if why:
            reason(layout, why)


class SHADINGLAB_PT_last_run(_SidebarPanel, bpy.types.Panel):
    bl_label = "Last Run"
    bl_idname = "SHADINGLAB_PT_last_run"
    bl_parent_id = "SHADINGLAB_PT_main"

    def draw(self, context):
        layout = self.layout
        s = context.scene.shading_lab
        if s.last_error:
            col = layout.column()
            col.alert = True
            for i, line in enumerate(_wrap(s.last_error)):
                col.label(text=line, icon="ERROR" if i == 0 else "BLANK1")
        if not s.last_object:
            layout.label(text="Not shaded yet")
            return
        col = layout.column(align=True)
        col.label(text=f"Object: {s.last_object}", icon="OBJECT_DATA")
        col.label(text=f"Time: {s.last_seconds:.3f} s", icon="TIME")
        col.label(text=f"Triangles: {s.last_triangles:,}", icon="MESH_DATA")
        col.label(text=f"Pixels: {s.last_pixels:,}", icon="IMAGE_DATA")
        if s.last_rays:
            col.label(text=s.last_rays, icon="LIGHT")
        kept = relight.kept_bytes()
        if kept:
            col.label(text=f"Kept for relighting: {kept / 2**20:.1f} MB", icon="MEMORY")
        if s.last_auto:
            for i, line in enumerate(_wrap(s.last_auto)):
                col.label(text=line, icon="AUTO" if i == 0 else "BLANK1")
        if s.last_warnings:
            for warning in s.last_warnings.split("; "):
                for i, line in enumerate(_wrap(warning)):
                    col.label(text=line, icon="ERROR" if i == 0 else "BLANK1")
        else:
            col.label(text="No warnings", icon="CHECKMARK")


def draw_material(layout, mat):
    """A material's Shading Lab settings (``material.shading_lab``), or why
    there are none; what does not apply greyed out with its reason."""
    s = materials.settings_of(mat)
    if s is None:
        reason(layout, "No material: the faces use the scene settings")
        return
    layout.use_property_split = True
    layout.use_property_decorate = False
    layout.prop(s, "use_scene_settings")
    body = layout.column()
    if s.use_scene_settings:
        body.enabled = False
    col = body.column(align=True)
    col.prop(s, "ka")
    col.prop(s, "kd")
    col.prop(s, "ks")
    spec = body.column()
    if s.ks == 0:
        spec.enabled = False
    spec.prop(s, "shininess")
    spec.prop(s, "specular_color")
    body.prop(s, "kr")
    body.prop(s, "base_color_from")
    colour = body.column()
    if s.base_color_from != "SETTING":
        colour.enabled = False
    colour.prop(s, "base_color")
    attr = body.column()
    if s.base_color_from != "ATTRIBUTE":
        attr.enabled = False
    attr.prop(s, "attribute_name")
    if s.use_scene_settings:
        reason(layout, "Uses the scene's coefficients and base colour")
    elif s.base_color_from == "IMAGE":
        problems = []
        node = materials.image_node(mat, problems)
        if node is not None and node.image is None:
            problems.append("The Image Texture node has no image")
        for problem in problems:
            for i, line in enumerate(_wrap(problem)):
                reason(layout, line, "ERROR" if i == 0 else "BLANK1")
        if node is not None and node.image is not None:
            uv = materials.node_uv_map(node, [], mat) or "the active render UV map"
            reason(layout, f"Image '{node.image.name}', {uv}")


class SHADINGLAB_PT_material(_SidebarPanel, bpy.types.Panel):
    bl_label = "Material"
    bl_idname = "SHADINGLAB_PT_material"
    bl_parent_id = "SHADINGLAB_PT_main"

    def draw(self, context):
        obj = context.active_object
        mat = obj.active_material if obj is not None else None
        if mat is not None:
            self.layout.label(text=mat.name, icon="MATERIAL")
        draw_material(self.layout, mat)


class SHADINGLAB_PT_material_properties(bpy.types.Panel):
    """The same settings in the Properties editor's Material tab."""

    bl_label = "Shading Lab"
    bl_idname = "SHADINGLAB_PT_material_properties"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return getattr(context, "material", None) is not None

    def draw(self, context):
        draw_material(self.layout, context.material)


def _wrap(text, width=48):
    """Split a long message into sidebar-sized lines: as many as the
    sidebar's width holds (:func:`fit_lines`), or ``width`` characters
    where there is no region to measure."""
    return fit_lines(text, chars=width)


classes = (SHADINGLAB_PT_main, SHADINGLAB_PT_coefficients, SHADINGLAB_PT_lights, SHADINGLAB_PT_output,
           SHADINGLAB_PT_last_run, SHADINGLAB_PT_material, SHADINGLAB_PT_material_properties)
register, unregister = bpy.utils.register_classes_factory(classes)
