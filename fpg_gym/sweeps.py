"""Evaluation sweeps (methods x seeds x envs x checkpoints), locally or on Ray.

A sweep is a list of :class:`SweepJob`. Each job names an agent *factory* (a picklable,
zero-argument callable that builds the agent where it runs, e.g. a ``functools.partial`` of
a module-level function; checkpoints are loaded inside the worker, never shipped as
pickled tensors) and the evaluation arguments of :func:`fpg_gym.evaluate`.

* ``backend="local"`` (default) runs the jobs one after another in this process.
* ``backend="ray"`` (the ``[ray]`` extra) splits every job's seeds into chunks of
  ``episodes_per_task`` and runs each chunk as a Ray task (each task calls ``evaluate`` on its
  seeds); the records are merged back in seed order and aggregated once. Episode records
  depend only on their seeds (see :mod:`fpg_gym.evaluation`), so the results equal the local
  backend's for agents whose per-env computation does not depend on its batch companions
  (experts, random agents, ``FPGPolicyWrapper(..., plan_batch_size=1)``); batched diffusion
  planning agrees up to float round-off.

``evaluate(agent, ..., backend="ray")`` is the one-job case: the agent itself is pickled to
the workers (cloudpickle), so it must be picklable.
"""

from __future__ import annotations

import logging
import socket
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import torch

from fpg_gym.evaluation import EpisodeRecord, EvalResult, evaluate, resolve_seeds
from fpg_gym.workers import merge_records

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


def connect_ray(address: str | None = None, num_cpus: int | None = None):
    """Start a local Ray instance (``address=None``) or connect to ``address`` (``host:port`` or ``ray://``).

    An address that cannot be reached raises ``ValueError`` at once, instead of Ray's long retry loop.
    """
    try:
        import ray
    except ImportError as err:
        raise ValueError('the Ray backend needs Ray: pip install "fpg-gym[ray]"') from err
    if ray.is_initialized():
        return ray
    if address not in (None, "local", "auto"):
        host, port = _split_address(address)
        try:
            with socket.create_connection((host, port), timeout=3.0):
                pass
        except OSError as err:
            raise ValueError(f"cannot reach a Ray cluster at {address!r} ({err}); start one with "
                             f"`ray start --head` or leave the address out for a local instance") from err
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False, "logging_level": logging.WARNING}
    if address in (None, "local"):
        kwargs["num_cpus"] = num_cpus
        ray.init(**kwargs)
    else:
        ray.init(address=address, **kwargs)
    return ray


def _split_address(address: str) -> tuple[str, int]:
    text = address.removeprefix("ray://")
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit():
        raise ValueError(f"Ray address must be 'host:port' or 'ray://host:port', got {address!r}")
    return host or "127.0.0.1", int(port)


def _chunks(seeds: list[int], size: int) -> list[list[int]]:
    return [seeds[i : i + size] for i in range(0, len(seeds), size)]


def _run_chunk(agent_or_factory: Any, is_factory: bool, env_id: str, seeds: list[int], kwargs: dict,
               torch_threads: int) -> list[EpisodeRecord]:
    torch.set_num_threads(torch_threads)  # the driver's setting: same kernels, same round-off
    agent = agent_or_factory() if is_factory else agent_or_factory
    result = evaluate(agent, env_id, seeds=seeds, progress=False, **kwargs)
    return result.episodes


def _submit(ray, agent_or_factory: Any, is_factory: bool, env_id: str, seeds: list[int], kwargs: dict,
            episodes_per_task: int) -> list:
    remote = ray.remote(num_cpus=1)(_run_chunk)
    threads = torch.get_num_threads()
    handle = ray.put(agent_or_factory)
    return [remote.remote(handle, is_factory, env_id, chunk, kwargs, threads)
            for chunk in _chunks(seeds, episodes_per_task)]


def evaluate_ray(agent: Any, env_id: str, seeds: Sequence[int], *, num_envs: int = 1,
                 env_kwargs: Mapping[str, Any] | None = None, reset_options: Any = None,
                 vectorization: str = "sync", deterministic: bool = True, sampler_seed: int = 0,
                 agent_name: str | None = None, ray_address: str | None = None, progress: bool = True,
                 episodes_per_task: int | None = None) -> EvalResult:
    """:func:`fpg_gym.evaluate` with the seeds split across Ray tasks (the agent is pickled)."""
    ray = connect_ray(ray_address)
    seeds = resolve_seeds(None, list(seeds))
    per_task = episodes_per_task or max(1, -(-len(seeds) // max(1, int(ray.available_resources().get("CPU", 1)))))
    kwargs = {"num_envs": num_envs, "env_kwargs": dict(env_kwargs or {}), "reset_options": reset_options,
              "vectorization": vectorization, "deterministic": deterministic, "sampler_seed": sampler_seed}
    start = time.perf_counter()
    parts = ray.get(_submit(ray, agent, False, env_id, seeds, kwargs, per_task))
    return merge_records(agent_name or type(agent).__name__, env_id, seeds, parts, num_envs, kwargs["env_kwargs"],
                  time.perf_counter() - start)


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
        pending[job.name] = (job, seeds, _submit(ray, job.agent_factory, True, job.env_id, seeds, kwargs,
                                                 episodes_per_task))
    for name, (job, seeds, refs) in pending.items():
        parts = ray.get(refs)
        results[name] = merge_records(name, job.env_id, seeds, parts, job.num_envs, job.env_kwargs,
                               time.perf_counter() - start)
    return results
