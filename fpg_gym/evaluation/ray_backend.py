"""The Ray backend of :func:`fpg_gym.evaluate`: seeds split into chunks, one Ray task each.

Each task rebuilds (or unpickles) the agent and runs :func:`fpg_gym.evaluation.loop.run_episodes`
on its chunk with the driver's torch thread count; the records are merged back in seed order
and aggregated once (:func:`fpg_gym.evaluation.records.merge_records`), as the worker-process
backend does. Needs the ``[ray]`` extra. :mod:`fpg_gym.evaluation.sweeps` runs many jobs this way.
"""

from __future__ import annotations

import logging
import socket
import time
from collections.abc import Mapping, Sequence
from typing import Any

import torch

from fpg_gym.evaluation.loop import resolve_seeds, run_episodes
from fpg_gym.evaluation.records import EpisodeRecord, EvalResult, merge_records

__all__ = ["connect_ray", "evaluate_ray", "submit_chunks"]

logger = logging.getLogger(__name__)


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
    return run_episodes(agent, env_id, seeds, progress=False, **kwargs).episodes


def submit_chunks(ray, agent_or_factory: Any, is_factory: bool, env_id: str, seeds: list[int], kwargs: dict,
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
    parts = ray.get(submit_chunks(ray, agent, False, env_id, seeds, kwargs, per_task))
    return merge_records(agent_name or type(agent).__name__, env_id, seeds, parts, num_envs, kwargs["env_kwargs"],
                  time.perf_counter() - start)


