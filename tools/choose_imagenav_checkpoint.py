"""Choose an ImageNav checkpoint on the validation routes, from one ``fpg-gym eval imagenav`` run each.

    fpg-gym eval imagenav --policy runs/nomad_v2/checkpoints/step_018000 --route-set validation \
        --validation-routes 16 --repeats 3 --methods nomad --json val_step_018000.json   # the same for each candidate
    python tools/choose_imagenav_checkpoint.py --json docs/results/imagenav_checkpoint_choice.json \
        val_step_018000.json val_step_024000.json

The first eval is the incumbent (the checkpoint shipped now). The rule, fixed before the later candidates were
evaluated, is this: a later candidate replaces the incumbent only if its ``nomad`` success rate is higher and its
collisions per episode are not higher. Among several such candidates, the highest success wins, and on a tie the
one listed first. Every eval must be of the ``nomad`` row on the validation routes (``--route-set validation``),
with the same routes, repeats and seeds, because this is a choice. The JSON records each candidate with its
sha256, the rule and the chosen sha256. Where the eval holds its episodes (``by_route``), a row also says where
the collisions are, outside the rule: ``collision_episodes``, the fraction of episodes with at least one
collision, and ``capped_episodes``, the fraction that ended at the env's collision cap (``max_collisions``,
``collision_cap``), with the share of all collisions those hold (``collisions_in_capped``).

A candidate is a checkpoint with the sampler settings of its eval (``sampler``: scheduler, steps and any
``sampler_overrides``, e.g. ``--timestep-spacing trailing``), so the same rule also chooses between samplers of one
checkpoint; the JSON records the chosen sampler (``chosen_sampler``).

``--incumbent-from CHOICE.json`` takes the incumbent's row from an earlier choice JSON of this tool (its chosen
row, the checkpoint shipped since) instead of evaluating it again; every eval given is then a candidate::

    python tools/choose_imagenav_checkpoint.py --incumbent-from docs/results/imagenav_checkpoint_choice_v3.json \
        --json docs/results/imagenav_checkpoint_choice_v4.json val_nomad_v4_step_012000.json

``--method vint`` applies the same rule to the ViNT-style baseline: every eval must then hold a ``vint`` row, and
the candidate is the eval's ``--regression-policy``::

    fpg-gym eval imagenav --regression-policy runs/vint_v3/checkpoints/step_003000 --route-set validation \
        --validation-routes 16 --repeats 3 --methods vint --json val_vint_step_003000.json
    python tools/choose_imagenav_checkpoint.py --method vint --json choice.json val_vint_v2.json val_vint_*.json
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

RULE = ("a later candidate replaces the first (the incumbent) only if its success rate is higher and its collisions "
        "per episode are not higher; among such candidates the highest success, ties: the one listed first")


METHODS = {"nomad": "checkpoint", "vint": "regression_checkpoint"}  # method row -> the settings key of its checkpoint


def candidate_row(path: Path, method: str = "nomad") -> dict:
    """One candidate's row from its eval JSON; refuses anything but a ``method`` run on the validation routes."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    table = json.loads(path.read_text())
    settings = table["settings"]
    if settings.get("route_set") != "validation":
        raise ValueError(f"{path}: expected an eval on --route-set validation, got {settings.get('route_set')!r}")
    if method not in table["methods"]:
        raise ValueError(f"{path}: expected a {method!r} row, got {sorted(table['methods'])}")
    overall = table["methods"][method]["overall"]
    key = METHODS[method]
    step = re.search(r"step_(\d+)", str(settings[key]))
    row = {"candidate": settings[key], "candidate_sha256": settings[f"{key}_sha256"],
           "train_step": int(step.group(1)) if step else None,
           "success_rate": overall["success"]["mean"], "success_rate_ci": overall["success"]["ci"],
           "collisions": overall["collisions"]["mean"], "collisions_ci": overall["collisions"]["ci"],
           "episodes": overall["success"]["n"], "routes": table["routes"], "repeats": table["repeats"],
           "seeds": table["seeds"], "eval_json": path.name,
           "sampler": {"scheduler": settings.get("scheduler"),
                       "num_inference_steps": settings.get("num_inference_steps"),
                       # evals before the spacing probe recorded none: they ran diffusers' default
                       "timestep_spacing": settings.get("timestep_spacing", "leading"),
                       **settings.get("sampler_overrides", {})}}
    if "by_route" in table["methods"][method]:
        row.update(collision_structure(table["methods"][method]["by_route"], env_collision_cap()))
    return row


def collision_structure(by_route: dict, cap: int) -> dict:
    """Where one row's collisions are: episodes with any, episodes ended at the ``cap``, and those's share of all."""
    counts = [float(c) for route in sorted(by_route) for c in by_route[route]["collisions"]]
    if not counts:
        raise ValueError("expected at least one episode in by_route, got none")
    capped = [c for c in counts if c >= cap]
    return {"collision_cap": cap, "collision_episodes": sum(c > 0 for c in counts) / len(counts),
            "capped_episodes": len(capped) / len(counts),
            "collisions_in_capped": sum(capped) / sum(counts) if sum(counts) else 0.0}


def env_collision_cap() -> int:
    """``fpg/ImageNav-v0``'s default ``max_collisions`` (the evaluation does not change it)."""
    import inspect

    from fpg_gym.tasks.imagenav.env import ImageNavEnv

    return int(inspect.signature(ImageNavEnv.__init__).parameters["max_collisions"].default)


def choose(rows: list[dict]) -> dict:
    """The chosen row by :data:`RULE` (``rows[0]`` is the incumbent)."""
    if len(rows) < 2:
        raise ValueError(f"expected an incumbent and at least one candidate, got {len(rows)} eval(s)")
    incumbent = rows[0]
    for row in rows[1:]:
        if (row["routes"], row["repeats"], row["seeds"]) != (incumbent["routes"], incumbent["repeats"],
                                                             incumbent["seeds"]):
            raise ValueError(f"{row['eval_json']}: routes, repeats or seeds differ from {incumbent['eval_json']}")
    better = [row for row in rows[1:] if row["success_rate"] > incumbent["success_rate"]
              and row["collisions"] <= incumbent["collisions"]]
    if not better:
        return incumbent
    best = max(row["success_rate"] for row in better)
    return next(row for row in better if row["success_rate"] == best)


def incumbent_row(choice_json: Path, method: str) -> dict:
    """The chosen row of an earlier choice JSON of this tool (for ``method``), marked as taken from it."""
    earlier = json.loads(choice_json.read_text())
    if earlier.get("method") != method:
        raise ValueError(f"{choice_json}: expected a choice by the {method!r} row, got {earlier.get('method')!r}")
    sampler = earlier.get("chosen_sampler")  # None in the choices made before rows recorded their sampler
    row = next((r for r in earlier["rows"] if r["candidate_sha256"] == earlier["chosen_sha256"]
                and (sampler is None or r.get("sampler") == sampler)), None)
    if row is None:
        raise ValueError(f"{choice_json}: no row has the chosen sha256 {earlier['chosen_sha256']}")
    return {**row, "from_choice_json": choice_json.name}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("evals", nargs="+", type=Path,
                        help="eval JSONs, the incumbent's first (with --incumbent-from: all candidates)")
    parser.add_argument("--incumbent-from", type=Path, default=None,
                        help="an earlier choice JSON of this tool: its chosen row is the incumbent")
    parser.add_argument("--json", required=True, type=Path, help="output JSON (refuses to overwrite without --force)")
    parser.add_argument("--method", choices=sorted(METHODS), default="nomad",
                        help="the row to choose by: nomad (the diffusion checkpoint, --policy) or vint (the "
                             "regression baseline, --regression-policy)")
    parser.add_argument("--force", action="store_true")
    args = parser.parse_args(argv)
    if args.json.exists() and not args.force:
        parser.error(f"{args.json} exists; pass --force to replace it")
    rows = [candidate_row(path, args.method) for path in args.evals]
    if args.incumbent_from is not None:
        rows.insert(0, incumbent_row(args.incumbent_from, args.method))
    chosen = choose(rows)
    out = {"command": "python tools/choose_imagenav_checkpoint.py " + " ".join(sys.argv[1:] if argv is None else argv),
           "method": args.method, "rule": RULE, "rows": rows, "chosen": chosen["candidate"],
           "chosen_sha256": chosen["candidate_sha256"], "chosen_sampler": chosen.get("sampler")}
    args.json.write_text(json.dumps(out, indent=1) + "\n")
    print(f"chosen: {chosen['candidate']} (success {chosen['success_rate']:.3f}, "
          f"collisions {chosen['collisions']:.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
