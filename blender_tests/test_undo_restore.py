"""Undo and Restore.

Undo runs in the bpy module in background mode: ``bpy.ops.ed.undo_push``
and ``bpy.ops.ed.undo``/``redo`` work on the global undo stack (memfile
undo). ``ed.undo``'s poll is False until there is a step before the active
one. An operator called from Python pushes no undo step of its own unless
asked: ``WM_operator_call_py`` (Blender's
``source/blender/windowmanager/intern/wm_event_system.cc``) raises
``wm->op_undo_depth`` "so Python never triggers undo" when ``is_undo`` is
false, the default for ``bpy.ops`` calls. Passing it,
``bpy.ops.shading_lab.shade('EXEC_DEFAULT', True)``, runs the operator as a
button press does: the step named after the operator is pushed when it
finishes (``bl_options = {'REGISTER', 'UNDO'}``). After an undo every Python
reference to an ID is stale, so the tests look data up by name again.

Restore: :mod:`addon.viewport` records what Show Result changes and puts it
back; the tests compare a snapshot of everything it could touch.
"""

import json

import numpy as np
import bpy
import pytest


UI = ("EXEC_DEFAULT", True)  # call as the UI does: with the operator's own undo step


def sphere():
    return bpy.data.objects["Sphere"]


def colours(obj, name="ShadingLab"):
    attr = obj.data.attributes[name]
    out = np.empty(len(attr.data) * 4, dtype=np.float32)
    attr.data.foreach_get("color", out)
    return out


@pytest.fixture
def scene(empty_scene):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8)
    bpy.ops.object.light_add(type="POINT", location=(4, -4, 3))
    bpy.ops.object.camera_add(location=(0, -8, 0), rotation=(1.5708, 0, 0))
    empty_scene.camera = bpy.context.active_object
    bpy.context.view_layer.objects.active = sphere()
    s = empty_scene.shading_lab
    s.mode, s.target = "GOURAUD", "VERTEX_COLORS"
    return empty_scene


def test_undo_removes_and_redo_restores_the_attribute(scene):
    names_before = sorted(a.name for a in sphere().data.attributes)
    bpy.ops.ed.undo_push(message="before shade")
    assert bpy.ops.shading_lab.shade(*UI) == {"FINISHED"}
    shaded = colours(sphere())
    assert "ShadingLab" in sphere().data.attributes

    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert "Sphere" in bpy.data.objects, "undo went past the shade's own step"
    assert sorted(a.name for a in sphere().data.attributes) == names_before

    assert bpy.ops.ed.redo() == {"FINISHED"}
    assert np.array_equal(colours(sphere()), shaded)


def test_undo_restores_the_previous_colours(scene):
    bpy.ops.ed.undo_push(message="start")
    assert bpy.ops.shading_lab.shade(*UI) == {"FINISHED"}
    first = colours(sphere())
    assert bpy.ops.shading_lab.shade(*UI, kd=0.2, ks=0.0) == {"FINISHED"}
    assert not np.array_equal(colours(sphere()), first)
    assert bpy.ops.ed.undo() == {"FINISHED"}
    assert np.array_equal(colours(sphere()), first)
    # (``scene`` is stale after the undo: look it up again.)
    assert bpy.context.scene.shading_lab.kd == pytest.approx(0.7)  # the override never touched the setting


# --------------------------------------------------------------------------- restore

def snapshot():
    """Everything Show Result may change, as plain data."""
    objects = {}
    for obj in bpy.data.objects:
        if obj.type != "MESH":
            continue
        slots = []
        for slot in obj.material_slots:
            slots.append((slot.link, slot.material.name if slot.material else None))
        me = obj.data
        objects[obj.name] = {
            "slots": slots,
            "object_materials": _object_level_materials(obj),
            "mesh_materials": [m.name if m else None for m in me.materials],
            "active_color": me.color_attributes.active_color_name,
            "render_color": me.color_attributes.render_color_index,
            "attributes": sorted((a.name, a.domain, a.data_type) for a in me.attributes),
            "keys": sorted(obj.keys()),
        }
    views = []
    for screen in bpy.data.screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    sh = space.shading
                    views.append((screen.name, sh.type, sh.color_type, sh.light))
    return {
        "objects": objects,
        "views": views,
        "screen_keys": sorted((s.name, tuple(s.keys())) for s in bpy.data.screens),
        "materials": sorted(m.name for m in bpy.data.materials),
    }


def _object_level_materials(obj):
    """Each slot's object-level material, read without changing anything
    (the object's ``material_slots`` only show the linked one)."""
    out = []
    for i, slot in enumerate(obj.material_slots):
        if slot.link == "OBJECT":
            out.append(slot.material.name if slot.material else None)
        else:
            out.append("(data link)")
    return out


@pytest.fixture
def dressed(scene):
    """The user's own look: two material slots (one data-linked, one
    object-linked), an own colour attribute, a second object sharing the
    mesh, and 3D views in Material Preview with random colours."""
    obj = sphere()
    me = obj.data
    user_mat, obj_mat = bpy.data.materials.new("UserMat"), bpy.data.materials.new("ObjMat")
    me.materials.append(user_mat)
    me.materials.append(None)
    obj.material_slots[1].link = "OBJECT"
    obj.material_slots[1].material = obj_mat
    mine = me.color_attributes.new("UserColors", "BYTE_COLOR", "POINT")
    me.color_attributes.active_color = mine
    twin = bpy.data.objects.new("Twin", me)
    scene.collection.objects.link(twin)
    spaces = 0
    for screen in bpy.data.screens:
        for area in screen.areas:
            for space in area.spaces:
                if space.type == "VIEW_3D":
                    space.shading.type = "SOLID"
                    space.shading.color_type = "RANDOM"
                    space.shading.light = "MATCAP"
                    spaces += 1
    assert spaces, "no 3D View in the startup screens"
    bpy.context.view_layer.objects.active = obj
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    return scene


def current_views():
    vp = [s for s in bpy.context.screen.areas if s.type == "VIEW_3D"]
    return [a.spaces.active.shading for a in vp]


def test_show_solid_then_restore_leaves_the_scene_as_before(dressed):
    before = snapshot()
    assert bpy.ops.shading_lab.show_result(mode="SOLID") == {"FINISHED"}
    assert sphere().data.color_attributes.active_color_name == "ShadingLab"
    assert all((v.type, v.color_type, v.light) == ("SOLID", "VERTEX", "FLAT") for v in current_views())
    record = json.loads(sphere()["shading_lab_restore"])
    assert record["active_color"] == "UserColors"
    assert snapshot() != before
    assert bpy.ops.shading_lab.restore_view() == {"FINISHED"}
    assert snapshot() == before
    with pytest.raises(RuntimeError, match="Nothing to restore"):
        bpy.ops.shading_lab.restore_view()


def test_show_material_then_restore_leaves_the_scene_as_before(dressed):
    before = snapshot()
    assert bpy.ops.shading_lab.show_result(mode="MATERIAL") == {"FINISHED"}
    obj = sphere()
    preview = [m for m in bpy.data.materials if m.name.startswith("ShadingLab Preview")]
    assert len(preview) == 1
    assert [s.material for s in obj.material_slots] == [preview[0], preview[0]]
    assert all(s.link == "OBJECT" for s in obj.material_slots)
    # The user's mesh materials, and the twin sharing the mesh, are untouched.
    assert [m.name if m else None for m in obj.data.materials] == ["UserMat", None]
    assert bpy.data.objects["Twin"].material_slots[0].material.name == "UserMat"
    assert all(v.type == "MATERIAL" for v in current_views())
    attr_nodes = [n for n in preview[0].node_tree.nodes if n.bl_idname == "ShaderNodeAttribute"]
    assert attr_nodes and attr_nodes[0].attribute_name == "ShadingLab"
    # Showing again (and in the other way) keeps the first record of the user's state.
    assert bpy.ops.shading_lab.show_result(mode="SOLID") == {"FINISHED"}
    assert bpy.ops.shading_lab.show_result(mode="MATERIAL") == {"FINISHED"}
    assert bpy.ops.shading_lab.restore_view() == {"FINISHED"}
    assert snapshot() == before


def test_material_on_an_object_without_slots(scene):
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    before = snapshot()
    assert len(sphere().material_slots) == 0
    assert bpy.ops.shading_lab.show_result(mode="MATERIAL") == {"FINISHED"}
    assert len(sphere().material_slots) == 1
    assert bpy.ops.shading_lab.restore_view() == {"FINISHED"}
    assert snapshot() == before


def test_undo_after_show_then_restore(dressed):
    """Undo takes back the data changes of Show (slots, active colour, the
    preview material); Blender's undo does not touch the UI, so the 3D views
    stay as shown, and Restore puts them back from the screens' record."""
    before = snapshot()
    bpy.ops.ed.undo_push(message="before show")
    assert bpy.ops.shading_lab.show_result(*UI, mode="MATERIAL") == {"FINISHED"}
    assert bpy.ops.ed.undo() == {"FINISHED"}
    after_undo = snapshot()
    assert after_undo["objects"] == before["objects"]
    assert after_undo["materials"] == before["materials"]
    assert after_undo["views"] != before["views"]          # UI is not undone
    assert bpy.ops.shading_lab.restore_view() == {"FINISHED"}
    assert snapshot() == before


def test_show_after_shade_is_off_in_background(dressed):
    """The Shade operator shows the result itself only where there is a view
    to look at; the function it calls is the one tested above."""
    assert bpy.app.background
    before = snapshot()
    assert bpy.ops.shading_lab.shade() == {"FINISHED"}
    assert snapshot() == before


def test_show_texture_result_then_restore(dressed):
    """The texture target is shown through the preview material's image node."""
    assert bpy.ops.shading_lab.shade(mode="PHONG", target="TEXTURE", resolution=64) == {"FINISHED"}
    image = bpy.data.images["ShadingLab Sphere"]
    before = snapshot()
    s = bpy.context.scene.shading_lab
    s.mode, s.target, s.resolution = "PHONG", "TEXTURE", 64
    assert bpy.ops.shading_lab.show_result(mode="SOLID") == {"FINISHED"}  # a texture is always shown as material
    mat = sphere().material_slots[0].material
    assert mat.name.startswith("ShadingLab Preview")
    tex = [n for n in mat.node_tree.nodes if n.bl_idname == "ShaderNodeTexImage"]
    assert tex and tex[0].image == image
    assert bpy.ops.shading_lab.restore_view() == {"FINISHED"}
    after = snapshot()
    assert after == before
