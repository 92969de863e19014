"""``fpg-gym eval maze2d|pusht|imagenav|imagenav-uncertainty``: the paper's tables and studies."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from fpg_gym.cli.args import non_negative_float, non_negative_int, output_dir, output_file, positive_float, positive_int
from fpg_gym.cli.output import plot_path, save_json, write_json

__all__ = ["add_parser"]

#: ``FPGConfig.blending``'s values (``fpg_gym.wrappers.blending.BLEND_MODES``, which imports torch and
#: scikit-learn; a test keeps the two equal)
MAZE2D_BLENDING_CHOICES = ("weighted", "first", "random", "best", "cluster", "random-weights")


def _add_backend(p: argparse.ArgumentParser) -> None:
    p.add_argument("--backend", choices=["local", "processes", "ray"], default="local",
                   help="processes: agent and envs in local worker processes (--num-envs split across "
                        "--workers); ray: split the episodes across Ray tasks (the [ray] extra)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="worker processes for --backend processes (default: min(num-envs, cores))")
    p.add_argument("--ray-address", default=None, help="a running Ray cluster (default: start a local one)")


def add_parser(sub: argparse._SubParsersAction) -> None:
    from fpg_gym.tasks.maze2d.settings import EvalSettings
    from fpg_gym.tasks.pusht.settings import PUSHT_OBS_TYPE_CHOICES, PUSHT_TEST_SEED_START, PushTEvalSettings

    ev = sub.add_parser("eval", help="evaluation tables (the paper's Maze2D, PushT and navigation comparisons)")
    ev_sub = ev.add_subparsers(dest="env", required=True)
    _add_imagenav(ev_sub)
    _add_imagenav_uncertainty(ev_sub)

    evm = ev_sub.add_parser("maze2d", help="Maze2D: open-loop plans and closed-loop driving on held-out maps")
    evm.add_argument("--checkpoint", default="builtin:maze2d")
    evm.add_argument("--json", type=output_file, default=None,
                     help="write the table(s) here; their bar chart <json stem>_bars.png goes next to it")
    evm.add_argument("--figure", type=output_file, default=None, help="PNG of representative trajectories")
    evm.add_argument("--video", type=output_dir, default=None,
                     help="folder for a GIF of the first closed-loop episode per method")
    evm.add_argument("--maps", type=positive_int, default=200)
    evm.add_argument("--closed-loop-maps", type=non_negative_int, default=50)
    evm.add_argument("--num-envs", type=positive_int, default=EvalSettings.batch_maps,
                     help="parallel envs (closed loop) / maps per batch (open loop)")
    evm.add_argument("--map-seed-start", type=non_negative_int, default=None)
    evm.add_argument("--map-style", default="mixed")
    evm.add_argument("--protocol", nargs="+", default=["open_loop", "closed_loop"],
                     choices=["open_loop", "closed_loop"])
    evm.add_argument("--methods", nargs="+", default=["none", "fpg", "fpg-ops", "tg", "fpg-ops+tg"])
    evm.add_argument("--seed", type=non_negative_int, default=0)
    evm.add_argument("--gamma", type=non_negative_float, default=EvalSettings.gamma, help="guidance step size")
    evm.add_argument("--guidance-point", default=EvalSettings.guidance_point, choices=["a_t", "a_prev", "tweedie"])
    evm.add_argument("--guidance-step", default=EvalSettings.guidance_step, choices=["paper", "stable"],
                     help="the step rule: paper (Algorithm 1, the published tables) or stable (gamma in "
                          "workspace units on the Tweedie estimate; see docs/sampler.md)")
    evm.add_argument("--blending", default="weighted", choices=list(MAZE2D_BLENDING_CHOICES),
                     help="how the K candidates become one plan: weighted (the paper's TFDS x typicality mean, "
                          "the published tables), cluster (that mean inside the heaviest DBSCAN cluster), best, "
                          "first, random, random-weights (see docs/sampler.md)")
    evm.add_argument("--subsamples", type=non_negative_int, default=EvalSettings.subsamples,
                     help="TSDF loss points per segment between waypoints")
    evm.add_argument("--margin", type=non_negative_float, default=EvalSettings.margin, help="TSDF clearance margin mu")
    evm.add_argument("--temperature", type=positive_float, default=EvalSettings.temperature, help="TSDF barrier tau")
    evm.add_argument("--drift-maps", type=non_negative_int, default=EvalSettings.drift_maps,
                     help="maps for the Fisher-drift diagnostics (0: off)")
    evm.add_argument("--cosine-maps", type=non_negative_int, default=EvalSettings.cosine_maps,
                     help="maps for the OPS-vs-exact normal cosine (0: off)")

    evm.set_defaults(func=_eval_maze2d)
    _add_backend(evm)

    evp = ev_sub.add_parser("pusht", help="PushT: Diffusion Policy's closed-loop protocol, baseline vs FPG")
    evp.add_argument("--policy", default="builtin:pusht", help="builtin:NAME, a native/LeRobot folder or a DP .ckpt")
    evp.add_argument("--json", type=output_file, default=None,
                     help="write the table here; its bar chart <json stem>_bars.png goes next to it")
    evp.add_argument("--video", type=output_dir, default=None, help="folder for a GIF of the first episode per method")
    evp.add_argument("--episodes", type=positive_int, default=PushTEvalSettings.episodes)
    evp.add_argument("--seed-start", type=non_negative_int, default=PUSHT_TEST_SEED_START)
    evp.add_argument("--methods", nargs="+", default=list(PushTEvalSettings.methods))
    evp.add_argument("--num-candidates", type=positive_int, default=PushTEvalSettings.num_candidates)
    evp.add_argument("--steps", type=positive_int, default=None,
                     help="reverse diffusion steps (default: the checkpoint's)")
    evp.add_argument("--num-envs", type=positive_int, default=PushTEvalSettings.num_envs)
    evp.add_argument("--max-episode-steps", type=positive_int, default=PushTEvalSettings.max_episode_steps,
                     help="episode length (the protocol: 300, as gym-pusht)")
    evp.add_argument("--seed", type=non_negative_int, default=0, help="sampler seed")
    evp.add_argument("--obs-type", choices=list(PUSHT_OBS_TYPE_CHOICES), default=PushTEvalSettings.obs_type,
                     help="the env's observation (auto: derived from the checkpoint's inputs, as LeRobot / Diffusion "
                          "Policy feed them: keypoints for DP low-dim and builtin:pusht, pixels_agent_pos for "
                          "image policies, environment_state_agent_pos for LeRobot state policies)")
    evp.set_defaults(func=_eval_pusht)
    _add_backend(evp)


def _eval_maze2d(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.maze2d.protocol import EvalSettings, format_table, plot_tables, run_maze2d_eval
    from fpg_gym.wrappers import FPGConfig

    settings = EvalSettings(
        checkpoint=args.checkpoint, n_maps=args.maps, map_seed_start=args.map_seed_start,
        map_style=args.map_style, protocols=tuple(args.protocol), methods=tuple(args.methods),
        closed_loop_maps=args.closed_loop_maps, seed=args.seed, gamma=args.gamma, margin=args.margin,
        temperature=args.temperature, subsamples=args.subsamples, guidance_point=args.guidance_point,
        guidance_step=args.guidance_step,
        sampler=None if args.blending == "weighted" else FPGConfig(blending=args.blending),
        drift_maps=args.drift_maps, cosine_maps=args.cosine_maps, batch_maps=args.num_envs,
        backend=args.backend, ray_address=args.ray_address, workers=args.workers,
    )
    result = run_maze2d_eval(settings, figure=args.figure, progress=True, video_dir=args.video)
    bars = plot_path(args.json, "bars")
    if bars is not None:
        plot_tables(result, bars)
    save_json(result, args.json)
    print(format_table(result))
    return 0



def _eval_pusht(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.pusht.protocol import PushTEvalSettings, format_pusht_table, plot_pusht_bars, run_pusht_eval

    settings = PushTEvalSettings(
        checkpoint=args.policy, episodes=args.episodes, seed_start=args.seed_start, methods=tuple(args.methods),
        num_candidates=args.num_candidates, num_inference_steps=args.steps, num_envs=args.num_envs,
        sampler_seed=args.seed, backend=args.backend, ray_address=args.ray_address, workers=args.workers,
        obs_type=args.obs_type, max_episode_steps=args.max_episode_steps,
    )
    table = run_pusht_eval(settings, video=args.video, progress=True)
    bars = plot_path(args.json, "bars")
    if bars is not None:
        table["figure"] = str(plot_pusht_bars(table, bars))
    save_json(table, args.json)
    print(format_pusht_table(table))
    return 0



def _add_imagenav(ev_sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from fpg_gym.tasks.imagenav.settings import IMAGENAV_METHODS, TIMESTEP_SPACINGS, ImageNavEvalSettings

    d = ImageNavEvalSettings()
    evi = ev_sub.add_parser("imagenav", help="ImageNav: the visual-navigation table and ablation on the route suite")
    evi.add_argument("--policy", default=d.checkpoint, help="NoMaD-style diffusion checkpoint")
    evi.add_argument("--regression-policy", default=d.regression_checkpoint, help="ViNT-style baseline checkpoint")
    evi.add_argument("--json", type=output_file, default=None,
                     help="write the table here; its bar chart <json stem>_bars.png goes next to it")
    evi.add_argument("--video", type=output_dir, default=None,
                     help="folder for a GIF per method (first route, local backend)")
    evi.add_argument("--figure", type=output_file, default=None,
                     help="PNG: candidates (blue) and executed path (red) per method on the first route")
    evi.add_argument("--routes", nargs="+", default=None,
                     help="route ids: suite ids, or validation ids val-0, val-1, ... (default: every route of "
                          "--route-set)")
    evi.add_argument("--route-set", choices=["suite", "validation"], default=d.route_set,
                     help="suite: the 19 test routes; validation: val-0 .. val-N-1 (docs/seeds.md), for choices")
    evi.add_argument("--validation-routes", type=positive_int, default=d.validation_routes,
                     help="N, the number of validation routes of --route-set validation")
    evi.add_argument("--repeats", type=positive_int, default=d.repeats, help="episodes per route (sampler seeds)")
    evi.add_argument("--methods", nargs="+", default=list(d.methods), choices=sorted(IMAGENAV_METHODS))
    evi.add_argument("--num-candidates", type=positive_int, default=d.num_candidates)
    evi.add_argument("--steps", type=positive_int, default=d.num_inference_steps, help="reverse diffusion steps")
    evi.add_argument("--scheduler", default=d.scheduler, choices=["ddim", "ddpm"])
    evi.add_argument("--timestep-spacing", default=d.timestep_spacing, choices=TIMESTEP_SPACINGS,
                     help="where the reverse steps sit among the training timesteps: trailing (the protocol's, "
                          "DDIM-4 of 10 visits 9, 7, 4, 1), leading (diffusers' default, the tables before the "
                          "spacing probe: 6, 4, 2, 0) or linspace; see docs/sampler.md")
    evi.add_argument("--gamma", type=non_negative_float, default=d.gamma,
                     help="guidance step size (with --guidance-step stable: metres per reverse step)")
    evi.add_argument("--guidance-step", default="paper", choices=["paper", "stable"],
                     help="the step rule of the guided rows: paper (Algorithm 1, the published table) or stable "
                          "(gamma in metres on the Tweedie estimate, as the clearance study; see docs/sampler.md)")
    evi.add_argument("--guidance-substep", type=positive_float, default=None,
                     help="with --guidance-step stable: the longest inner step, metres (default 0.02, the "
                          "clearance study's)")
    evi.add_argument("--localization", default=d.localization, choices=["learned", "oracle"])
    evi.add_argument("--max-episode-steps", type=positive_int, default=d.max_episode_steps)
    evi.add_argument("--seed-start", type=non_negative_int, default=d.seed_start)
    evi.add_argument("--num-envs", type=positive_int, default=None,
                     help="parallel envs (default: 1, or one per worker with --backend processes)")
    evi.add_argument("--backend", choices=["local", "processes"], default="local",
                     help="processes: agents and envs in local worker processes")
    evi.add_argument("--workers", type=positive_int, default=None)
    evi.add_argument("--resume", action="store_true",
                     help="continue an interrupted run of the same command: keep the rows saved in <json>.partial "
                          "and run only the missing ones (needs --json)")
    evi.set_defaults(func=_eval_imagenav)
    return evi



def _num_envs(args: argparse.Namespace) -> int:
    if args.num_envs is not None:
        return args.num_envs
    if args.backend == "processes":
        return args.workers or (os.cpu_count() or 1)
    return 1



def _eval_imagenav(args: argparse.Namespace) -> int:
    from fpg_gym.core.journal import RowJournal
    from fpg_gym.tasks.imagenav.protocol import (
        ImageNavEvalSettings,
        format_imagenav_table,
        plot_imagenav_bars,
        recorded_settings,
        run_imagenav_eval,
    )
    from fpg_gym.tasks.imagenav.settings import ClearanceStudySettings

    if args.resume and not args.json:
        raise ValueError("--resume continues the run saved beside --json: give --json")
    if args.guidance_substep is not None and args.guidance_step != "stable":
        raise ValueError("--guidance-substep applies only with --guidance-step stable "
                         "(the paper step has no inner steps)")
    overrides = {} if args.guidance_step == "paper" else {
        "guidance_step": "stable", "guidance_substep": args.guidance_substep or ClearanceStudySettings.guidance_substep}
    settings = ImageNavEvalSettings(
        checkpoint=args.policy, regression_checkpoint=args.regression_policy,
        routes=tuple(args.routes) if args.routes else None, route_set=args.route_set,
        validation_routes=args.validation_routes, repeats=args.repeats, methods=tuple(args.methods),
        num_candidates=args.num_candidates, num_inference_steps=args.steps, scheduler=args.scheduler,
        timestep_spacing=args.timestep_spacing, gamma=args.gamma, localization=args.localization,
        max_episode_steps=args.max_episode_steps,
        seed_start=args.seed_start, num_envs=_num_envs(args), backend=args.backend, workers=args.workers,
        sampler_overrides=overrides,
    )
    journal = RowJournal(args.json, recorded_settings(settings), resume=args.resume) if args.json else None
    try:
        table = run_imagenav_eval(settings, video=args.video, progress=True, journal=journal)
    except KeyboardInterrupt:
        if journal is not None and journal.rows:
            print(f"fpg-gym eval imagenav: {len(journal.rows)} finished row(s) saved in {journal.path}; the same "
                  "command with --resume continues", file=sys.stderr)
        raise
    bars = plot_path(args.json, "bars")
    if bars is not None:
        table["bars"] = str(plot_imagenav_bars(table, bars))
    if args.figure:
        from fpg_gym.tasks.imagenav.study import figure_for_settings

        table["figure"] = str(figure_for_settings(settings, args.figure))
    save_json(table, args.json)
    if journal is not None:
        journal.finish()
    print(format_imagenav_table(table))
    return 0



def _add_imagenav_uncertainty(ev_sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    from fpg_gym.tasks.imagenav.settings import PERTURBATIONS, TIMESTEP_SPACINGS, UncertaintySettings

    d = UncertaintySettings()
    evu = ev_sub.add_parser("imagenav-uncertainty",
                            help="ImageNav: TFDS along nominal and perturbed episodes, AUROC, and its figure")
    evu.add_argument("--policy", default=d.checkpoint)
    evu.add_argument("--json", type=output_file, default=None,
                     help="write the summary here; the figure goes next to it")
    evu.add_argument("--routes", nargs="+", default=list(d.routes))
    evu.add_argument("--perturbations", nargs="+", default=list(d.perturbations), choices=list(PERTURBATIONS))
    evu.add_argument("--window", nargs=2, type=positive_int, default=list(d.window), metavar=("FIRST", "LAST"))
    evu.add_argument("--max-steps", type=positive_int, default=d.max_steps)
    evu.add_argument("--num-candidates", type=positive_int, default=d.num_candidates)
    evu.add_argument("--steps", type=positive_int, default=d.num_inference_steps)
    evu.add_argument("--timestep-spacing", default=d.timestep_spacing, choices=TIMESTEP_SPACINGS,
                     help="where the reverse steps sit among the training timesteps (as eval imagenav's)")
    evu.add_argument("--seed", type=non_negative_int, default=d.seed)
    evu.set_defaults(func=_eval_imagenav_uncertainty)
    return evu



def _eval_imagenav_uncertainty(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.imagenav.study import UncertaintySettings, plot_uncertainty, run_uncertainty_study

    settings = UncertaintySettings(checkpoint=args.policy, routes=tuple(args.routes),
                                   perturbations=tuple(args.perturbations), window=tuple(args.window),
                                   max_steps=args.max_steps, num_candidates=args.num_candidates,
                                   num_inference_steps=args.steps, timestep_spacing=args.timestep_spacing,
                                   seed=args.seed)
    summary, traces = run_uncertainty_study(settings, progress=True)
    if args.json:
        summary["figure"] = str(plot_uncertainty(traces, Path(args.json).with_suffix(".png")))
    write_json(summary, args.json)  # no table for the study: its summary is the output
    return 0
