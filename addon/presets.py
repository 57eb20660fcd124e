"""Coefficient presets, the Blender way.

- Bundled presets are Blender preset files (``.py`` files that set
  ``bpy.context.scene.shading_lab.<prop>``) in ``presets/shading_lab/`` at
  the extension's root. The folder is registered with
  ``bpy.utils.register_preset_path``, so ``bpy.utils.preset_paths`` and
  ``preset_find`` see it. It lies inside an extension repository, which
  Blender's ``AddPresetBase`` treats as read-only: bundled presets cannot be
  overwritten or removed from the menu.
- User presets are written by :class:`SHADINGLAB_OT_preset_add` (a subclass
  of ``AddPresetBase``) to ``bpy.utils.user_resource('SCRIPTS',
  path="presets/shading_lab")``.
- The menu lists both, bundled first, and offers remove buttons only for
  user presets.
"""

from __future__ import annotations

import os
import re

import bpy
from bl_operators.presets import AddPresetBase
from bpy.types import Menu, Operator

from ..lib_shading.lighting import ShadingError

PRESET_SUBDIR = "shading_lab"
#: The extension's root (the folder holding ``presets/``).
EXTENSION_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUNDLED_DIR = os.path.join(EXTENSION_ROOT, "presets", PRESET_SUBDIR)

#: What a preset stores: the coefficients and the specular model.
PRESET_PROPS = ("ka", "kd", "ks", "shininess", "base_color", "specular_color", "ambient_color", "specular_model")


def user_dir(create: bool = False) -> str:
    return bpy.utils.user_resource("SCRIPTS", path=os.path.join("presets", PRESET_SUBDIR), create=create)


def _py_files(folder):
    if not folder or not os.path.isdir(folder):
        return []
    return sorted(os.path.join(folder, f) for f in os.listdir(folder)
                  if f.endswith(".py") and not f.startswith((".", "_")))


def bundled_presets() -> list[str]:
    return _py_files(BUNDLED_DIR)


def user_presets() -> list[str]:
    return _py_files(user_dir())


def display_name(path: str) -> str:
    return bpy.path.display_name(os.path.basename(path), title_case=False)


def _key(name: str) -> str:
    name = os.path.splitext(os.path.basename(name))[0] if name.endswith(".py") else name
    return re.sub(r"[\s_\-]+", " ", name).strip().lower()


def available() -> dict:
    """Preset name -> file path; a user preset of the same name as a bundled
    one comes second and does not replace it."""
    out = {}
    for path in bundled_presets() + user_presets():
        out.setdefault(display_name(path), path)
    return out


def find_preset(name: str) -> str:
    """The file of the preset called ``name`` (case, spaces, ``_`` and ``-``
    do not matter). Raises :class:`ShadingError` listing the names."""
    names = available()
    wanted = _key(name)
    for display, path in names.items():
        if _key(display) == wanted:
            return path
    listing = ", ".join(f"'{n}'" for n in names) or "none"
    raise ShadingError(f"no preset named '{name}': the presets are {listing}")


def apply_preset_file(scene, path: str) -> None:
    """Run a Blender preset file against ``scene`` (which it sees as
    ``bpy.context.scene``)."""
    with bpy.context.temp_override(scene=scene):
        bpy.utils.execfile(path)


def apply_preset_by_name(scene, name: str) -> str:
    """Apply the bundled or user preset ``name`` to ``scene.shading_lab``;
    returns the file used. Used by ``--preset NAME`` on the command line."""
    path = find_preset(name)
    try:
        apply_preset_file(scene, path)
    except Exception as err:
        raise ShadingError(f"preset '{name}' ({path}) failed: {type(err).__name__}: {err}") from None
    return path


def is_bundled(path: str) -> bool:
    return os.path.normcase(os.path.dirname(os.path.abspath(path))) == os.path.normcase(BUNDLED_DIR)


class SHADINGLAB_MT_presets(Menu):
    bl_idname = "SHADINGLAB_MT_presets"
    bl_label = "Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "script.execute_preset"
    preset_add_operator = "shading_lab.preset_add"

    def draw(self, context):
        layout = self.layout
        col = layout.column(align=True)
        bundled = bundled_presets()
        for path in bundled:
            props = col.operator(self.preset_operator, text=display_name(path))
            props.filepath = path
            props.menu_idname = self.bl_idname
        users = user_presets()
        if users:
            col.separator()
        for path in users:
            row = col.row(align=True)
            props = row.operator(self.preset_operator, text=display_name(path))
            props.filepath = path
            props.menu_idname = self.bl_idname
            rm = row.operator(self.preset_add_operator, text="", icon="REMOVE")
            rm.name = display_name(path)
            rm.remove_name = True
        layout.separator()
        row = layout.row()
        wm = context.window_manager
        row.prop(wm, "preset_name", text="")
        add = row.operator(self.preset_add_operator, text="", icon="ADD")
        add.name = wm.preset_name


class SHADINGLAB_OT_preset_add(AddPresetBase, Operator):
    """Add a Shading Lab coefficient preset (or remove a user preset)"""

    bl_idname = "shading_lab.preset_add"
    bl_label = "Add Shading Lab Preset"
    preset_menu = "SHADINGLAB_MT_presets"
    preset_subdir = PRESET_SUBDIR
    preset_defines = ["settings = bpy.context.scene.shading_lab"]
    preset_values = [f"settings.{name}" for name in PRESET_PROPS]


classes = (SHADINGLAB_MT_presets, SHADINGLAB_OT_preset_add)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    if os.path.isdir(os.path.join(EXTENSION_ROOT, "presets")):
        bpy.utils.register_preset_path(EXTENSION_ROOT)


def unregister():
    if os.path.isdir(os.path.join(EXTENSION_ROOT, "presets")):
        bpy.utils.unregister_preset_path(EXTENSION_ROOT)
    _unregister()
