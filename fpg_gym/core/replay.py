"""Diffusion Policy's replay-buffer layout in zarr 2, shared by the tasks' data modules.

A store holds per-step arrays under ``data/`` (time along axis 0), the cumulative
``meta/episode_ends`` (int64) and free-form root attributes. Diffusion Policy's
``ReplayBuffer`` reads such a store as it is (a folder, or a ``.zip`` ``ZipStore``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["ReplayArrays", "dp_compressor", "dp_optimal_chunks", "read_replay", "require_zarr2"]


def require_zarr2(what: str = "replay buffers") -> Any:
    """The ``zarr`` module, checked to be 2.x (Diffusion Policy's replay-buffer format)."""
    try:
        import zarr
    except ImportError as exc:  # pragma: no cover - zarr is a dependency
        raise ImportError(f"{what} need zarr 2.x: pip install 'zarr>=2.16,<3'") from exc
    if int(zarr.__version__.split(".")[0]) >= 3:  # pragma: no cover - depends on the installation
        raise ImportError(f"{what} need zarr 2.x (Diffusion Policy's format); found {zarr.__version__}")
    return zarr


def dp_compressor() -> Any:
    """Diffusion Policy's default compressor: Blosc lz4, level 5, no shuffle."""
    import numcodecs

    return numcodecs.Blosc(cname="lz4", clevel=5, shuffle=numcodecs.Blosc.NOSHUFFLE)


def dp_optimal_chunks(shape: tuple[int, ...], dtype: Any, target_chunk_bytes: float = 2e6) -> tuple[int, ...]:
    """Diffusion Policy's ``get_optimal_chunks``: chunk the leading (time) axis to about ``target_chunk_bytes``."""
    itemsize = np.dtype(dtype).itemsize
    rshape = list(shape[::-1])
    split_idx = len(shape) - 1
    for i in range(len(shape) - 1):
        this_bytes = itemsize * np.prod(rshape[:i])
        next_bytes = itemsize * np.prod(rshape[: i + 1])
        if this_bytes <= target_chunk_bytes < next_bytes:
            split_idx = i
    rchunks = rshape[:split_idx]
    item_bytes = itemsize * np.prod(rshape[:split_idx])
    rchunks.append(min(rshape[split_idx], math.ceil(target_chunk_bytes / item_bytes)))
    rchunks.extend([1] * (len(shape) - len(rchunks)))
    return tuple(int(c) for c in rchunks[::-1])


@dataclass
class ReplayArrays:
    """What :func:`read_replay` read: ``data`` arrays cut at the last episode end, the ends, the attributes."""

    data: dict[str, np.ndarray]
    episode_ends: np.ndarray  # (E,) int64, strictly increasing
    attrs: dict[str, Any]

    @property
    def num_steps(self) -> int:
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0


def read_replay(path: str | Path, what: str, required: Sequence[str], keys: Sequence[str] | None = None,
                max_episodes: int | None = None) -> ReplayArrays:
    """Read a replay store (folder or ``.zip``) into memory.

    Args:
        path: the store.
        what: what the store should be, for error messages (e.g. ``"PushT replay buffer"``).
        required: ``data/...`` keys that must be present (``meta/episode_ends`` always is).
        keys: the ``data`` arrays to read (default: all of them).
        max_episodes: read only the first episodes.

    Raises ``ValueError`` for a missing path, missing arrays or episode ends that do not increase.
    """
    zarr = require_zarr2(what + "s")
    path = Path(path).expanduser()
    if not path.exists():
        raise ValueError(f"{what} {str(path)!r} does not exist")
    store = zarr.ZipStore(str(path), mode="r") if path.is_file() else zarr.DirectoryStore(str(path))
    try:
        try:
            root = zarr.open_group(store=store, mode="r")
        except (KeyError, ValueError, OSError) as err:  # zarr raises PathNotFoundError (a ValueError) and others
            raise ValueError(f"{path} is not a {what}: expected a zarr group ({err})") from err
        missing = [k for k in (*required, "meta/episode_ends") if k not in root]
        if missing:
            raise ValueError(f"{path} is not a {what}: it lacks {missing}")
        ends = np.asarray(root["meta/episode_ends"][:], dtype=np.int64)
        if max_episodes is not None:
            ends = ends[:max_episodes]
        n = int(ends[-1]) if len(ends) else 0
        names = list(keys) if keys is not None else list(root["data"].array_keys())
        data = {k: np.asarray(root["data"][k][:n]) for k in names}
        attrs = dict(root.attrs)
    finally:
        if hasattr(store, "close"):
            store.close()
    if np.any(np.diff(np.concatenate([[0], ends])) <= 0):
        raise ValueError(f"{path}: meta/episode_ends must be strictly increasing and positive")
    return ReplayArrays(data, ends, attrs)
