"""A planning expert for PushT: greedy push primitives evaluated on a copy of the pymunk world.

The expert repeatedly chooses one *push* and executes it:

* Candidate contacts are points on the T's outline (every ~12 px on each of its 8 edges), each with its outward
  normal ``n``, kept only if a circle of the agent's radius fits against it and the ray along ``n`` leads out of the
  T's padded convex hull without touching the block (so the agent can come in along it).
* A push at a contact is: targets ramping from the pre-contact point ``c + n * (r + gap)`` to
  ``c + n * (r - depth)`` at a constant speed, one hold step, then two steps back to the same contact's
  pre-contact point (on the moved block). The block only moves while it is pushed (the space has damping 0 and
  frictionless contacts), so where it ends is set by the push.
* Each decision ranks the contacts by the first-order decrease of the block's keypoint error (RMS distance of
  Diffusion Policy's 9 keypoints to the goal's) per pixel pushed, simulates the best ones at several depths on a
  private copy of the world (:class:`PushTSim`, same PD controller and physics steps as the env), and picks the
  largest error decrease per env step, counting the travel to the contact. If the agent already waits at the
  chosen contact it pushes; otherwise it travels there (straight when the segment is clear of the block, otherwise
  out along its current free direction, around the block's padded hull, and in along the contact's ray), settles
  and decides again from the exact state.

Targets move at most ``travel_speed`` px per 10 Hz step on the way and ``push_speed`` during pushes, giving
smooth, piecewise-straight paths rather than jittery sampled actions. Everything is deterministic: the same
initial state gives the same actions.

Example::

    import gymnasium as gym
    import fpg_gym
    from fpg_gym.tasks.pusht.expert import PushTExpert

    env = gym.make("fpg/PushT-v0")
    obs, info = env.reset(seed=0)
    expert = PushTExpert()
    expert.reset(env)
    done = False
    while not done:
        obs, reward, terminated, truncated, info = env.step(expert.act(env))
        done = terminated or truncated
"""

from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import shapely.geometry as sg

from fpg_gym.tasks.pusht import geometry as G

__all__ = ["ExpertEpisode", "PushTExpert", "PushTSim", "keypoint_error", "run_expert_episode"]

logger = logging.getLogger(__name__)

#: Outline of the T in block body coordinates (bar then stem), counter-clockwise in pymunk's (y-down drawn) frame.
T_OUTLINE: np.ndarray = np.array(
    [(-60, 0), (60, 0), (60, 30), (15, 30), (15, 120), (-15, 120), (-15, 30), (-60, 30)], dtype=np.float64
)
_GOAL_KEYPOINTS = G.dp_keypoints(G.GOAL_POSE[:2], G.GOAL_POSE[2])


def keypoint_error(position: Any, angle: float) -> float:
    """RMS distance (px) of Diffusion Policy's 9 block keypoints to their goal positions."""
    kps = G.dp_keypoints(position, angle)
    return float(np.sqrt(np.mean(np.sum((kps - _GOAL_KEYPOINTS) ** 2, axis=1))))


def _unwrap(env: gym.Env) -> Any:
    base = env.unwrapped
    if base.space is None:
        raise RuntimeError("the env must be reset before the expert can read its state")
    return base


@dataclass(frozen=True)
class WorldState:
    """Everything that evolves in the PushT world: agent position/velocity, block pose and velocities."""

    agent_pos: tuple[float, float]
    agent_vel: tuple[float, float]
    block_pos: tuple[float, float]
    block_angle: float
    block_vel: tuple[float, float]
    block_angvel: float

    @classmethod
    def of(cls, base: Any) -> WorldState:
        """Read the state of a (unwrapped, reset) :class:`~fpg_gym.tasks.pusht.env.PushTEnv` or :class:`PushTSim`."""
        a, b = base.agent, base.block
        return cls(tuple(a.position), tuple(a.velocity), tuple(b.position), float(b.angle), tuple(b.velocity),
                   float(b.angular_velocity))


class PushTSim:
    """A private copy of the PushT world for planning.

    It owns a raw :class:`~fpg_gym.tasks.pusht.env.PushTEnv` (state observations, no rendering) whose bodies are set
    directly with :meth:`load` (angle before position, so the block's origin lands exactly on the given one) and
    stepped with :meth:`step`, the env's own PD loop without the reward computation. Without contact a loaded copy
    reproduces the env bit for bit; in contact it can differ by pymunk's warm-started contact impulses.
    """

    def __init__(self) -> None:
        from fpg_gym.tasks.pusht.env import PushTEnv

        self.env = PushTEnv(obs_type="state", render_mode=None)
        self.env.reset(seed=0)
        self.space, self.agent, self.block = self.env.space, self.env.agent, self.env.block

    def load(self, state: WorldState) -> None:
        """Set every body to ``state``."""
        self.block.angle = state.block_angle
        self.block.position = state.block_pos
        self.block.velocity = state.block_vel
        self.block.angular_velocity = state.block_angvel
        self.agent.position = state.agent_pos
        self.agent.velocity = state.agent_vel

    def step(self, target: Any) -> None:
        """One 10 Hz control step towards ``target`` (the env's PD controller, 10 physics steps)."""
        tx, ty = float(target[0]), float(target[1])
        agent, dt, space = self.agent, G.SIM_DT, self.space
        for _ in range(G.N_SUBSTEPS):
            px, py = agent.position
            vx, vy = agent.velocity
            agent.velocity = (vx + (G.K_P * (tx - px) + G.K_V * (0.0 - vx)) * dt,
                              vy + (G.K_P * (ty - py) + G.K_V * (0.0 - vy)) * dt)
            space.step(dt)

    def block_pose(self) -> tuple[np.ndarray, float]:
        return np.array(self.block.position, dtype=np.float64), float(self.block.angle)


# ------------------------------------------------------------------------------------------- geometry
@dataclass(frozen=True)
class _Contact:
    point: np.ndarray  # contact point on the outline, body frame
    normal: np.ndarray  # outward unit normal, body frame
    exit: np.ndarray  # first point along the normal ray outside the padded hull (agent centre), body frame


def _outward_normals(poly: np.ndarray) -> np.ndarray:
    nxt = np.roll(poly, -1, axis=0)
    edges = nxt - poly
    area2 = float(np.sum(poly[:, 0] * nxt[:, 1] - nxt[:, 0] * poly[:, 1]))
    sign = 1.0 if area2 > 0 else -1.0  # CCW (positive area): outward normal is (ey, -ex)
    normals = sign * np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    return normals / np.linalg.norm(normals, axis=1, keepdims=True)


def _build_contacts(spacing: float, gap: float, hull_margin: float) -> tuple[list[_Contact], Any, Any]:
    r = G.AGENT_RADIUS
    tee = sg.Polygon(T_OUTLINE)
    hull = tee.convex_hull.buffer(r + hull_margin, quad_segs=4)
    normals = _outward_normals(T_OUTLINE)
    contacts: list[_Contact] = []
    for i, (a, n) in enumerate(zip(T_OUTLINE, normals, strict=True)):
        b = T_OUTLINE[(i + 1) % len(T_OUTLINE)]
        length = float(np.linalg.norm(b - a))
        count = max(2, int(length // spacing) + 1)
        for s in np.linspace(3.0, length - 3.0, count):
            c = a + (b - a) * (s / length)
            touch = c + n * r
            if tee.distance(sg.Point(touch)) < r - 0.5:
                continue  # the agent cannot touch c without hitting another edge first
            exit_point = None
            for d in np.arange(r + gap, 400.0, 2.0):
                p = c + n * d
                if tee.distance(sg.Point(p)) < r + 1.0:
                    break
                if not hull.contains(sg.Point(p)):
                    exit_point = p
                    break
            if exit_point is not None:
                contacts.append(_Contact(c, n, exit_point))
    return contacts, tee, hull


def _to_world(points: np.ndarray, pos: np.ndarray, angle: float) -> np.ndarray:
    return G.rotate_points(np.atleast_2d(points), angle) + pos


def _to_body(points: np.ndarray, pos: np.ndarray, angle: float) -> np.ndarray:
    return G.rotate_points(np.atleast_2d(points) - pos, -angle)


def _travel_targets(points: np.ndarray, speed: float, lead: float = 2.0) -> np.ndarray:
    """Targets along a polyline: a trapezoidal speed profile (peak ``speed`` px/step) with velocity feed-forward.

    The PD controller lags a moving target by ``K_V / K_P`` seconds of motion (2 control steps), so each target is
    placed ``lead`` steps of motion ahead along the local tangent; the agent then follows the path closely instead of
    cutting its corners. The last target is the path's end point.
    """
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-9])
    points, seg = points[keep], seg[seg > 1e-9]
    total = float(seg.sum())
    if total < 1e-9:
        return points[-1:].copy()
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    # trapezoid: ramp up over 2 steps, down over 3 (distance-limited for short paths)
    s_list, v_list, s, v = [], [], 0.0, 0.0
    while s < total - 1e-6:
        remaining = total - s
        v = min(speed, v + speed / 2, max(remaining / 2.0, 0.5))
        s = min(total, s + v)
        s_list.append(s)
        v_list.append(v)
    s_arr, v_arr = np.array(s_list), np.array(v_list)
    v_arr[-1] = 0.0
    pos = np.stack([np.interp(s_arr, cum, points[:, k]) for k in range(2)], axis=1)
    seg_idx = np.clip(np.searchsorted(cum, s_arr, side="right") - 1, 0, len(seg) - 1)
    tangent = (points[seg_idx + 1] - points[seg_idx]) / seg[seg_idx, None]
    return pos + tangent * (lead * v_arr)[:, None]


# ------------------------------------------------------------------------------------------- expert
@dataclass
class _Plan:
    contact: int
    depth: float
    speed: float
    gain: float  # error decrease (px)
    steps: float  # estimated env steps, travel included
    ready: bool


class PushTExpert:
    """Greedy push-primitive planner for ``fpg/PushT-v0`` (see the module docstring).

    Args:
        travel_speed: target speed (px per step) when moving between contacts.
        push_speeds: target speed (px per step) for each push depth (same length as ``push_depths``).
        push_depths: how far (px) past the contact the push target goes.
        top_k: contacts simulated per decision (ranked by first-order error decrease).
        spacing: distance (px) between candidate contacts along an edge.
        gap: clearance (px) between the agent and the block before a push.
        hull_margin: clearance (px) of the travel route around the block's convex hull.
        ready_tol: the agent counts as waiting at a contact when within this distance (px) of its pre-contact point
            (the push is then simulated from the agent's exact state).
        settle_steps: at most this many steps holding a reached pre-contact point until the agent is on it.
    """

    def __init__(self, travel_speed: float = 25.0, push_depths: tuple[float, ...] = (1.0, 3.0, 8.0, 16.0, 32.0),
                 push_speeds: tuple[float, ...] = (1.0, 2.0, 4.0, 6.0, 8.0), top_k: int = 10, spacing: float = 12.0,
                 gap: float = 2.0, hull_margin: float = 8.0, ready_tol: float = 6.0,
                 settle_steps: int = 2) -> None:
        if len(push_depths) != len(push_speeds):
            raise ValueError("push_depths and push_speeds must have the same length")
        self.travel_speed = float(travel_speed)
        self.push_depths = tuple(float(d) for d in push_depths)
        self.push_speeds = tuple(float(v) for v in push_speeds)
        self.top_k = int(top_k)
        self.gap = float(gap)
        self.ready_tol = float(ready_tol)
        self.settle_steps = int(settle_steps)
        self.spacing, self.hull_margin = float(spacing), float(hull_margin)
        self.contacts, self._tee, self._hull = _build_contacts(spacing, gap, hull_margin)
        self._points = np.stack([c.point for c in self.contacts])
        self._normals = np.stack([c.normal for c in self.contacts])
        self._hull_ring = self._hull.exterior
        self.sim = PushTSim()
        self._queue: deque[np.ndarray] = deque()
        self._settle: tuple[np.ndarray, int] | None = None
        self.decisions = 0

    # ------------------------------------------------------------------ public API
    def settings(self) -> dict[str, Any]:
        """The constructor arguments (JSON-serialisable)."""
        return {"travel_speed": self.travel_speed, "push_depths": list(self.push_depths),
                "push_speeds": list(self.push_speeds), "top_k": self.top_k, "spacing": self.spacing, "gap": self.gap,
                "hull_margin": self.hull_margin, "ready_tol": self.ready_tol, "settle_steps": self.settle_steps}

    def reset(self, env: gym.Env | None = None) -> None:
        """Forget the current plan (call after ``env.reset``)."""
        self._queue.clear()
        self._settle = None
        self.decisions = 0

    def act(self, env: gym.Env) -> np.ndarray:
        """The next action (agent target, px) for the current state of ``env``."""
        base = _unwrap(env)
        if not self._queue and self._settle is not None:
            target, left = self._settle
            agent = np.array(base.agent.position)
            speed = float(np.linalg.norm(base.agent.velocity))
            if left > 0 and (np.linalg.norm(agent - target) > 0.6 * self.ready_tol or speed > 40.0):
                self._settle = (target, left - 1)
                return target.copy()
            self._settle = None
        if not self._queue:
            self._decide(base)
        return self._queue.popleft().copy()

    # ------------------------------------------------------------------ planning
    def _pre_contact(self, idx: np.ndarray | int, pos: np.ndarray, angle: float) -> np.ndarray:
        body = self._points[idx] + self._normals[idx] * (G.AGENT_RADIUS + self.gap)
        return _to_world(body, pos, angle)

    def _first_order_rates(self, pos: np.ndarray, angle: float) -> np.ndarray:
        """d(error^2)/d(push px) for each contact (negative = improving)."""
        cog = _to_world(np.array(G.BLOCK_COG), pos, angle)[0]
        c_w = _to_world(self._points, pos, angle)
        u = -G.rotate_points(self._normals, angle)  # push direction (into the block)
        rel = c_w - cog
        cross = rel[:, 0] * u[:, 1] - rel[:, 1] * u[:, 0]
        inertia = 2 * 1500.0  # the env's moment (2 x moment_for_poly of the bar) = 3000
        eff = 1.0 / G.BLOCK_MASS + cross**2 / inertia
        v = u / G.BLOCK_MASS / eff[:, None]  # COG velocity per unit push
        w = cross / inertia / eff  # angular velocity per unit push
        kps = G.dp_keypoints(pos, angle)
        err = kps - _GOAL_KEYPOINTS  # (9, 2)
        arm = kps - cog  # (9, 2)
        # point velocity = v + w x arm = v + w * (-arm_y, arm_x)
        vel = v[:, None, :] + w[:, None, None] * np.stack([-arm[:, 1], arm[:, 0]], axis=1)[None]
        return 2 * np.mean(np.sum(err[None] * vel, axis=2), axis=1)

    def _travel_path(self, start: np.ndarray, idx: int, pos: np.ndarray, angle: float) -> np.ndarray:
        """Waypoints (world) from ``start`` to contact ``idx``'s pre-contact point, avoiding the block."""
        goal_b = self.contacts[idx].point + self.contacts[idx].normal * (G.AGENT_RADIUS + self.gap)
        start_b = _to_body(start, pos, angle)[0]
        r = G.AGENT_RADIUS
        if sg.LineString([start_b, goal_b]).distance(self._tee) >= r + 1.0:
            return _to_world(np.stack([start_b, goal_b]), pos, angle)
        pts = [start_b]
        cur = start_b
        if self._hull.contains(sg.Point(cur)):
            # leave the hull along the clear direction that exits it soonest
            best = None
            for a in np.linspace(0, 2 * np.pi, 24, endpoint=False):
                d = np.array([math.cos(a), math.sin(a)])
                for s in np.arange(2.0, 300.0, 3.0):
                    p = cur + d * s
                    if self._tee.distance(sg.Point(p)) < r + 0.5:
                        break
                    if not self._hull.contains(sg.Point(p)):
                        if best is None or s < best[0]:
                            best = (s, p)
                        break
            if best is not None:
                cur = best[1]
                pts.append(cur)
        exit_b = self.contacts[idx].exit
        ring = self._hull_ring
        s0, s1 = ring.project(sg.Point(cur)), ring.project(sg.Point(exit_b))
        total = ring.length
        fwd = (s1 - s0) % total
        arc = np.linspace(0, fwd, max(2, int(fwd / 10) + 1)) if fwd <= total / 2 else \
            -np.linspace(0, total - fwd, max(2, int((total - fwd) / 10) + 1))
        for a in arc:
            p = ring.interpolate((s0 + a) % total)
            pts.append(np.array([p.x, p.y]))
        pts += [exit_b, goal_b]
        return _to_world(np.stack(pts), pos, angle)

    def _push_targets(self, idx: int, depth: float, speed: float, start: np.ndarray, pos: np.ndarray,
                      angle: float) -> np.ndarray:
        c = self.contacts[idx]
        end = _to_world(c.point + c.normal * (G.AGENT_RADIUS - depth), pos, angle)[0]
        dist = float(np.linalg.norm(end - start))
        n = max(1, math.ceil(dist / speed))
        ramp = start + (end - start) * (np.arange(1, n + 1) / n)[:, None]
        return np.concatenate([ramp, end[None]])

    def _simulate(self, state: WorldState, targets: np.ndarray, idx: int) -> tuple[np.ndarray, float, np.ndarray]:
        """Run the push ``targets`` then two retreat steps on the copy; final block pose and retreat targets."""
        sim = self.sim
        sim.load(state)
        for t in targets:
            sim.step(t)
        pos, angle = sim.block_pose()
        back = self._pre_contact(idx, pos, angle)[0]
        agent = np.array(sim.agent.position)
        retreat = np.stack([agent + (back - agent) * 0.6, back])
        for t in retreat:
            sim.step(t)
        pos, angle = sim.block_pose()
        return pos, angle, retreat

    def _decide(self, base: Any) -> None:
        self.decisions += 1
        state = WorldState.of(base)
        pos, angle = np.array(state.block_pos), state.block_angle
        agent = np.array(state.agent_pos)
        err0 = keypoint_error(pos, angle)
        rates = self._first_order_rates(pos, angle)
        pre = self._pre_contact(np.arange(len(self.contacts)), pos, angle)
        dist = np.linalg.norm(pre - agent, axis=1)
        order = np.argsort(rates)
        near = [i for i in np.argsort(dist)[:6] if rates[i] < 0]
        cand = list(dict.fromkeys([int(i) for i in order[: self.top_k] if rates[i] < 0] + [int(i) for i in near]))
        best: _Plan | None = None
        for idx in cand:
            ready = dist[idx] <= self.ready_tol
            start_state = state if ready else WorldState(tuple(pre[idx]), (0.0, 0.0), state.block_pos,
                                                         state.block_angle, (0.0, 0.0), 0.0)
            start = agent if ready else pre[idx]
            travel = 0.0 if ready else 3.0 + dist[idx] * 1.25 / self.travel_speed
            for depth, speed in zip(self.push_depths, self.push_speeds, strict=True):
                targets = self._push_targets(idx, depth, speed, start, pos, angle)
                p1, a1, _ = self._simulate(start_state, targets, idx)
                gain = err0 - keypoint_error(p1, a1)
                steps = travel + len(targets) + 2
                if gain > 0 and (best is None or gain / steps > best.gain / best.steps):
                    best = _Plan(idx, depth, speed, gain, steps, bool(ready))
        if best is None:
            # no push improves: back off and push the most promising contact gently from wherever it is
            idx = int(order[0])
            best = _Plan(idx, self.push_depths[0], self.push_speeds[0], 0.0, 1.0, bool(dist[idx] <= self.ready_tol))
        if best.ready:
            targets = self._push_targets(best.contact, best.depth, best.speed, agent, pos, angle)
            _, _, retreat = self._simulate(state, targets, best.contact)
            self._queue.extend(targets)
            self._queue.extend(retreat)
        else:
            path = self._travel_path(agent, best.contact, pos, angle)
            waypoints = _travel_targets(path, self.travel_speed)
            self._queue.extend(waypoints)
            # after the last waypoint, hold the pre-contact point until the agent has settled on it
            self._settle = (waypoints[-1], self.settle_steps)
        logger.debug("decision %d: err %.2f contact %d depth %.1f ready %s gain %.2f", self.decisions, err0,
                     best.contact, best.depth, best.ready, best.gain)


# ------------------------------------------------------------------------------------------- episodes
@dataclass
class ExpertEpisode:
    """One expert rollout: per step ``states`` (T, 5), ``keypoints`` (T, 9, 2), ``actions`` (T, 2), ``n_contacts``."""

    seed: int
    states: np.ndarray
    keypoints: np.ndarray
    actions: np.ndarray
    n_contacts: np.ndarray
    rewards: np.ndarray
    success: bool
    max_reward: float

    def __len__(self) -> int:
        return len(self.actions)


def run_expert_episode(seed: int, expert: PushTExpert | None = None, max_steps: int = 300,
                       reset_distribution: str = "gym-pusht", render_images: bool = False,
                       image_size: int = 96) -> tuple[ExpertEpisode, np.ndarray | None]:
    """Roll out the expert from ``env.reset(seed=seed)`` for at most ``max_steps`` steps.

    The observation recorded at step ``t`` is the one the action ``t`` was chosen from (Diffusion Policy's
    replay-buffer convention). Returns the episode and, with ``render_images``, the ``(T, image_size, image_size, 3)``
    uint8 frames (the env's pixel observation before each action).
    """
    from fpg_gym.tasks.pusht.env import PushTEnv

    env = PushTEnv(obs_type="pixels_agent_pos" if render_images else "state", render_mode=None,
                   reset_distribution=reset_distribution, observation_width=image_size,
                   observation_height=image_size)
    expert = expert or PushTExpert()
    obs, info = env.reset(seed=seed)
    expert.reset(env)
    states, kps, actions, contacts, rewards, images = [], [], [], [], [], []
    success = False
    for _ in range(max_steps):
        state = np.array([*env.agent.position, *env.block.position, env.block.angle % (2 * np.pi)])
        states.append(state)
        kps.append(G.dp_keypoints(env.block.position, env.block.angle))
        if render_images:
            images.append(obs["pixels"])
        action = expert.act(env)
        obs, reward, terminated, _, info = env.step(action)
        actions.append(action)
        contacts.append(info["n_contacts"])
        rewards.append(reward)
        if terminated:
            success = True
            break
    env.close()
    ep = ExpertEpisode(seed, np.array(states), np.array(kps), np.array(actions), np.array(contacts, dtype=np.float64),
                       np.array(rewards), success, float(max(rewards)) if rewards else 0.0)
    return ep, (np.stack(images) if render_images else None)
