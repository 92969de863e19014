"""FPG on an env we did not write: gymnasium-robotics' PointMaze (MuJoCo).

What a user needs to drive any goal-conditioned env with a map planner, shown on
``PointMaze_Medium-v3`` (``pip install "fpg-gym[robotics]"``):

* :class:`PointMazeFrame`: the observation adapter. PointMaze's ``maze_map`` (``1`` = wall,
  cells of ``maze_size_scaling`` world units, row 0 at the top, see
  ``gymnasium_robotics.envs.maze.maze.Maze.cell_rowcol_to_xy``) becomes a ``G x G`` occupancy
  grid in the planner's normalised frame ``[-1, 1]^2`` (fpg_gym's convention: row 0 at
  ``y = -1``, columns along ``x``, :mod:`fpg_gym.core.geometry`). The world square of side
  ``max(rows, cols) * scaling`` centred on the maze maps onto ``[-1, 1]^2``; anything outside
  the maze is wall. The 8 x 8 Medium maze gives exactly 8 x 8 grid cells per maze cell.
  :meth:`PointMazeFrame.planner_obs` turns a (batched) PointMaze observation dict into the
  planner's ``{"map", "observation", "desired_goal"}`` in that frame.
* :class:`PointMazePlanner`: the shipped Maze2D planner whose ``to_env_actions`` returns
  **position setpoints** (normalised frame, one per control step, along the planned polyline
  at a constant reference speed) instead of Maze2D displacements. ``FPGPolicyWrapper`` is used
  as it is: it samples, guides, blends, queues ``n_action_steps`` setpoints and replans.
* :class:`PDController`: D4RL's waypoint controller (``action = kp (target - pos) - kd vel``,
  clipped to the action box) turns a setpoint into PointMaze's 2-D force action, using the
  velocity in ``observation[2:4]``.
* :class:`PointMazeFPGAgent`: ``FPGPolicyWrapper`` + the adapter + the PD controller, with
  SB3's batched ``predict`` (and ``reset``/``seed_episode``), so :func:`fpg_gym.evaluate` runs it.
* :class:`PointMazeExpertAgent`: the "planner on its ``maze_map``": A* (:func:`fpg_gym.tasks.maze2d.expert.plan_path`)
  on the rasterised map, the same setpoints and the same controller.
* :func:`collect_pointmaze`: expert plans on PointMaze start/goal pairs in the ``fpg-gym-maze2d``
  dataset format; :func:`finetune_pointmaze` fine-tunes ``builtin:maze2d`` on them
  (``python -m fpg_gym.pointmaze finetune --out DIR``; the result ships as ``builtin:pointmaze``).
* :func:`evaluate_pointmaze`: expert and planner rows (``none``, ``fpg-ops+tg``) through
  :func:`fpg_gym.evaluate` on the same reset seeds (``python -m fpg_gym.pointmaze eval --json OUT``).

Importing this module registers PointMaze's episode metrics with the evaluation runner.
Measured results: ``docs/pointmaze.md``.

The guidance loss needs nothing new: :class:`~fpg_gym.wrappers.TSDFGuidance` computes the TSDF
from the adapted observation's ``map``.
"""
