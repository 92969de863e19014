"""Geometry, physics constants and keypoints of the PushT task.

These are the numbers that a policy trained on Diffusion Policy's PushT data (or on gym-pusht rollouts) depends on.
They were read from the public Diffusion Policy (``diffusion_policy/env/pusht``) and gym-pusht sources and are checked
against reference trajectories in ``tests/test_pusht_env.py``.

Coordinates are pymunk world coordinates in pixels of the 512x512 canvas, with the y axis pointing *down* in the
rendered image (pymunk's y is drawn without flipping).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "AGENT_COLOR",
    "AGENT_RADIUS",
    "AGENT_START",
    "BLOCK_COG",
    "BLOCK_COLOR",
    "BLOCK_MASS",
    "BLOCK_START",
    "CONTROL_HZ",
    "DP_BLOCK_KEYPOINTS",
    "GOAL_COLOR",
    "GOAL_POSE",
    "K_P",
    "K_V",
    "N_SUBSTEPS",
    "SIM_DT",
    "SUCCESS_THRESHOLD",
    "TEE_BAR_VERTICES",
    "TEE_STEM_VERTICES",
    "WALL_COLOR",
    "WALL_RADIUS",
    "WALL_SEGMENTS",
    "WORLD_SIZE",
    "corner_keypoints",
    "dp_keypoints",
    "rotate_points",
]

#: Side of the square world / canvas in pixels.
WORLD_SIZE: int = 512

#: Static wall segments (end points), radius :data:`WALL_RADIUS`, added to the space in this order.
WALL_SEGMENTS: tuple[tuple[tuple[float, float], tuple[float, float]], ...] = (
    ((5.0, 506.0), (5.0, 5.0)),
    ((5.0, 5.0), (506.0, 5.0)),
    ((506.0, 5.0), (506.0, 506.0)),
    ((5.0, 506.0), (506.0, 506.0)),
)
WALL_RADIUS: float = 2.0

#: Kinematic circular agent.
AGENT_RADIUS: float = 15.0
AGENT_START: tuple[float, float] = (256.0, 400.0)

#: T block: two boxes in body coordinates (the bar on top, the stem below it), scale 30, length 4.
TEE_SCALE: float = 30.0
TEE_LENGTH: float = 4.0
TEE_BAR_VERTICES: tuple[tuple[float, float], ...] = (
    (-TEE_LENGTH * TEE_SCALE / 2, TEE_SCALE),
    (TEE_LENGTH * TEE_SCALE / 2, TEE_SCALE),
    (TEE_LENGTH * TEE_SCALE / 2, 0.0),
    (-TEE_LENGTH * TEE_SCALE / 2, 0.0),
)
TEE_STEM_VERTICES: tuple[tuple[float, float], ...] = (
    (-TEE_SCALE / 2, TEE_SCALE),
    (-TEE_SCALE / 2, TEE_LENGTH * TEE_SCALE),
    (TEE_SCALE / 2, TEE_LENGTH * TEE_SCALE),
    (TEE_SCALE / 2, TEE_SCALE),
)
#: Block mass. Its moment of inertia is ``2 * moment_for_poly(1, TEE_BAR_VERTICES)`` (the original passes the bar's
#: vertices for both boxes), i.e. 3000.
BLOCK_MASS: float = 1.0
#: Centre of gravity in body coordinates: the unweighted mean of the two boxes' centroids (0, 15) and (0, 75).
BLOCK_COG: tuple[float, float] = (0.0, 45.0)
BLOCK_START: tuple[float, float] = (256.0, 300.0)

#: Goal pose of the block body origin: x, y, angle (rad).
GOAL_POSE: tuple[float, float, float] = (256.0, 256.0, math.pi / 4)

#: Physics: 100 Hz simulation, 10 Hz control, PD gains of the velocity controller of the kinematic agent.
SIM_DT: float = 0.01
CONTROL_HZ: int = 10
N_SUBSTEPS: int = int(1 / (SIM_DT * CONTROL_HZ))
K_P: float = 100.0
K_V: float = 20.0

#: Coverage above which the episode is a success (and terminates); the reward is ``clip(coverage / 0.95, 0, 1)``.
SUCCESS_THRESHOLD: float = 0.95

#: Colours (RGBA) of the pygame/pymunk debug drawing (HTML colour names LightGray, RoyalBlue, LightSlateGray,
#: LightGreen).
WALL_COLOR: tuple[int, int, int, int] = (211, 211, 211, 255)
AGENT_COLOR: tuple[int, int, int, int] = (65, 105, 225, 255)
BLOCK_COLOR: tuple[int, int, int, int] = (119, 136, 153, 255)
GOAL_COLOR: tuple[int, int, int, int] = (144, 238, 144, 255)

#: Diffusion Policy's 9 block keypoints in block body coordinates (``PushTKeypointsEnv``'s default
#: ``local_keypoint_map['block']``). Diffusion Policy derives them at construction time by farthest point sampling
#: (``default_rng(0)``) over the pixels of the T drawn at angle 0, plus a uniform [0, 1) shift; these are the values
#: that procedure yields (pygame 2.6.1, pymunk 6.11.1).
DP_BLOCK_KEYPOINTS: np.ndarray = np.array(
    [
        [9.269786713763871, 90.04097352393619],
        [-60.983472364471474, -1.1867297607997276],
        [60.91275557727772, -1.3933642242328201],
        [-0.2705034390160016, 25.54362499146542],
        [-14.064927576212233, 122.81585355412153],
        [39.002738500170146, 32.857404276587566],
        [-39.966414424694534, 32.729655446429945],
        [-16.82434437939744, 62.86317892234989],
        [23.54146122024909, -1.7002881094626152],
    ],
    dtype=np.float64,
)
DP_BLOCK_KEYPOINTS.setflags(write=False)


def rotate_points(points: np.ndarray, angle: float) -> np.ndarray:
    """Rotate ``(N, 2)`` points by ``angle`` radians about the origin (counter-clockwise in pymunk coordinates)."""
    pts = np.asarray(points, dtype=np.float64)
    c, s = math.cos(angle), math.sin(angle)
    out = np.empty_like(pts)
    out[:, 0] = pts[:, 0] * c - pts[:, 1] * s
    out[:, 1] = pts[:, 0] * s + pts[:, 1] * c
    return out


def dp_keypoints(position: tuple[float, float], angle: float) -> np.ndarray:
    """Diffusion Policy's 9 block keypoints in world coordinates, shape ``(9, 2)``.

    ``position`` is the block body's origin (``body.position``, not the centre of gravity) and ``angle`` its angle.
    """
    return rotate_points(DP_BLOCK_KEYPOINTS, angle) + np.asarray(position, dtype=np.float64)


def corner_keypoints(position: tuple[float, float], angle: float) -> np.ndarray:
    """The 8 corners of the T's two boxes in world coordinates, shape ``(8, 2)`` (gym-pusht's ``get_keypoints``).

    Order (bar then stem, each in pymunk's vertex order)::

        0───────────1
        │           │
        3───4───5───2
            │   │
            7───6
    """
    local = np.array(_BAR_HULL + _STEM_HULL, dtype=np.float64)
    return rotate_points(local, angle) + np.asarray(position, dtype=np.float64)


# pymunk stores a Poly's vertices as their convex hull; these are the hull orders it returns for the two boxes.
_BAR_HULL: list[tuple[float, float]] = [(-60.0, 0.0), (60.0, 0.0), (60.0, 30.0), (-60.0, 30.0)]
_STEM_HULL: list[tuple[float, float]] = [(-15.0, 30.0), (15.0, 30.0), (15.0, 120.0), (-15.0, 120.0)]
