"""PushT: push a T-shaped block into a goal pose with a kinematic circular agent.

## Description

A re-implementation of the PushT task of *Diffusion Policy* (Chi et al., 2023) as packaged by
`gym-pusht` (``gym_pusht/PushT-v0``), written to reproduce its trajectories, rewards and pixels
so that policies trained on Diffusion Policy's PushT data can be evaluated here. The world is a
512 x 512 pixel square bounded by four static segments (radius 2) from ``(5, 5)`` to
``(506, 506)``. A kinematic circle (radius 15) is driven towards the commanded position by a PD
velocity controller, and pushes a dynamic T block (mass 1) towards the fixed goal pose
``(256, 256, pi/4)``. Physics is pymunk (Chipmunk) with no gravity, space damping 0 (the block
keeps no velocity from one 10 ms physics step to the next: it moves only while pushed) and
frictionless contacts (the original sets ``friction`` on the bodies, which pymunk ignores, so the
shapes keep pymunk's default friction 0).

Each :meth:`step` runs 10 physics steps of 10 ms (100 Hz simulation, 10 Hz control). At every
physics step the agent's velocity is updated as
``v += (K_P * (action - p) + K_V * (0 - v)) * dt`` with ``K_P = 100``, ``K_V = 20``.

The geometry (two boxes 120 x 30 and 30 x 90 in body coordinates, centre of gravity ``(0, 45)``,
moment of inertia 3000) and all other constants live in :mod:`fpg_gym.tasks.pusht.geometry`.

## Action Space

``Box(0, 512, (2,), float32)``: the target position ``(x, y)`` of the agent in pixels, as in
gym-pusht. Actions are **not clipped**: as in gym-pusht and Diffusion Policy, a target outside
``[0, 512]^2`` is used as given (the kinematic agent then leaves the arena; the block cannot
cross the walls). The action is converted to float64 without rounding. An action whose shape is
not ``(2,)`` or that contains NaN or inf raises ``ValueError``.

## Observation Space

Selected by ``obs_type``:

* ``"state"``: ``Box(0, [512, 512, 512, 512, 2 pi], (5,), float64)``: agent x, y, block x, y,
  block angle mod 2 pi.
* ``"keypoints"``: ``Box(0, 512, (20,), float64)``: Diffusion Policy's 9 block keypoints
  (x0, y0, x1, y1, ...) then agent x, y.
* ``"environment_state_agent_pos"``: ``Dict(environment_state=Box(0, 512, (16,), float64),
  agent_pos=Box(0, 512, (2,), float64))``: the 8 corners of the T's two boxes (gym-pusht's
  ``get_keypoints`` order) and the agent position.
* ``"pixels"``: ``Box(0, 255, (H, W, 3), uint8)`` with ``H = observation_height``,
  ``W = observation_width`` (96 x 96): the rendered scene.
* ``"pixels_agent_pos"``: ``Dict(pixels=..., agent_pos=Box(0, 512, (2,), float64))``.

The block's keypoints and corners can lie a few units outside ``[0, 512]`` when the block is near a wall
(reset seed 63): the spaces are Diffusion Policy's and gym-pusht's, kept exactly, including this.

Block ``x, y`` is the block body's origin (the middle of the top edge of the T's bar), not its
centre of gravity. The ``keypoints`` observation is the 20-d ``obs`` that Diffusion Policy's
lowdim PushT policies consume (``PushTKeypointsEnv`` with ``agent_keypoints=False``; that env
appends a 20-d all-ones visibility mask, which its runner strips). Pixels are drawn with pygame
on a 512 x 512 canvas exactly as gym-pusht / Diffusion Policy draw them (white background, light
green goal T, light gray walls, light slate gray block with a darker 2-px outline, royal blue agent
with a lighter core, and pymunk's red contact markers), then resized with ``cv2.resize`` (bilinear).

## Rewards

``clip(coverage / 0.95, 0, 1)``, where ``coverage`` is the area of the intersection of the block's
and the goal's polygons (shapely) divided by the goal's area. The reward is a ``numpy.float64`` scalar (a
subclass of Python's ``float``), the type gym-pusht's ``np.clip`` returns.

## Starting State

The agent is placed at ``(ax, ay)`` and the block at ``(bx, by, angle)`` (position set before the
angle, as gym-pusht does, so the angle rotates the block about its centre of gravity), followed by
one 10 ms physics step. The sample depends on ``reset_distribution``:

* ``"gym-pusht"`` (default, gym-pusht >= 0.1.6): with the env's ``np_random`` (seeded by
  ``reset(seed=...)``): ``ax, ay = integers(50, 450)`` twice, ``bx, by = integers(100, 400)`` twice,
  ``angle = uniform(-pi, pi)``. Same seed, same initial state as gym-pusht.
* ``"legacy"`` (Diffusion Policy and gym-pusht <= 0.1.5): ``rs = np.random.RandomState(seed)``,
  ``ax, ay = rs.randint(50, 450)``, ``bx, by = rs.randint(100, 400)``, ``angle = rs.randn() * 2 pi - pi``.
  Same seed, same initial state as Diffusion Policy's ``env.seed(seed); env.reset()`` (so
  Diffusion Policy's test seeds 100000... give its evaluation episodes). When ``reset`` gets no
  seed, the ``RandomState`` seed is drawn from the env's ``np_random``, so a seeded first reset
  makes the following resets reproducible too.

``options={"reset_to_state": [ax, ay, bx, by, angle]}`` sets the state directly (the same way).

## Episode End

* Termination (and ``info["is_success"]``): ``coverage > 0.95``.
* Truncation: by the ``TimeLimit`` of ``gym.make("fpg/PushT-v0")`` (300 steps, as gym-pusht);
  the raw env never truncates.

## Info

``pos_agent``, ``vel_agent`` (2,), ``block_pose`` (x, y, raw angle), ``goal_pose`` (3,),
``n_contacts`` (``ceil(contact points during the step / 1000)``: gym-pusht's formula, so 1 when
anything touched and 0 otherwise), ``is_success`` (bool); ``step`` also returns ``coverage``.
These are gym-pusht's keys.

## Arguments

* ``obs_type``: one of ``"state"`` (default), ``"keypoints"``, ``"environment_state_agent_pos"``,
  ``"pixels"``, ``"pixels_agent_pos"``.
* ``render_mode``: ``"rgb_array"`` (default, as gym-pusht), ``"human"`` or None. ``"human"`` shows the 512 x 512
  canvas in a pygame window, as gym-pusht does, at most 100 frames a second (gym-pusht's rate); it is drawn at
  :meth:`reset` and at every :meth:`step` (gym-pusht draws it at reset and at each :meth:`render` call; a
  :meth:`render` right after a step draws nothing new here, so loops written for either work), and :meth:`render`
  returns None. Pixel observations stay available in human mode (gym-pusht returns None for them). Without a
  display, set ``SDL_VIDEODRIVER=dummy``.
* ``reset_distribution``: ``"gym-pusht"`` (default) or ``"legacy"``, see Starting State.
* ``block_cog``: optional centre of gravity (x, y) of the block in body coordinates, overriding ``(0, 45)``.
* ``damping``: optional pymunk space damping (fraction of velocity kept per second, >= 0), overriding 0.
* ``observation_width``, ``observation_height``: size of pixel observations (96 x 96).
* ``visualization_width``, ``visualization_height``: size of :meth:`render` frames (680 x 680); these
  show the last action as a red cross, as gym-pusht does.

Unknown keyword arguments raise ``TypeError``; invalid values raise ``ValueError``.

## Version History

* v0: initial version, matching gym-pusht 0.1.8 (and Diffusion Policy with ``reset_distribution="legacy"``).
  Later additions that change no trajectory, observation or reward value: ``render_mode="human"``, and rewards
  returned as ``numpy.float64`` like gym-pusht's (they were Python floats of the same value).
"""

from __future__ import annotations

import importlib.metadata
import logging
import math
import os
import sys
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
import shapely.geometry as sg
from gymnasium import spaces

from fpg_gym.tasks.pusht import geometry as G
from fpg_gym.tasks.pusht.settings import PUSHT_OBS_TYPES

__all__ = ["OBS_TYPES", "RESET_DISTRIBUTIONS", "VERIFIED_PYMUNK", "PushTEnv", "pymunk_version"]

logger = logging.getLogger(__name__)

OBS_TYPES: tuple[str, ...] = PUSHT_OBS_TYPES
RESET_DISTRIBUTIONS: tuple[str, ...] = ("gym-pusht", "legacy")

_PYMUNK_HAS_ON_COLLISION = hasattr(pymunk.Space, "on_collision")  # pymunk >= 7

#: pymunk releases whose trajectories were verified to match gym-pusht 0.1.8 on pymunk 6.11.1 bit for bit:
#: 6.6.0-6.11.1 and 7.0.0-7.3.1. pymunk 7.4.0 (Munk2D 2.4.1) resolves some contacts differently, so pushing
#: trajectories drift apart from the original.
VERIFIED_PYMUNK: str = ">=6.6,<7.4"
#: pygame releases whose drawing was verified to give gym-pusht's pixels (2.6.0, 2.6.1).
VERIFIED_PYGAME: str = ">=2.6,<2.7"
_pymunk_warned = False


def _pymunk_version_ok(ver: str) -> bool:
    try:
        major, minor = (int(x) for x in ver.split(".")[:2])
    except ValueError:
        return False
    return (6, 6) <= (major, minor) < (7, 4)


def pymunk_version() -> str:
    """The installed pymunk release (from the package metadata: pymunk 7.0.0's ``pymunk.version`` says 2.0.0)."""
    try:
        return importlib.metadata.version("pymunk")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - e.g. a source checkout on sys.path
        return pymunk.version


def _warn_unverified_pymunk() -> None:
    global _pymunk_warned
    if not _pymunk_warned and not _pymunk_version_ok(pymunk_version()):
        _pymunk_warned = True
        logger.warning(
            "pymunk %s is outside the range verified to reproduce gym-pusht's PushT trajectories (%s); "
            "contact resolution may differ.",
            pymunk_version(),
            VERIFIED_PYMUNK,
        )


def _import_render_backend() -> tuple[Any, Any]:
    """Import pygame (drawing) and cv2 (resizing), needed only for pixel observations and ``render()``."""
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError("PushT pixel observations and render() need pygame: pip install 'pygame>=2.6,<2.7'") from exc
    try:
        import cv2
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise ImportError(
            "PushT pixel observations and render() need OpenCV: pip install opencv-python-headless"
        ) from exc
    ver = getattr(pygame.version, "vernum", (0, 0))
    if not (2, 6) <= tuple(ver[:2]) < (2, 7):
        logger.warning(
            "pygame %s: PushT pixels were verified to equal gym-pusht's with pygame %s only "
            "(pygame 2.5.2 rasterises ~0.4%% of the pixels differently).",
            pygame.version.ver,
            VERIFIED_PYGAME,
        )
    return pygame, cv2


def _as_int_color(color: Any) -> tuple[int, int, int, int]:
    """pymunk's ``SpaceDebugColor.as_int``: each channel rounded (half to even)."""
    return round(float(color.r)), round(float(color.g)), round(float(color.b)), round(float(color.a))


def _lighter(color: Any) -> tuple[int, int, int, int]:
    """The fill colour of polygons and of the agent's core: channels * 1.2 in float32, capped at 255, rounded."""
    rgba = np.minimum(np.float32(1.2) * np.array([color.r, color.g, color.b, color.a], dtype=np.float32), 255)
    return tuple(round(float(v)) for v in rgba)  # type: ignore[return-value]


def _px(p: Any) -> tuple[int, int]:
    """World -> canvas pixel: Python's round (half to even) of each coordinate, y not flipped."""
    return round(p[0]), round(p[1])


class _DrawOptions(pymunk.SpaceDebugDrawOptions):
    """pymunk debug-draw callbacks drawing with pygame the way Diffusion Policy / gym-pusht do.

    Every pygame call's bounding rectangle is appended to ``dirty`` so that the canvas can later be restored.
    """

    def __init__(self, pygame: Any, surface: Any, dirty: list) -> None:
        super().__init__()
        self._pg, self._surface, self._dirty = pygame, surface, dirty

    def draw_circle(self, pos, angle, radius, outline_color, fill_color) -> None:  # noqa: ANN001
        draw, surface, centre = self._pg.draw, self._surface, _px(pos)
        self._dirty.append(draw.circle(surface, _as_int_color(fill_color), centre, round(radius), 0))
        self._dirty.append(draw.circle(surface, _lighter(fill_color), centre, round(radius - 4), 0))

    def draw_segment(self, a, b, color) -> None:  # noqa: ANN001
        self._dirty.append(self._pg.draw.aalines(self._surface, _as_int_color(color), False, [_px(a), _px(b)]))

    def draw_fat_segment(self, a, b, radius, outline_color, fill_color) -> None:  # noqa: ANN001
        self._fat_segment(_px(a), _px(b), radius, _as_int_color(fill_color))

    def draw_polygon(self, verts, radius, outline_color, fill_color) -> None:  # noqa: ANN001
        pts = [_px(v) for v in verts]
        self._dirty.append(self._pg.draw.polygon(self._surface, _lighter(fill_color), pts + [pts[0]]))
        edge = _as_int_color(fill_color)
        for i in range(len(pts)):  # a 2-px outline whatever the shape's radius
            self._fat_segment(pts[i], pts[(i + 1) % len(pts)], 2.0, edge)

    def draw_dot(self, size, pos, color) -> None:  # noqa: ANN001
        self._dirty.append(self._pg.draw.circle(self._surface, _as_int_color(color), _px(pos), round(size), 0))

    def _fat_segment(self, p1: tuple[int, int], p2: tuple[int, int], radius: float, color: tuple[int, ...]) -> None:
        """A thick line with round caps, rasterised as in pymunk's pygame_util (including its abs() normal)."""
        draw, surface, dirty = self._pg.draw, self._surface, self._dirty
        width = round(max(1, radius * 2))
        dirty.append(draw.lines(surface, color, False, [p1, p2], width))
        if width <= 2:
            return
        ox, oy = abs(p2[1] - p1[1]), abs(p2[0] - p1[0])
        if ox == 0 and oy == 0:
            return
        scale = radius / (ox * ox + oy * oy) ** 0.5
        ox, oy = round(ox * scale), round(oy * scale)
        quad = [(p1[0] - ox, p1[1] - oy), (p1[0] + ox, p1[1] + oy), (p2[0] + ox, p2[1] + oy), (p2[0] - ox, p2[1] - oy)]
        dirty.append(draw.polygon(surface, color, quad))
        dirty.append(draw.circle(surface, color, p1, round(radius)))
        dirty.append(draw.circle(surface, color, p2, round(radius)))


class _Canvas:
    """The 512 x 512 pygame canvas of one env, redrawn incrementally.

    The white background with the goal T (drawn first in the original, and constant) is drawn once; each frame
    restores only the rectangles the previous frame drew on, then lets pymunk call back the block, the agent, the
    walls and the contact points of the last physics step (in that order). Images are resized straight from the
    surface's pixel buffer, giving the same bytes as resizing pygame's RGB array.
    """

    def __init__(self) -> None:
        self.pg, self.cv2 = _import_render_backend()
        pg = self.pg
        self.background = pg.Surface((G.WORLD_SIZE, G.WORLD_SIZE))
        self.background.fill((255, 255, 255))
        body = pymunk.Body(1, pymunk.moment_for_box(1, (50, 100)))
        body.position = G.GOAL_POSE[:2]
        body.angle = G.GOAL_POSE[2]
        for verts in (G.TEE_BAR_VERTICES, G.TEE_STEM_VERTICES):
            pts = [_px(body.local_to_world(v)) for v in pymunk.Poly(None, verts).get_vertices()]
            pg.draw.polygon(self.background, G.GOAL_COLOR, pts + [pts[0]])
        self.surface = self.background.copy()
        self.dirty: list = []
        bpp = self.surface.get_bytesize()
        if bpp != 4:  # pragma: no cover - pygame's default surface is 32-bit
            raise RuntimeError(f"unexpected pygame surface depth {bpp * 8} bits")
        # byte offset of R, G, B inside a little/big-endian 32-bit pixel
        shifts = self.surface.get_shifts()[:3]
        if sys.byteorder == "little":
            self.rgb_index = [sh // 8 for sh in shifts]
        else:  # pragma: no cover
            self.rgb_index = [3 - sh // 8 for sh in shifts]

    def draw(self, space: pymunk.Space) -> None:
        for rect in self.dirty:
            self.surface.blit(self.background, rect, rect)
        self.dirty = []
        space.debug_draw(_DrawOptions(self.pg, self.surface, self.dirty))

    def image(self, width: int, height: int) -> np.ndarray:
        """The canvas resized to ``height x width`` RGB with ``cv2.resize`` (bilinear)."""
        n = G.WORLD_SIZE
        raw = np.frombuffer(self.surface.get_buffer(), dtype=np.uint8).reshape(n, self.surface.get_pitch())
        small = self.cv2.resize(raw[:, : 4 * n].reshape(n, n, 4), (width, height))
        del raw  # release the buffer (and the surface lock) before the next blit
        return np.ascontiguousarray(small[:, :, self.rgb_index])


def _check_size(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
        raise ValueError(f"{name} must be a positive int, got {value!r}")
    return int(value)


class PushTEnv(gym.Env):
    """PushT with gym-pusht's physics, reset distributions, reward and rendering (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": G.CONTROL_HZ}

    def __init__(
        self,
        *,
        obs_type: str = "state",
        render_mode: str | None = "rgb_array",
        reset_distribution: str = "gym-pusht",
        block_cog: tuple[float, float] | None = None,
        damping: float | None = None,
        observation_width: int = 96,
        observation_height: int = 96,
        visualization_width: int = 680,
        visualization_height: int = 680,
    ) -> None:
        super().__init__()
        _warn_unverified_pymunk()
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {obs_type!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if reset_distribution not in RESET_DISTRIBUTIONS:
            raise ValueError(f"reset_distribution must be one of {RESET_DISTRIBUTIONS}, got {reset_distribution!r}")
        if block_cog is not None:
            cog = np.asarray(block_cog, dtype=np.float64)
            if cog.shape != (2,) or not np.all(np.isfinite(cog)):
                raise ValueError(f"block_cog must be None or two finite numbers (x, y), got {block_cog!r}")
            block_cog = (float(cog[0]), float(cog[1]))
        if damping is not None:
            if isinstance(damping, bool) or not isinstance(damping, (int, float, np.floating, np.integer)) or not (
                math.isfinite(damping) and damping >= 0
            ):
                raise ValueError(f"damping must be None or a finite number >= 0, got {damping!r}")
            damping = float(damping)

        self.obs_type = obs_type
        self.render_mode = render_mode
        self.reset_distribution = reset_distribution
        self.block_cog = block_cog
        self.damping = damping
        self.observation_width = _check_size("observation_width", observation_width)
        self.observation_height = _check_size("observation_height", observation_height)
        self.visualization_width = _check_size("visualization_width", visualization_width)
        self.visualization_height = _check_size("visualization_height", visualization_height)
        self.success_threshold = G.SUCCESS_THRESHOLD
        self.goal_pose = np.array(G.GOAL_POSE, dtype=np.float64)

        self.action_space = spaces.Box(low=0, high=G.WORLD_SIZE, shape=(2,), dtype=np.float32)
        self.observation_space = self._make_observation_space()

        self._canvas: _Canvas | None = _Canvas() if obs_type.startswith("pixels") else None
        self._canvas_current = False  # whether the canvas shows the current state

        self._goal_geom, self._goal_area = self._goal_geometry()
        self.space: pymunk.Space | None = None
        self.agent: pymunk.Body | None = None
        self.block: pymunk.Body | None = None
        self._block_shapes: list[pymunk.Poly] = []
        self._last_action: np.ndarray | None = None
        self._n_contact_points = 0
        self._window: Any = None  # render_mode="human": the pygame window and its clock, made on first use
        self._clock: Any = None
        self._window_current = False  # whether the window shows the current state

    # ------------------------------------------------------------------ spaces
    def _make_observation_space(self) -> spaces.Space:
        ws = float(G.WORLD_SIZE)
        agent_pos = spaces.Box(low=np.zeros(2), high=np.full(2, ws), dtype=np.float64)
        pixels = spaces.Box(low=0, high=255, shape=(self.observation_height, self.observation_width, 3), dtype=np.uint8)
        if self.obs_type == "state":
            return spaces.Box(low=np.zeros(5), high=np.array([ws, ws, ws, ws, 2 * np.pi]), dtype=np.float64)
        if self.obs_type == "keypoints":
            return spaces.Box(low=np.zeros(20), high=np.full(20, ws), dtype=np.float64)
        if self.obs_type == "environment_state_agent_pos":
            return spaces.Dict(
                {
                    "environment_state": spaces.Box(low=np.zeros(16), high=np.full(16, ws), dtype=np.float64),
                    "agent_pos": agent_pos,
                }
            )
        if self.obs_type == "pixels":
            return pixels
        return spaces.Dict({"pixels": pixels, "agent_pos": agent_pos})

    # ----------------------------------------------------------------- physics
    def _build_space(self) -> None:
        """A fresh pymunk space; objects are created and added in the original's order (it fixes the solver order)."""
        space = pymunk.Space()
        space.gravity = 0, 0
        space.damping = self.damping if self.damping is not None else 0.0
        walls = []
        for a, b in G.WALL_SEGMENTS:
            wall = pymunk.Segment(space.static_body, a, b, G.WALL_RADIUS)
            wall.color = G.WALL_COLOR
            walls.append(wall)
        space.add(*walls)

        agent = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        agent.position = G.AGENT_START
        agent_shape = pymunk.Circle(agent, G.AGENT_RADIUS)
        agent_shape.color = G.AGENT_COLOR
        space.add(agent, agent_shape)

        moment = 2 * pymunk.moment_for_poly(G.BLOCK_MASS, vertices=G.TEE_BAR_VERTICES)
        block = pymunk.Body(G.BLOCK_MASS, moment)
        bar = pymunk.Poly(block, G.TEE_BAR_VERTICES)
        stem = pymunk.Poly(block, G.TEE_STEM_VERTICES)
        for shape in (bar, stem):
            shape.color = G.BLOCK_COLOR
        block.center_of_gravity = G.BLOCK_COG
        block.angle = 0.0
        block.position = G.BLOCK_START
        space.add(block, bar, stem)
        if self.block_cog is not None:
            block.center_of_gravity = self.block_cog

        if _PYMUNK_HAS_ON_COLLISION:
            space.on_collision(0, 0, post_solve=self._count_contacts)
        else:  # pymunk 6
            space.add_collision_handler(0, 0).post_solve = self._count_contacts
        self.space, self.agent, self.block, self._block_shapes = space, agent, block, [bar, stem]
        self._n_contact_points = 0

    def _count_contacts(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: Any) -> None:
        self._n_contact_points += len(arbiter.contact_point_set.points)

    def _set_state(self, state: np.ndarray) -> None:
        self.agent.position = (float(state[0]), float(state[1]))
        # Position before angle (gym-pusht / Diffusion Policy's legacy order): the angle then rotates the block about
        # its centre of gravity, so the body origin ends up elsewhere than state[2:4].
        self.block.position = (float(state[2]), float(state[3]))
        self.block.angle = float(state[4])
        self.space.step(G.SIM_DT)

    @staticmethod
    def _goal_geometry() -> tuple[sg.MultiPolygon, float]:
        body = pymunk.Body(1, pymunk.moment_for_box(1, (50, 100)))
        body.position = G.GOAL_POSE[:2]
        body.angle = G.GOAL_POSE[2]
        polys = []
        for verts in (G.TEE_BAR_VERTICES, G.TEE_STEM_VERTICES):
            hull = pymunk.Poly(None, verts).get_vertices()
            pts = [body.local_to_world(v) for v in hull]
            polys.append(sg.Polygon(pts + [pts[0]]))
        geom = sg.MultiPolygon(polys)
        return geom, geom.area

    def _block_geometry(self) -> sg.MultiPolygon:
        polys = []
        for shape in self._block_shapes:
            pts = [self.block.local_to_world(v) for v in shape.get_vertices()]
            polys.append(sg.Polygon(pts + [pts[0]]))
        return sg.MultiPolygon(polys)

    def _coverage(self) -> float:
        return float(self._goal_geom.intersection(self._block_geometry()).area / self._goal_area)

    # --------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode; ``options={"reset_to_state": [ax, ay, bx, by, angle]}`` sets the initial state."""
        super().reset(seed=seed)
        options = {} if options is None else dict(options)
        unknown = set(options) - {"reset_to_state"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}; supported: ['reset_to_state']")
        state = options.get("reset_to_state")
        if state is not None:
            state = np.asarray(state, dtype=np.float64)
            if state.shape != (5,) or not np.all(np.isfinite(state)):
                raise ValueError(
                    "reset_to_state must be 5 finite numbers [agent_x, agent_y, block_x, block_y, block_angle], "
                    f"got {options['reset_to_state']!r}"
                )
        else:
            state = self._sample_state(seed)
        self._build_space()
        self._last_action = None
        self._set_state(state)
        self._canvas_current = False
        self._window_current = False
        info = self._get_info()
        info["is_success"] = False
        obs = self._get_obs()
        if self.render_mode == "human":
            self._show()
        return obs, info

    def _sample_state(self, seed: int | None) -> np.ndarray:
        if self.reset_distribution == "gym-pusht":
            rng = self.np_random
            return np.array(
                [
                    rng.integers(50, 450),
                    rng.integers(50, 450),
                    rng.integers(100, 400),
                    rng.integers(100, 400),
                    rng.uniform(-np.pi, np.pi),
                ],
                dtype=np.float64,
            )
        legacy_seed = seed if seed is not None else int(self.np_random.integers(0, 2**32))
        rs = np.random.RandomState(seed=legacy_seed)
        return np.array(
            [
                rs.randint(50, 450),
                rs.randint(50, 450),
                rs.randint(100, 400),
                rs.randint(100, 400),
                rs.randn() * 2 * np.pi - np.pi,
            ],
            dtype=np.float64,
        )

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """Run 10 physics steps of the PD controller towards ``action`` (target x, y in pixels)."""
        if self.space is None:
            raise RuntimeError("PushTEnv.step() called before reset()")
        act = np.asarray(action, dtype=np.float64)
        if act.shape != (2,):
            raise ValueError(f"action must have shape (2,) (target x, y in pixels), got shape {act.shape}")
        if not np.all(np.isfinite(act)):
            raise ValueError(f"action must be finite, got {act.tolist()}")
        self._last_action = act
        tx, ty = float(act[0]), float(act[1])
        agent, dt = self.agent, G.SIM_DT
        self._n_contact_points = 0
        for _ in range(G.N_SUBSTEPS):
            px, py = agent.position
            vx, vy = agent.velocity
            ax = G.K_P * (tx - px) + G.K_V * (0.0 - vx)
            ay = G.K_P * (ty - py) + G.K_V * (0.0 - vy)
            agent.velocity = (vx + ax * dt, vy + ay * dt)
            self.space.step(dt)
        self._canvas_current = False
        self._window_current = False

        coverage = self._coverage()
        reward = np.float64(np.clip(coverage / self.success_threshold, 0.0, 1.0))  # gym-pusht's np.clip: np.float64
        terminated = bool(coverage > self.success_threshold)
        info = self._get_info()
        info["is_success"] = terminated
        info["coverage"] = coverage
        obs = self._get_obs()
        if self.render_mode == "human":
            self._show()
        return obs, reward, terminated, False, info

    def _get_info(self) -> dict[str, Any]:
        # gym-pusht divides by 1 / dt * control_hz = 1000 (Diffusion Policy by the 10 substeps).
        n_contacts = int(np.ceil(self._n_contact_points / (1 / G.SIM_DT * G.CONTROL_HZ)))
        return {
            "pos_agent": np.array(self.agent.position, dtype=np.float64),
            "vel_agent": np.array(self.agent.velocity, dtype=np.float64),
            "block_pose": np.array([*self.block.position, self.block.angle], dtype=np.float64),
            "goal_pose": self.goal_pose.copy(),
            "n_contacts": n_contacts,
        }

    def _get_obs(self) -> Any:
        agent_pos = np.array(self.agent.position, dtype=np.float64)
        if self.obs_type == "state":
            return np.array([*agent_pos, *self.block.position, self.block.angle % (2 * np.pi)], dtype=np.float64)
        if self.obs_type == "keypoints":
            kps = G.dp_keypoints(self.block.position, self.block.angle)
            return np.concatenate([kps.reshape(-1), agent_pos])
        if self.obs_type == "environment_state_agent_pos":
            corners = G.corner_keypoints(self.block.position, self.block.angle)
            return {"environment_state": corners.reshape(-1), "agent_pos": agent_pos}
        pixels = self._image(self.observation_width, self.observation_height, draw_action=False)
        if self.obs_type == "pixels":
            return pixels
        return {"pixels": pixels, "agent_pos": agent_pos}

    # ------------------------------------------------------------- rendering
    def _image(self, width: int, height: int, draw_action: bool) -> np.ndarray:
        if self._canvas is None:
            self._canvas = _Canvas()
        if not self._canvas_current:
            self._canvas.draw(self.space)
            self._canvas_current = True
        img = self._canvas.image(width, height)
        if draw_action and self._last_action is not None:
            coord = (self._last_action / G.WORLD_SIZE * [height, width]).astype(np.int32)
            size = min(width, height)
            cv2 = self._canvas.cv2
            cv2.drawMarker(
                img,
                (int(coord[0]), int(coord[1])),
                color=(255, 0, 0),
                markerType=cv2.MARKER_CROSS,
                markerSize=int(8 / 96 * size),
                thickness=max(1, int(1 / 96 * size)),  # gym-pusht's int() gives 0 (an OpenCV error) below 96 px
            )
        return img

    def render(self) -> np.ndarray | None:
        """``rgb_array``: a ``visualization_height x visualization_width`` RGB frame with the last action as a red
        cross. ``human``: shows the 512 x 512 canvas in a pygame window (as gym-pusht does) and returns None; reset()
        and step() already do, so a render() right after them draws nothing new."""
        if self.render_mode is None:
            gym.logger.warn("PushTEnv.render() called with render_mode=None; pass render_mode='rgb_array'.")
            return None
        if self.space is None:
            raise RuntimeError("PushTEnv.render() called before reset()")
        if self.render_mode == "human":
            if not self._window_current:
                self._show()
            return None
        return self._image(self.visualization_width, self.visualization_height, draw_action=True)

    def _show(self) -> None:
        """Draw the current state into the human-mode window, at most ``render_fps * 10`` frames a second (gym-pusht's
        rate: one frame per physics step's worth of time, 100 Hz)."""
        if self._canvas is None:
            self._canvas = _Canvas()
        pg = self._canvas.pg
        if self._window is None:
            pg.init()
            try:
                self._window = pg.display.set_mode((G.WORLD_SIZE, G.WORLD_SIZE))
            except pg.error as err:
                raise RuntimeError(f"PushT render_mode='human' needs a display ({err}); without one, set "
                                   f"SDL_VIDEODRIVER=dummy or use render_mode='rgb_array'") from err
            pg.display.set_caption("fpg/PushT-v0")
            self._clock = pg.time.Clock()
        if not self._canvas_current:
            self._canvas.draw(self.space)
            self._canvas_current = True
        self._window.blit(self._canvas.surface, (0, 0))
        pg.event.pump()
        self._clock.tick(self.metadata["render_fps"] * G.N_SUBSTEPS)
        pg.display.update()
        self._window_current = True

    def close(self) -> None:
        if self._window is not None and self._canvas is not None:
            self._canvas.pg.display.quit()  # the window only: other envs' pygame surfaces stay usable
        self._window = self._clock = None
        self._window_current = False
        self._canvas = None
        self._canvas_current = False
