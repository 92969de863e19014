"""ImageNav diagnostics: TFDS as an uncertainty signal under perturbed observations, and trajectory figures.

Both need per-decision internals of the agent (candidate chunks, TFDS), which the evaluation runner does not
record, so they drive single episodes with :func:`trace_episode`. The tables' metrics always come from
:func:`fpg_gym.evaluate` (:mod:`fpg_gym.tasks.imagenav.protocol`); these are figures and a detection score.

Uncertainty study (:func:`run_uncertainty_study`, the paper's uncertainty figure): for each route, one nominal
episode and one episode per perturbation, all with the same sampler seed. A perturbation acts on the observations
the agent sees during a window of steps (:class:`PerturbedObservations`):

* ``"noise"``: Gaussian camera noise (std ``noise_std`` grey levels) on the current and context frames;
* ``"occlusion"``: a grey square covering ``occlusion_frac`` of the image, at a random place per step;
* ``"wrong_goal"``: the subgoal image replaced by a node image of another route.

The score of a decision is ``log`` of the mean TFDS over the K candidates. AUROC (:func:`mann_whitney_auroc`, equal
to scikit-learn's ``roc_auc_score``) separates the decisions inside perturbation windows (positives) from all
decisions of the nominal episodes (negatives), per perturbation and pooled. Its 95 % interval (``auroc_ci``,
:func:`route_bootstrap_auroc`) is a percentile bootstrap over routes: the decisions of one route's episodes share
its images and are far from independent, so the routes, not the decisions, are resampled (with replacement,
``AUROC_BOOTSTRAP`` times, a fixed seed), each drawn route bringing its nominal decisions and its perturbed ones.
The same AUROCs are computed for a baseline score, the spread of the decision's candidates
(:func:`candidate_spread`, ``baseline_scores`` in the JSON): what TFDS has to beat to be worth its cost as an
alarm. The JSON keeps every episode's per-decision scores and perturbation flags, so the AUROCs and their intervals
can be recomputed from it. Localisation uses the env's oracle subgoal, so a wrong goal image is the agent's input
only, not the localiser's.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from fpg_gym.tasks.imagenav.settings import PERTURBATIONS, UncertaintySettings

__all__ = [
    "PERTURBATIONS",
    "EpisodeTrace",
    "PerturbedObservations",
    "UncertaintySettings",
    "AUROC_BOOTSTRAP",
    "candidate_spread",
    "detection_auroc",
    "mann_whitney_auroc",
    "plot_uncertainty",
    "route_bootstrap_auroc",
    "run_uncertainty_study",
    "figure_for_settings",
    "trace_episode",
    "trajectory_figure",
]

logger = logging.getLogger(__name__)

#: bootstrap resamples of the routes behind the uncertainty study's AUROC intervals
AUROC_BOOTSTRAP = 2000


class PerturbedObservations(gym.ObservationWrapper):
    """Perturb what the agent sees during steps ``window = (first, last)`` (inclusive, counted from reset = 0).

    Args:
        env: an ``fpg/ImageNav-v0`` env.
        kind: one of :data:`PERTURBATIONS`.
        window: the steps to perturb.
        seed: seed of the perturbation's own random stream.
        noise_std: camera noise std in grey levels (``"noise"``).
        occlusion_frac: side of the occluding square as a fraction of the image side (``"occlusion"``).
        wrong_goal: ``(S, S, 3)`` uint8 image shown as the subgoal (``"wrong_goal"``).
    """

    def __init__(self, env: gym.Env, kind: str, window: tuple[int, int], seed: int = 0, noise_std: float = 40.0,
                 occlusion_frac: float = 0.5, wrong_goal: np.ndarray | None = None):
        super().__init__(env)
        if kind not in PERTURBATIONS:
            raise ValueError(f"kind must be one of {PERTURBATIONS}, got {kind!r}")
        if kind == "wrong_goal":
            if wrong_goal is None:
                raise ValueError("kind='wrong_goal' needs the wrong_goal image")
            wrong_goal = np.asarray(wrong_goal)
            if wrong_goal.dtype != np.uint8 or wrong_goal.shape != env.observation_space["subgoal_image"].shape:
                raise ValueError(f"wrong_goal must be uint8 {env.observation_space['subgoal_image'].shape}, "
                                 f"got {wrong_goal.dtype} {wrong_goal.shape}")
        if not 0 <= window[0] <= window[1]:
            raise ValueError(f"window must be (first, last) with 0 <= first <= last, got {window}")
        self.kind, self.window, self.seed = kind, (int(window[0]), int(window[1])), seed
        self.noise_std, self.occlusion_frac, self.wrong_goal = noise_std, occlusion_frac, wrong_goal
        self._rng = np.random.default_rng(seed)
        self.t = 0

    def reset(self, **kwargs: Any):
        self.t = 0
        self._rng = np.random.default_rng(self.seed)
        return super().reset(**kwargs)

    def step(self, action):
        self.t += 1
        return super().step(action)

    @property
    def active(self) -> bool:
        return self.window[0] <= self.t <= self.window[1]

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        if not self.active:
            return observation
        obs = dict(observation)
        if self.kind == "noise":
            for key in ("image", "context"):
                noisy = obs[key].astype(np.float32) + self._rng.normal(0.0, self.noise_std, obs[key].shape)
                obs[key] = np.clip(noisy, 0, 255).astype(np.uint8)
        elif self.kind == "occlusion":
            image = obs["image"].copy()
            side = max(1, int(round(self.occlusion_frac * image.shape[0])))
            r, c = self._rng.integers(0, image.shape[0] - side + 1, size=2)
            image[r : r + side, c : c + side] = 128
            obs["image"] = image
        else:
            obs["subgoal_image"] = self.wrong_goal.copy()
        return obs


@dataclass
class EpisodeTrace:
    """One traced episode: per step the pose, whether the agent's input was perturbed, and per decision TFDS."""

    route: str
    perturbation: str
    poses: np.ndarray  # (T + 1, 3) world poses, reset included
    perturbed: np.ndarray  # (T,) bool, the observation the agent acted on was perturbed
    log_tfds: np.ndarray  # (T,) log of the mean TFDS over the candidates of each decision
    candidates: list[np.ndarray]  # per decision (K, H, 2) candidate waypoints in the world frame
    executed: list[np.ndarray]  # per decision (H, 2) blended chunk in the world frame
    success: bool
    collisions: int
    path_length: float = float("nan")  # the env's info["path_length"] at the end (metres)
    blocked: np.ndarray | None = None  # (T,) bool, the env's info["collided"]: the step was stopped at an obstacle
    candidate_spread: np.ndarray | None = None  # (T,) metres, :func:`candidate_spread` of each decision's candidates


def _to_world(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    c, s = np.cos(pose[2]), np.sin(pose[2])
    rot = np.array([[c, -s], [s, c]])
    return points @ rot.T + pose[:2]


def _decision_source(agent: Any) -> Any:
    """The object whose ``last_decisions`` describe ``agent``'s plans (None for agents without candidates)."""
    for inner in (agent, getattr(getattr(agent, "nav", None), "agent", None), getattr(agent, "agent", None)):
        if inner is not None and hasattr(inner, "last_decisions"):
            return inner
    return None


def trace_episode(agent: Any, route: str, perturbation: str = "none", window: tuple[int, int] = (20, 40),
                  max_steps: int = 200, seed: int = 0, wrong_goal: np.ndarray | None = None,
                  perturbation_kwargs: Mapping[str, Any] | None = None,
                  env_kwargs: Mapping[str, Any] | None = None, agent_seed: int | None = None) -> EpisodeTrace:
    """Drive ``agent`` for one episode on ``route``, recording poses and (for diffusion agents) every decision.

    The env is reset with ``seed``; the agent's sampler is seeded with ``agent_seed`` (default: ``seed``). With
    ``agent_seed=fpg_gym.evaluation.loop.episode_agent_seed(seed, sampler_seed)`` the trace replays the episode
    that :func:`fpg_gym.evaluate` runs for ``seed``.

    ``agent`` is an :class:`~fpg_gym.wrappers.FPGPolicyWrapper`, or an agent around one (a topological
    navigation agent); agents without candidates (the regression baseline, the expert) get NaN TFDS and no
    candidates.
    """
    import fpg_gym  # noqa: F401

    env = gym.make("fpg/ImageNav-v0", max_episode_steps=max_steps, **dict(env_kwargs or {}))
    if perturbation != "none":
        env = PerturbedObservations(env, perturbation, window, seed=seed, wrong_goal=wrong_goal,
                                    **dict(perturbation_kwargs or {}))
    try:
        obs, info = env.reset(seed=seed, options={"route": route})
        agent.reset(1)
        if hasattr(agent, "seed_episode"):
            agent.seed_episode(0, seed if agent_seed is None else agent_seed)
        source = _decision_source(agent)
        poses, perturbed, log_tfds, candidates, executed = [info["pose"].copy()], [], [], [], []
        spread: list[float] = []
        blocked: list[bool] = []
        terminated = truncated = False
        first = True
        while not (terminated or truncated):
            perturbed.append(bool(getattr(env, "active", False)))
            action, _ = agent.predict({k: v[None] for k, v in obs.items()}, episode_start=np.array([first]))
            first = False
            pose = np.asarray(info["pose"])
            decisions = getattr(source, "last_decisions", None) or []
            if decisions:
                decision = decisions[0]
                log_tfds.append(float(np.log(np.mean(decision.tfds) + 1e-30)))
                spread.append(candidate_spread(np.asarray(decision.candidates)))
                candidates.append(np.stack([_to_world(c, pose) for c in decision.candidates]))
                executed.append(_to_world(decision.chunk, pose))
            else:
                log_tfds.append(float("nan"))
                spread.append(float("nan"))
            obs, _, terminated, truncated, info = env.step(np.asarray(action).reshape(-1))
            poses.append(np.asarray(info["pose"]).copy())
            blocked.append(bool(info["collided"]))
        return EpisodeTrace(route, perturbation, np.asarray(poses), np.asarray(perturbed), np.asarray(log_tfds),
                            candidates, executed, bool(info["is_success"]), int(info["collisions"]),
                            float(info["path_length"]), np.asarray(blocked, dtype=bool), np.asarray(spread))
    finally:
        env.close()


def _study_agent(policy: Any, settings: UncertaintySettings):
    from fpg_gym.tasks.imagenav.policy import imagenav_sampler_config
    from fpg_gym.wrappers import FPGPolicyWrapper

    cfg = imagenav_sampler_config(policy, method="none", blending="weighted", num_candidates=settings.num_candidates,
                                  num_inference_steps=settings.num_inference_steps,
                                  timestep_spacing=settings.timestep_spacing, seed=settings.seed)
    return FPGPolicyWrapper(policy, None, cfg)


def run_uncertainty_study(settings: UncertaintySettings, policy: Any = None, progress: bool = True
                          ) -> tuple[dict[str, Any], list[EpisodeTrace]]:
    """Trace nominal and perturbed episodes; returns the JSON summary (AUROCs) and the traces."""
    from fpg_gym.policies import load_policy
    from fpg_gym.tasks.imagenav.protocol import route_topomaps

    policy = policy if policy is not None else load_policy(settings.checkpoint)
    bad = [p for p in settings.perturbations if p not in PERTURBATIONS]
    if bad:
        raise ValueError(f"unknown perturbations {bad}; expected some of {PERTURBATIONS}")
    routes = list(settings.routes)
    maps = route_topomaps(routes)
    traces: list[EpisodeTrace] = []
    bar = tqdm(total=len(routes) * (1 + len(settings.perturbations)), desc="TFDS study", disable=not progress)
    for i, route in enumerate(routes):
        other = maps[routes[(i + 1) % len(routes)]] if len(routes) > 1 else maps[route][::-1]
        wrong = other[len(other) // 2]
        for kind in ("none", *settings.perturbations):
            traces.append(trace_episode(_study_agent(policy, settings), route, kind, settings.window,
                                        settings.max_steps, settings.seed, wrong_goal=wrong))
            bar.update(1)
    bar.close()
    auroc, auroc_ci = detection_auroc(traces, "log_tfds", settings.perturbations, seed=settings.seed)
    spread_auroc, spread_ci = detection_auroc(traces, "candidate_spread", settings.perturbations, seed=settings.seed)
    from fpg_gym.policies import checkpoint_sha256

    summary = {
        "settings": {**settings.__dict__, "routes": routes,
                     "checkpoint_sha256": checkpoint_sha256(settings.checkpoint)},
        "auroc": auroc,
        "auroc_ci": auroc_ci,
        "auroc_ci_method": f"percentile bootstrap over routes, {AUROC_BOOTSTRAP} resamples",
        "baseline_scores": {"candidate_spread": {"auroc": spread_auroc, "auroc_ci": spread_ci,
                                                 "mean": _mean_by_kind(traces, "candidate_spread",
                                                                       settings.perturbations)}},
        "n_nominal_decisions": int(sum(t.log_tfds.size for t in traces if t.perturbation == "none")),
        "n_perturbed_decisions": {k: int(sum(t.perturbed.sum() for t in traces if t.perturbation == k))
                                  for k in settings.perturbations},
        "mean_log_tfds": _mean_by_kind(traces, "log_tfds", settings.perturbations),
        "episodes": [{"route": t.route, "perturbation": t.perturbation, "success": t.success,
                      "collisions": t.collisions, "steps": int(t.perturbed.size),
                      "log_tfds": [float(v) for v in t.log_tfds],
                      "candidate_spread": [float(v) for v in t.candidate_spread],
                      "perturbed": [bool(v) for v in t.perturbed]}
                     for t in traces],
    }
    return summary, traces


def candidate_spread(candidates: np.ndarray) -> float:
    """The uncertainty score a user would try first: how far a decision's K candidate chunks ``(K, H, 2)`` lie
    from their mean, ``mean_k mean_h |c_kh - mean_k c_kh|`` (metres for ImageNav's robot-frame waypoints)."""
    candidates = np.asarray(candidates, dtype=np.float64)
    if candidates.ndim != 3 or candidates.shape[0] < 1:
        raise ValueError(f"expected candidates of shape (K, H, D) with K >= 1, got {candidates.shape}")
    return float(np.linalg.norm(candidates - candidates.mean(axis=0), axis=-1).mean())


def _scores(trace: EpisodeTrace, score: str) -> np.ndarray:
    values = getattr(trace, score)
    if values is None:
        raise ValueError(f"trace of {trace.route}/{trace.perturbation} holds no {score!r} scores")
    return np.asarray(values, dtype=np.float64)


def _mean_by_kind(traces: Sequence[EpisodeTrace], score: str, perturbations: Sequence[str]) -> dict[str, float]:
    """The mean score of all nominal decisions (``"none"``) and of each perturbation's decisions in its window."""
    return {kind: float(np.mean(np.concatenate([_scores(t, score)[t.perturbed] if kind != "none" else _scores(t, score)
                                                for t in traces if t.perturbation == kind])))
            for kind in ("none", *perturbations)}


def detection_auroc(traces: Sequence[EpisodeTrace], score: str, perturbations: Sequence[str], seed: int = 0
                    ) -> tuple[dict[str, float | None], dict[str, list[float] | None]]:
    """AUROC of a per-decision score (``"log_tfds"`` or ``"candidate_spread"``) separating the decisions inside
    each perturbation's window (and all of them, ``"pooled"``) from every decision of the nominal episodes, with
    the route-bootstrap interval of :func:`route_bootstrap_auroc`."""
    routes = list(dict.fromkeys(t.route for t in traces))
    nominal = [t for t in traces if t.perturbation == "none"]
    if not nominal:
        raise ValueError("the traces hold no nominal episode (perturbation 'none')")
    negatives = np.concatenate([_scores(t, score) for t in nominal])
    auroc: dict[str, float | None] = {}
    auroc_ci: dict[str, list[float] | None] = {}
    by_route_negatives = {r: np.concatenate([_scores(t, score) for t in nominal if t.route == r] or [np.empty(0)])
                          for r in routes}
    for kind in (*perturbations, "pooled"):
        kinds = tuple(perturbations) if kind == "pooled" else (kind,)
        inside = [(t.route, _scores(t, score)[t.perturbed]) for t in traces if t.perturbation in kinds]
        positives = np.concatenate([v for _, v in inside] or [np.empty(0)])
        auroc[kind] = None if kind == "pooled" and not perturbations else _auroc(positives, negatives)
        by_route_positives = {r: np.concatenate([v for route, v in inside if route == r] or [np.empty(0)])
                              for r in routes}
        auroc_ci[kind] = route_bootstrap_auroc(by_route_positives, by_route_negatives, seed=seed)
    return auroc, auroc_ci


def mann_whitney_auroc(positives: np.ndarray, negatives: np.ndarray) -> float:
    """AUROC of scores ``positives`` (label 1) against ``negatives`` (label 0), ties counted half: the
    Mann-Whitney U statistic over ``n_pos * n_neg``, equal to scikit-learn's ``roc_auc_score``."""
    from scipy.stats import rankdata

    ranks = rankdata(np.concatenate([positives, negatives]))
    n_pos, n_neg = positives.size, negatives.size
    return float((ranks[:n_pos].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def route_bootstrap_auroc(positives: Mapping[str, np.ndarray], negatives: Mapping[str, np.ndarray],
                          resamples: int = AUROC_BOOTSTRAP, seed: int = 0,
                          confidence: float = 0.95) -> list[float] | None:
    """Percentile bootstrap interval of the AUROC, resampling routes.

    ``positives`` / ``negatives``: per route, the scores of its perturbed and its nominal decisions (the same
    routes in both). Each resample draws as many routes as there are, with replacement, and pools the drawn
    routes' positives and negatives; a resample without a positive or a negative is drawn again. None with fewer
    than two routes, or without any positive or negative at all.
    """
    if set(positives) != set(negatives):
        raise ValueError("positives and negatives must hold the same routes")
    if resamples < 1 or not 0.0 < confidence < 1.0:
        raise ValueError(f"expected resamples >= 1 and confidence in (0, 1), got {resamples}, {confidence}")
    routes = sorted(positives)
    pos = [np.asarray(positives[r], dtype=np.float64) for r in routes]
    neg = [np.asarray(negatives[r], dtype=np.float64) for r in routes]
    if len(routes) < 2 or not any(p.size for p in pos) or not any(n.size for n in neg):
        return None
    rng = np.random.default_rng(seed)
    values = []
    while len(values) < resamples:
        drawn = rng.integers(0, len(routes), size=len(routes))
        p, n = np.concatenate([pos[i] for i in drawn]), np.concatenate([neg[i] for i in drawn])
        if p.size and n.size:
            values.append(mann_whitney_auroc(p, n))
    tail = 100 * (1 - confidence) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return [float(lo), float(hi)]


def _auroc(positives: np.ndarray, negatives: np.ndarray) -> float | None:
    return None if positives.size == 0 or negatives.size == 0 else mann_whitney_auroc(positives, negatives)


def plot_uncertainty(traces: Sequence[EpisodeTrace], path: str | Path, route: str | None = None) -> Path:
    """log TFDS along the nominal and the perturbed episodes of one route, the perturbation window shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    route = route or traces[0].route
    chosen = [t for t in traces if t.route == route]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 3.2))
    colours = {"none": "#222222", "noise": "#D55E00", "occlusion": "#0072B2", "wrong_goal": "#009E73"}
    for t in chosen:
        ax.plot(np.arange(t.log_tfds.size), t.log_tfds, color=colours.get(t.perturbation, "grey"),
                lw=1.8 if t.perturbation == "none" else 1.2, label=t.perturbation)
        if t.perturbed.any():
            steps = np.flatnonzero(t.perturbed)
            ax.axvspan(steps[0], steps[-1], color="#cccccc", alpha=0.15, lw=0)
    ax.set_xlabel("step")
    ax.set_ylabel("log TFDS")
    ax.set_title(f"TFDS along nominal and perturbed episodes ({route}; shaded: perturbation window)", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectory_figure(traces: Mapping[str, EpisodeTrace], path: str | Path, every: int = 6) -> Path:
    """One panel per method: the scene map, sampled candidates (purple) every ``every`` decisions, executed path (red).

    ``traces`` maps a method name to a trace of the same route. The map is the env's top-down render at reset
    (expert path orange, topological nodes blue with the first subgoal yellow, goal disk green, obstacles dark);
    a legend below the panels names every line and marker.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    import fpg_gym  # noqa: F401

    first = next(iter(traces.values()))
    env = gym.make("fpg/ImageNav-v0", render_mode="rgb_array", depth=False)
    try:
        env.reset(seed=0, options={"route": first.route})
        background = env.render()
        half = env.unwrapped.scene.half
    finally:
        env.close()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = min(4, len(traces))
    rows = -(-len(traces) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.7 * rows + 0.9), squeeze=False, layout="constrained")
    for ax in axes.flat[len(traces):]:
        ax.axis("off")
    candidate_colour, path_colour = "#9b30d9", "#d62728"
    for ax, (name, trace) in zip(axes.flat, traces.items(), strict=False):
        ax.imshow(background, extent=(-half, half, -half, half))
        ax.set_xlim(-half, half)
        ax.set_ylim(-half, half)
        for k in range(0, len(trace.candidates), every):
            for cand in trace.candidates[k]:
                ax.plot(cand[:, 0], cand[:, 1], color=candidate_colour, lw=0.6, alpha=0.6)
        ax.plot(trace.poses[:, 0], trace.poses[:, 1], color=path_colour, lw=1.8)
        ax.plot(*trace.poses[0, :2], "o", color="white", mec="black", ms=6)
        outcome = "success" if trace.success else "failure"
        ax.set_title(f"{name}\n{outcome}, {trace.collisions} collision{'s' if trace.collisions != 1 else ''}",
                     fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
    rgb = np.array([[255, 150, 30], [40, 90, 230], [250, 230, 40], [40, 180, 70], [60, 60, 70]]) / 255
    handles = [
        Line2D([], [], color=path_colour, lw=1.8, label="executed path"),
        Line2D([], [], color=candidate_colour, lw=0.8, alpha=0.8,
               label="sampled candidates (" + (f"every {every} decisions)" if every > 1 else "every decision)")),
        Line2D([], [], ls="none", marker="o", color="white", mec="black", ms=6, label="start"),
        Line2D([], [], color=rgb[0], lw=2, label="expert (A*) path"),
        Line2D([], [], ls="none", marker="o", color=rgb[1], ms=4, label="topological-map nodes"),
        Line2D([], [], ls="none", marker="o", color=rgb[2], ms=4, label="first subgoal node"),
        Line2D([], [], ls="none", marker="o", color=rgb[3], ms=9, label="goal (success radius)"),
        Patch(facecolor=rgb[4], label="obstacle"),
    ]
    fig.legend(handles=handles, loc="outside lower center", ncol=4, fontsize=8, frameon=False)
    fig.suptitle(f"fpg/ImageNav-v0 route {first.route}, one episode per method "
                 f"(map {2 * half:g} m x {2 * half:g} m, north up)", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def figure_for_settings(settings: Any, path: str | Path, route: str | None = None, every: int = 6) -> Path:
    """:func:`trajectory_figure` of every row of an :class:`~fpg_gym.tasks.imagenav.protocol.ImageNavEvalSettings`.

    One episode per row on ``route`` (default: the settings' first route), with the row's own agent and
    localisation: the episode ``eval imagenav`` runs first on that route (env seed ``seed_start + 1000 * r`` for
    route index ``r``, the runner's sampler seeding), so each panel's outcome is that episode's row in the table.
    """
    from fpg_gym.evaluation.loop import episode_agent_seed
    from fpg_gym.tasks.imagenav.protocol import IMAGENAV_METHODS, _load_policies, imagenav_agent, route_topomaps

    route = route or settings.route_ids()[0]
    seed = settings.seed_start + 1000 * list(settings.route_ids()).index(route) if route in settings.route_ids() \
        else settings.seed_start
    policies = _load_policies(settings)
    topomaps = route_topomaps(settings.route_ids()) if settings.localization == "learned" else None
    traces = {}
    for method in settings.methods:
        agent = imagenav_agent(settings, method, policies, topomaps)
        kwargs = {"expert_obs": True} if IMAGENAV_METHODS[method][0] == "expert" else {}
        traces[method] = trace_episode(agent, route, max_steps=settings.max_episode_steps, env_kwargs=kwargs,
                                       seed=seed, agent_seed=episode_agent_seed(seed, 0))
    return trajectory_figure(traces, path, every=every)
