"""Seeing the result in the 3D View, and putting everything back.

Two ways to show a shade:

- ``SOLID``: the Solid view shows the mesh's active colour attribute
  (``View3DShading.color_type = 'VERTEX'``) with flat lighting, so the colours
  on screen are the ones Shading Lab computed (through the scene's view
  transform). The mesh's active colour attribute is switched to the result.
- ``MATERIAL``: an add-on-owned preview material shows the attribute (or the
  texture image) as emission, assigned at object level on every slot, and the
  3D views switch to Material Preview. The user's mesh materials are never
  touched: the slots are switched to ``link = 'OBJECT'``.

Everything that is changed is first recorded in a restorable form:

- per object, a JSON custom property ``shading_lab_restore`` (the previous
  active colour attribute, and per material slot its link and object-level
  material, and whether a slot had to be added). It lives in the .blend and
  follows Ctrl+Z together with the changes it describes;
- per screen, a JSON custom property ``shading_lab_view`` (each 3D view's
  previous shading type, colour type and lighting). Screens are UI data,
  which Blender's undo does not restore, so the record sits with them.

:func:`restore_all` puts every recorded value back exactly and removes the
records and any preview material that no longer has users.
"""

from __future__ import annotations

import json

import bpy

from ..lib_shading.lighting import ShadingError
from . import blender_io

OBJECT_KEY = "shading_lab_restore"
SCREEN_KEY = "shading_lab_view"
PREVIEW_PREFIX = "ShadingLab Preview"

SHOW_ITEMS = (
    ("SOLID", "Solid: Attribute", "Solid view coloured by the result attribute, with flat lighting"),
    ("MATERIAL", "Preview Material", "An add-on material that shows the result as emission (Material Preview)"),
)


# --------------------------------------------------------------------------- records

def _load(id_block, key):
    text = id_block.get(key)
    if not isinstance(text, str) or not text:
        return None
    try:
        return json.loads(text)
    except ValueError:
        return None


def _store(id_block, key, value):
    id_block[key] = json.dumps(value, sort_keys=True)


def has_records() -> bool:
    """True when something can be restored."""
    return any(OBJECT_KEY in o for o in bpy.data.objects) or any(SCREEN_KEY in s for s in bpy.data.screens)


def view3d_spaces():
    """``(screen, area_index, space_index, space)`` for every 3D view of every
    window's screen."""
    wm = bpy.context.window_manager
    seen = set()
    for window in (wm.windows if wm is not None else ()):
        screen = window.screen
        if screen is None or screen.name in seen:
            continue
        seen.add(screen.name)
        for ai, area in enumerate(screen.areas):
            if area.type != "VIEW_3D":
                continue
            for si, space in enumerate(area.spaces):
                if space.type == "VIEW_3D":
                    yield screen, ai, si, space


def _record_views(shading_type, color_type=None, light=None):
    """Switch every 3D view, recording first what it had (only once per view,
    so that a second Show keeps the user's original state)."""
    for screen, ai, si, space in view3d_spaces():
        records = _load(screen, SCREEN_KEY) or []
        if not any(r["area"] == ai and r["space"] == si for r in records):
            sh = space.shading
            records.append({"area": ai, "space": si, "type": sh.type, "color_type": sh.color_type,
                            "light": sh.light})
            _store(screen, SCREEN_KEY, records)
        sh = space.shading
        sh.type = shading_type
        if color_type is not None:
            sh.color_type = color_type
        if light is not None:
            sh.light = light
        for area in screen.areas:
            area.tag_redraw()


def _object_record(obj):
    rec = _load(obj, OBJECT_KEY)
    if rec is None:
        me = obj.data
        rec = {"mesh": me.name, "active_color": me.color_attributes.active_color_name or "", "slots": None,
               "added_slot": False}
    return rec


# --------------------------------------------------------------------------- show

def result_object(obj, attribute_name):
    """The object that holds the result: ``obj``, or the companion object
    Shading Lab made when modifiers changed the topology."""
    if obj.type == "MESH" and obj.data.attributes.get(attribute_name) is not None:
        return obj
    comp = bpy.data.objects.get(f"ShadingLab {obj.name}")
    if comp is not None and blender_io.is_owned(comp) and comp.data.attributes.get(attribute_name) is not None:
        return comp
    return obj


def show_solid(obj, attribute_name):
    """Solid view, colour from the attribute ``attribute_name`` of ``obj``."""
    me = obj.data
    if me.color_attributes.get(attribute_name) is None:
        raise ShadingError(f"'{obj.name}' has no colour attribute '{attribute_name}': shade it first")
    rec = _object_record(obj)
    _store(obj, OBJECT_KEY, rec)
    me.color_attributes.active_color_name = attribute_name
    _record_views("SOLID", "VERTEX", "FLAT")


def preview_material(attribute_name=None, image=None):
    """The add-on's emission material for an attribute or an image (made once)."""
    name = f"{PREVIEW_PREFIX} {image.name if image is not None else attribute_name}"
    mat = bpy.data.materials.get(name)
    if mat is not None and not blender_io.is_owned(mat):
        raise ShadingError(f"a material named '{name}' exists and was not made by Shading Lab: rename it")
    if mat is None:
        mat = bpy.data.materials.new(name)
        blender_io.mark_owned(mat, "material")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    tree = mat.node_tree
    tree.nodes.clear()
    out = tree.nodes.new("ShaderNodeOutputMaterial")
    out.location = (300, 0)
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.location = (100, 0)
    emission.inputs["Strength"].default_value = 1.0
    if image is not None:
        src = tree.nodes.new("ShaderNodeTexImage")
        src.image = image
        src.interpolation = "Linear"
        colour = src.outputs["Color"]
    else:
        src = tree.nodes.new("ShaderNodeAttribute")
        src.attribute_type = "GEOMETRY"
        src.attribute_name = attribute_name
        colour = src.outputs["Color"]
    src.location = (-200, 0)
    tree.links.new(colour, emission.inputs["Color"])
    tree.links.new(emission.outputs["Emission"], out.inputs["Surface"])
    # The Solid view's "Material" colour follows the diffuse colour: keep it neutral.
    mat.diffuse_color = (1.0, 1.0, 1.0, 1.0)
    return mat


def show_material(obj, attribute_name=None, image=None):
    """Assign the preview material at object level on every slot of ``obj``."""
    if image is None and obj.data.attributes.get(attribute_name) is None:
        raise ShadingError(f"'{obj.name}' has no attribute '{attribute_name}': shade it first")
    mat = preview_material(attribute_name, image)
    rec = _object_record(obj)
    if rec["slots"] is None:
        if len(obj.material_slots) == 0:
            obj.data.materials.append(None)
            rec["added_slot"] = True
        slots = []
        for slot in obj.material_slots:
            link = slot.link
            slot.link = "OBJECT"
            slots.append({"link": link, "object_material": slot.material.name if slot.material else ""})
        rec["slots"] = slots
    _store(obj, OBJECT_KEY, rec)
    for slot in obj.material_slots:
        slot.link = "OBJECT"
        slot.material = mat
    _record_views("MATERIAL")


def show_result(context, obj, mode: str, params=None):
    """Show the last result of ``obj`` (vertex colours or texture) in the
    3D views; ``params`` (a ``ShadeParams``) defaults to the scene settings.
    Returns how it is shown. Raises :class:`ShadingError` when there is
    nothing to show."""
    params = params or context.scene.shading_lab.to_params()
    if obj is None or obj.type != "MESH":
        raise ShadingError("select the shaded mesh object to show its result")
    if params.target == "RENDER":
        raise ShadingError("the render target is an image: see 'ShadingLab Render' in an Image Editor")
    if params.target == "TEXTURE":
        name = params.image_name or f"ShadingLab {obj.name}"
        image = bpy.data.images.get(name)
        if image is None:
            raise ShadingError(f"no image '{name}' yet: shade '{obj.name}' into a texture first")
        show_material(obj, image=image)
        return "MATERIAL"
    holder = result_object(obj, params.attribute_name)
    if mode == "MATERIAL":
        show_material(holder, attribute_name=params.attribute_name)
    else:
        show_solid(holder, params.attribute_name)
    return mode


# --------------------------------------------------------------------------- restore

def restore_object(obj) -> list[str]:
    """Put back what :func:`show_solid` / :func:`show_material` changed on
    ``obj``; returns warnings for anything that could not be restored."""
    rec = _load(obj, OBJECT_KEY)
    warnings = []
    if rec is None:
        return warnings
    me = obj.data
    used = set()
    if rec.get("slots") is not None:
        slots = rec["slots"]
        if len(obj.material_slots) != len(slots):
            warnings.append(f"'{obj.name}': the material slots changed since Show, restored what matches")
        for slot, srec in zip(obj.material_slots, slots):
            if slot.link == "OBJECT" and slot.material is not None:
                used.add(slot.material.name)
            slot.link = "OBJECT"
            slot.material = bpy.data.materials.get(srec["object_material"]) if srec["object_material"] else None
            slot.link = srec["link"]
        if rec.get("added_slot"):
            if len(me.materials) == 1 and me.materials[0] is None:
                me.materials.clear()  # clear() also resizes the objects' slots
            else:
                warnings.append(f"'{obj.name}': the slot Shading Lab added now holds a material: kept")
    active = rec.get("active_color", "")
    if me is not None and hasattr(me, "color_attributes"):
        if active and me.color_attributes.get(active) is None:
            warnings.append(f"'{obj.name}': the colour attribute '{active}' no longer exists")
        else:
            me.color_attributes.active_color_name = active
    del obj[OBJECT_KEY]
    for name in used:
        mat = bpy.data.materials.get(name)
        if mat is not None and blender_io.is_owned(mat) and mat.users == 0:
            bpy.data.materials.remove(mat)
    return warnings


def restore_views() -> None:
    for screen in bpy.data.screens:
        records = _load(screen, SCREEN_KEY)
        if records is None:
            if SCREEN_KEY in screen:
                del screen[SCREEN_KEY]
            continue
        for r in records:
            if r["area"] >= len(screen.areas):
                continue
            area = screen.areas[r["area"]]
            if r["space"] >= len(area.spaces) or area.spaces[r["space"]].type != "VIEW_3D":
                continue
            sh = area.spaces[r["space"]].shading
            sh.type = r["type"]
            sh.color_type = r["color_type"]
            sh.light = r["light"]
            area.tag_redraw()
        del screen[SCREEN_KEY]


def restore_all() -> list[str]:
    warnings = []
    for obj in bpy.data.objects:
        if OBJECT_KEY in obj:
            warnings += restore_object(obj)
    restore_views()
    for mat in list(bpy.data.materials):
        if mat.name.startswith(PREVIEW_PREFIX) and blender_io.is_owned(mat) and mat.users == 0:
            bpy.data.materials.remove(mat)
    return warnings


# --------------------------------------------------------------------------- operators

class SHADINGLAB_OT_show_result(bpy.types.Operator):
    """Show the Shading Lab result of the active object in the 3D views (undo, or Restore, puts things back)"""

    bl_idname = "shading_lab.show_result"
    bl_label = "Show Result"
    bl_options = {"REGISTER", "UNDO"}

    mode: bpy.props.EnumProperty(name="Show As", items=SHOW_ITEMS, default="SOLID")

    @classmethod
    def poll(cls, context):
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            cls.poll_message_set("Select the shaded mesh object")
            return False
        return True

    def invoke(self, context, event):
        if not self.properties.is_property_set("mode"):
            self.mode = context.scene.shading_lab.show_mode
        return self.execute(context)

    def execute(self, context):
        try:
            shown = show_result(context, context.active_object, self.mode)
        except ShadingError as err:
            self.report({"ERROR"}, str(err))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Showing the result ({shown.title()}); Restore puts the view back")
        return {"FINISHED"}


class SHADINGLAB_OT_restore_view(bpy.types.Operator):
    """Put back the viewport shading, active colour attributes and material slots that Show Result changed"""

    bl_idname = "shading_lab.restore_view"
    bl_label = "Restore"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not has_records():
            cls.poll_message_set("Nothing to restore: Show Result has not changed anything")
            return False
        return True

    def execute(self, context):
        for warning in restore_all():
            self.report({"WARNING"}, warning)
        self.report({"INFO"}, "Restored the view and materials")
        return {"FINISHED"}


classes = (SHADINGLAB_OT_show_result, SHADINGLAB_OT_restore_view)
register, unregister = bpy.utils.register_classes_factory(classes)
