"""The lighting model of spec 1-3, vectorised.

    I(P) = Ia * Ka * Cd
         + sum_l vis_l * att_l * Il * (Kd * Cd * max(0, N.L) + Ks * Cs * spec_l)

``vis_l`` is 1 with shadows Off; with ``ShadeOptions.shadows`` set it is the
light's unoccluded share (``shadows.Shadows.visibility``, ray traced).

Phong specular: ``R = 2(N.L)N - L``, ``spec = (R.V)^n`` where ``R.V > 0`` and
``N.L > 0``. Blinn-Phong: ``H = normalize(L + V)``, ``spec = (N.H)^n`` where
``N.H > 0`` and ``N.L > 0``. Both also need ``N.V > 0``: a viewer behind the
surface sees no highlight (the spec's conditions alone let one through at
grazing angles, e.g. Phong with L at 30 degrees and V 5 degrees under the
surface, or Blinn with almost any V just under the surface).

The kernel (:func:`shade_rows`) works on float32 chunks stored as stacked
rows, ``(3, n)`` arrays with one contiguous row per coordinate (structure of
arrays, one NumPy call for three coordinates), relative to an ``origin``
subtracted in float64 first, so large world coordinates keep their
precision. It never produces NaN or Inf. :func:`shade_points` takes
``(n, 3)`` points and normals; :func:`shade_soa` and :func:`shade_rows` take
the per-coordinate arrays. The model itself, :func:`shade_cosines`, needs only
the cosines between the unit vectors N, L and V (and the distance for the
attenuation); :func:`shade_rows` normalises the vectors to get them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .tolerances import CHUNK_POINTS, MIN_DISTANCE

LIGHT_KINDS = ("POINT", "SUN", "SPOT", "AREA")
SPECULAR_MODELS = ("PHONG", "BLINN")
ATTENUATIONS = ("NONE", "INVERSE_SQUARE")
UNITS = ("LECTURE", "PHYSICAL")


class ShadingError(ValueError):
    """Bad input to the shading model, with a message meant for the user."""


def _rgb(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).ravel()
    if arr.shape != (3,):
        raise ShadingError(f"{name} must be three numbers R,G,B, got {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise ShadingError(f"{name} must be finite and non-negative, got {tuple(arr)}")
    return arr


@dataclass
class Material:
    """Coefficients of spec 1. ``validate()`` rejects out-of-range values."""

    ka: float = 0.1
    kd: float = 0.7
    ks: float = 0.5
    shininess: float = 32.0
    base_color: tuple = (1.0, 1.0, 1.0)
    specular_color: tuple = (1.0, 1.0, 1.0)
    ambient_color: tuple = (1.0, 1.0, 1.0)
    specular_model: str = "PHONG"
    #: Mirror reflectance (spec 11), in [0, 1]: the local model ignores it;
    #: :mod:`lib_shading.reflect` adds Kr times the reflected light.
    kr: float = 0.0

    def validate(self) -> "Material":
        for name in ("ka", "kd", "ks", "kr"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and 0.0 <= value <= 1.0):
                raise ShadingError(f"{name.capitalize()} must lie in [0, 1], got {value!r}")
        n = self.shininess
        if not (isinstance(n, (int, float, np.floating)) and math.isfinite(n) and 0.0 <= n <= 10000.0):
            raise ShadingError(f"shininess must lie in [0, 10000], got {n!r}")
        self.base_color = tuple(_rgb(self.base_color, "base colour"))
        self.specular_color = tuple(_rgb(self.specular_color, "specular colour"))
        self.ambient_color = tuple(_rgb(self.ambient_color, "ambient colour"))
        self.specular_model = str(self.specular_model).upper()
        if self.specular_model not in SPECULAR_MODELS:
            raise ShadingError(f"specular model must be PHONG or BLINN, got {self.specular_model!r}")
        return self


@dataclass
class Light:
    """One light in world space.

    - ``kind``: POINT, SUN, SPOT or AREA.
    - ``position`` ``(3,)``: world location (unused for SUN).
    - ``axis`` ``(3,)``: the light's world -Z axis, the direction it shines.
    - ``color`` ``(3,)``: Il, the light colour times its intensity (already in
      the chosen units).
    - ``spot_size`` (radians, full cone angle), ``spot_blend`` in [0, 1].
    - AREA (for its shadow rays only): ``shape`` SQUARE, RECTANGLE, DISK or
      ELLIPSE and ``half_u``, ``half_v`` ``(3,)`` world vectors from the
      centre to the middle of two adjacent sides (the light's local X and Y
      times half its size); zero: a point.
    """

    kind: str
    position: tuple = (0.0, 0.0, 0.0)
    axis: tuple = (0.0, 0.0, -1.0)
    color: tuple = (1.0, 1.0, 1.0)
    spot_size: float = math.pi
    spot_blend: float = 0.0
    name: str = ""
    shape: str = "SQUARE"
    half_u: tuple = (0.0, 0.0, 0.0)
    half_v: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        self.kind = str(self.kind).upper()
        if self.kind not in LIGHT_KINDS:
            raise ShadingError(f"unknown light type {self.kind!r}")
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        axis = np.asarray(self.axis, dtype=np.float64).reshape(3)
        length = np.linalg.norm(axis)
        self.axis = axis / length if np.isfinite(length) and length > 0 else np.array([0.0, 0.0, -1.0])
        self.color = np.asarray(self.color, dtype=np.float64).reshape(3)
        self.half_u = np.asarray(self.half_u, dtype=np.float64).reshape(3)
        self.half_v = np.asarray(self.half_v, dtype=np.float64).reshape(3)


@dataclass
class Viewer:
    """The viewer of spec 3.

    - ``PERSPECTIVE``: ``position (3,)`` world location; V = normalize(position - P).
    - ``ORTHOGRAPHIC``: ``direction (3,)`` the camera's world +Z axis; V = direction.
    - ``RAYS``: ``direction (3, n)``, one V per shading point (unit, or zero:
      no specular there), for points seen along rays (reflections: V is the
      reversed ray direction). :meth:`take` gives the viewer of a subset.
    """

    kind: str = "PERSPECTIVE"
    position: tuple = (0.0, 0.0, 0.0)
    direction: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        self.kind = str(self.kind).upper()
        if self.kind not in ("PERSPECTIVE", "ORTHOGRAPHIC", "RAYS"):
            raise ShadingError(f"unknown viewer kind {self.kind!r}")
        self.position = np.asarray(self.position, dtype=np.float64).reshape(3)
        if self.kind == "RAYS":
            d = np.array(self.direction, dtype=np.float64).reshape(3, -1)
            normalize_rows(d, np.float64)
            self.direction = d
            return
        d = np.asarray(self.direction, dtype=np.float64).reshape(3)
        length = np.linalg.norm(d)
        self.direction = d / length if np.isfinite(length) and length > 0 else np.array([0.0, 0.0, 1.0])


    def take(self, sel) -> "Viewer":
        """The viewer of the points ``sel`` (an index or mask) of these: itself
        but for ``RAYS``, whose directions are taken."""
        if self.kind != "RAYS":
            return self
        return Viewer("RAYS", direction=self.direction[:, sel])


def physical_light_color(kind: str, color, power: float) -> np.ndarray:
    """Il in PHYSICAL units (spec 2), so that Kd*Cd*max(0, N.L)*Il*att matches
    Cycles for a Diffuse BSDF of colour Kd*Cd, radius 0, direct light only.

    - SUN: ``power`` is the strength S (W/m^2): Il = colour * S / pi.
    - POINT, SPOT, AREA: ``power`` in W: Il = colour * P / (4 pi^2); the 1/d^2
      falls to the attenuation, which is always inverse-square in this mode.
      AREA is not matched to Cycles (documented approximation).
    """
    c = np.asarray(color, dtype=np.float64).reshape(3)
    if str(kind).upper() == "SUN":
        return c * power / math.pi
    return c * power / (4.0 * math.pi**2)


@dataclass
class ShadeOptions:
    """Settings of one evaluation (besides material, lights and viewer)."""

    attenuation: str = "NONE"
    units: str = "LECTURE"
    chunk: int = CHUNK_POINTS
    dtype: type = np.float32
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))
    #: Shadows Off: None. Ray traced: a ``shadows.Shadows`` (the occluders'
    #: BVH), whose ``visibility`` gives each light's factor ``vis_l``.
    shadows: object = None

    def __post_init__(self):
        self.attenuation = str(self.attenuation).upper()
        self.units = str(self.units).upper()
        if self.attenuation not in ATTENUATIONS:
            raise ShadingError(f"attenuation must be NONE or INVERSE_SQUARE, got {self.attenuation!r}")
        if self.units not in UNITS:
            raise ShadingError(f"units must be LECTURE or PHYSICAL, got {self.units!r}")
        self.origin = np.asarray(self.origin, dtype=np.float64).reshape(3)


def needs_viewer(material: Material) -> bool:
    """True when the specular term is on (Ks > 0), so a viewer is required."""
    return material.ks > 0.0


def check_inputs(material: Material, viewer: Viewer | None) -> None:
    """Raise :class:`ShadingError` for out-of-range coefficients, or for a
    missing viewer with Ks > 0 (what every shading entry point checks first)."""
    material.validate()
    if needs_viewer(material) and viewer is None:
        raise ShadingError("Ks > 0 needs a viewer: add a camera to the scene (or set Ks to 0)")


def shade_points(points, normals, valid, material: Material, lights, viewer: Viewer | None,
                 options: ShadeOptions | None = None) -> np.ndarray:
    """Evaluate the lighting model at points.

    - ``points``  ``(n, 3) float``: world positions.
    - ``normals`` ``(n, 3) float``: unit world normals.
    - ``valid``   ``(n,) bool`` or None: False where there is no normal; those
      points (and any with non-finite input) get the ambient term only.
    - ``lights``: a sequence of :class:`Light`; ``viewer``: a :class:`Viewer`,
      or None when ``material.ks == 0``.

    Returns ``(n, 3)`` RGB of ``options.dtype`` (float32 by default), finite.
    Raises :class:`ShadingError` for out-of-range coefficients or a missing
    viewer with Ks > 0.
    """
    options = options or ShadeOptions()
    check_inputs(material, viewer)
    points = np.asarray(points)
    normals = np.asarray(normals)
    n = len(points)
    dt = options.dtype
    out = np.empty((n, 3), dtype=dt)
    valid = np.ones(n, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    for start in range(0, n, max(int(options.chunk), 1)):
        stop = min(start + options.chunk, n)
        out[start:stop] = _shade_chunk(points[start:stop], normals[start:stop], valid[start:stop],
                                       material, lights, viewer, options)
    return out


def _shade_chunk(points, normals, valid, material, lights, viewer, options):
    dt = options.dtype
    with np.errstate(all="ignore"):
        p = np.asarray(points, dtype=np.float64).T - options.origin[:, None]
        rows_p = np.ascontiguousarray(p, dtype=dt)                       # (3, n)
        rows_n = np.ascontiguousarray(np.asarray(normals, dtype=np.float64).T, dtype=dt)
    rgb = shade_rows(rows_p, rows_n, valid, material, lights, viewer, options)
    return np.ascontiguousarray(rgb.T)


def _pow01(t: np.ndarray, n: float, dt) -> np.ndarray:
    """``t ** n`` for ``t (k,)`` in [0, 1] and ``n >= 0``, where ``t = 0``
    means "no specular" and gives 0 (also for ``n = 0``). Modifies ``t``.

    Whole exponents up to 256 by repeated squaring (a few multiplications);
    others in float32 as ``exp(n * log(t))``, which NumPy evaluates with SIMD
    several times faster than ``np.power`` (absolute error below 1e-7 on
    [0, 1]); float64 with ``np.power``.
    """
    if n == 0.0:
        return (t > 0).astype(dt)
    if float(n).is_integer() and n <= 256:
        e = int(n)
        base = t
        result = None
        while True:
            if e & 1:
                if result is None:
                    result = base.copy() if e > 1 else base
                else:
                    np.multiply(result, base, out=result)
            e >>= 1
            if not e:
                return result
            np.multiply(base, base, out=base)
    if dt == np.float32:
        np.log(t, out=t)
        np.multiply(t, dt(n), out=t)
        return np.exp(t, out=t)
    return np.power(t, dt(n), out=t)


def shade_soa(px, py, pz, nx, ny, nz, valid, material: Material, lights, viewer: Viewer | None,
              options: ShadeOptions | None = None, *, finite: bool = False):
    """The lighting model on structure-of-arrays input.

    - ``px, py, pz`` ``(n,) float``: world positions *minus* ``options.origin``.
    - ``nx, ny, nz`` ``(n,) float``: unit world normals.
    - ``valid`` ``(n,) bool`` or None: False where there is no normal (ambient only).
    - ``finite``: the caller guarantees that every input is finite (skips the
      checks; non-finite points otherwise get the ambient term only).

    Returns ``[r, g, b]``, three ``(n,)`` arrays of ``options.dtype``. See
    :func:`shade_rows`, which this stacks its input for.
    """
    options = options or ShadeOptions()
    dt = options.dtype
    rows_p = np.stack([np.asarray(a, dtype=dt) for a in (px, py, pz)])
    rows_n = np.stack([np.asarray(a, dtype=dt) for a in (nx, ny, nz)])
    return list(shade_rows(rows_p, rows_n, valid, material, lights, viewer, options, finite=finite))


def shade_rows(P, N, valid, material: Material, lights, viewer: Viewer | None,
               options: ShadeOptions | None = None, *, finite: bool = False, out=None,
               texels=None, cd=None, split: bool = False) -> np.ndarray:
    """The kernel of :func:`shade_points`, on stacked rows.

    - ``P`` ``(3, n)``: world positions *minus* ``options.origin``, one row per
      coordinate (each row contiguous: that is what NumPy vectorises best, and
      one call then serves three coordinates).
    - ``N`` ``(3, n)``: unit world normals. A zero normal gets the ambient term only.
    - ``valid`` ``(n,) bool`` or None: False where there is no normal.
    - ``finite``: the caller guarantees that all input is finite.
    - ``out`` ``(3, n)``: optional output array; or ``texels`` ``(n, 4)``:
      write RGBA texels (alpha 1) instead, and return them.
    - ``cd`` ``(3, n) float32``: Cd per point, instead of the material's
      (spec 10); ``split``: return the two factors instead, ``(6, n)``: rows
      0-2 what Cd multiplies (``Ia Ka + diffuse light``), rows 3-5 the
      specular term (see :func:`shade_cosines`).

    Both of ``options.dtype`` (converted otherwise; never modified). Returns
    ``(3, n)`` RGB of ``options.dtype``, finite. The material must be valid
    (``shade_points`` validates it); with Ks > 0 and no viewer there is no
    specular here. The directions are normalised here and the model itself is
    :func:`shade_cosines`.
    """
    options = options or ShadeOptions()
    dt = options.dtype
    o = options.origin
    P = np.asarray(P, dtype=dt)
    N = np.asarray(N, dtype=dt)
    with np.errstate(all="ignore"):
        ok = None if valid is None else np.asarray(valid, dtype=bool)
        if not finite:
            fin = np.isfinite(P).all(axis=0) & np.isfinite(N).all(axis=0)
            ok = fin if ok is None else ok & fin
        if ok is not None and not ok.all():
            # No NaN may flow through arithmetic. A zero normal gives no diffuse
            # and no specular term, so these points get the ambient term only.
            P = np.where(ok, P, dt(0.0))
            N = np.where(ok, N, dt(0.0))

        use_spec = uses_specular(material, viewer)
        ndv = V = None
        if use_spec:
            if viewer.kind == "PERSPECTIVE":
                V = (viewer.position - o).astype(dt)[:, None] - P
                normalize_rows(V, dt)                       # V = 0 where the viewer is at P
            elif viewer.kind == "RAYS":
                V = np.asarray(viewer.direction, dtype=dt)           # (3, n): one per point
            else:
                V = np.asarray(viewer.direction, dtype=dt)[:, None]
            ndv = dot3(N, V)

        shining = [light for light in lights if light_shines(light, o)]

        def terms():
            for light in shining:
                d2 = at_light = cos_spot = None
                if light.kind == "SUN":
                    L = (-light.axis).astype(dt)[:, None]
                else:
                    L = (light.position - o).astype(dt)[:, None] - P
                    _, d2, at_light = normalize_rows(L, dt)   # L = 0 where the light is at P
                    if light.kind == "SPOT":
                        cos_spot = dot3(L, -light.axis.astype(dt)[:, None])
                ndl = dot3(N, L)
                ldv = dot3(L, V) if use_spec else None
                att = attenuation(light, d2, at_light, cos_spot, options)
                if options.shadows is not None:
                    # vis_l (spec 1, 11): the light's unoccluded share per point.
                    vis = options.shadows.visibility(light, P, N, ndl, att, o, dt)
                    if vis is not None:
                        att = vis if att is None else np.multiply(att, vis, out=att)
                yield light, ndl, ldv, att

        rgb = shade_cosines(P.shape[1], ndv, terms(), material, options, out=out, texels=texels,
                            n_terms=len(shining), cd=cd, split=split)
    return rgb


def uses_specular(material: Material, viewer: Viewer | None) -> bool:
    """Whether the specular term is evaluated: Ks > 0 and a viewer."""
    return material.ks > 0.0 and viewer is not None


def light_shines(light: Light, origin) -> bool:
    """False for a light that adds nothing (zero or non-finite colour) or
    whose position, relative to ``origin``, is not finite."""
    if not (np.all(np.isfinite(light.color)) and np.any(light.color != 0)):
        return False
    return light.kind == "SUN" or bool(np.all(np.isfinite(light.position - origin)))


def attenuation(light: Light, d2, at_light, cos_spot, options: ShadeOptions):
    """The factor ``att`` of one light, ``(n,)`` of ``options.dtype``, or None
    for 1 everywhere.

    - ``d2`` ``(n,)``: squared distance to the light (None for a SUN);
      ``at_light`` ``(n,) bool`` or None: points at the light itself, which
      get 0 under the inverse-square law.
    - ``cos_spot`` ``(n,)``: for a SPOT, cos of the angle between its axis
      and the direction from the light to the point.

    Inverse-square (``1/d^2``) with ``options.attenuation`` INVERSE_SQUARE or
    PHYSICAL units, for every light but a SUN; times the spot cone.
    """
    dt = options.dtype
    att = None
    if d2 is not None and (options.attenuation == "INVERSE_SQUARE" or options.units == "PHYSICAL"):
        att = np.divide(dt(1.0), d2)
        if at_light is not None:
            att[at_light] = 0.0
    if light.kind == "SPOT":
        mask = spot_mask(cos_spot, light.spot_size, light.spot_blend, dt)
        att = mask if att is None else np.multiply(att, mask, out=att)
    return att


#: The colour products of :func:`shade_cosines` are cut into blocks of at
#: most this many multiply-adds: OpenBLAS computes a product that small on the
#: calling thread, and wakes its own threads for a larger one, which then
#: compete with the texture bake's threads (measured: the 2-thread shade
#: phase about twice as slow with unblocked products).
SERIAL_PRODUCT = 1 << 18


def shade_cosines(n: int, ndv, terms, material: Material, options: ShadeOptions | None = None,
                  out=None, *, texels=None, n_terms: int | None = None, cd=None,
                  split: bool = False) -> np.ndarray:
    """The model of spec 1-3 from the cosines between unit vectors.

    - ``n``: the number of points.
    - ``ndv`` ``(n,)``: N.V, or None when there is no specular term
      (:func:`uses_specular` false).
    - ``terms``: for each light that shines, ``(light, ndl, ldv, att)``:
      ``ndl (n,)`` N.L, ``ldv (n,)`` L.V (None without specular) and ``att``
      from :func:`attenuation` (None for 1).
    - ``out`` ``(3, n)``: optional output rows; or ``texels`` ``(n, 4)``:
      write RGBA texels instead (alpha 1), as the texture bake stores them.
    - ``n_terms``: the number of ``terms``, if known, so that the factor rows
      are allocated once (else they grow, with a copy, after the first light).

    A zero vector stands for "no direction" (no normal, the light or the
    viewer at the point): its cosines are 0, which gives no diffuse and no
    specular term. Phong: ``R.V = 2 (N.L)(N.V) - L.V``; Blinn:
    ``N.H = (N.L + N.V) / |L + V|`` with ``|L + V|^2 = 2 + 2 L.V``. All
    ``(n,)`` of ``options.dtype``; they may be modified. Returns ``(3, n)`` RGB
    (``out`` if given), or ``texels``; finite.

    The sum over lights is one matrix product: the factors ``F (m, n)`` (a
    row of ones for the ambient term, then per light its diffuse factor
    ``att max(0, N.L)`` and specular factor ``att spec``) times their colour
    weights ``W (m, 3)`` (``Ia Ka Cd``, ``Il Kd Cd``, ``Il Ks Cs``). NumPy hands
    it to BLAS, which needs neither a pass per channel and term nor the GIL.

    Per-point Cd (``cd (3, n)``) or ``split``: the weights ``W (m, 6)`` put
    the Cd rows (with Cd = 1) in columns 0-2 and the specular rows in 3-5,
    so one product gives both factors ``(6, n)`` (returned with ``split``;
    ``out`` then ``(6, n)``); with ``cd`` the colour is
    ``cd * factors[:3] + factors[3:]``.
    """
    options = options or ShadeOptions()
    dt = options.dtype
    with np.errstate(all="ignore"):
        per_point = cd is not None or split
        cd_rows = np.ones(3) if per_point else np.asarray(material.base_color, dtype=np.float64)
        cs = np.asarray(material.specular_color, dtype=np.float64)
        ia = np.asarray(material.ambient_color, dtype=np.float64)
        per_light = 1 if ndv is None else 2
        factors = _Rows(1 + per_light * (1 if n_terms is None else max(int(n_terms), 0)), n, dt)
        np.copyto(factors.next(), dt(1.0))
        weights = [ia * material.ka * cd_rows]             # (3,) per row of the factors
        spec_rows = []
        tmp = np.empty(n, dtype=dt)
        blinn = material.specular_model == "BLINN"
        for light, ndl, ldv, att in terms:
            il = np.asarray(light.color, dtype=np.float64)
            diffuse = np.maximum(ndl, dt(0.0), out=factors.next())
            if att is not None:
                diffuse *= att
            weights.append(il * material.kd * cd_rows)
            if ndv is None:
                continue
            t = factors.next()
            if blinn:
                hh = np.multiply(ldv, dt(2.0))
                hh += dt(2.0)                                   # |L + V|^2
                np.add(ndl, ndv, out=t)
                inv_h, _ = inverse_length(hh, dt)                # L + V = 0: no half vector, 0
                t *= inv_h
            else:
                # R.V with R = 2(N.L)N - L, without forming R.
                np.multiply(ndl, ndv, out=t)
                t *= dt(2.0)
                t -= ldv
            # spec where N.L > 0, N.V > 0 (a viewer behind the surface sees
            # no highlight) and R.V (N.H) > 0, else 0 (the clip below
            # zeroes R.V <= 0 and 0 ** n is 0). A product with the mask:
            # several times faster than a masked write (np.where).
            t *= np.minimum(ndl, ndv, out=tmp) > 0
            np.clip(t, dt(0.0), dt(1.0), out=t)
            spec = _pow01(t, material.shininess, dt)
            if spec is not t:
                np.copyto(t, spec)
            if att is not None:
                t *= att
            spec_rows.append(len(weights))
            weights.append(il * material.ks * cs)
        rows = factors.used()                                            # F (m, n)
        w = np.array(weights, dtype=dt)                                  # W (m, 3)
        if per_point:
            return _shade_split(rows, w, spec_rows, n, dt, out, texels, cd, split)
        block = max(1, SERIAL_PRODUCT // (4 * len(w)))
        if texels is not None:
            # (n, m) @ (m, 4): the fourth column gives alpha = 1 from the row of ones.
            w4 = np.concatenate([w, np.eye(len(w), 1, dtype=dt)], axis=1)
            for a in range(0, n, block):
                np.matmul(rows[:, a:a + block].T, w4, out=texels[a:a + block])
            rgb, colour = texels, texels[:, :3]
        else:
            rgb = colour = np.empty((3, n), dtype=dt) if out is None else out
            for a in range(0, n, block):
                np.matmul(w.T, rows[:, a:a + block], out=rgb[:, a:a + block])    # (3, m) @ (m, b)
        # Every term is >= 0, so a NaN or Inf anywhere shows in the maximum
        # (a cheap test; the exact one below).
        if rgb.size and not np.isfinite(rgb.max()):
            colour[~np.isfinite(colour)] = 0.0
    return rgb


def _shade_split(rows, w, spec_rows, n, dt, out, texels, cd, split):
    """The end of :func:`shade_cosines` with per-point Cd or ``split``."""
    w6 = np.zeros((len(w), 6), dtype=dt)
    is_spec = np.zeros(len(w), bool)
    is_spec[spec_rows] = True
    w6[~is_spec, :3] = w[~is_spec]
    w6[is_spec, 3:] = w[is_spec]
    six = out if split and out is not None else np.empty((6, n), dtype=dt)
    block = max(1, SERIAL_PRODUCT // (4 * len(w)))
    for a in range(0, n, block):
        np.matmul(w6.T, rows[:, a:a + block], out=six[:, a:a + block])      # (6, m) @ (m, b)
    if six.size and not np.isfinite(six.max()):
        six[~np.isfinite(six)] = 0.0
    if split:
        return six
    colour = six[:3]
    colour *= np.asarray(cd, dtype=dt)
    colour += six[3:]
    if texels is not None:
        texels[:, :3] = colour.T
        texels[:, 3] = 1.0
        return texels
    if out is not None:
        out[...] = colour
        return out
    return np.ascontiguousarray(colour)


class _Rows:
    """Rows of ``(n,)`` factors, handed out one by one from one ``(m, n)``
    block (sized for the lights when their number is known, else grown by
    doubling), so that a matrix product can
    take them all at once without a copy."""

    def __init__(self, capacity: int, n: int, dt):
        self.block = np.empty((capacity, n), dtype=dt)
        self.count = 0

    def next(self) -> np.ndarray:
        if self.count == len(self.block):
            self.block = np.concatenate([self.block, np.empty_like(self.block)])   # doubled
        self.count += 1
        return self.block[self.count - 1]

    def used(self) -> np.ndarray:
        return self.block[:self.count]


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Column-wise dot products of stacked rows: ``(3, n)`` and ``(3, n)``
    (either may be a constant ``(3, 1)``) -> ``(n,)``. ``einsum`` does it in
    one pass, about twice as fast as a product and a sum over axis 0."""
    if a.shape[1] == b.shape[1]:
        return np.einsum("ij,ij->j", a, b)
    if a.shape[1] == 1:
        return np.einsum("i,ij->j", a[:, 0], b)
    return np.einsum("ij,i->j", a, b[:, 0])


def normalize_rows(v: np.ndarray, dt, eps: float = MIN_DISTANCE):
    """Normalise the columns of ``v (3, n)`` of ``dt`` in place; columns whose
    length is not above ``eps`` (``MIN_DISTANCE``, for the directions to
    lights and to the viewer) or not finite become 0. Returns ``(inv (n,),
    d2 (n,), bad)``: ``1/|v|`` (0 for the zeroed columns), ``|v|^2`` and the
    ``(n,) bool`` mask of the zeroed columns (None if there are none)."""
    d2 = dot3(v, v)
    inv, bad = inverse_length(d2, dt, eps)
    if bad is not None:
        v[:, bad] = 0.0
    v *= inv
    return inv, d2, bad


def inverse_length(d2: np.ndarray, dt, eps: float = MIN_DISTANCE):
    """``1/sqrt(d2)`` for squared lengths ``d2 (n,)`` of ``dt``; 0 where the
    length is not above ``eps``, not finite, or ``d2`` negative (rounding).
    Returns ``(inv (n,), bad)``, ``bad`` the ``(n,) bool`` mask of those
    zeroes, or None if there are none."""
    eps = dt(eps)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv = np.sqrt(d2)
        bad = None
        if inv.shape[0] and not (inv.min() > eps and inv.max() < np.inf):      # also catches NaN
            bad = ~((inv > eps) & (inv < np.inf))
            inv[bad] = np.inf                                  # 1/inf = 0
        np.divide(dt(1.0), inv, out=inv)
    return inv, bad


def spot_mask(cos_angle: np.ndarray, spot_size: float, spot_blend: float, dt=np.float32) -> np.ndarray:
    """Spot cone factor for ``cos_angle (n,)`` = cos of the angle between the
    spot's axis and the direction from the light to the point.

    0 outside the cone of half-angle ``spot_size / 2``; inside, 1, smoothed
    over the outer ``spot_blend`` fraction of the cone's cosine range by a
    smoothstep (as Blender's spot blend).
    """
    cos_half = math.cos(min(max(spot_size, 0.0), math.pi) / 2.0)
    inside = cos_angle > dt(cos_half)
    spread = (1.0 - cos_half) * max(min(spot_blend, 1.0), 0.0)
    if spread <= 0.0:
        return inside.astype(dt)
    t = np.clip((cos_angle - dt(cos_half)) / dt(spread), 0.0, 1.0).astype(dt)
    smooth = t * t * (dt(3.0) - dt(2.0) * t)
    return np.where(inside, smooth, dt(0.0)).astype(dt)
