"""Local multi-process evaluation: ``evaluate(..., backend="processes")`` and :class:`EvalWorkers`.

Diffusion agents spend their time in the policy network, not in the env, so vectorising the
envs of one process (``SyncVectorEnv`` / ``AsyncVectorEnv``) barely speeds an evaluation up
on a small machine: the agent still plans in one process, and batching two small planning
problems costs about as much as solving them one after the other. This backend runs
*agent and envs together* in worker processes instead:

* the agent is pickled once per call (standard :mod:`pickle`: it must be picklable; our
  :class:`~fpg_gym.wrappers.FPGPolicyWrapper` is) and each worker evaluates chunks of the seeds
  with its own copy, ``ceil(num_envs / workers)`` sub-envs per worker;
* the records are merged back in seed order and aggregated once, exactly as the Ray backend
  does (:mod:`fpg_gym.evaluation.sweeps`). Episode records depend only on their seeds, so the result
  equals the in-process one for agents whose per-env computation does not depend on its
  batch companions (experts, random agents, ``FPGPolicyWrapper(..., plan_batch_size=1)``),
  bitwise when the torch thread counts match, and up to float round-off otherwise;
* workers are started with ``spawn`` (safe with torch's OpenMP pool, and portable), which
  costs an interpreter start and the imports per worker (a few seconds). A persistent
  :class:`EvalWorkers` pool pays that once for many evaluations::

      with EvalWorkers(2) as pool:
          for method in methods:
              evaluate(agent_for(method), "fpg/Maze2D-v0", seeds=seeds, num_envs=2, pool=pool)

  As with any ``spawn`` multiprocessing, a script that starts workers must guard its entry
  point with ``if __name__ == "__main__":``.

Each worker sets ``torch.set_num_threads(torch_threads)`` (default: the machine's cores
divided among the workers, at least 1).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import pickle
import time
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from typing import Any

from tqdm.auto import tqdm

from fpg_gym.evaluation.loop import run_episodes
from fpg_gym.evaluation.records import EpisodeRecord, EvalResult, merge_records

__all__ = ["EvalWorkers", "evaluate_processes", "worker_pool"]


def _init_worker(torch_threads: int) -> None:
    import torch

    torch.set_num_threads(torch_threads)
    import fpg_gym  # noqa: F401  (registers the fpg/* envs in the worker)


def _run_chunk(agent_bytes: bytes, env_id: str, seeds: list[int], kwargs: dict[str, Any]) -> list[EpisodeRecord]:
    agent = pickle.loads(agent_bytes)  # bytes this process pickled itself a moment ago
    return run_episodes(agent, env_id, seeds, progress=False, **kwargs).episodes


class EvalWorkers:
    """A persistent pool of ``workers`` local processes for :func:`fpg_gym.evaluate`.

    Args:
        workers: number of worker processes (at least 1).
        torch_threads: torch intra-op threads per worker (default: ``os.cpu_count() // workers``, at least 1).
        start_method: multiprocessing start method; ``"spawn"`` (default) is safe with torch.

    Use as a context manager, or call :meth:`close`. Pass it as ``evaluate(..., pool=pool)``.
    """

    def __init__(self, workers: int, torch_threads: int | None = None, start_method: str = "spawn"):
        if not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers must be a positive int, got {workers!r}")
        if start_method not in multiprocessing.get_all_start_methods():
            raise ValueError(f"start_method must be one of {multiprocessing.get_all_start_methods()}, "
                             f"got {start_method!r}")
        self.workers = workers
        self.torch_threads = torch_threads or max(1, (os.cpu_count() or 1) // workers)
        if not isinstance(self.torch_threads, int) or self.torch_threads < 1:
            raise ValueError(f"torch_threads must be a positive int, got {torch_threads!r}")
        self._executor: ProcessPoolExecutor | None = ProcessPoolExecutor(
            max_workers=workers, mp_context=multiprocessing.get_context(start_method),
            initializer=_init_worker, initargs=(self.torch_threads,))

    def __enter__(self) -> EvalWorkers:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def close(self) -> None:
        """Stop the worker processes (idempotent)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def warm_up(self) -> None:
        """Start every worker now (imports included), so the first evaluation is not charged for it."""
        futures = [self._require().submit(_init_worker, self.torch_threads) for _ in range(self.workers)]
        for f in futures:
            f.result()

    def _require(self) -> ProcessPoolExecutor:
        if self._executor is None:
            raise RuntimeError("this EvalWorkers pool is closed")
        return self._executor

    def evaluate(self, agent: Any, env_id: str, seeds: Sequence[int], *, num_envs: int, kwargs: Mapping[str, Any],
                 agent_name: str, progress: bool = True, episodes_per_task: int | None = None) -> EvalResult:
        """Evaluate ``agent`` on ``seeds`` across the workers (``kwargs`` go to each worker's ``evaluate``)."""
        executor = self._require()
        try:
            agent_bytes = pickle.dumps(agent)
        except Exception as err:  # pickling errors have many types (PicklingError, TypeError, AttributeError)
            raise ValueError(f"backend='processes' ships the agent to worker processes with pickle, but "
                             f"{type(agent).__name__} cannot be pickled ({type(err).__name__}: {err}); build it "
                             f"from module-level objects or use backend='local'") from err
        seeds = list(seeds)
        workers = min(self.workers, num_envs, len(seeds))
        per_worker_envs = math.ceil(num_envs / workers)
        per_task = episodes_per_task or max(per_worker_envs, math.ceil(len(seeds) / (4 * workers)))
        chunks = [seeds[i : i + per_task] for i in range(0, len(seeds), per_task)]
        worker_kwargs = {**kwargs, "num_envs": per_worker_envs}
        start = time.perf_counter()
        bar = tqdm(total=len(seeds), desc=f"eval {env_id} [{agent_name}] ({workers} workers)", unit="ep",
                   disable=not progress)
        parts: list[list[EpisodeRecord]] = []
        pending: set[Future] = {executor.submit(_run_chunk, agent_bytes, env_id, chunk, worker_kwargs)
                                for chunk in chunks}
        try:
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    records = future.result()
                    parts.append(records)
                    bar.update(len(records))
        finally:
            for future in pending:  # an error in one chunk: drop the chunks not started yet
                future.cancel()
            bar.close()
        return merge_records(agent_name, env_id, seeds, parts, num_envs, kwargs.get("env_kwargs", {}),
                             time.perf_counter() - start)


def evaluate_processes(agent: Any, env_id: str, seeds: Sequence[int], *, num_envs: int, kwargs: Mapping[str, Any],
                       agent_name: str, workers: int | None = None, pool: EvalWorkers | None = None,
                       progress: bool = True) -> EvalResult:
    """:func:`fpg_gym.evaluate` across local processes: ``pool`` if given, else a pool for this call."""
    if pool is not None:
        if workers is not None and workers != pool.workers:
            raise ValueError(f"workers={workers} disagrees with the pool's {pool.workers} workers")
        return pool.evaluate(agent, env_id, seeds, num_envs=num_envs, kwargs=kwargs, agent_name=agent_name,
                             progress=progress)
    count = workers or min(num_envs, os.cpu_count() or 1)
    with EvalWorkers(count) as own_pool:
        return own_pool.evaluate(agent, env_id, seeds, num_envs=num_envs, kwargs=kwargs, agent_name=agent_name,
                                 progress=progress)


@contextmanager
def worker_pool(backend: str, workers: int | None, num_envs: int) -> Iterator[EvalWorkers | None]:
    """A pool shared by several evaluations when ``backend == "processes"``, else ``None``.

    ``workers`` defaults to ``min(num_envs, cores)``. Commands that evaluate several methods
    (``fpg-gym eval ...``) start the workers once this way.
    """
    if backend != "processes":
        if workers is not None:
            raise ValueError("workers is only used with backend='processes'")
        yield None
        return
    pool = EvalWorkers(workers or max(1, min(num_envs, os.cpu_count() or 1)))
    try:
        yield pool
    finally:
        pool.close()
