"""Replay episodes of an ``fpg-gym eval imagenav`` table and record what happens after the first wall contact.

    python tools/trace_imagenav_contacts.py --table docs/results/imagenav_eval_10repeats_unguided.json \\
        --method vint --episodes open-1-0:0 indoor-0-0:0 --json out.json

Each ``ROUTE:J`` is repeat ``J`` of a suite route, replayed with the table's seeds and settings
(:func:`fpg_gym.tasks.imagenav.study.trace_episode`: env seed ``seed_start + 1000 r + J``, the agent seeded as
the runner seeds it). Per episode: the step of the first contact, how many of the steps after it are blocked
(the env stopped the robot at the obstacle), how far the robot moved and turned after it, and whether the replay
is the table's episode (its success, collisions and path length equal the table's to 1e-6 m; the runs are
deterministic on one machine, not across machines: docs/imagenav_results.md).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path


def _parse_episode(text: str) -> tuple[str, int]:
    route, sep, repeat = text.rpartition(":")
    if not sep or not route or not repeat.isdigit():
        raise argparse.ArgumentTypeError(f"expected ROUTE:REPEAT (e.g. open-1-0:0), got {text!r}")
    return route, int(repeat)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--table", required=True, help="an eval imagenav JSON (suite routes) to replay")
    parser.add_argument("--method", required=True, help="its row (vint, nomad, ...)")
    parser.add_argument("--episodes", nargs="+", type=_parse_episode, required=True, help="ROUTE:REPEAT ...")
    parser.add_argument("--json", required=True)
    args = parser.parse_args(argv)

    import numpy as np
    import torch

    from fpg_gym.evaluation.loop import episode_agent_seed
    from fpg_gym.tasks.imagenav.protocol import _load_policies, imagenav_agent, route_topomaps
    from fpg_gym.tasks.imagenav.settings import ImageNavEvalSettings
    from fpg_gym.tasks.imagenav.study import trace_episode

    table = json.loads(Path(args.table).read_text())
    if table.get("route_suite") != "v0":
        parser.error("expected a table of the suite routes (route_suite v0)")
    if args.method not in table["methods"]:
        parser.error(f"no row {args.method!r} in {args.table} (rows: {', '.join(table['methods'])})")
    recorded = table["settings"]
    keep = {k: v for k, v in recorded.items() if k in ImageNavEvalSettings.__dataclass_fields__
            and k not in ("methods", "routes", "backend", "workers", "num_envs")}
    settings = ImageNavEvalSettings(**{**keep, "methods": (args.method,)})
    routes = table["routes"]
    torch.set_num_threads(1)  # the eval's worker processes: one thread each on 2 cores
    policies = _load_policies(settings)
    out = []
    start = time.perf_counter()
    for route, repeat in args.episodes:
        if route not in routes or repeat >= table["repeats"]:
            parser.error(f"{route}:{repeat} is not an episode of {args.table}")
        seed = settings.seed_start + 1000 * routes.index(route) + repeat
        topomaps = route_topomaps([route]) if settings.localization == "learned" else None
        agent = imagenav_agent(settings, args.method, policies, topomaps)
        trace = trace_episode(agent, route, max_steps=settings.max_episode_steps, seed=seed,
                              agent_seed=episode_agent_seed(seed, 0))
        blocked = trace.blocked
        first = int(np.argmax(blocked)) if blocked.any() else None
        after = trace.poses[first + 1:] if first is not None else trace.poses[:0]
        row = table["methods"][args.method]["by_route"][route]
        same = (bool(row["success"][repeat]) == trace.success and int(row["collisions"][repeat]) == trace.collisions
                and abs(row["path_length"][repeat] - trace.path_length) < 1e-6)
        out.append({
            "route": route, "repeat": repeat, "seed": seed, "steps": len(blocked), "success": trace.success,
            "collisions": trace.collisions, "path_length": trace.path_length,
            "first_contact_step": first,
            "steps_after_first_contact": None if first is None else len(blocked) - first - 1,
            "blocked_steps_after_first_contact": None if first is None else int(blocked[first + 1:].sum()),
            "moved_after_first_contact_m": None if first is None else
            float(np.linalg.norm(after[:, :2] - trace.poses[first + 1, :2], axis=1).max()),
            "turned_after_first_contact_rad": None if first is None else float(np.ptp(np.unwrap(after[:, 2]))),
            "replays_the_table_episode": same,
        })
    result = {"command": "python " + " ".join(shlex.quote(a) for a in sys.argv),
              "table": args.table, "method": args.method, "checkpoint_sha256": table["checkpoint_sha256"],
              "settings": {k: v for k, v in recorded.items() if k in keep or k.endswith("_sha256")},
              "seconds": time.perf_counter() - start,
              "episodes": out}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    for e in out:
        print(f"{e['route']}:{e['repeat']} success {e['success']} contacts {e['collisions']} first contact at step "
              f"{e['first_contact_step']} of {e['steps']}, blocked after it {e['blocked_steps_after_first_contact']}"
              f" of {e['steps_after_first_contact']}, moved {e['moved_after_first_contact_m']} m; "
              f"replays the table's episode: {e['replays_the_table_episode']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
