"""An independent evaluation of spec 1-4, written for the tests only.

It reads Blender's data with mathutils (not the add-on's readers) and
evaluates the lighting model point by point in float64 Python, so that it
shares no code with lib_shading.
"""

import math

import bpy
from mathutils import Vector


def lights_of(scene, depsgraph, units="LECTURE"):
    out = []
    for obj in scene.objects:
        if obj.type != "LIGHT" or not obj.visible_get():
            continue
        mw = obj.evaluated_get(depsgraph).matrix_world
        data = obj.data
        color = Vector(data.color)
        if units == "PHYSICAL":
            power = data.energy
            il = color * (power / math.pi if data.type == "SUN" else power / (4 * math.pi ** 2))
        else:
            il = color * data.shading_lab.intensity
        axis = -(mw.to_3x3() @ Vector((0, 0, 1))).normalized()
        out.append(dict(kind=data.type, pos=mw.translation.copy(), axis=axis, il=il,
                        spot=getattr(data, "spot_size", math.pi), blend=getattr(data, "spot_blend", 0.0)))
    return out


def viewer_of(scene, depsgraph):
    cam = scene.camera
    if cam is None:
        return None
    mw = cam.evaluated_get(depsgraph).matrix_world
    if cam.data.type == "ORTHO":
        return ("ORTHO", (mw.to_3x3() @ Vector((0, 0, 1))).normalized())
    return ("PERSP", mw.translation.copy())


def evaluate(p, n, lights, viewer, s, attenuation="NONE", units="LECTURE"):
    """The model at world point ``p`` with unit normal ``n`` (mathutils
    Vectors); ``s`` is an object with the coefficients (scene.shading_lab)."""
    cd, cs, ia = Vector(s.base_color), Vector(s.specular_color), Vector(s.ambient_color)
    out = Vector((ia[0] * cd[0], ia[1] * cd[1], ia[2] * cd[2])) * s.ka
    v = None
    if viewer is not None:
        if viewer[0] == "ORTHO":
            v = viewer[1]
        else:
            d = viewer[1] - p
            v = d.normalized() if d.length > 1e-9 else None
    for light in lights:
        if light["kind"] == "SUN":
            L, att = -light["axis"], 1.0
        else:
            d = light["pos"] - p
            if d.length <= 1e-9:
                continue
            L = d.normalized()
            att = 1.0 / d.length_squared if (attenuation == "INVERSE_SQUARE" or units == "PHYSICAL") else 1.0
            if light["kind"] == "SPOT":
                cos_half = math.cos(light["spot"] / 2)
                c = (-L).dot(light["axis"])
                if c <= cos_half:
                    continue
                spread = (1 - cos_half) * light["blend"]
                if spread > 0:
                    t = min(max((c - cos_half) / spread, 0.0), 1.0)
                    att *= t * t * (3 - 2 * t)
        ndl = n.dot(L)
        if ndl <= 0:
            continue
        spec = 0.0
        # No highlight is seen from behind the surface (N.V > 0 is required;
        # see README, "Where the spec was silent").
        if v is not None and s.ks > 0 and n.dot(v) > 0:
            if s.specular_model == "BLINN":
                h = L + v
                if h.length > 1e-9:
                    ndh = n.dot(h.normalized())
                    spec = ndh ** s.shininess if ndh > 0 else 0.0
            else:
                r = 2 * ndl * n - L
                rdv = r.dot(v)
                spec = min(rdv, 1.0) ** s.shininess if rdv > 0 else 0.0
        for i in range(3):
            out[i] += att * light["il"][i] * (s.kd * cd[i] * ndl + s.ks * cs[i] * spec)
    return out


def corner_reference(obj, scene, settings, mode="GOURAUD"):
    """Per-corner colours of ``obj``'s evaluated mesh, as a list of Vectors:
    GOURAUD at each corner's vertex with Blender's corner normal, FLAT at
    each face's centre with its face normal, in world space."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ob_eval = obj.evaluated_get(depsgraph)
    me = ob_eval.to_mesh()
    try:
        mw = ob_eval.matrix_world.copy()
        nmat = mw.to_3x3().inverted().transposed()
        lights = lights_of(scene, depsgraph, settings.units)
        viewer = viewer_of(scene, depsgraph)
        out = [None] * len(me.loops)
        if mode == "FLAT":
            for poly in me.polygons:
                p = mw @ poly.center
                n = (nmat @ poly.normal).normalized()
                c = evaluate(p, n, lights, viewer, settings, settings.attenuation, settings.units)
                for li in poly.loop_indices:
                    out[li] = c
        else:
            normals = me.corner_normals
            for li, loop in enumerate(me.loops):
                p = mw @ me.vertices[loop.vertex_index].co
                n = (nmat @ normals[li].vector).normalized()
                out[li] = evaluate(p, n, lights, viewer, settings, settings.attenuation, settings.units)
        return out
    finally:
        ob_eval.to_mesh_clear()
