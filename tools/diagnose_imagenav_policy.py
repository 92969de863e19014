"""Probe what limits an ImageNav policy, offline on held-out frames and closed loop on validation routes.

    python tools/diagnose_imagenav_policy.py --data val.zarr --train-data train.zarr --json out.json

Offline (``--data``, a store collected with ``--seed-start`` in the validation range, docs/seeds.md): on
``--frames`` frames drawn once among those whose next 8 actions are the expert's own (no injected noise in the
target; ``windows_with_injected_noise`` is the fraction of frames left out), each with a goal ``d ~ U{0..20}``
frames ahead (unmasked, as in training), the waypoint error in metres against the expert's future poses:

* ``ade``: mean over the 8 waypoints of the distance to the target waypoint, averaged over the K samples;
* ``min_ade``: the same for the best of the K samples (does the policy put mass near the expert at all?);
* ``exec_err``: distance between the executed waypoint (``waypoint_action``) of a sample and of the target;
* ``mean_ade`` / ``mean_exec_err``: the same for the mean of the K samples (what a blend with equal weights
  executes: is the sample scatter the error, or the learned mean?);
* the ViNT-style regression model's ``ade`` / ``exec_err`` and a standing-still chunk's, for scale.

The same on ``--train-data`` frames (over- or under-fitting). Closed loop (``--closed-loop``): rows of
``fpg-gym eval imagenav`` on the validation routes ``val-0 ..`` (``--route-set validation``), each changing one
thing: localisation (learned / oracle), sampler (DDIM-4 / DDPM-10, DDIM-4 starting at the noisiest timestep:
``FPGConfig.timestep_spacing="trailing"``), executed waypoint index, the sampler's noise drawn once per episode
instead of at every decision (``FPGConfig.noise_per``). Offline, the samplers are DDIM-4 and DDPM-10 (diffusers'
default ``"leading"`` spacing) and DDIM-4 with ``"trailing"`` spacing. With ``--reuse-closed-loop`` as
well, only the ``--probes`` named are run and the earlier JSON's other closed-loop rows are copied (the JSON lists
which).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

#: closed-loop probe -> (eval imagenav settings changed, executed waypoint index or None)
PROBES: dict = {
    "vint, learned localisation": ({"methods": ("vint",)}, None),
    "vint, oracle localisation": ({"methods": ("vint",), "localization": "oracle"}, None),
    "nomad, published (DDIM-4, waypoint 2, learned)": ({"methods": ("nomad",)}, None),
    "nomad, oracle localisation": ({"methods": ("nomad",), "localization": "oracle"}, None),
    "nomad, DDPM-10": ({"methods": ("nomad",), "scheduler": "ddpm", "num_inference_steps": 10}, None),
    "nomad, waypoint 4": ({"methods": ("nomad",)}, 4),
    "nomad, noise drawn once per episode": ({"methods": ("nomad",), "sampler_overrides": {"noise_per": "episode"}},
                                            None),
    "nomad, DDIM-4 trailing spacing": ({"methods": ("nomad",), "sampler_overrides": {"timestep_spacing": "trailing"}},
                                       None),
}
SAMPLERS = {"DDIM-4": {"scheduler": "ddim", "num_inference_steps": 4, "timestep_spacing": "leading"},
            "DDPM-10": {"scheduler": "ddpm", "num_inference_steps": 10, "timestep_spacing": "leading"},
            "DDIM-4 trailing": {"scheduler": "ddim", "num_inference_steps": 4, "timestep_spacing": "trailing"}}


def offline_errors(policies: dict, store: str, frames: int, num_candidates: int, seed: int) -> dict:
    """The offline waypoint errors of every policy on ``frames`` windows of ``store``."""
    import numpy as np
    import torch

    from fpg_gym.tasks.imagenav.policy import imagenav_sampler_config
    from fpg_gym.tasks.imagenav.train import ImageNavWindows, load_imagenav_store
    from fpg_gym.wrappers import FPGPolicyWrapper

    diffusion, regression = policies["diffusion"], policies["regression"]
    pcfg = diffusion.config
    replay = load_imagenav_store(store)
    windows = ImageNavWindows(replay, pcfg.context_size, pcfg.horizon, 20, pcfg.waypoint_spacing, 0.0,
                              target_windows="expert")  # targets without injected noise: what should be predicted
    rng = np.random.default_rng(seed)
    t = np.sort(rng.choice(windows.frames, size=min(frames, len(windows)), replace=False))
    d = rng.integers(0, 21, size=len(t))
    batch = windows.batch_at(t, d, np.zeros(len(t), dtype=bool))
    target = torch.cumsum(batch.deltas.double() * pcfg.waypoint_spacing, dim=1)  # (N, H, 2) metres
    target_exec = diffusion.waypoint_action(target)  # (N, 2)
    obs = {"image": batch.frames[:, -1].numpy(), "context": batch.frames[:, :-1].numpy(),
           pcfg.goal_key: batch.goal.numpy()}

    def summary(values: np.ndarray) -> dict:
        return {"mean": float(values.mean()), "median": float(np.median(values)),
                "sem": float(values.std(ddof=1) / np.sqrt(len(values)))}

    noisy = 1.0 - len(windows) / replay.n_frames
    out: dict = {"frames": int(len(t)), "windows_with_injected_noise": noisy, "stationary": {
        "ade": summary(target.norm(dim=-1).mean(1).numpy()),
        "exec_err": summary(target_exec.norm(dim=-1).numpy())}}
    for name, overrides in SAMPLERS.items():
        config = imagenav_sampler_config(diffusion, num_candidates=num_candidates, blending="first", seed=seed,
                                         tail_steps=0, **overrides)
        agent = FPGPolicyWrapper(diffusion, None, config)
        candidates = []
        for first in range(0, len(t), 64):
            part = {k: v[first:first + 64] for k, v in obs.items()}
            agent.reset(len(part["image"]))
            agent.predict(part)
            candidates.extend(dec.candidates for dec in agent.last_decisions)
        cand = torch.as_tensor(np.stack(candidates))  # (N, K, H, 2) metres
        err = (cand - target[:, None]).norm(dim=-1).mean(-1)  # (N, K)
        execs = diffusion.waypoint_action(cand.reshape(-1, *cand.shape[2:])).reshape(len(t), -1, 2)
        exec_err = (execs - target_exec[:, None]).norm(dim=-1)  # (N, K)
        spread = (execs - execs.mean(1, keepdim=True)).norm(dim=-1).mean(1)
        mean_chunk = cand.mean(1)  # (N, H, 2) the equal-weight blend of the K samples
        out[f"diffusion {name}"] = {"ade": summary(err.mean(1).numpy()), "min_ade": summary(err.min(1).values.numpy()),
                                    "exec_err": summary(exec_err.mean(1).numpy()),
                                    "exec_spread": summary(spread.numpy()),
                                    "mean_ade": summary((mean_chunk - target).norm(dim=-1).mean(1).numpy()),
                                    "mean_exec_err": summary((diffusion.waypoint_action(mean_chunk) - target_exec)
                                                             .norm(dim=-1).numpy())}
    with torch.no_grad():
        deltas, _ = regression(batch.frames, batch.goal)
    positions = torch.cumsum(deltas.clamp(-1, 1).double() * pcfg.waypoint_spacing, dim=1)
    out["regression"] = {"ade": summary((positions - target).norm(dim=-1).mean(1).numpy()),
                         "exec_err": summary((regression.waypoint_action(positions) - target_exec)
                                             .norm(dim=-1).numpy())}
    return out


def closed_loop(args: argparse.Namespace, policies: dict) -> dict:
    """Rows of the ImageNav protocol on validation routes, each changing one setting."""
    import copy

    from fpg_gym.tasks.imagenav.protocol import run_imagenav_eval
    from fpg_gym.tasks.imagenav.settings import ImageNavEvalSettings

    base = {"checkpoint": args.checkpoint, "regression_checkpoint": args.regression_checkpoint,
            "route_set": "validation", "validation_routes": args.routes, "repeats": args.repeats,
            "backend": "processes", "workers": args.workers, "num_envs": args.workers}
    probes = PROBES
    if args.probes:
        probes = {name: PROBES[name] for name in args.probes}
    rows = {}
    for name, (changes, waypoint_index) in probes.items():
        settings = ImageNavEvalSettings(**{**base, **changes})
        run_policies = dict(policies)
        if waypoint_index is not None:
            run_policies["diffusion"] = copy.deepcopy(policies["diffusion"])
            run_policies["diffusion"].config.waypoint_index = waypoint_index
        start = time.perf_counter()
        table = run_imagenav_eval(settings, policies=run_policies, progress=False)
        (row,) = table["methods"].values()
        rows[name] = {"settings": {k: v for k, v in changes.items() if k != "methods"},
                      "waypoint_index": waypoint_index or policies["diffusion"].config.waypoint_index,
                      "success": row["overall"]["success"], "collisions": row["overall"]["collisions"],
                      "spl": row["overall"]["spl"], "n": row["overall"]["n"],
                      "wall_time_s": time.perf_counter() - start}
        print(f"{name}: SR {row['overall']['success']['mean']:.3f} "
              f"coll {row['overall']['collisions']['mean']:.2f}", file=sys.stderr, flush=True)
    return rows


def merge_closed_loop(earlier: dict, run_now: dict) -> tuple[dict, list[str]]:
    """The earlier rows (in their order) with the rows run now added or replacing; and the names copied."""
    copied = [name for name in earlier if name not in run_now]
    merged = {name: run_now.get(name, earlier[name]) for name in earlier}
    merged.update({name: row for name, row in run_now.items() if name not in merged})
    return merged, copied


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint", default="builtin:imagenav")
    parser.add_argument("--regression-checkpoint", default="builtin:imagenav_vint")
    parser.add_argument("--data", required=True, help="held-out store (validation seeds)")
    parser.add_argument("--train-data", default=None, help="the training store (its first --frames windows' draw)")
    parser.add_argument("--frames", type=int, default=512)
    parser.add_argument("--num-candidates", type=int, default=8)
    parser.add_argument("--closed-loop", action="store_true")
    parser.add_argument("--routes", type=int, default=16, help="validation routes val-0 .. val-N-1")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--probes", nargs="+", default=None, choices=list(PROBES),
                        help="the closed-loop probes to run (default: all)")
    parser.add_argument("--reuse-closed-loop", default=None,
                        help="copy the closed-loop rows of an earlier JSON of this tool (same checkpoints' sha256 "
                             "required) instead of running them again; with --closed-loop, those not named by "
                             "--probes; the JSON says which")
    parser.add_argument("--json", required=True)
    args = parser.parse_args(argv)

    import torch

    from fpg_gym.core.jsonio import write_json_file
    from fpg_gym.policies import checkpoint_sha256, load_policy
    from fpg_gym.tasks.imagenav.routes import VALIDATION_SEED_START

    torch.set_num_threads(1)
    policies = {"diffusion": load_policy(args.checkpoint), "regression": load_policy(args.regression_checkpoint)}
    start = time.perf_counter()
    result: dict = {
        "command": shlex.join(["python", "tools/diagnose_imagenav_policy.py",
                               *(argv if argv is not None else sys.argv[1:])]),
        "checkpoint": args.checkpoint, "regression_checkpoint": args.regression_checkpoint,
        "checkpoint_sha256": {"diffusion": checkpoint_sha256(args.checkpoint),
                              "regression": checkpoint_sha256(args.regression_checkpoint)},
        "regression_checkpoint_sha256": checkpoint_sha256(args.regression_checkpoint),
        "validation_seed_start": VALIDATION_SEED_START,
        "offline": {"held_out": offline_errors(policies, args.data, args.frames, args.num_candidates, 0)},
    }
    if args.train_data:
        result["offline"]["training"] = offline_errors(policies, args.train_data, args.frames,
                                                       args.num_candidates, 0)
    earlier = None
    if args.reuse_closed_loop:
        earlier = json.loads(Path(args.reuse_closed_loop).read_text())
        if earlier["checkpoint_sha256"] != result["checkpoint_sha256"]:
            parser.error(f"{args.reuse_closed_loop} was measured on other checkpoints: {earlier['checkpoint_sha256']}")
    run_rows = closed_loop(args, policies) if args.closed_loop else None
    if earlier is None:
        if run_rows is not None:
            result["closed_loop"] = run_rows
    else:
        result["closed_loop_from"] = {"command": earlier["command"], "elapsed_s": earlier["elapsed_s"]}
        if run_rows is None:
            result["closed_loop"] = earlier["closed_loop"]
        else:
            result["closed_loop"], result["closed_loop_from"]["copied_probes"] = merge_closed_loop(
                earlier["closed_loop"], run_rows)
    result["elapsed_s"] = time.perf_counter() - start
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    write_json_file(result, args.json)
    print(json.dumps(result["offline"], indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
