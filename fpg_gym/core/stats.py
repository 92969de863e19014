"""Confidence intervals used by every evaluation table (95 %, two-sided).

* rates (success, collision): :func:`wilson_interval`, always inside ``[0, 1]``;
* means of bounded quantities (path lengths and counts ``>= 0``, scores and SPL in ``[0, 1]``):
  :func:`t_interval`, Student-t clipped to the quantity's range;
* means of unbounded quantities (paired differences): :func:`mean_interval` (normal approximation).

Tables record which one they used under ``ci_method`` (:data:`CI_METHODS` names).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["CI_METHODS", "mean_interval", "t_interval", "wilson_interval"]

#: the interval names a table's ``ci_method`` uses, and how a figure names them
CI_METHODS = {"wilson": "95% Wilson", "t": "95% t", "normal": "95% normal"}


def wilson_interval(successes: int, n: int, z: float = 1.96) -> list[float]:
    """Wilson score interval of a binomial rate ``successes / n`` (``[nan, nan]`` for ``n = 0``).

    Always inside ``[0, 1]`` and around the rate: ``0 / n`` gives a lower end of exactly 0, ``n / n`` an upper
    end of exactly 1 (not the ``1 - 1e-16`` of round-off).
    """
    if n == 0:
        return [float("nan"), float("nan")]
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return [min(max(0.0, centre - half), p), max(min(1.0, centre + half), p)]


def mean_interval(values: Sequence[float] | np.ndarray, z: float = 1.96) -> list[float]:
    """Normal-approximation interval of a mean, ``mean +- z * std / sqrt(n)`` (``ddof = 1``).

    ``[nan, nan]`` for fewer than two values. Unbounded: for a bounded quantity use :func:`t_interval`.
    """
    values = np.asarray(values, dtype=np.float64)
    if len(values) < 2:
        return [float("nan"), float("nan")]
    half = z * float(np.std(values, ddof=1)) / math.sqrt(len(values))
    return [float(np.mean(values) - half), float(np.mean(values) + half)]


def t_interval(values: Sequence[float] | np.ndarray, lower: float | None = None, upper: float | None = None,
               confidence: float = 0.95) -> list[float]:
    """Student-t interval of a mean, ``mean +- t_{n-1} * std / sqrt(n)`` (``ddof = 1``), clipped to ``[lower, upper]``.

    ``lower`` / ``upper`` are the range the quantity lives in (``lower=0`` for lengths and counts,
    ``0, 1`` for scores and SPL; None: unbounded on that side). The mean lies in that range, so clipping
    never drops it from the interval; it stops a mean near a bound from getting an interval past it
    (a mean PushT score of 0.968 over 50 episodes has the normal interval ``[0.926, 1.009]``; clipped:
    ``[0.925, 1.0]``). ``[nan, nan]`` for fewer than two values.
    """
    from scipy.stats import t as student_t

    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if lower is not None and upper is not None and lower > upper:
        raise ValueError(f"lower must be <= upper, got {lower} > {upper}")
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    if n < 2:
        return [float("nan"), float("nan")]
    mean = float(np.mean(values))
    half = float(student_t.ppf(0.5 + confidence / 2, n - 1)) * float(np.std(values, ddof=1)) / math.sqrt(n)
    lo, hi = mean - half, mean + half
    if lower is not None:
        lo, hi = max(lo, lower), max(hi, lower)
    if upper is not None:
        lo, hi = min(lo, upper), min(hi, upper)
    return [float(lo), float(hi)]
