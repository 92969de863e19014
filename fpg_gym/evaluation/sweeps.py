"""Evaluation sweeps (methods x seeds x envs x checkpoints), locally or on Ray.

A sweep is a list of :class:`SweepJob`. Each job names an agent *factory* (a picklable,
zero-argument callable that builds the agent where it runs, e.g. a ``functools.partial`` of
a module-level function; checkpoints are loaded inside the worker, never shipped as
pickled tensors) and the evaluation arguments of :func:`fpg_gym.evaluate`.

* ``backend="local"`` (default) runs the jobs one after another in this process.
* ``backend="ray"`` (the ``[ray]`` extra) splits every job's seeds into chunks of
  ``episodes_per_task`` and runs each chunk as a Ray task (each task calls ``evaluate`` on its
  seeds); the records are merged back in seed order and aggregated once. Episode records
  depend only on their seeds (see :mod:`fpg_gym.evaluation.runner`), so the results equal the local
  backend's for agents whose per-env computation does not depend on its batch companions
  (experts, random agents, ``FPGPolicyWrapper(..., plan_batch_size=1)``); batched diffusion
  planning agrees up to float round-off.

``evaluate(agent, ..., backend="ray")`` is the one-job case: the agent itself is pickled to
the workers (cloudpickle), so it must be picklable.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from fpg_gym.evaluation.loop import resolve_seeds
from fpg_gym.evaluation.ray_backend import connect_ray, evaluate_ray, submit_chunks
from fpg_gym.evaluation.records import EvalResult, merge_records
from fpg_gym.evaluation.runner import evaluate

__all__ = ["SweepJob", "run_sweep", "evaluate_ray", "connect_ray"]

logger = logging.getLogger(__name__)


@dataclass
class SweepJob:
    """One cell of a sweep: build ``agent_factory()`` and evaluate it on ``env_id`` / ``seeds``."""

    name: str
    agent_factory: Callable[[], Any]
    env_id: str
    seeds: Sequence[int]
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    num_envs: int = 1
    sampler_seed: int = 0
    reset_options: Any = None


def run_sweep(jobs: Sequence[SweepJob], backend: str = "local", ray_address: str | None = None,
              episodes_per_task: int = 10, progress: bool = True) -> dict[str, EvalResult]:
    """Run every job; returns ``{job.name: EvalResult}`` in job order."""
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError(f"sweep job names must be unique, got {names}")
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    results: dict[str, EvalResult] = {}
    if backend == "local":
        if ray_address is not None:
            raise ValueError("ray_address is only used with backend='ray'")
        for job in jobs:
            results[job.name] = evaluate(job.agent_factory(), job.env_id, seeds=list(job.seeds),
                                         num_envs=job.num_envs, env_kwargs=job.env_kwargs,
                                         reset_options=job.reset_options, sampler_seed=job.sampler_seed,
                                         agent_name=job.name, progress=progress)
        return results
    ray = connect_ray(ray_address)
    start = time.perf_counter()
    pending = {}
    for job in jobs:
        seeds = resolve_seeds(None, list(job.seeds))
        kwargs = {"num_envs": job.num_envs, "env_kwargs": dict(job.env_kwargs), "reset_options": job.reset_options,
                  "sampler_seed": job.sampler_seed}
        pending[job.name] = (job, seeds, submit_chunks(ray, job.agent_factory, True, job.env_id, seeds, kwargs,
                                                 episodes_per_task))
    for name, (job, seeds, refs) in pending.items():
        parts = ray.get(refs)
        results[name] = merge_records(name, job.env_id, seeds, parts, job.num_envs, job.env_kwargs,
                               time.perf_counter() - start)
    return results
