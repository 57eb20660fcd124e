"""The corpus cases that need Blender (real meshes, modifiers,
parents, UV maps, cameras, images), through the installed extension.

For every case: no crash; no NaN or Inf in any output; nothing of the
user's data changed beyond the output (a snapshot of every mesh, object,
material and image that Shading Lab did not create, taken before and
compared after); and either the result checked against reference.py (an
independent mathutils evaluation) or a clear error or warning checked by
its text, naming the fix.
"""

import math

import numpy as np
import pytest

import bpy
from conftest import read_attribute
import reference
import scenes

TOL = 1e-4
OWNED = "shading_lab_owned"


# --------------------------------------------------------------------------- snapshot of user data

def _get(coll, attr, width, dtype=np.float32):
    buf = np.empty(len(coll) * width, dtype=dtype)
    if len(coll):
        coll.foreach_get(attr, buf)
    return buf


def _attr_values(attr):
    n = len(attr.data)
    for prop, width in (("color", 4), ("vector", 3), ("value", 1)):
        if n == 0:
            return np.zeros(0)
        if hasattr(attr.data[0], prop):
            try:
                w = len(getattr(attr.data[0], prop))
            except TypeError:
                w = 1
            return _get(attr.data, prop, w, np.float32 if not isinstance(getattr(attr.data[0], prop), (bool, int))
                        else np.int64)
    return np.zeros(0)


def snapshot():
    """Everything of the user's in bpy.data (what Shading Lab did not create)."""
    bpy.context.view_layer.update()  # matrix_world of new objects is stale until then
    snap = {}
    for me in bpy.data.meshes:
        if me.get(OWNED) and me.name.startswith("ShadingLab"):
            continue
        ours = set(str(me.get(OWNED, "")).split("\n")) - {""}
        attrs = {a.name: (a.domain, a.data_type, _attr_values(a)) for a in me.attributes
                 if a.name not in ours}
        snap["mesh:" + me.name] = dict(
            co=_get(me.vertices, "co", 3), edges=_get(me.edges, "vertices", 2, np.int64),
            loops=_get(me.loops, "vertex_index", 1, np.int64),
            polys=_get(me.polygons, "loop_start", 1, np.int64),
            smooth=_get(me.polygons, "use_smooth", 1, bool),
            uv={u.name: _get(u.uv, "vector", 2) for u in me.uv_layers},
            attrs=attrs, materials=[m.name if m else None for m in me.materials])
    for ob in bpy.data.objects:
        if ob.get(OWNED):
            continue
        snap["object:" + ob.name] = dict(
            matrix=np.array(ob.matrix_world, dtype=np.float64), data=ob.data.name if ob.data else None,
            parent=ob.parent.name if ob.parent else None,
            modifiers=[(m.name, m.type, m.show_viewport) for m in ob.modifiers], mode=ob.mode)
    for ma in bpy.data.materials:
        snap["material:" + ma.name] = tuple(ma.diffuse_color)
    for im in bpy.data.images:
        if im.get(OWNED):
            continue
        snap["image:" + im.name] = (tuple(im.size), np.array(im.pixels[:], dtype=np.float32))
    for la in bpy.data.lights:
        snap["light:" + la.name] = (la.type, tuple(la.color), la.energy, la.shading_lab.intensity)
    return snap


def assert_unchanged(before):
    after = snapshot()
    assert set(before) == set(after), set(before) ^ set(after)
    for key, was in before.items():
        now = after[key]
        _equal(was, now, key)


def _equal(a, b, where):
    if isinstance(a, dict):
        assert set(a) == set(b), where
        for k in a:
            _equal(a[k], b[k], f"{where}.{k}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _equal(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.shape == b.shape and np.array_equal(a, b, equal_nan=True), where
    else:
        assert a == b or (a != a and b != b), where


# --------------------------------------------------------------------------- helpers

def shade_ok(**kw):
    """Run the operator; assert FINISHED; return the scene's warnings text."""
    assert bpy.ops.shading_lab.shade(**kw) == {"FINISHED"}
    return bpy.context.scene.shading_lab.last_warnings


def shade_fails(pattern, **kw):
    """Run the operator; assert it fails with a message matching ``pattern``."""
    with pytest.raises(RuntimeError, match=pattern):
        bpy.ops.shading_lab.shade(**kw)
    return bpy.context.scene.shading_lab.last_error


def expected(obj, mode="GOURAUD"):
    scene = bpy.context.scene
    return np.array([list(c) for c in reference.corner_reference(obj, scene, scene.shading_lab, mode)],
                    dtype=np.float64).reshape(-1, 3)


def expected64(obj):
    """GOURAUD as reference.corner_reference, but in float64 NumPy: mathutils
    works in float32, which at 1e6 from the world origin is off by 0.06 units
    (a float32 step), enough to move the reference itself by about 1e-2."""
    import os
    import sys
    from types import SimpleNamespace

    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                    "lib_shading", "tests"))
    from corpus import truth_point  # an independent float64 evaluation of spec 1

    scene = bpy.context.scene
    s = scene.shading_lab
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ob = obj.evaluated_get(depsgraph)
    me = ob.to_mesh()
    try:
        mw = np.array(ob.matrix_world, dtype=np.float64)
        co = _get(me.vertices, "co", 3).reshape(-1, 3).astype(np.float64)
        cv = _get(me.loops, "vertex_index", 1, np.int64)
        cn = _get(me.corner_normals, "vector", 3).reshape(-1, 3).astype(np.float64)
    finally:
        ob.to_mesh_clear()
    pos = co @ mw[:3, :3].T + mw[:3, 3]
    nrm = cn @ np.linalg.inv(mw[:3, :3])
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    lights = []
    for lo in scene.objects:
        if lo.type == "LIGHT":
            m = np.array(lo.matrix_world, dtype=np.float64)
            lights.append(SimpleNamespace(kind=lo.data.type, position=m[:3, 3], axis=-m[:3, 2] / np.linalg.norm(m[:3, 2]),
                                          color=np.array(lo.data.color) * lo.data.shading_lab.intensity))
    cam = np.array(scene.camera.matrix_world, dtype=np.float64)
    viewer = SimpleNamespace(kind="PERSPECTIVE", position=cam[:3, 3])
    material = SimpleNamespace(ka=s.ka, kd=s.kd, ks=s.ks, shininess=s.shininess, base_color=tuple(s.base_color),
                               specular_color=tuple(s.specular_color), ambient_color=tuple(s.ambient_color))
    return np.array([truth_point(pos[v], nrm[c], material, lights, viewer) for c, v in enumerate(cv)])


def finite_output(me, name="ShadingLab"):
    got = read_attribute(me, name)
    assert np.all(np.isfinite(got))
    assert np.all(got[:, 3] == 1.0)
    return got[:, :3]


def ambient():
    s = bpy.context.scene.shading_lab
    return np.array(s.ambient_color) * s.ka * np.array(s.base_color)


def lit_scene(obj):
    scenes.add_light("POINT", location=(2.0, -2.5, 3.0), intensity=0.9)
    scenes.add_light("SUN", rotation=(math.radians(40), math.radians(-30), 0), intensity=0.4)
    scenes.add_camera()
    bpy.context.view_layer.objects.active = obj
    return obj


def mesh_object(name, verts, edges=(), faces=()):
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(v) for v in verts], list(edges), [list(f) for f in faces])
    ob = bpy.data.objects.new(name, me)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    return ob


# --------------------------------------------------------------------------- vertex-colour cases

@pytest.mark.parametrize("mode", ["GOURAUD", "FLAT"])
def test_parented_object_with_modifiers(empty_scene, mode):
    parent = bpy.data.objects.new("Parent", None)
    empty_scene.collection.objects.link(parent)
    parent.location = (0.5, -0.3, 0.2)
    parent.rotation_euler = (0.3, 0.2, -0.5)
    parent.scale = (1.2, 0.8, 1.0)
    sphere = scenes.add_uv_sphere(segments=16, rings=8)
    sphere.parent = parent
    sphere.location = (0.2, 0.0, 0.1)
    sphere.modifiers.new("Twist", "SIMPLE_DEFORM").angle = 0.4   # deform only: same topology
    sphere.modifiers.new("Subdivision", "SUBSURF").levels = 1    # changes topology
    lit_scene(sphere)
    before = snapshot()
    warnings = shade_ok(mode=mode)
    assert_unchanged(before)
    assert "modifiers change the topology of 'Sphere'" in warnings
    assert "ShadingLab" not in sphere.data.attributes
    companion = bpy.data.objects["ShadingLab Sphere"]
    got = finite_output(companion.data)
    np.testing.assert_allclose(got, expected(sphere, mode), atol=TOL)
    # Deform-only: the result goes on the user's mesh, and equals the reference.
    sphere.modifiers.remove(sphere.modifiers["Subdivision"])
    before = snapshot()
    shade_ok(mode=mode)
    assert_unchanged(before)
    np.testing.assert_allclose(finite_output(sphere.data), expected(sphere, mode), atol=TOL)


@pytest.mark.parametrize("mode", ["GOURAUD", "FLAT"])
def test_nan_coordinates_in_a_real_mesh(empty_scene, mode):
    sphere = lit_scene(scenes.add_uv_sphere(segments=12, rings=6))
    co = _get(sphere.data.vertices, "co", 3).reshape(-1, 3)
    bad = [3, 20]
    co[bad[0]] = np.nan
    co[bad[1]] = (np.inf, 0.0, -np.inf)
    sphere.data.vertices.foreach_set("co", co.ravel())
    sphere.data.update()
    before = snapshot()
    shade_ok(mode=mode)
    assert_unchanged(before)
    got = finite_output(sphere.data)
    want = expected(sphere, mode)
    cv = _get(sphere.data.loops, "vertex_index", 1, np.int64)
    # Corners of faces that touch a bad vertex: ambient (no normal); the others match.
    touched = np.zeros(len(cv), dtype=bool)
    for poly in sphere.data.polygons:
        if set(poly.vertices) & set(bad):
            touched[list(poly.loop_indices)] = True
    if mode == "FLAT":
        np.testing.assert_allclose(got[touched], np.tile(ambient(), (touched.sum(), 1)), atol=TOL)
    else:
        on_bad = np.isin(cv, bad)
        np.testing.assert_allclose(got[on_bad], np.tile(ambient(), (on_bad.sum(), 1)), atol=TOL)
    ok = ~touched
    assert ok.sum() > len(cv) / 2
    np.testing.assert_allclose(got[ok], want[ok], atol=TOL)


def test_loose_vertices_and_edges(empty_scene):
    ob = mesh_object("Loose", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (3, 3, 3), (4, 3, 3), (5, 5, 5)],
                     edges=[(3, 4)], faces=[(0, 1, 2)])
    lit_scene(ob)
    before = snapshot()
    shade_ok()
    assert_unchanged(before)
    np.testing.assert_allclose(finite_output(ob.data), expected(ob), atol=TOL)


def test_empty_mesh(empty_scene):
    ob = lit_scene(mesh_object("Empty", []))
    before = snapshot()
    shade_ok()
    assert_unchanged(before)
    assert len(finite_output(ob.data)) == 0


def test_zero_area_and_duplicate_faces(empty_scene):
    # Face 1 collinear; faces 2, 3 the same triangle with opposite windings.
    ob = mesh_object("Degenerate", [(0, 0, 0), (1, 0, 0), (0, 1, 0), (2, 0, 0), (3, 0, 0),
                                    (0, 0, 1), (1, 0, 1), (0, 1, 1)],
                     faces=[(0, 1, 2), (1, 3, 4), (5, 6, 7), (5, 7, 6)])
    lit_scene(ob)
    for poly in ob.data.polygons:
        poly.use_smooth = True
    before = snapshot()
    shade_ok(mode="FLAT", attribute_name="Flat")
    shade_ok(mode="GOURAUD", normals="MEAN", attribute_name="Mean")
    assert_unchanged(before)
    flat = finite_output(ob.data, "Flat")
    np.testing.assert_allclose(flat[3:6], np.tile(ambient(), (3, 1)), atol=TOL)  # the collinear face
    np.testing.assert_allclose(flat[:3], expected(ob, "FLAT")[:3], atol=TOL)
    finite_output(ob.data, "Mean")


def test_no_lights_warns_and_shades_ambient(empty_scene):
    sphere = scenes.add_uv_sphere(segments=8, rings=4)
    scenes.add_camera()
    before = snapshot()
    warnings = shade_ok()
    assert_unchanged(before)
    assert "the scene has no lights: only the ambient term is shaded" in warnings
    np.testing.assert_allclose(finite_output(sphere.data), np.tile(ambient(), (len(sphere.data.loops), 1)),
                               atol=1e-6)


def test_specular_without_a_camera_names_the_fix(empty_scene):
    sphere = scenes.add_uv_sphere(segments=8, rings=4)
    scenes.add_light("POINT", location=(2, 2, 2))
    before = snapshot()
    msg = shade_fails(r"add a camera to the scene \(or set Ks to 0\)", ks=0.5)
    assert "Ks > 0 needs a viewer" in msg
    assert_unchanged(before)
    assert "ShadingLab" not in sphere.data.attributes


def test_camera_on_the_surface(empty_scene):
    """The camera sits on a vertex of a plane (V has no direction there, and
    lies in the plane elsewhere). The light is above the camera, so that
    L.V > 0 and R.V < 0 everywhere: no highlight under either reading of
    the specular conditions (with or without N.V > 0)."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=6, y_subdivisions=6, size=2.0)
    grid = bpy.context.active_object
    scenes.add_light("POINT", location=(-1.0, -1.0, 3.0))
    scenes.add_camera(location=(-1.0, -1.0, 0.0), look_at=(0.0, 0.0, 0.0))
    bpy.context.view_layer.objects.active = grid
    before = snapshot()
    shade_ok()
    shade_ok(mode="FLAT", attribute_name="Flat")
    assert_unchanged(before)
    got = finite_output(grid.data)
    np.testing.assert_allclose(got, expected(grid), atol=TOL)
    np.testing.assert_allclose(finite_output(grid.data, "Flat"), expected(grid, "FLAT"), atol=TOL)
    assert got.max() > 0.3


def test_light_on_a_vertex_and_inside_the_object(empty_scene):
    cube = scenes.add_cube()
    scenes.add_camera()
    scenes.add_light("POINT", name="OnVertex", location=(1, 1, 1))
    scenes.add_light("POINT", name="Inside", location=(0.1, 0.2, -0.1))
    bpy.context.view_layer.objects.active = cube
    empty_scene.shading_lab.attenuation = "INVERSE_SQUARE"
    before = snapshot()
    shade_ok(mode="GOURAUD", normals="MEAN", attribute_name="Mean")
    shade_ok(mode="FLAT", attribute_name="Flat")
    assert_unchanged(before)
    # Each light sees every face from behind or edge-on: ambient everywhere.
    for name in ("Mean", "Flat"):
        np.testing.assert_allclose(finite_output(cube.data, name),
                                   np.tile(ambient(), (len(cube.data.loops), 1)), atol=1e-6)


@pytest.mark.parametrize("offset,scale", [((1e6, -1e6, 2e5), 1.0), ((0.0, 0.0, 0.0), 1e-6)])
def test_huge_and_tiny_coordinates(empty_scene, offset, scale):
    sphere = scenes.add_uv_sphere(segments=16, rings=8)
    sphere.location = offset
    sphere.scale = (scale,) * 3
    o = np.array(offset)
    scenes.add_light("POINT", location=tuple(o + scale * np.array((2.0, -2.5, 3.0))))
    scenes.add_camera(location=tuple(o + scale * np.array((0.3, -6, 2))), look_at=tuple(o))
    bpy.context.view_layer.objects.active = sphere
    before = snapshot()
    shade_ok()
    assert_unchanged(before)
    got = finite_output(sphere.data)
    np.testing.assert_allclose(got, expected64(sphere), atol=TOL)
    if scale == 1.0:
        # The mathutils (float32) reference is itself off by ~1e-2 there.
        assert np.abs(expected(sphere) - expected64(sphere)).max() > 10 * TOL
    else:
        np.testing.assert_allclose(got, expected(sphere), atol=TOL)
    assert got.max() > 0.5


def test_negative_and_non_uniform_scale_with_modifier(empty_scene):
    cube = scenes.add_cube()
    cube.scale = (-1.5, 0.5, 2.0)
    cube.rotation_euler = (0.2, 0.4, 0.1)
    cube.modifiers.new("Bevel", "BEVEL").width = 0.1
    lit_scene(cube)
    before = snapshot()
    shade_ok(mode="FLAT")
    assert_unchanged(before)
    companion = bpy.data.objects["ShadingLab Cube"]
    np.testing.assert_allclose(finite_output(companion.data), expected(cube, "FLAT"), atol=TOL)


def test_extreme_coefficients(empty_scene):
    sphere = lit_scene(scenes.add_uv_sphere(segments=12, rings=6))
    s = empty_scene.shading_lab
    for n in (0.0, 10000.0):
        s.shininess = n
        before = snapshot()
        shade_ok()
        assert_unchanged(before)
        np.testing.assert_allclose(finite_output(sphere.data), expected(sphere), atol=2e-3 if n else TOL)
    s.ka = s.kd = s.ks = 0.0
    shade_ok()
    assert np.all(finite_output(sphere.data) == 0.0)
    s.shininess = 20000.0
    shade_fails(r"shininess must lie in \[0, 10000\], got 20000")


def test_edit_mode_names_the_fix(empty_scene):
    sphere = lit_scene(scenes.add_uv_sphere(segments=8, rings=4))
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match=r"Switch to Object Mode \(Tab\)"):
            bpy.ops.shading_lab.shade()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert "ShadingLab" not in sphere.data.attributes


def test_not_a_mesh_names_the_fix(empty_scene):
    lit_scene(scenes.add_uv_sphere(segments=8, rings=4))
    shade_fails("object 'Camera' is a camera, not a mesh: pick a mesh object", object_name="Camera")
    shade_fails("no object named 'Nope'", object_name="Nope")


# --------------------------------------------------------------------------- render target

def _render_pixels():
    img = bpy.data.images["ShadingLab Render"]
    px = np.array(img.pixels[:], dtype=np.float32).reshape(img.size[1], img.size[0], 4)
    assert np.all(np.isfinite(px))
    return px


def _render_scene(res=(32, 24), percentage=100):
    sphere = lit_scene(scenes.add_uv_sphere(segments=12, rings=6))
    r = bpy.context.scene.render
    r.resolution_x, r.resolution_y, r.resolution_percentage = res[0], res[1], percentage
    return sphere


def test_render_1x1(empty_scene):
    # Blender's resolution is at least 4: 4 x 4 at 25 % is 1 x 1.
    _render_scene((4, 4), 25)
    before = snapshot()
    shade_ok(target="RENDER", mode="PHONG")
    assert_unchanged(before)
    px = _render_pixels()
    assert px.shape == (1, 1, 4) and 0.0 <= px[0, 0, 3] <= 1.0


def test_render_object_behind_the_camera(empty_scene):
    _render_scene()
    cam = empty_scene.camera
    cam.rotation_euler.z += math.pi  # look away from the sphere
    before = snapshot()
    shade_ok(target="RENDER", mode="PHONG")
    assert_unchanged(before)
    px = _render_pixels()
    assert np.all(px[..., 3] == 0.0)


def test_render_huge_clip_start(empty_scene):
    _render_scene()
    empty_scene.camera.data.clip_start = 1e4
    empty_scene.camera.data.clip_end = 1e6
    before = snapshot()
    shade_ok(target="RENDER", mode="GOURAUD")
    assert_unchanged(before)
    assert np.all(_render_pixels()[..., 3] == 0.0)  # everything is nearer than the clip start


def test_render_camera_on_the_surface(empty_scene):
    sphere = _render_scene()
    empty_scene.camera.location = sphere.matrix_world @ sphere.data.vertices[0].co
    before = snapshot()
    shade_ok(target="RENDER", mode="PHONG")
    assert_unchanged(before)
    _render_pixels()


def test_render_without_a_camera_names_the_fix(empty_scene):
    _render_scene()
    empty_scene.camera = None
    shade_fails("add one and make it the scene camera", target="RENDER", mode="PHONG", ks=0.0)
