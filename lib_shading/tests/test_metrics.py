"""The evaluation's error metrics against a hand-computed case."""

import math

import numpy as np
import pytest

from lib_shading.evaluation import metrics

# Four texels, RGB. Differences (result - truth) per texel:
#   t0: (0.1, 0, 0)   t1: (0, -0.2, 0)   t2: (0, 0, 0)   t3: (0.3, 0.3, -0.4)
# and a fifth texel with no truth (NaN), which every metric ignores.
TRUTH = np.array([[0.5, 0.5, 0.5], [0.2, 0.4, 0.6], [1.0, 1.0, 1.0], [0.1, 0.1, 0.5], [np.nan] * 3])
RESULT = np.array([[0.6, 0.5, 0.5], [0.2, 0.2, 0.6], [1.0, 1.0, 1.0], [0.4, 0.4, 0.1], [9.0, 9.0, 9.0]])


def test_rmse_by_hand():
    # Sum of squares: 0.01 + 0.04 + 0 + (0.09 + 0.09 + 0.16) = 0.39 over 4 * 3 = 12 values.
    assert metrics.rmse(RESULT, TRUTH) == pytest.approx(math.sqrt(0.39 / 12), rel=1e-12)


def test_max_and_p99_by_hand():
    # Per-texel worst channel: 0.1, 0.2, 0, 0.4.
    np.testing.assert_allclose(np.sort(metrics.texel_errors(RESULT, TRUTH)), [0.0, 0.1, 0.2, 0.4], atol=1e-12)
    assert metrics.max_error(RESULT, TRUTH) == pytest.approx(0.4)
    # Linear interpolation at rank 0.99 * (4 - 1) = 2.97 between 0.2 and 0.4: 0.2 + 0.97 * 0.2.
    assert metrics.p99(RESULT, TRUTH) == pytest.approx(0.394, rel=1e-12)


def test_highlight_share_by_hand():
    # Specular parts (grey, so the per-texel energy is the value). Peak 1.0,
    # highlight = texels above 0.1: t0 (1.0), t1 (0.5), t2 (0.2); t3 (0.05) is not in it.
    truth = np.array([[1.0] * 3, [0.5] * 3, [0.2] * 3, [0.05] * 3])
    result = np.array([[0.6] * 3, [0.5] * 3, [0.0] * 3, [0.3] * 3])
    # (0.6 + 0.5 + 0.0) / (1.0 + 0.5 + 0.2) = 1.1 / 1.7
    assert metrics.highlight_share(result, truth) == pytest.approx(1.1 / 1.7, rel=1e-12)
    # Coloured: the energy is the channel mean.
    col = np.array([[3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert metrics.highlight_share(col * 0.5, col) == pytest.approx(0.5)
    assert math.isnan(metrics.highlight_share(truth, np.zeros_like(truth)))


def test_exact_result_has_zero_error():
    m = metrics.all_metrics(TRUTH, TRUTH, TRUTH[:4], TRUTH[:4])
    assert m["rmse"] == 0 and m["max"] == 0 and m["p99"] == 0 and m["highlight_share"] == pytest.approx(1.0)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        metrics.rmse(RESULT[:3], TRUTH)
