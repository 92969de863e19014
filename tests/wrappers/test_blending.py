"""Blending: DBSCAN typicality, stable weights, every mode, degenerate inputs."""

from __future__ import annotations

import numpy as np
import pytest

from fpg_gym.wrappers import BLEND_MODES, blend, blend_weights, cluster_typicality


def _chunks(k=4, seed=0):
    return np.random.default_rng(seed).normal(size=(k, 8, 2)) * 0.01


def test_weights_match_the_formula():
    u = np.array([0.1, 0.3, 0.2, 0.5])
    typ = np.array([0.5, 0.5, 0.25, 0.25])
    expected = np.exp(-5.0 * u) * typ
    assert np.allclose(blend_weights(u, typ, 5.0), expected / expected.sum())


@pytest.mark.parametrize(
    "tfds",
    [np.zeros(4), np.full(4, 1e300), np.full(4, 1e-300), np.array([1e308, 0.0, -0.0, 1e-308]),
     np.array([np.inf, 1.0, 2.0, 3.0]), np.full(4, np.inf), np.array([1e5, 1e5 + 1, 1e5 + 2, 1e5 + 3])],
)
@pytest.mark.parametrize("mode", BLEND_MODES)
def test_never_nan(tfds, mode):
    res = blend(_chunks(), tfds, mode=mode, rng=np.random.default_rng(0))
    assert np.isfinite(res.chunk).all() and np.isfinite(res.weights).all()
    assert res.weights.sum() == pytest.approx(1.0)


def test_single_candidate_and_singletons():
    one = blend(_chunks(1), np.array([3.0]))
    assert np.allclose(one.chunk, _chunks(1)[0]) and one.weights.tolist() == [1.0]
    far = np.arange(4)[:, None, None] * np.ones((4, 8, 2)) * 10.0
    labels, typ = cluster_typicality(far, eps=0.5)
    assert len(set(labels.tolist())) == 4 and np.allclose(typ, 0.25)
    res = blend(far, np.zeros(4), mode="weighted")
    assert np.allclose(res.chunk, far.mean(0))


def test_nan_tfds_is_an_error():
    with pytest.raises(ValueError, match="NaN"):
        blend(_chunks(), np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="blend mode"):
        blend(_chunks(), np.zeros(4), mode="mean")
    with pytest.raises(ValueError, match=r"\(4,\)"):
        blend(_chunks(), np.zeros(3))


def test_cluster_mode_never_averages_two_modes():
    up = np.ones((3, 8, 2))
    down = -np.ones((2, 8, 2))
    chunks = np.concatenate([up, down])
    weighted = blend(chunks, np.zeros(5), mode="weighted")
    # equal TFDS: weights are the typicalities 3/5 (x3) and 2/5 (x2), normalised -> 9/13 up
    assert np.allclose(weighted.chunk, 9 / 13 - 4 / 13)
    cluster = blend(chunks, np.zeros(5), mode="cluster")
    assert np.allclose(cluster.chunk, 1.0)
    best = blend(chunks, np.array([0.0, 0.0, 0.0, -10.0, 0.0]), mode="best", temperature=1.0)
    assert best.chosen == 3 and np.allclose(best.chunk, -1.0)
    assert blend(chunks, np.zeros(5), mode="first").chosen == 0


def test_random_weights_blend_ignores_tfds_and_is_seeded():
    chunks = np.arange(4)[:, None, None] * np.ones((4, 8, 2))
    a = blend(chunks, np.array([0.0, 1e3, 1e3, 1e3]), mode="random-weights", rng=np.random.default_rng(1))
    b = blend(chunks, np.array([1e3, 1e3, 1e3, 0.0]), mode="random-weights", rng=np.random.default_rng(1))
    assert np.allclose(a.weights, b.weights) and a.weights.min() > 0  # TFDS plays no part
    assert np.allclose(a.chunk, np.tensordot(a.weights, chunks, axes=1))
    c = blend(chunks, np.zeros(4), mode="random-weights", rng=np.random.default_rng(2))
    assert not np.allclose(a.weights, c.weights)
