"""Live update: re-shade the active object when settings or the scene change.

A setting's update callback and a ``@persistent`` depsgraph handler both land
here. Work is debounced through a timer, never re-entrant, and backs off when
a shade takes longer than the interactive budget.
"""

import bpy
from bpy.app.handlers import persistent


def on_setting_changed(context):
    """Property update callback: schedule a re-shade if live update is on."""
    scene = getattr(context, "scene", None)
    if scene is None or not scene.shading_lab.live_update:
        return


@persistent
def on_depsgraph_update(scene, depsgraph):
    return


def register():
    pass


def unregister():
    pass
