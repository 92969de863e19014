"""Stage 2: uncertainty-guided action blending (paper Sec. "Uncertainty-Guided Action Blending").

For K candidate chunks ``a_k`` with TFDS scores ``U_k``:

* DBSCAN (scikit-learn) on the flattened normalised chunks gives labels ``c_k``;
  typicality ``typ_k = |{j : c_j = c_k}| / K`` (DBSCAN noise points, label -1, are
  each their own cluster of size 1);
* weights ``C_k = exp(-eta U_k) typ_k``, computed as ``softmax(-eta U + log typ)``
  in float64 so nothing underflows or divides by zero;
* the blended chunk is ``sum_k C_k a_k / sum_k C_k`` (``mode='weighted'``, the paper).

Alternatives: ``'first'`` and ``'random'`` (NoMaD executes one sample), ``'best'``
(argmax weight), ``'cluster'`` (weighted mean inside the cluster with the largest
total weight, so two modes are never averaged into a collision) and
``'random-weights'`` (a weighted mean with weights drawn from a flat Dirichlet: the
paper's "random blending" ablation, blending without the uncertainty signal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.cluster import DBSCAN

BLEND_MODES = ("weighted", "first", "random", "best", "cluster", "random-weights")


@dataclass
class BlendResult:
    chunk: np.ndarray  # (H, A) the executed chunk
    weights: np.ndarray  # (K,) normalised blending weights (one-hot for first/random/best)
    labels: np.ndarray  # (K,) DBSCAN labels
    typicality: np.ndarray  # (K,)
    chosen: int  # index of the representative candidate (argmax weight, or the pick)


def cluster_typicality(chunks: np.ndarray, eps: float = 0.5, min_samples: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """DBSCAN labels and typicality ``|cluster| / K`` for ``(K, H, A)`` chunks."""
    k = chunks.shape[0]
    flat = chunks.reshape(k, -1).astype(np.float64)
    if k == 1:
        return np.zeros(1, dtype=np.int64), np.ones(1)
    labels = DBSCAN(eps=eps, min_samples=min_samples).fit(flat).labels_.astype(np.int64)
    # give every noise point its own label so it counts as a cluster of size 1
    noise = np.flatnonzero(labels < 0)
    labels[noise] = labels.max(initial=-1) + 1 + np.arange(noise.size)
    counts = np.bincount(labels)
    return labels, counts[labels] / k


def blend_weights(tfds: np.ndarray, typicality: np.ndarray, temperature: float) -> np.ndarray:
    """``exp(-eta U) * typ`` normalised, via a stable softmax. Returns ``(K,)`` summing to 1.

    ``U = +inf`` gets weight 0 (unless every candidate is +inf: then the typicality alone
    decides); NaN in ``U`` is an error.
    """
    u = np.asarray(tfds, dtype=np.float64)
    typ = np.asarray(typicality, dtype=np.float64)
    if u.shape != typ.shape or u.ndim != 1:
        raise ValueError(f"tfds and typicality must both be (K,), got {u.shape} and {typ.shape}")
    if np.isnan(u).any():
        raise ValueError("TFDS contains NaN; cannot blend")
    if temperature < 0:
        raise ValueError(f"blend temperature must be >= 0, got {temperature}")
    if np.isposinf(u).all() or temperature == 0:
        logits = np.log(typ)
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            scaled = -temperature * u
        scaled = np.where(np.isposinf(u), -np.inf, scaled)
        scaled = np.where(np.isneginf(u), np.inf, scaled)
        if np.isposinf(scaled).any():  # -inf TFDS (only from overflowed inputs): those win
            scaled = np.where(np.isposinf(scaled), 0.0, -np.inf)
        logits = scaled + np.log(typ)
    logits = logits - logits.max()
    weights = np.exp(logits)
    return weights / weights.sum()


def blend(
    chunks: np.ndarray,
    tfds: np.ndarray,
    mode: str = "weighted",
    temperature: float = 5.0,
    dbscan_eps: float = 0.5,
    dbscan_min_samples: int = 1,
    rng: np.random.Generator | None = None,
) -> BlendResult:
    """Blend ``(K, H, A)`` normalised chunks scored by ``(K,)`` TFDS into one ``(H, A)`` chunk."""
    if mode not in BLEND_MODES:
        raise ValueError(f"blend mode must be one of {BLEND_MODES}, got {mode!r}")
    chunks = np.asarray(chunks, dtype=np.float64)
    if chunks.ndim != 3 or chunks.shape[0] < 1:
        raise ValueError(f"chunks must be (K, H, A) with K >= 1, got {chunks.shape}")
    k = chunks.shape[0]
    tfds = np.asarray(tfds, dtype=np.float64).reshape(-1)
    if tfds.shape != (k,):
        raise ValueError(f"tfds must be ({k},), got {tfds.shape}")
    labels, typ = cluster_typicality(chunks, dbscan_eps, dbscan_min_samples)
    weights = blend_weights(tfds, typ, temperature)
    if mode == "first" or mode == "random":
        pick = 0 if mode == "first" else int((rng or np.random.default_rng()).integers(k))
        onehot = np.zeros(k)
        onehot[pick] = 1.0
        return BlendResult(chunks[pick].copy(), onehot, labels, typ, pick)
    if mode == "random-weights":
        weights = (rng or np.random.default_rng()).dirichlet(np.ones(k))
    best = int(np.argmax(weights))
    if mode == "best":
        onehot = np.zeros(k)
        onehot[best] = 1.0
        return BlendResult(chunks[best].copy(), onehot, labels, typ, best)
    if mode == "cluster":
        totals = np.bincount(labels, weights=weights)
        winner = int(np.argmax(totals))
        inside = np.where(labels == winner, weights, 0.0)
        weights = inside / inside.sum()
        best = int(np.argmax(weights))
    chunk = np.tensordot(weights, chunks, axes=1)
    return BlendResult(chunk, weights, labels, typ, best)
