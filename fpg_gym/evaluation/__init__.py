"""The evaluation runner and its backends: one loop for every agent with SB3's ``predict``.

* :mod:`~fpg_gym.evaluation.runner`: :func:`evaluate`, validation and backend dispatch;
* :mod:`~fpg_gym.evaluation.loop`: the in-process loop over vector envs, seeding, videos;
* :mod:`~fpg_gym.evaluation.records`: :class:`EpisodeRecord`, :class:`EvalResult`, aggregation;
* :mod:`~fpg_gym.evaluation.metrics`: the per-env-id metric registry;
* :mod:`~fpg_gym.evaluation.workers`, :mod:`~fpg_gym.evaluation.ray_backend`,
  :mod:`~fpg_gym.evaluation.sweeps`: local worker processes, Ray, many jobs;
* :mod:`~fpg_gym.evaluation.agents`, :mod:`~fpg_gym.evaluation.plots`: reference agents, bar charts.

This package knows only ``predict`` and the metric registry: it imports no policy, wrapper or task.
"""

from importlib import import_module
from typing import Any

# names -> the submodule that defines them; imported on first use, so that `import fpg_gym`
# (which registers metric entry points in fpg_gym.evaluation.metrics) loads no vector-env machinery
_EXPORTS = {
    "EpisodeRecord": "records", "EvalResult": "records", "aggregate": "records",
    "check_agent": "loop", "check_env_id": "loop", "resolve_seeds": "loop",
    "episode_metrics_for": "metrics", "register_episode_metrics": "metrics",
    "evaluate": "runner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(import_module(f"fpg_gym.evaluation.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'fpg_gym.evaluation' has no attribute {name!r}")
