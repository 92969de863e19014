"""Raster drawing on square RGB images of the normalised workspace ``[-1, 1]^2`` (numpy only).

World ``x`` runs along image columns and ``y`` along rows (row 0 at ``y = -1``), the
convention of :mod:`fpg_gym.core.geometry`. Used by the envs' ``rgb_array`` renderers.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

__all__ = ["draw_disk", "draw_polyline", "to_pixels"]


def to_pixels(points: np.ndarray, side: int) -> np.ndarray:
    """Continuous pixel coordinates ``(row, col)`` of world points for a square image."""
    p = np.asarray(points, dtype=np.float64)
    return np.stack([(p[..., 1] + 1.0) * side / 2.0, (p[..., 0] + 1.0) * side / 2.0], axis=-1)


def draw_disk(img: np.ndarray, centre: Sequence[float], radius: float, colour) -> None:
    """Fill the disk of ``radius`` pixels around the world point ``centre`` with ``colour`` (in place)."""
    side = img.shape[0]
    r, c = to_pixels(np.asarray(centre, dtype=np.float64), side)
    r0, r1 = max(0, int(r - radius - 1)), min(side, int(r + radius + 2))
    c0, c1 = max(0, int(c - radius - 1)), min(side, int(c + radius + 2))
    if r0 >= r1 or c0 >= c1:
        return
    rr, cc = np.mgrid[r0:r1, c0:c1]
    mask = (rr + 0.5 - r) ** 2 + (cc + 0.5 - c) ** 2 <= radius * radius
    img[r0:r1, c0:c1][mask] = colour


def draw_polyline(img: np.ndarray, points: np.ndarray, colour, thickness: int) -> None:
    """Draw the polyline through the world points ``points`` ``(N, 2)``, ``thickness`` pixels wide (in place)."""
    side = img.shape[0]
    px = to_pixels(points, side)
    if len(px) < 2:
        return
    seg = np.diff(px, axis=0)
    n = np.maximum(1, np.ceil(np.hypot(*seg.T) * 2).astype(int))
    starts = np.repeat(px[:-1], n + 1, axis=0)
    steps = np.repeat(seg, n + 1, axis=0)
    frac = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in n])[:, None]
    pts = np.floor(starts + frac * steps).astype(int)
    half = thickness // 2
    offs = np.arange(-half, thickness - half)
    shape = (len(pts), thickness, thickness)
    rr = np.broadcast_to(pts[:, 0, None, None] + offs[None, :, None], shape).ravel()
    cc = np.broadcast_to(pts[:, 1, None, None] + offs[None, None, :], shape).ravel()
    ok = (rr >= 0) & (rr < side) & (cc >= 0) & (cc < side)
    img[rr[ok], cc[ok]] = colour
