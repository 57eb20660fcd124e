"""The evaluation tools of Shading Lab: what measures the shader, kept apart from it.

The shader (the modules of :mod:`lib_shading` itself) never imports this
package; these modules call the shader's public entry points
(``bake.bake_texture``, ``render.render``, ``auto.choose``) the way the
add-on does, and compare what comes out with an independent truth.

- ``analytic``: parametric scenes (sphere, torus, plane, cube) with their
  exact surface, normals and lighting, the truth to measure against.
- ``metrics``:  RMSE, max, p99 and highlight share of a result against a truth.
- ``scanline``: the lecture's scanline algorithm in plain Python with exact
  arithmetic, the oracle that the shader's one rasterizer must agree with.
- ``sweep``:    the speed-against-accuracy sweep over scenes, tessellations
  and modes, timing the product's bake and render (``blender --command
  shading_lab bench``).
- ``charts``:   the sweep's charts (matplotlib, a development dependency).
"""
