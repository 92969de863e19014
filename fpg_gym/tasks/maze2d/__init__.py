"""``fpg/Maze2D-v0``: occupancy-grid planning with TSDF guidance (maps, A* expert, data, planner, protocol)."""
