"""Stable-Baselines3 baselines on our envs, evaluated in the same loop as the diffusion agents.

``fpg-gym train-sb3 maze2d`` trains an SB3 agent on ``fpg/Maze2D-v0``, saves it, and evaluates
it with :func:`fpg_gym.evaluate` beside a random agent, the A* expert and the shipped diffusion
planner (baseline and FPG rows), on the same held-out map seeds: one table, one command.

Two observation settings:

* ``observation="local"`` (default, with ``algo="ppo"`` and the dense reward ``-distance``): the agent
  sees the goal relative to itself, its position and the ``9 x 9`` occupancy cells around it
  (:mod:`fpg_gym.tasks.maze2d.local_view`); PPO over 8 vectorised envs. This learns in minutes
  on a laptop CPU.
* ``observation="full"``: the env's ``Dict`` observation as it is (the whole map flattened, with
  ``MultiInputPolicy``); ``algo="sac-her"`` uses Hindsight Experience Replay on the env's GoalEnv
  interface ``observation`` / ``achieved_goal`` / ``desired_goal`` + ``compute_reward``. This is
  slow on a CPU (SAC runs a few steps per second with the 4,096-input map).

Requires the ``[sb3]`` extra (``pip install "fpg-gym[sb3]"``).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym

from fpg_gym.core.jsonio import write_json_file
from fpg_gym.tasks.maze2d.settings import EVAL_SEED_START

__all__ = ["SB3Settings", "make_sb3_model", "plot_sb3_bars", "train_sb3", "run_sb3_comparison"]

logger = logging.getLogger(__name__)

ALGOS = ("sac-her", "ppo", "sac")
OBSERVATIONS = ("local", "full")
REWARD_TYPES = ("dense", "sparse")


@dataclass
class SB3Settings:
    """Settings of ``train-sb3 maze2d``."""

    algo: str = "ppo"
    timesteps: int = 500_000
    observation: str = "local"  # "local": goal, position and a patch of cells around the agent; "full": the env's Dict
    patch_size: int = 9  # cells per side of the local view
    reward_type: str = "dense"  # training reward (the env's reward_type); evaluation counts success, not reward
    train_envs: int = 8  # vectorised training envs (PPO)
    torch_threads: int = 1  # torch threads while training (restored afterwards)
    net_arch: tuple[int, ...] = (128, 128)  # the flattened 64 x 64 map makes wider nets slow on 2 cores
    seed: int = 0
    max_episode_steps: int = 100  # training episodes; evaluation uses the table's protocol
    eval_episodes: int = 30
    eval_seed_start: int = EVAL_SEED_START
    eval_max_episode_steps: int = 256
    num_envs: int = 10
    diffusion_methods: tuple[str, ...] = ("none", "fpg-ops+tg")
    checkpoint: str = "builtin:maze2d"

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; expected one of {list(ALGOS)}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"unknown observation {self.observation!r}; expected one of {list(OBSERVATIONS)}")
        if self.reward_type not in REWARD_TYPES:
            raise ValueError(f"unknown reward_type {self.reward_type!r}; expected one of {list(REWARD_TYPES)}")
        if self.algo == "sac-her" and self.observation != "full":
            raise ValueError("algo 'sac-her' relabels the env's goals and needs observation='full' (the GoalEnv Dict)")
        for name in ("timesteps", "eval_episodes", "train_envs", "patch_size", "torch_threads"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if self.patch_size % 2 == 0:
            raise ValueError(f"patch_size must be odd (the agent's cell is the centre), got {self.patch_size}")


def _require_sb3():
    try:
        import stable_baselines3
    except ImportError as err:  # pragma: no cover - depends on the install
        raise ValueError('Stable-Baselines3 is not installed: pip install "fpg-gym[sb3]"') from err
    return stable_baselines3


def make_training_env(settings: SB3Settings):
    """The training env: ``fpg/Maze2D-v0`` with the settings' reward (in the local view, vectorised for PPO)."""
    import fpg_gym  # noqa: F401  (registers the envs)
    from fpg_gym.tasks.maze2d.local_view import LocalViewObservation

    def make() -> gym.Env:
        env = gym.make("fpg/Maze2D-v0", max_episode_steps=settings.max_episode_steps,
                       reward_type=settings.reward_type)
        return LocalViewObservation(env, settings.patch_size) if settings.observation == "local" else env

    if settings.algo != "ppo" or settings.train_envs == 1:
        return make()
    from stable_baselines3.common.env_util import make_vec_env

    return make_vec_env(make, n_envs=settings.train_envs, seed=settings.seed)


def make_sb3_model(settings: SB3Settings, env: gym.Env):
    """An untrained SB3 model for ``env`` (``MlpPolicy`` on the local view, ``MultiInputPolicy`` on the Dict;
    HER for ``sac-her``)."""
    sb3 = _require_sb3()
    policy = "MlpPolicy" if settings.observation == "local" else "MultiInputPolicy"
    if settings.algo == "ppo" and settings.observation == "local":
        return sb3.PPO(policy, env, seed=settings.seed, n_steps=256, batch_size=256, ent_coef=0.0, verbose=0,
                       device="cpu", policy_kwargs={"net_arch": list(settings.net_arch)})
    if settings.algo == "ppo":
        return sb3.PPO("MultiInputPolicy", env, seed=settings.seed, n_steps=512, batch_size=128, verbose=0,
                       policy_kwargs={"net_arch": list(settings.net_arch)})
    kwargs: dict[str, Any] = {}
    if settings.algo == "sac-her":
        from stable_baselines3 import HerReplayBuffer

        kwargs = {"replay_buffer_class": HerReplayBuffer,
                  "replay_buffer_kwargs": {"n_sampled_goal": 4, "goal_selection_strategy": "future"}}
    learning_starts = min(1000, max(100, settings.timesteps // 4))
    return sb3.SAC(policy, env, seed=settings.seed, learning_starts=learning_starts, batch_size=256,
                   buffer_size=max(settings.timesteps, 10_000), verbose=0,
                   policy_kwargs={"net_arch": list(settings.net_arch)}, **kwargs)


def _TqdmCallback(total: int, enabled: bool):  # noqa: N802  (a class factory: SB3 is imported lazily)
    """A tqdm progress bar over training timesteps (SB3's own needs ``rich``)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from tqdm.auto import tqdm

    class TqdmCallback(BaseCallback):
        def _on_training_start(self) -> None:
            self.bar = tqdm(total=total, desc="train-sb3", unit="step", disable=not enabled)

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return TqdmCallback()


def train_sb3(settings: SB3Settings, out_dir: str | Path, progress: bool = True) -> dict[str, Any]:
    """Train and save ``<out_dir>/sb3_<algo>.zip``; returns the training record."""
    _require_sb3()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = make_training_env(settings)
    model = make_sb3_model(settings, env)
    import torch

    load_before = os.getloadavg()[0]
    threads = torch.get_num_threads()
    # the small MLPs train fastest on one thread (intra-op threads of a 128 x 128 net only contend); restored after
    torch.set_num_threads(settings.torch_threads)
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=settings.timesteps, callback=_TqdmCallback(settings.timesteps, progress))
    finally:
        torch.set_num_threads(threads)
    elapsed = time.perf_counter() - start
    path = out_dir / f"sb3_{settings.algo}.zip"
    model.save(path)
    env.close()
    return {"algo": settings.algo, "timesteps": settings.timesteps, "train_time_s": elapsed, "model": str(path),
            "settings": asdict(settings),
            # how busy the machine was: 1-minute load average before and after training, and its CPU count
            "machine": {"cpus": os.cpu_count(), "load_average_1min": [load_before, os.getloadavg()[0]]}}


def load_sb3_model(settings: SB3Settings, path: str | Path):
    """Load a saved model.

    SB3's zip format unpickles parts of the file (SB3's own loader, not ours): load only
    models you trained yourself. HER needs the env to rebuild its buffer, so one is made.
    """
    sb3 = _require_sb3()
    cls = sb3.PPO if settings.algo == "ppo" else sb3.SAC
    if settings.algo == "sac-her":
        model = cls.load(str(path), env=make_training_env(settings))
    else:
        model = cls.load(str(path), device="cpu")
    return LocalViewAgent(model, settings.patch_size) if settings.observation == "local" else model


class LocalViewAgent:
    """An SB3 model trained on the local view, fed the env's ``Dict`` observations (what the evaluation loop
    passes): each observation is mapped through :func:`~fpg_gym.tasks.maze2d.local_view.local_view` first."""

    def __init__(self, model: Any, patch_size: int) -> None:
        self.model = model
        self.patch_size = patch_size

    def predict(self, observation: dict[str, Any], state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[Any, Any]:
        from fpg_gym.tasks.maze2d.local_view import local_view

        return self.model.predict(local_view(observation, self.patch_size), state=state,
                                  episode_start=episode_start, deterministic=deterministic)


def run_sb3_comparison(settings: SB3Settings, out_dir: str | Path, model=None, progress: bool = True,
                       video_dir: str | Path | None = None) -> dict[str, Any]:
    """Evaluate the SB3 model, a random agent, the A* expert and the diffusion rows in one table.

    Writes ``<out_dir>/sb3_comparison.json`` and its bar chart ``sb3_comparison_bars.png``. Intervals
    (``ci_method`` per row): Wilson for the rates, Student-t clipped to ``>= 0`` for the mean path length.
    """
    from fpg_gym.core.stats import t_interval
    from fpg_gym.evaluation.agents import RandomAgent
    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.maze2d.expert import Maze2DExpertAgent
    from fpg_gym.tasks.maze2d.protocol import MAZE2D_CI_METHOD, EvalSettings, maze2d_agent

    out_dir = Path(out_dir)
    seeds = list(range(settings.eval_seed_start, settings.eval_seed_start + settings.eval_episodes))
    env_kwargs = {"max_episode_steps": settings.eval_max_episode_steps}
    probe = gym.make("fpg/Maze2D-v0", **env_kwargs)
    agents: dict[str, Any] = {f"sb3-{settings.algo}": model, "random": RandomAgent.from_env(probe, seed=0),
                              "expert": Maze2DExpertAgent.from_env(probe)}
    probe.close()
    policy = None
    if settings.diffusion_methods:
        policy = load_policy(settings.checkpoint)
        # the diffusion rows use the Maze2D table's settings; the env keeps this table's episode cap
        eval_settings = EvalSettings(checkpoint=settings.checkpoint)
        for method in settings.diffusion_methods:
            agents[f"diffusion:{method}"] = maze2d_agent(eval_settings, method, policy)
        env_kwargs["horizon"] = policy.horizon
    rows: dict[str, Any] = {}
    results = {}
    for name, agent in agents.items():
        if agent is None:
            continue
        result = evaluate(agent, "fpg/Maze2D-v0", seeds=seeds, num_envs=settings.num_envs, env_kwargs=env_kwargs,
                          progress=progress, agent_name=name, video_dir=video_dir)
        results[name] = result
        m = result.metrics
        rows[name] = {
            "success_rate": m["success"]["mean"], "success_rate_ci": m["success"]["ci"],
            "collision_rate": m["collision"]["mean"], "collision_rate_ci": m["collision"]["ci"],
            "path_length": m["path_length"]["mean"],
            "path_length_ci": t_interval([e.metrics["path_length"] for e in result.episodes], lower=0.0),
            "mean_episode_steps": m["length"]["mean"], "n": m["success"]["n"], "wall_time_s": result.wall_time_s,
            "ci_method": dict(MAZE2D_CI_METHOD),
        }
    # the checkpoint is named only when the diffusion rows loaded it (null: not used)
    table = {"env_id": "fpg/Maze2D-v0", "checkpoint": settings.checkpoint if settings.diffusion_methods else None,
             "checkpoint_sha256": checkpoint_sha256(settings.checkpoint) if settings.diffusion_methods else None,
             "n_episodes": len(seeds), "seeds": [seeds[0], seeds[-1]],
             "env_kwargs": env_kwargs, "agents": rows}
    json_path = out_dir / "sb3_comparison.json"
    table["figure"] = str(plot_sb3_bars(table, json_path.with_name(json_path.stem + "_bars.png")))
    write_json_file(table, json_path)
    return table


def plot_sb3_bars(table: dict[str, Any], path: str | Path) -> Path:
    """Bar chart of a ``train-sb3 maze2d`` table: success rate, collision rate and path length (normalised map
    units, map width = 2) per agent, with 95 % intervals."""
    from fpg_gym.evaluation.plots import plot_table_bars
    from fpg_gym.tasks.maze2d.protocol import maze2d_bar_metrics

    metrics = {m.key: m for m in maze2d_bar_metrics()}
    return plot_table_bars(table["agents"], [metrics[k] for k in ("success_rate", "collision_rate", "path_length")],
                           path, title=f"{table['env_id']}, {table['n_episodes']} held-out maps", xlabel="agent")


def format_agents_table(table: dict[str, Any]) -> str:
    lines = [f"Maze2D ({table['n_episodes']} held-out maps, seeds {table['seeds'][0]}..{table['seeds'][1]})",
             f"{'agent':<22} {'success':>8} {'95% CI':>15} {'collision':>9} {'path':>6}"]
    for name, r in table["agents"].items():
        lo, hi = r["success_rate_ci"]
        lines.append(f"{name:<22} {r['success_rate']:>8.3f} [{lo:5.3f}, {hi:5.3f}] {r['collision_rate']:>9.3f} "
                     f"{r['path_length']:>6.2f}")
    return "\n".join(lines)
