"""``fpg-gym bench latency|env|eval|cli|loaders``: sampler latency, env step throughput, evaluation throughput,
start-up time, and our checkpoint loaders beside the source libraries."""

from __future__ import annotations

import argparse

from fpg_gym.cli.args import existing_path, non_negative_int, output_file, positive_int
from fpg_gym.cli.output import write_json

__all__ = ["add_parser", "run"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    bench = sub.add_parser("bench", help="benchmarks: sampler latency, env speed")
    bench.add_argument("what", choices=["latency", "env", "eval", "cli", "loaders"],
                       help="latency: per decision; env: step throughput; eval: evaluation throughput; "
                            "cli: fpg-gym --help start-up time; loaders: load time and unguided chunk latency "
                            "of our loaders vs the source libraries (LeRobot, Diffusion Policy)")
    bench.add_argument("--json", type=output_file, default=None, help="write results to this JSON file")
    bench.add_argument("--repeats", type=positive_int, default=20)
    bench.add_argument("--slow-repeats", type=positive_int, default=3,
                       help="bench latency (stand-in models): timed decisions, warm-up included, of rows whose "
                            "warm-up decision takes 2 s or more (at most --repeats)")
    bench.add_argument("--steps", type=positive_int, default=None,
                       help="env steps per timed run (bench env; default: maze2d 20000, pusht 2000, imagenav 2000 "
                            "frames per scene)")
    bench.add_argument("--env", choices=["maze2d", "pusht", "imagenav"], default="maze2d",
                       help="env for bench env (imagenav: egocentric 96x96 rendering, frames/s)")
    bench.add_argument("--episodes", type=positive_int, default=8, help="episodes per setting (bench eval)")
    bench.add_argument("--rounds", type=positive_int, default=3,
                       help="interleaved rounds (bench eval; bench env --env pusht: ours and gym-pusht's env, "
                            "when gym_pusht is importable)")
    bench.add_argument("--max-episode-steps", type=positive_int, default=64, help="episode cap (bench eval)")
    bench.add_argument("--policy", default=None,
                       help="latency of a navigation checkpoint (e.g. builtin:imagenav) instead of stand-in models")
    bench.add_argument("--rows", nargs="+", default=None, metavar="ROW",
                       help="bench latency --policy: the rows to time (default: the published five; fpg-exact, the "
                            "exact Fisher normal, only when named; nomad is always timed)")
    bench.add_argument("--reference-python", action="append", default=None, metavar="PYTHON",
                       help="bench loaders: an interpreter with a source library (LeRobot, Diffusion Policy) "
                            "that times the library's side; repeatable (default: this interpreter)")
    bench.add_argument("--dp-src", type=existing_path, default=None,
                       help="bench loaders: the Diffusion Policy sources (put on the reference python's sys.path)")
    bench.add_argument("--checkpoint", action="append", default=None, metavar="NAME",
                       help="bench loaders: only these fixtures (repeatable; default: all)")
    bench.add_argument("--load-repeats", type=positive_int, default=7, help="timed loads per side (bench loaders)")
    bench.add_argument("--warmup", type=non_negative_int, default=2, help="untimed chunks per side (bench loaders)")
    bench.add_argument("--threads", type=positive_int, default=1, help="torch threads of both sides (bench loaders)")
    bench.add_argument("--quick", action="store_true", help="tiny settings (for tests)")
    bench.add_argument("--no-progress", action="store_true")
    bench.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.what == "latency" and args.policy is not None:
        from fpg_gym.bench.latency_imagenav import DEFAULT_ROWS, bench_imagenav_latency

        result = bench_imagenav_latency(args.policy, repeats=args.repeats, step_counts=(4,) if args.quick else (10, 4),
                                        progress=not args.no_progress, rows=tuple(args.rows or DEFAULT_ROWS))
    elif args.what == "latency":
        from fpg_gym.bench.latency import bench_latency

        result = bench_latency(repeats=args.repeats, slow_repeats=args.slow_repeats, quick=args.quick,
                               progress=not args.no_progress)
    elif args.what == "loaders":
        from fpg_gym.bench.loaders import FIXTURES, bench_loaders

        known = [f.name for f in FIXTURES]
        unknown = [name for name in args.checkpoint or () if name not in known]
        if unknown:
            raise ValueError(f"--checkpoint {unknown[0]!r} is not a fixture of bench loaders; choose from {known}")
        result = bench_loaders(repeats=args.repeats, load_repeats=args.load_repeats, warmup=args.warmup,
                               threads=args.threads, reference_pythons=args.reference_python, dp_src=args.dp_src,
                               checkpoints=args.checkpoint, progress=not args.no_progress)
    elif args.what == "cli":
        from fpg_gym.bench.cli import bench_cli

        result = bench_cli(repeats=args.repeats)
    elif args.what == "eval":
        from fpg_gym.bench.eval import bench_eval

        result = bench_eval(episodes=args.episodes, rounds=args.rounds, max_episode_steps=args.max_episode_steps)
    elif args.env == "imagenav":
        from fpg_gym.tasks.imagenav.render import bench_render

        frames = min(args.steps or 2000, 2000)
        result = {"env": "fpg/ImageNav-v0", "render": [bench_render(frames=frames, scene_id=scene)
                                                       for scene in ("indoor-0", "open-0")]}
    elif args.env == "pusht":
        from fpg_gym.bench.env import bench_pusht_report

        result = bench_pusht_report(steps=args.steps or 2000, rounds=args.rounds)
    else:
        from fpg_gym.bench.env import bench_env

        result = bench_env(steps=args.steps or 20000)
    write_json(result, args.json)
    return 0
