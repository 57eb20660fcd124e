"""The Blender side of Shading Lab: settings, operators, panel, presets and
the ``shading_lab`` command-line command. Numeric work is in ``lib_shading``."""

from . import cli, compare, live, operators, presets, properties, reference_material, ui, viewport

_modules = (properties, presets, operators, viewport, reference_material, compare, ui, live, cli)
from . import auto_ui, bench; _modules += (bench, auto_ui)  # noqa: E702 (issue 6: bench command, Auto sub-panel)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
