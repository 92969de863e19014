"""The ``fpg-gym`` commands for ``fpg/ImageNav-v0``: ``collect``, ``train``, ``eval imagenav`` and the latency bench.

Kept apart from :mod:`fpg_gym.cli.main` so that file stays readable; :func:`fpg_gym.cli.main.build_parser` calls the
``add_*`` functions here and dispatches ``imagenav`` to the ``cmd_*`` ones.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

__all__ = ["TRAIN_DEFAULTS", "add_eval_parser", "add_uncertainty_parser", "cmd_collect", "cmd_eval", "cmd_train",
           "cmd_uncertainty"]

#: the shipped checkpoints' training runs (docs/imagenav_results.md)
TRAIN_DEFAULTS = {
    "diffusion": {"steps": 6000, "batch_size": 64, "lr": 5e-4},
    "regression": {"steps": 3000, "batch_size": 64, "lr": 5e-4},
}


def _emit(obj: object, path: str | None = None) -> None:
    text = json.dumps(obj, indent=2, default=str)
    if path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(text + "\n")
    print(text)


def cmd_collect(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.data import collect_imagenav

    summary = collect_imagenav(args.out, args.episodes, seed_start=args.seed_start or 0, scenes=args.scenes,
                               noise=args.noise, max_steps=args.max_steps or 400, progress=True)
    _emit(summary)
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.train import ImageNavTrainConfig, train_imagenav

    defaults = TRAIN_DEFAULTS[args.kind]
    given = {k: getattr(args, k) for k in ("steps", "batch_size", "lr") if getattr(args, k) is not None}
    cfg = ImageNavTrainConfig(kind=args.kind, encoder=args.encoder, seed=args.seed, **{**defaults, **given})
    summary = train_imagenav(args.data, args.out, cfg, resume=args.resume, progress=True)
    _emit(summary)
    return 0


def add_eval_parser(ev_sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from fpg_gym.tasks.imagenav.protocol import IMAGENAV_METHODS, ImageNavEvalSettings

    d = ImageNavEvalSettings()
    evi = ev_sub.add_parser("imagenav", help="ImageNav: the visual-navigation table and ablation on the route suite")
    evi.add_argument("--policy", default=d.checkpoint, help="NoMaD-style diffusion checkpoint")
    evi.add_argument("--regression-policy", default=d.regression_checkpoint, help="ViNT-style baseline checkpoint")
    evi.add_argument("--json", default=None, help="write the table here; bar charts go next to it")
    evi.add_argument("--video", default=None, help="folder for a GIF per method (first route, local backend)")
    evi.add_argument("--figure", default=None,
                     help="PNG: candidates (blue) and executed path (red) per method on the first route")
    evi.add_argument("--routes", nargs="+", default=None, help="suite route ids (default: all 19)")
    evi.add_argument("--repeats", type=int, default=d.repeats, help="episodes per route (sampler seeds)")
    evi.add_argument("--methods", nargs="+", default=list(d.methods), choices=sorted(IMAGENAV_METHODS))
    evi.add_argument("--num-candidates", type=int, default=d.num_candidates)
    evi.add_argument("--steps", type=int, default=d.num_inference_steps, help="reverse diffusion steps")
    evi.add_argument("--scheduler", default=d.scheduler, choices=["ddim", "ddpm"])
    evi.add_argument("--gamma", type=float, default=d.gamma, help="guidance step size")
    evi.add_argument("--localization", default=d.localization, choices=["learned", "oracle"])
    evi.add_argument("--max-episode-steps", type=int, default=d.max_episode_steps)
    evi.add_argument("--seed-start", type=int, default=d.seed_start)
    evi.add_argument("--num-envs", type=int, default=None,
                     help="parallel envs (default: 1, or one per worker with --backend processes)")
    evi.add_argument("--backend", choices=["local", "processes"], default="local",
                     help="processes: agents and envs in local worker processes")
    evi.add_argument("--workers", type=int, default=None)
    return evi


def _num_envs(args: argparse.Namespace) -> int:
    if args.num_envs is not None:
        return args.num_envs
    if args.backend == "processes":
        return args.workers or (os.cpu_count() or 1)
    return 1


def cmd_eval(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.protocol import ImageNavEvalSettings, format_imagenav_table, run_imagenav_eval

    settings = ImageNavEvalSettings(
        checkpoint=args.policy, regression_checkpoint=args.regression_policy,
        routes=tuple(args.routes) if args.routes else None, repeats=args.repeats, methods=tuple(args.methods),
        num_candidates=args.num_candidates, num_inference_steps=args.steps, scheduler=args.scheduler,
        gamma=args.gamma, localization=args.localization, max_episode_steps=args.max_episode_steps,
        seed_start=args.seed_start, num_envs=_num_envs(args), backend=args.backend, workers=args.workers,
    )
    out_dir = str(Path(args.json).parent) if args.json else None
    table = run_imagenav_eval(settings, out_dir=out_dir, video=args.video, progress=True)
    if args.figure:
        from fpg_gym.tasks.imagenav.study import figure_for_settings

        table["figure"] = str(figure_for_settings(settings, args.figure))
    _emit(table, args.json)
    print(format_imagenav_table(table), file=sys.stderr)
    return 0


def add_uncertainty_parser(ev_sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from fpg_gym.tasks.imagenav.study import PERTURBATIONS, UncertaintySettings

    d = UncertaintySettings()
    evu = ev_sub.add_parser("imagenav-uncertainty",
                            help="ImageNav: TFDS along nominal and perturbed episodes, AUROC, and its figure")
    evu.add_argument("--policy", default=d.checkpoint)
    evu.add_argument("--json", default=None, help="write the summary here; the figure goes next to it")
    evu.add_argument("--routes", nargs="+", default=list(d.routes))
    evu.add_argument("--perturbations", nargs="+", default=list(d.perturbations), choices=list(PERTURBATIONS))
    evu.add_argument("--window", nargs=2, type=int, default=list(d.window), metavar=("FIRST", "LAST"))
    evu.add_argument("--max-steps", type=int, default=d.max_steps)
    evu.add_argument("--num-candidates", type=int, default=d.num_candidates)
    evu.add_argument("--steps", type=int, default=d.num_inference_steps)
    evu.add_argument("--seed", type=int, default=d.seed)
    return evu


def cmd_uncertainty(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.study import UncertaintySettings, plot_uncertainty, run_uncertainty_study

    settings = UncertaintySettings(checkpoint=args.policy, routes=tuple(args.routes),
                                   perturbations=tuple(args.perturbations), window=tuple(args.window),
                                   max_steps=args.max_steps, num_candidates=args.num_candidates,
                                   num_inference_steps=args.steps, seed=args.seed)
    summary, traces = run_uncertainty_study(settings, progress=True)
    if args.json:
        summary["figure"] = str(plot_uncertainty(traces, Path(args.json).with_suffix(".png")))
    _emit(summary, args.json)
    return 0
