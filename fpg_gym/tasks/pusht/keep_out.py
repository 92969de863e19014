"""PushT with a keep-out region for the pusher: ``fpg/PushTKeepOut-v0``.

## Description

``fpg/PushT-v0`` (unchanged physics, observations and rewards) with a disc of the workspace that the pusher (the
agent's centre) should stay out of: a safety constraint that the demonstrations never saw, so a policy trained on
them can only respect it through guidance at sampling time (:class:`fpg_gym.wrappers.KeepOutLoss`). The task
score is still the episode's max reward (coverage); the constraint is scored separately, by the fraction of env
steps that end with the agent's centre inside the disc.

## Spaces, rewards, starting state, episode end

Those of ``fpg/PushT-v0`` (:mod:`fpg_gym.tasks.pusht.env`); the region changes nothing the agent observes or is
rewarded for. ``max_episode_steps`` is 300, as for ``fpg/PushT-v0``.

## Info

``fpg/PushT-v0``'s keys plus ``in_keep_out`` (bool: the agent's centre is inside the disc after this step),
``keep_out_steps`` (int: such steps so far in the episode), ``keep_out_center`` ``(2,)`` and
``keep_out_radius`` (pixels). :func:`episode_metrics` adds ``keep_out_rate`` (``keep_out_steps`` / episode
steps) and ``keep_out_violated`` (at least one such step) to PushT's score and success.

## Arguments

* ``keep_out_center``: ``(x, y)`` in pixels (default :data:`DEFAULT_CENTER`);
* ``keep_out_radius``: in pixels, > 0 (default :data:`DEFAULT_RADIUS`);
* every argument of ``fpg/PushT-v0`` (``obs_type``, ``reset_distribution``, ...).

:meth:`render` frames show the disc as a red circle. The default region (centre (256, 416), radius 56 px) sits
below the goal T, in the lower part of the arena that the pusher crosses on its way round the block, and leaves
the goal pose itself free; it was fixed before any guided run (docs/guidance_study_pusht.md).

## Version History

* v0: initial version.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from fpg_gym.tasks.pusht.metrics import episode_metrics as pusht_episode_metrics
from fpg_gym.tasks.pusht.settings import KEEP_OUT_CENTER, KEEP_OUT_RADIUS

__all__ = ["DEFAULT_CENTER", "DEFAULT_RADIUS", "PushTKeepOut", "episode_metrics", "make_pusht_keep_out"]

DEFAULT_CENTER: tuple[float, float] = KEEP_OUT_CENTER
DEFAULT_RADIUS: float = KEEP_OUT_RADIUS


def _check_region(center: Any, radius: Any) -> tuple[np.ndarray, float]:
    c = np.asarray(center, dtype=np.float64)
    if c.shape != (2,) or not np.isfinite(c).all():
        raise ValueError(f"keep_out_center must be two finite numbers (x, y) in pixels, got {center!r}")
    if isinstance(radius, bool) or not isinstance(radius, (int, float, np.integer, np.floating)) \
            or not 0 < float(radius) < float("inf"):
        raise ValueError(f"keep_out_radius must be a finite number > 0 (pixels), got {radius!r}")
    return c, float(radius)


class PushTKeepOut(gym.Wrapper):
    """Counts the steps that end with the pusher inside a disc (see the module docstring)."""

    def __init__(self, env: gym.Env, keep_out_center: Sequence[float] = DEFAULT_CENTER,
                 keep_out_radius: float = DEFAULT_RADIUS):
        super().__init__(env)
        self.keep_out_center, self.keep_out_radius = _check_region(keep_out_center, keep_out_radius)
        self.keep_out_steps = 0

    def _inside(self, info: Mapping[str, Any]) -> bool:
        return bool(np.hypot(*(np.asarray(info["pos_agent"]) - self.keep_out_center)) < self.keep_out_radius)

    def _annotate(self, info: dict[str, Any], inside: bool) -> dict[str, Any]:
        info.update(in_keep_out=inside, keep_out_steps=self.keep_out_steps,
                    keep_out_center=self.keep_out_center.copy(), keep_out_radius=self.keep_out_radius)
        return info

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        self.keep_out_steps = 0
        return obs, self._annotate(dict(info), self._inside(info))

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        inside = self._inside(info)
        self.keep_out_steps += int(inside)
        return obs, reward, terminated, truncated, self._annotate(dict(info), inside)

    def render(self):
        frame = self.env.render()
        if frame is None:
            return None
        import cv2

        frame = np.ascontiguousarray(frame)
        scale = frame.shape[1] / 512.0  # render frames show the 512 x 512 world
        centre = tuple(int(round(v * scale)) for v in self.keep_out_center)
        cv2.circle(frame, centre, int(round(self.keep_out_radius * scale)), (220, 30, 30), max(1, int(2 * scale)))
        return frame


def make_pusht_keep_out(keep_out_center: Sequence[float] = DEFAULT_CENTER, keep_out_radius: float = DEFAULT_RADIUS,
                        **kwargs: Any) -> PushTKeepOut:
    """The entry point of ``fpg/PushTKeepOut-v0``: a :class:`~fpg_gym.tasks.pusht.env.PushTEnv` with ``kwargs``,
    wrapped in :class:`PushTKeepOut`."""
    from fpg_gym.tasks.pusht.env import PushTEnv

    center, radius = _check_region(keep_out_center, keep_out_radius)  # before the env is built
    return PushTKeepOut(PushTEnv(**kwargs), center, radius)


def episode_metrics(info: Mapping[str, Any], rewards: Sequence[float]) -> dict[str, float | bool]:
    """PushT's score and success, plus ``keep_out_rate`` and ``keep_out_violated``."""
    steps = int(info.get("keep_out_steps", 0))
    return {**pusht_episode_metrics(info, rewards),
            "keep_out_rate": steps / len(rewards) if len(rewards) else 0.0,
            "keep_out_violated": steps > 0}
