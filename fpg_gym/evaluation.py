"""One evaluation loop for every agent: :func:`evaluate`.

Any object with Stable-Baselines3's ``predict(observation, state=None, episode_start=None,
deterministic=False) -> (actions, state)`` can be evaluated: our :class:`FPGPolicyWrapper`,
an SB3 model, a scripted expert or :class:`fpg_gym.agents.RandomAgent`. The runner drives
Gymnasium vector envs (``SyncVectorEnv`` or ``AsyncVectorEnv``) with autoreset disabled and
resets every finished sub-env itself with the next episode's seed, so:

* episode ``i`` always runs with ``reset(seed=seeds[i])``, whatever ``num_envs``;
* agents that expose ``seed_episode(env_index, seed)`` get their random streams re-seeded
  from the episode seed at every episode start (our agent draws its candidates, sampler
  noise and probes from them), so an episode's actions depend on its seed alone;
* records are keyed by episode index, never by sub-env, so the per-episode records and the
  aggregate metrics are the same for ``num_envs = 1, 2, ...`` and for the Ray backend
  (see :mod:`fpg_gym.sweeps`), up to float round-off of batched network evaluation.

Metrics per episode are the env's own, read from the episode's last ``info`` by a metric
function registered per env id (:func:`register_episode_metrics`): Maze2D reports success,
collision (any step below the clearance), collision steps and path length; PushT reports
score (max reward over the episode, Diffusion Policy's protocol) and success; ImageNav reports
success, collisions (contact events), SPL and path length. Booleans
aggregate to rates with Wilson intervals, numbers to means with normal intervals (95 %).
"""

from __future__ import annotations

import inspect
import json
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from tqdm.auto import tqdm

from fpg_gym.stats import mean_interval, wilson_interval

__all__ = [
    "EpisodeRecord",
    "EvalResult",
    "evaluate",
    "register_episode_metrics",
    "episode_metrics_for",
    "check_agent",
    "check_env_id",
]

logger = logging.getLogger(__name__)

MetricFn = Callable[[Mapping[str, Any], Sequence[float]], dict[str, float | bool]]
ResetOptions = Mapping[str, Any] | Callable[[int], Mapping[str, Any] | None] | None


# ---------------------------------------------------------------------------- metrics per env
def _default_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    """Success (``is_success`` or ``success``) plus the common scalar keys an env may report."""
    out: dict[str, float | bool] = {}
    for key in ("is_success", "success"):
        if key in info:
            out["success"] = bool(info[key])
            break
    for key in ("collisions", "path_length", "spl", "score"):
        if key in info and np.ndim(info[key]) == 0:
            out[key] = float(info[key])
    return out


def _maze2d_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    collisions = int(info["collisions"])
    return {
        "success": bool(info["is_success"]),
        "collision": collisions > 0,
        "collision_steps": float(collisions),
        "path_length": float(info["path_length"]),
    }


def _pusht_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    return {
        "score": float(max(rewards)) if len(rewards) else 0.0,
        "success": bool(info.get("is_success", False)),
    }


def _imagenav_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    return {
        "success": bool(info["is_success"]),
        "collisions": float(info["collisions"]),
        "spl": float(info["spl"]),
        "path_length": float(info["path_length"]),
    }


_EPISODE_METRICS: dict[str, MetricFn] = {
    "fpg/Maze2D-v0": _maze2d_metrics,
    "fpg/PushT-v0": _pusht_metrics,
    "fpg/ImageNav-v0": _imagenav_metrics,
}


def register_episode_metrics(env_id: str, fn: MetricFn) -> None:
    """Register the per-episode metric function of ``env_id``.

    ``fn(last_info, episode_rewards) -> {name: bool | float}`` is called once per finished
    episode with the ``info`` of its last step and the list of its rewards.
    """
    if not callable(fn):
        raise ValueError(f"metric function for {env_id!r} must be callable, got {type(fn).__name__}")
    _EPISODE_METRICS[env_id] = fn


def episode_metrics_for(env_id: str) -> MetricFn:
    """The metric function registered for ``env_id`` (a generic one if none is)."""
    return _EPISODE_METRICS.get(env_id, _default_metrics)


# ---------------------------------------------------------------------------- results
@dataclass
class EpisodeRecord:
    """One finished episode. ``metrics`` holds the env's own metrics (see the module doc)."""

    episode: int
    seed: int
    episode_return: float
    length: int
    terminated: bool
    truncated: bool
    metrics: dict[str, float | bool] = field(default_factory=dict)


@dataclass
class EvalResult:
    """Per-episode records and aggregate metrics of one :func:`evaluate` call.

    ``metrics[name]`` is ``{"mean": float, "ci": [lo, hi], "n": int, "kind": "rate" | "mean"}``;
    ``episode_return`` and ``length`` are always present. ``to_dict()`` is JSON-serialisable.
    """

    env_id: str
    agent: str
    seeds: list[int]
    num_envs: int
    episodes: list[EpisodeRecord]
    metrics: dict[str, dict[str, Any]]
    wall_time_s: float
    env_steps: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)

    def mean(self, name: str) -> float:
        """The aggregate value of metric ``name``."""
        if name not in self.metrics:
            raise KeyError(f"no metric {name!r}; available: {sorted(self.metrics)}")
        return self.metrics[name]["mean"]

    def to_dict(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "agent": self.agent,
            "n_episodes": len(self.episodes),
            "seeds": [self.seeds[0], self.seeds[-1]] if self.seeds else [],
            "num_envs": self.num_envs,
            "env_kwargs": _jsonable(self.env_kwargs),
            "metrics": self.metrics,
            "wall_time_s": self.wall_time_s,
            "env_steps": self.env_steps,
            "episodes": [asdict(e) for e in self.episodes],
        }

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")
        return path


def aggregate(records: Sequence[EpisodeRecord]) -> dict[str, dict[str, Any]]:
    """Mean and 95 % interval of every metric over ``records`` (rates for booleans)."""
    columns: dict[str, list] = {"episode_return": [r.episode_return for r in records],
                                "length": [float(r.length) for r in records]}
    for r in records:
        for name, value in r.metrics.items():
            columns.setdefault(name, []).append(value)
    out: dict[str, dict[str, Any]] = {}
    for name, values in columns.items():
        if len(values) != len(records):
            raise ValueError(f"metric {name!r} is missing from some episodes ({len(values)} of {len(records)})")
        if all(isinstance(v, bool | np.bool_) for v in values):
            hits = int(sum(bool(v) for v in values))
            out[name] = {"mean": hits / len(values), "ci": wilson_interval(hits, len(values)),
                         "n": len(values), "kind": "rate"}
        else:
            arr = np.asarray(values, dtype=np.float64)
            out[name] = {"mean": float(arr.mean()), "ci": mean_interval(arr), "n": len(values), "kind": "mean"}
    return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, str | int | float | bool) or obj is None:
        return obj
    return repr(obj)


# ---------------------------------------------------------------------------- input checks
def check_agent(agent: Any) -> None:
    """Raise ``ValueError`` unless ``agent`` has an SB3-style ``predict``."""
    predict = getattr(agent, "predict", None)
    if not callable(predict):
        raise ValueError(
            f"agent {type(agent).__name__} has no predict(observation, state=None, episode_start=None, "
            f"deterministic=False) method; wrap a diffusion policy in FPGPolicyWrapper, or pass an SB3 "
            f"model, a scripted expert or fpg_gym.agents.RandomAgent"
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


def _episode_agent_seed(seed: int, sampler_seed: int) -> int:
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


# ---------------------------------------------------------------------------- the loop
def evaluate(
    agent: Any,
    env_id: str,
    episodes: int | None = None,
    seeds: Sequence[int] | None = None,
    num_envs: int = 1,
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    seed_start: int = 0,
    reset_options: ResetOptions = None,
    vectorization: str = "sync",
    deterministic: bool = True,
    sampler_seed: int = 0,
    progress: bool = True,
    video_dir: str | Path | None = None,
    video_episodes: int = 1,
    agent_name: str | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    workers: int | None = None,
    pool: Any = None,
) -> EvalResult:
    """Evaluate ``agent`` on ``episodes`` episodes of ``env_id``, one seed per episode.

    Args:
        agent: anything with SB3's ``predict`` (batched over ``num_envs``). Optional hooks:
            ``reset(n_envs)`` / ``reset()`` is called once before the first episode, and
            ``seed_episode(env_index, seed)`` at every episode start with a seed derived
            from the episode seed and ``sampler_seed``, and ``set_idle(env_index)`` when a
            sub-env has no episode left (its actions are then ignored).
        env_id: a registered Gymnasium id (``"fpg/Maze2D-v0"``, ...).
        episodes: number of episodes (default ``len(seeds)``).
        seeds: one reset seed per episode (default ``seed_start, seed_start + 1, ...``).
        num_envs: parallel sub-envs; the agent sees batched observations of that size.
        env_kwargs: keyword arguments of ``gym.make``.
        reset_options: ``options`` for every reset, or a function ``seed -> options``.
        vectorization: ``"sync"`` (one process) or ``"async"`` (one process per sub-env).
        deterministic: passed to ``predict``.
        sampler_seed: varies the agents' random streams for the same env seeds (repeat
            an evaluation with other sampler seeds).
        progress: show a progress bar over episodes.
        video_dir: write a GIF of the first ``video_episodes`` episodes there (the env must
            support ``render_mode="rgb_array"``; it is set for you).
        agent_name: the name recorded in the result (default: the agent's class name).
        backend: ``"local"`` (this process), ``"processes"`` (agent and envs in local worker
            processes, see :mod:`fpg_gym.workers`) or ``"ray"`` (see
            :func:`fpg_gym.sweeps.evaluate_ray`); for both of the latter the agent must be picklable.
        ray_address: address of a running Ray cluster for ``backend="ray"``.
        workers: worker processes for ``backend="processes"`` (default ``min(num_envs, cores)``);
            each runs ``ceil(num_envs / workers)`` sub-envs.
        pool: a persistent :class:`fpg_gym.workers.EvalWorkers` to run on (implies
            ``backend="processes"``), so many evaluations share one set of started workers.

    Returns:
        :class:`EvalResult` with per-episode records (sorted by episode) and aggregate metrics.
    """
    check_agent(agent)
    check_env_id(env_id)
    seed_list = resolve_seeds(episodes, seeds, seed_start)
    if not isinstance(num_envs, int | np.integer) or num_envs < 1:
        raise ValueError(f"num_envs must be a positive int, got {num_envs!r}")
    if vectorization not in ("sync", "async"):
        raise ValueError(f"vectorization must be 'sync' or 'async', got {vectorization!r}")
    if pool is not None:
        if backend not in ("local", "processes"):
            raise ValueError(f"pool= runs on local worker processes; it cannot be combined with backend={backend!r}")
        backend = "processes"
    if backend not in ("local", "processes", "ray"):
        raise ValueError(f"backend must be 'local', 'processes' or 'ray', got {backend!r}")
    if workers is not None and backend != "processes":
        raise ValueError("workers= is only used with backend='processes'")
    if workers is not None and (not isinstance(workers, int | np.integer) or workers < 1):
        raise ValueError(f"workers must be a positive int, got {workers!r}")
    env_kwargs = dict(env_kwargs or {})
    name = agent_name or type(agent).__name__
    if backend == "processes":
        from fpg_gym.workers import evaluate_processes

        if ray_address is not None:
            raise ValueError("ray_address is only used with backend='ray'")
        if video_dir is not None:
            raise ValueError("video_dir is recorded by the local backend only; run the video episodes with "
                             "backend='local'")
        kwargs = {"env_kwargs": env_kwargs, "reset_options": reset_options, "vectorization": vectorization,
                  "deterministic": deterministic, "sampler_seed": sampler_seed}
        return evaluate_processes(agent, env_id, seed_list, num_envs=min(int(num_envs), len(seed_list)),
                                  kwargs=kwargs, agent_name=name, workers=workers, pool=pool, progress=progress)
    if backend == "ray":
        from fpg_gym.sweeps import evaluate_ray

        return evaluate_ray(agent, env_id, seed_list, num_envs=num_envs, env_kwargs=env_kwargs,
                            reset_options=reset_options, vectorization=vectorization,
                            deterministic=deterministic, sampler_seed=sampler_seed, agent_name=name,
                            ray_address=ray_address, progress=progress)
    if ray_address is not None:
        raise ValueError("ray_address is only used with backend='ray'")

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
    bar = tqdm(total=len(seed_list), desc=f"eval {env_id}", unit="ep", disable=not progress)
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
                seed_episode(i, _episode_agent_seed(seed, sampler_seed))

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
