"""The per-episode metric registry of the evaluation runner.

A metric function ``fn(last_info, episode_rewards) -> {name: bool | float}`` turns the ``info``
of an episode's last step and the list of its rewards into that episode's metrics. Functions
are registered per Gymnasium env id, either as a callable or as an entry-point string
``"package.module:function"`` that is imported the first time it is needed, as Gymnasium
registers env classes. The fpg-gym tasks register theirs that way in
:func:`fpg_gym.envs.register_envs` (the functions live in ``fpg_gym.tasks.<task>.metrics``),
so this module imports no task. An env id with nothing registered gets
:func:`default_metrics`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["MetricFn", "default_metrics", "episode_metrics_for", "register_episode_metrics"]

MetricFn = Callable[[Mapping[str, Any], Sequence[float]], dict[str, float | bool]]

_EPISODE_METRICS: dict[str, MetricFn | str] = {}


def default_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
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



def _resolve(env_id: str, entry: MetricFn | str) -> MetricFn:
    if callable(entry):
        return entry
    module_name, _, attr = entry.partition(":")
    try:
        fn = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as err:
        raise ValueError(f"metric entry point {entry!r} of {env_id!r} cannot be loaded: {err}") from err
    _EPISODE_METRICS[env_id] = fn
    return fn


def register_episode_metrics(env_id: str, fn: MetricFn | str) -> None:
    """Register the per-episode metric function of ``env_id``.

    ``fn(last_info, episode_rewards) -> {name: bool | float}`` is called once per finished
    episode with the ``info`` of its last step and the list of its rewards. ``fn`` may also be
    an entry-point string ``"package.module:function"``, imported when first needed.
    """
    if isinstance(fn, str):
        if fn.count(":") != 1 or not all(fn.split(":")):
            raise ValueError(f"metric entry point for {env_id!r} must be 'package.module:function', got {fn!r}")
    elif not callable(fn):
        raise ValueError(f"metric function for {env_id!r} must be callable or an entry-point string, "
                         f"got {type(fn).__name__}")
    _EPISODE_METRICS[env_id] = fn


def episode_metrics_for(env_id: str) -> MetricFn:
    """The metric function registered for ``env_id`` (:func:`default_metrics` if none is)."""
    entry = _EPISODE_METRICS.get(env_id)
    return default_metrics if entry is None else _resolve(env_id, entry)
