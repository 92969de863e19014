"""gymnasium-robotics' PointMaze driven through the same agent (an env we did not write)."""
