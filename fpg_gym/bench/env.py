"""Raw env step throughput: one timing loop (:func:`step_throughput`) for every env.

``fpg-gym bench env --env maze2d|pusht`` runs :func:`bench_env` / :func:`bench_pusht_report`; ImageNav's
rendering rate is :func:`fpg_gym.tasks.imagenav.render.bench_render`.

:func:`bench_pusht_report` also times gym-pusht's ``PushTEnv`` when the ``gym_pusht`` package is importable
(it is not a dependency of fpg-gym): for every observation type both envs have, the two envs run the same
random actions, interleaved round by round, and the report gives each round's ratio and their median.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import logging
import os
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = ["GYM_PUSHT_OBS_TYPES", "bench_env", "bench_pusht", "bench_pusht_report", "step_throughput"]

logger = logging.getLogger(__name__)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def step_throughput(env: Any, actions: np.ndarray, seed: int = 0, episode_steps: int | None = None) -> float:
    """Steps per second of ``env.step`` over ``actions`` (one row per step), resets excluded from the timing.

    The env (unwrapped: no ``TimeLimit`` or checker wrappers) is reset with ``seed`` first, and again
    (untimed) when an episode terminates or, with ``episode_steps``, after that many steps.
    """
    clock = time.perf_counter
    env.reset(seed=seed)
    elapsed, in_episode = 0.0, 0
    t0 = clock()
    for action in actions:
        _, _, terminated, _, _ = env.step(action)
        in_episode += 1
        if terminated or (episode_steps is not None and in_episode >= episode_steps):
            elapsed += clock() - t0
            env.reset()
            in_episode = 0
            t0 = clock()
    elapsed += clock() - t0
    return len(actions) / elapsed if elapsed > 0 else float("inf")


def bench_env(steps: int = 20000, seed: int = 0) -> dict[str, object]:
    """Raw ``Maze2DEnv.step`` throughput with uniformly random actions drawn in advance.

    Returns ``{"env": "fpg/Maze2D-v0", "steps_per_second": float, "steps": int}``.
    """
    from fpg_gym.tasks.maze2d.env import Maze2DEnv

    steps = _positive_int("steps", steps)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, 2)).astype(np.float32)
    env = Maze2DEnv()
    try:
        rate = step_throughput(env, actions, seed)
    finally:
        env.close()
    return {"env": "fpg/Maze2D-v0", "steps_per_second": rate, "steps": steps}


def bench_pusht(steps: int = 1000, obs_types: Sequence[str] = ("state", "keypoints", "pixels"), seed: int = 0,
                episode_steps: int = 300) -> dict[str, float]:
    """Raw ``PushTEnv.step`` throughput (steps per second) for each ``obs_type``.

    Actions are uniform in ``[0, 512]^2`` from ``np.random.default_rng(seed)`` (the same sequence for every obs
    type); the env is reset (not timed) on termination and every ``episode_steps`` steps.
    """
    from fpg_gym.tasks.pusht.env import OBS_TYPES, PushTEnv

    steps = _positive_int("steps", steps)
    episode_steps = _positive_int("episode_steps", episode_steps)
    if isinstance(obs_types, str):
        obs_types = (obs_types,)
    bad = [o for o in obs_types if o not in OBS_TYPES]
    if bad:
        raise ValueError(f"unknown obs_types {bad}; choose from {OBS_TYPES}")
    actions = _pusht_actions(steps, seed)
    results: dict[str, float] = {}
    for obs_type in obs_types:
        env = PushTEnv(obs_type=obs_type)
        try:
            results[obs_type] = step_throughput(env, actions, seed, episode_steps)
        finally:
            env.close()
        logger.info("PushT %s: %.0f steps/s", obs_type, results[obs_type])
    return results


#: gym-pusht 0.1.8's observation types (it has no ``keypoints``), each the same observation as ours of that name.
GYM_PUSHT_OBS_TYPES: tuple[str, ...] = ("state", "environment_state_agent_pos", "pixels", "pixels_agent_pos")


def _pusht_actions(steps: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0, 512, size=(steps, 2)).astype(np.float32)


def _dist_version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _import_gym_pusht() -> tuple[Any, str | None, str | None]:
    """gym-pusht's ``PushTEnv`` class and its version, or ``(None, None, reason)`` when it is not importable."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # gym-pusht imports pygame, which prints to stdout
    try:
        module = importlib.import_module("gym_pusht.envs")
        env_cls = module.PushTEnv
    except (ImportError, AttributeError) as err:
        return None, None, f"gym_pusht is not importable ({type(err).__name__}: {err}); pip install gym-pusht"
    package = sys.modules.get("gym_pusht")
    version = getattr(package, "__version__", None) or _dist_version("gym-pusht")
    return env_cls, version, None


def _render_versions() -> dict[str, str | None]:
    from fpg_gym import __version__
    from fpg_gym.tasks.pusht.env import pymunk_version

    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import cv2
    import pygame

    return {"pymunk": pymunk_version(), "pygame": pygame.version.ver, "opencv": cv2.__version__,
            "shapely": _dist_version("shapely"), "gymnasium": _dist_version("gymnasium"),
            "numpy": np.__version__, "python": platform.python_version(), "fpg_gym": __version__}


def bench_pusht_report(steps: int = 2000, rounds: int = 3, obs_types: Sequence[str] | None = None, seed: int = 0,
                       episode_steps: int = 300, warmup_steps: int = 50,
                       compare_gym_pusht: bool = True) -> dict[str, Any]:
    """``fpg-gym bench env --env pusht``: our ``PushTEnv`` per obs type and, if importable, gym-pusht's beside it.

    Every timed run is :func:`step_throughput` over the same ``steps`` actions (uniform in ``[0, 512]^2``
    from ``np.random.default_rng(seed)``), on an unwrapped env made once per (env, obs type), reset with
    ``seed`` before the run and again, untimed, on termination and every ``episode_steps`` steps; each env
    first steps ``warmup_steps`` times untimed. A round times every obs type of ours and, right after each
    (before it in odd rounds), gym-pusht's env of the same obs type; the ratio ``ours / gym-pusht`` is taken
    within each round, and the reported figures are medians over ``rounds``.

    ``gym_pusht`` is ``None`` when the package is not importable (or ``compare_gym_pusht=False``), with the
    reason in ``gym_pusht_reason``.
    """
    from fpg_gym.tasks.pusht.env import OBS_TYPES, PushTEnv

    steps = _positive_int("steps", steps)
    rounds = _positive_int("rounds", rounds)
    episode_steps = _positive_int("episode_steps", episode_steps)
    if isinstance(warmup_steps, bool) or not isinstance(warmup_steps, int | np.integer) or warmup_steps < 0:
        raise ValueError(f"warmup_steps must be an integer >= 0, got {warmup_steps!r}")
    obs_types = tuple(OBS_TYPES if obs_types is None else (obs_types,) if isinstance(obs_types, str) else obs_types)
    bad = [o for o in obs_types if o not in OBS_TYPES]
    if bad or not obs_types:
        raise ValueError(f"unknown obs_types {bad or list(obs_types)}; choose from {OBS_TYPES}")

    their_cls, their_version, reason = (_import_gym_pusht() if compare_gym_pusht
                                        else (None, None, "comparison switched off (compare_gym_pusht=False)"))
    compared = [o for o in obs_types if o in GYM_PUSHT_OBS_TYPES] if their_cls is not None else []
    load_start = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    actions = _pusht_actions(steps, seed)
    warmup = _pusht_actions(max(int(warmup_steps), 1), seed + 1)[: int(warmup_steps)]

    envs: dict[tuple[str, str], Any] = {}
    try:
        for obs_type in obs_types:
            envs["ours", obs_type] = PushTEnv(obs_type=obs_type)
            if obs_type in compared:
                envs["gym_pusht", obs_type] = their_cls(obs_type=obs_type)
        if len(warmup):
            for env in envs.values():
                step_throughput(env, warmup, seed, episode_steps)
        ours_rounds: list[dict[str, float]] = []
        theirs_rounds: list[dict[str, float]] = []
        for r in range(rounds):
            ours, theirs = {}, {}
            for obs_type in obs_types:
                order = ("ours", "gym_pusht") if obs_type in compared else ("ours",)
                for who in order if r % 2 == 0 else order[::-1]:
                    rate = step_throughput(envs[who, obs_type], actions, seed, episode_steps)
                    (ours if who == "ours" else theirs)[obs_type] = rate
            ours_rounds.append(ours)
            if compared:
                theirs_rounds.append(theirs)
            logger.info("PushT round %d: ours %s, gym-pusht %s", r, ours, theirs)
    finally:
        for env in envs.values():
            env.close()

    def median(per_round: list[dict[str, float]], keys: Sequence[str]) -> dict[str, float]:
        return {k: statistics.median(row[k] for row in per_round) for k in keys}

    report: dict[str, Any] = {
        "benchmark": "env_step_throughput", "env": "fpg/PushT-v0", "steps": steps, "rounds": rounds, "seed": seed,
        "episode_steps": episode_steps, "warmup_steps": int(warmup_steps),
        "actions": f"uniform in [0, 512]^2 from np.random.default_rng({seed}), the same {steps} for every run",
        "resets": f"untimed: reset(seed={seed}) before each run, reset() on termination and every "
                  f"{episode_steps} steps",
        "versions": _render_versions(),
        "cpu_count": os.cpu_count(), "machine": platform.machine(), "load_average_at_start": load_start,
        "steps_per_second": median(ours_rounds, obs_types), "steps_per_second_per_round": ours_rounds,
    }
    if their_cls is None or not compared:
        report["gym_pusht"] = None
        report["gym_pusht_reason"] = reason or f"no obs type in common with gym-pusht among {list(obs_types)}"
    else:
        ratios = [{k: ours_rounds[i][k] / theirs_rounds[i][k] for k in compared} for i in range(rounds)]
        report["gym_pusht"] = {
            "version": their_version, "env": f"{their_cls.__module__}.{their_cls.__qualname__}",
            "obs_types": compared, "not_in_gym_pusht": [o for o in obs_types if o not in compared],
            "steps_per_second": median(theirs_rounds, compared), "steps_per_second_per_round": theirs_rounds,
            "ratio_ours_to_gym_pusht": median(ratios, compared), "ratio_per_round": ratios,
        }
    report["load_average_at_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    return report
