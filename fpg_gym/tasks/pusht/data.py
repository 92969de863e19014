"""PushT expert demonstrations in Diffusion Policy's replay-buffer layout.

:func:`collect_pusht` rolls out :class:`~fpg_gym.tasks.pusht.expert.PushTExpert` and writes a zarr (v2) store laid
out as
Diffusion Policy's ``ReplayBuffer`` and its ``pusht_cchi_v7_replay.zarr``:

=====================  ======================  ==========================================================
array                  dtype / shape           meaning
=====================  ======================  ==========================================================
``data/state``         float32 (N, 5)          agent x, y, block x, y, block angle mod 2 pi (before the action)
``data/keypoint``      float32 (N, 9, 2)       Diffusion Policy's 9 block keypoints (world px)
``data/action``        float32 (N, 2)          the agent target (px) commanded at that step
``data/n_contacts``    float32 (N, 1)          ``info["n_contacts"]`` of the step that led to this state
``data/img``           float32 (N, 96, 96, 3)  optional (``images=True``): the 96 x 96 frame, values 0-255
``meta/episode_ends``  int64 (E,)              cumulative end index of every episode
``meta/episode_seeds`` int64 (E,)              fpg-gym only: the ``env.reset`` seed of each episode
=====================  ======================  ==========================================================

Data arrays are chunked along time only with Diffusion Policy's ``get_optimal_chunks`` rule (about 2 MB per chunk)
and compressed with its default codec (Blosc lz4, level 5, no shuffle); ``episode_ends`` is one uncompressed chunk.
The root attributes hold the collection settings (``format``, ``version``, seeds, expert settings, success counts).

:func:`load_pusht_replay` reads such a store, or Diffusion Policy's original ``pusht_cchi_v7_replay.zarr``
(folder or ``.zip``), and :class:`PushTWindows` samples Diffusion Policy's training windows from it:
``obs = concat(keypoint.reshape(-1), state[:, :2])`` (20-d, the env's ``keypoints`` observation), windows of
``horizon`` steps starting from ``-pad_before`` to ``len - horizon + pad_after`` in each episode, the missing steps
filled with the episode's first / last step (``SequenceSampler``'s edge padding).

By convention training data uses seeds from :data:`TRAIN_SEED_START` (0) and evaluation seeds from
:data:`EVAL_SEED_START` (100000, Diffusion Policy's test seeds), so the two never overlap.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from fpg_gym.core.replay import dp_compressor, dp_optimal_chunks, read_replay, require_zarr2
from fpg_gym.tasks.pusht.expert import PushTExpert, run_expert_episode

__all__ = [
    "EVAL_SEED_START",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "TRAIN_SEED_START",
    "PushTReplay",
    "PushTWindows",
    "collect_pusht",
    "dp_optimal_chunks",
    "expert_success_rate",
    "load_pusht_replay",
]

logger = logging.getLogger(__name__)

FORMAT_NAME = "fpg-gym-pusht-replay"
FORMAT_VERSION = 1
TRAIN_SEED_START = 0
EVAL_SEED_START = 100000


# ------------------------------------------------------------------------------------------------ reading
@dataclass
class PushTReplay:
    """A PushT replay buffer in memory: per-step arrays and ``episode_ends`` (cumulative, int64)."""

    state: np.ndarray  # (N, 5) float32
    keypoint: np.ndarray  # (N, 9, 2) float32
    action: np.ndarray  # (N, 2) float32
    episode_ends: np.ndarray  # (E,) int64
    attrs: dict

    @property
    def n_steps(self) -> int:
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0

    @property
    def n_episodes(self) -> int:
        return len(self.episode_ends)

    @property
    def episode_lengths(self) -> np.ndarray:
        return np.diff(np.concatenate([[0], self.episode_ends]))

    @property
    def obs(self) -> np.ndarray:
        """``(N, 20)`` float32: the flattened keypoints then the agent position (the env's ``keypoints`` obs)."""
        return np.concatenate([self.keypoint.reshape(len(self.keypoint), -1), self.state[:, :2]], axis=1)

    def episode_slice(self, i: int) -> slice:
        start = int(self.episode_ends[i - 1]) if i > 0 else 0
        return slice(start, int(self.episode_ends[i]))


def load_pusht_replay(path: str | Path) -> PushTReplay:
    """Read a PushT replay buffer (ours, or Diffusion Policy's ``pusht_cchi_v7_replay.zarr`` folder or zip).

    Raises ``ValueError`` when the store lacks ``data/{state,keypoint,action}`` or ``meta/episode_ends`` or their
    shapes disagree.
    """
    replay = read_replay(path, "PushT replay buffer", ("data/state", "data/keypoint", "data/action"),
                         keys=("state", "keypoint", "action"))
    path, ends, n, attrs = Path(path).expanduser(), replay.episode_ends, replay.num_steps, replay.attrs
    arrays = {k: v.astype(np.float32) for k, v in replay.data.items()}
    for key, shape in (("state", (5,)), ("keypoint", (9, 2)), ("action", (2,))):
        if arrays[key].shape != (n, *shape):
            raise ValueError(f"{path}: data/{key} has shape {arrays[key].shape}, expected {(n, *shape)}")
    return PushTReplay(arrays["state"], arrays["keypoint"], arrays["action"], ends, attrs)


class PushTWindows:
    """Diffusion Policy's ``SequenceSampler`` windows over a :class:`PushTReplay`.

    Window ``k`` covers buffer steps ``index[k]`` (``(horizon,)`` int64), the episode's first / last step repeated
    where the window hangs over its start (``pad_before``) or end (``pad_after``).

    Args:
        replay: the replay buffer.
        horizon: window length (Diffusion Policy's lowdim PushT: 16).
        pad_before: steps a window may start before its episode (``n_obs_steps - 1``).
        pad_after: steps a window may end after its episode (``n_action_steps - 1``).
    """

    def __init__(self, replay: PushTReplay, horizon: int = 16, pad_before: int = 1, pad_after: int = 7) -> None:
        self.replay, self.horizon = replay, int(horizon)
        rows = []
        for i in range(replay.n_episodes):
            sl = replay.episode_slice(i)
            length = sl.stop - sl.start
            for start in range(-pad_before, length - self.horizon + pad_after + 1):
                rows.append(sl.start + np.clip(np.arange(start, start + self.horizon), 0, length - 1))
        if not rows:
            raise ValueError(f"no window of {horizon} steps fits the replay buffer's episodes")
        self.index = np.stack(rows).astype(np.int64)
        self.obs = replay.obs
        self.action = replay.action

    def __len__(self) -> int:
        return len(self.index)

    def __getitem__(self, k: int | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(obs (..., horizon, 20), action (..., horizon, 2))`` of window(s) ``k``."""
        idx = self.index[k]
        return self.obs[idx], self.action[idx]


# ------------------------------------------------------------------------------------------------ writing
def _write_store(out: Path, arrays: dict[str, np.ndarray], episode_ends: np.ndarray, seeds: np.ndarray,
                 attrs: dict) -> None:
    zarr = require_zarr2("PushT replay buffers")
    compressor = dp_compressor()
    root = zarr.open_group(str(out), mode="w")
    data = root.create_group("data")
    for key, value in arrays.items():
        data.array(key, value, chunks=dp_optimal_chunks(value.shape, value.dtype), compressor=compressor)
    meta = root.create_group("meta")
    meta.array("episode_ends", episode_ends.astype(np.int64), chunks=(max(1, len(episode_ends)),), compressor=None)
    meta.array("episode_seeds", seeds.astype(np.int64), chunks=(max(1, len(seeds)),), compressor=None)
    root.attrs.update(attrs)


def collect_pusht(episodes: int, out: str | Path, seed_start: int = TRAIN_SEED_START, *, images: bool = False,
                  keep_failures: bool = False, max_steps: int = 300, max_attempts: int | None = None,
                  reset_distribution: str = "gym-pusht", expert: PushTExpert | None = None,
                  progress: bool = True) -> dict:
    """Collect ``episodes`` expert episodes of ``fpg/PushT-v0`` into the zarr store ``out`` (overwritten).

    Seeds ``seed_start, seed_start + 1, ...`` are tried in turn; unless ``keep_failures``, episodes that do not
    reach coverage > 0.95 within ``max_steps`` are skipped (and the next seed is tried), up to ``max_attempts``
    seeds (default ``2 * episodes + 10``).

    Args:
        episodes: number of episodes to store.
        out: path of the zarr store (a folder, e.g. ``pusht_expert.zarr``).
        seed_start: first ``env.reset`` seed.
        images: also store ``data/img`` (96 x 96 RGB frames as float32, as Diffusion Policy's file).
        keep_failures: store unsuccessful episodes too.
        max_steps: episode step limit (the env's ``TimeLimit`` is 300).
        max_attempts: most seeds to try.
        reset_distribution: the env's ``reset_distribution`` (``"gym-pusht"`` or ``"legacy"``).
        expert: a configured :class:`PushTExpert` (default settings otherwise).
        progress: show a tqdm progress bar.

    Returns:
        A summary: ``episodes``, ``steps``, ``attempts``, ``successes``, ``success_rate`` (over attempted seeds),
        ``seconds`` and ``path``.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    out = Path(out)
    max_attempts = max_attempts if max_attempts is not None else 2 * episodes + 10
    expert = expert or PushTExpert()
    buffers: dict[str, list[np.ndarray]] = {"state": [], "keypoint": [], "action": [], "n_contacts": []}
    if images:
        buffers["img"] = []
    ends, seeds = [], []
    attempts = successes = total = 0
    t0 = time.perf_counter()
    bar = tqdm(total=episodes, desc="collect pusht", disable=not progress, dynamic_ncols=True)
    seed = seed_start
    while len(ends) < episodes and attempts < max_attempts:
        ep, frames = run_expert_episode(seed, expert, max_steps=max_steps, reset_distribution=reset_distribution,
                                        render_images=images)
        attempts += 1
        successes += int(ep.success)
        if ep.success or keep_failures:
            buffers["state"].append(ep.states.astype(np.float32))
            buffers["keypoint"].append(ep.keypoints.astype(np.float32))
            buffers["action"].append(ep.actions.astype(np.float32))
            prev_contacts = np.concatenate([[0.0], ep.n_contacts[:-1]])  # info of the step that led to the state
            buffers["n_contacts"].append(prev_contacts.astype(np.float32)[:, None])
            if images:
                buffers["img"].append(frames.astype(np.float32))
            total += len(ep)
            ends.append(total)
            seeds.append(seed)
            bar.update(1)
        bar.set_postfix(success=f"{successes}/{attempts}")
        seed += 1
    bar.close()
    if len(ends) < episodes:
        logger.warning("only %d of %d episodes collected after %d seeds", len(ends), episodes, attempts)
    if not ends:
        raise RuntimeError(f"the expert solved none of {attempts} seeds from {seed_start}")
    arrays = {k: np.concatenate(v) for k, v in buffers.items()}
    seconds = time.perf_counter() - t0
    attrs = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "env_id": "fpg/PushT-v0",
        "reset_distribution": reset_distribution,
        "seed_start": seed_start,
        "seed_end": seed,
        "episodes": len(ends),
        "steps": total,
        "attempts": attempts,
        "successes": successes,
        "keep_failures": keep_failures,
        "max_steps": max_steps,
        "expert": expert.settings(),
        "seconds": round(seconds, 1),
    }
    _write_store(out, arrays, np.asarray(ends), np.asarray(seeds), attrs)
    summary = {"episodes": len(ends), "steps": total, "attempts": attempts, "successes": successes,
               "success_rate": successes / attempts, "seconds": seconds, "path": str(out)}
    logger.info("collected %s", summary)
    return summary


def expert_success_rate(seeds: list[int] | range, expert: PushTExpert | None = None, max_steps: int = 300,
                        reset_distribution: str = "gym-pusht", progress: bool = True) -> dict:
    """Success rate of the expert on ``seeds`` (one episode each). Returns rate, per-seed results and lengths."""
    expert = expert or PushTExpert()
    results = []
    for seed in tqdm(list(seeds), desc="expert", disable=not progress, dynamic_ncols=True):
        ep, _ = run_expert_episode(int(seed), expert, max_steps=max_steps, reset_distribution=reset_distribution)
        results.append({"seed": int(seed), "success": ep.success, "steps": len(ep), "max_reward": ep.max_reward})
    rate = float(np.mean([r["success"] for r in results])) if results else 0.0
    return {"success_rate": rate, "episodes": len(results), "results": results}

