"""The ``fpg-gym`` command line: ``demo``, ``bench``, ``collect``, ``train``, ``eval``, ``train-sb3``."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path


def _write_json(obj: object, path: str | None) -> None:
    text = json.dumps(obj, indent=2)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    print(text)


def cmd_bench(args: argparse.Namespace) -> int:
    if args.what == "latency" and args.policy is not None:
        from fpg_gym.bench.latency_imagenav import bench_imagenav_latency

        result = bench_imagenav_latency(args.policy, repeats=args.repeats, step_counts=(4,) if args.quick else (10, 4),
                                        progress=not args.no_progress)
    elif args.what == "latency":
        from fpg_gym.bench.latency import bench_latency

        result = bench_latency(repeats=args.repeats, quick=args.quick, progress=not args.no_progress)
    elif args.what == "eval":
        from fpg_gym.bench.eval import bench_eval

        result = bench_eval(episodes=args.episodes, rounds=args.rounds, max_episode_steps=args.max_episode_steps)
    elif args.env == "imagenav":
        from fpg_gym.tasks.imagenav.render import bench_render

        result = {"env": "fpg/ImageNav-v0", "render": [bench_render(frames=min(args.steps, 2000), scene_id=scene)
                                                       for scene in ("indoor-0", "open-0")]}
    elif args.env == "pusht":
        from fpg_gym.bench.env_pusht import bench_pusht

        result = {"env": "fpg/PushT-v0", "steps_per_second": bench_pusht(steps=args.steps)}
    else:
        from fpg_gym.bench.env import bench_env

        result = bench_env(steps=args.steps)
    _write_json(result, args.json)
    return 0


def cmd_collect(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.maze2d.data import TRAIN_SEED_START, collect_maze2d

    if args.env == "imagenav":
        from fpg_gym.cli.imagenav import cmd_collect as collect_imagenav

        return collect_imagenav(args)
    if args.max_steps is None:
        args.max_steps = 300
    if args.env == "pusht":
        from fpg_gym.tasks.pusht.data import collect_pusht

        seed_start = TRAIN_SEED_START if args.seed_start is None else args.seed_start
        summary = collect_pusht(args.episodes, args.out, seed_start,
                                images=args.images, keep_failures=args.keep_failures, max_steps=args.max_steps,
                                reset_distribution=args.reset_distribution, progress=True)
        _write_json(summary, None)
        return 0

    seed_start = TRAIN_SEED_START if args.seed_start is None else args.seed_start
    path = collect_maze2d(args.out, episodes=args.episodes, seed_start=seed_start, horizon=args.horizon,
                          map_style=args.map_style, progress=True)
    print(f"wrote {args.episodes} episodes to {path}")
    return 0


#: per-env training defaults (the shipped checkpoints' runs; docs/policies.md, docs/envs/pusht_data.md)
TRAIN_DEFAULTS = {
    "maze2d": {"steps": 8000, "batch_size": 64, "lr": 1e-3, "warmup_steps": 200},
    "pusht": {"steps": 7000, "batch_size": 256, "lr": 1e-3, "warmup_steps": 300, "save_every": 500},
}


def cmd_train(args: argparse.Namespace) -> int:
    from fpg_gym.policies.training import TrainConfig
    from fpg_gym.tasks.maze2d.train import train_maze2d

    if args.env == "imagenav":
        from fpg_gym.cli.imagenav import cmd_train as train_imagenav

        return train_imagenav(args)
    given = {k: getattr(args, k) for k in ("steps", "batch_size", "lr", "warmup_steps") if getattr(args, k) is not None}
    cfg = TrainConfig(**{**TRAIN_DEFAULTS[args.env], **given, "seed": args.seed})
    if args.env == "pusht":
        from fpg_gym.tasks.pusht.train import train_pusht

        summary = train_pusht(args.data, args.out, cfg, resume=args.resume, progress=True)
    else:
        summary = train_maze2d(args.data, args.out, cfg, resume=args.resume, progress=True)
    _write_json(summary, None)
    return 0


def _plot_path(json_path: str | None, out_dir: str | None, name: str) -> Path | None:
    if json_path:
        p = Path(json_path)
        return p.with_name(p.stem + f"_{name}.png")
    return Path(out_dir) / f"{name}.png" if out_dir else None


def cmd_eval(args: argparse.Namespace) -> int:
    if args.env == "pusht":
        return _eval_pusht(args)
    if args.env == "imagenav":
        from fpg_gym.cli.imagenav import cmd_eval as eval_imagenav

        return eval_imagenav(args)
    if args.env == "imagenav-uncertainty":
        from fpg_gym.cli.imagenav import cmd_uncertainty

        return cmd_uncertainty(args)
    from fpg_gym.tasks.maze2d.protocol import EvalSettings, format_table, plot_tables, run_maze2d_eval

    settings = EvalSettings(
        checkpoint=args.checkpoint, n_maps=args.maps, map_seed_start=args.map_seed_start,
        map_style=args.map_style, protocols=tuple(args.protocol), methods=tuple(args.methods),
        closed_loop_maps=args.closed_loop_maps, seed=args.seed, gamma=args.gamma, margin=args.margin,
        temperature=args.temperature, subsamples=args.subsamples, guidance_point=args.guidance_point,
        drift_maps=args.drift_maps, cosine_maps=args.cosine_maps, batch_maps=args.num_envs,
        backend=args.backend, ray_address=args.ray_address, workers=args.workers,
    )
    result = run_maze2d_eval(settings, figure=args.figure, progress=True, video_dir=args.video)
    bars = _plot_path(args.json, None, "bars")
    if bars is not None:
        plot_tables(result, bars)
    _write_json(result, args.json)
    print(format_table(result), file=sys.stderr)
    return 0


def _eval_pusht(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.pusht.protocol import PushTEvalSettings, format_pusht_table, run_pusht_eval

    settings = PushTEvalSettings(
        checkpoint=args.policy, episodes=args.episodes, seed_start=args.seed_start, methods=tuple(args.methods),
        num_candidates=args.num_candidates, num_inference_steps=args.steps, num_envs=args.num_envs,
        sampler_seed=args.seed, backend=args.backend, ray_address=args.ray_address, workers=args.workers,
    )
    out_dir = str(Path(args.json).parent) if args.json else None
    table = run_pusht_eval(settings, out_dir=out_dir, video=args.video, progress=True)
    _write_json(table, args.json)
    print(format_pusht_table(table), file=sys.stderr)
    return 0


def cmd_train_sb3(args: argparse.Namespace) -> int:
    from fpg_gym.baselines.sb3 import SB3Settings, format_agents_table, load_sb3_model, run_sb3_comparison, train_sb3

    settings = SB3Settings(algo=args.algo, timesteps=args.timesteps, seed=args.seed, eval_episodes=args.episodes,
                           num_envs=args.num_envs, diffusion_methods=tuple(args.diffusion_methods),
                           checkpoint=args.checkpoint)
    record = train_sb3(settings, args.out, progress=True)
    table = run_sb3_comparison(settings, args.out, model=load_sb3_model(settings, record["model"]), progress=True,
                               video_dir=args.video)
    table["training"] = record
    _write_json(table, str(Path(args.out) / "sb3_comparison.json"))
    print(format_agents_table(table), file=sys.stderr)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.maze2d.protocol import run_demo

    result = run_demo(Path(args.out))
    print(result["table"])
    print(f"\nwrote {result['json']} and {result['figure']}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    from fpg_gym.tasks.maze2d.protocol import EvalSettings

    parser = argparse.ArgumentParser(prog="fpg-gym", description=__doc__)
    parser.add_argument("-v", "--verbose", action="store_true")
    sub = parser.add_subparsers(dest="command", required=True)

    demo = sub.add_parser("demo", help="small Maze2D comparison with the shipped checkpoint (~2 min)")
    demo.add_argument("--out", default="fpg-gym-demo", help="output folder (JSON + figure)")
    demo.set_defaults(func=cmd_demo)

    bench = sub.add_parser("bench", help="benchmarks: sampler latency, env speed")
    bench.add_argument("what", choices=["latency", "env", "eval"])
    bench.add_argument("--json", default=None, help="write results to this JSON file")
    bench.add_argument("--repeats", type=int, default=20)
    bench.add_argument("--steps", type=int, default=20000, help="env steps (bench env)")
    bench.add_argument("--env", choices=["maze2d", "pusht", "imagenav"], default="maze2d",
                       help="env for bench env (imagenav: egocentric 96x96 rendering, frames/s)")
    bench.add_argument("--episodes", type=int, default=8, help="episodes per setting (bench eval)")
    bench.add_argument("--rounds", type=int, default=3, help="interleaved rounds (bench eval)")
    bench.add_argument("--max-episode-steps", type=int, default=64, help="episode cap (bench eval)")
    bench.add_argument("--policy", default=None,
                       help="latency of a navigation checkpoint (e.g. builtin:imagenav) instead of stand-in models")
    bench.add_argument("--quick", action="store_true", help="tiny settings (for tests)")
    bench.add_argument("--no-progress", action="store_true")
    bench.set_defaults(func=cmd_bench)

    collect = sub.add_parser("collect", help="write expert demonstrations")
    collect.add_argument("env", choices=["maze2d", "pusht", "imagenav"])
    collect.add_argument("--episodes", type=int, required=True)
    collect.add_argument("--out", required=True,
                         help="maze2d: .npz file; pusht, imagenav: zarr store (DP replay-buffer layout)")
    collect.add_argument("--seed-start", type=int, default=None)
    collect.add_argument("--horizon", type=int, default=32, help="maze2d: waypoints per plan")
    collect.add_argument("--map-style", default="mixed", help="maze2d: obstacle style")
    collect.add_argument("--images", action="store_true", help="pusht: also store data/img (96x96 RGB)")
    collect.add_argument("--keep-failures", action="store_true", help="pusht: keep episodes the expert fails")
    collect.add_argument("--max-steps", type=int, default=None, help="pusht (300), imagenav (400): episode step limit")
    collect.add_argument("--scenes", default="train", choices=["train", "suite"],
                         help="imagenav: procedural training scenes, or the suite's scenes with random start/goal")
    collect.add_argument("--noise", type=float, default=0.3, help="imagenav: waypoint noise (m) during noise bursts")
    collect.add_argument("--reset-distribution", default="gym-pusht", choices=["gym-pusht", "legacy"],
                         help="pusht: reset distribution (see docs/envs/pusht.md)")
    collect.set_defaults(func=cmd_collect)

    train = sub.add_parser("train", help="train a diffusion policy on expert data")
    train.add_argument("env", choices=["maze2d", "pusht", "imagenav"])
    train.add_argument("--data", required=True, help="collected data (pusht also takes DP's pusht_cchi_v7_replay.zarr)")
    train.add_argument("--out", required=True)
    train.add_argument("--steps", type=int, default=None, help="default: the shipped run's (maze2d 8000, pusht 7000)")
    train.add_argument("--batch-size", type=int, default=None, help="default: maze2d 64, pusht 256")
    train.add_argument("--lr", type=float, default=None, help="default 1e-3")
    train.add_argument("--warmup-steps", type=int, default=None, help="default: maze2d 200, pusht 300")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument("--resume", action="store_true")
    train.add_argument("--kind", default="diffusion", choices=["diffusion", "regression"],
                       help="imagenav: NoMaD-style diffusion or the ViNT-style regression baseline")
    train.add_argument("--encoder", default="small", choices=["small", "efficientnet_b0"], help="imagenav encoder")
    train.set_defaults(func=cmd_train)

    ev = sub.add_parser("eval", help="evaluation tables (the paper's Maze2D, PushT and navigation comparisons)")
    ev_sub = ev.add_subparsers(dest="env", required=True)
    from fpg_gym.cli.imagenav import add_eval_parser, add_uncertainty_parser

    add_eval_parser(ev_sub)
    add_uncertainty_parser(ev_sub)

    evm = ev_sub.add_parser("maze2d", help="Maze2D: open-loop plans and closed-loop driving on held-out maps")
    evm.add_argument("--checkpoint", default="builtin:maze2d")
    evm.add_argument("--json", default=None, help="write the table(s) here; a bar chart goes next to it")
    evm.add_argument("--figure", default=None, help="PNG of representative trajectories")
    evm.add_argument("--video", default=None, help="folder for a GIF of the first closed-loop episode per method")
    evm.add_argument("--maps", type=int, default=200)
    evm.add_argument("--closed-loop-maps", type=int, default=50)
    evm.add_argument("--num-envs", type=int, default=EvalSettings.batch_maps,
                     help="parallel envs (closed loop) / maps per batch (open loop)")
    evm.add_argument("--map-seed-start", type=int, default=None)
    evm.add_argument("--map-style", default="mixed")
    evm.add_argument("--protocol", nargs="+", default=["open_loop", "closed_loop"],
                     choices=["open_loop", "closed_loop"])
    evm.add_argument("--methods", nargs="+", default=["none", "fpg", "fpg-ops", "tg", "fpg-ops+tg"])
    evm.add_argument("--seed", type=int, default=0)
    evm.add_argument("--gamma", type=float, default=EvalSettings.gamma, help="guidance step size")
    evm.add_argument("--guidance-point", default=EvalSettings.guidance_point, choices=["a_t", "a_prev", "tweedie"])
    evm.add_argument("--subsamples", type=int, default=EvalSettings.subsamples,
                     help="TSDF loss points per segment between waypoints")
    evm.add_argument("--margin", type=float, default=EvalSettings.margin, help="TSDF clearance margin mu")
    evm.add_argument("--temperature", type=float, default=EvalSettings.temperature, help="TSDF barrier tau")
    evm.add_argument("--drift-maps", type=int, default=EvalSettings.drift_maps,
                     help="maps for the Fisher-drift diagnostics (0: off)")
    evm.add_argument("--cosine-maps", type=int, default=EvalSettings.cosine_maps,
                     help="maps for the OPS-vs-exact normal cosine (0: off)")

    from fpg_gym.tasks.pusht.protocol import PUSHT_TEST_SEED_START, PushTEvalSettings

    evp = ev_sub.add_parser("pusht", help="PushT: Diffusion Policy's closed-loop protocol, baseline vs FPG")
    evp.add_argument("--policy", default="builtin:pusht", help="builtin:NAME, a native/LeRobot folder or a DP .ckpt")
    evp.add_argument("--json", default=None, help="write the table here; a bar chart goes next to it")
    evp.add_argument("--video", default=None, help="folder for a GIF of the first episode per method")
    evp.add_argument("--episodes", type=int, default=PushTEvalSettings.episodes)
    evp.add_argument("--seed-start", type=int, default=PUSHT_TEST_SEED_START)
    evp.add_argument("--methods", nargs="+", default=list(PushTEvalSettings.methods))
    evp.add_argument("--num-candidates", type=int, default=PushTEvalSettings.num_candidates)
    evp.add_argument("--steps", type=int, default=None, help="reverse diffusion steps (default: the checkpoint's)")
    evp.add_argument("--num-envs", type=int, default=PushTEvalSettings.num_envs)
    evp.add_argument("--seed", type=int, default=0, help="sampler seed")
    for p in (evm, evp):
        p.add_argument("--backend", choices=["local", "processes", "ray"], default="local",
                       help="processes: agent and envs in local worker processes (--num-envs split across "
                            "--workers); ray: split the episodes across Ray tasks (the [ray] extra)")
        p.add_argument("--workers", type=int, default=None,
                       help="worker processes for --backend processes (default: min(num-envs, cores))")
        p.add_argument("--ray-address", default=None, help="a running Ray cluster (default: start a local one)")
    ev.set_defaults(func=cmd_eval)

    from fpg_gym.baselines.sb3 import ALGOS, SB3Settings

    sb3 = sub.add_parser("train-sb3", help="train an SB3 agent and compare it with the diffusion agents in one table")
    sb3.add_argument("env", choices=["maze2d"])
    sb3.add_argument("--algo", choices=list(ALGOS), default=SB3Settings.algo)
    sb3.add_argument("--timesteps", type=int, default=SB3Settings.timesteps)
    sb3.add_argument("--out", default="fpg-gym-sb3", help="folder for the model, table JSON and plot")
    sb3.add_argument("--episodes", type=int, default=SB3Settings.eval_episodes, help="evaluation episodes (maps)")
    sb3.add_argument("--num-envs", type=int, default=SB3Settings.num_envs)
    sb3.add_argument("--diffusion-methods", nargs="*", default=list(SB3Settings.diffusion_methods),
                     help="Maze2D table rows of the shipped planner to include (none for no diffusion rows)")
    sb3.add_argument("--checkpoint", default=SB3Settings.checkpoint)
    sb3.add_argument("--video", default=None, help="folder for a GIF of the first episode per agent")
    sb3.add_argument("--seed", type=int, default=0)
    sb3.set_defaults(func=cmd_train_sb3)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING)
    try:
        return args.func(args)
    except ValueError as err:
        print(f"fpg-gym: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
