"""``fpg/ImageNav-v0``: pybullet image-goal navigation (scenes, robot and camera, rendering, routes, expert, data,
NoMaD-/ViNT-style policies, topological localiser, training, protocol, study)."""
