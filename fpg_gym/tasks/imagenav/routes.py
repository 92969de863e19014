"""The route suite of ``fpg/ImageNav-v0``: start and goal poses in fixed scenes.

:data:`ROUTE_SUITE` ``"v0"``: the fixed routes of :data:`SUITE_ROUTES` (start and goal poses), in the fixed suite
scenes of :data:`SUITE_SCENES`: ``"open-{s}-{r}"`` (3 scenes x 3 routes) and ``"indoor-{s}-{r}"`` (5 x 2).
Training scenes for data collection are ``"train-open-{k}"`` / ``"train-indoor-{k}"``, whose generator seeds
(``TRAIN_SEED_OFFSET + k``) are disjoint from the suite's.

The suite's poses were drawn once by ``tools/generate_imagenav_routes.py`` and are frozen here.

Validation routes (:func:`list_validation_routes`, ids ``"val-{k}"``): for choices (checkpoints, sampler settings,
guidance strengths) without looking at the suite, which is the test set. Route ``val-k`` is drawn by
:func:`sample_route` in suite scene ``k mod 8`` (open-0..2, indoor-0..4) from the generator seeded by
``VALIDATION_SEED_START + k`` (900,000 + k), with the suite's length and turn rules, rejecting pairs whose start
and goal both lie within 1 m of a suite route's. The same rejection keeps the training data's random pairs away
from the suite's; the training data draws its pairs from seeds ``0..episodes-1``, so they differ from these too.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fpg_gym.core import geometry
from fpg_gym.tasks.imagenav.robot import wrap_angle
from fpg_gym.tasks.imagenav.scenes import PLAN_INFLATION, SCENE_KINDS, Scene, _parse_scene_id

__all__ = ["ROUTE_SUITE", "SUITE_ROUTES", "SUITE_SCENES", "VALIDATION_SEED_START", "Route", "get_route",
           "list_routes", "list_validation_routes", "sample_route", "validation_route"]

ROUTE_SUITE = "v0"
#: route ``val-k`` is drawn from the generator seeded by ``VALIDATION_SEED_START + k``
VALIDATION_SEED_START = 900_000
_VALIDATION_PREFIX = "val-"


@dataclass(frozen=True)
class Route:
    """A navigation task: start and goal poses ``(x, y, yaw)`` in scene ``scene_id``."""

    route_id: str
    scene_id: str
    start: tuple[float, float, float]
    goal: tuple[float, float, float]
    suite: str = ROUTE_SUITE


def sample_route(scene: Scene, rng: np.random.Generator, route_id: str = "random", min_length: float = 6.0,
                 max_length: float = 20.0, min_turns: int = 2, max_tries: int = 200,
                 avoid: Sequence[Route] = ()) -> Route:
    """Random start/goal pair in ``scene`` whose planned path is ``min_length``-``max_length`` m long with at least
    ``min_turns`` turns (path vertices turning by more than 20 degrees).

    The start yaw is the first path direction plus up to +-60 degrees; the goal yaw is the arrival direction.
    Pairs whose start *and* goal lie within 1 m of those of a route in ``avoid`` are rejected.
    """
    free = scene.free_mask(PLAN_INFLATION + 0.1)
    comp = scene._cache.get("component")
    if comp is not None:
        free = free & comp
    cells = np.argwhere(free)
    for _ in range(max_tries):
        a, b = cells[rng.integers(len(cells), size=2)]
        s = scene.cell_to_world(a) + rng.uniform(-0.04, 0.04, 2)
        g = scene.cell_to_world(b) + rng.uniform(-0.04, 0.04, 2)
        if np.hypot(*(s - g)) < min_length * 0.5:
            continue
        path = scene.plan(s, g)
        if path is None or len(path) < 2:
            continue
        length = geometry.path_length(path)
        if not min_length <= length <= max_length:
            continue
        seg = np.diff(path, axis=0)
        head = np.arctan2(seg[:, 1], seg[:, 0])
        turns = int(np.sum(np.abs(np.angle(np.exp(1j * np.diff(head)))) > math.radians(20)))
        if turns < min_turns:
            continue
        if any(np.hypot(*(s - r.start[:2])) < 1.0 and np.hypot(*(g - r.goal[:2])) < 1.0 for r in avoid):
            continue
        syaw = wrap_angle(float(head[0] + rng.uniform(-math.pi / 3, math.pi / 3)))
        return Route(route_id, scene.scene_id, (round(float(s[0]), 3), round(float(s[1]), 3), round(syaw, 3)),
                     (round(float(g[0]), 3), round(float(g[1]), 3), round(float(head[-1]), 3)))
    raise RuntimeError(f"no route found in scene {scene.scene_id} after {max_tries} tries")


# The fixed suite v0 (generated once by ``_generate_suite()`` and frozen here; do not edit without bumping
# ROUTE_SUITE). Poses are (x, y, yaw) in metres / radians.
SUITE_SCENES: dict[str, str] = {}  # scene_id -> fingerprint, filled below
SUITE_ROUTES: dict[str, Route] = {}

_SUITE_TABLE: dict[str, tuple[str, tuple[float, float, float], tuple[float, float, float]]] = {
    "open-0-0": ("open-0", (-6.885, -6.335, 0.117), (6.181, 3.957, 0.857)),  # steps 143 len 18.4 clr 0.188
    "open-0-1": ("open-0", (-1.967, 0.071, 0.298), (7.252, 5.932, 1.322)),  # steps 93 len 12.1 clr 0.212
    "open-0-2": ("open-0", (-5.948, 6.971, -1.824), (1.339, -5.277, -1.599)),  # steps 121 len 15.3 clr 0.128
    "open-1-0": ("open-1", (-6.259, -3.675, 0.001), (1.038, 2.228, 0.926)),  # steps 78 len 10.1 clr 0.199
    "open-1-1": ("open-1", (6.55, -5.26, 1.365), (-0.238, 6.377, 2.264)),  # steps 109 len 14.2 clr 0.177
    "open-1-2": ("open-1", (4.637, 3.781, -1.71), (-6.589, -4.583, -2.202)),  # steps 117 len 14.9 clr 0.195
    "open-2-0": ("open-2", (-0.224, -1.171, 2.53), (-6.647, 3.667, 3.029)),  # steps 67 len 8.9 clr 0.177
    "open-2-1": ("open-2", (-6.865, 2.729, -1.017), (-2.385, -6.69, -1.258)),  # steps 89 len 11.5 clr 0.167
    "open-2-2": ("open-2", (-5.91, -1.117, -0.59), (2.342, 4.371, 0.47)),  # steps 79 len 10.1 clr 0.175
    "indoor-0-0": ("indoor-0", (2.551, 4.535, -1.985), (-3.223, 1.255, 1.637)),  # steps 95 len 12.4 clr 0.180
    "indoor-0-1": ("indoor-0", (-5.364, -3.479, 0.529), (4.928, 3.889, 0.531)),  # steps 117 len 15.1 clr 0.183
    "indoor-1-0": ("indoor-1", (-1.29, 0.138, 2.994), (-1.489, 4.917, 0.156)),  # steps 64 len 8.5 clr 0.180
    "indoor-1-1": ("indoor-1", (0.317, 5.273, -2.124), (2.476, 0.486, 1.356)),  # steps 73 len 9.5 clr 0.222
    "indoor-2-0": ("indoor-2", (-4.62, 5.02, -1.301), (5.037, 2.828, 0.137)),  # steps 91 len 11.9 clr 0.170
    "indoor-2-1": ("indoor-2", (1.374, -3.336, 1.082), (4.957, 1.657, -1.174)),  # steps 68 len 9.0 clr 0.169
    "indoor-3-0": ("indoor-3", (-3.913, -5.114, 1.466), (2.232, 0.435, -1.264)),  # steps 130 len 16.7 clr 0.193
    "indoor-3-1": ("indoor-3", (-0.915, -3.428, 0.36), (-3.463, 2.633, -2.081)),  # steps 133 len 17.2 clr 0.184
    "indoor-4-0": ("indoor-4", (-3.833, -4.055, 0.396), (4.353, 0.214, -0.523)),  # steps 126 len 16.1 clr 0.199
    "indoor-4-1": ("indoor-4", (2.185, 1.811, 0.792), (-5.015, 4.248, 2.463)),  # steps 123 len 15.8 clr 0.187
}

_SUITE_FINGERPRINTS: dict[str, str] = {
    "open-0": "272edd29b920ac2a",
    "open-1": "92eb15e9cd9c2e1b",
    "open-2": "c62b0af286070b6b",
    "indoor-0": "bc15bcbfdf0cb01c",
    "indoor-1": "d4f6f1ef3db93e2a",
    "indoor-2": "a16a79b1b006c406",
    "indoor-3": "af0218dc3d7325a7",
    "indoor-4": "e39bf4e148b28075",
}


for _rid, (_sid, _start, _goal) in _SUITE_TABLE.items():
    SUITE_ROUTES[_rid] = Route(_rid, _sid, tuple(_start), tuple(_goal))
SUITE_SCENES.update(_SUITE_FINGERPRINTS)


def list_routes(kind: str | None = None) -> list[str]:
    """Ids of the suite's routes (``kind``: ``"open"``, ``"indoor"`` or None for all)."""
    if kind is not None and kind not in SCENE_KINDS:
        raise ValueError(f"unknown scene kind {kind!r}; valid kinds: {list(SCENE_KINDS)}")
    return [r for r in SUITE_ROUTES if kind is None or r.startswith(f"{kind}-")]


def validation_route(index: int) -> Route:
    """Validation route ``val-{index}`` (see the module docstring); deterministic, never a suite route."""
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"a validation route index must be an integer >= 0, got {index!r}")
    from fpg_gym.tasks.imagenav.scenes import get_scene

    scene_ids = [r.scene_id for r in SUITE_ROUTES.values()]
    scene_id = list(dict.fromkeys(scene_ids))[index % len(SUITE_SCENES)]
    avoid = [r for r in SUITE_ROUTES.values() if r.scene_id == scene_id]
    rng = np.random.default_rng(VALIDATION_SEED_START + index)
    route = sample_route(get_scene(scene_id), rng, f"{_VALIDATION_PREFIX}{index}", avoid=avoid)
    return Route(route.route_id, route.scene_id, route.start, route.goal, suite="validation")


def list_validation_routes(count: int = 16) -> list[str]:
    """Ids ``val-0 .. val-{count-1}`` of the first ``count`` validation routes (two per suite scene for 16)."""
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ValueError(f"count must be an integer >= 1, got {count!r}")
    return [f"{_VALIDATION_PREFIX}{k}" for k in range(count)]


def get_route(route: str | Route) -> Route:
    """The route with id ``route``: a suite id or a validation id ``"val-{k}"`` (a :class:`Route` is returned as
    is); ``ValueError`` listing valid ids."""
    if isinstance(route, Route):
        _parse_scene_id(route.scene_id)
        return route
    if isinstance(route, str) and route.startswith(_VALIDATION_PREFIX) and route[len(_VALIDATION_PREFIX):].isdigit():
        return validation_route(int(route[len(_VALIDATION_PREFIX):]))
    if not isinstance(route, str) or route not in SUITE_ROUTES:
        raise ValueError(f"unknown route id {route!r} (route suite {ROUTE_SUITE}); valid ids: {list_routes()} "
                         f"or validation ids 'val-0', 'val-1', ...")
    return SUITE_ROUTES[route]
