"""An independent, per-point reference of the lighting model (spec 1-3).

Written from the spec's formulas with the ``math`` module only, one point at
a time, in float64. It never calls ``lib_shading.lighting``; it only reads the
public attributes of the light / viewer / material records the tests build
(kind, position, axis, colour, coefficients).

    I(P) = Ia * Ka * Cd
         + sum_l att_l * Il * (Kd * Cd * max(0, N.L) + Ks * Cs * spec_l)
"""

from __future__ import annotations

import math

MIN_DISTANCE = 1e-9  # spec 2: a light / viewer closer than this contributes nothing


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _length(a):
    return math.sqrt(_dot(a, a))


def _unit(a):
    n = _length(a)
    return (a[0] / n, a[1] / n, a[2] / n)


def _f3(v):
    return tuple(float(x) for x in v)


def reference_point(P, N, *, ka, kd, ks, shininess, lights, viewer=None,
                    base_color=(1, 1, 1), specular_color=(1, 1, 1), ambient_color=(1, 1, 1),
                    specular_model="PHONG", attenuation="NONE", units="LECTURE"):
    """RGB tuple of the model at point ``P`` with unit normal ``N``.

    ``lights``: objects with ``kind``, ``position``, ``axis`` (the -Z
    direction the light shines along), ``color`` (Il), ``spot_size`` (full
    cone angle, radians); spot blend is taken as 0.
    ``viewer``: None, or an object with ``kind`` (PERSPECTIVE / ORTHOGRAPHIC),
    ``position`` and ``direction`` (the camera's +Z).
    """
    P, N = _f3(P), _unit(_f3(N))
    cd, cs, ia = _f3(base_color), _f3(specular_color), _f3(ambient_color)
    out = [ia[i] * ka * cd[i] for i in range(3)]

    V = None
    if viewer is not None:
        if str(viewer.kind).upper() == "PERSPECTIVE":
            to_eye = _sub(_f3(viewer.position), P)
            if _length(to_eye) >= MIN_DISTANCE:
                V = _unit(to_eye)
        else:
            V = _unit(_f3(viewer.direction))

    for light in lights:
        kind = str(light.kind).upper()
        il = _f3(light.color)
        if kind == "SUN":
            axis = _unit(_f3(light.axis))
            L = (-axis[0], -axis[1], -axis[2])  # the light's +Z
            att = 1.0
        else:
            to_light = _sub(_f3(light.position), P)
            d = _length(to_light)
            if d < MIN_DISTANCE:
                continue
            L = _unit(to_light)
            att = 1.0 / (d * d) if (attenuation == "INVERSE_SQUARE" or units == "PHYSICAL") else 1.0
            if kind == "SPOT":
                axis = _unit(_f3(light.axis))
                cos_angle = -_dot(L, axis)  # angle between the axis and light -> P
                if cos_angle <= math.cos(light.spot_size / 2.0):
                    continue
        ndl = _dot(N, L)
        if ndl <= 0.0:
            continue
        spec = 0.0
        if ks > 0.0 and V is not None and _dot(N, V) > 0.0:
            if str(specular_model).upper() == "BLINN":
                h = (L[0] + V[0], L[1] + V[1], L[2] + V[2])
                if _length(h) > MIN_DISTANCE:
                    ndh = _dot(N, _unit(h))
                    if ndh > 0.0:
                        spec = min(ndh, 1.0) ** shininess
            else:
                R = (2 * ndl * N[0] - L[0], 2 * ndl * N[1] - L[1], 2 * ndl * N[2] - L[2])
                rdv = _dot(R, V)
                if rdv > 0.0:
                    spec = min(rdv, 1.0) ** shininess
        for i in range(3):
            out[i] += att * il[i] * (kd * cd[i] * ndl + ks * cs[i] * spec)
    return tuple(out)


def reference_points(points, normals, **kwargs):
    """``reference_point`` over sequences of points and normals: list of RGB."""
    return [reference_point(p, n, **kwargs) for p, n in zip(points, normals)]


def material_kwargs(material):
    """The coefficients of a ``lib_shading.lighting.Material`` as keyword
    arguments of :func:`reference_point` (attribute reads only)."""
    return dict(ka=material.ka, kd=material.kd, ks=material.ks, shininess=material.shininess,
                base_color=material.base_color, specular_color=material.specular_color,
                ambient_color=material.ambient_color, specular_model=material.specular_model)
