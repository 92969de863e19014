"""Confidence intervals used by every evaluation table (95 %, two-sided)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["mean_interval", "wilson_interval"]


def wilson_interval(successes: int, n: int, z: float = 1.96) -> list[float]:
    """Wilson score interval of a binomial rate ``successes / n`` (``[nan, nan]`` for ``n = 0``)."""
    if n == 0:
        return [float("nan"), float("nan")]
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return [max(0.0, centre - half), min(1.0, centre + half)]


def mean_interval(values: Sequence[float] | np.ndarray, z: float = 1.96) -> list[float]:
    """Normal-approximation interval of a mean, ``mean +- z * std / sqrt(n)`` (``ddof = 1``).

    ``[nan, nan]`` for fewer than two values.
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return [float("nan"), float("nan")]
    half = z * float(np.std(values, ddof=1)) / math.sqrt(len(values))
    return [float(np.mean(values) - half), float(np.mean(values) + half)]
