"""One evaluation loop for every agent: :func:`evaluate`.

Any object with Stable-Baselines3's ``predict(observation, state=None, episode_start=None,
deterministic=False) -> (actions, state)`` can be evaluated: our :class:`FPGPolicyWrapper`,
an SB3 model, a scripted expert or :class:`fpg_gym.evaluation.agents.RandomAgent`. The runner drives
Gymnasium vector envs (``SyncVectorEnv`` or ``AsyncVectorEnv``) with autoreset disabled and
resets every finished sub-env itself with the next episode's seed, so:

* episode ``i`` always runs with ``reset(seed=seeds[i])``, whatever ``num_envs``;
* agents that expose ``seed_episode(env_index, seed)`` get their random streams re-seeded
  from the episode seed at every episode start (our agent draws its candidates, sampler
  noise and probes from them), so an episode's actions depend on its seed alone;
* records are keyed by episode index, never by sub-env, so the per-episode records and the
  aggregate metrics are the same for ``num_envs = 1, 2, ...`` and for the Ray backend
  (see :mod:`fpg_gym.evaluation.ray_backend`), up to float round-off of batched network evaluation.

Metrics per episode are the env's own, read from the episode's last ``info`` by a metric
function registered per env id (:func:`register_episode_metrics`): Maze2D reports success,
collision (any step below the clearance), collision steps and path length; PushT reports
score (max reward over the episode, Diffusion Policy's protocol) and success; ImageNav reports
success, collisions (contact events), SPL and path length. Booleans
aggregate to rates with Wilson intervals, numbers to means with normal intervals (95 %).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fpg_gym.evaluation.loop import ResetOptions, check_agent, check_env_id, resolve_seeds, run_episodes
from fpg_gym.evaluation.records import EvalResult

__all__ = ["evaluate"]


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
            processes, see :mod:`fpg_gym.evaluation.workers`) or ``"ray"`` (see
            :func:`fpg_gym.evaluation.sweeps.evaluate_ray`); for both of the latter the agent must be picklable.
        ray_address: address of a running Ray cluster for ``backend="ray"``.
        workers: worker processes for ``backend="processes"`` (default ``min(num_envs, cores)``);
            each runs ``ceil(num_envs / workers)`` sub-envs.
        pool: a persistent :class:`fpg_gym.evaluation.workers.EvalWorkers` to run on (implies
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
        from fpg_gym.evaluation.workers import evaluate_processes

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
        from fpg_gym.evaluation.ray_backend import evaluate_ray

        return evaluate_ray(agent, env_id, seed_list, num_envs=num_envs, env_kwargs=env_kwargs,
                            reset_options=reset_options, vectorization=vectorization,
                            deterministic=deterministic, sampler_seed=sampler_seed, agent_name=name,
                            ray_address=ray_address, progress=progress)

    if ray_address is not None:
        raise ValueError("ray_address is only used with backend='ray'")
    return run_episodes(agent, env_id, seed_list, num_envs=num_envs, env_kwargs=env_kwargs,
                        reset_options=reset_options, vectorization=vectorization, deterministic=deterministic,
                        sampler_seed=sampler_seed, progress=progress, video_dir=video_dir,
                        video_episodes=video_episodes, agent_name=name)
