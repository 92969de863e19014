"""``fpg-gym train-sb3 maze2d``: train a Stable-Baselines3 agent and compare it with the diffusion agents."""

from __future__ import annotations

import argparse
from pathlib import Path

from fpg_gym.cli.args import non_negative_int, output_dir, output_file, positive_int
from fpg_gym.cli.output import plot_path, save_json

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    from fpg_gym.baselines.sb3 import ALGOS, OBSERVATIONS, REWARD_TYPES, SB3Settings

    sb3 = sub.add_parser("train-sb3", help="train an SB3 agent and compare it with the diffusion agents in one table")
    sb3.add_argument("env", choices=["maze2d"])
    sb3.add_argument("--algo", choices=list(ALGOS), default=SB3Settings.algo)
    sb3.add_argument("--timesteps", type=positive_int, default=SB3Settings.timesteps)
    sb3.add_argument("--observation", choices=list(OBSERVATIONS), default=SB3Settings.observation,
                     help="local: goal, position and the cells around the agent (learns in minutes); "
                          "full: the env's Dict with the whole map (needed by sac-her; slow)")
    sb3.add_argument("--patch-size", type=positive_int, default=SB3Settings.patch_size,
                     help="cells per side of the local view (odd)")
    sb3.add_argument("--reward-type", choices=list(REWARD_TYPES), default=SB3Settings.reward_type,
                     help="training reward: dense = -distance to the goal, sparse = 0 at the goal else -1")
    sb3.add_argument("--train-envs", type=positive_int, default=SB3Settings.train_envs,
                     help="vectorised training envs (PPO)")
    sb3.add_argument("--out", type=output_dir, default="fpg-gym-sb3", help="folder for the model, table JSON and plot")
    sb3.add_argument("--json", type=output_file, default=None,
                     help="also write the table here, its bar chart <json stem>_bars.png next to it")
    sb3.add_argument("--episodes", type=positive_int, default=SB3Settings.eval_episodes,
                     help="evaluation episodes (maps)")
    sb3.add_argument("--eval-seed-start", type=non_negative_int, default=SB3Settings.eval_seed_start,
                     help="first held-out map seed of the evaluation (default: the test range's start)")
    sb3.add_argument("--num-envs", type=positive_int, default=SB3Settings.num_envs)
    sb3.add_argument("--diffusion-methods", nargs="*", default=list(SB3Settings.diffusion_methods),
                     help="Maze2D table rows of the shipped planner to include (none for no diffusion rows)")
    sb3.add_argument("--checkpoint", default=SB3Settings.checkpoint)
    sb3.add_argument("--video", type=output_dir, default=None, help="folder for a GIF of the first episode per agent")
    sb3.add_argument("--seed", type=non_negative_int, default=0)
    sb3.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fpg_gym.baselines.sb3 import (
        SB3Settings,
        format_agents_table,
        load_sb3_model,
        plot_sb3_bars,
        run_sb3_comparison,
        train_sb3,
    )

    settings = SB3Settings(algo=args.algo, timesteps=args.timesteps, observation=args.observation,
                           patch_size=args.patch_size, reward_type=args.reward_type, train_envs=args.train_envs,
                           seed=args.seed, eval_episodes=args.episodes, eval_seed_start=args.eval_seed_start,
                           num_envs=args.num_envs,
                           diffusion_methods=tuple(args.diffusion_methods), checkpoint=args.checkpoint)
    record = train_sb3(settings, args.out, progress=True)
    table = run_sb3_comparison(settings, args.out, model=load_sb3_model(settings, record["model"]), progress=True,
                               video_dir=args.video)
    table["training"] = record
    save_json(table, str(Path(args.out) / "sb3_comparison.json"))
    bars = plot_path(args.json, "bars")
    if bars is not None:
        table["figure"] = str(plot_sb3_bars(table, bars))
        save_json(table, args.json)
    print(format_agents_table(table))
    return 0
