"""``FPGPolicyWrapper``: any diffusion policy as a receding-horizon agent with FPG.

The wrapper keeps, per env, the last ``n_obs_steps`` observations (padded with the
first one at episode start, as Diffusion Policy does) and a queue of planned
actions. When the queue is empty it replans: encode the history, draw K guided
candidates (:class:`~fpg_gym.wrappers.sampler.GuidedSampler`), blend them
(:mod:`~fpg_gym.wrappers.blending`), convert the chunk to env actions and queue
``n_action_steps`` of them starting at ``policy.action_start``.

``predict(obs, state, episode_start, deterministic)`` has Stable-Baselines3's
signature, so SB3's ``evaluate_policy`` and fpg-gym's own evaluation loop accept it.
``deterministic`` is accepted for compatibility; sampling is governed by
``FPGConfig.seed``.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from fpg_gym.policies.adapter import DiffusionPolicyAdapter, Inpainting
from fpg_gym.wrappers.blending import blend
from fpg_gym.wrappers.guidance import GuidanceContext, GuidanceLoss
from fpg_gym.wrappers.sampler import FPGConfig, GuidedSampler

ObsAdapter = Callable[[Any], Mapping[str, np.ndarray]]


@dataclass
class Decision:
    """Diagnostics of one replanning decision for one env."""

    env_index: int
    candidates: np.ndarray  # (K, H, A) candidate chunks in env units
    chunk: np.ndarray  # (H, A) executed (blended) chunk in env units
    tfds: np.ndarray  # (K,)
    weights: np.ndarray  # (K,)
    labels: np.ndarray  # (K,)
    chosen: int
    fisher_drift: np.ndarray | None
    timings: dict[str, float] = field(default_factory=dict)
    sampler: dict[str, Any] = field(default_factory=dict)


class FPGPolicyWrapper:
    """Receding-horizon FPG agent around a :class:`DiffusionPolicyAdapter`.

    Args:
        policy: the diffusion policy adapter (e.g. from ``load_policy``).
        guidance: guidance loss(es) or None.
        config: :class:`FPGConfig`, a dict of its fields, or None (paper defaults).
        obs_adapter: maps a raw env observation (batched, leading dim n_envs) to a dict of
            arrays keyed like ``policy.obs_keys``. Default: dict observations are used
            as they are; a bare array is accepted only by a policy with a single observation
            key (it becomes that key's value); a policy with several keys refuses it.
        n_action_steps: override the policy's number of executed actions per plan.
        plan_batch_size: the most envs planned in one sampler call (None: all that need a
            plan, the fastest). CPU kernels choose their blocking by batch shape and row
            position, so a batched env's float round-off depends on its companions; with
            ``plan_batch_size=1`` and :meth:`seed_episode`, an env's actions are bitwise
            independent of how many envs run beside it (measured in docs/evaluation.md).
    """

    def __init__(self, policy: DiffusionPolicyAdapter,
                 guidance: GuidanceLoss | Sequence[GuidanceLoss] | None = None,
                 config: FPGConfig | Mapping[str, Any] | None = None, obs_adapter: ObsAdapter | None = None,
                 n_action_steps: int | None = None, plan_batch_size: int | None = None):
        if not isinstance(policy, DiffusionPolicyAdapter):
            raise ValueError(f"policy must be a DiffusionPolicyAdapter, got {type(policy).__name__}")
        self.policy = policy
        self.config = FPGConfig.from_value(config)
        self.sampler = GuidedSampler(policy, self.config, guidance)
        self.obs_adapter = obs_adapter
        self.n_action_steps = n_action_steps or policy.n_action_steps
        if not 1 <= self.n_action_steps <= policy.horizon - policy.action_start:
            raise ValueError(
                f"n_action_steps must be in [1, {policy.horizon - policy.action_start}], got {self.n_action_steps}"
            )
        if plan_batch_size is not None and (not isinstance(plan_batch_size, int) or plan_batch_size < 1):
            raise ValueError(f"plan_batch_size must be None or a positive int, got {plan_batch_size!r}")
        self.plan_batch_size = plan_batch_size
        self._rng = np.random.default_rng(self.config.seed)
        self._histories: list[deque] = []
        self._queues: list[deque] = []
        self._env_generators: list[torch.Generator | None] = []
        self._env_rngs: list[np.random.Generator | None] = []
        self._env_seeds: list[int | None] = []
        self._idle: set[int] = set()
        self._last_action: np.ndarray | None = None
        self.last_decisions: list[Decision] = []
        self.decisions_made = 0

    # ------------------------------------------------------------------ state
    def reset(self, n_envs: int | None = None) -> None:
        """Forget observation histories and planned actions (all envs)."""
        n = n_envs if n_envs is not None else max(len(self._histories), 1)
        self._histories = [deque(maxlen=self.policy.n_obs_steps) for _ in range(n)]
        self._queues = [deque() for _ in range(n)]
        self._env_generators = [None] * n
        self._env_rngs = [None] * n
        self._env_seeds = [None] * n
        self._idle = set()
        self.last_decisions = []

    def reset_env(self, index: int) -> None:
        """Forget env ``index``'s observation history and planned actions (a new episode)."""
        self._histories[index].clear()
        self._queues[index].clear()

    def set_idle(self, index: int) -> None:
        """Stop planning for env ``index`` until its next :meth:`seed_episode`.

        The evaluation runner calls this for sub-envs that have no episode left to run; their
        actions are then zeros (ignored by the runner), and no sampler work is spent on them.
        """
        if not 0 <= index < len(self._histories):
            raise ValueError(f"env index {index} out of range: the agent tracks {len(self._histories)} envs")
        self.reset_env(index)
        self._idle.add(index)

    def seed_episode(self, index: int, seed: int) -> None:
        """Start a new episode in env ``index`` with its own random streams.

        Once every env in a planning batch is seeded, that env's candidates, sampler noise,
        Hutchinson probes and random blending picks come from ``seed`` alone, so an episode's
        actions do not depend on which other envs are planned in the same batch. The
        evaluation runner calls this at every episode start, which is what makes its results
        independent of ``num_envs``.
        """
        if index >= len(self._histories):
            raise ValueError(f"env index {index} out of range: the agent tracks {len(self._histories)} envs "
                             f"(call reset(n_envs) first)")
        self.reset_env(index)
        self._idle.discard(index)
        self._env_seeds[index] = int(seed)
        self._restart_streams(index)

    def _restart_streams(self, index: int) -> None:
        """Env ``index``'s noise generator and numpy stream, (re)started from its episode seed."""
        seed = self._env_seeds[index]
        self._env_generators[index] = torch.Generator().manual_seed(seed)
        self._env_rngs[index] = np.random.default_rng(seed)

    # ------------------------------------------------------------------ input handling
    def _to_feature_dict(self, obs: Any) -> dict[str, np.ndarray]:
        if self.obs_adapter is not None:
            feats = dict(self.obs_adapter(obs))
        elif isinstance(obs, Mapping):
            feats = {k: np.asarray(obs[k]) for k in self.policy.obs_keys if k in obs}
        elif len(self.policy.obs_keys) == 1:
            feats = {self.policy.obs_keys[0]: np.asarray(obs)}
        else:
            keys = self.policy.obs_keys
            shapes = {k: tuple(v) for k, v in self.policy.obs_shapes.items()} if _declares_shapes(self.policy) else {}
            expected = ", ".join(f"{k!r}: {shapes[k]}" if k in shapes else repr(k) for k in keys)
            raise ValueError(
                f"got a bare {type(obs).__name__} observation, but this policy needs a dict with the keys "
                f"{{{expected}}}; pass a dict (as the fpg/* envs return) or give the wrapper an obs_adapter"
            )
        missing = [k for k in self.policy.obs_keys if k not in feats]
        if missing:
            got = list(obs.keys()) if isinstance(obs, Mapping) else type(obs).__name__
            raise ValueError(f"observation lacks keys {missing} the policy needs; got {got}")
        return feats

    def _split_batch(self, obs: Any) -> tuple[list[dict[str, np.ndarray]], bool]:
        feats = self._to_feature_dict(obs)
        shapes = self.policy.obs_shapes
        key0 = self.policy.obs_keys[0]
        single_ndim = len(shapes[key0])
        ndim = feats[key0].ndim
        if ndim == single_ndim:
            batched = False
            feats = {k: v[None] for k, v in feats.items()}
        elif ndim == single_ndim + 1:
            batched = True
        else:
            raise ValueError(
                f"observation {key0!r} must have shape {shapes[key0]} or (n_envs, *{shapes[key0]}), "
                f"got {feats[key0].shape}"
            )
        n = feats[key0].shape[0]
        per_env = []
        for b in range(n):
            item = {}
            for k in self.policy.obs_keys:
                value = feats[k][b]
                if tuple(value.shape) != tuple(shapes[k]):
                    raise ValueError(f"observation {k!r} must have shape {shapes[k]}, got {value.shape}")
                if np.issubdtype(value.dtype, np.floating) and not np.isfinite(value).all():
                    raise ValueError(f"observation {k!r} contains NaN or inf")
                item[k] = value
            per_env.append(item)
        return per_env, batched

    # ------------------------------------------------------------------ acting
    def act(self, obs: Any, info: Mapping[str, Any] | None = None) -> np.ndarray:
        """One env action for a single (unbatched) observation; replans when needed."""
        if not self._histories:
            self.reset(1)
        return self._step([obs], info=[info] if info is not None else None, raw_batched=False)

    def predict(self, observation: Any, state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        """Stable-Baselines3-style ``predict``: ``(actions, state)``; batched obs supported."""
        actions = self._step(observation, info=None, raw_batched=True, episode_start=episode_start)
        return actions, state

    def _step(self, obs: Any, info: Sequence[Mapping] | None, raw_batched: bool,
              episode_start: np.ndarray | None = None) -> np.ndarray:
        if raw_batched:
            per_env, batched = self._split_batch(obs)
            raw_obs = obs
        else:
            per_env, _ = self._split_batch(obs[0])
            batched = False
            raw_obs = obs[0]
        n = len(per_env)
        if len(self._histories) != n:
            self.reset(n)
        if episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.shape != (n,):
                raise ValueError(f"episode_start must have {n} entries, got {starts.shape}")
            for i in np.flatnonzero(starts):
                self.reset_env(int(i))
        for i, item in enumerate(per_env):
            hist = self._histories[i]
            if not hist:
                for _ in range(self.policy.n_obs_steps):
                    hist.append(item)
            else:
                hist.append(item)
        need = [i for i in range(n) if not self._queues[i] and i not in self._idle]
        if need:
            raw_batch = raw_obs if batched else _add_batch_dim(raw_obs)
            self.last_decisions = []
            size = self.plan_batch_size or len(need)
            for first in range(0, len(need), size):
                self._plan(need[first : first + size], raw_batch, info)
        if need:
            self._last_action = self._queues[need[0]][0]
        idle_action = np.zeros_like(self._last_action) if self._last_action is not None else None
        if idle_action is None and any(i in self._idle for i in range(n)):
            idle_action = np.zeros(self.policy.action_dim, dtype=np.float32)
        actions = np.stack([idle_action if i in self._idle and not self._queues[i] else self._queues[i].popleft()
                            for i in range(n)])
        return actions if batched else actions[0]

    def _plan(self, env_indices: list[int], raw_obs: Any, info: Sequence[Mapping] | None) -> None:
        t0 = time.perf_counter()
        policy = self.policy
        history = {
            k: torch.as_tensor(
                np.stack([np.stack([h[k] for h in self._histories[i]]) for i in env_indices])
            )
            for k in policy.obs_keys
        }
        with torch.no_grad():
            cond = policy.encode(history)
        inpainting: Inpainting | None = policy.inpainting(history)
        context = GuidanceContext(
            batch_index=torch.zeros(0, dtype=torch.long),
            obs=_select(raw_obs, env_indices),
            info=[info[i] for i in env_indices] if info is not None else None,
        )
        if self.config.noise_per == "episode":
            unseeded = [i for i in env_indices if self._env_seeds[i] is None]
            if unseeded:
                raise ValueError(f"noise_per='episode' needs an episode seed for every env; envs {unseeded} have "
                                 f"none (call seed_episode(index, seed) at each episode start)")
            for i in env_indices:
                self._restart_streams(i)
        generators = [self._env_generators[i] for i in env_indices]
        per_env_streams = all(g is not None for g in generators)
        result = self.sampler.sample(cond, inpainting=inpainting, context=context,
                                     generator=generators if per_env_streams else None)
        t1 = time.perf_counter()
        cfg = self.config
        normalized = result.actions.detach()
        with torch.no_grad():
            env_units = policy.unnormalize_action(normalized).double()
        blended_chunks = []
        blend_info = []
        for b, i in enumerate(env_indices):
            rng = self._env_rngs[i] if per_env_streams else self._rng
            res = blend(normalized[b].double().numpy(), result.tfds[b].numpy(), cfg.blending,
                        cfg.blend_temperature, cfg.dbscan_eps, cfg.dbscan_min_samples, rng)
            blended_chunks.append(res.chunk)
            blend_info.append(res)
        blended = torch.as_tensor(np.stack(blended_chunks), dtype=normalized.dtype)
        with torch.no_grad():
            chunk_env = policy.unnormalize_action(blended)
            env_actions = policy.to_env_actions(chunk_env, history)
        env_actions = env_actions.detach().cpu().numpy()
        if not np.isfinite(env_actions).all():
            raise RuntimeError("the policy produced NaN or inf actions")
        t2 = time.perf_counter()
        start = policy.action_start
        for b, i in enumerate(env_indices):
            planned = env_actions[b, start : start + self.n_action_steps]
            self._queues[i].extend(list(planned))
            drift = result.diagnostics.get("fisher_drift")
            self.last_decisions.append(
                Decision(
                    env_index=i,
                    candidates=env_units[b].numpy(),
                    chunk=chunk_env[b].double().numpy(),
                    tfds=result.tfds[b].numpy(),
                    weights=blend_info[b].weights,
                    labels=blend_info[b].labels,
                    chosen=blend_info[b].chosen,
                    fisher_drift=None if drift is None else drift[b].numpy(),
                    timings={"denoise_ms": result.diagnostics["denoise_ms"],
                             "sample_ms": (t1 - t0) * 1000, "total_ms": (t2 - t0) * 1000},
                    sampler={k: v for k, v in result.diagnostics.items() if not isinstance(v, torch.Tensor)},
                )
            )
        self.decisions_made += 1


def _declares_shapes(policy: DiffusionPolicyAdapter) -> bool:
    try:
        return policy.obs_shapes is not None
    except NotImplementedError:
        return False


def _add_batch_dim(obs: Any) -> Any:
    if isinstance(obs, Mapping):
        return {k: np.asarray(v)[None] for k, v in obs.items()}
    return np.asarray(obs)[None]


def _select(obs: Any, indices: list[int]) -> Any:
    if isinstance(obs, Mapping):
        return {k: np.asarray(v)[indices] for k, v in obs.items()}
    return np.asarray(obs)[indices]
