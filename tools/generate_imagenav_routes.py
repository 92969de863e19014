"""One-off generator of the ImageNav route suite v0 (not part of the library).

It drew the start/goal poses frozen in :mod:`fpg_gym.tasks.imagenav.routes` (``_SUITE_TABLE``).
Run it only to design a new suite version: ``python tools/generate_imagenav_routes.py``
prints the routes; a new suite gets a new ``ROUTE_SUITE`` name, the old one stays frozen.
"""

from __future__ import annotations

import numpy as np

from fpg_gym.tasks.imagenav.expert import expert_rollout
from fpg_gym.tasks.imagenav.routes import Route, sample_route
from fpg_gym.tasks.imagenav.scenes import _parse_scene_id, get_scene, list_scenes


def _generate_suite(routes_per_scene: dict[str, int] | None = None) -> dict[str, Route]:
    """Regenerate the suite's routes from the suite scenes (used once to write :data:`_SUITE_TABLE`)."""
    per = routes_per_scene or {"open": 3, "indoor": 2}
    out: dict[str, Route] = {}
    for sid in list_scenes():
        kind, seed = _parse_scene_id(sid)
        scene = get_scene(sid)
        rng = np.random.default_rng([seed, 0xC0FFEE])
        routes: list[Route] = []
        while len(routes) < per[kind]:
            rid = f"{sid}-{len(routes)}"
            route = sample_route(scene, rng, rid, min_length=8.0, max_length=20.0, min_turns=2, avoid=routes)
            roll = expert_rollout(route)
            if roll["success"] and roll["collisions"] == 0 and 60 <= roll["steps"] <= 230:
                routes.append(route)
        out.update({r.route_id: r for r in routes})
    return out


if __name__ == "__main__":
    for name, route in _generate_suite().items():
        print(name, route)
