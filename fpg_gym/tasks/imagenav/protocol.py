"""``fpg-gym eval imagenav``: the paper's visual-navigation tables on ``fpg/ImageNav-v0``.

Every row runs through :func:`fpg_gym.evaluate` on the fixed route suite (``v0``: 3 open scenes x 3 routes,
5 indoor scenes x 2 routes), each route repeated ``repeats`` times. Episode ``j`` of route ``r`` has reset seed
``seed_start + 1000 r + j``; the route is fixed by the reset options, so repeats differ only in the agents'
random streams (sampler noise, candidate picks), which the runner derives from the episode seed.

Rows (:data:`IMAGENAV_METHODS`):

* ``expert``: the privileged A* expert (reads the env's ``expert_waypoint``), a reference line;
* ``vint``: the ViNT-style regression baseline (same encoder, MLP waypoint head);
* ``nomad``: the NoMaD-style diffusion policy, K candidates, one picked at random (NoMaD's rule);
* ``nomad+fpg``: + guidance (depth clearance + path efficiency, :mod:`fpg_gym.wrappers.nav_guidance`) with the
  FPG-OPS projection, random pick;
* ``nomad+blend``: unguided, TFDS uncertainty-guided blending;
* ``full``: FPG-OPS guidance + TFDS blending (the paper's method);
* ablation extras: ``nomad+randblend`` / ``nomad+fpg+randblend`` (blending with random weights instead of TFDS),
  ``nomad+tg`` (the same guidance without projection), ``nomad+fpg-exact`` (the same guidance projected against
  the exact Fisher normal, sampler method ``fpg``; several times the cost of ``nomad+fpg`` per decision).

Localisation (``localization``): ``"learned"`` (default, NoMaD's deployment) puts a
:class:`fpg_gym.tasks.imagenav.topomap.TopoNavAgent` in front of every agent: it localises on the route's
topological map by
the policy's predicted temporal distances, with hysteresis, and picks the subgoal image itself; the map of an
episode is looked up by its goal image (:class:`TopomapLibraryAgent`). ``"oracle"`` uses the env's privileged
subgoal image instead (isolates the waypoint policy from localisation errors).

Metrics per episode: success, collisions (contact events), SPL, path length (m); aggregated per scene and overall,
with 95 % intervals: Wilson for the success rate, Student-t clipped to the metric's range for the means
(collisions and path length ``>= 0``, SPL in ``[0, 1]``); each metric names its interval under ``ci_method``.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpg_gym.core.journal import RowJournal
from fpg_gym.evaluation.records import EpisodeRecord, aggregate
from fpg_gym.policies.loading import checkpoint_sha256
from fpg_gym.tasks.imagenav.settings import ABLATION_METHODS, IMAGENAV_METHODS, TABLE_METHODS, ImageNavEvalSettings

__all__ = [
    "ABLATION_METHODS",
    "IMAGENAV_METHODS",
    "TABLE_METHODS",
    "ImageNavEvalSettings",
    "RouteOptions",
    "TopomapLibraryAgent",
    "format_imagenav_table",
    "imagenav_agent",
    "join_imagenav_tables",
    "plot_imagenav_bars",
    "recorded_settings",
    "route_topomaps",
    "run_imagenav_eval",
]

logger = logging.getLogger(__name__)

ENV_ID = "fpg/ImageNav-v0"

@dataclass(frozen=True)
class RouteOptions:
    """Picklable ``seed -> reset options``: the route of each episode seed."""

    route_of_seed: Mapping[int, str]

    def __call__(self, seed: int) -> dict[str, str]:
        return {"route": self.route_of_seed[int(seed)]}


def _image_key(image: np.ndarray) -> str:
    return hashlib.sha1(np.ascontiguousarray(image, dtype=np.uint8).tobytes()).hexdigest()


def route_topomaps(route_ids: Sequence[str]) -> dict[str, np.ndarray]:
    """The topological map ``(M, 96, 96, 3)`` of every route, rendered by the env."""
    import gymnasium as gym

    import fpg_gym  # noqa: F401

    env = gym.make(ENV_ID, depth=False)
    try:
        maps = {}
        for route in route_ids:
            env.reset(seed=0, options={"route": route})
            maps[route] = np.asarray(env.unwrapped.topomap).copy()
        return maps
    finally:
        env.close()


class TopomapLibraryAgent:
    """A :class:`fpg_gym.tasks.imagenav.topomap.TopoNavAgent` that picks each episode's topological map by its goal
    image.

    ``topomaps`` maps a route to its ``(M, S, S, 3)`` node images, whose last node is the goal image; at every
    episode start the agent finds the map whose goal equals ``obs["goal_image"]`` (as a robot would be handed the
    map of the goal it is sent to). An unknown goal image is an error.
    """

    def __init__(self, agent: Any, distance: Any, topomaps: Mapping[str, np.ndarray], config: Any = None):
        from fpg_gym.tasks.imagenav.topomap import TopoNavAgent

        self.nav = TopoNavAgent(agent, distance, None, config)
        self.by_goal = {_image_key(m[-1]): np.asarray(m) for m in topomaps.values()}
        self._goal_of_env: list[str | None] = []

    def reset(self, n_envs: int | None = None) -> None:
        self.nav.reset(n_envs)
        self._goal_of_env = [None] * (n_envs or 1)

    def seed_episode(self, index: int, seed: int) -> None:
        self.nav.seed_episode(index, seed)
        while len(self._goal_of_env) <= index:
            self._goal_of_env.append(None)
        self._goal_of_env[index] = None  # look the map up again at the next observation

    def set_idle(self, index: int) -> None:
        self.nav.set_idle(index)

    @property
    def nodes(self) -> list[int | None]:
        return self.nav.nodes

    def predict(self, observation: Mapping[str, Any], state: Any = None, episode_start: np.ndarray | None = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        goals = np.asarray(observation["goal_image"])
        single = goals.ndim == 3
        goals = goals[None] if single else goals
        while len(self._goal_of_env) < len(goals):
            self._goal_of_env.append(None)
        starts = np.zeros(len(goals), dtype=bool) if episode_start is None else np.asarray(episode_start, bool)
        for i, goal in enumerate(goals):
            key = _image_key(goal)
            if starts.reshape(-1)[i] or self._goal_of_env[i] != key:
                if key not in self.by_goal:
                    raise ValueError("the episode's goal image matches none of the agent's topological maps")
                self.nav.set_topomap(self.by_goal[key], i)
                self._goal_of_env[i] = key
        return self.nav.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)


def _guidance(settings: ImageNavEvalSettings, camera: Any):
    from fpg_gym.wrappers.nav_guidance import DepthClearanceGuidance, DetourLoss

    clearance = DepthClearanceGuidance(camera, margin=settings.clearance_margin, weight=settings.clearance_weight)
    if settings.detour_weight <= 0:
        return clearance
    return clearance + DetourLoss(weight=settings.detour_weight)


def sampler_config(settings: ImageNavEvalSettings, method: str, policy: Any):
    """The :class:`FPGConfig` of a diffusion row."""
    from fpg_gym.tasks.imagenav.policy import imagenav_sampler_config

    _, sampler_method, blending = IMAGENAV_METHODS[method]
    # rows that do not blend by TFDS skip its tail accumulation (it would not change their actions' distribution)
    tail = settings.num_inference_steps if blending in ("weighted", "best", "cluster") else 0
    overrides = {"tail_steps": tail, **settings.sampler_overrides}
    return imagenav_sampler_config(policy, method=sampler_method, blending=blending,
                                   num_candidates=settings.num_candidates,
                                   num_inference_steps=settings.num_inference_steps, scheduler=settings.scheduler,
                                   timestep_spacing=settings.timestep_spacing, gamma=settings.gamma, **overrides)


def imagenav_agent(settings: ImageNavEvalSettings, method: str, policies: Mapping[str, Any],
                   topomaps: Mapping[str, np.ndarray] | None = None, camera: Any = None) -> Any:
    """The agent of one row; ``policies`` holds ``"diffusion"`` and/or ``"regression"`` policies."""
    from fpg_gym.tasks.imagenav.robot import Camera
    from fpg_gym.wrappers import FPGPolicyWrapper

    kind, sampler_method, _ = IMAGENAV_METHODS[method]
    if kind == "expert":
        from fpg_gym.tasks.imagenav.expert import ImageNavExpertAgent

        return ImageNavExpertAgent()  # privileged: follows the env's expert_waypoint, needs no localisation
    policy = policies[kind]
    if kind == "regression":
        from fpg_gym.tasks.imagenav.policy import ImageNavRegressionAgent

        agent: Any = ImageNavRegressionAgent(policy)
    else:
        guidance = None if sampler_method == "none" else _guidance(settings, camera or Camera())
        agent = FPGPolicyWrapper(policy, guidance, sampler_config(settings, method, policy))
    if settings.localization == "oracle":
        return agent
    if topomaps is None:
        raise ValueError("localization='learned' needs the routes' topological maps (route_topomaps)")
    return TopomapLibraryAgent(agent, policy.predict_distance, topomaps)


#: the valid range of each mean metric of a row (its interval is a Student-t interval clipped to it)
MEAN_BOUNDS = {"collisions": (0.0, None), "spl": (0.0, 1.0), "path_length": (0.0, None)}


def _row(records: Sequence[EpisodeRecord]) -> dict[str, Any]:
    from fpg_gym.core.stats import t_interval

    metrics = aggregate(records)
    out = {name: dict(metrics[name]) for name in ("success", "collisions", "spl", "path_length") if name in metrics}
    for name, metric in out.items():
        if metric["kind"] == "rate":
            metric["ci_method"] = "wilson"
        else:
            lower, upper = MEAN_BOUNDS.get(name, (None, None))
            metric["ci"] = t_interval([float(r.metrics[name]) for r in records], lower=lower, upper=upper)
            metric["ci_method"] = "t"
    successes = [r.metrics["path_length"] for r in records if r.metrics.get("success")]
    if successes:
        arr = np.asarray(successes, dtype=np.float64)
        out["path_length_successful"] = {"mean": float(arr.mean()), "std": float(arr.std()), "n": len(arr)}
    out["n"] = len(records)
    return out


#: the per-episode metrics a table keeps under each row's ``by_route``
EPISODE_METRICS = ("success", "collisions", "spl", "path_length")


def _method_row(by_route: Mapping[str, Sequence[EpisodeRecord]]) -> dict[str, Any]:
    """A table row's aggregates (overall, per route group, per scene) and its per-episode values by route."""
    from fpg_gym.tasks.imagenav.routes import get_route

    records = [r for recs in by_route.values() for r in recs]
    by_scene: dict[str, list[EpisodeRecord]] = {}
    for route, recs in by_route.items():
        by_scene.setdefault(get_route(route).scene_id, []).extend(recs)
    return {
        "overall": _row(records),
        "by_group": {group: _row([r for route, recs in by_route.items() if route.startswith(group + "-")
                                  for r in recs])
                     for group in ("open", "indoor") if any(route.startswith(group + "-") for route in by_route)},
        "by_scene": {scene: _row(recs) for scene, recs in sorted(by_scene.items())},
        "by_route": {route: {"success": [bool(r.metrics["success"]) for r in recs],
                             **{m: [r.metrics[m] for r in recs] for m in EPISODE_METRICS if m != "success"}}
                     for route, recs in by_route.items()},
    }


def join_imagenav_tables(tables: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """One ``eval imagenav`` table from runs of the same rows and settings on consecutive repeats.

    Run ``i + 1`` must start where run ``i`` ends (``--seed-start`` = the previous run's seed start plus its
    repeats), so the joined table holds repeats ``0 .. sum(repeats) - 1`` of every route, the episodes a single
    run with the first run's seed start and the total repeats runs (episode ``j`` of route ``r`` has seed
    ``seed_start + 1000 r + j`` either way). The aggregates are recomputed from the per-episode values; the wall
    times and env steps are summed; ``joined_from`` records each run's seed range. Anything else differing
    (routes, rows, checkpoints, sampler settings) is a ``ValueError`` naming it.
    """
    tables = list(tables)
    if len(tables) < 2:
        raise ValueError(f"expected at least two tables to join, got {len(tables)}")
    for i, table in enumerate(tables):
        if not isinstance(table, Mapping) or not isinstance(table.get("methods"), Mapping) or "settings" not in table:
            raise ValueError(f"table {i} is not an 'fpg-gym eval imagenav' table (no 'settings' / 'methods')")
    first = tables[0]
    ignore = {"seed_start", "repeats"}
    for i, table in enumerate(tables[1:], start=1):
        for key in ("env_id", "route_suite", "routes"):
            if table.get(key) != first.get(key):
                raise ValueError(f"table {i} differs from table 0 in {key}: {table.get(key)} vs {first.get(key)}")
        if set(table["methods"]) != set(first["methods"]):
            raise ValueError(f"table {i} holds rows {sorted(table['methods'])}, table 0 {sorted(first['methods'])}")
        differ = sorted(k for k in set(table["settings"]) | set(first["settings"]) if k not in ignore
                        and table["settings"].get(k) != first["settings"].get(k))
        if differ:
            raise ValueError(f"table {i} was run with other settings than table 0: {', '.join(differ)}")
        previous = tables[i - 1]["settings"]
        expected = previous["seed_start"] + previous["repeats"]
        if table["settings"]["seed_start"] != expected:
            raise ValueError(f"table {i} starts at seed_start {table['settings']['seed_start']}; joining needs the "
                             f"repeats to follow on, seed_start {expected}")
    repeats = sum(t["settings"]["repeats"] for t in tables)
    if repeats > 1000:
        raise ValueError(f"at most 1000 repeats per route fit the seed scheme, got {repeats}")
    rows: dict[str, Any] = {}
    for method in first["methods"]:
        by_route: dict[str, list[EpisodeRecord]] = {}
        for table in tables:
            seed_start = table["settings"]["seed_start"]
            for r, route in enumerate(table["routes"]):
                values = table["methods"][method]["by_route"][route]
                for j in range(len(values["success"])):
                    metrics = {m: values[m][j] for m in EPISODE_METRICS}
                    by_route.setdefault(route, []).append(
                        EpisodeRecord(len(by_route.get(route, ())), seed_start + 1000 * r + j, float("nan"), 0,
                                      False, False, metrics))
        rows[method] = {**_method_row({route: by_route[route] for route in first["routes"]}),
                        "wall_time_s": sum(t["methods"][method]["wall_time_s"] for t in tables),
                        "env_steps": sum(t["methods"][method]["env_steps"] for t in tables)}
    settings = {**first["settings"], "repeats": repeats}
    seeds = [first["seeds"][0], first["settings"]["seed_start"] + 1000 * (len(first["routes"]) - 1) + repeats - 1]
    return {
        "env_id": first["env_id"], "route_suite": first["route_suite"], "routes": first["routes"], "repeats": repeats,
        "checkpoint_sha256": first["checkpoint_sha256"], "seeds": seeds, "settings": settings, "methods": rows,
        "joined_from": [{"seed_start": t["settings"]["seed_start"], "repeats": t["settings"]["repeats"],
                         "seeds": t["seeds"]} for t in tables],
    }


def _load_policies(settings: ImageNavEvalSettings) -> dict[str, Any]:
    from fpg_gym.policies import load_policy

    kinds = {IMAGENAV_METHODS[m][0] for m in settings.methods}
    policies = {}
    if "diffusion" in kinds:
        policies["diffusion"] = load_policy(settings.checkpoint)
    if "regression" in kinds:
        policies["regression"] = load_policy(settings.regression_checkpoint)
    return policies


def recorded_settings(settings: ImageNavEvalSettings) -> dict[str, Any]:
    """The settings a table records (all but ``methods``), with the sha256 of each checkpoint its rows load: what
    determines a row. A checkpoint no row loads (the regression policy of a table without a ``vint`` row, the
    diffusion policy of one with only ``expert`` and ``vint``) is recorded with a ``null`` sha256."""
    recorded = {k: v for k, v in asdict(settings).items() if k != "methods"}
    kinds = {IMAGENAV_METHODS[m][0] for m in settings.methods}
    recorded.update(
        checkpoint_sha256=checkpoint_sha256(settings.checkpoint) if "diffusion" in kinds else None,
        regression_checkpoint_sha256=checkpoint_sha256(settings.regression_checkpoint) if "regression" in kinds
        else None)
    return recorded


def run_imagenav_eval(settings: ImageNavEvalSettings, policies: Mapping[str, Any] | None = None,
                      out_dir: str | Path | None = None, video: str | Path | None = None,
                      progress: bool = True, journal: RowJournal | None = None) -> dict[str, Any]:
    """Evaluate every row of ``settings.methods``; returns the ``eval imagenav`` JSON object.

    ``out_dir`` gets the bar chart ``imagenav_eval_bars.png`` (the CLI writes ``<json stem>_bars.png``);
    ``video`` one GIF per row (first route, first repeat, local backend). ``journal``
    (:class:`~fpg_gym.core.journal.RowJournal`, made with :func:`recorded_settings`) saves each finished row, and
    its rows from an interrupted run are kept instead of run again; the table lists them in ``resumed_methods``
    (their ``wall_time_s`` is the first run's).
    """
    from fpg_gym.evaluation.runner import evaluate
    from fpg_gym.evaluation.workers import worker_pool
    from fpg_gym.tasks.imagenav.robot import Camera
    from fpg_gym.tasks.imagenav.routes import list_routes

    policies = dict(policies) if policies is not None else _load_policies(settings)
    routes = settings.route_ids()
    route_of_seed = {settings.seed_start + 1000 * r + j: route
                     for r, route in enumerate(routes) for j in range(settings.repeats)}
    seeds = sorted(route_of_seed)
    options = RouteOptions(route_of_seed)
    topomaps = route_topomaps(routes) if settings.localization == "learned" else None
    env_kwargs = {"max_episode_steps": settings.max_episode_steps}
    rows: dict[str, Any] = {}
    resumed = [method for method in settings.methods if journal is not None and method in journal]
    with worker_pool(settings.backend, settings.workers, settings.num_envs) as pool:
        for method in settings.methods:
            if method in resumed:
                logger.info("%s: kept from %s", method, journal.path)
                rows[method] = journal.rows[method]
                continue
            start = time.perf_counter()
            agent = imagenav_agent(settings, method, policies, topomaps, Camera())
            row_kwargs = {**env_kwargs, "expert_obs": True} if IMAGENAV_METHODS[method][0] == "expert" else env_kwargs
            result = evaluate(agent, ENV_ID, seeds=seeds, num_envs=settings.num_envs, env_kwargs=row_kwargs,
                              reset_options=options, progress=progress, agent_name=method,
                              backend=settings.backend, pool=pool)
            by_route: dict[str, list[EpisodeRecord]] = {}
            for record in result.episodes:
                by_route.setdefault(route_of_seed[record.seed], []).append(record)
            rows[method] = {**_method_row(by_route), "wall_time_s": time.perf_counter() - start,
                            "env_steps": result.env_steps}
            if journal is not None:
                journal.add(method, rows[method])
            if video is not None:
                evaluate(imagenav_agent(settings, method, policies, topomaps, Camera()), ENV_ID, seeds=seeds[:1],
                         env_kwargs=row_kwargs, reset_options=options, progress=False, agent_name=method,
                         video_dir=video)
    # the journal already holds these settings (the checkpoints hashed once); a plain run hashes them here
    recorded = dict(journal.settings) if journal is not None else recorded_settings(settings)
    sha256 = {"diffusion": recorded["checkpoint_sha256"], "regression": recorded["regression_checkpoint_sha256"]}
    table: dict[str, Any] = {
        "env_id": ENV_ID, "route_suite": "v0" if all(r in list_routes() for r in routes) else "validation",
        "routes": routes, "repeats": settings.repeats, "checkpoint_sha256": sha256,
        "seeds": [seeds[0], seeds[-1]], "settings": recorded, "methods": rows,
    }
    if resumed:
        table["resumed_methods"] = resumed
    if out_dir is not None:
        table["bars"] = str(plot_imagenav_bars(table, Path(out_dir) / "imagenav_eval_bars.png"))
    return table


def plot_imagenav_bars(table: Mapping[str, Any], path: str | Path) -> Path:
    """Bar charts with 95 % intervals per row (overall): success rate, collisions per episode, SPL, path length (m).

    Each metric's interval is named by its ``ci_method`` (a table without one: Wilson / normal, as they were).
    """
    from fpg_gym.evaluation.plots import BarMetric, plot_table_bars

    metrics = [BarMetric("success", "success_ci", "success rate", kind="rate"),
               BarMetric("collisions", "collisions_ci", "collisions per episode", unit="count", bounds=(0.0, None)),
               BarMetric("spl", "spl_ci", "SPL", bounds=(0.0, 1.0)),
               BarMetric("path_length", "path_length_ci", "path length", unit="m", bounds=(0.0, None))]
    rows = {}
    for method, row in table["methods"].items():
        flat: dict[str, Any] = {"ci_method": {}}
        for m in metrics:
            if m.key in row["overall"]:
                stat = row["overall"][m.key]
                flat[m.key], flat[m.ci_key] = stat["mean"], stat["ci"]
                flat["ci_method"][m.key] = stat.get("ci_method", "wilson" if stat.get("kind") == "rate" else "normal")
        rows[method] = flat
    metrics = [m for m in metrics if any(m.key in r for r in rows.values())]
    return plot_table_bars(rows, metrics, path, title=f"fpg/ImageNav-v0: {len(table['routes'])} routes x "
                                                      f"{table['repeats']} repeats, all episodes", ncols=2)


def format_imagenav_table(table: Mapping[str, Any]) -> str:
    """Markdown table: success rate, collisions, SPL per row, overall and per route group."""
    groups = sorted({g for row in table["methods"].values() for g in row["by_group"]})
    head = "| method | SR | collisions | SPL |" + "".join(f" SR {g} | coll. {g} | SPL {g} |" for g in groups)
    lines = [head, "|---" * (4 + 3 * len(groups)) + "|"]
    for method, row in table["methods"].items():
        def cells(r: Mapping[str, Any]) -> str:
            return (f" {r['success']['mean']:.3f} [{r['success']['ci'][0]:.2f}, {r['success']['ci'][1]:.2f}] |"
                    f" {r['collisions']['mean']:.2f} | {r['spl']['mean']:.3f} |")
        lines.append(f"| {method} |" + cells(row["overall"]) + "".join(cells(row["by_group"][g]) for g in groups))
    return "\n".join(lines)
