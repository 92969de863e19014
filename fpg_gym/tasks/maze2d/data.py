"""Expert demonstration datasets for Maze2D.

On-disk format ``fpg-gym-maze2d``, version 1: a directory holding

``maze2d.npz`` (``numpy.savez_compressed``) with ``N`` episodes:

=================  ===============  ===================================================
array              dtype / shape    meaning
=================  ===============  ===================================================
``maps``           uint8 (N, G, G)  occupancy, 1 = obstacle (``maps[i][row, col]``)
``starts``         float32 (N, 2)   start ``(x, y)`` in world units (``[-1, 1]^2``)
``goals``          float32 (N, 2)   goal ``(x, y)``
``trajectories``   float32 (N, H, 2) expert waypoints; ``[:, 0]`` = start, ``[:, -1]`` = goal
``map_seeds``      int64 (N,)       seed given to :func:`fpg_gym.tasks.maze2d.maps.generate_map`
=================  ===============  ===================================================

``meta.json`` with ``format`` (``"fpg-gym-maze2d"``), ``version`` (1), ``episodes``,
``horizon``, ``size``, ``map_style``, ``seed_start``, ``seed_end`` (exclusive), ``inflation``,
``min_separation``, ``fpg_gym_version`` and ``creation_args``.

Episode ``i`` uses map seed ``seed_start + i``; its start/goal are drawn from
``np.random.default_rng([map_seed, 1])`` with :func:`fpg_gym.tasks.maze2d.maps.sample_start_goal` and its
trajectory is :func:`fpg_gym.tasks.maze2d.expert.expert_plan`. By convention training data uses map seeds
from :data:`TRAIN_SEED_START` and evaluation uses map seeds from :data:`EVAL_SEED_START`, so
the two never overlap for fewer than a million training maps.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.tasks.maze2d.expert import expert_plan
from fpg_gym.tasks.maze2d.maps import (
    DEFAULT_INFLATION,
    DEFAULT_MIN_SEPARATION,
    MAP_STYLES,
    generate_map,
    sample_start_goal,
)
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START, TRAIN_SEED_START

__all__ = [
    "DATA_FILE",
    "EVAL_SEED_START",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "META_FILE",
    "TRAIN_SEED_START",
    "Maze2DDataset",
    "collect_maze2d",
    "load_maze2d_dataset",
    "sample_episode",
]

logger = logging.getLogger(__name__)


FORMAT_NAME = "fpg-gym-maze2d"
FORMAT_VERSION = 1
DATA_FILE = "maze2d.npz"
META_FILE = "meta.json"
_ARRAYS = ("maps", "starts", "goals", "trajectories", "map_seeds")


@dataclass
class Maze2DDataset:
    """A loaded Maze2D dataset (arrays as described in the module docstring)."""

    maps: np.ndarray
    starts: np.ndarray
    goals: np.ndarray
    trajectories: np.ndarray
    map_seeds: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.map_seeds.shape[0])

    @property
    def horizon(self) -> int:
        return int(self.trajectories.shape[1])

    @property
    def size(self) -> int:
        return int(self.maps.shape[1])


def sample_episode(
    map_seed: int,
    horizon: int = 32,
    size: int = 64,
    map_style: str = "mixed",
    inflation: float = DEFAULT_INFLATION,
    min_separation: float = DEFAULT_MIN_SEPARATION,
) -> dict[str, np.ndarray]:
    """One expert episode for ``map_seed``: ``map``, ``start``, ``goal``, ``trajectory``."""
    occ = generate_map(map_seed, size=size, style=map_style)
    rng = np.random.default_rng([int(map_seed), 1])
    start, goal = sample_start_goal(occ, rng, min_separation=min_separation, inflation=inflation)
    start32, goal32 = start.astype(np.float32), goal.astype(np.float32)
    traj = expert_plan(occ, start32, goal32, horizon=horizon, inflation=inflation)
    return {"map": occ.astype(np.uint8), "start": start32, "goal": goal32, "trajectory": traj}


def collect_maze2d(
    out_dir: str | Path,
    episodes: int,
    seed_start: int = TRAIN_SEED_START,
    horizon: int = 32,
    size: int = 64,
    map_style: str = "mixed",
    progress: bool = True,
    inflation: float = DEFAULT_INFLATION,
    min_separation: float = DEFAULT_MIN_SEPARATION,
) -> Path:
    """Generate ``episodes`` expert episodes on map seeds ``seed_start ..`` and save them.

    Args:
        out_dir: directory to create/overwrite ``maze2d.npz`` and ``meta.json`` in.
        episodes: number of episodes ``N`` (``>= 1``).
        seed_start: first map seed (``>= 0``).
        horizon: waypoints per trajectory ``H`` (``>= 2``).
        size: grid size ``G``.
        map_style: see :func:`fpg_gym.tasks.maze2d.maps.generate_map`.
        progress: show a tqdm progress bar.
        inflation: planning / sampling inflation radius (world units).
        min_separation: desired start-goal distance (world units).

    Returns:
        The output directory as a :class:`~pathlib.Path`.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if isinstance(seed_start, bool) or not isinstance(seed_start, (int, np.integer)):
        raise ValueError(f"seed_start must be an integer >= 0, got {seed_start!r}")
    if seed_start < 0:
        raise ValueError(f"seed_start must be an integer >= 0, got {seed_start!r}")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 2:
        raise ValueError(f"horizon must be an integer >= 2, got {horizon!r}")
    if map_style not in MAP_STYLES:
        raise ValueError(f"map_style must be one of {MAP_STYLES}, got {map_style!r}")
    episodes, seed_start, horizon, size = int(episodes), int(seed_start), int(horizon), int(size)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    maps = np.zeros((episodes, size, size), dtype=np.uint8)
    starts = np.zeros((episodes, 2), dtype=np.float32)
    goals = np.zeros((episodes, 2), dtype=np.float32)
    trajs = np.zeros((episodes, horizon, 2), dtype=np.float32)
    seeds = np.arange(seed_start, seed_start + episodes, dtype=np.int64)
    bar = tqdm(seeds, desc="maze2d", unit="ep", disable=not progress)
    for i, seed in enumerate(bar):
        ep = sample_episode(int(seed), horizon, size, map_style, inflation, min_separation)
        maps[i], starts[i], goals[i] = ep["map"], ep["start"], ep["goal"]
        trajs[i] = ep["trajectory"]

    np.savez_compressed(
        out / DATA_FILE, maps=maps, starts=starts, goals=goals, trajectories=trajs, map_seeds=seeds
    )
    from fpg_gym import __version__

    meta = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "episodes": episodes,
        "horizon": horizon,
        "size": size,
        "map_style": map_style,
        "seed_start": seed_start,
        "seed_end": seed_start + episodes,
        "inflation": float(inflation),
        "min_separation": float(min_separation),
        "fpg_gym_version": __version__,
        "creation_args": {
            "episodes": episodes,
            "seed_start": seed_start,
            "horizon": horizon,
            "size": size,
            "map_style": map_style,
            "inflation": float(inflation),
            "min_separation": float(min_separation),
        },
    }
    write_json_file(meta, out / META_FILE)
    logger.info("wrote %d Maze2D episodes to %s", episodes, out)
    return out


def load_maze2d_dataset(path: str | Path) -> Maze2DDataset:
    """Load and validate a dataset written by :func:`collect_maze2d`.

    Args:
        path: the dataset directory (or its ``maze2d.npz`` / ``meta.json``).

    Raises:
        FileNotFoundError: if a file is missing.
        ValueError: if the format name, version, array names, dtypes or shapes do not match
            ``fpg-gym-maze2d`` version 1 or disagree with ``meta.json``.
    """
    root = Path(path)
    if root.is_file():
        root = root.parent
    meta_path, data_path = root / META_FILE, root / DATA_FILE
    for p in (meta_path, data_path):
        if not p.is_file():
            raise FileNotFoundError(f"{p} not found: not a Maze2D dataset directory")
    try:
        meta = json.loads(meta_path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{meta_path} is not valid JSON: {exc}") from exc
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_NAME:
        got = meta.get("format") if isinstance(meta, dict) else meta
        raise ValueError(f"{meta_path}: expected format {FORMAT_NAME!r}, got {got!r}")
    if meta.get("version") != FORMAT_VERSION:
        raise ValueError(
            f"{meta_path}: unsupported {FORMAT_NAME} version {meta.get('version')!r} "
            f"(expected {FORMAT_VERSION})"
        )
    with np.load(data_path, allow_pickle=False) as npz:
        missing = [k for k in _ARRAYS if k not in npz.files]
        if missing:
            raise ValueError(f"{data_path}: missing arrays {missing} (expected {list(_ARRAYS)})")
        arrays = {k: npz[k] for k in _ARRAYS}

    n = arrays["map_seeds"].shape[0] if arrays["map_seeds"].ndim == 1 else -1
    size, horizon = meta.get("size"), meta.get("horizon")
    expected = {
        "maps": (np.uint8, (n, size, size)),
        "starts": (np.float32, (n, 2)),
        "goals": (np.float32, (n, 2)),
        "trajectories": (np.float32, (n, horizon, 2)),
        "map_seeds": (np.int64, (n,)),
    }
    for key, (dtype, shape) in expected.items():
        arr = arrays[key]
        if arr.dtype != dtype or arr.shape != shape:
            raise ValueError(
                f"{data_path}: array {key!r} has dtype {arr.dtype} and shape {arr.shape}, "
                f"expected dtype {np.dtype(dtype)} and shape {shape} "
                f"(N={n}, size={size}, horizon={horizon} from meta.json)"
            )
    if "episodes" in meta and meta["episodes"] != n:
        raise ValueError(f"{meta_path}: episodes={meta['episodes']} but the arrays hold {n}")
    return Maze2DDataset(meta=meta, **arrays)
