"""Topological localisation over predicted temporal distances (NoMaD / ViNT style), without flicker.

A topological map is a sequence of ``M`` node images along a route (``env.unwrapped.topomap`` of
``fpg/ImageNav-v0``: ``(M, 96, 96, 3)`` uint8). NoMaD and ViNT localise by predicting the temporal distance
from the current observation to the nodes in a window around the current node and taking the closest; the
subgoal is the node after it. Taken raw, that argmin flickers between neighbouring nodes while the robot stands
still (prediction noise), which makes the goal image, and so the policy's plan, jump.

:class:`TopologicalLocalizer` adds three kinds of hysteresis:

* the predicted distances are smoothed per node (exponential moving average, weight ``smoothing`` for the
  newest prediction; a node leaving the window forgets its history);
* a different node becomes the current node only if its smoothed distance beats the current node's by more than
  ``margin`` env steps, for ``patience`` consecutive updates;
* monotone progress: the current node never goes more than ``max_backtrack`` nodes behind the furthest node
  reached so far (default 0: never backwards).

The subgoal is ``node + subgoal_offset`` (clamped to the last node). With ``reach_distance`` set, NoMaD's rule is
used instead: the subgoal is the current node itself until its smoothed distance falls below
``reach_distance``, then (latched until the node changes) the next one.

:class:`TopoNavAgent` puts the localiser in front of any navigation agent with SB3's ``predict`` (an
:class:`~fpg_gym.wrappers.agent.FPGPolicyWrapper` around the NoMaD-style policy, or the regression baseline's
agent): it overwrites ``obs["subgoal_image"]`` with the localiser's pick before passing the observation on, so the
env's privileged oracle subgoal is not used.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["LocalizerConfig", "TopoNavAgent", "TopologicalLocalizer", "as_distance_fn"]

#: ``distance_fn(obs, node_images) -> (J,)`` predicted temporal distances (env steps) to ``J`` node images.
DistanceFn = Callable[[Mapping[str, np.ndarray], np.ndarray], np.ndarray]


@dataclass
class LocalizerConfig:
    """Settings of :class:`TopologicalLocalizer` (distances in env steps).

    Attributes:
        window_back: nodes behind the current node that are scored.
        window_ahead: nodes ahead of the current node that are scored.
        margin: a node must beat the current node's smoothed distance by more than this to take over.
        patience: consecutive updates a take-over must hold.
        smoothing: EMA weight of the newest prediction (1 = no smoothing).
        max_backtrack: how many nodes the current node may fall behind the furthest node reached (0 = monotone).
        subgoal_offset: subgoal = node + subgoal_offset (when ``reach_distance`` is None).
        reach_distance: if set, NoMaD's rule: subgoal = node until its distance < reach_distance, then node + 1.
    """

    window_back: int = 1
    window_ahead: int = 3
    margin: float = 1.0
    patience: int = 2
    smoothing: float = 0.5
    max_backtrack: int = 0
    subgoal_offset: int = 1
    reach_distance: float | None = None

    def __post_init__(self) -> None:
        for name in ("window_back", "window_ahead", "max_backtrack", "subgoal_offset"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if not isinstance(self.patience, int) or self.patience < 1:
            raise ValueError(f"patience must be an integer >= 1, got {self.patience!r}")
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"smoothing must be in (0, 1], got {self.smoothing}")
        if not self.margin >= 0:
            raise ValueError(f"margin must be >= 0, got {self.margin}")


def as_distance_fn(source: Any) -> DistanceFn:
    """A policy with ``predict_distance(obs, images)`` (both ImageNav policies) or a callable -> a distance fn."""
    if hasattr(source, "predict_distance"):
        return source.predict_distance
    if callable(source):
        return source
    raise ValueError(f"distance source must have predict_distance(obs, images) or be callable, "
                     f"got {type(source).__name__}")


def _check_topomap(topomap: Any) -> np.ndarray:
    images = np.asarray(topomap)
    if images.dtype != np.uint8 or images.ndim != 4 or images.shape[-1] != 3 or images.shape[0] < 1:
        raise ValueError(f"topomap must be (M, S, S, 3) uint8 node images with M >= 1, "
                         f"got {images.dtype} {images.shape}")
    return images


class TopologicalLocalizer:
    """Tracks the current node of a topological map from predicted temporal distances (see the module docstring).

    Args:
        topomap: ``(M, S, S, 3)`` uint8 node images (may be None if only :meth:`update_from_distances` is used;
            then give ``num_nodes``).
        distance_fn: a distance source (:func:`as_distance_fn`); needed by :meth:`update`.
        config: :class:`LocalizerConfig`.
        start_node: the node the robot starts at.
        num_nodes: the number of nodes when no ``topomap`` is given.
    """

    def __init__(self, topomap: Any = None, distance_fn: Any = None, config: LocalizerConfig | None = None,
                 start_node: int = 0, num_nodes: int | None = None):
        self.config = config or LocalizerConfig()
        self.distance_fn = as_distance_fn(distance_fn) if distance_fn is not None else None
        self.topomap: np.ndarray | None = None
        self.reset(topomap, start_node, num_nodes)

    # ------------------------------------------------------------------ state
    def reset(self, topomap: Any = None, start_node: int = 0, num_nodes: int | None = None) -> None:
        """Start over at ``start_node`` (optionally with a new topological map)."""
        if topomap is not None:
            self.topomap = _check_topomap(topomap)
        if self.topomap is not None:
            self.num_nodes = int(self.topomap.shape[0])
        elif num_nodes is not None:
            self.num_nodes = int(num_nodes)
        elif not hasattr(self, "num_nodes"):
            raise ValueError("give a topomap or num_nodes")
        if not 0 <= start_node < self.num_nodes:
            raise ValueError(f"start_node must be in [0, {self.num_nodes}), got {start_node}")
        self.node = int(start_node)
        self.furthest = self.node
        self._smoothed = np.full(self.num_nodes, np.nan)
        self._pending: int | None = None
        self._streak = 0
        self._reached = False
        self.last_window = np.zeros(0, dtype=np.int64)
        self.last_distances = np.zeros(0)

    @property
    def window(self) -> np.ndarray:
        """Node indices scored at the next update."""
        cfg = self.config
        lo = max(0, self.node - cfg.window_back, self.furthest - cfg.max_backtrack)
        hi = min(self.num_nodes, self.node + cfg.window_ahead + 1)
        return np.arange(lo, hi)

    @property
    def subgoal(self) -> int:
        """Index of the node the navigation policy should go to."""
        cfg = self.config
        if cfg.reach_distance is not None:
            step = 1 if self._reached else 0
        else:
            step = cfg.subgoal_offset
        return min(self.node + step, self.num_nodes - 1)

    @property
    def at_goal(self) -> bool:
        """True once the current node is the last one."""
        return self.node == self.num_nodes - 1

    def subgoal_image(self) -> np.ndarray:
        if self.topomap is None:
            raise ValueError("this localiser has no topomap")
        return self.topomap[self.subgoal]

    # ------------------------------------------------------------------ updates
    def update(self, obs: Mapping[str, Any]) -> int:
        """Predict distances from ``obs`` to the window's nodes, update the current node; returns the subgoal."""
        if self.distance_fn is None or self.topomap is None:
            raise ValueError("update() needs a topomap and a distance_fn; use update_from_distances() otherwise")
        window = self.window
        distances = np.asarray(self.distance_fn(obs, self.topomap[window]), dtype=np.float64).reshape(-1)
        return self.update_from_distances(window, distances)

    def update_from_distances(self, window: Sequence[int] | np.ndarray, distances: Sequence[float] | np.ndarray
                              ) -> int:
        """Update from predicted distances to the nodes ``window``; returns the subgoal index."""
        cfg = self.config
        window = np.asarray(window, dtype=np.int64).reshape(-1)
        distances = np.asarray(distances, dtype=np.float64).reshape(-1)
        if window.shape != distances.shape or window.size == 0:
            raise ValueError(f"window and distances must be non-empty and of equal length, got {window.shape} "
                             f"and {distances.shape}")
        if window.min() < 0 or window.max() >= self.num_nodes:
            raise ValueError(f"window indices must be in [0, {self.num_nodes}), got {window}")
        if not np.isfinite(distances).all():
            raise ValueError("predicted distances contain NaN or inf")
        self.last_window, self.last_distances = window, distances
        outside = np.ones(self.num_nodes, dtype=bool)
        outside[window] = False
        self._smoothed[outside] = np.nan  # a node leaving the window forgets its history
        old = self._smoothed[window]
        self._smoothed[window] = np.where(np.isnan(old), distances, (1 - cfg.smoothing) * old
                                          + cfg.smoothing * distances)
        allowed = window[window >= self.furthest - cfg.max_backtrack]
        scores = self._smoothed[allowed]
        candidate = int(allowed[int(np.argmin(scores))]) if allowed.size else self.node
        current = self._smoothed[self.node]
        beats = candidate != self.node and (np.isnan(current) or self._smoothed[candidate] + cfg.margin < current)
        if beats and self._pending is not None and np.sign(candidate - self.node) == np.sign(self._pending - self.node):
            self._streak += 1
            self._pending = candidate
        elif beats:
            self._streak, self._pending = 1, candidate
        else:
            self._streak, self._pending = 0, None
        if self._pending is not None and self._streak >= cfg.patience:
            self.node = self._pending
            self.furthest = max(self.furthest, self.node)
            self._streak, self._pending, self._reached = 0, None, False
        if cfg.reach_distance is not None and not self._reached:
            value = self._smoothed[self.node]
            self._reached = bool(np.isfinite(value) and value < cfg.reach_distance)
        return self.subgoal


class TopoNavAgent:
    """SB3-style agent: a :class:`TopologicalLocalizer` per env picks the subgoal image for a navigation agent.

    Args:
        agent: the navigation agent (``predict(obs, state, episode_start, deterministic)``), e.g.
            ``FPGPolicyWrapper(load_policy(...))`` or ``ImageNavRegressionAgent``.
        distance: a distance source (``policy.predict_distance`` or any ``fn(obs, images) -> (J,)``).
        topomap: the ``(M, S, S, 3)`` node images (shared by all envs) or None (then call :meth:`set_topomap`).
        config: :class:`LocalizerConfig`.
        goal_key: the observation key the agent's policy reads its goal from.

    At every call each env's localiser updates from its observation, and ``obs[goal_key]`` is replaced by the
    picked node image. ``episode_start`` (or :meth:`seed_episode` / :meth:`reset_env`) restarts an env's
    localiser at node 0. With the evaluation runner over several routes, call :meth:`set_topomap` for each env
    when its route changes (the runner does not hand the env's topomap to agents).
    """

    def __init__(self, agent: Any, distance: Any, topomap: Any = None, config: LocalizerConfig | None = None,
                 goal_key: str = "subgoal_image"):
        if not callable(getattr(agent, "predict", None)):
            raise ValueError(f"agent must have predict(observation, state, episode_start, deterministic), "
                             f"got {type(agent).__name__}")
        self.agent = agent
        self.distance_fn = as_distance_fn(distance)
        self.config = config or LocalizerConfig()
        self.goal_key = goal_key
        self._shared_topomap = None if topomap is None else _check_topomap(topomap)
        self.localizers: list[TopologicalLocalizer | None] = []
        self._idle: set[int] = set()

    def _make(self, topomap: np.ndarray | None) -> TopologicalLocalizer | None:
        if topomap is None:
            return None
        return TopologicalLocalizer(topomap, self.distance_fn, self.config)

    def set_topomap(self, topomap: Any, index: int | None = None) -> None:
        """Use ``topomap`` for env ``index`` (None: for all envs and any created later); restarts at node 0."""
        images = _check_topomap(topomap)
        if index is None:
            self._shared_topomap = images
            self.localizers = [self._make(images) for _ in self.localizers]
            return
        while len(self.localizers) <= index:
            self.localizers.append(self._make(self._shared_topomap))
        self.localizers[index] = self._make(images)

    def reset(self, n_envs: int | None = None) -> None:
        n = n_envs if n_envs is not None else max(len(self.localizers), 1)
        self.localizers = [self._make(self._shared_topomap) for _ in range(n)]
        self._idle = set()
        if hasattr(self.agent, "reset"):
            self.agent.reset(n_envs) if n_envs is not None else self.agent.reset()

    def reset_env(self, index: int) -> None:
        self._idle.discard(index)
        loc = self.localizers[index] if index < len(self.localizers) else None
        if loc is not None:
            loc.reset()
        if hasattr(self.agent, "reset_env"):
            self.agent.reset_env(index)

    def seed_episode(self, index: int, seed: int) -> None:
        while len(self.localizers) <= index:
            self.localizers.append(self._make(self._shared_topomap))
        self._idle.discard(index)
        if self.localizers[index] is not None:
            self.localizers[index].reset()
        if hasattr(self.agent, "seed_episode"):
            self.agent.seed_episode(index, seed)

    def set_idle(self, index: int) -> None:
        """Env ``index`` has no episode left (the runner says so): its localiser is not updated."""
        self._idle.add(index)
        if hasattr(self.agent, "set_idle"):
            self.agent.set_idle(index)

    @property
    def nodes(self) -> list[int | None]:
        """Current node per env (None where no topomap is set)."""
        return [None if loc is None else loc.node for loc in self.localizers]

    def act(self, obs: Mapping[str, Any], info: Mapping[str, Any] | None = None) -> np.ndarray:
        return self.predict(obs)[0]

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        if not isinstance(observation, Mapping) or "image" not in observation:
            raise ValueError("observation must be an ImageNav dict observation with 'image' and 'context'")
        image = np.asarray(observation["image"])
        single = image.ndim == 3
        n = 1 if single else image.shape[0]
        while len(self.localizers) < n:
            self.localizers.append(self._make(self._shared_topomap))
        if episode_start is not None:
            for i in np.flatnonzero(np.asarray(episode_start, dtype=bool).reshape(-1)):
                if self.localizers[int(i)] is not None:
                    self.localizers[int(i)].reset()
        obs = {k: np.asarray(v) for k, v in observation.items()}
        goals = []
        for i in range(n):
            loc = self.localizers[i]
            if i in self._idle:  # keep whatever goal the observation has; the inner agent ignores this env
                goals.append(np.asarray(obs[self.goal_key] if single else obs[self.goal_key][i])
                             if self.goal_key in obs else np.zeros_like(obs["image"] if single else obs["image"][i]))
                continue
            if loc is None:
                raise ValueError(f"no topomap for env {i}: pass topomap= or call set_topomap(topomap, index)")
            item = obs if single else {k: v[i] for k, v in obs.items()}
            loc.update(item)
            goals.append(loc.subgoal_image())
        obs[self.goal_key] = goals[0] if single else np.stack(goals)
        return self.agent.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
