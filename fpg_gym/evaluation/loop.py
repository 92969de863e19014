"""The evaluation loop itself: vector envs, per-episode seeding, records and videos.

:func:`run_episodes` runs given seeds in this process; :func:`fpg_gym.evaluate`
(:mod:`fpg_gym.evaluation.runner`) validates its arguments and calls it, or hands the seeds to
the worker-process or Ray backends, whose workers call it on their chunks.
"""

from __future__ import annotations

import inspect
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from tqdm.auto import tqdm

from fpg_gym.evaluation.metrics import episode_metrics_for
from fpg_gym.evaluation.records import EpisodeRecord, EvalResult, aggregate

__all__ = ["check_agent", "check_env_id", "resolve_seeds", "run_episodes", "write_videos"]

logger = logging.getLogger(__name__)

ResetOptions = Mapping[str, Any] | Callable[[int], Mapping[str, Any] | None] | None


def check_agent(agent: Any) -> None:
    """Raise ``ValueError`` unless ``agent`` has an SB3-style ``predict``."""
    predict = getattr(agent, "predict", None)
    if not callable(predict):
        raise ValueError(
            f"agent {type(agent).__name__} has no predict(observation, state=None, episode_start=None, "
            f"deterministic=False) method; wrap a diffusion policy in FPGPolicyWrapper, or pass an SB3 "
            f"model, a scripted expert or fpg_gym.evaluation.agents.RandomAgent"
        )


def check_env_id(env_id: str) -> None:
    """Raise ``ValueError`` unless ``env_id`` is registered with Gymnasium."""
    import fpg_gym  # noqa: F401  (registers the fpg/* envs)

    if not isinstance(env_id, str) or env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("fpg/"))
        raise ValueError(f"env id {env_id!r} is not registered with Gymnasium; fpg-gym registers {ours} "
                         f"(import the package that registers other ids first)")


def resolve_seeds(episodes: int | None, seeds: Sequence[int] | None, seed_start: int = 0) -> list[int]:
    """The episode seeds: ``seeds[:episodes]`` or ``range(seed_start, seed_start + episodes)``."""
    if episodes is None and seeds is None:
        raise ValueError("give episodes=, seeds=, or both")
    if episodes is not None and (not isinstance(episodes, int | np.integer) or episodes < 1):
        raise ValueError(f"episodes must be a positive int, got {episodes!r}")
    if seeds is None:
        return list(range(seed_start, seed_start + int(episodes)))
    seeds = [int(s) for s in seeds]
    if any(s < 0 for s in seeds):
        raise ValueError("seeds must be non-negative integers")
    if episodes is None:
        episodes = len(seeds)
    if len(seeds) < episodes:
        raise ValueError(f"got {len(seeds)} seeds for {episodes} episodes: need one seed per episode")
    if len(set(seeds[:episodes])) != episodes:
        raise ValueError("seeds must be distinct (each episode is identified by its seed)")
    return seeds[: int(episodes)]


def episode_agent_seed(seed: int, sampler_seed: int) -> int:
    """The seed the runner gives an agent's ``seed_episode`` for the episode of env seed ``seed``.

    Derived from both seeds only, so an episode's sampling does not depend on which env slot or worker runs it;
    use it to replay one episode of an evaluation outside the runner (e.g. for a figure).
    """
    return int(np.random.SeedSequence([int(seed), int(sampler_seed), 0xF96]).generate_state(1, np.uint64)[0] >> 2)


def _reset_agent(agent: Any, num_envs: int) -> None:
    reset = getattr(agent, "reset", None)
    if not callable(reset):
        return
    try:
        params = [p for p in inspect.signature(reset).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    except (TypeError, ValueError):
        params = []
    if params:
        reset(num_envs)
    else:
        reset()


def _info_at(infos: Mapping[str, Any], index: int) -> dict[str, Any]:
    """The ``index``-th sub-env's entries of a vector env's info dict."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get("_" + key)
        if mask is not None and not bool(mask[index]):
            continue
        out[key] = _info_at(value, index) if isinstance(value, Mapping) else value[index]
    return out


def run_episodes(
    agent: Any,
    env_id: str,
    seed_list: Sequence[int],
    *,
    num_envs: int = 1,
    env_kwargs: Mapping[str, Any] | None = None,
    reset_options: ResetOptions = None,
    vectorization: str = "sync",
    deterministic: bool = True,
    sampler_seed: int = 0,
    progress: bool = True,
    video_dir: str | Path | None = None,
    video_episodes: int = 1,
    agent_name: str | None = None,
) -> EvalResult:
    """Run one episode per seed of ``seed_list`` in this process (arguments as :func:`fpg_gym.evaluate`'s)."""
    seed_list = list(seed_list)
    env_kwargs = dict(env_kwargs or {})
    name = agent_name or type(agent).__name__
    num_envs = min(int(num_envs), len(seed_list))
    metric_fn = episode_metrics_for(env_id)
    record_video = video_dir is not None and video_episodes > 0
    if record_video:
        env_kwargs.setdefault("render_mode", "rgb_array")
    try:
        envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode=vectorization,
                            vector_kwargs={"autoreset_mode": AutoresetMode.DISABLED}, **env_kwargs)
    except TypeError as err:
        raise ValueError(f"cannot make {env_id!r} with env_kwargs {sorted(env_kwargs)}: {err}") from err

    start_time = time.perf_counter()
    records: dict[int, EpisodeRecord] = {}
    frames: dict[int, list[np.ndarray]] = {}
    slot_episode = [-1] * num_envs  # episode index each sub-env is running, -1 when idle
    rewards: list[list[float]] = [[] for _ in range(num_envs)]
    next_episode = 0
    env_steps = 0
    state = None
    seed_episode = getattr(agent, "seed_episode", None)
    set_idle = getattr(agent, "set_idle", None)
    bar = tqdm(total=len(seed_list), desc=f"eval {env_id} [{name}]", unit="ep", disable=not progress)
    try:
        _reset_agent(agent, num_envs)

        def options_for(seed: int) -> dict[str, Any] | None:
            opts = reset_options(seed) if callable(reset_options) else reset_options
            return None if opts is None else dict(opts)

        def assign(i: int) -> int:
            """Give sub-env ``i`` the next episode (or mark it idle); return its reset seed."""
            nonlocal next_episode
            if next_episode < len(seed_list):
                slot_episode[i] = next_episode
                next_episode += 1
                return seed_list[slot_episode[i]]
            slot_episode[i] = -1  # nothing left to run: keep the sub-env alive, ignore what it does
            if callable(set_idle):
                set_idle(i)
            return seed_list[-1]

        def begin(i: int, seed: int) -> None:
            rewards[i] = []
            if callable(seed_episode) and slot_episode[i] >= 0:
                seed_episode(i, episode_agent_seed(seed, sampler_seed))

        def start_all() -> tuple[Any, np.ndarray]:
            slot_seeds = [assign(i) for i in range(num_envs)]
            if callable(reset_options):
                obs, _ = envs.reset(seed=slot_seeds)  # then once more, each with its own options
                for i, seed in enumerate(slot_seeds):
                    obs = reset_one(i, seed)
            else:
                obs, _ = envs.reset(seed=slot_seeds, options=options_for(slot_seeds[0]))
            for i, seed in enumerate(slot_seeds):
                begin(i, seed)
            return obs, np.ones(num_envs, dtype=bool)

        def reset_one(i: int, seed: int) -> Any:
            mask = np.zeros(num_envs, dtype=bool)
            mask[i] = True
            seeds_arg = [seed if j == i else None for j in range(num_envs)]
            obs, _ = envs.reset(seed=seeds_arg, options={**(options_for(seed) or {}), "reset_mask": mask})
            return obs

        def start_episodes(slots: list[int]) -> tuple[Any, np.ndarray]:
            """Reset finished ``slots`` with their next episode seeds."""
            obs = None
            for i in slots:
                seed = assign(i)
                obs = reset_one(i, seed)
                begin(i, seed)
            starts = np.zeros(num_envs, dtype=bool)
            starts[slots] = True
            return obs, starts

        obs, episode_start = start_all()
        fps = int(envs.metadata.get("render_fps") or 10)
        action_shape = (num_envs, *envs.single_action_space.shape)
        while len(records) < len(seed_list):
            if record_video:
                _capture(envs, slot_episode, video_episodes, frames)
            actions, state = agent.predict(obs, state=state, episode_start=episode_start,
                                           deterministic=deterministic)
            actions = np.asarray(actions)
            if actions.shape != action_shape:
                raise ValueError(f"agent {name} returned actions of shape {actions.shape}; "
                                 f"expected {action_shape} (num_envs x the env's action shape)")
            if np.issubdtype(actions.dtype, np.floating) and not np.isfinite(actions).all():
                bad = [i for i in range(num_envs) if not np.isfinite(actions[i]).all()]
                raise ValueError(f"agent {name} returned NaN or inf actions for sub-envs {bad}: {actions[bad]}")
            obs, reward, terminated, truncated, infos = envs.step(actions)
            env_steps += sum(1 for e in slot_episode if e >= 0)
            done_slots = []
            for i in range(num_envs):
                if slot_episode[i] >= 0:
                    rewards[i].append(float(reward[i]))
                if terminated[i] or truncated[i]:
                    done_slots.append(i)
                    episode = slot_episode[i]
                    if episode < 0:
                        continue
                    info = _info_at(infos, i)
                    records[episode] = EpisodeRecord(
                        episode=episode, seed=seed_list[episode], episode_return=float(sum(rewards[i])),
                        length=len(rewards[i]), terminated=bool(terminated[i]), truncated=bool(truncated[i]),
                        metrics=metric_fn(info, rewards[i]),
                    )
                    if record_video and episode < video_episodes:
                        frames.setdefault(episode, []).append(_render(envs, [i])[i])
                    bar.update(1)
            episode_start = np.zeros(num_envs, dtype=bool)
            if done_slots and len(records) < len(seed_list):
                obs, episode_start = start_episodes(done_slots)
    finally:
        bar.close()
        envs.close()
    wall = time.perf_counter() - start_time
    ordered = [records[i] for i in range(len(seed_list))]
    if record_video:
        write_videos(frames, Path(video_dir), env_id, name, fps=fps)
    return EvalResult(env_id=env_id, agent=name, seeds=seed_list, num_envs=num_envs, episodes=ordered,
                      metrics=aggregate(ordered), wall_time_s=wall, env_steps=env_steps, env_kwargs=env_kwargs)




# ---------------------------------------------------------------------------- videos
def _capture(envs: Any, slot_episode: list[int], video_episodes: int, frames: dict[int, list]) -> None:
    wanted = [i for i, e in enumerate(slot_episode) if 0 <= e < video_episodes]
    if not wanted:
        return
    images = _render(envs, wanted)
    for i in wanted:
        frames.setdefault(slot_episode[i], []).append(images[i])


def _render(envs: Any, indices: list[int]) -> dict[int, np.ndarray]:
    """Frames of the sub-envs ``indices`` only (an ``AsyncVectorEnv`` can only render all of them)."""
    if hasattr(envs, "envs"):  # SyncVectorEnv: render just the recorded sub-envs
        return {i: np.asarray(envs.envs[i].render()) for i in indices}
    images = envs.call("render")
    return {i: np.asarray(images[i]) for i in indices}


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text)


def write_videos(frames: Mapping[int, Sequence[np.ndarray]], out_dir: Path, env_id: str, agent: str,
                 fps: int = 10) -> list[Path]:
    """Write one GIF per recorded episode: ``<out_dir>/<env>_<agent>_ep<i>.gif``."""
    from PIL import Image

    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for episode, images in sorted(frames.items()):
        if not images:
            continue
        pil = [Image.fromarray(np.asarray(img, dtype=np.uint8)) for img in images]
        path = out_dir / f"{_slug(env_id)}_{_slug(agent)}_ep{episode}.gif"
        pil[0].save(path, save_all=True, append_images=pil[1:], duration=max(1, int(1000 / fps)), loop=0)
        paths.append(path)
    return paths
