"""``fpg/PushT-v0``: pymunk PushT, bit-exact with gym-pusht / Diffusion Policy (geometry, expert, data, training,
protocol)."""
