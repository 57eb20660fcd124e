"""Shading Lab: flat, Gouraud and Phong shading made visible and measurable.

The extension root stays thin: everything Blender-side lives in ``addon/``,
everything numeric in ``lib_shading/`` (pure NumPy, no bpy).
"""

from .addon import register, unregister  # noqa: F401
