"""``fpg-gym study guidance --env maze2d|pusht|imagenav``: the guidance-strength studies (gamma swept per method).

maze2d: TSDF guidance, per step rule (:mod:`fpg_gym.tasks.maze2d.study`); pusht: a keep-out disc for the pusher
(:mod:`fpg_gym.tasks.pusht.study`); imagenav: depth-clearance guidance, closed loop
(:mod:`fpg_gym.tasks.imagenav.guidance_study`).
"""

from __future__ import annotations

import argparse

from fpg_gym.cli.args import non_negative_int, output_file, positive_float, positive_int
from fpg_gym.cli.output import plot_path, save_json

__all__ = ["add_parser"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    from fpg_gym.tasks.imagenav.settings import CLEARANCE_METHODS, TIMESTEP_SPACINGS, ClearanceStudySettings
    from fpg_gym.tasks.maze2d.settings import GUIDED_METHODS, VALIDATION_SEED_END, GuidanceStudySettings
    from fpg_gym.tasks.pusht.settings import (
        KEEP_OUT_METHODS,
        PUSHT_TEST_SEED_START,
        PUSHT_VALIDATION_SEEDS,
        KeepOutStudySettings,
    )

    d = GuidanceStudySettings()
    p = KeepOutStudySettings()
    c = ClearanceStudySettings()
    st = sub.add_parser("study", help="studies outside the tables (the guidance-strength sweep)")
    st_sub = st.add_subparsers(dest="study", required=True)
    g = st_sub.add_parser(
        "guidance", help="sweep gamma for the guided methods: maze2d (TSDF guidance; stable and paper-literal "
                         "step; collision vs path length and Fisher drift), pusht (a keep-out disc for the "
                         "pusher; score vs violations) or imagenav (depth clearance, closed loop; success vs "
                         "collisions), on validation seeds")
    g.add_argument("--env", choices=["maze2d", "pusht", "imagenav"], required=True)
    g.add_argument("--json", type=output_file, default=None,
                   help="write the study here; the Pareto figure goes next to it as <stem>_pareto.png")
    g.add_argument("--checkpoint", default=None,
                   help=f"default: {d.checkpoint} / {p.checkpoint} / {c.checkpoint}")
    g.add_argument("--methods", nargs="+", default=None,
                   choices=sorted(set(GUIDED_METHODS) | {m for m in (*KEEP_OUT_METHODS, *CLEARANCE_METHODS)
                                                         if m != "none"}),
                   help=f"default: maze2d {' '.join(d.methods)}; pusht {' '.join(p.methods)}; imagenav "
                        f"{' '.join(c.methods)}")
    g.add_argument("--gammas", nargs="+", type=positive_float, default=None,
                   help="stable rule: step lengths in env units per reverse step (maze2d: workspace units, "
                        f"default {' '.join(map(str, d.gammas))}; pusht: pixels, default "
                        f"{' '.join(f'{x:g}' for x in p.gammas)}; imagenav: metres, default "
                        f"{' '.join(f'{x:g}' for x in c.gammas)})")
    g.add_argument("--inference-steps", type=positive_int, default=None,
                   help=f"pusht and imagenav: reverse steps per decision (default: the tables', pusht "
                        f"{p.num_inference_steps} DDPM, imagenav {c.num_inference_steps} DDIM)")
    g.add_argument("--test", action="store_true",
                   help="pusht and imagenav: the report, once, at the gamma the validation study chose (exactly "
                        f"one --gammas): pusht test seeds from {PUSHT_TEST_SEED_START} (or --seed-start, a test "
                        "seed); imagenav the route suite")
    g.add_argument("--no-baseline", action="store_true", help="leave out the unguided row")
    g.add_argument("--seed", type=non_negative_int, default=None, help="sampler seed (default 0)")
    g.add_argument("--no-progress", action="store_true")
    maze = g.add_argument_group("maze2d only")
    maze.add_argument("--maps", type=positive_int, default=None, help=f"validation maps (default {d.n_maps})")
    maze.add_argument("--map-seed-start", type=non_negative_int, default=None,
                      help=f"first validation map seed (default {d.map_seed_start}; the range must stay in "
                           f"[{d.map_seed_start}, {VALIDATION_SEED_END}))")
    maze.add_argument("--steps", nargs="+", default=None, choices=["stable", "paper"],
                      help="step rules (docs/sampler.md): stable, and paper (Algorithm 1 literally)")
    maze.add_argument("--paper-gammas", nargs="+", type=positive_float, default=None,
                      help="paper rule: Algorithm 1's gamma")
    maze.add_argument("--closed-loop-maps", type=non_negative_int, default=None,
                      help="also drive fpg/Maze2D-v0 closed loop on this many of the maps (0: open loop only)")
    maze.add_argument("--drift-maps", type=non_negative_int, default=None,
                      help=f"maps for the measured Fisher drift of each row (0: off; default {d.drift_maps})")
    maze.add_argument("--num-envs", type=positive_int, default=None, help=f"maps per batch (default {d.batch_maps})")
    push = g.add_argument_group("pusht only")
    push.add_argument("--episodes", type=positive_int, default=None,
                      help=f"validation episodes per row (default {p.episodes})")
    push.add_argument("--seed-start", type=non_negative_int, default=None,
                      help=f"first reset seed (default {p.seed_start}; validation seeds "
                           f"{PUSHT_VALIDATION_SEEDS[0]}..{PUSHT_VALIDATION_SEEDS[1]})")
    push.add_argument("--keep-out", nargs=3, type=float, default=None, metavar=("X", "Y", "R"),
                      help=f"the keep-out disc in pixels (default {p.keep_out_center[0]:g} "
                           f"{p.keep_out_center[1]:g} {p.keep_out_radius:g})")
    nav = g.add_argument_group("imagenav only")
    nav.add_argument("--routes", type=positive_int, default=None,
                     help=f"validation routes val-0.. (default {c.routes}; a --test run takes the route suite)")
    nav.add_argument("--repeats", type=positive_int, default=None,
                     help=f"episodes per route (default {c.repeats})")
    nav.add_argument("--workers", type=positive_int, default=None,
                     help="worker processes (default: one per env, at most the cores)")
    nav.add_argument("--max-episode-steps", type=positive_int, default=None,
                     help=f"episode time limit (default {c.max_episode_steps}, the table's)")
    nav.add_argument("--timestep-spacing", default=None, choices=TIMESTEP_SPACINGS,
                     help=f"where the reverse steps sit among the training timesteps (default {c.timestep_spacing}, "
                          "the table's; leading: the studies run before the spacing probe)")
    g.set_defaults(func=_study_guidance)


_MAZE_ONLY = ("maps", "map_seed_start", "steps", "paper_gammas", "closed_loop_maps", "drift_maps", "num_envs")
_PUSHT_ONLY = ("episodes", "seed_start", "keep_out")
_IMAGENAV_ONLY = ("routes", "repeats", "workers", "max_episode_steps", "timestep_spacing")
#: per env, the options it does not take
_REFUSED = {"maze2d": (*_PUSHT_ONLY, *_IMAGENAV_ONLY, "test", "inference_steps"),
            "pusht": (*_MAZE_ONLY, *_IMAGENAV_ONLY),
            "imagenav": (*_MAZE_ONLY, *_PUSHT_ONLY)}


def _given(args: argparse.Namespace, names: tuple[str, ...]) -> dict:
    """The options among ``names`` given on the command line (flags: only when set)."""
    return {name: getattr(args, name) for name in names if getattr(args, name) not in (None, False)}


def _study_guidance(args: argparse.Namespace) -> int:
    wrong = [f"--{n.replace('_', '-')}" for n in _REFUSED[args.env] if getattr(args, n) not in (None, False)]
    if args.env == "imagenav" and args.seed is not None:
        wrong.append("--seed")  # the episode seeds drive the agents' streams (docs/seeds.md)
    if wrong:
        raise ValueError(f"{' '.join(wrong)} do not apply to --env {args.env}")
    common = _given(args, ("checkpoint", "methods", "gammas", "seed"))
    common = {k: tuple(v) if isinstance(v, list) else v for k, v in common.items()}
    if args.env == "pusht":
        return _study_pusht(args, common)
    if args.env == "imagenav":
        return _study_imagenav(args, common)
    from fpg_gym.tasks.maze2d.study import GuidanceStudySettings, format_study, plot_pareto, run_guidance_study

    given = _given(args, _MAZE_ONLY)
    names = {"maps": "n_maps", "num_envs": "batch_maps"}
    settings = GuidanceStudySettings(**common, baseline=not args.no_baseline,
                                     **{names.get(k, k): tuple(v) if isinstance(v, list) else v
                                        for k, v in given.items()})
    return _write(args, run_guidance_study(settings, progress=not args.no_progress), plot_pareto, format_study)


def _study_pusht(args: argparse.Namespace, common: dict) -> int:
    from fpg_gym.tasks.pusht.study import (
        KeepOutStudySettings,
        format_keep_out_study,
        plot_keep_out_pareto,
        run_keep_out_study,
    )

    given = _given(args, (*_PUSHT_ONLY, "test", "inference_steps"))
    if "keep_out" in given:
        x, y, r = given.pop("keep_out")
        given.update(keep_out_center=(x, y), keep_out_radius=r)
    if "inference_steps" in given:
        given["num_inference_steps"] = given.pop("inference_steps")
    if "seed" in common:
        common["sampler_seed"] = common.pop("seed")
    if given.pop("test", False):
        from fpg_gym.tasks.pusht.settings import PUSHT_TEST_SEED_START

        given.update(seed_range="test")
        given.setdefault("seed_start", PUSHT_TEST_SEED_START)
    settings = KeepOutStudySettings(**common, **given, baseline=not args.no_baseline)
    return _write(args, run_keep_out_study(settings, progress=not args.no_progress), plot_keep_out_pareto,
                  format_keep_out_study)


def _study_imagenav(args: argparse.Namespace, common: dict) -> int:
    from fpg_gym.tasks.imagenav.guidance_study import (
        ClearanceStudySettings,
        format_clearance_study,
        plot_clearance_pareto,
        run_clearance_study,
    )

    given = _given(args, _IMAGENAV_ONLY)
    if args.inference_steps is not None:
        given["num_inference_steps"] = args.inference_steps
    if args.test:
        if args.routes is not None:
            raise ValueError("--routes picks validation routes; a --test run takes the whole route suite")
        given["seed_range"] = "test"
    settings = ClearanceStudySettings(**common, **given, baseline=not args.no_baseline)
    return _write(args, run_clearance_study(settings, progress=not args.no_progress), plot_clearance_pareto,
                  format_clearance_study)


def _write(args: argparse.Namespace, study: dict, plot, format_text) -> int:
    """The study's Pareto figure (<json stem>_pareto.png) and JSON, then its text table."""
    figure = plot_path(args.json, "pareto")
    if figure is not None:
        study["figure"] = str(plot(study, figure))
    save_json(study, args.json)
    print(format_text(study))
    return 0
