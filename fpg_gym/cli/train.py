"""``fpg-gym train maze2d|pusht|imagenav``: train a policy on collected expert data (resumable)."""

from __future__ import annotations

import argparse

from fpg_gym.cli.args import existing_path, non_negative_int, output_dir, positive_float, positive_int
from fpg_gym.cli.output import write_json

__all__ = ["TRAIN_DEFAULTS", "add_parser", "run"]

#: defaults of ``fpg-gym train``, by env (and kind): the shipped checkpoints' training settings (their model cards in
#: policies/builtin/*/README.md). builtin:maze2d (v5) is the maze2d run (20,000 steps) resumed with ``--steps 32000
#: --resume`` and shipped at its step 32,000, chosen on validation maps; builtin:imagenav is the imagenav run's
#: (a 24,000-step schedule) last checkpoint, chosen over its step 18,000 on validation routes.
TRAIN_DEFAULTS: dict[str, dict[str, float | int]] = {
    "maze2d": {"steps": 20000, "batch_size": 64, "lr": 1e-3, "warmup_steps": 200},
    "pusht": {"steps": 7000, "batch_size": 256, "lr": 1e-3, "warmup_steps": 300, "save_every": 500},
    "imagenav/diffusion": {"steps": 24000, "batch_size": 64, "lr": 5e-4},
    "imagenav/regression": {"steps": 3000, "batch_size": 64, "lr": 5e-4},
}


def add_parser(sub: argparse._SubParsersAction) -> None:
    train = sub.add_parser("train", help="train a diffusion policy on expert data")
    train.add_argument("env", choices=["maze2d", "pusht", "imagenav"])
    train.add_argument("--data", type=existing_path, required=True,
                       help="collected data (pusht also takes DP's pusht_cchi_v7_replay.zarr)")
    train.add_argument("--out", type=output_dir, required=True)
    train.add_argument("--steps", type=positive_int, default=None,
                       help="default: maze2d 20000, pusht 7000 and imagenav 24000 / regression 3000 (the shipped "
                            "runs'; builtin:maze2d is the maze2d run resumed with --steps 32000, builtin:imagenav "
                            "the imagenav run's last step, 24000)")
    train.add_argument("--batch-size", type=positive_int, default=None, help="default: maze2d 64, pusht 256")
    train.add_argument("--lr", type=positive_float, default=None,
                       help="default: the shipped run's (maze2d, pusht 1e-3; imagenav 5e-4)")
    train.add_argument("--warmup-steps", type=non_negative_int, default=None, help="default: maze2d 200, pusht 300")
    train.add_argument("--seed", type=non_negative_int, default=0)
    train.add_argument("--keep-every", type=non_negative_int, default=0,
                       help="also keep the EMA checkpoint every N steps in --out/checkpoints/step_NNNNNN "
                            "(0: only the latest, which each save replaces)")
    train.add_argument("--resume", action="store_true", help="continue the run in --out (its trainer_state.pt)")
    train.add_argument("--force", action="store_true",
                       help="start over in an --out folder that already holds a checkpoint (it is replaced)")
    train.add_argument("--kind", default="diffusion", choices=["diffusion", "regression"],
                       help="imagenav: NoMaD-style diffusion or the ViNT-style regression baseline")
    train.add_argument("--encoder", default="small", choices=["small", "efficientnet_b0"], help="imagenav encoder")
    train.add_argument("--target-windows", default="expert", choices=["expert", "all"],
                       help="imagenav: train on frames whose next 8 actions are the expert's own (expert, the "
                            "default) or on every frame, injected-noise bursts in the targets included (all, v1)")
    train.add_argument("--goal-mask-prob", type=float, default=None,
                       help="imagenav: probability of hiding the goal in a training window (default: NoMaD's 0.5 "
                            "for diffusion, 0 for regression)")
    train.add_argument("--prediction", default=None, choices=["epsilon", "sample"],
                       help="imagenav diffusion: what the U-Net outputs, the noise (epsilon, NoMaD's, the default) "
                            "or the clean waypoint chunk (sample)")
    train.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from fpg_gym.policies.training import check_run_folder

    if args.resume and args.force:
        raise ValueError("--resume continues the run in --out and --force replaces it: give one of them")
    if args.goal_mask_prob is not None and args.env != "imagenav":
        raise ValueError(f"--goal-mask-prob applies only to imagenav, not {args.env}")
    if args.prediction is not None and (args.env != "imagenav" or args.kind != "diffusion"):
        raise ValueError(f"--prediction applies only to imagenav --kind diffusion, not {args.env} --kind {args.kind}")
    check_run_folder(args.out, args.resume, args.force)  # before any data is loaded
    if args.env == "imagenav":
        from fpg_gym.tasks.imagenav.train import ImageNavTrainConfig, train_imagenav

        given = {k: getattr(args, k) for k in ("steps", "batch_size", "lr", "warmup_steps")
                 if getattr(args, k) is not None}
        cfg = ImageNavTrainConfig(kind=args.kind, encoder=args.encoder, seed=args.seed, overwrite=args.force,
                                  keep_every=args.keep_every, target_windows=args.target_windows,
                                  goal_mask_prob=args.goal_mask_prob,
                                  policy={} if args.prediction is None else {"prediction": args.prediction},
                                  **{**TRAIN_DEFAULTS[f"imagenav/{args.kind}"], **given})
        summary = train_imagenav(args.data, args.out, cfg, resume=args.resume, progress=True)
        write_json(summary)
        return 0
    from fpg_gym.policies.training import TrainConfig

    given = {k: getattr(args, k) for k in ("steps", "batch_size", "lr", "warmup_steps") if getattr(args, k) is not None}
    cfg = TrainConfig(**{**TRAIN_DEFAULTS[args.env], **given, "seed": args.seed, "overwrite": args.force,
                         "keep_every": args.keep_every})
    if args.env == "pusht":
        from fpg_gym.tasks.pusht.train import train_pusht

        summary = train_pusht(args.data, args.out, cfg, resume=args.resume, progress=True)
    else:
        from fpg_gym.tasks.maze2d.train import train_maze2d

        summary = train_maze2d(args.data, args.out, cfg, resume=args.resume, progress=True)
    write_json(summary)
    return 0
