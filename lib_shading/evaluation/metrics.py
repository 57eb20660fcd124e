"""Error metrics of a shaded result against a truth: RMSE, max, p99 and the
highlight share (an evaluation tool; the shader never imports it).

All metrics take ``result`` and ``truth`` as ``(k, 3)`` RGB arrays (or
images ``(..., 3)``), and use only the texels where the truth is finite
(NaN marks "no truth here", e.g. an uncovered texel).

Definitions (per texel ``k``, channel ``c``, ``d = result - truth``):

- ``rmse``: ``sqrt(mean over k and c of d^2)``.
- per-texel error ``e_k = max_c |d_kc|`` (the worst channel).
- ``max``: ``max_k e_k``.
- ``p99``: the 99th percentile of ``e_k`` (NumPy's linear interpolation).
- ``highlight_share``: the share of the highlight's energy captured. With
  ``s`` the specular part alone (the image shaded with Ka = Kd = 0) and its
  per-texel energy the mean over the channels, the highlight is the set
  ``H = {k : truth_s_k > fraction * max_k truth_s_k}`` (``fraction`` 0.1 by
  default, the lobe above a tenth of its peak). Then
  ``highlight_share = sum_{k in H} result_s_k / sum_{k in H} truth_s_k``:
  1 is exact, below 1 the highlight is dimmed or smeared out of its lobe
  (Gouraud missing a highlight inside a face gives about 0), above 1 it is
  spread too bright. NaN when the truth has no highlight (``max = 0``).
"""

from __future__ import annotations

import numpy as np

HIGHLIGHT_FRACTION = 0.1


def _pair(result, truth):
    r = np.asarray(result, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(truth, dtype=np.float64).reshape(-1, 3)
    if r.shape != t.shape:
        raise ValueError(f"result {r.shape} and truth {t.shape} differ in shape")
    ok = np.all(np.isfinite(t), axis=1)
    return r[ok], t[ok]


def texel_errors(result, truth) -> np.ndarray:
    """``(k,) float64``: the worst channel's absolute error at each texel with a truth."""
    r, t = _pair(result, truth)
    return np.abs(r - t).max(axis=1) if len(r) else np.zeros(0)


def rmse(result, truth) -> float:
    r, t = _pair(result, truth)
    return float(np.sqrt(np.mean((r - t) ** 2))) if len(r) else 0.0


def max_error(result, truth) -> float:
    e = texel_errors(result, truth)
    return float(e.max()) if len(e) else 0.0


def p99(result, truth) -> float:
    e = texel_errors(result, truth)
    return float(np.percentile(e, 99.0)) if len(e) else 0.0


def highlight_share(result_spec, truth_spec, fraction: float = HIGHLIGHT_FRACTION) -> float:
    r, t = _pair(result_spec, truth_spec)
    te = t.mean(axis=1)
    re = r.mean(axis=1)
    peak = te.max() if len(te) else 0.0
    if not peak > 0:
        return float("nan")
    mask = te > fraction * peak
    return float(re[mask].sum() / te[mask].sum())


def all_metrics(result, truth, result_spec=None, truth_spec=None, fraction: float = HIGHLIGHT_FRACTION) -> dict:
    """The four metrics as a dict (``highlight_share`` only with the specular parts)."""
    out = {"rmse": rmse(result, truth), "max": max_error(result, truth), "p99": p99(result, truth)}
    if result_spec is not None and truth_spec is not None:
        out["highlight_share"] = highlight_share(result_spec, truth_spec, fraction)
    return out
