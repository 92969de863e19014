"""Loaders for checkpoints written by other libraries: LeRobot folders and Diffusion Policy ``.ckpt`` files."""
