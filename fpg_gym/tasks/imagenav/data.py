"""ImageNav expert demonstrations in Diffusion Policy's replay-buffer layout (zarr 2).

:func:`collect_imagenav` drives the A* expert (:mod:`fpg_gym.tasks.imagenav.expert`) in ``fpg/ImageNav-v0`` on random
start/goal pairs and writes, per step (the frame *before* the action):

=====================  ======================  ===================================================================
array                  dtype / shape           meaning
=====================  ======================  ===================================================================
``data/img``           uint8 (N, 96, 96, 3)    egocentric RGB (the env's ``image`` observation)
``data/depth``         float16 (N, 96, 96)     metric depth (m), optional (``depth=True``)
``data/pose``          float32 (N, 3)          world ``x, y, yaw`` at the frame
``data/action``        float32 (N, 2)          the executed waypoint (robot frame, m), noise included
``data/expert_action`` float32 (N, 2)          the expert's waypoint at that step (equal to ``action`` off bursts)
``meta/episode_ends``  int64 (E,)              cumulative end index of every episode
=====================  ======================  ===================================================================

Root attributes: ``format``, ``version``, ``route_suite`` (``"v0"``), ``dt`` (0.25), ``scene_ids`` (one per
episode), ``routes`` (start and goal per episode), ``successes`` (per episode), ``collisions`` (per episode) and the
collection settings. Data arrays are chunked along time (about 2 MB per chunk) and compressed with Blosc lz4, as
Diffusion Policy's replay buffers; they are appended episode by episode, so memory stays bounded.

Recoveries: every episode starts with a perturbed start (position jitter up to ``start_noise`` m and, half of the
time, a uniformly random heading, so the expert first has to turn around), and during the episode *noise bursts*
start with probability ``burst_prob`` per step and last ``burst_steps`` steps, during which the executed waypoint is
the expert's plus Gaussian noise of standard deviation ``noise`` m per axis; the expert then replans from wherever
it ended up.

Scenes: ``scenes="train"`` (default) uses procedural training scenes ``train-{kind}-{k}`` (generator seeds from
:data:`~fpg_gym.tasks.imagenav.scenes.TRAIN_SEED_OFFSET`, disjoint from the suite's), ``episodes_per_scene``
episodes per
scene; ``scenes="suite"`` uses the suite's scenes with random start/goal pairs, rejecting pairs whose start and goal
both lie within 1 m of an evaluation route's.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from fpg_gym.core.replay import dp_compressor, read_replay, require_zarr2
from fpg_gym.tasks.imagenav.robot import DT
from fpg_gym.tasks.imagenav.routes import ROUTE_SUITE, SUITE_ROUTES, Route, sample_route
from fpg_gym.tasks.imagenav.scenes import PLAN_INFLATION, SCENE_KINDS, get_scene, list_scenes

__all__ = ["FORMAT_NAME", "FORMAT_VERSION", "collect_imagenav", "load_imagenav_replay", "plan_episode"]

logger = logging.getLogger(__name__)

FORMAT_NAME = "fpg-gym-imagenav-replay"
FORMAT_VERSION = 1


def _chunk_len(item_shape: tuple[int, ...], dtype: Any, target: float = 2e6) -> int:
    item = np.dtype(dtype).itemsize * int(np.prod(item_shape))
    return max(1, int(math.ceil(target / item)))


def plan_episode(index: int, scenes: str = "train", kinds: tuple[str, ...] = SCENE_KINDS,
                 episodes_per_scene: int = 4, start_noise: float = 0.3) -> Route:
    """The (deterministic) route of collection episode ``index``: scene, random start/goal, perturbed start."""
    if scenes not in ("train", "suite"):
        raise ValueError(f"scenes must be 'train' or 'suite', got {scenes!r}")
    rng = np.random.default_rng([int(index), 0x5EED])
    kind = kinds[index % len(kinds)]
    if scenes == "train":
        scene_id = f"train-{kind}-{index // max(1, episodes_per_scene)}"
        avoid: list[Route] = []
    else:
        ids = [s for s in list_scenes() if s.startswith(f"{kind}-")]
        scene_id = ids[(index // len(kinds)) % len(ids)]
        avoid = [r for r in SUITE_ROUTES.values() if r.scene_id == scene_id]
    scene = get_scene(scene_id)
    route = sample_route(scene, rng, f"collect-{index}", min_length=4.0, max_length=20.0, min_turns=1, avoid=avoid)
    x, y, yaw = route.start
    if start_noise > 0:
        for _ in range(20):
            dx, dy = rng.uniform(-start_noise, start_noise, 2)
            if not scene.collides((x + dx, y + dy), PLAN_INFLATION - 0.05):
                x, y = x + dx, y + dy
                break
        if rng.uniform() < 0.5:
            yaw = float(rng.uniform(-math.pi, math.pi))
    return Route(route.route_id, scene_id, (float(x), float(y), float(yaw)), route.goal)


def collect_imagenav(
    out_path: str | Path,
    episodes: int,
    seed_start: int = 0,
    scenes: str = "train",
    noise: float = 0.3,
    *,
    burst_prob: float = 0.04,
    burst_steps: tuple[int, int] = (3, 8),
    start_noise: float = 0.3,
    depth: bool = True,
    kinds: tuple[str, ...] | list[str] = SCENE_KINDS,
    episodes_per_scene: int = 4,
    max_steps: int = 400,
    progress: bool = True,
) -> dict[str, Any]:
    """Collect ``episodes`` noisy-expert episodes of ``fpg/ImageNav-v0`` into the zarr store ``out_path``.

    Episode ``i`` uses :func:`plan_episode` ``(seed_start + i, ...)`` and the noise generator seeded by it, so a
    collection is reproducible and ``seed_start`` ranges that do not overlap give disjoint episodes. Every episode
    is kept (successful or not); the per-episode success flags are in the attributes.

    Args:
        out_path: the zarr folder to write (overwritten).
        episodes: number of episodes (>= 1).
        seed_start: index of the first episode.
        scenes: ``"train"`` (procedural training scenes) or ``"suite"`` (suite scenes, random pairs).
        noise: standard deviation (m) of the waypoint noise during bursts (0 disables bursts).
        burst_prob: probability per step of starting a noise burst.
        burst_steps: ``(min, max)`` burst length in steps.
        start_noise: start position jitter (m); half of the episodes also get a random start heading.
        depth: also store ``data/depth`` (float16).
        kinds: scene kinds to alternate (``"open"``, ``"indoor"``).
        episodes_per_scene: consecutive episodes per training scene.
        max_steps: step limit per episode.
        progress: show a tqdm progress bar.

    Returns:
        Summary: ``episodes``, ``steps``, ``successes``, ``success_rate``, ``collisions``, ``seconds``,
        ``steps_per_second``, ``path``.
    """
    import gymnasium as gym

    import fpg_gym  # noqa: F401  (registers fpg/ImageNav-v0)
    from fpg_gym.tasks.imagenav.expert import expert_waypoint

    if isinstance(episodes, bool) or not isinstance(episodes, (int, np.integer)) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes!r}")
    if scenes not in ("train", "suite"):
        raise ValueError(f"scenes must be 'train' or 'suite', got {scenes!r}")
    kinds = tuple(kinds)
    bad = [k for k in kinds if k not in SCENE_KINDS] or ([] if kinds else ["(none)"])
    if bad:
        raise ValueError(f"kinds must be a non-empty subset of {list(SCENE_KINDS)}, got {list(kinds)}")
    if not (math.isfinite(noise) and noise >= 0 and 0 <= burst_prob <= 1 and start_noise >= 0):
        raise ValueError(f"noise, start_noise must be >= 0 and burst_prob in [0, 1]; got {noise}, {start_noise}, "
                         f"{burst_prob}")
    lo, hi = int(burst_steps[0]), int(burst_steps[1])
    if not 1 <= lo <= hi:
        raise ValueError(f"burst_steps must be (min, max) with 1 <= min <= max, got {burst_steps}")
    zarr = require_zarr2("ImageNav replay buffers")
    out = Path(out_path)
    compressor = dp_compressor()
    root = zarr.open_group(str(out), mode="w")
    data = root.create_group("data")
    specs = {"img": ((96, 96, 3), np.uint8), "pose": ((3,), np.float32), "action": ((2,), np.float32),
             "expert_action": ((2,), np.float32)}
    if depth:
        specs["depth"] = ((96, 96), np.float16)
    arrays = {k: data.zeros(k, shape=(0, *shape), chunks=(_chunk_len(shape, dt), *shape), dtype=dt,
                            compressor=compressor) for k, (shape, dt) in specs.items()}
    env = gym.make("fpg/ImageNav-v0", depth=depth, max_episode_steps=max_steps)
    ends: list[int] = []
    scene_ids: list[str] = []
    routes: list[dict[str, Any]] = []
    successes: list[bool] = []
    collisions: list[int] = []
    total = 0
    t0 = time.perf_counter()
    bar = tqdm(total=episodes, desc=f"collect imagenav ({scenes})", unit="ep", disable=not progress,
               dynamic_ncols=True)
    try:
        for i in range(episodes):
            index = int(seed_start) + i
            route = plan_episode(index, scenes, kinds, episodes_per_scene, start_noise)
            rng = np.random.default_rng([index, 0xA11CE])
            obs, info = env.reset(seed=index, options={"route": route})
            buf: dict[str, list[np.ndarray]] = {k: [] for k in specs}
            burst_left = 0
            while True:
                wp = expert_waypoint(env)
                if burst_left == 0 and noise > 0 and rng.uniform() < burst_prob:
                    burst_left = int(rng.integers(lo, hi + 1))
                if burst_left > 0:
                    act = np.clip(wp + rng.normal(0.0, noise, 2), -1.0, 1.0).astype(np.float32)
                    burst_left -= 1
                else:
                    act = wp.astype(np.float32)
                buf["img"].append(obs["image"])
                buf["pose"].append(info["pose"].astype(np.float32))
                buf["action"].append(act)
                buf["expert_action"].append(wp.astype(np.float32))
                if depth:
                    buf["depth"].append(obs["depth"].astype(np.float16))
                obs, _, terminated, truncated, info = env.step(act)
                if terminated or truncated:
                    break
            for k, arr in arrays.items():
                arr.append(np.stack(buf[k]))
            total += len(buf["img"])
            ends.append(total)
            scene_ids.append(route.scene_id)
            routes.append({"start": list(route.start), "goal": list(route.goal)})
            successes.append(bool(info["is_success"]))
            collisions.append(int(info["collisions"]))
            bar.update(1)
            bar.set_postfix(steps=total, success=f"{sum(successes)}/{len(successes)}")
    finally:
        bar.close()
        env.close()
    seconds = time.perf_counter() - t0
    meta = root.create_group("meta")
    meta.array("episode_ends", np.asarray(ends, dtype=np.int64), chunks=(max(1, len(ends)),), compressor=None)
    root.attrs.update({
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "env_id": "fpg/ImageNav-v0", "route_suite": ROUTE_SUITE,
        "dt": DT, "scene_ids": scene_ids, "routes": routes, "successes": successes, "collisions": collisions,
        "scenes": scenes, "seed_start": int(seed_start), "episodes": len(ends), "steps": total,
        "noise": float(noise), "burst_prob": float(burst_prob), "burst_steps": [lo, hi],
        "start_noise": float(start_noise), "kinds": list(kinds), "episodes_per_scene": int(episodes_per_scene),
        "max_steps": int(max_steps), "depth": bool(depth), "seconds": round(seconds, 2),
    })
    summary = {"episodes": len(ends), "steps": total, "successes": int(sum(successes)),
               "success_rate": sum(successes) / len(ends), "collisions": int(sum(collisions)), "seconds": seconds,
               "steps_per_second": total / seconds if seconds > 0 else float("nan"), "path": str(out)}
    logger.info("collected %s", summary)
    return summary


def load_imagenav_replay(path: str | Path) -> dict[str, Any]:
    """Read a store written by :func:`collect_imagenav` into memory.

    Returns a dict with ``img`` (uint8 ``(N, 96, 96, 3)``), ``pose`` (float32 ``(N, 3)``), ``action`` (float32
    ``(N, 2)``), ``expert_action`` (when present), ``depth`` (float16 ``(N, 96, 96)``, when present),
    ``episode_ends`` (int64 ``(E,)``) and ``attrs`` (the root attributes). Raises ``ValueError`` for a missing
    path, missing arrays or inconsistent shapes.
    """
    replay = read_replay(path, "ImageNav replay buffer", ("data/img", "data/pose", "data/action"))
    path, n = Path(path).expanduser(), replay.num_steps
    out: dict[str, Any] = {**replay.data, "episode_ends": replay.episode_ends, "attrs": replay.attrs}
    shapes = {"img": (96, 96, 3), "pose": (3,), "action": (2,), "expert_action": (2,), "depth": (96, 96)}
    for key, shape in shapes.items():
        if key in out and out[key].shape != (n, *shape):
            raise ValueError(f"{path}: data/{key} has shape {out[key].shape}, expected {(n, *shape)}")
    return out
