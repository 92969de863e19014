"""``fpg-gym study guidance --env maze2d``: the guidance-strength study (gamma swept per method and step rule)."""

from __future__ import annotations

import argparse

from fpg_gym.cli.args import non_negative_int, output_file, positive_float, positive_int
from fpg_gym.cli.output import plot_path, save_json

__all__ = ["add_parser"]


def add_parser(sub: argparse._SubParsersAction) -> None:
    from fpg_gym.tasks.maze2d.settings import GUIDED_METHODS, VALIDATION_SEED_END, GuidanceStudySettings

    d = GuidanceStudySettings()
    st = sub.add_parser("study", help="studies outside the tables (the guidance-strength sweep)")
    st_sub = st.add_subparsers(dest="study", required=True)
    g = st_sub.add_parser(
        "guidance", help="sweep gamma for the guided methods with the stable and the paper-literal step; "
                         "collision vs path length (and vs Fisher drift) on validation maps")
    g.add_argument("--env", choices=["maze2d"], required=True)
    g.add_argument("--json", type=output_file, default=None,
                   help="write the study here; the Pareto figure goes next to it as <stem>_pareto.png")
    g.add_argument("--checkpoint", default=d.checkpoint)
    g.add_argument("--maps", type=positive_int, default=d.n_maps, help="validation maps (open loop)")
    g.add_argument("--map-seed-start", type=non_negative_int, default=d.map_seed_start,
                   help=f"first validation map seed (the range must stay in "
                        f"[{d.map_seed_start}, {VALIDATION_SEED_END}))")
    g.add_argument("--methods", nargs="+", default=list(d.methods), choices=list(GUIDED_METHODS))
    g.add_argument("--steps", nargs="+", default=list(d.steps), choices=["stable", "paper"],
                   help="step rules (docs/sampler.md): stable, and paper (Algorithm 1 literally)")
    g.add_argument("--gammas", nargs="+", type=positive_float, default=list(d.gammas),
                   help="stable rule: step lengths in workspace units per reverse step")
    g.add_argument("--paper-gammas", nargs="+", type=positive_float, default=list(d.paper_gammas),
                   help="paper rule: Algorithm 1's gamma")
    g.add_argument("--no-baseline", action="store_true", help="leave out the unguided row")
    g.add_argument("--closed-loop-maps", type=non_negative_int, default=d.closed_loop_maps,
                   help="also drive fpg/Maze2D-v0 closed loop on this many of the maps (0: open loop only)")
    g.add_argument("--drift-maps", type=non_negative_int, default=d.drift_maps,
                   help="maps for the measured Fisher drift of each row (0: off)")
    g.add_argument("--num-envs", type=positive_int, default=d.batch_maps, help="maps per batch")
    g.add_argument("--seed", type=non_negative_int, default=d.seed)
    g.add_argument("--no-progress", action="store_true")
    g.set_defaults(func=_study_guidance)


def _study_guidance(args: argparse.Namespace) -> int:
    from fpg_gym.tasks.maze2d.study import GuidanceStudySettings, format_study, plot_pareto, run_guidance_study

    settings = GuidanceStudySettings(
        checkpoint=args.checkpoint, n_maps=args.maps, map_seed_start=args.map_seed_start,
        methods=tuple(args.methods), steps=tuple(args.steps), gammas=tuple(args.gammas),
        paper_gammas=tuple(args.paper_gammas), baseline=not args.no_baseline,
        closed_loop_maps=args.closed_loop_maps, drift_maps=args.drift_maps, batch_maps=args.num_envs,
        seed=args.seed,
    )
    study = run_guidance_study(settings, progress=not args.no_progress)
    figure = plot_path(args.json, "pareto")
    if figure is not None:
        study["figure"] = str(plot_pareto(study, figure))
    save_json(study, args.json)
    print(format_study(study))
    return 0
