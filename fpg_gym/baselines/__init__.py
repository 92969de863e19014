"""External baselines evaluated in the same loop as the diffusion agents (Stable-Baselines3)."""
