"""The Blender side of Shading Lab: settings, operators, panel, presets and
the ``shading_lab`` command-line command. Numeric work is in ``lib_shading``."""

from . import (auto_ui, bench, cli, compare, live, operators, packing, presets, properties, reference_material, ui,
               viewport)

_modules = (properties, presets, operators, viewport, reference_material, compare, ui, live, cli, bench, auto_ui,
            packing)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
