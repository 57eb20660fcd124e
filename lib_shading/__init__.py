"""lib_shading: the numeric core of Shading Lab. Pure NumPy; never imports bpy.

Modules, in pipeline order:

- ``tolerances``: every tolerance, named once.
- ``geometry``:  the ``Mesh`` container, face normals by the lecture's cross
  product, face centres, validity masks.
- ``normals``:   vertex normals (MEAN, AREA, ANGLE), corner-normal pass-through,
  fallbacks, and the object-to-world normal transform.
- ``lighting``:  the lighting model of spec section 1-3 (ambient + Lambert +
  Phong / Blinn-Phong specular) for any number of lights.
- ``pipelines``: FLAT (per face) and GOURAUD (per corner) colour arrays.

Apart from the shader, and never imported by it: ``evaluation/``, the tools
that measure it (analytic scenes, metrics, the scanline oracle, the sweep
and its charts).
"""

from .tolerances import *  # noqa: F401,F403
from .geometry import Mesh  # noqa: F401
from .lighting import Material, Light, Viewer, ShadingError  # noqa: F401
